"""Coordinated drones: the fleet keeps one belief and divides the search. Each step the
candidates still possible are split among the drones, the split whose tours would find the
survivor soonest (:mod:`planners.fleet.fleet_tours`), and each drone plans with its own
planner (the watch planner, the lookahead, ...) on the fleet's belief given that the survivor
is in its part: it watches the routes to its own candidates and tours them, so two drones do
not go to watch the same fork or search the same rooms, and what either sees reaches both."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from airsar_marl.tables import GraphTables
from planners.beliefs.base import Belief
from planners.beliefs.exact_filter import CompleteFilter
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.fleet.fleet_policy import IndependentDrones
from planners.fleet.fleet_tours import fleet_split

#: candidates under this share of the most probable one's weight are left out of the split
NEGLIGIBLE = 1e-6


class CoordinatedDrones(IndependentDrones):
    """Each step, from the fleet's belief (its drones' sightings pooled: ``share=all``), the
    candidates still possible are split by :func:`~planners.fleet.fleet_tours.fleet_split`
    into one part per drone, and each drone decides with its own policy on the belief given
    the survivor in its part; a drone left without a part, or given every candidate (a
    fleet of one), plans on the whole belief.
    ``policies`` as for :class:`IndependentDrones` (default ``watch``): planners that read the
    exact filter (``watch``, ``lookahead``, ``greedy``, ``recommended``, ...). After each
    ``act``, :attr:`parts` holds each drone's candidates. A drone a person flies takes no
    part: the fleet's own drones split the candidates, reading what the person's sees."""

    name = "coordinated"

    def __init__(self, policies: Sequence[DronePolicy | str | dict] | DronePolicy | str | dict
                 = "watch") -> None:
        super().__init__(policies)
        self.parts: list[list[int]] = []

    def _start(self, setup: EpisodeSetup) -> None:
        if setup.share != "all":
            raise ValueError("coordinated drones divide the fleet's belief: the drones must "
                             "share their sightings (share='all')")
        super()._start(setup)

    def act(self, observations: Mapping[str, Any]) -> dict[str, int]:
        self.observe(observations)
        self.parts, beliefs = divided_beliefs([policy.belief for policy in self.drones],
                                              self.setup.scenario.tables)
        actions = {}
        for name, policy, belief in zip(self.names, self.drones, beliefs, strict=True):
            if belief is None:
                actions[name] = policy.act(observations[name])
            else:
                with policy.planning_on(belief):
                    actions[name] = policy.act(observations[name])
        return actions


def divided_beliefs(beliefs: Sequence[Belief], tables: GraphTables
                    ) -> tuple[list[list[int]], list[CompleteFilter | None]]:
    """The fleet's belief divided among its drones (``beliefs``: the fleet's belief as each
    drone keeps it, from its own node): each drone's part of the candidates still possible
    (:func:`~planners.fleet.fleet_tours.fleet_split`), and the belief it plans on, its own
    given the survivor in its part (None where that is its own belief: a drone without a
    part, or with every candidate)."""
    for belief in beliefs:
        if not isinstance(belief, CompleteFilter):
            raise TypeError(f"coordinated drones divide the exact filter's belief, not "
                            f"{type(belief).__name__}: fly planners that keep cF or aF")
    w = beliefs[0].w
    possible = np.where(w > NEGLIGIBLE * w.max(), w, 0.0)
    nodes = [belief.drone for belief in beliefs]
    parts = fleet_split(tables.candidate_dist, tables.target_dist[:, nodes].T, possible)
    everything = int(np.count_nonzero(possible))
    divided: list[CompleteFilter | None] = []
    for belief, part in zip(beliefs, parts, strict=True):
        if 0 < len(part) < everything:
            mask = np.zeros(len(w), dtype=bool)
            mask[part] = True
            divided.append(belief.given(mask))
        else:
            divided.append(None)
    return parts, divided
