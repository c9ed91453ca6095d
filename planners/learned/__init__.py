"""The learned drone: the drone's view as a single-agent Gymnasium environment
(:class:`DroneGymEnv`, the responders acting by their models; ``gymnasium.make(GYM_ID,
scenario=..., responders=...)`` builds one), the drone's belief as features for reinforcement
learning (:class:`BeliefFeatures`, and :class:`BeliefFeatureEnv`, a Gymnasium wrapper any RL
library can train on), trained drones on disk (:class:`ModelFolder`) and the ``learned``
policy that plays one. Training itself (``airsar train``) is in :mod:`evaluation.learning.training`;
Stable-Baselines3, sb3-contrib and torch come with the ``learn`` extra."""

from __future__ import annotations

import gymnasium

from planners.learned.drone_env import PRIVILEGED, DroneGymEnv
from planners.learned.features import FEATURE_SETS, ONEHOT_MAX_NODES, BeliefFeatures
from planners.learned.model import (
    CONFIG_FILE,
    LEARN_EXTRA,
    MODEL_FILE,
    SHIPPED_MODELS,
    ModelFolder,
    episode_signature,
    mismatch,
    scenario_signature,
)
from planners.learned.policy import LearnedDrone, action_probabilities
from planners.learned.wrapper import DEFAULT_GAMMA, DEFAULT_SHAPING, BeliefFeatureEnv

#: ``gymnasium.make(GYM_ID, scenario=..., responders=...)`` builds a :class:`DroneGymEnv`
GYM_ID = "airsar/Drone-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="planners.learned.drone_env:DroneGymEnv")

__all__ = [
    "CONFIG_FILE",
    "DEFAULT_GAMMA",
    "DEFAULT_SHAPING",
    "FEATURE_SETS",
    "GYM_ID",
    "LEARN_EXTRA",
    "MODEL_FILE",
    "ONEHOT_MAX_NODES",
    "PRIVILEGED",
    "SHIPPED_MODELS",
    "BeliefFeatureEnv",
    "BeliefFeatures",
    "DroneGymEnv",
    "LearnedDrone",
    "ModelFolder",
    "action_probabilities",
    "episode_signature",
    "mismatch",
    "scenario_signature",
]
