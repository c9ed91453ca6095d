"""The drone's side, in four rooms: ``beliefs`` (``cF``, ``aF``, ``particles``, cost-based goal
recognition), ``pomcp`` (the planner with the paper's exploration strategies and rollout
policies), ``exact`` (the certified optimum and candidate-tour values) and ``policies`` (the
baselines, the lookahead, the optimal and recommended drones, and the registry), over the
drone-policy interface in :mod:`planners.drone_policy`. ``make_policy(name, **params)`` builds
a drone policy; every public name is importable from here."""

from __future__ import annotations

from airsar_marl.moved_modules import alias_moved_modules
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
from planners.fleet import (
    FLEETS,
    CoordinatedDrones,
    FleetPolicy,
    IndependentDrones,
    PartitionedSweep,
    fleet_from_entry,
)
from planners.learned import LearnedDrone
from planners.policies import (
    POLICIES,
    Escort,
    Lookahead,
    Recommended,
    Scout,
    Watch,
    make_policy,
    policy_from_entry,
    recommended_config,
    register_policy,
)
from planners.policies.baselines import FollowResponder, GreedyNearest, Informed, Oracle, Sweep
from planners.policies.optimal import OptimalPolicy
from planners.policy_config import PolicyConfig, command_option
from planners.pomcp import POMCPConfig, POMCPPlanner

#: the module paths of earlier releases and the modules that hold their names now
MOVED_MODULES = {
    "planners.baselines": ("planners.policies.baselines",),
    "planners.lookahead": ("planners.policies.lookahead",),
    "planners.optimal": ("planners.policies.optimal",),
    "planners.recommended": ("planners.policies.recommended",),
    "planners.policy_registry": ("planners.policies.registry",),
    "planners.drone_policies": ("planners.policies.registry",),
    "planners.policy": ("planners.drone_policy", "planners.policies.baselines"),
    "planners.belief": ("planners.beliefs.base",),
    "planners.belief_base": ("planners.beliefs.base",),
    "planners.belief_registry": ("planners.beliefs.registry",),
    "planners.exact_filter": ("planners.beliefs.exact_filter",),
    "planners.goal_recognition": ("planners.beliefs.goal_recognition",),
    "planners.kernels": ("planners.beliefs.kernels",),
    "planners.particles": ("planners.beliefs.particles",),
    "planners.exact_solver": ("planners.exact.solver",),
    "planners.tour_value": ("planners.exact.values.tour_value",),
    "planners.exact.tour_value": ("planners.exact.values.tour_value",),
    "planners.exact.expectimax": ("planners.exact.values.expectimax",),
    "planners.exact.colocation_bound": ("planners.exact.search.colocation_bound",),
    "planners.exact.compiled_solver": ("planners.exact.search.compiled_solver",),
    "planners.exact.graph_arrays": ("planners.exact.search.graph_arrays",),
    "planners.exact.graph_kernels": ("planners.exact.search.graph_kernels",),
    "planners.exact.symmetry": ("planners.exact.search.symmetry",),
    "planners.search_kernel": ("planners.pomcp.search_kernel",),
    "planners.tree_beliefs": ("planners.pomcp.tree_beliefs",),
}
alias_moved_modules(MOVED_MODULES)

__all__ = [
    "BELIEFS",
    "FLEETS",
    "MOVED_MODULES",
    "POLICIES",
    "Belief",
    "BeliefState",
    "CompleteFilter",
    "CoordinatedDrones",
    "CostGoalRecognizer",
    "DroneObservation",
    "DronePolicy",
    "EpisodeSetup",
    "Escort",
    "FilterModel",
    "FleetPolicy",
    "FollowResponder",
    "GreedyNearest",
    "IndependentDrones",
    "Informed",
    "LearnedDrone",
    "Lookahead",
    "OptimalPolicy",
    "Oracle",
    "POMCPConfig",
    "POMCPPlanner",
    "ParticleBelief",
    "PartitionedSweep",
    "PolicyConfig",
    "Recommended",
    "Scout",
    "Sweep",
    "TourValue",
    "TruncatedFilter",
    "Watch",
    "belief_parameters",
    "command_option",
    "efficiency_ratio",
    "fleet_from_entry",
    "make_belief",
    "make_policy",
    "policy_from_entry",
    "recommended_config",
    "register_policy",
    "tour_value",
]
