"""The drone-policy interface the evaluation runs, and the baselines (DESIGN.md section 3).

A policy is reset for one episode with everything it may assume (scenario, team size, its
assumed responder models, the sensor, a seed) and then called once per step with the drone's
observation. Policies that keep a belief update it themselves with their previous action and
the new observation, and expose it (``policy.belief``) for rendering.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from airsar_marl import Scenario
from planners.belief import Belief, DroneObservation
from planners.beliefs import make_belief
from responders import ResponderModel

Node = Hashable


@dataclass(frozen=True)
class EpisodeSetup:
    """What a drone policy is told at the start of an episode.

    Attributes:
        scenario: the world (known to the drone).
        assumed_models: the drone's model of each responder (one per responder).
        sensor_range, detection_prob: the drone's sensor, as the environment's.
        seed: for the policy's own random draws.
        true_target: only for the oracle baseline; None otherwise.
    """

    scenario: Scenario
    assumed_models: tuple[ResponderModel | str | dict, ...]
    sensor_range: int = 0
    detection_prob: float = 1.0
    seed: int = 0
    true_target: Node | None = None


class DronePolicy(ABC):
    """Base class: ``reset(setup)``, then ``act(observation) -> action`` every step."""

    name: ClassVar[str] = ""
    #: Whether the policy is told the true target (only the oracle baseline is).
    needs_true_target: ClassVar[bool] = False

    def __init__(self) -> None:
        self.setup: EpisodeSetup | None = None
        self.belief: Belief | None = None
        self._last_action: int | None = None
        self._pending_update = False
        self.info: dict[str, Any] = {}

    def reset(self, setup: EpisodeSetup | Scenario, seed: int = 0, **options: Any) -> None:
        """Start an episode: ``reset(EpisodeSetup(...))``, or ``reset(scenario, seed,
        assumed_models=..., n_responders=1, sensor_range=0, detection_prob=1.0)`` (the
        assumed models default to the paper's goal seeker for every responder)."""
        if isinstance(setup, Scenario):
            n = int(options.pop("n_responders", 1))
            models = tuple(options.pop("assumed_models", ("goal_seeker",) * n))
            setup = EpisodeSetup(setup, models, seed=seed, **options)
        elif options:
            raise ValueError(f"options {sorted(options)} go with a Scenario, not an "
                             "EpisodeSetup")
        self.setup = self._adjust(setup)
        self._last_action = None
        self._pending_update = False
        self.belief = self._make_belief(self.setup)
        self._start(self.setup)

    def _start(self, setup: EpisodeSetup) -> None:  # noqa: B027 (an optional hook)
        """Hook: per-episode preparation of a policy (its belief is already made)."""

    def _adjust(self, setup: EpisodeSetup) -> EpisodeSetup:
        """Hook: a policy may replace parts of the setup (POMCP: its own assumed models)."""
        return setup

    def _make_belief(self, setup: EpisodeSetup) -> Belief | None:
        """The belief the policy keeps (default: the exact filter ``cF``)."""
        return make_belief("cF", setup.scenario, list(setup.assumed_models),
                           sensor_range=setup.sensor_range,
                           detection_prob=setup.detection_prob)

    def observe(self, observation: Any) -> None:
        """Bring the belief up to date with ``observation`` now, before the next ``act``
        (which then does not update again): replays draw the belief after every step."""
        if self.belief is not None and self._last_action is not None and \
                self._pending_update:
            self.belief.update(self._last_action, observation)
        self._pending_update = False

    def act(self, observation: Any) -> int:
        if self.setup is None:
            raise RuntimeError("call reset() before act()")
        tb = self.setup.scenario.tables
        obs = DroneObservation.parse(observation, len(self.setup.assumed_models), tb.n_nodes)
        if self.belief is not None and self._last_action is not None and \
                self._pending_update:
            self.belief.update(self._last_action, observation)
        action = int(self._choose(obs))
        self._pending_update = True
        if not 0 <= action < tb.n_actions:
            raise AssertionError(f"{self.name} chose action {action} outside the action space")
        self._last_action = action
        return action

    @abstractmethod
    def _choose(self, obs: DroneObservation) -> int:
        """The action for this step (the belief, if any, is already up to date)."""

    def _toward(self, here: int, candidate: int) -> int:
        """The first shortest-path action toward candidate index ``candidate``."""
        return int(self.setup.scenario.tables.next_hop[candidate, here])

    def _candidate(self, node: int) -> int:
        """The candidate index of node index ``node`` (a candidate target)."""
        return int(np.flatnonzero(self.setup.scenario.tables.target_index == node)[0])


class Sweep(DronePolicy):
    """Candidate (corner) sweep: the nearest-first tour from the start, fixed at reset; it
    skips only candidates it has already stood on. It reads nothing from the responders."""

    name = "sweep"

    def _make_belief(self, setup: EpisodeSetup) -> None:
        return None

    def _start(self, setup: EpisodeSetup) -> None:
        tb = setup.scenario.tables
        self.tour = tb.nearest_first_tour(tb.index[setup.scenario.drone_start], tb.target_index)
        self._leg = 0

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        if obs.target >= 0:  # seen within sensor range: go there
            return self._toward(obs.drone, self._candidate(obs.target))
        while self._leg < len(self.tour) and \
                tb.target_index[self.tour[self._leg]] == obs.drone:
            self._leg += 1
        if self._leg == len(self.tour):
            return 0
        return self._toward(obs.drone, self.tour[self._leg])


class GreedyNearest(DronePolicy):
    """Greedy: each step, head for the nearest candidate the belief (``cF`` under the assumed
    models) still allows, ties to the more probable; so it skips candidates that the
    responders' behaviour has ruled out."""

    name = "greedy"

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        weights = self.belief.target_weights()
        allowed = np.flatnonzero(weights > 0)
        best = min(allowed, key=lambda k: (int(tb.target_dist[k, obs.drone]), -weights[k], k))
        return self._toward(obs.drone, int(best))


class FollowResponder(DronePolicy):
    """Follow the responder: head for responder 0's most probable node under the belief (its
    sighting, when in view), and for the target once it is in view."""

    name = "follow"

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        if obs.target >= 0:
            return self._toward(obs.drone, self._candidate(obs.target))
        where = obs.responders[0]
        if where < 0:
            where = int(np.argmax(self.belief.responder_weights(0)))
        if where == obs.drone:
            return 0
        dist = tb.distances_from(where)
        moves = tb.action_next[obs.drone]
        closer = [a for a in range(1, tb.n_actions)
                  if tb.action_mask[obs.drone, a] and dist[moves[a]] < dist[obs.drone]]
        return closer[0] if closer else 0


class Oracle(DronePolicy):
    """Knows the target (``EpisodeSetup.true_target``) and takes a shortest path to it: the
    lower bound on steps."""

    name = "oracle"
    needs_true_target = True

    def _make_belief(self, setup: EpisodeSetup) -> None:
        if setup.true_target is None:
            raise ValueError("the oracle baseline needs EpisodeSetup.true_target")
        return None

    def _choose(self, obs: DroneObservation) -> int:
        sc = self.setup.scenario
        return self._toward(obs.drone, sc.targets.index(self.setup.true_target))


BASELINES: dict[str, type[DronePolicy]] = {cls.name: cls for cls in
                                           (Sweep, GreedyNearest, FollowResponder, Oracle)}
