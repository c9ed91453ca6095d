"""Short labels of drone-policy entries, as tables, figures, replays and summaries print
them: each policy's configuration labels itself (:meth:`planners.PolicyConfig.label`), with
the parameters that differ between the configurations shown together."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from airsar_marl.plugins import PluginError
from planners.fleet import is_fleet_entry
from planners.policies.registry import policy_config
from planners.policy_config import PolicyConfig


def entry_config(spec: Mapping[str, Any]) -> PolicyConfig:
    """An entry's configuration; a slot no policy plays (``human``: a person flew the drone)
    has none, and is labelled by its name and parameters."""
    try:
        return policy_config(spec)
    except PluginError:
        return PolicyConfig()


def _parts(spec: Mapping[str, Any]) -> tuple[str, dict[str, Any], PolicyConfig]:
    """An entry's name, the parameters it gives and its configuration."""
    return spec["name"], {k: v for k, v in spec.items() if k != "name"}, entry_config(spec)


def policy_labels(frame: pd.DataFrame) -> pd.Series:
    """A short, unique label for each row's drone policy: its configuration's label with
    whatever differs between that policy's configurations in ``frame`` (for POMCP, its
    strategy and budget, then ``dpRS aF`` or ``max_depth=20`` where those differ); the drones
    an experiment trained share ``learned (trained)``, as a planner's configurations share a
    label across assumed models. The full configuration stays in the ``policy`` column."""
    specs = {label: json.loads(text)["policy"]
             for label, text in zip(frame["policy"], frame["config"], strict=True)}
    fleets = {label: entry_label(spec) for label, spec in specs.items() if is_fleet_entry(spec)}
    parts = {label: _parts(spec) for label, spec in specs.items() if label not in fleets}
    values: dict[type, list[dict[str, Any]]] = {}
    for _, _, config in parts.values():
        values.setdefault(type(config), []).append(dataclasses.asdict(config))
    varying = {cls: [f.name for f in dataclasses.fields(cls) if f.name not in cls.labelled
                     and len({repr(v[f.name]) for v in rows}) > 1]
               for cls, rows in values.items()}
    short = {label: config.label(name, given, varying[type(config)])
             for label, (name, given, config) in parts.items()}
    short.update(fleets)
    seen: dict[str, int] = {}
    for label in sorted(short):  # two configurations never share a label ...
        if label in parts and parts[label][2].shares_label:
            continue  # ... but those that share one (the drones an experiment trained)
        name = short[label]
        seen[name] = seen.get(name, 0) + 1
        if seen[name] > 1:
            short[label] = f"{name} #{seen[name]}"
    labels = frame["policy"].map(short)
    if "drones" in frame and "share" in frame:  # a fleet's: its size too
        fleets = frame["share"] != "-"
        labels = labels.where(~fleets, labels + " ×" + frame["drones"].astype(str) +
                              np.where(frame["share"] == "none", " alone", ""))
    return labels


def entry_label(spec: Mapping[str, Any], varying: Sequence[str] = ()) -> str:
    """One policy entry's short label (``lookahead depth=2``, ``chES 1000``), with the
    parameters named in ``varying`` where its policy labels by them. A fleet policy's is
    its name and its drones' label (``coordinated watch``)."""
    if is_fleet_entry(spec):
        return " ".join([spec["name"], *([entry_label(spec["drone"])] if "drone" in spec
                                         else [])])
    name, given, config = _parts(spec)
    return config.label(name, given, varying)
