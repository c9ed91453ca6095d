"""The drone's side, in four rooms: ``beliefs`` (``cF``, ``aF``, ``particles``, cost-based goal
recognition), ``pomcp`` (the planner with the paper's exploration strategies and rollout
policies), ``exact`` (the certified optimum and candidate-tour values) and ``policies`` (the
baselines, the lookahead, the optimal and recommended drones, and the registry), over the
drone-policy interface in :mod:`planners.drone_policy`. ``make_policy(name, **params)`` builds
a drone policy; every public name is importable from here."""

from __future__ import annotations

from planners.beliefs import (
    BELIEFS,
    Belief,
    BeliefState,
    CompleteFilter,
    CostGoalRecognizer,
    DroneObservation,
    FilterModel,
    ParticleBelief,
    TruncatedFilter,
    belief_parameters,
    efficiency_ratio,
    make_belief,
)
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact import TourValue, tour_value
from planners.policies import (
    POLICIES,
    Lookahead,
    Recommended,
    Watch,
    make_policy,
    policy_from_entry,
    recommended_config,
    register_policy,
)
from planners.pomcp import POMCPConfig, POMCPPlanner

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
    "Watch",
    "belief_parameters",
    "efficiency_ratio",
    "make_belief",
    "make_policy",
    "policy_from_entry",
    "recommended_config",
    "register_policy",
    "tour_value",
]
