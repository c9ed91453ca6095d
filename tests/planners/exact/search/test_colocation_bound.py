"""The co-location bound against brute force: the most weight a walk can have stood on is
the most of every walk, a symmetry's images give the same walks, the bound is below the
optimum from every belief a history reaches on random scenarios, tiny and medium (and each
first move's bound below that move's value, counted to any horizon), and on the presets it
is above the drone told the target once the responders have walked off, or, counted to a
nearer horizon, while they are near; with the responder states of least probability left off,
no walk collects less than with every state followed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from airsar_marl import Scenario, make_scenario, square_grid
from planners.exact.search.colocation_bound import (
    DROPPED_MASS,
    found_row,
    walk_collections,
    walk_endings,
    walk_frontiers,
)
from planners.exact.search.compiled_solver import CompiledSolver, canonical
from planners.exact.solver import BeliefSolver
from solver_cases import medium_scenarios, move_value, random_scenarios


def most_found_by_brute_force(tb, w: np.ndarray, start: int, steps: int) -> np.ndarray:
    """``[l, v]``: the most weight of the candidates on any walk of ``l`` moves from
    ``start`` ending at ``v``, every walk tried."""
    most = np.zeros((steps + 1, tb.n_nodes))
    moves = [[a for a in range(tb.n_actions) if a == 0 or tb.action_mask[v, a]]
             for v in range(tb.n_nodes)]
    candidate = {int(node): k for k, node in enumerate(tb.target_index)}
    walks = [(start, frozenset([candidate[start]] if start in candidate else []))]
    for length in range(steps + 1):
        for end, seen in walks:
            most[length, end] = max(most[length, end], sum(w[k] for k in seen))
        walks = list({(int(tb.action_next[end, a]),
                       seen | ({candidate[int(tb.action_next[end, a])]}
                               if int(tb.action_next[end, a]) in candidate else set()))
                      for end, seen in walks for a in moves[end]})
    return most


@settings(max_examples=30, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1), st.integers(0, 2))
def test_the_most_weight_found_is_the_most_of_every_walk(case, seed, shift):
    scenario, _, _ = case
    tb = scenario.tables
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(len(tb.target_index))) * rng.integers(0, 2, len(tb.target_index))
    steps = 6
    frontiers = walk_frontiers(tb.target_dist.T, tb.candidate_dist, steps,
                               np.arange(tb.n_nodes)[None], np.arange(len(w))[None])
    out = np.empty((steps + 1 + shift, tb.n_nodes))
    for start in range(tb.n_nodes):
        ending = np.zeros((len(w), steps + 1))
        walk_endings(w, start, *frontiers, ending)
        out[:shift] = 0.0
        for length in range(steps + 1):
            found_row(ending, length, tb.target_dist.T.copy(), out[shift + length])
        assert np.all(out[:shift] == 0.0)
        assert out[shift:] == pytest.approx(most_found_by_brute_force(tb, w, start, steps))


@pytest.mark.parametrize("name", ["small", "building"])
def test_a_symmetry_s_images_give_each_node_the_walks_counted_from_it(name):
    scenario = make_scenario(name)
    solver = CompiledSolver(scenario, ["goal_seeker"])
    assert len(solver.symmetries) == 2
    tb = scenario.tables
    mapped = solver.problem.frontiers
    counted = walk_frontiers(tb.target_dist.T, tb.candidate_dist, solver.limit,
                             np.arange(tb.n_nodes)[None], np.arange(len(tb.target_index))[None])
    for v in range(tb.n_nodes):
        entries = [set(zip(*(part[offsets[v]:offsets[v + 1]].tolist() for part in parts),
                           strict=True))
                   for offsets, *parts in (mapped, counted)]
        assert entries[0] == entries[1], v


def walk_beliefs(solver: CompiledSolver, rng: np.random.Generator):
    """The beliefs one random history reaches, with their steps: a random move each step and
    the observation as likely as the belief makes it, until the target is seen or the limit."""
    starts = [(p, after) for obs, p, after in solver.starts if obs.target < 0]
    if not starts:
        return
    probs = np.array([p for p, _ in starts])
    belief = starts[rng.choice(len(starts), p=probs / probs.sum())][1]
    tb = solver.tables
    for t in range(solver.limit):
        yield belief, t
        moves = [a for a in range(tb.n_actions) if a == 0 or tb.action_mask[belief.drone, a]]
        outcomes = belief.outcomes(int(rng.choice(moves)))
        p = np.array([q for _, q, _ in outcomes])
        obs, _, belief = outcomes[rng.choice(len(outcomes), p=p / p.sum())]
        if obs.target >= 0:
            return


@settings(max_examples=40, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1))
def test_the_bound_and_each_move_s_are_below_the_optimum_from_every_belief_a_history_reaches(
        case, seed):
    scenario, models, sensor = case
    solver = CompiledSolver(scenario, models, **sensor)
    reference = BeliefSolver(scenario, models, **sensor)
    tb = scenario.tables
    for belief, t in walk_beliefs(solver, np.random.default_rng(seed)):
        optimum = reference.exact(belief, t).upper
        assert solver.leaf_lower(belief, t) <= optimum + 1e-9
        by_move = solver.move_lower_bounds(belief, t)
        for a in range(tb.n_actions):
            if a == 0 or tb.action_mask[belief.drone, a]:
                assert by_move[a] <= move_value(reference, belief, t, a) + 1e-9, a
            else:
                assert by_move[a] == -np.inf


def searched_value(plain: CompiledSolver, belief, t: int) -> float:
    """The optimum from ``belief`` after ``t`` steps: ``plain``'s search from it, to the
    end."""
    if t >= plain.limit:
        return float(plain.limit)
    n = plain.node_of(belief, t)
    assert plain.search(n)
    return plain.bounds_of(n)[1]


@settings(max_examples=30, deadline=None)
@given(medium_scenarios(), st.integers(0, 2 ** 32 - 1))
def test_on_medium_scenarios_the_bound_and_each_move_s_are_below_the_optimum(case, seed):
    """Step limits of 8-12, where the nearer horizons are distinct: the optimum from the
    compiled search without the co-location bound (the reference solver's on tiny
    scenarios)."""
    scenario, models = case
    solver = CompiledSolver(scenario, models)
    plain = CompiledSolver(scenario, models, colocation=False)

    def optimum(belief, t: int) -> float:
        return searched_value(plain, belief, t)

    for belief, t in walk_beliefs(solver, np.random.default_rng(seed)):
        assert solver.leaf_lower(belief, t) <= optimum(belief, t) + 1e-9
        by_move = solver.move_lower_bounds(belief, t)
        for a in np.flatnonzero(legal_moves(scenario.tables, int(belief.drone))):
            assert by_move[a] <= move_value(plain, belief, t, int(a), optimum) + 1e-9, (t, a)


def walk_off(name: str, steps: int) -> tuple[CompiledSolver, object]:
    """``name``'s solver and the belief after ``steps`` moves towards the first candidate
    without seeing anything."""
    scenario = make_scenario(name)
    solver = CompiledSolver(scenario, ["goal_seeker"])
    tb = scenario.tables
    belief = solver.root
    for _ in range(steps):
        legal = [a for a in range(tb.n_actions) if a == 0 or tb.action_mask[belief.drone, a]]
        move = min(legal, key=lambda a: tb.target_dist[0, tb.action_next[belief.drone, a]])
        belief = next(after for obs, _, after in belief.outcomes(move)
                      if obs.target < 0 and max(obs.responders) < 0)
    return solver, belief


@pytest.mark.parametrize(("name", "steps"), [("large", 6), ("building", 12)])
def test_once_the_responders_walked_off_the_bound_is_above_the_drone_told_the_target(
        name, steps):
    solver, belief = walk_off(name, steps)
    told = float(np.sum(belief.target_weights() *
                        np.minimum(steps + solver.tables.target_dist[:, belief.drone],
                                   solver.limit)))
    assert solver.leaf_lower(belief, steps) > told + 1.0
    plain = CompiledSolver(make_scenario(name), ["goal_seeker"], colocation=False)
    assert plain.leaf_lower(belief, steps) == pytest.approx(told)


def counted_to(solver: CompiledSolver, belief, t: int, horizon: int, by_move: bool = True
               ) -> np.ndarray:
    """Each first move's co-location bound counted to ``horizon`` in full (-inf for a move
    the drone lacks)."""
    counted, collected = count_to(solver, belief, t, [horizon], [by_move])
    assert counted[0]
    legal = legal_moves(solver.tables, int(belief.drone))
    return np.where(legal, horizon - collected[0], -np.inf)


def legal_moves(tb, drone: int) -> np.ndarray:
    return np.array([a == 0 or bool(tb.action_mask[drone, a]) for a in range(tb.n_actions)])


def count_to(solver: CompiledSolver, belief, t: int, horizons, by_move, enough=None,
             dropped_mass: float = DROPPED_MASS) -> tuple[np.ndarray, np.ndarray]:
    """One count of the walks to each of ``horizons`` (each by move or not), waiting for
    ``enough`` (default: counted in full), leaving off states below ``dropped_mass``."""
    p = solver.problem
    w, off, codes, probs = canonical(belief)
    if enough is None:
        enough = np.full((len(horizons), solver.tables.n_actions), np.inf)
    return walk_collections(t, int(belief.drone), w, off, codes, probs,
                            np.array(horizons, dtype=np.int64), np.array(by_move, dtype=bool),
                            p.model, p.target_dist_t, p.frontiers, p.walk_moves,
                            np.array(enough, dtype=float), dropped_mass)


def test_next_to_the_responders_a_nearer_horizon_keeps_the_bound_above_the_told_drone():
    """Five moves into ``building`` the responders are near: counted to the step limit, what
    meetings could save takes the bound below the told drone; counted to nearer horizons as
    well, the bound is above it."""
    solver, belief = walk_off("building", 5)
    told = float(np.sum(belief.target_weights() *
                        np.minimum(5 + solver.tables.target_dist[:, belief.drone],
                                   solver.limit)))
    by_move = counted_to(solver, belief, 5, solver.limit)
    assert np.min(by_move[by_move > -np.inf]) < told - 1.0
    assert solver.leaf_lower(belief, 5) > told + 0.5


@settings(max_examples=20, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1), st.integers(1, 12))
def test_counted_to_any_horizon_each_move_s_bound_is_below_its_value(case, seed, horizon):
    """Any horizon, not only those the search counts to; all moves' walks at once collect
    at least any move's (each step, the most weight of walks that began with any move)."""
    scenario, models, sensor = case
    solver = CompiledSolver(scenario, models, **sensor)
    assume(solver.problem.colocation)  # (the bound holds with a range-0 sensor)
    reference = BeliefSolver(scenario, models, **sensor)
    for belief, t in walk_beliefs(solver, np.random.default_rng(seed)):
        h = min(t + horizon, solver.limit)
        by_move = counted_to(solver, belief, t, h)
        together = counted_to(solver, belief, t, h, by_move=False)
        legal = by_move > -np.inf
        assert np.all(together[legal] == together[0])
        assert together[0] <= by_move.max() + 1e-9
        assert np.all(together[~legal] == -np.inf)
        for a in np.flatnonzero(legal):
            assert by_move[a] <= move_value(reference, belief, t, a) + 1e-9, (h, a)


