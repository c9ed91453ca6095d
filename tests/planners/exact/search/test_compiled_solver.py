"""The compiled bound search against the Python reference solver and against brute force on
tiny scenarios: the same optimum (one and two responders, wider sensors, missed detections),
the same bounds at every depth of the depth-limited search, and bounds that bracket the
optimum at every point of an interrupted search; and on random scenarios (grids with holes,
grids with mirrors, either connectivity, every responder model, sensors) the same optimum as
the reference, with mirror images merged and without."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from airsar_marl import Scenario, Sensor, make_scenario, square_grid
from planners.exact.search import graph_kernels as gk
from planners.exact.search.compiled_solver import CompiledSolver
from planners.exact.solver import BeliefSolver, SolverBudgetError
from planners.exact.values.tour_value import seen_target_value, tour_value
from solver_cases import grid4, move_value, random_scenarios


def corridor(length=5, drone=2, limit=6):
    """Targets at both ends, the drone in the middle, a responder beside it."""
    return Scenario(square_grid(1, length), (0, drone), ((0, drone + 1),),
                    ((0, 0), (0, length - 1)), limit, name=f"corridor{length}")


def grid3(limit=5, responders=((1, 0),)):
    """A 3x3 grid: candidates at three corners, the drone in the centre."""
    return Scenario(square_grid(3, 3), (1, 1), responders, ((0, 0), (0, 2), (2, 2)), limit,
                    name="grid3")


CASES = [
    (corridor(limit=6), ["goal_seeker"], {}),
    (corridor(limit=6), ["random_walk"], {}),
    (grid3(limit=6), ["goal_seeker"], {}),
    (grid3(limit=6), [{"model": "goal_seeker", "p_still": 0.0}], {}),
    (grid3(limit=5), ["goal_seeker", "random_walk"], {}),
    (grid3(limit=5), ["goal_seeker"], {"sensor": Sensor(range=1)}),
    (grid3(limit=6), ["goal_seeker"], {"sensor": Sensor(detection_prob=0.7)}),
    (grid4(limit=7), ["goal_seeker"], {}),
]
#: starts where the drone sees something before its first move: which of two responder
#: starts, a missed detection, a candidate in range
START_CASES = [
    (grid3(limit=4, responders=((1, 0), (0, 1))), ["goal_seeker"], {"sensor": Sensor(range=1)}),
    (corridor(drone=1, limit=5), ["goal_seeker"], {"sensor": Sensor(range=1, detection_prob=0.7)}),
]


def brute_bounds(belief, t: int, depth: int, tables, limit: int, memo: dict | None = None
                 ) -> tuple[float, float]:
    """The depth-limited search by plain recursion over ``Belief.outcomes``, every move
    (equal beliefs, by the filter's own fingerprint, computed once): below, a leaf's targets
    found by shortest paths; above, the best of the tour and the moves searched."""
    memo = {} if memo is None else memo
    key = (t, depth, belief.fingerprint())
    if key in memo:
        return memo[key]
    if t >= limit:
        return float(limit), float(limit)
    weights = belief.target_weights()
    dist = tables.target_dist[:, belief.drone]
    lower = float(np.sum(weights * np.minimum(t + dist, limit)))
    tour = tour_value(tables, belief.drone, weights, t, limit, 0.0).expected_cost
    if depth == 0:
        memo[key] = min(lower, tour), tour
        return memo[key]
    best_lo, best_hi = np.inf, tour
    for a in range(tables.n_actions):
        if a and not tables.action_mask[belief.drone, a]:
            continue
        lo = hi = 0.0
        for obs, p, after in belief.outcomes(a):
            if obs.target >= 0:
                cost = seen_target_value(tables, obs.drone, obs.target, t + 1, limit,
                                         0.0).expected_cost
                lo, hi = lo + p * cost, hi + p * cost
            else:
                child_lo, child_hi = brute_bounds(after, t + 1, depth - 1, tables, limit,
                                                  memo)
                lo, hi = lo + p * child_lo, hi + p * child_hi
        best_lo, best_hi = min(best_lo, lo), min(best_hi, hi)
    memo[key] = min(best_lo, best_hi), best_hi
    return memo[key]


@pytest.mark.parametrize(("scenario", "models", "sensor"), CASES + START_CASES)
def test_the_compiled_optimum_is_the_reference_solvers(scenario, models, sensor):
    reference = BeliefSolver(scenario, models, **sensor).solve()
    compiled = CompiledSolver(scenario, models, **sensor).solve()
    assert reference.exact and compiled.exact
    assert compiled.value == pytest.approx(reference.value, abs=1e-9)
    assert compiled.success_prob == pytest.approx(reference.success_prob, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(random_scenarios())
def test_on_random_scenarios_the_compiled_optimum_is_the_reference_solvers(case):
    scenario, models, sensor = case
    reference = BeliefSolver(scenario, models, **sensor).solve()
    for symmetric in (True, False):
        compiled = CompiledSolver(scenario, models, symmetric=symmetric, **sensor).solve()
        assert compiled.exact  # (not the success: a find on the last step ties a failure)
        assert compiled.value == pytest.approx(reference.value, abs=1e-9)


@pytest.mark.parametrize(("scenario", "models", "sensor"), [
    (corridor(limit=6), ["goal_seeker"], {}), (corridor(limit=6), ["random_walk"], {}),
    (grid3(limit=5), ["goal_seeker"], {}), (grid3(limit=4), ["goal_seeker", "random_walk"], {}),
    (grid3(limit=5), ["goal_seeker"], {"sensor": Sensor(range=1)}), *START_CASES])
def test_depth_limited_bounds_equal_brute_force_at_every_depth(scenario, models, sensor):
    """From the start, over what the drone sees before its first move; where the
    co-location bound raises the leaves' lower bounds, between those and the optimum."""
    exact = BeliefSolver(scenario, models, **sensor).solve().value
    root = CompiledSolver(scenario, models, **sensor).root
    tb, limit = scenario.tables, scenario.max_steps
    memo: dict = {}
    for depth in range(scenario.max_steps + 1):
        lower = upper = 0.0
        for obs, p, after in root.start_outcomes():
            if obs.target >= 0:
                lo = hi = seen_target_value(tb, obs.drone, obs.target, 0, limit,
                                            0.0).expected_cost
            else:
                lo, hi = brute_bounds(after, 0, depth, tb, limit, memo)
            lower, upper = lower + p * lo, upper + p * hi
        result = CompiledSolver(scenario, models, colocation=False, **sensor).solve(depth=depth)
        assert result.lower == pytest.approx(lower, abs=1e-9)
        assert result.upper == pytest.approx(upper, abs=1e-9)
        assert result.lower <= exact + 1e-9 <= result.upper + 2e-9
        raised = CompiledSolver(scenario, models, **sensor).solve(depth=depth)
        assert result.lower - 1e-9 <= raised.lower <= exact + 1e-9
        assert raised.upper == pytest.approx(upper, abs=1e-9)
    assert result.exact and result.value == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize(("scenario", "models", "sensor"), CASES)
def test_every_interrupted_search_brackets_the_optimum(scenario, models, sensor):
    """One trial at a time, or one expansion at a time (stopped in the middle of a trial):
    the lower bound only rises, the upper only falls, and both bracket the optimum
    throughout."""
    exact = BeliefSolver(scenario, models, **sensor).solve().value
    solver = CompiledSolver(scenario, models, **sensor)
    graph = solver._arrays.as_tuple()
    previous = (-np.inf, np.inf)
    for call in range(20_000):
        trials, expansions = (1, 1 << 30) if call % 2 else (1 << 30, 1)
        before = solver.expanded
        status, _, expanded = gk.run_trials(solver.problem, graph, solver.root_node, trials,
                                            expansions, solver.tolerance, solver.trial_share,
                                            solver._path)
        assert expanded == solver.expanded - before and expanded <= expansions
        lower, upper, _, _ = solver.bounds_of(solver.root_node)
        assert lower <= exact + 1e-9 <= upper + 2e-9
        assert lower >= previous[0] - 1e-12 and upper <= previous[1] + 1e-12
        previous = (lower, upper)
        if status == gk.CLOSED:
            break
        assert status == gk.WORKING  # the tiny graph fits its first arrays
    assert status == gk.CLOSED and upper == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize("in_place", [True, False], ids=["remapped", "copied"])
def test_the_graph_grows_and_the_hash_table_keeps_every_belief(monkeypatch, in_place):
    """Started with room for a handful of nodes, the search grows every array (the hash
    table rebuilt each time) and finds the same optimum, whether the arrays grow in place
    or by a copy."""
    from planners.exact.search import graph_arrays
    from planners.exact.search.graph_arrays import GraphArrays

    monkeypatch.setattr(graph_arrays, "GROWS_IN_PLACE", in_place)
    scenario = grid4(limit=7)
    roomy = CompiledSolver(scenario, ["goal_seeker"])
    expected = roomy.solve()
    tight = CompiledSolver(scenario, ["goal_seeker"])
    tight._arrays = GraphArrays.empty(len(scenario.targets), 1, scenario.tables.n_actions, nodes=4)
    tight.root_node = tight.node_of(tight.root, 0)
    result = tight.solve()
    assert result.exact and result.value == pytest.approx(expected.value, abs=1e-12)
    assert tight._arrays.node_int.shape[0] > 4
    # every belief stored is found again by its hash
    for n in range(tight.nodes):
        a = tight._arrays
        start, size = a.node_int[n, gk.SEG], a.node_off[n, 0, -1]
        found, _ = gk.find_node(a.as_tuple(), a.node_int[n, gk.T], a.node_int[n, gk.DRONE],
                                a.node_w[n], a.node_off[n], a.state_code[start:start + size],
                                a.state_prob[start:start + size], a.node_int[n, gk.HASH])
        assert found == n


@pytest.mark.parametrize("in_place", [True, False], ids=["remapped", "copied"])
def test_a_memory_budget_bounds_the_graph_while_it_grows_and_is_used_to_the_end(monkeypatch,
                                                                               in_place):
    """Every growth stays within the budget at its peak (the sizes predicted are the sizes
    made): the grown arrays where they grow in place, and with the array being replaced
    still held where they are copied. Growth slows down near the budget instead of stopping
    short of it. The last growth refused needed ``held + (f - 1) * grown`` bytes in place
    (``held + f * grown`` copied), ``f`` the least factor and ``grown <= held``, so the graph
    holds over ``budget / f`` (``budget / (1 + f)``); doubling alone, copied, promises no
    more than ``budget / 3``."""
    from planners.exact.search import graph_arrays
    from planners.exact.search.graph_arrays import GROWTH_FACTORS, GraphArrays

    monkeypatch.setattr(graph_arrays, "GROWS_IN_PLACE", in_place)
    budget_gib = 0.01
    budget = int(budget_gib * 2 ** 30)
    factors = []
    real_grow = GraphArrays.grow

    def checked_grow(arrays, status, max_nodes, factor=2.0):
        predicted = arrays.nbytes_after_growth(status, max_nodes, factor)
        peak = arrays.peak_nbytes_of_growth(status, max_nodes, factor)
        replaced = max(getattr(arrays, name).nbytes for name in _grown_names(status))
        real_grow(arrays, status, max_nodes, factor)
        assert arrays.nbytes() == predicted
        assert peak == (predicted if in_place else predicted + replaced) <= budget
        factors.append(factor)

    monkeypatch.setattr(GraphArrays, "grow", checked_grow)
    from airsar_marl import make_scenario

    solver = CompiledSolver(make_scenario("building"), ["goal_seeker"], memory_gib=budget_gib)
    result = solver.solve(time_budget_s=120)
    assert "outgrew its memory budget" in result.stopped
    least = GROWTH_FACTORS[-1]
    assert solver._arrays.nbytes() > budget / (least if in_place else 1 + least)
    assert factors[0] == 2.0 and any(f < 2.0 for f in factors)
    assert set(factors) <= set(GROWTH_FACTORS)


def test_memory_the_machine_refuses_stops_the_search_with_its_bounds_and_arrays_intact(
        monkeypatch):
    """A growth the machine refuses halfway (the first node array enlarged, the second not)
    leaves every array as it was, so the kernels never see arrays of different lengths, and
    the search stops there with certified bounds that say why."""
    from planners.exact.search import graph_arrays
    from planners.exact.search.graph_arrays import GraphArrays

    scenario = grid4(limit=7)
    exact = CompiledSolver(scenario, ["goal_seeker"]).solve()
    solver = CompiledSolver(scenario, ["goal_seeker"])
    solver._arrays = GraphArrays.empty(len(scenario.targets), 1, scenario.tables.n_actions, nodes=4)
    solver.root_node = solver.node_of(solver.root, 0)
    before = {name: np.array(getattr(solver._arrays, name)) for name in _grown_names(
        gk.NODES_FULL)}
    calls = []
    real_enlarge = graph_arrays._enlarge

    def refused_after_one(memory, name, nbytes):
        calls.append(name)
        if len(calls) > 1:
            raise OSError(12, "Cannot allocate memory")
        real_enlarge(memory, name, nbytes)

    monkeypatch.setattr(graph_arrays, "_enlarge", refused_after_one)
    with pytest.raises(MemoryError, match="the machine refused the"):
        solver._arrays.grow(gk.NODES_FULL, solver.node_budget + 1)
    for name, array in before.items():
        assert np.array_equal(getattr(solver._arrays, name), array)
    calls.clear()
    result = solver.solve(time_budget_s=60)
    assert "the machine refused the" in result.stopped and "belief nodes" in result.stopped
    assert result.lower - 1e-9 <= exact.value <= result.upper + 1e-9


def _grown_names(status):
    from planners.exact.search.graph_arrays import GROWN

    return (*GROWN[status], *(("table",) if status == gk.NODES_FULL else ()))


def test_a_time_budget_gives_certified_bounds_and_budgets_refuse():
    scenario = grid4(limit=12)
    exact = CompiledSolver(scenario, ["goal_seeker"]).solve()
    quick = CompiledSolver(scenario, ["goal_seeker"]).solve(time_budget_s=1e-6)
    assert quick.lower <= exact.value + 1e-9 <= quick.upper + 2e-9
    with pytest.raises(SolverBudgetError, match="more than 3 belief nodes"):
        CompiledSolver(scenario, ["goal_seeker"], node_budget=3).solve()
    with pytest.raises(ValueError, match="memory_gib must be > 0"):
        CompiledSolver(scenario, ["goal_seeker"], memory_gib=0)
    # trials that run on to a solved node find the same optimum
    deep = CompiledSolver(scenario, ["goal_seeker"], trial_share=0.0).solve()
    assert deep.value == pytest.approx(exact.value, abs=1e-9)
    with pytest.raises(ValueError, match=r"trial_share must be in \[0, 1\], got 1.5"):
        CompiledSolver(scenario, ["goal_seeker"], trial_share=1.5)


def run_trials(solver: CompiledSolver, node: int, trials: int) -> None:
    """``trials`` trials from ``node``, the graph grown whenever it is full."""
    done = 0
    while done < trials:
        status, begun, _ = gk.run_trials(solver.problem, solver._arrays.as_tuple(), node,
                                         trials - done, 1 << 30, solver.tolerance,
                                         solver.trial_share, solver._path)
        done += begun
        if status == gk.CLOSED:
            return
        if status != gk.WORKING:
            solver._grow(status)


def test_trials_share_a_node_s_outcomes_in_proportion_to_their_weighted_gaps():
    """From the start of ``large``, the drone meets the responder on its first move with
    probability 1/8: the likelier outcome does not take every trial, and each outcome's
    trials go with its probability-weighted gap."""
    solver = CompiledSolver(make_scenario("large"), ["goal_seeker"])
    root = solver.root_node
    run_trials(solver, root, 200)
    a = solver._arrays
    first = a.node_int[root, gk.FIRST_ACT]
    for row in range(first, first + a.node_int[root, gk.N_ACT]):
        outcomes = range(a.act_int[row, 1], a.act_int[row, 1] + a.act_int[row, 2])
        children = [a.out_child[j] for j in outcomes]
        assert all(c >= 0 for c in children), "an outcome no trial went into"
        probs = np.array([a.out_real[j, gk.PROB] for j in outcomes])
        assert probs.min() < probs.max() / 5
        weighted = probs * np.array([a.node_real[c, gk.UPPER] - a.node_real[c, gk.LOWER]
                                     for c in children])
        visits = np.array([a.node_int[c, gk.VISITS] for c in children])
        share = visits / visits.sum()
        assert share == pytest.approx(weighted / weighted.sum(), abs=0.1)


def test_looking_a_belief_up_through_a_mirror_leaves_it_as_it_was():
    """The graph holds a belief's mirror image where that is the one it keeps: finding it,
    asking which image it holds and its best move map copies, never the belief itself."""
    scenario = make_scenario("small")
    solver = CompiledSolver(scenario, ["goal_seeker"])
    beliefs = [(solver.root, 0)]
    for _ in range(2):
        beliefs = [(after, t + 1) for b, t in beliefs for a in range(5)
                   for obs, _, after in b.outcomes(a) if obs.target < 0]
    mirror = solver.symmetries.targets[1]
    beliefs = [(b, t) for b, t in beliefs if not np.allclose(b.w[mirror], b.w)]
    seen_as_image = 0
    for belief, t in beliefs:
        before = belief.fingerprint()
        solver.node_of(belief, t)
        assert belief.fingerprint() == before
        seen_as_image += solver.symmetry_of(belief, t) != 0
        assert belief.fingerprint() == before
        solver.best_action(belief, t)
        assert belief.fingerprint() == before
    assert seen_as_image > 10


def test_the_best_action_is_an_optimal_move_from_any_belief():
    """From the start and from a belief one observation in, the move the compiled solver
    gives is worth the optimum (the reference solver's value of that move)."""
    scenario = grid3(limit=6)
    reference = BeliefSolver(scenario, ["goal_seeker"])
    compiled = CompiledSolver(scenario, ["goal_seeker"])
    for belief, t in [(compiled.root, 0),
                      *((after, 1) for obs, _, after in compiled.root.outcomes(1)
                        if obs.target < 0)]:
        best = reference.exact(belief, t).upper
        action = compiled.best_action(belief, t)
        assert move_value(reference, belief, t, action) == pytest.approx(best, abs=1e-9)


def test_solve_gives_certified_bounds_for_a_scenario_too_large_to_solve():
    import json

    from click.testing import CliRunner

    from airsar_marl import make_scenario
    from evaluation.cli import main

    out = CliRunner().invoke(main, ["solve", "building", "--time-budget", "2", "--json"])
    summary = json.loads(out.stdout)
    assert not summary["exact"] and summary["value"] is None
    assert summary["lower"] < summary["upper"]
    sc = make_scenario("building")
    root = CompiledSolver(sc, ["goal_seeker"]).root
    drone = sc.tables.index[sc.drone_start]
    told = float(np.sum(root.target_weights() * np.minimum(sc.tables.target_dist[:, drone],
                                                           sc.max_steps)))
    tour = tour_value(sc.tables, drone, root.target_weights(), 0, sc.max_steps, 0.0)
    assert told <= summary["lower"] and summary["upper"] <= tour.expected_cost + 1e-9
    # (the graph starts at 0.0042 GiB: it cannot grow much; its states fill after some 330
    # nodes, a few seconds' search on a busy machine)
    small = CliRunner().invoke(main, ["solve", "building", "--time-budget", "8", "--memory",
                                      "0.0043"])
    assert small.exit_code == 0 and "stopped early" in small.output
    assert "building: optimal E[steps] in [" in small.output  # an interval, not a midpoint
    assert "the best policy found (" in small.output and "): E[steps]" in small.output
    assert "outgrew its memory budget (0.0043 GiB" in small.output
    assert "s of the 8 s budget" in small.output and "a larger one searches on" in small.output


def test_reports_grade_configurations_against_bounds_where_the_optimum_is_not_solved(
        tmp_path):
    from evaluation.results.reports import optimum_gap
    from evaluation.results.store import ResultsStore
    from evaluation.running.runner import run_experiment
    from evaluation.specification.experiment import Experiment

    exp = Experiment.from_dict({"name": "bounds", "seed": 0, "trials": 6,
                                "scenarios": ["building"], "responders": ["goal_seeker"],
                                "policies": ["sweep"]}, base_dir=str(tmp_path))
    with ResultsStore(tmp_path / "s.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        frame = store.frame()
    gaps = optimum_gap(frame, time_budget_s=1.0)
    row = gaps.iloc[0]
    mean = frame["steps"].mean()
    assert not row["exact"] and np.isnan(row["optimum"])
    assert row["optimum_lower"] < row["optimum_upper"]
    assert row["gap"] == pytest.approx(mean - row["optimum_lower"])
    assert row["gap_to_upper"] == pytest.approx(mean - row["optimum_upper"])
    assert row["gap_lo"] < row["gap"] < row["gap_hi"]


def test_solve_takes_the_sensor_on_the_command_line(tmp_path):
    import json

    from click.testing import CliRunner

    from airsar_marl import make_scenario
    from evaluation.cli import main

    path = tmp_path / "corridor.txt"
    path.write_text("T..DR..T\n")
    for flags, sensor in ((["--sensor-range", "1"], {"sensor": Sensor(range=1)}),
                          (["--detection-prob", "0.8"], {"sensor": Sensor(detection_prob=0.8)})):
        out = CliRunner().invoke(main, ["solve", str(path), "--json", *flags])
        expected = BeliefSolver(make_scenario(str(path)), ["goal_seeker"], **sensor).solve()
        assert json.loads(out.stdout)["value"] == pytest.approx(expected.value, abs=1e-9)


def test_the_search_is_compiled_once_before_any_solve_is_timed(monkeypatch):
    """The first solver of a process compiles the kernels on a tiny warm-up scenario (so
    a solve's seconds never include compiling); later ones do not again."""
    import planners.exact.search.compiled_solver as cs

    monkeypatch.setattr(cs, "_compiled", False)
    solved = []
    real_solve = cs.CompiledSolver.solve

    def recorded(self, *args, **kwargs):
        solved.append(self.scenario.name)
        return real_solve(self, *args, **kwargs)

    monkeypatch.setattr(cs.CompiledSolver, "solve", recorded)
    cs.CompiledSolver(grid3(), ["goal_seeker"])
    cs.CompiledSolver(grid3(), ["goal_seeker"]).solve()
    assert solved == ["warm-up", "grid3"]
    assert gk.run_trials.signatures and gk.add_node.signatures
