"""Short labels of drone-policy entries, as tables, figures, replays and summaries print
them: a policy's name with its parameters, POMCP's by its exploration strategy and budget."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from planners.pomcp import POMCPConfig


def pomcp_config(policy: Mapping[str, Any]) -> POMCPConfig:
    """A POMCP policy entry's configuration, its defaults filled in."""
    return POMCPConfig(**{k: v for k, v in policy.items() if k != "name"})


#: POMCP parameters whose value alone names them in a short label (others read "key=value")
_SELF_NAMING = ("entropy", "rollout", "rollout_action", "belief", "objective", "leaf")


def policy_labels(frame: pd.DataFrame) -> pd.Series:
    """A short, unique label for each row's drone policy: a baseline's name (with its
    parameters, e.g. ``lookahead depth=2``); for POMCP its
    exploration strategy and budget (``chES 1000``, or ``chES 10ms`` with a time budget), then
    whatever else differs between the POMCP configurations in ``frame`` (``dfES 1000 dpRS
    aF``, ``dfES 1000 max_depth=20``); the drones an experiment trained share ``learned
    (trained)``, as a planner's configurations share a label across assumed models. The full
    configuration stays in the ``policy`` column."""
    specs = {label: json.loads(text)["policy"]
             for label, text in zip(frame["policy"], frame["config"], strict=True)}
    pomcp = [dataclasses.asdict(pomcp_config(spec)) for spec in specs.values()
             if spec["name"] == "pomcp"]
    varying = [f.name for f in dataclasses.fields(POMCPConfig)
               if f.name not in ("exploration", "simulations", "time_budget_ms")
               and len({repr(c[f.name]) for c in pomcp}) > 1]
    short = {label: entry_label(spec, varying) for label, spec in specs.items()}
    seen: dict[str, int] = {}
    for label in sorted(short):  # two configurations never share a label ...
        if specs[label].get("trained"):
            continue  # ... but the drones an experiment trained, one per assumed model
        name = short[label]
        seen[name] = seen.get(name, 0) + 1
        if seen[name] > 1:
            short[label] = f"{name} #{seen[name]}"
    return frame["policy"].map(short)


def entry_label(spec: Mapping[str, Any], varying: Sequence[str] = ()) -> str:
    """One policy entry's short label: a policy's name with its parameters (``lookahead
    depth=2``); POMCP's exploration strategy and budget (``chES 1000``, ``chES 10ms``), then
    the POMCP parameters named in ``varying``."""
    if spec.get("trained"):  # a drone the experiment trained: its folder is no parameter
        spec = {**{k: v for k, v in spec.items() if k not in ("path", "trained")},
                "name": f"{spec['name']} (trained)"}
    if spec["name"] != "pomcp":
        return " ".join([spec["name"], *(f"{k}={_compact(v)}" for k, v in sorted(spec.items())
                                         if k != "name")])
    cfg = dataclasses.asdict(pomcp_config(spec))
    budget = f"{cfg['time_budget_ms']:g}ms" if cfg["time_budget_ms"] is not None else \
        str(cfg["simulations"])
    return " ".join([cfg["exploration"], budget,
                     *(str(cfg[k]) if k in _SELF_NAMING else f"{k}={_compact(cfg[k])}"
                       for k in varying)])


def _compact(value: Any) -> str:
    if isinstance(value, Mapping):
        return ",".join(f"{k}:{_compact(v)}" for k, v in value.items()) or "{}"
    if isinstance(value, list | tuple):
        return "+".join(_compact(v) for v in value)
    return str(value)
