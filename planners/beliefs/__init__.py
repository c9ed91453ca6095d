"""The drone's beliefs over the target and the responders: the interface, the exact filter
``cF`` and its truncation ``aF``, the particle belief, cost-based goal recognition, and the
compiled kernels their updates run on."""

from __future__ import annotations

from planners.beliefs.base import Belief, BeliefState, DroneObservation, FilterModel
from planners.beliefs.exact_filter import CompleteFilter, TruncatedFilter
from planners.beliefs.goal_recognition import CostGoalRecognizer, efficiency_ratio
from planners.beliefs.particles import ParticleBelief
from planners.beliefs.registry import BELIEFS, belief_parameters, make_belief

__all__ = [
    "BELIEFS",
    "Belief",
    "BeliefState",
    "CompleteFilter",
    "CostGoalRecognizer",
    "DroneObservation",
    "FilterModel",
    "ParticleBelief",
    "TruncatedFilter",
    "belief_parameters",
    "efficiency_ratio",
    "make_belief",
]
