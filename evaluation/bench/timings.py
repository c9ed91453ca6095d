"""Benchmarks behind ``airsar bench``: they print medians, never assert (the machine is noisy)."""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import threading
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import planners
import responders
from airsar_marl import (
    DEFAULT_SENSOR,
    DRONE,
    Sensor,
    load_map,
    make_scenario,
    parallel_env,
    responder_name,
    scenario_from_graph,
    square_grid,
)
from planners.pomcp import EXPLORATION

#: the camera of the benchmarks' camera cases: line of sight within 8 cells, a
#: responder seen with probability 0.9, the survivor confirmed within 2
BENCH_CAMERA = Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2)

@dataclass(frozen=True)
class Timing:
    """Median and spread of repeated wall-clock measurements, in milliseconds."""

    median_ms: float
    min_ms: float
    max_ms: float
    repeats: int

    @classmethod
    def of(cls, fn: Callable[[], object], repeats: int) -> Timing:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append((time.perf_counter() - start) * 1000)
        return cls(statistics.median(times), min(times), max(times), repeats)


def _peak_mib(fn: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def bench_map(spec: str, repeats: int = 5) -> dict[str, object]:
    """Median load, scenario and table-building times of one preset or map file."""
    load = Timing.of(lambda: load_map(spec), repeats) if os.path.exists(spec) else None
    scenario_ms, tables_ms = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        sc = make_scenario(spec)
        middle = time.perf_counter()
        _ = sc.tables
        scenario_ms.append((middle - start) * 1000)
        tables_ms.append((time.perf_counter() - middle) * 1000)
    peak = _peak_mib(lambda: make_scenario(spec).tables)
    return {
        "case": os.path.basename(spec),
        "nodes": sc.tables.n_nodes,
        "targets": len(sc.targets),
        "load_ms": None if load is None else round(load.median_ms, 2),
        "scenario_ms": round(statistics.median(scenario_ms), 2),
        "tables_ms": round(statistics.median(tables_ms), 2),
        "tables_mib": round(sc.tables.nbytes() / 2**20, 2),
        "peak_python_mib": round(peak, 1),
        "repeats": repeats,
    }


def bench_responders(spec: str, repeats: int = 5) -> list[dict[str, object]]:
    """Compile time and table size of every responder model on one scenario (tables of a
    fresh model each run, so nothing is cached)."""
    sc = make_scenario(spec)
    _ = sc.tables
    configs = [{"model": name} for name in responders.MODELS]
    configs.insert(2, {"model": "noisy_rational", "gamma": 0.1})
    rows = []
    for cfg in configs:
        timing = Timing.of(lambda cfg=cfg: responders.from_config(cfg).compile(sc), repeats)
        compiled = responders.from_config(cfg).compile(sc)
        params = {k: v for k, v in cfg.items() if k != "model"}
        label = cfg["model"] + "".join(f" {k}={v}" for k, v in params.items())
        rows.append({"case": f"{sc.name}: {label}", "model": cfg["model"], "params": params,
                     "modes": compiled.n_modes, "slots": compiled.n_slots,
                     "compile_ms": round(timing.median_ms, 2),
                     "tables_mib": round(compiled.nbytes() / 2**20, 2), "repeats": repeats})
    return rows


def bench_replanning(side: int = 100, marks: int = 8) -> list[dict[str, object]]:
    """What a new mark costs on a ``side`` x ``side`` open grid (10,000 cells by default):
    the responders' view of the scenario that avoids the marks so far, the goal seeker's
    tables compiled on it, and the drone's filter model with them (its step table); each
    median over ``marks`` marks added one by one at random free cells."""
    from planners import make_belief

    sc = scenario_from_graph(square_grid(side, side), seed=1, name=f"grid{side}")
    fm = make_belief("cF", sc, ["goal_seeker"]).fm
    rng = np.random.default_rng(0)
    taken = {sc.drone_start, *sc.responder_starts, *sc.targets}
    free = [n for n in sc.tables.nodes if n not in taken]
    parts: dict[str, list[float]] = {"view": [], "responder model": [], "filter model": []}
    marked: list = []
    for _ in range(marks):
        marked.append(free[int(rng.integers(len(free)))])
        start = time.perf_counter()
        view = sc.avoiding(marked)
        after_view = time.perf_counter()
        responders.make("goal_seeker").compile(view)
        after_model = time.perf_counter()
        _ = fm.with_marks(frozenset(sc.tables.index[m] for m in marked)).model
        done = time.perf_counter()
        parts["view"].append(after_view - start)
        parts["responder model"].append(after_model - after_view)
        parts["filter model"].append(done - after_model)
    rows = [{"case": f"{sc.name} ({sc.tables.n_nodes} cells): {name}",
             "median_ms": round(1000 * statistics.median(values), 2), "marks": marks}
            for name, values in parts.items()]
    total = [sum(v) for v in zip(*parts.values(), strict=True)]
    rows.append({"case": f"{sc.name} ({sc.tables.n_nodes} cells): a mark in all",
                 "median_ms": round(1000 * statistics.median(total), 2), "marks": marks})
    return rows


def bench_visibility(side: int = 100, radius: float = 10.0, repeats: int = 3,
                     maps: tuple[str, ...] = ()) -> list[dict[str, object]]:
    """Line of sight precomputed for every cell within ``radius``: on a ``side`` x ``side``
    open grid (10,000 cells by default) and on each map file of ``maps``; medians of
    ``repeats`` runs (each on fresh tables, so never from the cache), compiled before the
    first."""
    from airsar_marl.graphs import grid_from_mask
    from airsar_marl.maps import load_map
    from airsar_marl.tables import GraphTables
    from airsar_marl.visibility import line_of_sight

    worlds = [(f"open grid {side}x{side}", grid_from_mask(np.ones((side, side), dtype=bool)))]
    worlds += [(os.path.basename(path), load_map(path)) for path in maps]
    out = []
    for name, graph in worlds:
        line_of_sight(GraphTables(graph), 1)  # compiled, or read from numba's cache
        times = []
        for _ in range(repeats):
            tables = GraphTables(graph)
            start = time.perf_counter()
            vis = line_of_sight(tables, radius)
            times.append(time.perf_counter() - start)
        out.append({"case": f"{name} ({tables.n_nodes} cells), radius {radius:g}",
                    "median_s": round(statistics.median(times), 3),
                    "cells_in_view": round(len(vis.seen) / tables.n_nodes, 1),
                    "repeats": repeats})
    return out


def random64_six_targets(seed: int = 0):
    """``random64`` with one candidate per room (6), the setting of the beliefs benchmark."""
    base = make_scenario("random64", seed=seed)
    return scenario_from_graph(base.graph, drone_start=base.drone_start,
                               responder_starts=base.responder_starts, targets="per_room",
                               max_steps=base.max_steps, seed=seed, name="random64-6")


def _episode_observations(scenario, model, n_responders: int, seed: int, steps: int,
                          sensor: Sensor = DEFAULT_SENSOR):
    """(action, drone observation) pairs of one episode: a random drone, responders by
    ``model``; only the observations a belief would be updated with."""
    env = parallel_env(scenario=scenario, n_responders=n_responders, max_cycles=steps,
                       sensor=sensor)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    policies = [responders.ResponderPolicy(model, scenario) for _ in range(n_responders)]
    for r, policy in enumerate(policies):
        policy.reset(obs[responder_name(r)], rng)
    out = []
    while env.agents:
        action = int(rng.choice(np.flatnonzero(obs[DRONE]["action_mask"])))
        actions = {DRONE: action}
        for r, policy in enumerate(policies):
            actions[responder_name(r)] = policy.act(obs[responder_name(r)], rng)
        obs, *_ = env.step(actions)
        out.append((action, obs[DRONE]["observation"].copy()))
    return out


def bench_beliefs(episodes: int = 3, steps: int = 100) -> list[dict[str, object]]:
    """Median time of one belief update on random64 with 6 targets, over every step of
    ``episodes`` episodes (a random drone; goal-seeker responders), with the range-0 sensor
    and with the camera (:data:`BENCH_CAMERA`), and of the recogniser."""
    sc = random64_six_targets()
    model = responders.make("goal_seeker")
    rows = []
    cases = [("cF", 1, {}, DEFAULT_SENSOR), ("cF", 2, {}, DEFAULT_SENSOR),
             ("cF", 3, {}, DEFAULT_SENSOR), ("aF", 1, {}, DEFAULT_SENSOR),
             ("aF", 3, {}, DEFAULT_SENSOR), ("particles", 1, {"n_particles": 1000}, DEFAULT_SENSOR),
             ("cF", 1, {}, BENCH_CAMERA), ("cF", 3, {}, BENCH_CAMERA),
             ("particles", 1, {"n_particles": 1000}, BENCH_CAMERA)]
    traces = {(n, sensor): [_episode_observations(sc, model, n, seed, steps, sensor)
                            for seed in range(episodes)]
              for _, n, _, sensor in cases}
    warm = planners.make_belief("cF", sc, [model])  # compile the kernels outside the timing
    warm.update(*traces[1, DEFAULT_SENSOR][0][0])
    for name, n, params, sensor in cases:
        times, support = [], []
        for trace in traces[n, sensor]:
            belief = planners.make_belief(name, sc, [model] * n, sensor=sensor, **params)
            for action, obs in trace:
                start = time.perf_counter()
                belief.update(action, obs)
                times.append((time.perf_counter() - start) * 1000)
                if hasattr(belief, "factors"):
                    support.append(sum(len(f.codes) for f in belief.factors))
        camera = ", camera" if sensor == BENCH_CAMERA else ""
        rows.append({"case": f"{name} update, {n} responder(s){camera}", "belief": name,
                     "responders": n, "median_ms": round(statistics.median(times), 4),
                     "p90_ms": round(float(np.percentile(times, 90)), 4),
                     "updates": len(times),
                     "mean_support": round(float(np.mean(support)), 1) if support else None})
    recognizer = planners.CostGoalRecognizer(sc)
    tb = sc.tables
    path = [tb.index[sc.responder_starts[0]], tb.index[sc.targets[0]]]
    timing = Timing.of(lambda: recognizer.posterior_weights(path), 200)
    rows.append({"case": "cost-based recogniser posterior", "belief": "recogniser",
                 "responders": 1, "median_ms": round(timing.median_ms, 4),
                 "p90_ms": None, "updates": 200, "mean_support": None})
    return rows


def _planner_decisions(scenario, config: dict, n_responders: int, episodes: int,
                       max_decisions: int, seed: int = 0) -> tuple[list[float], list[int], int]:
    """Wall-clock ms and simulated steps of every ``act`` of a POMCP drone over a few episodes
    (goal-seeker responders, at most ``max_decisions`` steps each), and the trees' bytes."""
    from evaluation.running.episode import run_episode
    from evaluation.specification.seeds import episode_seed
    from planners.pomcp import POMCPPlanner

    planner = POMCPPlanner(**config)
    times: list[float] = []
    steps: list[int] = []
    act = planner.act

    def counted_act(observation):  # an on_step hook would move the belief update out of act
        action = act(observation)
        steps.append(planner.info["simulated_steps"])
        return action

    planner.act = counted_act
    for e in range(episodes):
        result = run_episode(scenario, planner, ["goal_seeker"] * n_responders,
                             seed=episode_seed(seed, e),
                             max_steps=min(max_decisions, scenario.max_steps))
        times += result.step_ms
    return times, steps, planner.tree_nbytes()


#: The planner benchmark's cases: (label, scenario, responders, POMCP parameters)
PLANNER_CASES = [
    ("small 1000 sims d14 dfES/rRS/cF", "small", 1,
     dict(simulations=1000, max_depth=14, rollout="rRS", belief="cF")),
    ("large 1000 sims d40 dfES/dpRS/cF", "large", 1,
     dict(simulations=1000, max_depth=40, rollout="dpRS", belief="cF")),
    *[(f"building 100 sims {strategy}/dpRS/bRA/aF", "building", 1,
       dict(simulations=100, max_depth=60, exploration=strategy, rollout="dpRS", belief="aF"))
      for strategy in EXPLORATION],
    *[(f"random64 1000 sims d200 stRS/bRA/cF, {n} resp.", "random64", n,
       dict(simulations=1000, max_depth=200, rollout="stRS", belief="cF")) for n in (1, 3)],
]


def bench_planner(episodes: int = 30, max_decisions: int = 30) -> list[dict[str, object]]:
    """Medians over every decision of each case: ms per decision (the belief update
    included), simulations/s end to end, and ns per simulated step (tree and rollout)."""
    scenarios = {name: make_scenario(name) for name in {c[1] for c in PLANNER_CASES}}
    _planner_decisions(scenarios["small"], dict(simulations=10), 1, 1, 2)  # load the kernels
    rows = []
    for label, name, n, config in PLANNER_CASES:
        times, steps, tree_bytes = _planner_decisions(scenarios[name], config, n, episodes,
                                                      max_decisions)
        ms = statistics.median(times)
        per_step = [t * 1e6 / s for t, s in zip(times, steps, strict=True) if s > 0]
        rows.append({"case": label, "ms_per_decision": round(ms, 3),
                     "sims_per_s": round(config["simulations"] / ms * 1000, 0),
                     "ns_per_step": round(statistics.median(per_step), 1) if per_step else None,
                     "steps_per_sim": round(statistics.median(steps) / config["simulations"],
                                            1),
                     "decisions": len(times), "tree_mib": round(tree_bytes / 2**20, 1)})
    return rows


#: The drone-policy cases of the planner benchmark: (policy entry, scenario, sensor). Map
#: files are benchmark maps, relative to
#: :func:`evaluation.specification.scenarios.benchmark_maps_dir` (ht_chantry: 7,461 cells;
#: the warehouse: 5,699).
DRONE_CASES = [
    *[({"name": "recommended"}, name, DEFAULT_SENSOR)
      for name in ("small", "large", "building", "random64")],
    *[({"name": "watch"}, name, DEFAULT_SENSOR)
      for name in ("small", "large", "building", "random64")],
    *[({"name": policy}, path, sensor) for sensor in (DEFAULT_SENSOR, BENCH_CAMERA)
      for policy in ("recommended", "watch")
      for path in ("dao2-buildings/ht_chantry.map", "warehouse/warehouse-10-20-10-2-1.map")],
]


def bench_drones(episodes: int = 3, max_decisions: int = 100) -> tuple[list[dict[str, object]],
                                                                       list[str]]:
    """Median and 90th percentile ms per step of each drone-policy case (the belief update and
    the decision), after one untimed episode; and the cases skipped (maps not found)."""
    from evaluation.running.episode import run_episode
    from evaluation.specification.scenarios import benchmark_maps_dir, load_scenario, scenario_entry
    from evaluation.specification.seeds import episode_seed

    rows, skipped = [], []
    for entry, spec, sensor in DRONE_CASES:
        path = benchmark_maps_dir() / spec
        if spec.endswith(".map") and not path.is_file():
            skipped.append(f"{entry['name']} on {spec}: no map at {path}")
            continue
        scenario = load_scenario(scenario_entry(str(path) if spec.endswith(".map") else spec))
        policy = planners.policy_from_entry(entry)
        limit = min(max_decisions, scenario.max_steps)
        run_episode(scenario, policy, ["goal_seeker"], seed=1, max_steps=min(limit, 3),
                    sensor=sensor)
        times: list[float] = []
        for e in range(episodes):
            times += run_episode(scenario, policy, ["goal_seeker"], seed=episode_seed(0, e),
                                 max_steps=limit, sensor=sensor).step_ms
        camera = ", camera" if sensor == BENCH_CAMERA else ""
        rows.append({"case": f"{entry['name']} on {Path(spec).stem}{camera}",
                     "nodes": scenario.tables.n_nodes,
                     "median_ms": round(statistics.median(times), 2),
                     "p90_ms": round(float(np.percentile(times, 90)), 2),
                     "steps": len(times)})
    return rows, skipped


#: The fleet cases of the planner benchmark: (fleet policy entry, scenario, drones,
#: responders).
FLEET_CASES = [({"name": "coordinated"}, name, drones, team)
               for name in ("small", "large", "building", "random64")
               for drones, team in ((2, 1), (4, 1), (2, 3))]


def bench_fleets(episodes: int = 3, max_decisions: int = 100) -> list[dict[str, object]]:
    """Median and 90th percentile ms per step of each fleet case (every drone's belief
    update and decision), and the median per drone, after one untimed episode."""
    from evaluation.running.fleet_episode import run_fleet_episode
    from evaluation.specification.seeds import episode_seed
    from planners.fleet import fleet_from_entry

    rows = []
    for entry, name, drones, team in FLEET_CASES:
        scenario = make_scenario(name)
        fleet = fleet_from_entry(entry)
        limit = min(max_decisions, scenario.max_steps)
        responders = ["goal_seeker"] * team
        run_fleet_episode(scenario, fleet, responders, seed=1, n_drones=drones,
                          max_steps=min(limit, 3))
        times: list[float] = []
        for e in range(episodes):
            times += run_fleet_episode(scenario, fleet, responders, seed=episode_seed(0, e),
                                       n_drones=drones, max_steps=limit).step_ms
        median = statistics.median(times)
        rows.append({"case": f"{entry['name']} x{drones} on {name}, {team} responder(s)",
                     "nodes": scenario.tables.n_nodes, "median_ms": round(median, 2),
                     "p90_ms": round(float(np.percentile(times, 90)), 2),
                     "per_drone_ms": round(median / drones, 2), "steps": len(times)})
    return rows


def compile_times() -> dict[str, float]:
    """Seconds to the first POMCP decision in a fresh process: with an empty numba cache
    (cold) and with the cache that run leaves (warm)."""
    import subprocess
    import sys
    import tempfile

    probe = ("import time, numpy as np; t = time.perf_counter();"
             "from airsar_marl import make_scenario; from planners.pomcp import POMCPPlanner;"
             "from planners.drone_policy import EpisodeSetup; sc = make_scenario('small');"
             "p = POMCPPlanner(simulations=10, exploration='chES'); "
             "p.reset(EpisodeSetup(sc, ('goal_seeker',)));"
             "p.act(np.array([12, -1, -1])); print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold", "warm"):
            done = subprocess.run([sys.executable, "-c", probe], env=env, check=True,
                                  capture_output=True, text=True)
            out[label] = round(float(done.stdout.strip().splitlines()[-1]), 3)
    return out


def bench_sweep(episodes: int = 200, simulations: int = 1000) -> list[dict[str, object]]:
    """Episodes per second of one fixed sweep (small, POMCP dfES) serially and on 2 local
    processes; wall-clock time includes starting the workers."""
    from evaluation.results.store import ResultsStore
    from evaluation.running.runner import run_experiment
    from evaluation.specification.experiment import Experiment

    experiment = Experiment.from_dict({
        "name": "bench-sweep", "seed": 0, "trials": episodes, "scenarios": ["small"],
        "responders": ["goal_seeker"],
        "policies": [{"name": "pomcp", "simulations": simulations}]})
    rows = []
    for label, backend, workers in (("1 worker (serial)", "serial", 1),
                                    ("2 local workers", "local", 2)):
        with ResultsStore(":memory:") as store:
            start = time.perf_counter()
            run_experiment(experiment, store, backend=backend, workers=workers)
            seconds = time.perf_counter() - start
        rows.append({"case": label, "episodes": episodes, "seconds": round(seconds, 3),
                     "episodes_per_s": round(episodes / seconds, 2)})
    rows[1]["speedup"] = round(rows[0]["seconds"] / rows[1]["seconds"], 2)
    rows[0]["speedup"] = 1.0
    return rows


def bench_pomdp_py(episodes: int = 3, max_decisions: int = 16) -> list[dict[str, object]]:
    """``small`` with 1000 simulations, depth 14, random rollouts: our planner and
    pomdp_py's POMCP on the same generative model, timed per decision the same way."""
    from evaluation.bench.pomdp_py_baseline import PomdpPyPOMCP
    from evaluation.running.episode import run_episode
    from evaluation.specification.seeds import episode_seed
    from planners.pomcp import POMCPPlanner

    sc = make_scenario("small")
    rows = []
    for label, policy in (("airsar POMCP", POMCPPlanner(simulations=1000, max_depth=14)),
                          ("pomdp_py POMCP", PomdpPyPOMCP(simulations=1000, max_depth=14))):
        run_episode(sc, policy, ["goal_seeker"], seed=1, max_steps=1)  # compile, warm up
        times: list[float] = []
        for e in range(episodes):
            times += run_episode(sc, policy, ["goal_seeker"], seed=episode_seed(0, e),
                                 max_steps=max_decisions).step_ms
        ms = statistics.median(times)
        rows.append({"case": f"small 1000 sims d14 rRS: {label}", "ms_per_decision":
                     round(ms, 3), "sims_per_s": round(1000 / ms * 1000, 0),
                     "decisions": len(times)})
    rows[0]["speedup"] = round(rows[1]["ms_per_decision"] / rows[0]["ms_per_decision"], 1)
    return rows


#: the solver benchmark's cases: (label, scenario, connectivity, the goal seeker's p_still,
#: time budget s)
SOLVER_CASES = [("small 4-connected, p_still 0.5", "small", 4, 0.5, 300.0),
                ("small 4-connected, p_still 0", "small", 4, 0.0, 300.0),
                ("small 4-connected, p_still 0.8", "small", 4, 0.8, 300.0),
                ("small 8-connected, p_still 0.5", "small", 8, 0.5, 600.0),
                ("building, p_still 0.5", "building", 4, 0.5, 600.0),
                ("large, p_still 0.5", "large", 4, 0.5, 600.0)]


def bench_solver(cases: list[str] | None = None) -> list[dict[str, object]]:
    """Certified bounds as ``airsar solve`` gives them: value, bounds and their gap (relative
    to the upper bound too), what gives the upper bound (the search, or a bound policy's exact
    value), success, belief nodes, the search's seconds and all seconds per case (``cases``:
    labels to run, default all); the exact cases stop when solved, the others at their budget
    (the bound policies valued beside the search, or after it with a fifth of the budget on
    one core), or the search earlier where the graph reaches the 16 GiB it is given
    (``stopped`` says so)."""
    from evaluation.results.certified_bounds import certified_bounds

    rows = []
    for label, scenario, connectivity, p_still, budget in SOLVER_CASES:
        if cases is not None and label not in cases:
            continue
        sc = make_scenario(scenario, connectivity=connectivity)
        bounds = certified_bounds(sc, [{"model": "goal_seeker", "p_still": p_still}],
                                  time_budget_s=budget, memory_gib=16.0)
        result, upper_from = bounds.result, bounds.upper_from
        search_seconds = bounds.search_seconds
        del bounds  # and its graph: the next case's search needs the memory
        rows.append({"case": label, "value": result.value, "lower": result.lower,
                     "upper": result.upper, "gap": result.upper - result.lower,
                     "relative_gap": (result.upper - result.lower) / result.upper,
                     "upper_from": upper_from,
                     "success_prob": result.success_prob, "exact": result.exact,
                     "nodes": result.nodes, "search_seconds": round(search_seconds, 2),
                     "seconds": round(result.seconds, 2), "budget_s": budget,
                     "stopped": result.stopped})
    return rows


#: ``bench play`` cases: (label, scenario, the drone's policy entry).
PLAY_CASES = (
    ("building, recommended", "building", {"name": "recommended"}),
    ("random64, recommended", "random64", {"name": "recommended"}),
    ("large, POMCP 1000 sims", "large", {"name": "pomcp", "simulations": 1000}),
)


def bench_play(episodes: int = 5) -> list[dict[str, object]]:
    """What a person waits for in ``airsar play``: from sending a move over the WebSocket to
    the next step's picture (the drone's next decision and the stored row included), on a
    real server, with a scripted person who stays."""
    from websockets.sync.client import connect  # the play extra

    from evaluation.people.server import PlayServer, address, listen, uvicorn_server
    from evaluation.people.session import PlaySettings

    rows = []
    for label, scenario, policy in PLAY_CASES:
        with tempfile.TemporaryDirectory() as tmp:
            settings = PlaySettings(scenario=scenario, policy=policy, participant="bench",
                                    step_time_limit_s=600)
            server = uvicorn_server(PlayServer(settings, Path(tmp) / "bench.sqlite"))
            sock = listen("127.0.0.1", 0)
            thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]},
                                      daemon=True)
            thread.start()
            waits: list[float] = []
            try:
                with connect(address(sock).replace("http", "ws") + "ws",
                             open_timeout=30) as ws:
                    ws.recv(timeout=30)
                    for _ in range(episodes):
                        ws.send(json.dumps({"type": "start"}))
                        ws.recv(timeout=60)  # the map
                        state = json.loads(ws.recv(timeout=60))
                        while state["type"] == "state":
                            start = time.perf_counter()
                            ws.send(json.dumps({"type": "move", "step": state["step"],
                                                "action": "stay"}))
                            state = json.loads(ws.recv(timeout=60))
                            waits.append((time.perf_counter() - start) * 1000)
            finally:
                server.should_exit = True
                thread.join(timeout=30)
        rows.append({"case": label, "steps": len(waits),
                     "median_ms": statistics.median(waits),
                     "p90_ms": float(np.percentile(waits, 90)), "max_ms": max(waits)})
    return rows