@settings(max_examples=15, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1))
def test_one_count_to_several_horizons_is_a_count_to_each(case, seed):
    """The horizons share the responders' prediction: each gets what a count to it alone
    collects, and leaves off (not counted) exactly where that count would, once every move
    collects its ``enough``."""
    scenario, models, sensor = case
    solver = CompiledSolver(scenario, models, **sensor)
    assume(solver.problem.colocation)
    rng = np.random.default_rng(seed)
    for belief, t in walk_beliefs(solver, rng):
        drone = int(belief.drone)
        legal = legal_moves(solver.tables, drone)
        horizons = sorted({solver.limit, *rng.integers(t + 1, solver.limit + 1, size=3)})
        by_move = rng.integers(0, 2, size=len(horizons)).astype(bool)
        enough = np.where(legal, rng.choice([np.inf, 0.5, 2.0], size=(len(horizons),
                                                                      len(legal))), np.inf)
        counted, collected = count_to(solver, belief, t, horizons, by_move, enough)
        for i, h in enumerate(horizons):
            alone, each = count_to(solver, belief, t, [h], [by_move[i]], enough[i:i + 1])
            assert counted[i] == alone[0]
            if counted[i]:
                np.testing.assert_array_equal(collected[i], each[0])


def collections_with_states_left_off(solver: CompiledSolver, belief, t: int,
                                     dropped_mass: float) -> tuple[np.ndarray, np.ndarray]:
    """What each move's walks collect to the step limit and to a nearer horizon (by move,
    then all moves' walks at once), every state followed and with states below
    ``dropped_mass`` left off."""
    horizons = [solver.limit, t + 1 + (solver.limit - t - 1) // 2]
    exact = count_to(solver, belief, t, horizons, [True, False], dropped_mass=0.0)
    left_off = count_to(solver, belief, t, horizons, [True, False], dropped_mass=dropped_mass)
    assert exact[0].all() and left_off[0].all()
    return exact[1], left_off[1]


@settings(max_examples=15, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1),
       st.sampled_from([DROPPED_MASS, 1e-3, 0.05, 1.0]))
