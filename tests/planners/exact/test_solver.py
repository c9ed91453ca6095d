"""The exact belief-space solver on tiny scenarios: equal to the best of every deterministic
policy (enumerated), the same with and without the memo, bounds that bracket it at every depth,
and a simulated mean within its tolerance."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from airsar_marl import Scenario, Sensor, make_scenario, square_grid
from evaluation.running.episode import run_episodes
from planners import make_policy
from planners.exact.search.compiled_solver import CompiledSolver
from planners.exact.solver import BeliefSolver
from planners.exact.values.tour_value import seen_target_value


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
                per_outcome.append((p, [seen_target_value(
                    tb, obs.drone, obs.target, t + 1, solver.limit, 0.0).expected_cost]
                    if obs.target >= 0 else values((*history, (a, obs)))))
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


@pytest.mark.parametrize("detection_prob", [1.0, 0.6])
def test_the_optimal_policy_plays_its_value(detection_prob):
    """In episodes, the solved policy's mean steps and success are the solved ones; with a
    detection probability below 1 too (standing on the target ends the episode, seen or not,
    and the solver's beliefs know it)."""
    scenario = grid3(limit=6) if detection_prob < 1 else corridor(limit=6)
    sensor = Sensor(range=1 if detection_prob < 1 else 0, detection_prob=detection_prob)
    solver = BeliefSolver(scenario, ["goal_seeker"], sensor=sensor)
    result = solver.solve()
    episodes = 400
    policy = make_policy("optimal")
    played = run_episodes(scenario, policy, ["goal_seeker"], episodes, seed=1,
                          sensor=sensor)
    assert policy.solver.solve().value == pytest.approx(result.value)
    steps = np.array([r.steps for r in played], dtype=float)
    tolerance = 4 * steps.std(ddof=1) / np.sqrt(episodes)  # 4 standard errors
    assert abs(steps.mean() - result.value) < tolerance
    assert np.mean([r.success for r in played]) == pytest.approx(result.success_prob,
                                                                 abs=4 * 0.5 / np.sqrt(episodes))


@pytest.mark.parametrize("sensor_range", [0, 1])
def test_on_a_symmetric_map_the_optimal_policy_plays_the_optimum(sensor_range):
    """``small``: the search keeps one node for a belief and its mirror image, so the
    policy's beliefs are looked up through the mirror (which must leave them as they are);
    with a range-1 sensor the drone also sees, before its first move, which start the
    responder took."""
    scenario = make_scenario("small")
    value = CompiledSolver(scenario, ["goal_seeker"],
                           sensor=Sensor(range=sensor_range)).solve().value
    episodes = 400
    played = run_episodes(scenario, make_policy("optimal"), ["goal_seeker"], episodes,
                          seed=5, sensor=Sensor(range=sensor_range))
    steps = np.array([r.steps for r in played], dtype=float)
    assert abs(steps.mean() - value) < 4 * steps.std(ddof=1) / np.sqrt(episodes)


def test_the_optimal_policy_refuses_what_it_cannot_solve():
    from airsar_marl import make_scenario

    with pytest.raises(ValueError, match=r"scenario 'building' is too large to solve exactly "
                                         r"\(189 nodes x 8 candidates x 60 steps"):
        make_policy("optimal").reset(make_scenario("building"))
    policy = make_policy("optimal", node_budget=3)
    with pytest.raises(ValueError, match="more than 3 belief nodes"):
        run_episodes(grid3(limit=5), policy, ["goal_seeker"], 1, seed=0)


def test_solve_on_the_command_line(tmp_path):
    import json

    from click.testing import CliRunner

    from evaluation.cli import main

    path = tmp_path / "corridor.txt"
    path.write_text("T.DR.T\n")
    out = CliRunner().invoke(main, ["solve", str(path), "--json"])
    summary = json.loads(out.stdout)
    assert summary["exact"] and summary["lower"] == summary["upper"] == summary["value"]
    from airsar_marl import make_scenario

    expected = BeliefSolver(make_scenario(str(path)), ["goal_seeker"]).solve().value
    assert summary["value"] == pytest.approx(expected)
    assert set(summary) >= {"value", "lower", "upper", "success_prob", "seconds"}
    text = CliRunner().invoke(main, ["solve", str(path)]).stdout
    assert "optimal first moves" in text and "move W" in text
    big = CliRunner().invoke(main, ["solve", "building"])
    assert big.exit_code == 1 and "give --time-budget for certified bounds" in big.output


def test_reports_give_each_configuration_its_gap_to_the_optimum(tmp_path):
    from evaluation.results.reports import optimum_gap
    from evaluation.results.store import ResultsStore
    from evaluation.running.runner import run_experiment
    from evaluation.specification.experiment import Experiment

    path = tmp_path / "corridor.txt"
    path.write_text("T.DR.T\n")
    exp = Experiment.from_dict({"name": "gap", "seed": 0, "trials": 30,
                                "scenarios": [{"map": str(path)}],
                                "responders": ["goal_seeker"],
                                "policies": ["optimal", "sweep"]}, base_dir=str(tmp_path))
    with ResultsStore(tmp_path / "s.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        frame = store.frame()
    gaps = optimum_gap(frame).set_index("policy")
    from airsar_marl import make_scenario

    value = BeliefSolver(make_scenario(str(path)), ["goal_seeker"]).solve().value
    assert (gaps["optimum"] == value).all()
    for policy in ("optimal", "sweep"):
        mean = frame[frame["policy"] == policy]["steps"].mean()
        assert gaps.loc[policy, "steps"] == pytest.approx(mean)
        assert gaps.loc[policy, "gap"] == pytest.approx(mean - value)
    # the optimal drone's mean is the optimum within its interval
    assert gaps.loc["optimal", "gap_lo"] <= 0 <= gaps.loc["optimal", "gap_hi"] or \
        abs(gaps.loc["optimal", "gap"]) < 1e-9
