"""The exact belief-space solver on tiny scenarios: equal to the best of every deterministic
policy (enumerated), the same with and without the memo, bounds that bracket it at every depth,
and a simulated mean within its tolerance."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from airsar_marl import Scenario, square_grid
from evaluation.episode import run_episodes
from planners import DronePolicy
from planners.exact_solver import BeliefSolver


def corridor(length=5, drone=2, limit=6):
    """Targets at both ends, the drone in the middle, a responder beside it."""
    return Scenario(square_grid(1, length), (0, drone), ((0, drone + 1),),
                    ((0, 0), (0, length - 1)), limit, name=f"corridor{length}")


def grid3(limit=5):
    """A 3x3 grid: candidates at three corners, the drone in the centre."""
    return Scenario(square_grid(3, 3), (1, 1), ((1, 0),), ((0, 0), (0, 2), (2, 2)), limit,
                    name="grid3")


def enumerate_policies(solver: BeliefSolver) -> float:
    """The best expected steps over every deterministic policy, by enumeration: a policy is
    a move at the start and, for each observation, a policy below (every combination; their
    number grows doubly exponentially, so only for a few steps)."""
    tb = solver.tables

    @functools.cache
    def values(history: tuple) -> list[float]:
        belief, t = replay(history)
        if t >= solver.limit:
            return [float(solver.limit)]
        out = []
        for a in range(tb.n_actions):
            if a and not tb.action_mask[belief.drone, a]:
                continue
            outcomes = belief.outcomes(a)
            # every choice of a sub-policy per observation: their values combine by weight
            per_outcome = []
            for obs, p, _ in outcomes:
                found = solver._found(obs, t)
                per_outcome.append((p, [found[0]] if found is not None else
                                    values((*history, (a, obs)))))
            totals = [0.0]
            for p, choices in per_outcome:
                totals = [s + p * v for s in totals for v in choices]
            out += totals
        return out

    @functools.cache
    def replay(history: tuple):
        belief = solver.root.copy()
        for a, obs in history:
            belief.update(a, np.array([obs.drone, *obs.responders, obs.target]))
        return belief, len(history)

    return min(values(()))


@pytest.mark.parametrize(("scenario", "models"), [
    (corridor(limit=3), ["goal_seeker"]), (corridor(limit=3), ["random_walk"]),
    (grid3(limit=3), ["goal_seeker"])])
def test_the_solver_equals_the_best_enumerated_policy(scenario, models):
    solver = BeliefSolver(scenario, models)
    result = solver.solve()
    assert result.exact
    assert result.value == pytest.approx(enumerate_policies(BeliefSolver(scenario, models)),
                                         abs=1e-9)
    plain = BeliefSolver(scenario, models, memoise=False).solve()
    assert plain.value == pytest.approx(result.value, abs=1e-9)
    assert plain.nodes >= result.nodes


@pytest.mark.parametrize(("scenario", "models"), [
    (corridor(limit=6), ["goal_seeker"]), (grid3(limit=5), ["goal_seeker"]),
    (grid3(limit=5), ["random_walk"])])
def test_the_search_with_cutoffs_equals_the_full_search(scenario, models):
    """Cutoffs and the tour as the value to beat change the work, not the value."""
    fast = BeliefSolver(scenario, models)
    full = BeliefSolver(scenario, models)
    assert fast.exact(fast.root, 0).upper == pytest.approx(
        full.bounds(full.root, 0, scenario.max_steps).upper, abs=1e-9)
    assert fast.nodes <= full.nodes


@pytest.mark.parametrize("depth", [0, 1, 2, 3, 4])
def test_bounds_bracket_the_optimum_at_every_depth(depth):
    scenario = grid3(limit=5)
    exact = BeliefSolver(scenario, ["goal_seeker"]).solve().value
    solver = BeliefSolver(scenario, ["goal_seeker"])
    bounds = solver.bounds(solver.root, 0, depth)
    assert bounds.lower <= exact + 1e-9 <= bounds.upper + 2e-9


class Optimal(DronePolicy):
    """The solved policy, played from the solver's memo."""

    name = "optimal_probe"

    def __init__(self, solver: BeliefSolver) -> None:
        super().__init__()
        self.solver = solver

    def _choose(self, obs) -> int:
        return self.solver.best_action(self.belief, self.step)


def test_the_optimal_policy_plays_its_value():
    scenario = corridor(limit=6)
    solver = BeliefSolver(scenario, ["goal_seeker"])
    result = solver.solve()
    episodes = 400
    played = run_episodes(scenario, Optimal(solver), ["goal_seeker"], episodes, seed=1)
    steps = np.array([r.steps for r in played], dtype=float)
    tolerance = 4 * steps.std(ddof=1) / np.sqrt(episodes)  # 4 standard errors
    assert abs(steps.mean() - result.value) < tolerance
    assert np.mean([r.success for r in played]) == pytest.approx(result.success_prob,
                                                                 abs=4 * 0.5 / np.sqrt(episodes))
