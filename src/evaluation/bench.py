"""Benchmarks behind ``airsar bench``: they print medians, never assert (the machine is noisy)."""

from __future__ import annotations

import os
import statistics
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass

import responders
from airsar_marl import load_map, make_scenario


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
