"""Tiny and medium scenarios and reference values shared by the exact solver's tests."""

from __future__ import annotations

import networkx as nx
from hypothesis import assume
from hypothesis import strategies as st

from airsar_marl import Scenario, Sensor, square_grid
from planners.exact.values.tour_value import seen_target_value


def grid4(limit=7):
    """A 4x4 grid, symmetric about its diagonal: the drone on it, the responder at one of
    two mirrored nodes, a candidate in each corner."""
    return Scenario(square_grid(4, 4), (1, 1), ((2, 1), (1, 2)),
                    ((0, 0), (0, 3), (3, 0), (3, 3)), limit, name="grid4")


def move_value(reference, belief, t: int, action: int, optimum=None) -> float:
    """The expected steps of ``action`` from ``belief`` after ``t`` steps, played optimally
    after it: ``optimum(belief, t)`` of every belief it leads to (by default the reference
    solver's, ``reference.exact``)."""
    if optimum is None:
        def optimum(after, steps):
            return reference.exact(after, steps).upper
    scenario = reference.scenario
    value = 0.0
    for obs, p, after in belief.outcomes(action):
        if obs.target >= 0:
            value += p * seen_target_value(scenario.tables, obs.drone, obs.target, t + 1,
                                           reference.limit, 0.0).expected_cost
        else:
            value += p * optimum(after, t + 1)
    return value


#: the models random scenarios draw from (the sweeper and the misinformed responder alone:
#: beside a second responder the reference solver takes tens of seconds)
RANDOM_MODELS = ("goal_seeker", "random_walk", "noisy_rational", "lazy", "hesitant")
LONE_MODELS = ("sweeper", "misinformed")


def square_maps(n: int) -> list:
    """The mirrors and rotations of an n x n grid other than the identity, as maps of (row,
    column)."""
    m = n - 1
    return [lambda r, c: (c, r), lambda r, c: (m - r, c), lambda r, c: (r, m - c),
            lambda r, c: (m - c, m - r), lambda r, c: (m - r, m - c), lambda r, c: (c, m - r),
            lambda r, c: (m - c, r)]


def orbit(cell, maps) -> set:
    """``cell`` and every image of it under ``maps``, applied again and again."""
    out = {cell}
    while True:
        grown = out | {f(*x) for x in out for f in maps}
        if grown == out:
            return out
        out = grown


@st.composite
def prior_options(draw, n_targets: int, n_starts: int) -> dict:
    """A scenario's priors: each half the time uniform, else uneven weights in [1, 4] (which,
    on a symmetric grid, a symmetry must respect to be kept), over the candidates and over the
    responder starts; and what the responders believe: mostly the true target, else one
    drawn from the prior (their walks then tell nothing of the target)."""
    def weights(n: int):
        return st.one_of(st.none(), st.lists(st.floats(1, 4), min_size=n, max_size=n))

    return {"target_prior": draw(weights(n_targets)),
            "responder_start_prior": draw(weights(n_starts)),
            "believed_target": draw(st.sampled_from(["true", "true", "true", "prior"]))}


@st.composite
def random_scenarios(draw):
    """Either a 2-4 by 2-4 grid with up to three cells removed where it stays connected, the
    drone, 2-4 candidates and 1-2 responder starts on random cells; or a 3x3 or 4x4 grid
    mapped onto itself by some of its mirrors and rotations, with the drone on a cell they
    fix and the candidates and starts whole orbits. Either connectivity; a step limit of 3-6
    (3-4 with a wider or missing sensor: the reference solver's beliefs grow fast with it);
    one responder of any model or two of the cheaper ones; uniform or uneven priors
    (:func:`prior_options`)."""
    connectivity = draw(st.sampled_from([4, 8]))
    if draw(st.booleans()):
        rows, cols = draw(st.integers(2, 4)), draw(st.integers(2, 4))
        graph = square_grid(rows, cols, connectivity=connectivity)
        for cell in draw(st.lists(st.sampled_from(sorted(graph.nodes)), max_size=3,
                                  unique=True)):
            smaller = graph.copy()
            smaller.remove_node(cell)
            if smaller.number_of_nodes() >= 4 and nx.is_connected(smaller):
                graph = smaller
        cells = draw(st.permutations(sorted(graph.nodes)))
        drone = cells[0]
        targets = tuple(cells[1:1 + draw(st.integers(2, min(4, len(cells) - 1)))])
        n_starts = draw(st.integers(1, 2))
        starts = tuple(draw(st.lists(st.sampled_from(cells[1:]), min_size=n_starts,
                                     max_size=n_starts, unique=True)))
    else:
        size = draw(st.integers(3, 4))
        graph = square_grid(size, size, connectivity=connectivity)
        maps = draw(st.lists(st.sampled_from(square_maps(size)), min_size=1, max_size=2))
        cells = sorted(graph.nodes)
        fixed = [x for x in cells if orbit(x, maps) == {x}]
        assume(fixed)
        drone = draw(st.sampled_from(fixed))
        others = [x for x in cells if x != drone]
        targets = tuple(sorted(orbit(draw(st.sampled_from(others)), maps)))
        starts = tuple(sorted(orbit(draw(st.sampled_from(others)), maps)))
        assume(2 <= len(targets) <= 4 and len(starts) <= 4)
    sensor = Sensor(range=draw(st.sampled_from([0, 0, 1])),
                    detection_prob=draw(st.sampled_from([1.0, 1.0, 0.7])))
    plain = sensor == Sensor()
    scenario = Scenario(graph, drone, starts, targets, draw(st.integers(3, 6 if plain else 4)),
                        name="random",
                        **draw(prior_options(len(targets), len(starts))))
    if draw(st.booleans()):
        models = [draw(st.sampled_from(RANDOM_MODELS + LONE_MODELS))]
    else:
        models = list(draw(st.lists(st.sampled_from(RANDOM_MODELS), min_size=2, max_size=2)))
    return scenario, models, {"sensor": sensor}


@st.composite
def medium_scenarios(draw):
    """A 4-6 by 4-6 grid with up to four cells removed where it stays connected, the drone,
    2-6 candidates and 1-2 responder starts on random cells, a step limit of 8-12, one
    responder of any model, uniform or uneven priors (:func:`prior_options`) and the range-0
    sensor: beyond the reference solver's reach (its optimum comes from the compiled search
    without the co-location bound), and long enough that the co-location bound's nearer
    horizons differ from one another and from the limit."""
    connectivity = draw(st.sampled_from([4, 8]))
    graph = square_grid(draw(st.integers(4, 6)), draw(st.integers(4, 6)),
                        connectivity=connectivity)
    for cell in draw(st.lists(st.sampled_from(sorted(graph.nodes)), max_size=4, unique=True)):
        smaller = graph.copy()
        smaller.remove_node(cell)
        if nx.is_connected(smaller):
            graph = smaller
    cells = draw(st.permutations(sorted(graph.nodes)))
    targets = tuple(cells[1:1 + draw(st.integers(2, 6))])
    n_starts = draw(st.integers(1, 2))
    starts = tuple(draw(st.lists(st.sampled_from(cells[1:]), min_size=n_starts,
                                 max_size=n_starts, unique=True)))
    scenario = Scenario(graph, cells[0], starts, targets, draw(st.integers(8, 12)),
                        name="medium",
                        **draw(prior_options(len(targets), len(starts))))
    return scenario, [draw(st.sampled_from(RANDOM_MODELS + LONE_MODELS))]
