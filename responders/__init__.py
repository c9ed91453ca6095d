"""Responder behaviour models: each is both a policy for a responder agent and the generative
model that the drone's filters and planner simulate.

``responders.make("goal_seeker", p_still=0.5)`` or ``responders.from_config({"model":
"noisy_rational", "beta": 2})``; ``MODELS`` lists them, and ``responders.register(name, cls)``
adds a model of your own. ``TeamEpisode`` steps the world with every responder acting by
its model (the drone's single-agent Gymnasium environment, ``planners.learned.DroneGymEnv``,
is built on it).
"""

from __future__ import annotations

import importlib
import warnings

from airsar_marl.moved_modules import MovedModuleWarning, alias_moved_modules
from responders.base import CompiledModel, ResponderModel, SingleModeModel
from responders.fitting import (
    FitResult,
    fit,
    fit_scenarios,
    log_likelihood,
    trajectory_log_likelihood,
)
from responders.goal_seeker import GoalSeeker, Hesitant, Lazy
from responders.heedless import Heedless
from responders.lapse import Lapse
from responders.misinformed import Misinformed
from responders.mixture import Mixture
from responders.noisy_rational import NoisyRational
from responders.policy import ResponderPolicy
from responders.random_walk import RandomWalk
from responders.registry import (
    DEFAULT_MODEL,
    MODELS,
    WRAPPERS,
    from_config,
    make,
    model_label,
    parameters,
    register,
)
from responders.sweeper import Sweeper
from responders.team_episode import TeamEpisode
from responders.wrapping import WrappingModel

#: module paths of earlier releases, kept as aliases (with a warning)
MOVED_MODULES = {"responders.gym_env": ("planners.learned.drone_env",)}
alias_moved_modules(MOVED_MODULES)
#: names this package gave in earlier releases, by the module that gives them now
MOVED_NAMES = {"DroneGymEnv": "planners.learned", "GYM_ID": "planners.learned"}


def __getattr__(name: str) -> object:
    """A name of an earlier release (:data:`MOVED_NAMES`), with a warning that says where it
    lives now."""
    if name not in MOVED_NAMES:
        raise AttributeError(f"module 'responders' has no attribute {name!r}")
    warnings.warn(f"responders.{name} is the path of an earlier release: import it from "
                  f"{MOVED_NAMES[name]}", MovedModuleWarning, stacklevel=2)
    return getattr(importlib.import_module(MOVED_NAMES[name]), name)


__all__ = [
    "DEFAULT_MODEL",
    "MODELS",
    "MOVED_MODULES",
    "MOVED_NAMES",
    "WRAPPERS",
    "CompiledModel",
    "FitResult",
    "GoalSeeker",
    "Heedless",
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
    "TeamEpisode",
    "WrappingModel",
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
