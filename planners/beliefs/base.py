"""What every drone belief shares: the observation it reads, the state it samples, the sensor
and responder models it assumes, and the questions it answers.

A belief is over the target (an index into ``scenario.targets``) and, per responder, its node,
mode and believed target; the drone's own node is known. The drone's *assumed* responder models
drive it, whatever the environment runs.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from airsar_marl import DEFAULT_SENSOR, UNSEEN, Scenario, Sensor
from planners.model import Model, compile_model
from responders import CompiledModel, Mixture, ResponderModel, from_config

Node = Hashable


@dataclass(frozen=True)
class DroneObservation:
    """The drone's observation as node indices: its node, each responder's (-1: unseen) and
    the target's (-1: unseen); in a fleet that shares its sightings, the other drones' nodes
    too (``fleet``): the sightings are then the fleet's, pooled."""

    drone: int
    responders: tuple[int, ...]
    target: int
    fleet: tuple[int, ...] = ()
    #: the observation's slots of the other drones as they came (their nodes, or the drone's
    #: sightings of them, -1 unseen, when the fleet does not share)
    drone_slots: tuple[int, ...] = ()

    @classmethod
    def parse(cls, observation: Any, n_responders: int, n_nodes: int, n_drones: int = 1,
              pooled: bool = True) -> DroneObservation:
        """A drone's observation vector, ``[drone, other drones..., responders..., target]``;
        ``pooled``: the fleet shares its sightings (the other drones' slots are their nodes),
        else the drone's own (they are its sightings of them, and left aside)."""
        vector = observation["observation"] if isinstance(observation, dict) else observation
        values = np.asarray(vector)
        width = n_drones + n_responders + 1
        if values.shape != (width,) or not np.issubdtype(values.dtype, np.integer):
            others = "other drones..., " if n_drones > 1 else ""
            raise ValueError(f"expected the drone's observation: {width} integers "
                             f"[drone, {others}responders..., target], got {vector!r}")
        ints = [int(v) for v in values]
        if not 0 <= ints[0] < n_nodes or any(not UNSEEN <= v < n_nodes for v in ints[1:]):
            raise ValueError(f"observation {ints} has node indices outside 0..{n_nodes - 1}")
        slots = tuple(ints[1:n_drones])
        fleet = slots if pooled else ()
        if any(v < 0 for v in fleet):
            raise ValueError(f"observation {ints}: a fleet that shares its sightings knows "
                             f"where its drones are, but a drone's slot is -1")
        return cls(ints[0], tuple(ints[n_drones:-1]), ints[-1], fleet, slots)

    def vector(self) -> np.ndarray:
        """The observation as the environment gives it: ``[drone, other drones...,
        responders..., target]``."""
        return np.array([self.drone, *self.drone_slots, *self.responders, self.target],
                        dtype=np.int64)


def with_responders_at(observation: Any, cells: Sequence[int], n_drones: int = 1) -> Any:
    """``observation`` (the environment's dict, or its vector, of a drone in a fleet of
    ``n_drones``) with each responder slot whose ``cells`` entry is a node index (not -1)
    saying the responder is there, as if seen; the dict's other entries (the action mask,
    the hazard marks) kept."""
    vector = np.array(observation["observation"] if isinstance(observation, dict)
                      else observation, dtype=np.int64)
    given = np.asarray(cells, dtype=np.int64)
    n_responders = vector.shape[0] - n_drones - 1
    if given.shape != (n_responders,):
        raise ValueError(f"{len(given)} responder cells for an observation of "
                         f"{n_responders} responders")
    vector[n_drones:-1] = np.where(given >= 0, given, vector[n_drones:-1])
    return {**observation, "observation": vector} if isinstance(observation, dict) else vector


def _pooled(chances: Sequence[np.ndarray]) -> np.ndarray:
    """The chance that at least one of several independent looks sees: 1 - prod(1 - p)."""
    missed = np.ones_like(chances[0])
    for p in chances:
        missed = missed * (1.0 - p)
    return 1.0 - missed


