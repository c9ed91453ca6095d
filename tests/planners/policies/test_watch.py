"""The ``watch`` planner: its walks' outcome probabilities and values against enumeration with
the exact filter, and the choice to wait where waiting decides the goal."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor, make_scenario
from evaluation.running.episode import run_episode
from planners.exact.values.tour_value import seen_target_value, tour_value
from planners.policies.registry import make_policy
from planners.policies.watch import Watch, route_offsets


def move(tb, here: int, there: int) -> int:
    return next(a for a in range(tb.n_actions)
                if tb.action_mask[here, a] and tb.action_next[here, a] == there)


def enumerate_walk(policy: Watch, path: np.ndarray) -> tuple[list[float], float, float]:
    """Walking ``path`` with the filter itself: the probability that the walk ends (something
    seen first) on each step and that it never does, and the walk's value at its best stopping
    step (after a sighting, the tour from the filter's posterior; the target seen, straight
    to it)."""
    tb = policy.setup.scenario.tables
    limit, penalty, steps = policy.setup.limit, policy._penalty, policy.step
    quiet, quiet_prob, ended, events, best = policy.belief.copy(), 1.0, 0.0, [], np.inf
    for t, node in enumerate(path):
        now = steps + t + 1
        outcomes = quiet.outcomes(move(tb, quiet.drone, int(node)))
        assert sum(p for _, p, _ in outcomes) == pytest.approx(1.0)
        nothing = [(p, after) for obs, p, after in outcomes
                   if obs.target < 0 and all(r < 0 for r in obs.responders)]
        for obs, p, after in outcomes:
            if obs.target >= 0:
                ended += quiet_prob * p * seen_target_value(tb, obs.drone, obs.target, now,
                                                            limit, penalty).expected_cost
            elif any(r >= 0 for r in obs.responders):
                ended += quiet_prob * p * tour_value(tb, obs.drone, after.target_weights(), now,
                                                     limit, penalty).expected_cost
        p_nothing = nothing[0][0] if nothing else 0.0
        events.append(quiet_prob * (1.0 - p_nothing))
        quiet_prob *= p_nothing
        if not nothing:
            best = min(best, ended)
            break
        quiet = nothing[0][1]
        best = min(best, ended + quiet_prob * tour_value(
            tb, quiet.drone, quiet.target_weights(), now, limit, penalty).expected_cost)
    return events, quiet_prob, best


CAMERA = Sensor(kind="los", range=4, detection_prob=0.9, falloff="linear", falloff_scale=6.0,
                confirm_range=1)


@pytest.mark.parametrize(("scenario", "responders", "steps_in", "sensor"),
                         [("small", 1, 0, DEFAULT_SENSOR), ("small", 2, 3, DEFAULT_SENSOR),
                          ("cross", 1, 2, DEFAULT_SENSOR), ("building", 1, 2, CAMERA),
                          ("cross", 2, 1, Sensor(kind="los", range=2, detection_prob=0.8))])
def test_walk_outcomes_sum_to_one_and_equal_enumeration(scenario, responders, steps_in, sensor):
    sc = make_scenario(scenario)
    tb = sc.tables
    policy = Watch(floor=0.0)  # no state dropped: exact
    policy.reset(sc, seed=5, n_responders=responders, sensor=sensor)
    here = tb.index[sc.drone_start]
    for _ in range(steps_in):  # a few steps seeing nothing, so the belief is not the prior
        here = tb.step(here, policy.act(np.array([here] + [-1] * responders + [-1])))
    policy.observe(np.array([here] + [-1] * responders + [-1]))
    for cell in list(policy.watch_cells(policy.belief))[:6]:
        path = policy.walk(policy.belief, cell, 6)
        value, stop, events = policy.walk_events(policy.belief, path)
        expected_events, never, expected_value = enumerate_walk(policy, path)
        assert events.sum() == pytest.approx(1.0)
        assert events[:len(expected_events)] == pytest.approx(expected_events, abs=1e-12)
        assert events[-1] == pytest.approx(never, abs=1e-12)
        assert value == pytest.approx(expected_value, rel=1e-9)
        assert 1 <= stop <= len(path)
        # and the kernel that values every walk at once walks the same path
        values, _ = policy.walk_values(policy.belief, np.array([cell]), np.array([6]))
        assert values[0] == pytest.approx(value, rel=1e-12)
        assert all(tb.distance(int(a), int(b)) <= 1 for a, b in itertools.pairwise(path))


@pytest.mark.parametrize(("scenario", "steps_in"), [("building", 2), ("cross", 1)])
def test_a_team_s_simultaneous_sightings_toured_as_one_bound_the_value_from_above(
        scenario, steps_in):
    """Under a camera over two responders, valuing the sightings of both at once as one
    outcome (``max_outcomes`` 1) costs no less than the exact walk, and no more than the
    probability of those sightings times the failure cost."""
    sc = make_scenario(scenario)
    tb = sc.tables
    camera = Sensor(kind="los", range=3, detection_prob=0.9)
    exact, merged = Watch(floor=0.0), Watch(floor=0.0, max_outcomes=1)
    for policy in (exact, merged):
        policy.reset(sc, seed=2, n_responders=2, sensor=camera)
    here = tb.index[sc.drone_start]
    for _ in range(steps_in):
        action = exact.act(np.array([here, -1, -1, -1]))
        merged.act(np.array([here, -1, -1, -1]))
        here = tb.step(here, action)
    for policy in (exact, merged):
        policy.observe(np.array([here, -1, -1, -1]))
    failure = exact.setup.limit + exact._penalty
    gaps = 0.0
    for cell in list(exact.watch_cells(exact.belief))[:5]:
        path = exact.walk(exact.belief, cell, 6)
        value, _, events = exact.walk_events(exact.belief, path)
        bound, _, bound_events = merged.walk_events(merged.belief, path)
        assert not exact.merged.any() and merged.merged.sum() > 0
        assert value - 1e-9 <= bound <= value + merged.merged.sum() * failure + 1e-9
        np.testing.assert_allclose(bound_events, events, atol=1e-12)  # (when it ends: exact)
        gaps += bound - value
    assert gaps > 0  # the bound is not the exact value


@pytest.mark.parametrize(("scenario", "steps_in"), [("building", 0), ("building", 4), ("cross", 2),
                                                    ("large", 3)])
def test_walks_cut_short_by_a_cutoff_leave_the_best_walk_and_every_cheaper_one_exact(
        scenario, steps_in):
    sc = make_scenario(scenario)
    tb = sc.tables
    policy = Watch()
    policy.reset(sc, seed=3)
    here = tb.index[sc.drone_start]
    for _ in range(steps_in):
        here = tb.step(here, policy.act(np.array([here, -1, -1])))
    policy.observe(np.array([here, -1, -1]))
    belief = policy.belief
    offer = policy.watch_cells(belief)
    cells, waits = np.array(list(offer)), np.array(list(offer.values()))
    exact, exact_stops = policy.walk_values(belief, cells, waits)
    tour = tour_value(tb, here, belief.target_weights(), policy.step, policy.setup.limit,
                      policy._penalty).expected_cost
    cut, cut_stops = policy.walk_values(belief, cells, waits, cutoff=tour)
    beaten = np.minimum.accumulate(np.concatenate([[tour], exact]))[:-1]  # what walk p had to beat
    below = exact < beaten
    np.testing.assert_allclose(cut[below], exact[below], rtol=1e-12)
    assert (cut_stops[below] == exact_stops[below]).all()
    assert (cut[~below] >= beaten[~below] - 1e-9).all()
    assert (cut[~below] >= exact[~below] - 1e-9).all()  # (a stop it did reach)
    assert int(np.argmin(cut)) == int(np.argmin(exact))
    # the cut is real: some walk's outcomes are followed only part of the way
    shortened = 0
    for cell, wait in zip(cells, waits, strict=True):
        path = policy.walk(belief, int(cell), int(wait))
        value, stop, events = policy.walk_events(belief, path)
        cut_value, cut_stop, cut_events = policy.walk_events(belief, path, cutoff=tour)
        if cut_value < tour:
            assert (cut_value, cut_stop) == (pytest.approx(value, rel=1e-12), stop)
        shortened += not np.allclose(cut_events, events, rtol=0, atol=1e-12)
    assert shortened > 0


def fork(branch: int = 15, stem: int = 3) -> Scenario:
    """A T: the drone at the fork, the responder down the stem, a candidate at the end of each
    of two long branches. Where the responder turns decides the goal."""
    g = nx.Graph()
    g.add_edges_from(nx.utils.pairwise(["F", *(f"s{i}" for i in range(1, stem + 1))]))
    for side in "ab":
        g.add_edges_from(nx.utils.pairwise(["F", *(f"{side}{i}" for i in range(1, branch + 1))]))
    return Scenario(g, "F", (f"s{stem - 1}",), (f"a{branch}", f"b{branch}"), 3 * branch + 4,
                    name="fork")


def test_on_a_fork_the_planner_waits_where_the_responder_shows_its_goal():
    sc = fork()
    tb = sc.tables
    policy = Watch()
    policy.reset(sc, seed=0)
    first = policy.act(np.array([tb.index["F"], -1, -1]))
    # it does not start down a branch to tour: it steps to a branch's first cell to wait
    assert policy.info["plan"] in (tb.index["a1"], tb.index["b1"])
    assert policy.info["value"] < policy.info["tour_value"] - 1.0
    here = tb.step(tb.index["F"], first)
    assert here == policy.info["plan"]
    assert policy.act(np.array([here, -1, -1])) == 0  # and there it waits
    # over whole episodes, waiting beats touring: fewer steps than the lookahead's tour leaves
    watch = [run_episode(sc, Watch(), ["goal_seeker"], seed=s).steps for s in range(40)]
    tour = [run_episode(sc, make_policy("sweep"), ["goal_seeker"], seed=s).steps
            for s in range(40)]
    assert np.mean(watch) < np.mean(tour) - 3


def test_route_offsets_and_parameters():
    assert sorted(route_offsets(8)) == [0, 1, 2, 3, 4, 5, 7, 8]
    assert sorted(route_offsets(2)) == [0, 1, 2]
    for bad in ({"route_cells": -1}, {"wait": 1.5}, {"failure_penalty": -2}, {"sources": 0},
                {"floor": 1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Watch(**bad)
