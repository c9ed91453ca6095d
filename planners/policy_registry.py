"""Drone policies by name: the POMCP planner and the baselines."""

from __future__ import annotations

from planners.baselines import BASELINES
from planners.drone_policy import DronePolicy
from planners.pomcp import POMCPPlanner

POLICIES: dict[str, type[DronePolicy]] = {"pomcp": POMCPPlanner, **BASELINES}


def make_policy(name: str, **params: object) -> DronePolicy:
    """``make_policy("pomcp", simulations=1000, rollout="stRS")``, or a baseline by name:
    ``sweep``, ``greedy``, ``follow``, ``oracle`` (they take no parameters)."""
    try:
        cls = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown drone policy {name!r}; known: {', '.join(POLICIES)}") from None
    if cls is POMCPPlanner:
        return POMCPPlanner(**params)
    if params:
        raise ValueError(f"drone policy {name!r} takes no parameters, got {sorted(params)}")
    return cls()
