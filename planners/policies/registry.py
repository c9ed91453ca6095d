"""Drone policies by name: the recommended configuration, the POMCP planner, the lookahead, the
baselines, those registered with :func:`register_policy` or an ``airsar.policies`` entry
point, and ``package.module:Class`` references."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

from airsar_marl.plugins import Registry
from planners.drone_policy import DronePolicy
from planners.learned.policy import LearnedDrone
from planners.policies.baselines import BASELINES
from planners.policies.escort import Escort
from planners.policies.lookahead import Lookahead
from planners.policies.optimal import OptimalPolicy
from planners.policies.recommended import Recommended
from planners.policies.scout import Scout
from planners.policies.watch import Watch
from planners.policy_config import PolicyConfig
from planners.pomcp.planner import POMCPPlanner

#: the policy a user who names none gets (``airsar run``, ``airsar play``)
DEFAULT_POLICY = Recommended.name

#: every drone policy known by name (a live view: plugins join it once used)
POLICIES: Registry[DronePolicy] = Registry(
    "drone policy", DronePolicy, "airsar.policies",
    {"recommended": Recommended, "pomcp": POMCPPlanner, "lookahead": Lookahead,
     "watch": Watch, "scout": Scout, "optimal": OptimalPolicy, "learned": LearnedDrone,
     "escort": Escort, **BASELINES})


def register_policy(name: str, cls: type[DronePolicy]) -> type[DronePolicy]:
    """Make a drone policy of your own known as ``name`` to ``make_policy``, experiment files
    and ``--policy``: a :class:`DronePolicy` subclass whose ``__init__`` takes its parameters
    by keyword (see :class:`DronePolicy` for the observe/act protocol)."""
    return POLICIES.register(name, cls)


def policy_parameters(name: str) -> list[str]:
    """The parameters a policy takes: its :attr:`~planners.DronePolicy.Config`'s fields, or,
    for a policy of one's own that declares none there, its constructor's keywords."""
    cls = POLICIES.get_class(name)
    if cls.Config is not PolicyConfig:
        return cls.Config.parameters()
    return [p for p, param in inspect.signature(cls.__init__).parameters.items()
            if p != "self" and param.kind not in (param.VAR_POSITIONAL, param.VAR_KEYWORD)]


def policy_config(entry: Mapping[str, Any]) -> PolicyConfig:
    """A policy entry's parameters, its policy's defaults filled in and checked (a policy
    of one's own that declares none: the base, with no fields)."""
    cls = POLICIES.get_class(entry["name"])
    params = {k: v for k, v in entry.items() if k != "name"}
    return cls.Config.build(entry["name"], (), params if cls.Config is not PolicyConfig else {})


def make_policy(name: str, **params: object) -> DronePolicy:
    """``make_policy("pomcp", simulations=1000, rollout="stRS")``, ``make_policy("lookahead",
    depth=2)``, ``make_policy("recommended")`` (the strongest configuration measured for the
    episode's scenario), or a baseline by name: ``sweep``, ``greedy``, ``follow``, ``oracle``
    (they take no parameters)."""
    cls = POLICIES.get_class(name)
    allowed = policy_parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown and not allowed:
        raise ValueError(f"drone policy {name!r} takes no parameters, got {unknown}")
    if unknown:
        raise ValueError(f"drone policy {name!r} has no parameter {unknown[0]!r}; its "
                         f"parameters: {', '.join(allowed)}")
    return cls(**params)


def policy_from_entry(entry: Mapping[str, Any]) -> DronePolicy:
    """The drone policy a policy entry (``{"name": ..., parameters}``, as experiment files
    and stored configurations hold them) names."""
    return make_policy(entry["name"], **{k: v for k, v in entry.items() if k != "name"})
