"""Coordinated tours: the fleet keeps one belief and its drones choose in turn, each heading
for the first candidate of its best tour among those the drones before it have not taken."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from airsar_marl import drone_name
from planners.beliefs.base import Belief
from planners.drone_policy import EpisodeSetup
from planners.exact.values.tour_value import penalty_or_limit, tour_value
from planners.fleet.fleet_policy import FleetPolicy


class CoordinatedTours(FleetPolicy):
    """Each step, from the fleet's belief (its drones' sightings pooled: ``share=all``), drone
    0 takes the first candidate of its best candidate tour (the least expected steps under
    the belief's target weights), drone 1 the first of its best tour over the candidates
    left, and so on; a drone with none left tours them all. A confirmed survivor draws every
    drone. Read the responders through the belief, as the drone alone does."""

    name = "coordinated_tours"

    def __init__(self, failure_penalty: float | None = None) -> None:
        super().__init__()
        self.failure_penalty = failure_penalty
        self.belief: Belief | None = None

    def _start(self, setup: EpisodeSetup) -> None:
        if setup.share != "all":
            raise ValueError("coordinated tours plan on the fleet's belief: the drones must "
                             "share their sightings (share='all')")
        self.belief = setup.make_belief("cF")
        self._penalty = penalty_or_limit(self.failure_penalty, setup.limit)
        self._last: int | None = None
        self.step = 0

    def act(self, observations: Mapping[str, Any]) -> dict[str, int]:
        setup, belief = self.setup, self.belief
        tb = setup.scenario.tables
        lead = observations[drone_name(0)]  # (every drone's observation is the fleet's)
        if self._last is None:
            belief.observe_start(lead)
        else:
            belief.update(self._last, lead)
        obs = setup.parse(lead)
        nodes = [obs.drone, *obs.fleet]
        weights = belief.target_weights()
        taken = np.zeros(len(weights), dtype=bool)
        actions = {}
        for k, here in enumerate(nodes):
            if obs.target >= 0:
                goal = obs.target
            else:
                left = np.where(taken, 0.0, weights)
                if not left.sum() > 0:
                    left = weights
                tour = tour_value(tb, here, left, self.step, setup.limit, self._penalty).tour
                goal = int(tb.target_index[tour[0]]) if tour else here
                if tour:
                    taken[tour[0]] = True
            actions[drone_name(k)] = tb.first_step(here, goal)
        self._last = actions[drone_name(0)]
        self.step += 1
        return actions
