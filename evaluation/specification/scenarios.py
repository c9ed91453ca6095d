"""Scenario entries of experiments and commands: ``{"preset": name, ...options}`` or
``{"map": absolute path, ...options}``, resolved from what a file or a command line says, and
the scenario each one builds (once per process)."""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from airsar_marl import PRESETS, Scenario, ScenarioWarning, make_scenario, resolve_scenario
from airsar_marl.presets import unknown_scenario

#: the environment variable naming the folder of the MovingAI benchmark maps
MAPS_ENV = "AIRSAR_MAPS"


def benchmark_maps_dir() -> Path:
    """Where the third-party benchmark maps are: ``$AIRSAR_MAPS``, or ``../shared/maps`` from
    here (beside a checkout). They are not part of the package."""
    return Path(os.environ.get(MAPS_ENV, os.path.join("..", "shared", "maps")))


class BenchmarkMapsMissing(ValueError):
    """The benchmark maps' folder is not there (they are not part of the package)."""


def resolve_scenario_entries(entry: str | Mapping[str, Any], base_dir: Path
                             ) -> list[dict[str, Any]]:
    """A scenario entry resolved, as :func:`resolve_scenario_entry` does; ``{"benchmark":
    PATTERN, ...options}`` gives every benchmark map whose path under
    :func:`benchmark_maps_dir` matches the glob ``PATTERN`` (``"**/*.map"``: all), each with
    the options, so an experiment runs on whatever maps the folder holds."""
    if not (isinstance(entry, Mapping) and "benchmark" in entry):
        return [resolve_scenario_entry(entry, base_dir)]
    options = {k: v for k, v in entry.items() if k != "benchmark"}
    folder = benchmark_maps_dir()
    if not folder.is_dir():
        raise BenchmarkMapsMissing(f"benchmark maps not found at {str(folder.resolve())!r}: "
                                   f"set {MAPS_ENV} to the folder of the MovingAI maps")
    found = sorted(folder.glob(str(entry["benchmark"])))
    found = [p for p in found if p.is_file()]
    if not found:
        raise ValueError(f"no benchmark map matches {entry['benchmark']!r} in "
                         f"{str(folder.resolve())!r}")
    return [{"map": str(p.resolve()), **options} for p in found]


def resolve_scenarios(entries: Sequence[str | Mapping[str, Any]], base_dir: Path
                      ) -> list[dict[str, Any]]:
    """Every entry resolved (:func:`resolve_scenario_entries`), in order. Where the
    benchmark maps are missing, their entries are left out with a :class:`ScenarioWarning`
    that says why, if any other entry remains; otherwise that is the error."""
    out, skipped, reason = [], [], None
    for i, entry in enumerate(entries):
        try:
            out += resolve_scenario_entries(entry, base_dir)
        except BenchmarkMapsMissing as exc:
            skipped.append(i)
            reason = exc
    if reason is not None:
        if not out:
            raise reason
        warnings.warn(f"scenarios {skipped} left out: {reason}", ScenarioWarning,
                      stacklevel=2)
    return out


def scenario_entry(name: str, **options: Any) -> dict[str, Any]:
    """The experiment entry of a scenario named on the command line (a preset or a map file,
    resolved as every command resolves it) with its options, e.g. ``connectivity``."""
    kind, resolved = resolve_scenario(name)
    return {kind: resolved, **options}


def resolve_scenario_entry(entry: str | Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    """A scenario entry as ``{"preset": name, ...options}`` or ``{"map": absolute path,
    ...options}``; raises ValueError for an unknown preset or a missing map file."""
    if isinstance(entry, str):
        kind, name = resolve_scenario(entry, base_dir)
        return {kind: name}
    spec = dict(entry)
    if ("preset" in spec) == ("map" in spec):
        raise ValueError("give exactly one of 'preset' or 'map'")
    if "preset" in spec:
        if spec["preset"] not in PRESETS:
            raise ValueError(unknown_scenario(str(spec["preset"])))
    else:
        path = base_dir / spec["map"]
        if not path.is_file():
            raise ValueError(f"map file {str(path.resolve())!r} does not exist")
        spec["map"] = str(path.resolve())
    return spec


_scenario_cache: dict[str, Scenario] = {}


def load_scenario(spec: Mapping[str, Any]) -> Scenario:
    """The scenario of a resolved entry, built once per process: validation builds it, and
    runners (forked workers included) reuse it with its graph tables."""
    key = json.dumps(spec, sort_keys=True)
    if key not in _scenario_cache:
        options = {k: v for k, v in spec.items() if k not in ("preset", "map")}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ScenarioWarning)  # reported once, by validation
            _scenario_cache[key] = make_scenario(spec.get("preset") or spec["map"], **options)
    return _scenario_cache[key]
