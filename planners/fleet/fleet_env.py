"""A fleet's learning environment: a PettingZoo parallel environment whose agents are the
drones alone (the responders act by their models), each drone seeing the features of the
fleet's belief divided as the coordinated drones divide it (its part of the candidates, from
its node), all rewarded as one team. One network can fly every drone (parameter sharing):
SuperSuit's vector wrappers turn it into the vector environment Stable-Baselines3 trains on
(:func:`evaluation.learning.training.train` with ``drones`` above 1)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from airsar_marl import Scenario, Sensor, drone_name
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.registry import make_belief
from planners.fleet.coordinated_drones import divided_beliefs
from planners.learned.features import BeliefFeatures
from responders import ResponderModel, from_config
from responders.team_episode import TeamEpisode


class FleetFeatureEnv(ParallelEnv):
    """``n_drones`` drones sharing every sighting (one belief), each observing the features
    of its divided belief; every responder acts by its model.

    Args:
        scenario: the world.
        responders: one model spec per responder.
        n_drones: the fleet's size (2 at least is a fleet; 1 is the lone drone's view).
        assumed: the models the fleet's filter assumes (default: the true ones).
        feature_set: as for :class:`~planners.learned.wrapper.BeliefFeatureEnv`.
        belief: as for :class:`~planners.learned.wrapper.BeliefFeatureEnv`.
        failure_penalty: as for :class:`~planners.learned.wrapper.BeliefFeatureEnv`.
        sensor: the environment's sensor (None: its default).
        max_cycles: the environment's step limit (None: the scenario's).

    Reward per step, to every drone: ``-1 / limit``; a failed search also gets
    ``-failure_penalty / limit``. ``infos[drone]["action_mask"]`` holds the moves that have
    an edge from the drone's node. ``reset(seed=s)`` plays the evaluation's episode of seed
    ``s``.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "airsar_fleet_features_v0",
                                          "render_modes": []}

    def __init__(self, scenario: str | Scenario, responders: Sequence[str | Mapping |
                                                                       ResponderModel],
                 n_drones: int = 2, assumed: Sequence[Any] | None = None,
                 feature_set: str = "belief", belief: str = "cF",
                 failure_penalty: float | None = None, sensor: Sensor | None = None,
                 max_cycles: int | None = None) -> None:
        self.models = [from_config(m) for m in responders]
        options = {} if sensor is None else {"sensor": sensor}
        self.team = TeamEpisode(scenario, self.models, n_drones=n_drones, share="all",
                                max_cycles=max_cycles, **options)
        self.scenario = self.team.scenario
        self.assumed = list(self.models if assumed is None else assumed)
        if len(self.assumed) != len(self.models):
            raise ValueError(f"{len(self.assumed)} assumed models for a team of "
                             f"{len(self.models)}")
        self.belief_name = belief
        self.limit = int(self.team.env.max_cycles)
        self.features = BeliefFeatures(self.scenario, len(self.models), feature_set,
                                       self.limit, failure_penalty)
        self.possible_agents = [drone_name(k) for k in range(n_drones)]
        self._observation_space = gymnasium.spaces.Box(-1.0, 1.0, (self.features.size,),
                                                       np.float32)
        self.agents: list[str] = []
        self.render_mode = None
        self.belief: CompleteFilter | None = None
        self._rng = np.random.default_rng()
        self._steps = 0

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        return self.team.env.action_space(agent)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        episode = seed if seed is not None else int(self._rng.integers(2**63))
        observations, _ = self.team.reset(episode, options)
        self.belief = make_belief(self.belief_name, self.scenario, self.assumed,
                                  sensor=self.team.env.sensor,
                                  n_drones=len(self.possible_agents), share="all")
        self.belief.observe_start(observations[self.possible_agents[0]])
        self.agents = list(self.possible_agents)
        self._steps = 0
        return self._observe(observations)

    def step(self, actions: Mapping[str, int]):
        if self.belief is None:
            raise RuntimeError("call reset() before step()")
        _, terms, truncs, _ = self.team.step(actions)
        self._steps += 1
        lead = self.possible_agents[0]
        found, out_of_time = bool(terms[lead]), bool(truncs[lead])
        reward = -1.0 - (self.features.failure_penalty if out_of_time and not found else 0.0)
        if not (found or out_of_time):
            self.belief.update(int(actions[lead]), self.team.obs[lead])
        observations, infos = self._observe(self.team.obs)
        rewards = {agent: reward / self.limit for agent in self.agents}
        terminations = {agent: found for agent in self.agents}
        truncations = {agent: out_of_time and not found for agent in self.agents}
        if found or out_of_time:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observe(self, observations: Mapping[str, Any]) -> tuple[dict, dict]:
        """Each drone's features and action mask."""
        tb = self.scenario.tables
        views = []
        for agent in self.possible_agents:
            view = self.belief.copy()
            view.drone = int(np.asarray(observations[agent]["observation"])[0])
            views.append(view)
        _, divided = divided_beliefs(views, tb)
        lead = self.possible_agents[0]
        responders = tuple(int(c) for c in np.asarray(observations[lead]["observation"])[
            len(self.possible_agents):-1])
        feats, infos = {}, {}
        for agent, view, mine in zip(self.possible_agents, views, divided, strict=True):
            feats[agent] = self.features(view if mine is None else mine, self._steps,
                                         responders)
            infos[agent] = {"action_mask": np.asarray(observations[agent]["action_mask"],
                                                      dtype=np.int8)}
        return feats, infos
