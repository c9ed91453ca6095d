"""A trained drone on disk: a folder with the network (``model.zip``, Stable-Baselines3's
format) and ``config.json``, the training configuration and what the model was trained for
(scenario, team, sensor, feature set, assumed models), which is checked before it plays."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from airsar_marl import Scenario, Sensor

#: the files of a trained drone's folder
MODEL_FILE, CONFIG_FILE = "model.zip", "config.json"
#: the folder of the models shipped with the package, one subfolder per scenario
SHIPPED_MODELS = resources.files("planners.learned") / "models"
#: what ``pip install`` must add for a learned drone to play or train
LEARN_EXTRA = "pip install 'airsar-marl[learn]'"


def scenario_signature(scenario: Scenario) -> dict[str, Any]:
    """What a model is tied to in a scenario: its name, size, start, candidates and step
    limit, and a digest of its graph (node indices and edges)."""
    tb = scenario.tables
    edges = sorted((min(tb.index[a], tb.index[b]), max(tb.index[a], tb.index[b]))
                   for a, b in scenario.graph.edges)
    digest = hashlib.sha256(json.dumps([tb.n_nodes, edges]).encode()).hexdigest()[:16]
    return {"name": scenario.name, "nodes": tb.n_nodes, "candidates": len(tb.targets),
            "drone_start": int(tb.index[scenario.drone_start]),
            "targets": [int(tb.index[t]) for t in scenario.targets],
            "max_steps": scenario.max_steps, "graph": digest}


def episode_signature(scenario: Scenario, n_responders: int, sensor: Sensor,
                      feature_set: str) -> dict[str, Any]:
    """Everything a model must have been trained for to play an episode."""
    return {"scenario": scenario_signature(scenario), "n_responders": int(n_responders),
            "sensor_range": sensor.range, "detection_prob": sensor.detection_prob,
            "sensor": sensor.other_fields(), "features": feature_set}


def mismatch(trained: dict[str, Any], wanted: dict[str, Any]) -> str | None:
    """Why a model trained for ``trained`` cannot play ``wanted`` (None when it can)."""
    ts, ws = trained["scenario"], wanted["scenario"]
    if ts != ws:
        def show(s: dict) -> str:
            return f"{s['name']!r} ({s['nodes']} nodes, {s['candidates']} candidates, " \
                   f"{s['max_steps']} steps)"
        if ts["name"] != ws["name"]:
            return f"it was trained for scenario {show(ts)}, not {show(ws)}"
        return f"it was trained for scenario {show(ts)}, not for this world of the same " \
               f"name: {_world_difference(ts, ws)}"
    if trained["n_responders"] != wanted["n_responders"]:
        return f"it was trained for a team of {trained['n_responders']}, not " \
               f"{wanted['n_responders']}"
    for key, what in (("sensor_range", "sensor range"), ("detection_prob", "detection "
                                                                            "probability")):
        if trained[key] != wanted[key]:
            return f"it was trained with {what} {trained[key]}, not {wanted[key]}"
    if trained.get("sensor", {}) != wanted.get("sensor", {}):
        return f"it was trained with the sensor's {trained.get('sensor') or 'defaults'}, " \
               f"not {wanted.get('sensor') or 'the defaults'}"
    if trained["features"] != wanted["features"]:
        return f"it was trained on the {trained['features']!r} features, not " \
               f"{wanted['features']!r}"
    return None


def _world_difference(trained: dict[str, Any], wanted: dict[str, Any]) -> str:
    """What differs between two scenario signatures of the same name, in words."""
    parts = [f"{trained[key]} {what} in training, {wanted[key]} here" for key, what in
             (("nodes", "nodes"), ("candidates", "candidates"), ("max_steps", "steps"))
             if trained[key] != wanted[key]]
    if trained["drone_start"] != wanted["drone_start"]:
        parts.append("another drone start")
    if trained["targets"] != wanted["targets"] and trained["candidates"] == wanted["candidates"]:
        parts.append("other candidate nodes")
    if trained["graph"] != wanted["graph"] and trained["nodes"] == wanted["nodes"]:
        parts.append("the same nodes joined by other edges (as on a grid of another "
                     "connectivity)")
    return "; ".join(parts) or "another graph"


@dataclass(frozen=True)
class ModelFolder:
    """A trained drone's folder and its configuration (``config["trained_for"]``: the
    :func:`episode_signature` it was trained for; ``config["assumed"]``: the models its
    filter assumes; ``config["features"]``: its feature set)."""

    path: Path
    config: dict[str, Any]

    @classmethod
    def open(cls, path: str | Path) -> ModelFolder:
        """The folder at ``path`` (or the folder of a ``model.zip`` given directly)."""
        folder = Path(path)
        if folder.name == MODEL_FILE:
            folder = folder.parent
        if not folder.is_dir():
            raise ValueError(f"learned drone: no model folder at {str(path)!r} (airsar train "
                             "--out DIR writes one)")
        for name in (MODEL_FILE, CONFIG_FILE):
            if not (folder / name).is_file():
                raise ValueError(f"learned drone: {folder} has no {name}; it is not a model "
                                 "folder written by airsar train")
        try:
            config = json.loads((folder / CONFIG_FILE).read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"learned drone: {folder / CONFIG_FILE} is not valid JSON: "
                             f"{exc}") from None
        missing = [k for k in ("trained_for", "assumed", "features") if k not in config]
        if missing:
            raise ValueError(f"learned drone: {folder / CONFIG_FILE} lacks "
                             f"{', '.join(missing)}")
        return cls(folder, config)

    @classmethod
    def shipped(cls, scenario_name: str) -> ModelFolder:
        """The model shipped for a preset."""
        folder = SHIPPED_MODELS / scenario_name
        if not folder.is_dir():
            have = sorted(p.name for p in SHIPPED_MODELS.iterdir() if p.is_dir()) \
                if SHIPPED_MODELS.is_dir() else []
            raise ValueError(f"learned drone: no model is shipped for scenario "
                             f"{scenario_name!r} (shipped: {', '.join(have) or 'none'}); "
                             "train one with airsar train and give its folder (--model)")
        return cls.open(Path(str(folder)))

    def load(self):
        """The trained network (sb3-contrib's ``MaskablePPO``), on the CPU."""
        try:
            from sb3_contrib import MaskablePPO
        except ImportError:
            raise ImportError(f"the learned drone needs Stable-Baselines3 and sb3-contrib: "
                              f"{LEARN_EXTRA}") from None
        return MaskablePPO.load(self.path / MODEL_FILE, device="cpu")
