"""POMCP with the paper's exploration strategies, rollout policies and beliefs: its config, the
planner, the compiled search kernel and the beliefs it caches at tree nodes."""

from __future__ import annotations

from planners.pomcp.config import (
    ENTROPIES,
    ENTROPY_STRATEGIES,
    EXPLORATION,
    LEAVES,
    OBJECTIVES,
    ROLLOUT_ACTIONS,
    ROLLOUTS,
    POMCPConfig,
)
from planners.pomcp.paper import paper_configuration
from planners.pomcp.planner import BlindSearchWarning, POMCPPlanner

__all__ = [
    "ENTROPIES",
    "ENTROPY_STRATEGIES",
    "EXPLORATION",
    "LEAVES",
    "OBJECTIVES",
    "ROLLOUTS",
    "ROLLOUT_ACTIONS",
    "BlindSearchWarning",
    "POMCPConfig",
    "POMCPPlanner",
    "paper_configuration",
]
