"""The search-and-rescue world as a PettingZoo ``ParallelEnv``.

Agents: ``drone_0`` and ``responder_0..n-1``. The environment only moves agents and reports what
each sees; responder behaviour models and planners act from outside (``responders``,
``planners``), so this module imports neither.

Observation of every agent (one shape for all, so vector wrappers work): a dict with
``observation``, an int64 vector ``[self, others..., target]`` of node indices (-1 = unseen), and
``action_mask``, int8 over the actions (1 = the move has an edge). "Others" are the other agents
in ``possible_agents`` order; every agent sees the others with the drone's sensor. The drone's
target slot is the true target when its sensor confirms it; a responder's is the target it
believes in. With hazards (``hazards=``), every agent also gets
``hazards``, int8 over the node indices: 1 where a hazard is marked (known to the whole team),
and ``harmed``, int64 per responder: the node a responder was harmed on this step (-1: none),
as a harmed responder reports it to the team.
Node indices map to nodes through ``env.tables.nodes``; ``infos`` give the same facts as nodes.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import gymnasium
import networkx as nx
import numpy as np
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from airsar_marl.hazards import Hazards, parse_hazards
from airsar_marl.presets import make_scenario
from airsar_marl.render import Renderer
from airsar_marl.scenario import Scenario
from airsar_marl.sensor import Sensor, SensorViews

DRONE = "drone_0"
UNSEEN = -1
#: what a fleet's drones share: ``all``, every sighting reaches every drone at once (and each
#: knows where the others are); ``none``, each drone knows what it sees itself
SHARE_MODES = ("all", "none")


def responder_name(k: int) -> str:
    return f"responder_{k}"


def drone_name(k: int) -> str:
    return f"drone_{k}"


@dataclass(frozen=True)
class WorldState:
    """The state vector of :meth:`SearchRescueEnv.state` decoded (node indices): where each
    drone and each responder are, the target, and the target each responder believes in.
    Stored trajectories are lists of such vectors."""

    drone: int
    responders: tuple[int, ...]
    target: int
    believed: tuple[int, ...]
    #: every drone's node, ``drone_0``'s first (``(drone,)`` for one drone)
    drones: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.drones:
            object.__setattr__(self, "drones", (self.drone,))

    @classmethod
    def decode(cls, vector: Sequence[int] | np.ndarray, n_drones: int = 1) -> WorldState:
        """``[drones..., responders..., target, believed targets...]`` as a state."""
        values = [int(v) for v in vector]
        n = (len(values) - 1 - n_drones) // 2
        if n < 1 or len(values) != n_drones + 1 + 2 * n:
            raise ValueError(f"a state vector of {n_drones} drone(s) is [drones..., "
                             f"responders..., target, believed...] with as many believed "
                             f"targets as responders, got {values}")
        drones, rest = tuple(values[:n_drones]), values[n_drones:]
        return cls(drones[0], tuple(rest[:n]), rest[n], tuple(rest[n + 1:]), drones)

    def position(self, agent: str) -> int:
        """The node index of ``drone_k`` or ``responder_r``."""
        for k, node in enumerate(self.drones):
            if agent == drone_name(k):
                return node
        for r, node in enumerate(self.responders):
            if agent == responder_name(r):
                return node
        raise ValueError(f"no agent {agent!r} in a state of {len(self.drones)} drone(s) and "
                         f"{len(self.responders)} responder(s)")


class SearchRescueEnv(ParallelEnv, EzPickle):
    """A drone (or a fleet of ``n_drones``) and ``n_responders`` responders search for one
    target on a scenario's graph.

    Args:
        scenario: a preset name, a map file path, a networkx graph or a :class:`Scenario`.
        n_responders: how many responders (each draws its start from the scenario's prior).
        max_cycles: the step limit (default: the scenario's ``max_steps``).
        sensor: the drone's :class:`~airsar_marl.sensor.Sensor` (default: its own node, always
            seen; ``Sensor(kind="los", ...)``: a camera, line of sight on a grid map).
        sensor_range: shorthand for the sensor's range (``sensor_range=2`` is
            ``sensor=Sensor(range=2)``).
        detection_prob: shorthand for the sensor's detection probability.
        render_mode: ``"human"`` (prints the text map), ``"ansi"``, ``"rgb_array"`` or None.
        end_on_responder_find: also end (with reward 1) when a responder reaches the target.
        hazards: a hazard layer (:class:`~airsar_marl.hazards.Hazards`, or what
            :func:`~airsar_marl.hazards.parse_hazards` reads: ``"default"``,
            ``"uniform:0.05"``, ...); None: no hazards, and the episodes of before.
        n_drones: the fleet's size (``drone_0 ... drone_{n-1}``, all starting on the
            scenario's drone start, each with the sensor; flying over one another is allowed).
        share: what the fleet shares (:data:`SHARE_MODES`): ``all``, every drone's
            observation holds what any drone saw this step (the responders, the survivor) and
            where the other drones are; ``none``, each its own sightings, the other drones
            included.

    Reward 1 to every agent when a drone reaches the target; the episode then terminates for
    all. Truncation at ``max_cycles``. ``reset(options=...)`` accepts ``target``,
    ``responder_starts`` and ``believed_targets`` (nodes) to fix the initial state, and with
    hazards ``hazards`` (the nodes that hold one) and ``marked`` (those known from the start).

    Hazards are drawn at each reset (after the rest of the initial state, from the
    environment's generator). After every move, a responder that stands on a hazard it has not
    been harmed by is harmed by it (once per responder and hazard, marked or not: a responder
    may ignore a mark), and the hazard is marked; then the drone senses the hazards in its
    sensor's reach (each with the chance a responder there has of being seen) and marks
    them. ``infos`` say who was
    harmed (``harmed``: the hazard's node, this step) and how often (``harm``); the
    environment keeps ``harms``, the episode's (step, responder, node) records.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "airsar_v0", "render_modes": ["human", "ansi", "rgb_array"],
        "is_parallelizable": True, "render_fps": 4}

    def __init__(
        self,
        scenario: str | os.PathLike | Scenario | nx.Graph = "small",
        n_responders: int = 1,
        max_cycles: int | None = None,
        sensor: Sensor | None = None,
        render_mode: str | None = None,
        end_on_responder_find: bool = False,
        *,
        sensor_range: int | None = None,
        detection_prob: float | None = None,
        hazards: Hazards | str | Mapping[str, Any] | None = None,
        n_drones: int = 1,
        share: str = "all",
    ) -> None:
        EzPickle.__init__(self, scenario, n_responders, max_cycles, sensor, render_mode,
                          end_on_responder_find, sensor_range=sensor_range,
                          detection_prob=detection_prob, hazards=hazards, n_drones=n_drones,
                          share=share)
        _check_int("n_responders", n_responders, 1)
        _check_int("n_drones", n_drones, 1)
        if share not in SHARE_MODES:
            raise ValueError(f"share={share!r}: must be one of {', '.join(SHARE_MODES)} (what "
                             f"the fleet's drones share)")
        if max_cycles is not None:
            _check_int("max_cycles", max_cycles, 1)
        if sensor is not None and not isinstance(sensor, Sensor):
            raise ValueError(f"sensor must be a Sensor, got {sensor!r}")
        self.sensor = Sensor.of(sensor, range=sensor_range, detection_prob=detection_prob)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.scenario = make_scenario(scenario)
        self.tables = self.scenario.tables
        #: the hazard layer (None: no hazards)
        self.hazards = parse_hazards(hazards, self.scenario.name)
        self.n_responders = int(n_responders)
        self.n_drones = int(n_drones)
        self.share = share
        self.max_cycles = int(max_cycles) if max_cycles is not None else self.scenario.max_steps
        self.render_mode = render_mode
        self.end_on_responder_find = bool(end_on_responder_find)

        self.possible_agents = [drone_name(k) for k in range(self.n_drones)] + \
            [responder_name(k) for k in range(self.n_responders)]
        self.agents: list[str] = []
        n_nodes, n_actions = self.tables.n_nodes, self.tables.n_actions
        width = self.n_drones + self.n_responders + 1
        spaces = {"observation": gymnasium.spaces.Box(UNSEEN, n_nodes - 1, (width,), np.int64),
                  "action_mask": gymnasium.spaces.Box(0, 1, (n_actions,), np.int8)}
        if self.hazards is not None:
            spaces["hazards"] = gymnasium.spaces.Box(0, 1, (n_nodes,), np.int8)
            spaces["harmed"] = gymnasium.spaces.Box(UNSEEN, n_nodes - 1, (self.n_responders,),
                                                    np.int64)
        self._observation_spaces = {agent: gymnasium.spaces.Dict(dict(spaces))
                                    for agent in self.possible_agents}
        self._action_spaces = {agent: gymnasium.spaces.Discrete(n_actions)
                               for agent in self.possible_agents}
        self.state_space = gymnasium.spaces.Box(
            0, max(n_nodes - 1, 1), (self.n_drones + 1 + 2 * self.n_responders,), np.int64)
        self._renderer: Renderer | None = None
        self.np_random: np.random.Generator | None = None
        self._positions = np.zeros(self.n_drones + self.n_responders, dtype=np.int64)
        self._target = 0
        self._believed = np.zeros(self.n_responders, dtype=np.int64)
        self._steps = 0
        self._hazard = np.zeros(n_nodes, dtype=bool)
        self._marked = np.zeros(n_nodes, dtype=np.int8)
        self._harmed: set[tuple[int, int]] = set()
        self._harm_count = np.zeros(self.n_responders, dtype=np.int64)
        self._harmed_now: dict[int, int] = {}
        #: the episode's harms: (step, responder index, node index), in order
        self.harms: list[tuple[int, int, int]] = []

    # -- spaces ------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> gymnasium.spaces.Dict:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self._action_spaces[agent]

    # -- episode -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self.np_random is None:
            self.np_random, _ = seeding.np_random(seed)
        rng, sc, tb = self.np_random, self.scenario, self.tables
        n = self.n_responders
        target_k = int(rng.choice(len(sc.targets), p=sc.target_prior))
        starts_k = rng.choice(len(sc.responder_starts), size=n, p=sc.responder_start_prior)
        self._target = int(tb.target_index[target_k])
        d = self.n_drones
        self._positions[:d] = tb.index[sc.drone_start]
        self._positions[d:] = [tb.index[sc.responder_starts[int(k)]] for k in starts_k]
        if sc.believed_target == "prior":
            believed_k = rng.choice(len(sc.targets), size=n, p=sc.target_prior)
            self._believed[:] = tb.target_index[believed_k]
        else:
            self._believed[:] = self._target
        self._apply_options(options or {})
        self._steps = 0
        self.agents = list(self.possible_agents)
        if self.hazards is not None:
            self._hazard = self.hazards.draw(sc, rng)
            self._marked[:] = 0
            self._apply_hazard_options(options or {})
            self._harmed.clear()
            self._harm_count[:] = 0
            self.harms = []
            self._harmed_now = {}
            self._sense_hazards()
        observations, infos = self._observe()
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _apply_options(self, options: Mapping[str, Any]) -> None:
        """Fix parts of the initial state; other keys are ignored (PettingZoo convention)."""
        sc, tb = self.scenario, self.tables
        if "target" in options:
            target = options["target"]
            if target not in sc.targets:
                raise ValueError(f"reset option target={target!r} is not a candidate target of "
                                 f"scenario {sc.name!r}")
            self._target = tb.index[target]
            if sc.believed_target == "true":
                self._believed[:] = self._target
        for key, column, allowed in (("responder_starts", self._positions[self.n_drones:], None),
                                     ("believed_targets", self._believed, sc.targets)):
            if key not in options:
                continue
            nodes = list(options[key])
            if len(nodes) != self.n_responders:
                raise ValueError(f"reset option {key} needs {self.n_responders} nodes, "
                                 f"got {len(nodes)}")
            for node in nodes:
                if node not in tb.index or (allowed is not None and node not in allowed):
                    what = "a candidate target" if allowed is not None else "a node of the map"
                    raise ValueError(f"reset option {key}: {node!r} is not {what}")
            column[:] = [tb.index[node] for node in nodes]

    def _apply_hazard_options(self, options: Mapping[str, Any]) -> None:
        """``hazards`` (the nodes that hold one, replacing the draw) and ``marked`` (hazards
        known from the start)."""
        tb = self.tables
        for key in ("hazards", "marked"):
            if key not in options:
                continue
            cells = np.zeros(tb.n_nodes, dtype=bool)
            for node in options[key]:
                if node not in tb.index:
                    raise ValueError(f"reset option {key}: {node!r} is not a node of the map")
                cells[tb.index[node]] = True
            if key == "hazards":
                self._hazard = cells
            elif np.any(cells & ~self._hazard):
                node = tb.nodes[int(np.flatnonzero(cells & ~self._hazard)[0])]
                raise ValueError(f"reset option marked: {node!r} holds no hazard")
            else:
                self._marked[cells] = 1

    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise ValueError("the episode is over; call reset() before step()")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents not in the episode: {sorted(unknown)} "
                             f"(live agents: {self.agents})")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {missing}; every live agent must act each step")
        nxt = self.tables.action_next
        for k, agent in enumerate(self.possible_agents):
            action = self._action_index(agent, actions[agent])
            self._positions[k] = nxt[self._positions[k], action]
        self._steps += 1
        if self.hazards is not None:
            self._harm_responders()
            self._sense_hazards()
        found = bool(np.any(self._positions[:self.n_drones] == self._target))
        if self.end_on_responder_find:
            found |= bool(np.any(self._positions[self.n_drones:] == self._target))
        timed_out = not found and self._steps >= self.max_cycles
        observations, infos = self._observe()
        rewards = {a: 1.0 if found else 0.0 for a in self.agents}
        terminations = {a: found for a in self.agents}
        truncations = {a: timed_out for a in self.agents}
        if found or timed_out:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _action_index(self, agent: str, action: Any) -> int:
        value = action
        if isinstance(value, np.ndarray) and value.size == 1:
            value = value.reshape(()).item() if np.issubdtype(value.dtype, np.integer) else value
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"action for {agent} must be an integer in "
                             f"[0, {self.tables.n_actions}), got {action!r}")
        if not 0 <= int(value) < self.tables.n_actions:
            raise ValueError(f"action {int(value)} for {agent} is outside the action space "
                             f"Discrete({self.tables.n_actions}) (actions: "
                             f"{', '.join(self.tables.action_names)})")
        return int(value)

    # -- hazards -----------------------------------------------------------------------------
    def _harm_responders(self) -> None:
        """Each responder on a hazard it was not harmed by before is harmed, once; the hazard
        is then marked."""
        self._harmed_now = {}
        for r in range(self.n_responders):
            here = int(self._positions[self.n_drones + r])
            if self._hazard[here] and (r, here) not in self._harmed:
                self._harmed.add((r, here))
                self._harm_count[r] += 1
                self._harmed_now[r] = here
                self._marked[here] = 1
                self.harms.append((self._steps, r, here))

    def _sense_hazards(self) -> None:
        """Each drone, in turn, marks the hazards its sensor finds from where it is."""
        views = self._views
        for drone in self._positions[:self.n_drones].tolist():
            lo, hi = views.start[drone], views.start[drone + 1]
            for cell, chance in zip(views.nodes[lo:hi].tolist(), views.detect[lo:hi].tolist(),
                                    strict=True):
                if self._hazard[cell] and not self._marked[cell] and self._draw(chance):
                    self._marked[cell] = 1

    @property
    def marked(self) -> frozenset[int]:
        """The node indices of the hazards marked so far (known to the whole team)."""
        return frozenset(np.flatnonzero(self._marked).tolist())

    @property
    def hazard_cells(self) -> frozenset[int]:
        """Where this episode's hazards are (node indices; the truth, which no agent is
        told)."""
        return frozenset(np.flatnonzero(self._hazard).tolist())

    @property
    def harm_counts(self) -> tuple[int, ...]:
        """How many hazards harmed each responder this episode."""
        return tuple(int(c) for c in self._harm_count)

    # -- sensing -----------------------------------------------------------------------------
    def _draw(self, chance: float) -> bool:
        """Whether a sighting of the given chance happens (drawn only when uncertain)."""
        if chance <= 0.0 or chance >= 1.0:
            return chance >= 1.0
        return bool(self.np_random.random() < chance)

    def _sees(self, observer: int, seen: int, survivor: bool = False) -> bool:
        """Whether the agent at ``observer`` sees the one at ``seen`` this step (confirms the
        survivor there, with ``survivor``)."""
        return self._draw(self._views.confirmation(observer, seen) if survivor else
                          self._views.detection(observer, seen))

    @cached_property
    def _views(self) -> SensorViews:
        """The sensor's views of this map (computed at the first sighting, then kept)."""
        return self.sensor.views(self.tables)

    def _observe(self) -> tuple[dict, dict]:
        nodes, mask_table = self.tables.nodes, self.tables.action_mask
        positions = [int(p) for p in self._positions]
        d = self.n_drones
        reports = None if self.hazards is None else np.array(
            [self._harmed_now.get(r, UNSEEN) for r in range(self.n_responders)], dtype=np.int64)
        live = [(k, agent) for k, agent in enumerate(self.possible_agents) if agent in self.agents]
        seen: dict[int, list[bool]] = {}  # each live agent's own sightings, every agent's slot
        for k, _ in live:  # (drawn in agent order)
            seen[k] = [j == k or self._sees(positions[k], positions[j])
                       for j in range(len(positions))]
            seen[k].append(self._sees(positions[k], self._target, survivor=True))
        if self.share == "all" and d > 1:  # the fleet's sightings, and its drones' cells
            team = [any(seen[k][j] for k in seen if k < d) or j < d
                    for j in range(len(positions) + 1)]
            for k in seen:
                if k < d:
                    seen[k] = team
        where = [*positions, self._target]
        observations, infos = {}, {}
        for k, agent in live:
            here = positions[k]
            others = [j for j in range(len(positions)) if j != k]
            vector = [here, *(where[j] if seen[k][j] else UNSEEN for j in others)]
            sightings: dict[str, Any] = {self.possible_agents[j]: nodes[where[j]] if seen[k][j]
                                         else None for j in others}
            sightings["target"] = nodes[self._target] if seen[k][-1] else None
            info: dict[str, Any] = {"position": nodes[here], "sightings": sightings,
                                    "step": self._steps}
            if k < d:
                vector.append(self._target if seen[k][-1] else UNSEEN)
            else:
                believed = int(self._believed[k - d])
                vector.append(believed)
                info["believed_target"] = nodes[believed]
            observations[agent] = {"observation": np.array(vector, dtype=np.int64),
                                   "action_mask": mask_table[here].copy()}
            if self.hazards is not None:
                observations[agent]["hazards"] = self._marked.copy()
                observations[agent]["harmed"] = reports.copy()
                if k >= d:
                    harmed = self._harmed_now.get(k - d)
                    info["harmed"] = None if harmed is None else nodes[harmed]
                    info["harm"] = int(self._harm_count[k - d])
            infos[agent] = info
        return observations, infos

    @property
    def steps(self) -> int:
        """Steps taken in the current (or just finished) episode."""
        return self._steps

    def state(self) -> np.ndarray:
        """``[drones..., responders..., target, believed targets...]`` as node indices
        (:meth:`WorldState.decode` reads it)."""
        return np.concatenate([self._positions, [self._target], self._believed]).astype(np.int64)

    # -- rendering ---------------------------------------------------------------------------
    def render(self, mode: str | None = None, heatmap: Mapping | np.ndarray | None = None):
        """Render in ``mode`` (default ``render_mode``); ``heatmap`` (node -> weight, or an
        array over node indices) is drawn under the agents in ``rgb_array``."""
        mode = mode or self.render_mode
        if mode is None:
            gymnasium.logger.warn("render() called with no render_mode; pass render_mode= to "
                                  "the environment")
            return None
        if mode not in self.metadata["render_modes"]:
            raise ValueError(f"render mode must be one of {self.metadata['render_modes']}, "
                             f"got {mode!r}")
        if self._renderer is None:
            self._renderer = Renderer(self.scenario)
        drone = [int(p) for p in self._positions[:self.n_drones]]
        responders = [int(p) for p in self._positions[self.n_drones:]]
        if mode == "rgb_array":
            return self._renderer.rgb(drone, responders, self._target, heatmap=heatmap)
        text = self._renderer.ansi(drone, responders, self._target, step=self._steps)
        if mode == "human":
            print(text)
            return None
        return text

    def close(self) -> None:
        self._renderer = None


def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def parallel_env(**kwargs: Any) -> SearchRescueEnv:
    """The parallel environment; see :class:`SearchRescueEnv` for the arguments."""
    return SearchRescueEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC form of :func:`parallel_env` (PettingZoo's ``parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(**kwargs))
