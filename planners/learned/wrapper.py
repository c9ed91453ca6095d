"""The drone's Gymnasium environment seen through its belief: a wrapper that keeps the drone's
exact filter up to date and gives its features (:mod:`planners.learned.features`) as the
observation, with a step-cost reward (and, if asked, a shaping term from the belief's
candidate tour) so a learning agent is scored as the planners are: by the steps to find the
survivor, a failure charged as the planners charge it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

from planners.beliefs.base import DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.registry import EXACT_BELIEFS, make_belief
from planners.learned.drone_env import DroneGymEnv, ModelSpec
from planners.learned.features import BeliefFeatures

#: the reward's shaping weight and the learner's discount, unless told otherwise
DEFAULT_SHAPING, DEFAULT_GAMMA = 0.0, 0.99


class BeliefFeatureEnv(gymnasium.Wrapper):
    """A :class:`~planners.learned.DroneGymEnv` whose observation is the feature vector of the
    drone's belief.

    Args:
        env: the drone's environment (its scenario, team and sensor are the belief's).
        feature_set: ``belief`` (default) or ``onehot``.
        assumed: the responder models the drone's filter assumes, one spec for the team or one
            per responder (default: the environment's true models).
        belief: ``cF`` (the exact filter, default) or ``aF`` (truncated, for big maps).
        shaping: weight (default 0: none) of the potential-based term
            ``gamma * phi(s') - phi(s)``, where
            ``phi`` is minus the expected steps left of the belief's candidate tour: it rewards
            moves that shorten the expected search, and leaves the best policy unchanged.
        gamma: the learner's discount, which the shaping term must use.
        failure_penalty: steps charged beyond the limit for a search that fails (default: the
            limit).

    Reward per step: ``-1 / limit``; a failed search also gets ``-failure_penalty / limit``;
    plus ``shaping`` times the shaping term over the limit. ``action_masks()`` gives the moves
    that have an edge (for sb3-contrib's ``MaskablePPO``).
    """

    def __init__(self, env: DroneGymEnv, feature_set: str = "belief",
                 assumed: ModelSpec | Sequence[ModelSpec] | None = None, belief: str = "cF",
                 shaping: float = DEFAULT_SHAPING, gamma: float = DEFAULT_GAMMA,
                 failure_penalty: float | None = None) -> None:
        super().__init__(env)
        if belief not in EXACT_BELIEFS:
            raise ValueError(f"belief {belief!r}: the features read the exact filter, "
                             f"{' or '.join(EXACT_BELIEFS)}")
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma={gamma!r}: must be in (0, 1]")
        if not np.isfinite(shaping) or shaping < 0:
            raise ValueError(f"shaping={shaping!r}: must be a number >= 0")
        self.scenario = env.scenario
        n_responders = len(env.models)
        if assumed is None:
            assumed = list(env.models)
        elif isinstance(assumed, (str, dict)) or not isinstance(assumed, Sequence):
            assumed = [assumed] * n_responders
        if len(assumed) != n_responders:
            raise ValueError(f"{len(assumed)} assumed models for a team of {n_responders}")
        self.assumed = list(assumed)
        self.belief_name = belief
        self.limit = int(env.env.max_cycles)
        self.features = BeliefFeatures(self.scenario, n_responders, feature_set, self.limit,
                                       failure_penalty)
        self.shaping = float(shaping)
        self.gamma = float(gamma)
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (self.features.size,),
                                                      np.float32)
        self.action_space = env.action_space
        self.belief: CompleteFilter | None = None
        self._steps = 0
        self._mask = np.ones(self.action_space.n, dtype=bool)
        self._potential = 0.0
        #: the drone's observation as the inner environment gave it, last step
        self.last_observation: Any = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        inner = self.env.env
        self.belief = make_belief(self.belief_name, self.scenario, self.assumed,
                                  sensor=inner.sensor)
        self.belief.observe_start(observation)
        self._steps = 0
        return self._observe(observation), info

    def step(self, action: Any):
        if self.belief is None:
            raise RuntimeError("call reset() before step()")
        before = self._potential
        observation, _, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        self.belief.update(int(action), observation)
        features = self._observe(observation)
        after = 0.0 if terminated or truncated else self._potential
        reward = -1.0
        if truncated and not terminated:
            reward -= self.features.failure_penalty
        reward += self.shaping * (self.gamma * after - before)
        return features, reward / self.limit, terminated, truncated, info

    def _observe(self, observation: Any) -> np.ndarray:
        obs = DroneObservation.parse(observation, self.features.n_responders,
                                     self.scenario.tables.n_nodes)
        self.last_observation = observation
        self._mask = np.asarray(observation["action_mask"], dtype=bool)
        tour = self.features.tour(self.belief, self._steps)
        self._potential = -(tour.expected_cost - self._steps)
        return self.features(self.belief, self._steps, obs.responders)

    def action_masks(self) -> np.ndarray:
        """The moves that have an edge from the drone's node (``MaskablePPO`` reads them)."""
        return self._mask.copy()