@dataclass(frozen=True)
class BeliefState:
    """One sampled state: target index, and per responder node index, mode, believed target
    index."""

    target: int
    nodes: tuple[int, ...]
    modes: tuple[int, ...]
    believed: tuple[int, ...]


class FilterModel:
    """The assumptions shared by a belief and all its copies: scenario, one compiled responder
    model per responder, and the sensor. Holds the scratch buffers and in-range masks the
    updates reuse."""

    def __init__(self, scenario: Scenario, models: Sequence[ResponderModel | str | dict],
                 sensor: Sensor = DEFAULT_SENSOR, marked: frozenset[int] = frozenset(),
                 n_drones: int = 1, pooled: bool = True) -> None:
        """``marked``: the node indices of the hazards the responders know (the drone shared
        them): the models are compiled on the scenario that avoids them, so the belief
        predicts the responders as they plan; the drone's own moves ignore them.
        ``n_drones``: the fleet's size; ``pooled``: its drones share their sightings (one
        team belief, updated with every drone's at once), else each drone's belief reads
        its own."""
        if isinstance(models, (str, dict, ResponderModel)):
            raise ValueError("models must be a sequence with one responder model per responder")
        if len(models) == 0:
            raise ValueError("models is empty: give one responder model per responder")
        if not isinstance(sensor, Sensor):
            raise ValueError(f"sensor must be a Sensor, got {sensor!r}")
        if not sensor.detection_prob > 0.0:
            raise ValueError(f"a belief needs a sensor that can see: detection_prob "
                             f"{sensor.detection_prob!r} must be in (0, 1]")
        self.scenario = scenario
        self.tables = scenario.tables
        self.models = tuple(from_config(m) for m in models)
        self.marked = frozenset(int(i) for i in marked)
        seen_by_them = scenario.avoiding(scenario.tables.nodes[i] for i in self.marked) \
            if self.marked else scenario
        self.compiled: tuple[CompiledModel, ...] = tuple(m.compile(seen_by_them)
                                                         for m in self.models)
        self.n_responders = len(self.models)
        self.n_targets = len(scenario.targets)
        self.n_nodes = self.tables.n_nodes
        self.sensor = sensor
        self.true_belief = scenario.believed_target == "true"
        self.scratch = [np.zeros(self.n_targets * c.n_modes * self.n_nodes) for c in self.compiled]
        self._masks: dict[int, np.ndarray] = {}
        self._confirms: dict[int, np.ndarray] = {}
        self.prior = np.asarray(scenario.target_prior, dtype=np.float64)
        self.n_drones, self.pooled = int(n_drones), bool(pooled)

    def with_marks(self, marked: frozenset[int]) -> FilterModel:
        """The same assumptions once the responders know the hazards ``marked`` (node
        indices): built once per set of marks (the last few kept)."""
        marked = frozenset(int(i) for i in marked)
        if marked == self.marked:
            return self
        views = self.__dict__.setdefault("_with_marks", {})
        found = views.get(marked)
        if found is None:
            found = FilterModel(self.scenario, self.models, self.sensor, marked,
                                self.n_drones, self.pooled)
            found._masks = self._masks  # the sensor's reach does not change
            found._confirms = self._confirms
            if len(views) >= 8:
                views.pop(next(iter(views)))
            views[marked] = found
        return found

    @cached_property
    def stacked(self) -> dict[str, np.ndarray]:
        """Every responder's compiled tables padded to one shape, ``[r, b, m, i, slot]``, and
        each responder's mode count under ``"n_modes"`` (for the compiled simulators)."""
        modes = [c.n_modes for c in self.compiled]
        slots = max(c.n_slots for c in self.compiled)
        shape = (self.n_responders, self.n_targets, max(modes), self.n_nodes, slots)
        out = {"prob": np.zeros(shape), "cum": np.ones(shape),
               "next_node": np.zeros(shape, dtype=np.int32),
               "next_mode": np.zeros(shape, dtype=np.int32)}
        for r, c in enumerate(self.compiled):
            for name in ("prob", "cum", "next_node", "next_mode"):
                out[name][r, :, :c.n_modes, :, :c.n_slots] = getattr(c, name)
        out["n_modes"] = np.array(modes, dtype=np.int64)
        return out

    @cached_property
    def model(self) -> Model:
        """The compiled model the kernels read: the world, the responders' step table by
        state code, the sensor's reach and the prior."""
        return compile_model(self.tables, self.compiled, self.prior, self.sensor)

    def detection_at(self, drone: int, fleet: Sequence[int] = ()) -> np.ndarray:
        """Every node's chance of a responder there being seen from node index ``drone``
        (0: out of view), read-only; with ``fleet``, by at least one of the drones there
        too (each looks for itself)."""
        if fleet:
            return _pooled([self.detection_at(d) for d in (drone, *fleet)])
        mask = self._masks.get(drone)
        if mask is None:
            mask = self.sensor.views(self.tables).detection_map(drone, self.n_nodes)
            mask.flags.writeable = False
            if (len(self._masks) + 1) * self.n_nodes <= 8_000_000:  # (64 MB)
                self._masks[drone] = mask
        return mask

    def confirmation_of_targets(self, drone: int, fleet: Sequence[int] = ()) -> np.ndarray:
        """Each candidate's chance of the survivor there being confirmed from ``drone`` (or
        by at least one of ``fleet`` too), read-only."""
        if fleet:
            return _pooled([self.confirmation_of_targets(d) for d in (drone, *fleet)])
        found = self._confirms.get(drone)
        if found is None:
            found = self.sensor.views(self.tables).detection_map(
                drone, self.n_nodes, confirm=True)[self.tables.target_index]
            found.flags.writeable = False
            if len(self._confirms) < 100_000:
                self._confirms[drone] = found
        return found

    def code(self, r: int, believed: int, mode: int, node: int) -> int:
        return (believed * self.compiled[r].n_modes + mode) * self.n_nodes + node

    def decode(self, r: int, code: int) -> tuple[int, int, int]:
        """(believed target, mode, node) of responder ``r``'s state code."""
        bm, node = divmod(int(code), self.n_nodes)
        believed, mode = divmod(bm, self.compiled[r].n_modes)
        return believed, mode, node

    def target_likelihood(self, drone: int, seen_target: int, fleet: Sequence[int] = ()
                          ) -> np.ndarray:
        """P(the drone's target observation | target k), for every k. Standing on the target
        ends the episode, seen or not: the target "seen" at the drone's own node has
        likelihood 1 there, and a step that goes on rules the drone's node out (below a
        detection probability of 1 too)."""
        targets = self.tables.target_index
        confirm = self.confirmation_of_targets(drone, fleet)
        drones = np.array([drone, *fleet])
        if seen_target >= 0:  # (standing on it, any drone: found, seen or not)
            found = np.ones(len(targets)) if seen_target in drones else confirm
            return np.where(targets == seen_target, found, 0.0)
        return np.where(np.isin(targets, drones), 0.0, 1.0 - confirm)

    def initial_segments(self, r: int, start_weights: dict[int, float] | None = None
                         ) -> list[dict[int, float]]:
        """Responder ``r``'s state distribution given each target, at the start (or, with
        ``start_weights``, found at those node indices mid-episode)."""
        sc, tb = self.scenario, self.tables
        modes_of = self.models[r].initial_modes if start_weights is None else \
            self.models[r].modes_found_at
        if start_weights is None:
            start_weights = {tb.index[s]: p for s, p in
                             zip(sc.responder_starts, sc.responder_start_prior, strict=True)}
        believed_prior = sc.target_prior
        segments = []
        for k in range(self.n_targets):
            seg: dict[int, float] = {}
            beliefs = [(k, 1.0)] if self.true_belief else list(enumerate(believed_prior))
            for b, pb in beliefs:
                if pb <= 0:
                    continue
                for node, ps in start_weights.items():
                    modes = modes_of(sc, tb.nodes[node], sc.targets[b])
                    for mode, pm in modes.items():
                        c = self.code(r, b, mode, node)
                        seg[c] = seg.get(c, 0.0) + pb * ps * pm
            segments.append(seg)
        return segments


