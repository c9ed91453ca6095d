"""Responder behaviour models: each is both a policy for a responder agent and the generative
model that the drone's filters and planner simulate.

``responders.make("goal_seeker", p_still=0.5)`` or ``responders.from_config({"model":
"noisy_rational", "beta": 2})``; ``MODELS`` lists them, and ``responders.register(name, cls)``
adds a model of your own. ``DroneGymEnv`` lets models act for the
responders and gives the drone a single-agent Gymnasium environment.
"""

from __future__ import annotations

import gymnasium

from responders.base import CompiledModel, ResponderModel, SingleModeModel
from responders.fitting import (
    FitResult,
    fit,
    fit_scenarios,
    log_likelihood,
    trajectory_log_likelihood,
)
from responders.goal_seeker import GoalSeeker, Hesitant, Lazy
from responders.gym_env import DroneGymEnv
from responders.lapse import Lapse
from responders.misinformed import Misinformed
from responders.mixture import Mixture
from responders.noisy_rational import NoisyRational
from responders.policy import ResponderPolicy
from responders.random_walk import RandomWalk
from responders.registry import (
    DEFAULT_MODEL,
    MODELS,
    from_config,
    make,
    model_label,
    parameters,
    register,
)
from responders.sweeper import Sweeper

#: ``gymnasium.make(GYM_ID, scenario=..., responders=...)`` builds a :class:`DroneGymEnv`.
GYM_ID = "airsar/Drone-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="responders.gym_env:DroneGymEnv")

__all__ = [
    "DEFAULT_MODEL",
    "GYM_ID",
    "MODELS",
    "CompiledModel",
    "DroneGymEnv",
    "FitResult",
    "GoalSeeker",
    "Hesitant",
    "Lapse",
    "Lazy",
    "Misinformed",
    "Mixture",
    "NoisyRational",
    "RandomWalk",
    "ResponderModel",
    "ResponderPolicy",
    "SingleModeModel",
    "Sweeper",
    "fit",
    "fit_scenarios",
    "from_config",
    "log_likelihood",
    "make",
    "model_label",
    "parameters",
    "register",
    "trajectory_log_likelihood",
]