def test_walks_collect_at_least_as_much_with_states_left_off(case, seed, dropped_mass):
    """What a state left off could have brought is credited to every walk instead, so no
    walk collects less (and no bound is higher) than with every state followed: the bound
    stays below the optimum, however much is left off."""
    scenario, models, sensor = case
    solver = CompiledSolver(scenario, models, **sensor)
    assume(solver.problem.colocation)
    assert_no_walk_collects_less(solver, seed, dropped_mass)


@settings(max_examples=30, deadline=None)
@given(medium_scenarios(), st.integers(0, 2 ** 32 - 1), st.sampled_from([1e-3, 0.05, 1.0]))
def test_on_medium_scenarios_walks_collect_at_least_as_much_with_states_left_off(
        case, seed, dropped_mass):
    """Step limits of 8-12: many steps after a state is left off, each crediting it."""
    scenario, models = case
    solver = CompiledSolver(scenario, models)
    assume(solver.problem.colocation)
    assert_no_walk_collects_less(solver, seed, dropped_mass)


def assert_no_walk_collects_less(solver: CompiledSolver, seed: int, dropped_mass: float
                                 ) -> None:
    for belief, t in walk_beliefs(solver, np.random.default_rng(seed)):
        if t + 1 < solver.limit:
            exact, left_off = collections_with_states_left_off(solver, belief, t, dropped_mass)
            assert np.all(left_off >= exact - 1e-9), (t, dropped_mass)


