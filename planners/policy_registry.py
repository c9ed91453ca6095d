"""Drone policies by name: the recommended configuration, the POMCP planner, the lookahead and
the baselines."""

from __future__ import annotations

import inspect

from planners.baselines import BASELINES
from planners.drone_policy import DronePolicy
from planners.lookahead import Lookahead
from planners.pomcp import POMCPConfig, POMCPPlanner
from planners.recommended import Recommended

POLICIES: dict[str, type[DronePolicy]] = {"recommended": Recommended, "pomcp": POMCPPlanner,
                                          "lookahead": Lookahead, **BASELINES}


def policy_parameters(name: str) -> list[str]:
    """The parameters a policy takes by keyword (POMCP: every :class:`POMCPConfig` field)."""
    cls = POLICIES[name]
    if cls is POMCPPlanner:
        return [f.name for f in POMCPConfig.__dataclass_fields__.values()]
    return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]


def make_policy(name: str, **params: object) -> DronePolicy:
    """``make_policy("pomcp", simulations=1000, rollout="stRS")``, ``make_policy("lookahead",
    depth=2)``, ``make_policy("recommended")`` (the strongest configuration measured for the
    episode's scenario), or a baseline by name: ``sweep``, ``greedy``, ``follow``, ``oracle``
    (they take no parameters)."""
    try:
        cls = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown drone policy {name!r}; known: {', '.join(POLICIES)}") from None
    allowed = policy_parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown and not allowed:
        raise ValueError(f"drone policy {name!r} takes no parameters, got {unknown}")
    if unknown:
        raise ValueError(f"drone policy {name!r} has no parameter {unknown[0]!r}; its "
                         f"parameters: {', '.join(allowed)}")
    return cls(**params)
