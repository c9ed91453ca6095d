"""How a learned drone is trained (:class:`TrainConfig`): the settings of ``airsar train`` and
of an experiment's ``train:``, checked when they are read, and the teacher an imitation
names."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from airsar_marl import DEFAULT_SENSOR, Sensor
from evaluation.specification.scenarios import load_scenario, resolve_scenario_entry
from planners.beliefs.registry import EXACT_BELIEFS
from planners.drone_policy import DronePolicy
from planners.fleet.fleet_env import FleetFeatureEnv
from planners.learned import (
    DEFAULT_GAMMA,
    DEFAULT_SHAPING,
    FEATURE_SETS,
    BeliefFeatureEnv,
    DroneGymEnv,
)
from planners.policies.registry import policy_from_entry
from responders import DEFAULT_MODEL
from responders.registry import from_config


def teacher(spec: str | Mapping[str, Any]) -> DronePolicy:
    """The planner a teacher spec names: a registered name (``recommended``) or a policy
    entry with its parameters (``{"name": "lookahead", "depth": 1}``), so that a recipe can
    name the drone it copies whatever ``recommended`` plays later."""
    entry = {"name": spec} if isinstance(spec, str) else dict(spec)
    if "name" not in entry:
        raise ValueError(f"imitate={spec!r}: a policy name or entry with a 'name'")
    return policy_from_entry(entry)


def teacher_label(spec: str | Mapping[str, Any]) -> str:
    if isinstance(spec, str):
        return spec
    return " ".join([str(spec["name"]), *(f"{k}={v}" for k, v in spec.items() if k != "name")])



@dataclass(frozen=True)
class TrainConfig:
    """How a learned drone is trained; every default is the one ``airsar train`` uses.

    Attributes:
        scenario: a preset or a map file, or an experiment's scenario entry
            (``{"preset": "small", "connectivity": 8}``).
        responders: the responders' true model specs in training (one for the team, or one per
            responder; a mixture such as ``goal_seeker|lazy|noisy_rational`` draws a type per
            episode).
        n_responders: team size when one spec is given.
        assumed: the models the drone's filter assumes (default: the true ones).
        features: the feature set (``belief`` or ``onehot``).
        belief: ``cF``, or ``aF`` on big maps.
        sensor_range, detection_prob, sensor: the drone's sensor (``sensor``: its other
            fields, as in experiments).
        timesteps: environment steps per seed.
        seed: the first seed; ``seeds`` seeds are trained, ``seed``, ``seed + 1``, ...
        n_envs: environments stepped side by side (in their own processes when more than 1).
        shaping, gamma: the reward's shaping weight and the discount (see
            :class:`BeliefFeatureEnv`).
        learning_rate, n_steps, batch_size, n_epochs, ent_coef, net_arch: PPO's
            (``n_steps`` per environment per update).
        eval_every: timesteps between evaluations (a point of the curves and a checkpoint).
        eval_episodes: evaluation episodes per point.
        failure_penalty: steps charged beyond the limit for a failed search (default: the
            limit).
        optimum_budget_s: seconds for the certified optimum drawn on the plot, on scenarios
            small enough to solve (0: none).
        imitate: a planner (a registered name, e.g. ``recommended``, or a policy entry with
            its parameters, ``{"name": "lookahead", "depth": 1}``) whose moves the network
            copies first (behaviour cloning on ``imitation_episodes`` of its episodes,
            ``imitation_epochs`` passes; :mod:`evaluation.learning.imitation`), before PPO goes on
            from there; None: PPO from a random network.
        drones: the fleet it learns to fly (1: alone). Above 1, one network flies every
            drone (parameter sharing): each sees the fleet's belief divided as the
            coordinated drones divide it (:class:`~planners.fleet.fleet_env.FleetFeatureEnv`),
            and the trained drone flies in a coordinated fleet.
    """

    scenario: str | dict[str, Any] = "small"
    responders: tuple[Any, ...] = (DEFAULT_MODEL,)
    n_responders: int = 1
    assumed: tuple[Any, ...] | None = None
    features: str = "belief"
    belief: str = "cF"
    sensor_range: int = DEFAULT_SENSOR.range
    detection_prob: float = DEFAULT_SENSOR.detection_prob
    sensor: Mapping[str, Any] = field(default_factory=dict)
    timesteps: int = 60_000
    seed: int = 0
    seeds: int = 1
    n_envs: int = 2
    shaping: float = DEFAULT_SHAPING
    gamma: float = DEFAULT_GAMMA
    learning_rate: float = 3e-4
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (128, 128)
    eval_every: int = 10_000
    eval_episodes: int = 100
    failure_penalty: float | None = None
    optimum_budget_s: float = 60.0
    imitate: str | Mapping[str, Any] | None = None
    imitation_episodes: int = 300
    imitation_epochs: int = 20
    drones: int = 1

    def __post_init__(self) -> None:
        for name in ("responders", "assumed", "net_arch"):  # lists from JSON or YAML
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
        if isinstance(self.scenario, dict):
            object.__setattr__(self, "scenario", resolve_scenario_entry(self.scenario,
                                                                        Path(".")))
        elif not isinstance(self.scenario, str):
            raise ValueError(f"train scenario={self.scenario!r}: a preset, a map file or an "
                             "experiment's scenario entry")
        if not isinstance(self.sensor, Mapping):
            raise ValueError(f"train sensor={self.sensor!r}: the sensor's other fields, as a "
                             f"mapping (kind: los, ...)")
        object.__setattr__(self, "sensor", dict(self.sensor))
        self.drone_sensor  # noqa: B018 (a bad sensor is said here)
        positive = ("n_responders", "timesteps", "seeds", "n_envs", "n_steps", "batch_size",
                    "n_epochs", "eval_every", "eval_episodes", "imitation_episodes",
                    "imitation_epochs", "drones")
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"train {name}={value!r}: must be an integer >= 1")
        if self.features not in FEATURE_SETS:
            raise ValueError(f"train features={self.features!r}: choose one of "
                             f"{', '.join(FEATURE_SETS)}")
        if self.belief not in EXACT_BELIEFS:
            raise ValueError(f"train belief={self.belief!r}: {' or '.join(EXACT_BELIEFS)}")
        if not self.responders:
            raise ValueError("train responders: give at least one responder model")
        if len(self.responders) not in (1, self.n_responders):
            raise ValueError(f"train responders: {len(self.responders)} models for a team of "
                             f"{self.n_responders}")
        for name, low, high in (("gamma", 0.0, 1.0), ("learning_rate", 0.0, 1.0)):
            value = getattr(self, name)
            if not low < value <= high:
                raise ValueError(f"train {name}={value!r}: must be in ({low}, {high}]")
        if self.shaping < 0 or self.ent_coef < 0 or self.optimum_budget_s < 0:
            raise ValueError("train shaping, ent_coef and optimum_budget_s must be >= 0")
        if not self.net_arch or any(int(h) < 1 for h in self.net_arch):
            raise ValueError(f"train net_arch={self.net_arch!r}: layer sizes >= 1")
        if self.imitate is not None:
            teacher(self.imitate)  # an unknown teacher is refused here
        if self.drones > 1 and (self.imitate is not None or self.shaping):
            raise ValueError("train drones: a fleet learns from PPO on the team's step cost "
                             "alone (no imitate, no shaping)")
        for spec in (*self.responders, *(self.assumed or ())):
            from_config(spec)  # an unknown model is refused here, not in a worker

    @property
    def team(self) -> list[Any]:
        """The true model spec of each responder."""
        return list(self.responders) * (self.n_responders // len(self.responders))

    @property
    def assumed_team(self) -> list[Any]:
        """The model spec the drone's filter assumes for each responder."""
        if self.assumed is None:
            return self.team
        return list(self.assumed) * (self.n_responders // len(self.assumed))

    @property
    def drone_sensor(self) -> Sensor:
        return Sensor(range=self.sensor_range, detection_prob=self.detection_prob,
                      **self.sensor)

    def make_fleet_env(self) -> FleetFeatureEnv:
        """One training environment of the fleet (``drones`` above 1)."""
        scenario = load_scenario(self.scenario) if isinstance(self.scenario, dict) \
            else self.scenario
        return FleetFeatureEnv(scenario, self.team, self.drones, self.assumed_team,
                               self.features, self.belief, self.failure_penalty,
                               sensor=self.drone_sensor)

    def make_env(self, **env_kwargs: Any) -> BeliefFeatureEnv:
        """One training environment."""
        scenario = self.scenario
        if isinstance(scenario, dict):
            scenario = load_scenario(scenario)
        inner = DroneGymEnv(scenario, self.team, sensor=self.drone_sensor, **env_kwargs)
        return BeliefFeatureEnv(inner, self.features, self.assumed_team, self.belief,
                                self.shaping, self.gamma, self.failure_penalty)
