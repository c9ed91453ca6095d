"""The drone's belief over where the hazards are: one Bernoulli per cell.

Cells hold hazards independently, each by its prior (:class:`airsar_marl.hazards.Hazards`), and
everything the drone learns about a cell concerns that cell alone, so the belief stays a product
of one probability per cell, updated exactly:

- a marked cell holds a hazard (the drone sensed it, or a responder was harmed there);
- a cell in the sensor's reach that is not marked was missed: with detection probability ``d``
  its probability ``p`` becomes ``p (1 - d) / (p (1 - d) + 1 - p)`` (0 when ``d`` is 1), each
  step anew, as the environment draws each step anew, and once per drone whose reach it is
  in (in a fleet that shares its sightings, every drone's);
- a cell a responder is seen standing on, unmarked, holds none (a hazard there would have
  harmed it and been marked).

What the absence of a harm says about the cells a responder may have crossed unseen is not
used: it would tie the map to the belief over the responders.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from airsar_marl import Scenario, Sensor
from airsar_marl.hazards import Hazards


def marks_of(observation: Any) -> frozenset[int] | None:
    """The marked cells (node indices) an environment observation carries; None where it
    carries no hazard map (hazards off)."""
    if not isinstance(observation, Mapping) or "hazards" not in observation:
        return None
    return frozenset(np.flatnonzero(np.asarray(observation["hazards"])).tolist())


def harm_reports_of(observation: Any) -> tuple[int, ...] | None:
    """Where each responder reported a harm this step (node indices, -1: none), as an
    environment observation carries it; None where it carries none (hazards off)."""
    if not isinstance(observation, Mapping) or "harmed" not in observation:
        return None
    return tuple(int(c) for c in np.asarray(observation["harmed"]))


class HazardMap:
    """P(hazard) per node index, from the layer's prior and what the drone has learnt."""

    def __init__(self, hazards: Hazards, scenario: Scenario, sensor: Sensor) -> None:
        self.hazards = hazards
        self.tables = scenario.tables
        self.sensor = sensor
        self._p = hazards.prior(scenario).astype(np.float64, copy=True)
        self.marked: frozenset[int] = frozenset()

    @property
    def probabilities(self) -> np.ndarray:
        """P(hazard) in each cell (a read-only view)."""
        view = self._p.view()
        view.flags.writeable = False
        return view

    def observe(self, drones: Iterable[int], marked: Iterable[int],
                responders_seen: Iterable[int] = ()) -> HazardMap:
        """Absorb one step: the drones at node indices ``drones`` (each sensor's reach missed
        what is not marked there: each drone looks for itself), the ``marked`` cells, and the
        cells responders were seen on (-1 entries ignored)."""
        marked = frozenset(marked)
        views = self.sensor.views(self.tables)
        for drone in drones:
            lo, hi = views.start[drone], views.start[drone + 1]
            for cell, d in zip(views.nodes[lo:hi].tolist(), views.detect[lo:hi].tolist(),
                               strict=True):
                if cell not in marked and d > 0.0:
                    p = self._p[cell]
                    self._p[cell] = 0.0 if d >= 1.0 else p * (1 - d) / (p * (1 - d) + 1 - p)
        for cell in responders_seen:
            if cell >= 0 and cell not in marked:
                self._p[cell] = 0.0
        if marked:
            self._p[list(marked)] = 1.0
        self.marked = marked
        return self
