"""The drone's side: beliefs (``cF``, ``aF``, ``particles``), cost-based goal recognition,
the POMCP planner with the paper's exploration strategies and rollout policies, the belief
lookahead, and the baselines. ``make_policy(name, **params)`` builds a drone policy."""

from __future__ import annotations

from planners.belief_base import Belief, BeliefState, DroneObservation, FilterModel
from planners.belief_registry import BELIEFS, belief_parameters, make_belief
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact_filter import CompleteFilter, TruncatedFilter
from planners.goal_recognition import CostGoalRecognizer, efficiency_ratio
from planners.lookahead import Lookahead
from planners.particles import ParticleBelief
from planners.policy_registry import POLICIES, make_policy, register_policy
from planners.pomcp import POMCPConfig, POMCPPlanner
from planners.recommended import Recommended, recommended_config
from planners.tour_value import TourValue, tour_value

__all__ = [
    "BELIEFS",
    "POLICIES",
    "Belief",
    "BeliefState",
    "CompleteFilter",
    "CostGoalRecognizer",
    "DroneObservation",
    "DronePolicy",
    "EpisodeSetup",
    "FilterModel",
    "Lookahead",
    "POMCPConfig",
    "POMCPPlanner",
    "ParticleBelief",
    "Recommended",
    "TourValue",
    "TruncatedFilter",
    "belief_parameters",
    "efficiency_ratio",
    "make_belief",
    "make_policy",
    "recommended_config",
    "register_policy",
    "tour_value",
]
