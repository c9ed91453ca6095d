"""The co-location bound against brute force: strolls are the shortest walks through subsets
of the candidates, the bound is below the optimum from every belief a history reaches on
random scenarios (and each first move's bound below that move's value, counted to any
horizon), and on the presets it is above the drone told the target once the responders have
walked off, or, counted to a nearer horizon, while they are near."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from airsar_marl import make_scenario
from planners.exact.search.colocation_bound import (
    NO_STROLL,
    blind_arrival_bound,
    meeting_allowances,
    stroll_table,
)
from planners.exact.search.compiled_solver import CompiledSolver, canonical
from planners.exact.solver import BeliefSolver
from solver_cases import move_value, random_scenarios


@pytest.mark.parametrize("seed", range(5))
def test_strolls_are_the_shortest_walks_through_each_subset(seed):
    rng = np.random.default_rng(seed)
    m = 5
    points = rng.integers(0, 6, size=(m, 2))
    dist = np.abs(points[:, None, :] - points[None, :, :]).sum(axis=2)  # a metric
    strolls = stroll_table(dist)
    for mask in range(1, 1 << m):
        members = [v for v in range(m) if (mask >> v) & 1]
        for f in range(m):
            for j in range(1, m + 1):
                others = [v for v in members if v != f]
                walks = [sum(dist[a, b] for a, b in itertools.pairwise((f, *rest)))
                         for rest in itertools.permutations(others, j - 1)]
                expected = min(walks) if f in members and walks else NO_STROLL
                assert strolls[mask, f, j] == expected, (mask, f, j)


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
               ) -> tuple[np.ndarray, np.ndarray]:
    """Each first move's blind strolls and meeting allowance counted to ``horizon`` in full
    (-inf and 0 for a move the drone lacks)."""
    p = solver.problem
    tb = solver.tables
    w, off, codes, probs = canonical(belief)
    drone = int(belief.drone)
    legal = [a == 0 or bool(tb.action_mask[drone, a]) for a in range(tb.n_actions)]
    blind = np.array([blind_arrival_bound(w, t + 1, tb.action_next[drone, a], p[3], p[17],
                                          horizon) if legal[a] else -np.inf
                      for a in range(tb.n_actions)])
    counted, allowances = meeting_allowances(t, drone, w, off, codes, probs, horizon, by_move,
                                             p[1], p[2], p[3], p[18], p[19], p[20], p[21],
                                             np.full(tb.n_actions, np.inf))
    assert counted
    return blind, allowances


def test_next_to_the_responders_a_nearer_horizon_keeps_the_bound_above_the_told_drone():
    """Six moves into ``building`` the responders are near: counted to the step limit, what
    meetings could save is more than the strolls' margin over the told drone; counted to half
    the steps left, the bound is above it."""
    solver, belief = walk_off("building", 6)
    told = float(np.sum(belief.target_weights() *
                        np.minimum(6 + solver.tables.target_dist[:, belief.drone],
                                   solver.limit)))
    blind, allowances = counted_to(solver, belief, 6, solver.limit)
    assert np.max(blind - allowances) < told - 1.0
    assert solver.leaf_lower(belief, 6) > told + 0.5


@settings(max_examples=20, deadline=None)
@given(random_scenarios(), st.integers(0, 2 ** 32 - 1), st.integers(1, 12))
def test_counted_to_any_horizon_each_move_s_bound_is_below_its_value(case, seed, horizon):
    """Any horizon, not only those the search counts to; all moves' walks at once collect
    the most of any move's."""
    scenario, models, sensor = case
    solver = CompiledSolver(scenario, models, **sensor)
    assume(solver.problem[0][3])  # (the bound holds with a range-0 sensor)
    reference = BeliefSolver(scenario, models, **sensor)
    for belief, t in walk_beliefs(solver, np.random.default_rng(seed)):
        h = min(t + horizon, solver.limit)
        blind, by_move = counted_to(solver, belief, t, h)
        _, together = counted_to(solver, belief, t, h, by_move=False)
        legal = blind > -np.inf
        assert together[legal] == pytest.approx(np.full(legal.sum(), by_move.max()))
        assert np.all(together[~legal] == 0.0)
        for a in np.flatnonzero(legal):
            assert blind[a] - by_move[a] <= move_value(reference, belief, t, a) + 1e-9, (h, a)
