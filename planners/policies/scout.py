"""``scout``: a drone that keeps the responders safe as well as finding the survivor. It checks
the cells on each responder's likely route before the responder gets there.

Each decision it values a set of paths by the mission's cost: the expected steps to the survivor
(exactly under its belief, as the watch planner values its walks), plus ``harm_cost`` times the
expected harm the path leaves (:mod:`planners.policies.route_risk`: where the belief says the
responders are heading, what the hazard map says lies there, what the path senses first, and
where it ends the episode by finding the survivor).
The paths are:

- the tour of the candidates (the survivor alone);
- the watch planner's walks (to a cell on a responder's route, or beside the drone, and waiting);
- the routes themselves: flying to a cell along a responder's most likely route to a candidate
  and then along it toward the candidate, ahead of the responder.

It takes the first step of the cheapest. Without hazards it is the watch planner.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from airsar_marl.hazards import DEFAULT_HARM_COST
from planners.beliefs.base import DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.exact.values.tour_value import tour_value
from planners.policies.route_risk import INTENTIONS, likely_route, path_harm, threatened_harm
from planners.policies.watch import Watch, WatchConfig
from planners.policy_config import command_option


@dataclass(frozen=True)
class ScoutConfig(WatchConfig):
    """The scout's parameters: the watch planner's, and the safety objective's.

    Attributes:
        harm_cost: what one harm costs, in steps to the survivor (the mission's λ).
        horizon: how many steps ahead the responders' routes are predicted.
        route_entries: how many cells along each route a route path may join it at.
        intention: how the route prediction weighs the candidates: by the belief's target
            posterior (``belief``), or uniformly over those still possible (``uniform``).
    """

    harm_cost: float = field(default=DEFAULT_HARM_COST, metadata=command_option(
        "What one harm costs, in steps to the survivor, for --policy scout.", minimum=0))
    horizon: int = 40
    route_entries: int = 6
    intention: str = "belief"

    def __post_init__(self) -> None:
        super().__post_init__()
        cost = self.harm_cost
        if isinstance(cost, bool) or not isinstance(cost, int | float) or not cost >= 0:
            raise ValueError(f"scout harm_cost={cost!r}: must be a number >= 0")
        for name in ("horizon", "route_entries"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"scout {name}={value!r}: must be an integer >= 1")
        if self.intention not in INTENTIONS:
            raise ValueError(f"scout intention={self.intention!r}: one of "
                             f"{', '.join(INTENTIONS)}")


class Scout(Watch):
    """``Scout(harm_cost=50, horizon=40, ...)`` (:class:`ScoutConfig`): the watch planner's
    search for the survivor, with the harm each path leaves the responders priced in. After
    each ``act``, ``info`` holds the chosen path's kind and its survivor cost and harm."""

    name = "scout"
    Config = ScoutConfig

    def _choose(self, obs: DroneObservation) -> int:
        if obs.target >= 0 or self.hazard_map is None:
            return super()._choose(obs)
        belief = self.belief
        if not isinstance(belief, CompleteFilter):
            raise TypeError(f"the scout needs the exact filter cF or aF, not "
                            f"{type(belief).__name__}")
        cfg = self.config
        threat = threatened_harm(belief, self.hazard_map, cfg.horizon, cfg.intention)
        if not threat.sum() > 1e-9:
            return super()._choose(obs)
        tb = self.setup.scenario.tables
        limit, penalty = self.setup.limit, self._penalty
        tour = tour_value(tb, obs.drone, belief.target_weights(), self.step, limit, penalty)
        options = [("tour", self.tour_path(obs.drone, tour.tour), tour.expected_cost)]
        offer = self.watch_cells(belief)
        for cell, wait in offer.items():
            path = self.walk(belief, cell, wait)
            if len(path):
                options.append(("watch", path, None))
        options += [("route", path, None) for path in self.route_paths(belief, threat)]
        sensed = self.setup.sensor.views(tb)
        best = None
        for kind, path, survivor in options:
            if len(path) == 0:
                continue
            views = [(sensed.of(node), sensed.detect[sensed.start[node]:sensed.start[node + 1]])
                     for node in path.tolist()]
            harm = path_harm(threat, views, self._arrivals(path))
            if survivor is None:  # valued exactly only where it could beat the best so far
                cutoff = np.inf if best is None else best[0] - cfg.harm_cost * harm
                survivor = self.walk_events(belief, path, cutoff)[0]
            total = survivor + cfg.harm_cost * harm
            if best is None or total < best[0] - 1e-9:
                best = (total, kind, path, survivor, harm)
        total, kind, path, survivor, harm = best
        self.info = {"plan": kind, "goal": int(path[-1]), "value": total,
                     "survivor_cost": survivor, "harm": harm,
                     "threat": float(threat.sum())}
        return self.step_toward(obs.drone, int(path[0]))

    def _arrivals(self, path: np.ndarray) -> list[int]:
        """For each candidate, the index of the path's first step onto it (where the episode
        ends if the survivor is there), or the horizon where the path never reaches it."""
        index = {int(node): s for s, node in reversed(list(enumerate(path)))}
        return [index.get(int(node), self.config.horizon)
                for node in self.setup.scenario.tables.target_index]

    def tour_path(self, here: int, tour: tuple[int, ...]) -> np.ndarray:
        """The drone's nodes touring the candidates ``tour`` (in order) from ``here``, over
        the horizon at most."""
        tb = self.setup.scenario.tables
        path: list[int] = []
        for k in tour:
            goal = int(tb.target_index[k])
            while here != goal and len(path) < self.config.horizon:
                here = tb.step(here, self.step_toward(here, goal))
                path.append(here)
        return np.array(path, dtype=np.int64)

    def route_paths(self, belief: CompleteFilter, threat: np.ndarray) -> list[np.ndarray]:
        """For each responder and each candidate it may head for (the most probable first,
        at most three), from its most probable node: fly to a cell of its route (as it plans
        it, around the marks) and on along the route, ahead of it."""
        routes = []
        order = np.argsort(-belief.w, kind="stable")[:3]
        for r in range(len(belief.factors)):
            for k in order:
                if belief.w[k] > 0:
                    route = likely_route(belief, r, int(k), self.config.horizon)
                    if route:
                        routes.append(route)
        paths = []
        for route in routes:
            at_risk = [j for j, c in enumerate(route) if threat[:, :, c].sum() > 1e-9]
            if not at_risk:
                continue
            picks = np.unique(np.linspace(0, len(at_risk) - 1,
                                          min(self.config.route_entries, len(at_risk)))
                              .round().astype(int))
            for j in (at_risk[p] for p in picks):
                path = list(self.walk(belief, route[j], 0)) if route[j] != belief.drone \
                    else []
                path += route[j + 1:]
                if path:
                    paths.append(np.array(path[:self.config.horizon], dtype=np.int64))
        return paths
