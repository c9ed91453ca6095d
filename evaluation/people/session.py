"""A person's episode: the live episode, what the page is shown, the person's moves checked
and timed, and the stored row kept up to date after every step.

Nothing here knows about the web: the server (:mod:`evaluation.people.server`) turns page
messages into calls of :class:`PlayedEpisode` and sends back what they return.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import airsar_marl
from airsar_marl import DEFAULT_SENSOR, DRONE, WorldState, drone_name, responder_name
from airsar_marl.graphs import layout_positions
from airsar_marl.hazards import NO_HAZARDS
from evaluation.people.protocol import Move, Refused, check_id
from evaluation.results.store import ResultsStore
from evaluation.running.episode import HUMAN, HUMAN_POLICY, Episode
from evaluation.running.tasks import config_policy, episode_options, warm_up
from evaluation.specification.experiment import Experiment, config_hash
from evaluation.specification.scenarios import load_scenario, scenario_entry
from evaluation.specification.seeds import episode_seed
from planners.beliefs.base import DroneObservation
from planners.fleet import DEFAULT_FLEET, fleet_entry
from planners.policies.registry import DEFAULT_POLICY
from responders import DEFAULT_MODEL

ROLES = ("responder", "drone")


@dataclass(frozen=True)
class PlaySettings:
    """One study condition, as ``airsar play`` was started.

    Attributes:
        scenario: a preset name or a map file, with ``connectivity``.
        role: what the person plays: ``responder`` (responder_0, beside the live drone) or
            ``drone`` (against simulated responders, seeing only what the drone sees).
        policy: the drone's policy entry when the person plays a responder (default the
            recommended drone).
        responder: the model of the simulated responders (all but the person).
        assumed: the drone's assumed model of every responder, the person included
            (default: ``responder``).
        n_responders: team size, the person included when they play a responder.
        participant: the participant id, or None to have the page ask for it.
        condition: a label of the study condition, stored with every episode.
        seed: master seed: a participant's n-th episode of a configuration has the seed of
            trial n of a sweep with this seed, so participants meet the same worlds in turn.
        experiment: the experiment name in the store.
        step_time_limit_s: how long a person may take over a step; then they stay.
        hazards: the hazard layer (``--hazards``); a person playing a responder sees the
            hazards marked so far, and is told when it steps into one.
        drone_intent: show the person the drones' belief and their next moves, beside a
            person playing a responder or flying one drone of a fleet (False hides them,
            e.g. as a study condition; the drones are shown either way).
        sensor_range, detection_prob, sensor, max_steps: as in experiments (max_steps None:
            the scenario's).
        drones: the drones: one, or a fleet sharing every sighting. Beside a person playing
            a responder, a coordinated fleet flies them all, each drone flying ``policy`` on
            its part (the watch planner where ``policy`` is the default); a person playing
            the drone flies drone_0, and the coordinated fleet the others.
    """

    scenario: str = "small"
    connectivity: int = 4
    role: str = "responder"
    policy: Mapping[str, Any] = field(default_factory=lambda: {"name": "recommended"})
    responder: str | Mapping[str, Any] = DEFAULT_MODEL
    assumed: str | Mapping[str, Any] | None = None
    n_responders: int = 1
    participant: str | None = None
    condition: str | None = None
    seed: int = 0
    experiment: str = "play"
    step_time_limit_s: float = 30.0
    drone_intent: bool = True
    sensor_range: int = DEFAULT_SENSOR.range
    detection_prob: float = DEFAULT_SENSOR.detection_prob
    sensor: Mapping[str, Any] = field(default_factory=dict)
    max_steps: int | None = None
    hazards: str | None = None
    drones: int = 1

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"role must be one of {', '.join(ROLES)}, got {self.role!r}")
        if isinstance(self.drones, bool) or not isinstance(self.drones, int) or \
                self.drones < 1:
            raise ValueError(f"drones must be an integer >= 1, got {self.drones!r}")
        if not self.step_time_limit_s > 0:
            raise ValueError(f"step_time_limit_s must be positive, got "
                             f"{self.step_time_limit_s!r}")
        for what, value in (("participant", self.participant), ("condition", self.condition),
                            ("experiment", self.experiment)):
            if value is not None:
                try:
                    check_id(value, what)
                except Refused as exc:
                    raise ValueError(str(exc)) from None

    def base_config(self) -> dict[str, Any]:
        """The episodes' configuration without the participant, validated as an experiment's
        (every model compiled, the drone's policy reset on the scenario)."""
        experiment = Experiment.from_dict({
            "name": self.experiment, "seed": self.seed, "trials": 1,
            "scenarios": [scenario_entry(self.scenario, connectivity=self.connectivity)],
            "responders": [[self.responder] * self.n_responders],
            "assumed": [True if self.assumed is None else self.assumed],
            # a lone drone the person flies has no policy; the placeholder only passes
            # validation
            "policies": [self._drones_entry() if self.role == "responder" or self.drones > 1
                         else "sweep"],
            **({"drones": [self.drones]} if self.drones > 1 else {}),
            "sensor_range": self.sensor_range, "detection_prob": self.detection_prob,
            **({"sensor": dict(self.sensor)} if self.sensor else {}),
            "max_steps": self.max_steps,
            **({} if self.hazards in (None, NO_HAZARDS) else {"hazards": self.hazards})},
            source="airsar play", base_dir=".")
        config = experiment.configs[0]
        if self.role == "responder":
            config["responders"] = [dict(HUMAN), *config["responders"][1:]]
        elif self.drones == 1:
            config["policy"] = dict(HUMAN_POLICY)
        config["play"] = {"role": self.role, "slot": 0 if self.role == "responder" else None,
                          "condition": self.condition,
                          "step_time_limit_s": float(self.step_time_limit_s),
                          "drone_intent": bool(self.drone_intent and (
                              self.role == "responder" or self.drones > 1))}
        return config

    def _drones_entry(self) -> dict[str, Any]:
        """The policy entry of the drones beside the person: the drone's, or a coordinated
        fleet flying it."""
        if self.drones == 1:
            return dict(self.policy)
        default = dict(self.policy) == {"name": DEFAULT_POLICY}
        return fleet_entry(DEFAULT_FLEET, None if default else dict(self.policy))


def warm_up_drone(base_config: Mapping[str, Any]) -> float:
    """Play a study's live drone (its :meth:`PlaySettings.base_config`) for a couple of
    untimed steps, a simulated responder in the person's place (or a fleet's drone in the
    person's drone's), so that nobody waits for the kernels to compile and no stored step
    time holds them; returns the seconds it took (0 when a person flies the lone drone)."""
    if base_config["play"]["role"] != "responder":
        if "drones" not in base_config:
            return 0.0
        return warm_up({key: value for key, value in base_config.items() if key != "play"})
    slot = base_config["play"]["slot"]
    responders = list(base_config["responders"])
    responders[slot] = base_config["assumed"][slot]
    return warm_up({**base_config, "responders": responders})


class PlayedEpisode:
    """One episode a person plays, stored from its first step: the row is written when the
    episode starts and after every step, with status ``abandoned`` until it ends.

    Calls are serialised by the episode's own lock, so a move and the step's time-out cannot
    both act on one step.
    """

    def __init__(self, settings: PlaySettings, base_config: Mapping[str, Any],
                 participant: str, store: ResultsStore) -> None:
        self.settings = settings
        self.config = {**base_config, "play": {**base_config["play"],
                                               "participant": participant}}
        self.key = config_hash(self.config)
        self.store = store
        self.scenario = load_scenario(self.config["scenario"])
        self.tables = self.scenario.tables
        play = self.config["play"]
        self.agent = DRONE if play["role"] == "drone" else responder_name(play["slot"])
        self.limit_s = float(play["step_time_limit_s"])
        self.lock = threading.Lock()
        self.record: dict[str, Any] = {"agent": self.agent, "actions": [], "reaction_ms": [],
                                       "timed_out": [], "refused": [], "end": "in progress",
                                       "started_at": time.time()}
        self._refused = 0
        self._shown_at: float | None = None
        self.episode: Episode | None = None
        self.trial = self.seed = 0  # until the reservation gives them
        self.trial = store.reserve_trial(self._row(), self._seed)
        self.seed = self._seed(self.trial)
        try:
            self.episode = Episode(self.scenario, config_policy(self.config),
                                   self.config["responders"], seed=self.seed,
                                   **episode_options(self.config))
        except Exception:  # the row says what happened, the page is told
            self.store.write({**self._row(), "status": "error",
                              "error": traceback.format_exc()})
            raise
        n = len(self.config["responders"])
        self._last_seen: list[tuple[int, int] | None] = [None] * n
        self._note_sightings()
        self._save()

    def _seed(self, trial: int) -> int:
        return episode_seed(self.settings.seed, trial)

    # -- what the page is shown --------------------------------------------------------------
    @property
    def step(self) -> int:
        return self.episode.env.steps

    @property
    def done(self) -> bool:
        return self.episode.done

    @property
    def episode_key(self) -> str:
        """The key ``airsar replay --episode`` takes."""
        return f"{self.settings.experiment}:{self.key}:{self.trial}"

    def map_message(self) -> dict[str, Any]:
        """The map, once per episode: cells (grids) or points and edges (other graphs),
        rooms, candidates, and the moves with their names."""
        sc, tb = self.scenario, self.tables
        rooms = [sc.graph.nodes[n].get("room") for n in tb.nodes]
        labels = sorted({str(r) for r in rooms if r is not None and r != "corridor"})
        message: dict[str, Any] = {
            "type": "map", "scenario": sc.name, "grid": bool(sc.is_grid),
            "rooms": [labels.index(str(r)) if r is not None and str(r) in labels else -1
                      for r in rooms],
            "candidates": [int(i) for i in tb.target_index],
            "actions": list(tb.action_names), "role": self.config["play"]["role"],
            "you": self.agent, "max_steps": int(self.episode.env.max_cycles),
            "drones": len(self.episode.drones),
            "drone_intent": self.config["play"]["drone_intent"],
            "hazards": self.episode.env.hazards is not None,
            "view": self.episode.env.sensor.views(tb).hops > 0}
        if sc.is_grid:
            rows, cols = sc.graph.graph["shape"]
            message.update(rows=int(rows), cols=int(cols),
                           cells=[[int(r), int(c)] for r, c in tb.nodes])
        else:
            layout = layout_positions(sc.graph)
            xy = np.array([layout[n] for n in tb.nodes], dtype=float)
            xy -= xy.min(axis=0)
            xy /= max(float(xy.max()), 1e-9)
            message.update(points=np.round(xy, 4).tolist(),
                           edges=[[int(i), int(j)] for i in range(tb.n_nodes)
                                  for j in tb.neighbors[i] if j > i])
        return message

    def legal_moves(self) -> dict[str, int]:
        """The person's moves this step: action name -> the node it leads to."""
        here = self._state().position(self.agent)
        tb = self.tables
        return {tb.action_names[a]: int(tb.action_next[here, a]) for a in range(tb.n_actions)
                if tb.action_mask[here, a]}

    def view(self) -> dict[str, Any]:
        """The state message for the current step; the person's reaction time is counted
        from here. Playing a responder, the drone has decided its move already (it cannot
        see this step's moves), and the page shows where it is heading."""
        with self.lock:
            return self._view()

    def _view(self) -> dict[str, Any]:
        message: dict[str, Any] = {"type": "state", "step": self.step, "trial": self.trial,
                                   "moves": self.legal_moves(), "time_limit_s": self.limit_s,
                                   **self._picture()}
        if self.episode.policy is not None:  # drones beside the person
            actions = self.episode.drone_actions()  # decided now, shown or not
            belief = self.episode.policy.belief
            if self.config["play"]["drone_intent"]:
                message["drones_next"] = {
                    drone: int(self.tables.action_next[message["agents"][drone], action])
                    for drone, action in actions.items()}
                message["drone_next"] = message["drones_next"].get(DRONE)
                message["belief"] = None if belief is None else \
                    [round(float(w), 4) for w in belief.target_weights()]
        self._shown_at = time.monotonic()
        return message

    def _picture(self) -> dict[str, Any]:
        """Where everybody is, as far as the person may see: everything beside the drone,
        or what the drone's sensor shows (and where each responder was last seen)."""
        state = self._state()
        picture: dict[str, Any] = {"you": self.agent, "node": state.position(self.agent),
                                   "belief": None}
        if self.agent == DRONE:
            seen = self._drone_view()
            picture["agents"] = {DRONE: state.drone, **{  # (the fleet's drones, where shared)
                drone_name(k + 1): node for k, node in enumerate(seen.fleet)}, **{
                responder_name(r): (node if node >= 0 else None)
                for r, node in enumerate(seen.responders)}}
            picture["last_seen"] = {responder_name(r): {"node": s[0], "step": s[1]}
                                    for r, s in enumerate(self._last_seen) if s is not None}
            picture["target"] = seen.target if seen.target >= 0 else None
        else:
            picture["agents"] = {**{drone_name(k): node for k, node in enumerate(state.drones)},
                                 **{responder_name(r): node
                                    for r, node in enumerate(state.responders)}}
            picture["target"] = state.believed[self.config["play"]["slot"]]
        env = self.episode.env
        views = env.sensor.views(self.tables)
        if views.hops > 0:  # what the drones' sensors cover from where they are
            covered: set[int] = set()
            for node in state.drones:
                lo, hi = views.start[node], views.start[node + 1]
                covered.update(views.nodes[lo:hi][views.detect[lo:hi] > 0].tolist())
            picture["view"] = sorted(covered)
        if env.hazards is not None:  # what the team's tablets show, and who was harmed
            picture["hazards"] = sorted(env.marked)
            picture["harm"] = {responder_name(r): c for r, c in enumerate(env.harm_counts)}
        return picture

    def _state(self) -> WorldState:
        return self.episode.state()

    def _drone_view(self) -> DroneObservation:
        """What the lead drone sees now (the fleet's, where it shares)."""
        return DroneObservation.parse(self.episode.obs[DRONE], len(self.config["responders"]),
                                      self.tables.n_nodes, len(self.episode.drones),
                                      self.config.get("share", "all") == "all")

    def over_message(self) -> dict[str, Any]:
        """The end, with where everybody ended up."""
        with self.lock:
            return {"type": "over", "success": self.episode.success, "steps": self.step,
                    "outcome": self.record["end"], "trial": self.trial,
                    "episode": self.episode_key, "moves": {}, **self._picture()}

    # -- the person's moves ------------------------------------------------------------------
    def move(self, message: Move) -> None:
        """Apply the person's move for the current step, or refuse it (:class:`Refused`)."""
        with self.lock:
            self._move(message)

    def _move(self, message: Move) -> None:
        if self.done:
            raise Refused("the episode is over; start the next one")
        if message.step != self.step:
            raise Refused(f"that move was for step {message.step}, but this is step "
                          f"{self.step}")
        moves = self.legal_moves()
        if message.action is not None:
            if message.action not in self.tables.action_names:
                self._refused += 1
                raise Refused(f"unknown move {message.action!r}; moves: "
                              f"{', '.join(self.tables.action_names)}")
            if message.action not in moves:
                self._refused += 1
                raise Refused(f"{message.action} is blocked here (a wall or the map's edge); "
                              f"possible: {', '.join(moves)}")
            name = message.action
        else:
            names = [a for a, node in moves.items() if node == message.node]
            if not names:
                self._refused += 1
                raise Refused(f"node {message.node} is not next to you; you can reach "
                              f"{sorted(set(moves.values()))} (your own node: stay)")
            name = names[0]
        self._apply(name, timed_out=False)

    def time_out(self, step: int) -> bool:
        """The step's time ran out: the person stays (recorded as a time-out). False when the
        step was already taken."""
        with self.lock:
            if self.done or step != self.step:
                return False
            self._apply(self.tables.action_names[0], timed_out=True)
            return True

    def abandon(self, why: str) -> None:
        """The person left (closed the page, quit) or the server stopped: the row keeps
        status ``abandoned`` with the steps played and why."""
        with self.lock:
            if self.done or self.record["end"] != "in progress":
                return
            self.record["end"] = why
            self._save()

    def _apply(self, name: str, timed_out: bool) -> None:
        shown = self._shown_at if self._shown_at is not None else time.monotonic()
        reaction = self.limit_s * 1000 if timed_out else (time.monotonic() - shown) * 1000
        self.episode.step({self.agent: self.tables.action_names.index(name)})
        self.record["actions"].append(name)
        self.record["reaction_ms"].append(round(reaction, 1))
        self.record["timed_out"].append(timed_out)
        self.record["refused"].append(self._refused)
        self._refused = 0
        self._shown_at = None
        self._note_sightings()
        if self.done:
            self.record["end"] = "found" if self.episode.success else "step limit"
        self._save()

    def _note_sightings(self) -> None:
        for r, node in enumerate(self._drone_view().responders):
            if node >= 0:
                self._last_seen[r] = (node, self.step)

    # -- the stored row ----------------------------------------------------------------------
    def _row(self) -> dict[str, Any]:
        """The row as it stands (before the episode exists: the reservation)."""
        row: dict[str, Any] = {
            "experiment": self.settings.experiment, "config_hash": self.key,
            "trial": self.trial, "config": self.config, "seed": self.seed,
            "version": airsar_marl.__version__, "status": "abandoned", "human": self.record,
            "attempts": 1}
        if self.episode is not None:
            result = self.episode.result()
            finished = self.done
            row.update(status="ok" if finished else "abandoned",
                       success=result.success if finished else None, steps=result.steps,
                       robs=result.robs, total_reward=result.total_reward,
                       harms=result.harms if "hazards" in self.config else None,
                       plan_ms_per_step=result.plan_ms_per_step if result.step_ms else None,
                       trajectory=[list(s) for s in result.trajectory], played=result.played,
                       replay=result.replay)
        return row

    def _save(self) -> None:
        self.store.write(self._row())
