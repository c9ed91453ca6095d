"""The drone's side: beliefs (``cF``, ``aF``, ``particles``), cost-based goal recognition,
and (to come) POMCP and baselines (DESIGN.md section 3)."""

from __future__ import annotations

from planners.belief import Belief, BeliefState, DroneObservation, FilterModel
from planners.beliefs import BELIEFS, belief_parameters, make_belief
from planners.exact_filter import CompleteFilter, TruncatedFilter
from planners.goal_recognition import CostGoalRecognizer, efficiency_ratio
from planners.particles import ParticleBelief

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
