"""``escort``: a safety baseline that flies the responder's most likely route ahead of it.

Each step it takes the responder most at risk (the one whose route holds the most unmarked
hazard probability), its most probable node and its most probable goal under the belief, and
flies to the first cell of that route (as the responder plans it, around the marks) that may
still hold a hazard; with nothing left to check, it tours the candidates for the survivor.
It uses the goal posterior but prices nothing: a yardstick for the scout.
"""

from __future__ import annotations

import numpy as np

from planners.beliefs.base import DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.drone_policy import DronePolicy
from planners.exact.values.tour_value import tour_value
from planners.policies.route_risk import likely_route


class Escort(DronePolicy):
    """Flies ahead of the responder most at risk along its most likely route, checking the
    cells that may hold a hazard; tours the candidates when none is left (and without
    hazards)."""

    name = "escort"

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        if obs.target >= 0:
            return self.step_toward(obs.drone, obs.target)
        belief = self.belief
        if not isinstance(belief, CompleteFilter):
            raise TypeError(f"the escort needs the exact filter cF or aF, not "
                            f"{type(belief).__name__}")
        goal = self._next_check(belief) if self.hazard_map is not None else None
        self.info = {"check": -1 if goal is None else goal}
        if goal is not None:
            return self.step_toward(obs.drone, goal)
        tour = tour_value(tb, obs.drone, belief.target_weights(), self.step, self.setup.limit,
                          float(self.setup.limit))
        return self.step_toward(obs.drone, int(tb.target_index[tour.tour[0]])) \
            if tour.tour else 0

    def _next_check(self, belief: CompleteFilter) -> int | None:
        """The first cell that may hold a hazard on the most likely route of the responder
        whose route holds the most hazard probability."""
        p = self.hazard_map.probabilities
        marked = self.hazard_map.marked
        best, best_risk = None, 0.0
        k = int(np.argmax(belief.w))
        for r in range(len(belief.factors)):
            route = likely_route(belief, r, k, self.setup.limit)[1:]
            first = next((c for c in route if p[c] > 0 and c not in marked), None)
            risk = float(sum(p[c] for c in route if c not in marked))
            if first is not None and risk > best_risk:
                best, best_risk = first, risk
        return best