@pytest.mark.parametrize(("name", "steps"), [("large", 6), ("building", 5)])
def test_leaving_off_the_states_below_the_default_mass_costs_the_bound_little(name, steps):
    """On the presets, a little way in: the default leaves off some states (the walks collect
    more), and what every walk is credited for them moves no move's bound by 0.05 steps;
    leaving off far more moves it by more."""
    solver, belief = walk_off(name, steps)
    exact, left_off = collections_with_states_left_off(solver, belief, steps, DROPPED_MASS)
    legal = legal_moves(solver.tables, int(belief.drone))
    assert np.any(left_off[:, legal] > exact[:, legal] + 1e-12)
    assert np.all(left_off[:, legal] - exact[:, legal] < 0.05)
    _, coarse = collections_with_states_left_off(solver, belief, steps, 1e-3)
    assert np.max(coarse[:, legal] - exact[:, legal]) > 0.05


def test_a_responder_met_on_every_other_step_is_credited_in_full():
    """The credit's worst case: a responder that never moves, two cells from the drone and
    one from the target, is met on every other step from the second on (stepping onto the
    target and back), each meeting saving all but one of the steps left: 9 + 7 + 5 + 3 + 1
    of a 12-step limit. Left off after the first step, it is credited half of 10 + 9 + ... + 1
    instead, 27.5: no less than those meetings, and a credit 0.45 times the probability left
    off a step would be."""
    corridor = Scenario(square_grid(1, 12), (0, 0), ((0, 2),), ((0, 3),), 12,
                        name="corridor")
    solver = CompiledSolver(corridor, [{"model": "goal_seeker", "p_still": 1.0}])
    (_, _, belief), = solver.starts
    exact, left_off = collections_with_states_left_off(solver, belief, 0, 2.0)
    finds = 12 - 3  # the target stood on from the third step
    assert exact[0].max() == pytest.approx(finds + 25)
    assert left_off[0].max() == pytest.approx(finds + 27.5)