def entropy(p: np.ndarray) -> float:
    """Shannon entropy in nats of a (sub-)distribution's positive entries."""
    q = p[p > 0]
    return float(-(q * np.log(q)).sum()) if q.size else 0.0


class Belief(ABC):
    """The interface every belief (``cF``, ``aF``, ``particles``) answers."""

    name: str = ""

    def __init__(self, fm: FilterModel) -> None:
        self.fm = fm
        self.drone = fm.tables.index[fm.scenario.drone_start]
        self.steps = 0
        #: P(the observation the last update absorbed | the belief before it, the action);
        #: 0 when the assumed models called it impossible and the belief was rebuilt (an
        #: estimate for particles: their mean weight)
        self.observation_probability = float("nan")

    @property
    def scenario(self) -> Scenario:
        return self.fm.scenario

    def _parse(self, action: int, observation: Any) -> DroneObservation:
        obs = DroneObservation.parse(observation, self.fm.n_responders, self.fm.n_nodes,
                                     self.fm.n_drones, self.fm.pooled)
        if not 0 <= int(action) < self.fm.tables.n_actions:
            raise ValueError(f"drone action {action!r} is outside "
                             f"0..{self.fm.tables.n_actions - 1}")
        expected = self.fm.tables.step(self.drone, int(action))
        if obs.drone != expected:
            raise ValueError(f"the observation puts the drone at node index {obs.drone}, but "
                             f"action {action} from {self.drone} leads to {expected}")
        return obs

    def _parse_start(self, observation: Any) -> DroneObservation:
        obs = DroneObservation.parse(observation, self.fm.n_responders, self.fm.n_nodes,
                                     self.fm.n_drones, self.fm.pooled)
        if self.steps:
            raise ValueError(f"the start observation comes before the first move, but this "
                             f"belief has absorbed {self.steps} moves")
        if obs.drone != self.drone:
            raise ValueError(f"the start observation puts the drone at node index "
                             f"{obs.drone}, but it starts at {self.drone}")
        return obs

    def _start_likelihoods(self, obs: DroneObservation, nodes: np.ndarray, r: int
                           ) -> np.ndarray | None:
        """P(what the drone saw of responder ``r`` at the start | it stands on each of
        ``nodes``); None when that says nothing (every likelihood 1)."""
        fm = self.fm
        seen = obs.responders[r]
        detect = fm.detection_at(obs.drone, obs.fleet)[nodes]
        if seen >= 0:  # (out of view: told or reported, so certain)
            return np.where(nodes == seen, np.where(detect > 0.0, detect, 1.0), 0.0)
        likelihood = 1.0 - detect
        return None if np.all(likelihood == 1.0) else likelihood

    def adopt_marks(self, marked: frozenset[int]) -> Belief:
        """From now on predict the responders as they plan once they know the hazards
        ``marked`` (node indices): the drone shared them, so it knows what they know. The
        states kept are the same; only their next steps change. Returns ``self``."""
        self.fm = self.fm.with_marks(marked)
        return self

    @abstractmethod
    def observe_start(self, observation: Any) -> Belief:
        """Condition the start belief on what the drone sees before its first move (the
        environment's observation at reset: responders and candidates in range of its
        start); returns ``self``, with :attr:`observation_probability` set. An observation
        that says nothing leaves the belief as it is."""

    @abstractmethod
    def update(self, action: int, observation: Any) -> Belief:
        """Condition on the drone's action and its observation (as the environment returns
        it); returns ``self``, with :attr:`observation_probability` set."""

    @abstractmethod
    def target_weights(self) -> np.ndarray:
        """P(target = k) for every candidate index k."""

    @abstractmethod
    def responder_weights(self, r: int) -> np.ndarray:
        """P(responder ``r`` is at node index i) for every node index."""

    @abstractmethod
    def mode_weights(self, r: int) -> np.ndarray:
        """P(responder ``r`` is in mode m) for every mode m of its assumed model."""

    def model_posterior(self, r: int = 0) -> dict[str, float]:
        """P(responder ``r`` is of each type | what the drone saw), when its assumed model is
        a mixture (keyed by component name, ``name[t]`` where a name repeats); a single
        model has probability 1."""
        model = self.fm.models[r]
        if not isinstance(model, Mixture):
            return {model.name: 1.0}
        weights = self.mode_weights(r)
        offsets = model.offsets(self.scenario)
        names = [c.name for c in model.components]
        out = {}
        for t, name in enumerate(names):
            key = name if names.count(name) == 1 else f"{name}[{t}]"
            out[key] = float(weights[offsets[t]:offsets[t + 1]].sum())
        return out

    @abstractmethod
    def entropy(self, kind: str = "gH") -> float:
        """``gH``: entropy of the target marginal; ``bH``: of the whole belief (nats)."""

    @abstractmethod
    def sample(self, rng: np.random.Generator) -> BeliefState:
        """Draw one state."""

    def sample_batch(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` states at once: target indices (n,) and responder state codes (n, R)."""
        targets = np.empty(n, dtype=np.int64)
        codes = np.empty((n, self.fm.n_responders), dtype=np.int64)
        for e in range(n):
            s = self.sample(rng)
            targets[e] = s.target
            codes[e] = [self.fm.code(r, b, m, i) for r, (b, m, i) in
                        enumerate(zip(s.believed, s.modes, s.nodes, strict=True))]
        return targets, codes

    @abstractmethod
    def copy(self) -> Belief:
        """An independent copy (cheap: arrays are small and shared until replaced)."""

    def views(self, action: int) -> tuple[int, list[int], list[int]]:
        """Where ``action`` takes the drone, what it may see of each responder there (-1,
        unseen, or a node in range) and of the target (-1, or a candidate in range)."""
        return self._views_from(self.fm.tables.step(self.drone, action))

    def _views_from(self, drone: int) -> tuple[int, list[int], list[int]]:
        seeing = self.fm.detection_at(drone)
        confirming = self.fm.confirmation_of_targets(drone)
        targets = [-1, *(int(t) for t, p in zip(self.fm.tables.target_index, confirming,
                                                strict=True) if p > 0.0)]
        return drone, [-1, *np.flatnonzero(seeing).tolist()], targets

    def start_outcomes(self) -> list[tuple[DroneObservation, float, Belief]]:
        """What the drone can see before its first move, as :meth:`outcomes` gives a move's:
        every start observation with a positive probability, that probability and the belief
        after it (copies). One outcome, of probability 1, where nothing is in range."""
        return self._outcomes(self._views_from(self.drone),
                              lambda vector: self.copy().observe_start(vector))

    def outcomes(self, action: int) -> list[tuple[DroneObservation, float, Belief]]:
        """What ``action`` can show: every observation it brings with a positive probability
        under this belief (the target in range or not; each responder unseen or seen at each
        node in range), that probability, and the belief after it (a copy: this one is left
        as it is). The probabilities sum to one. Safe to call on any belief, nested too."""
        return self._outcomes(self.views(action),
                              lambda vector: self.copy().update(action, vector))

    def _outcomes(self, views: tuple[int, list[int], list[int]],
                  absorb: Callable[[np.ndarray], Belief]
                  ) -> list[tuple[DroneObservation, float, Belief]]:
        drone, seen_views, targets = views
        out = []
        for target in targets:
            for seen in itertools.product(seen_views, repeat=self.fm.n_responders):
                vector = np.array([drone, *seen, target], dtype=np.int64)
                after = absorb(vector)
                if after.observation_probability > 0:
                    out.append((DroneObservation(drone, tuple(seen), target),
                                after.observation_probability, after))
        return out

    def target_marginal(self) -> dict[Node, float]:
        weights = self.target_weights()
        return {t: float(w) for t, w in zip(self.scenario.targets, weights, strict=True)}

    def responder_marginal(self, r: int = 0) -> dict[Node, float]:
        weights = self.responder_weights(r)
        nodes = self.fm.tables.nodes
        return {nodes[i]: float(weights[i]) for i in np.flatnonzero(weights > 0)}

    def prob_responder_at(self, r: int, node: Node) -> float:
        return float(self.responder_weights(r)[self.fm.tables.index[node]])

    @staticmethod
    def _check_kind(kind: str) -> None:
        if kind not in ("gH", "bH"):
            raise ValueError(f"entropy kind must be 'gH' or 'bH', got {kind!r}")
