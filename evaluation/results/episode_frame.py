"""The store's frame with what every report reads of an episode's configuration: its drone
policy's parameters (the configuration's defaults filled in), whether the policy is
privileged, its short label, and the most steps an episode can take."""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from typing import Any

import pandas as pd

from evaluation.results.policy_labels import entry_config, policy_labels
from planners.fleet import is_fleet_entry
from planners.policies.registry import POLICIES


def with_policy_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """The store's frame plus the drone policy's parameters as columns (POMCP defaults filled
    in): policy_name, simulations, exploration, entropy, rollout, rollout_action, belief, and
    ``policy_label``, a short name for the policy (see :func:`policy_labels`); and
    ``step_limit``, the most steps an episode of the configuration can take."""
    out = frame.copy()
    rows = []
    for text in out["config"]:
        config = json.loads(text)
        policy = config["policy"]
        fleet = is_fleet_entry(policy)
        drone = policy.get("drone", {"name": policy["name"]}) if fleet else policy
        row: dict[str, Any] = {"policy_name": policy["name"], **_policy_flags(drone["name"]),
                               "step_limit": _step_limit(config)}
        if not fleet:
            row.update(entry_config(policy).report_columns())
        rows.append(row)
    extra = pd.DataFrame(rows, index=out.index)
    for column in ("simulations", "exploration", "entropy", "rollout", "rollout_action",
                   "belief"):
        if column not in extra:
            extra[column] = None
    out = pd.concat([out, extra], axis=1)
    out["policy_label"] = policy_labels(out)
    return out


def _step_limit(config: Mapping[str, Any]) -> float:
    """The most steps an episode of a stored configuration can take (inf where the
    configuration does not say its scenario)."""
    if config.get("max_steps"):
        return float(config["max_steps"])
    if "scenario" not in config:
        return float("inf")
    return float(_scenario_limit(json.dumps(config["scenario"], sort_keys=True)))


@functools.lru_cache(maxsize=256)
def _scenario_limit(spec: str) -> int:
    """The step limit of a scenario entry (JSON): the most steps an episode can take."""
    from evaluation.specification.scenarios import load_scenario

    return int(load_scenario(json.loads(spec)).max_steps)


def _policy_flags(name: str) -> dict[str, bool]:
    """Whether a policy is privileged (told what a real drone is not) and whether it reads its
    assumed models; a person flying the drone is neither."""
    try:
        cls = POLICIES.get_class(name)
    except ValueError:
        return {"privileged": False, "uses_assumed_models": False}
    return {"privileged": bool(cls.privileged),
            "uses_assumed_models": bool(cls.uses_assumed_models)}
