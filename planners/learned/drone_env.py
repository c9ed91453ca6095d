"""The drone's view as a single-agent Gymnasium environment, responders driven by models."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium
import networkx as nx

from airsar_marl import DRONE, Scenario, SearchRescueEnv
from responders.base import ResponderModel
from responders.registry import DEFAULT_MODEL, from_config
from responders.team_episode import TeamEpisode

ModelSpec = str | Mapping[str, object] | ResponderModel


#: the info key under which the environment puts what the drone is not told
PRIVILEGED = "privileged"


class DroneGymEnv(gymnasium.Env):
    """The search for one drone policy: every responder of the team acts by its model.

    Args:
        scenario: as for :class:`airsar_marl.SearchRescueEnv`.
        responders: one model spec (name, config dict or model) for the whole team, or one per
            responder; the team size is the number of specs given, or ``n_responders``.
        n_responders: team size when ``responders`` is a single spec (default 1).
        **env_kwargs: ``max_cycles``, ``sensor`` (or ``sensor_range`` and
            ``detection_prob``), ``render_mode``, ``end_on_responder_find``, passed to the
            environment.

    Observation and action spaces are the drone's. ``reset(seed=s)`` plays the episode of seed
    ``s`` (:class:`~responders.team_episode.TeamEpisode`): the same world and responders as
    the evaluation's episode of that seed. ``info`` is the drone's; the responders' true
    positions are under ``info["privileged"]`` (for diagnostics, never for a learning agent to
    read).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": SearchRescueEnv.metadata["render_modes"],
        "render_fps": SearchRescueEnv.metadata["render_fps"]}

    def __init__(self, scenario: str | os.PathLike | Scenario | nx.Graph = "small",
                 responders: ModelSpec | Sequence[ModelSpec] = DEFAULT_MODEL,
                 n_responders: int | None = None, **env_kwargs: Any) -> None:
        if isinstance(responders, (str, Mapping, ResponderModel)):
            specs = [responders] * (1 if n_responders is None else n_responders)
        else:
            specs = list(responders)
            if n_responders is not None and n_responders != len(specs):
                raise ValueError(f"n_responders={n_responders} but {len(specs)} responder "
                                 "models were given")
        self.models = [from_config(spec) for spec in specs]
        self.team = TeamEpisode(scenario, self.models, **env_kwargs)
        self.env = self.team.env
        self.scenario = self.team.scenario
        self.observation_space = self.env.observation_space(DRONE)
        self.action_space = self.env.action_space(DRONE)
        self.render_mode = self.env.render_mode

    @property
    def drone_seed(self) -> int:
        """The seed a drone policy playing this episode takes (as in the evaluation's)."""
        return self.team.drone_seed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """The episode of ``seed``: the same world and responders as the evaluation's
        episode of that seed (without one, the next from the generator ``seed`` began)."""
        super().reset(seed=seed)
        episode = seed if seed is not None else int(self.np_random.integers(2**63))
        observations, infos = self.team.reset(episode, options)
        return observations[DRONE], self._info(infos)

    def step(self, action: Any):
        rewards, terms, truncs, infos = self.team.step({DRONE: action})
        return (self.team.obs[DRONE], rewards[DRONE], terms[DRONE], truncs[DRONE],
                self._info(infos))

    def _info(self, infos: dict) -> dict:
        """The drone's info, and under ``privileged`` what the drone cannot see (every
        responder's true position), for diagnostics: a learning agent must not read it."""
        info = dict(infos[DRONE])
        info[PRIVILEGED] = {"responders": {name: infos[name]["position"] for name in infos
                                           if name != DRONE}}
        return info

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()
