"""The drone policies by name: the baselines, the belief lookahead, the watch planner, the
safety planners (the scout, the escort), the optimal drone, the recommended configuration and
the registry that builds any of them (POMCP, in :mod:`planners.pomcp`, joins it there)."""

from __future__ import annotations

from planners.policies.baselines import BASELINES
from planners.policies.escort import Escort
from planners.policies.lookahead import Lookahead
from planners.policies.optimal import OptimalPolicy
from planners.policies.recommended import Recommended, recommended_config
from planners.policies.registry import (
    POLICIES,
    make_policy,
    policy_from_entry,
    policy_parameters,
    register_policy,
)
from planners.policies.scout import Scout
from planners.policies.watch import Watch

__all__ = ["BASELINES", "POLICIES", "Escort", "Lookahead", "OptimalPolicy", "Recommended",
           "Scout", "Watch", "make_policy", "policy_from_entry", "policy_parameters",
           "recommended_config", "register_policy"]
