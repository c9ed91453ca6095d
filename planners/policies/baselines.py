"""The baselines every planner is compared with: the candidate sweep, greedy nearest
candidate, following the responder, and two privileged yardsticks: the oracle that knows the
target and the informed control that is told the responders' cells."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.beliefs.base import DroneObservation, with_responders_at
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.policies.lookahead import Lookahead, LookaheadConfig


class Sweep(DronePolicy):
    """Candidate (corner) sweep: the nearest-first tour from the start, fixed at reset; it
    skips only candidates it has already stood on. It reads nothing from the responders."""

    name = "sweep"
    uses_assumed_models = False

    def _make_belief(self, setup: EpisodeSetup) -> None:
        return None

    def _start(self, setup: EpisodeSetup) -> None:
        tb = setup.scenario.tables
        self.tour = tb.nearest_first_tour(tb.index[setup.scenario.drone_start], tb.target_index)
        self._leg = 0

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        if obs.target >= 0:  # seen within sensor range: go there
            return self.step_toward(obs.drone, obs.target)
        while self._leg < len(self.tour) and \
                tb.target_index[self.tour[self._leg]] == obs.drone:
            self._leg += 1
        if self._leg == len(self.tour):
            return 0
        return self.step_toward(obs.drone, int(tb.target_index[self.tour[self._leg]]))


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
        return self.step_toward(obs.drone, int(tb.target_index[best]))


class FollowResponder(DronePolicy):
    """Follow the responder: head for responder 0's most probable node under the belief (its
    sighting, when in view), and for the target once it is in view."""

    name = "follow"

    def _choose(self, obs: DroneObservation) -> int:
        if obs.target >= 0:
            return self.step_toward(obs.drone, obs.target)
        where = obs.responders[0]
        if where < 0:
            where = int(np.argmax(self.belief.responder_weights(0)))
        return self.step_toward(obs.drone, where)


class Oracle(DronePolicy):
    """Knows the target (``EpisodeSetup.true_target``) and takes a shortest path to it: the
    lower bound on steps."""

    name = "oracle"
    needs_true_target = True
    privileged = True
    uses_assumed_models = False

    def _make_belief(self, setup: EpisodeSetup) -> None:
        if setup.true_target is None:
            raise ValueError("the oracle baseline needs EpisodeSetup.true_target")
        return None

    def _choose(self, obs: DroneObservation) -> int:
        sc = self.setup.scenario
        return self.step_toward(obs.drone, sc.tables.index[self.setup.true_target])


@dataclass(frozen=True)
class InformedConfig(LookaheadConfig):
    """The informed control's parameters: the lookahead's, one move deep by default."""

    depth: int = 1


class Informed(Lookahead):
    """The informed control: told every responder's cell each step (a privileged channel, as
    the oracle is told the target), it updates its exact belief as if it saw the responders
    wherever they are, and plays the lookahead one move deep on it (``depth``). The gap between
    the sweep and it is what watching the responders is worth to a drone that sees them all
    the time; a real drone collects some of it."""

    name = "informed"
    privileged = True
    needs_responder_cells = True
    Config = InformedConfig

    def __init__(self, *args, **params) -> None:
        super().__init__(*args, **params)
        self._cells: tuple[int, ...] | None = None

    def _start(self, setup: EpisodeSetup) -> None:
        self._cells = None

    def tell(self, responder_cells: tuple[int, ...]) -> None:
        self._cells = tuple(int(c) for c in responder_cells)

    def _update_belief(self, observation) -> None:
        if self._cells is not None:  # the sensor's view, with every responder seen
            observation = with_responders_at(observation, self._cells,
                                             self.setup.n_drones)
        super()._update_belief(observation)


BASELINES: dict[str, type[DronePolicy]] = {cls.name: cls for cls in
                                           (Sweep, GreedyNearest, FollowResponder, Oracle,
                                            Informed)}
