"""One episode of the world with its responders played by their models: the core that every
episode loop steps (the evaluation's, with a drone policy or a person flying, and the drone's
Gymnasium environment, with a learning agent), so that one seed is one episode everywhere.

The seed is split into three independent streams: the environment's (the target, the starts,
the sensor's draws), the responders' (every model's moves, in responder order) and the drone's
(its policy's own draws). Whoever decides the drone's move, the world and the responders meet
the same random numbers.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import networkx as nx
import numpy as np

from airsar_marl import Scenario, SearchRescueEnv, responder_name
from responders.base import ResponderModel
from responders.policy import ResponderPolicy


def split_seed(seed: int) -> tuple[int, int, int]:
    """Independent seeds for the environment, the responders and the drone policy."""
    return tuple(int(s.generate_state(1, np.uint32)[0])
                 for s in np.random.SeedSequence(seed).spawn(3))


class TeamEpisode:
    """The world after ``reset(seed)``: ``obs`` and ``infos`` are every agent's; ``step``
    takes the actions decided outside (the drone's, and a person's for a slot whose model is
    None) and draws every model-driven responder's."""

    def __init__(self, scenario: str | os.PathLike | Scenario | nx.Graph,
                 models: Sequence[ResponderModel | None], **env_options: Any) -> None:
        """``env_options``: the environment's (``max_cycles``, ``sensor`` or its shorthands,
        ``render_mode``, ``end_on_responder_find``)."""
        self.env = SearchRescueEnv(scenario=scenario, n_responders=len(models), **env_options)
        self.scenario = self.env.scenario
        self.teammates = [None if m is None else ResponderPolicy(m, self.scenario)
                          for m in models]
        self.obs: dict[str, Any] = {}
        self.infos: dict[str, Any] = {}
        #: the drone policy's seed for this episode (the third stream)
        self.drone_seed = 0
        self._rng: np.random.Generator | None = None

    def reset(self, seed: int, options: Mapping[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, Any]]:
        env_seed, responder_seed, self.drone_seed = split_seed(seed)
        self.obs, self.infos = self.env.reset(seed=env_seed, options=options)
        self._rng = np.random.default_rng(responder_seed)
        for r, mate in enumerate(self.teammates):
            if mate is not None:
                mate.reset(self.obs[responder_name(r)], self._rng)
        return self.obs, self.infos

    @property
    def done(self) -> bool:
        return not self.env.agents

    def step(self, given: Mapping[str, Any]) -> tuple[dict, dict, dict, dict]:
        """One step: the actions ``given`` by agent name (the drone's, the people's), every
        model's drawn here in responder order; returns the rewards, terminations,
        truncations and infos (the observations are ``obs``)."""
        if self._rng is None:
            raise RuntimeError("call reset() before step()")
        actions = dict(given)
        for r, mate in enumerate(self.teammates):
            if mate is not None:
                actions[responder_name(r)] = mate.act(self.obs[responder_name(r)], self._rng)
        self.obs, rewards, terms, truncs, self.infos = self.env.step(actions)
        return rewards, terms, truncs, self.infos
