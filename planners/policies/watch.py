"""``watch``: a planner that goes and watches. It plans over moves that take many steps,
because on a real map that is what finding a responder's goal takes: walk to a cell where the
responders will pass if they head for some candidates and not for others, wait there, and race
once they show up (or once waiting stops paying).

At each decision it values, exactly under its belief, a set of such walks: to each cell on each
responder's likely route to each candidate still possible (from where the responder most
probably is, a few cells along), to the drone's neighbours and its own cell, each followed by
waiting there. A walk ends on the first sighting (of a responder or the target) and the drone
then tours the candidates from its posterior; while it sees nothing, it may stop at any step
and tour. Each walk is worth its best stopping step (:mod:`planners.policies.watch_kernel`),
and the drone takes the first step of the best walk, or of the tour when no walk beats touring
now. Every value is a plan the drone could follow to the end, so replanning each step can only
do better than the plan it chose: under its assumed models, no worse in expectation than
touring the candidates from its belief, and so than the sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.beliefs.base import DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.values.tour_value import check_failure_penalty, penalty_or_limit, tour_value
from planners.policies.watch_kernel import path_value, walks_value
from planners.policy_config import PolicyConfig


@dataclass(frozen=True)
class WatchConfig(PolicyConfig):
    """The watch planner's parameters.

    Attributes:
        route_cells: how far along each responder's likely route to each candidate the cells
            to walk to lie, in steps.
        wait: the least a walk waits at its cell, in steps (it waits as long as the
            responder takes to arrive).
        sources: from how many of each responder's most probable nodes its routes start.
        failure_penalty: added to the step limit for an episode that fails (None: the step
            limit).
        floor: states under this share of their candidate's probability are not carried
            along a walk.
        max_outcomes: the sightings a step may bring (each responder unseen or seen at each
            node in view) that are valued one by one; beyond, as a camera's view over a team
            brings, two or more responders seen at once are toured as one outcome, an upper
            bound on their cost (one responder alone is always valued exactly).
    """

    route_cells: int = 24
    wait: int = 16
    sources: int = 1
    failure_penalty: float | None = None
    floor: float = 1e-5
    max_outcomes: int = 4096

    def __post_init__(self) -> None:
        for param, least in (("route_cells", 0), ("wait", 0), ("sources", 1),
                             ("max_outcomes", 1)):
            value = getattr(self, param)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"watch {param}={value!r}: must be an integer >= {least}")
        check_failure_penalty("watch", self.failure_penalty)
        floor = self.floor
        if isinstance(floor, bool) or not (isinstance(floor, int | float) and 0 <= floor < 1):
            raise ValueError(f"watch floor={floor!r}: must be a number in [0, 1)")


class Watch(DronePolicy):
    """``Watch(route_cells=24, wait=16, sources=1, failure_penalty=None, floor=1e-5,
    max_outcomes=4096)``
    (:class:`WatchConfig`): walks to the cells along each responder's likely route to each
    candidate, each followed by waiting there for as long as the responder takes to arrive.
    After each ``act``, ``info`` holds the chosen cell (``plan``, -1 for touring now), its
    stopping step, its value and the tour's."""

    name = "watch"
    Config = WatchConfig

    @property
    def _penalty(self) -> float:
        return penalty_or_limit(self.config.failure_penalty, self.setup.limit)

    def _start(self, setup: EpisodeSetup) -> None:
        fm = self.belief.fm
        self._model = fm.model
        self._scratch = np.zeros(self._model.steps.prob.shape[1])  # (one responder's codes)
        self._view_pos = np.full(fm.n_nodes, -1, dtype=np.int64)
        self._detect = np.zeros(fm.n_nodes)
        self.merged = np.zeros(0)  # (walk_events': the sightings valued as one, per step)
        self._dist_buffer = np.full(fm.n_nodes, -1, dtype=np.int64)
        self._visited = np.zeros(fm.n_nodes, dtype=np.int64)
        self._plan, self._plan_wait = -1, 0
        self._speeds = [responder_speed(fm, r) for r in range(fm.n_responders)]
        self._offsets = route_offsets(self.config.route_cells)

    def _shared(self) -> tuple:
        return (self._model,)

    def _choose(self, obs: DroneObservation) -> int:
        tb = self.setup.scenario.tables
        if obs.target >= 0:  # seen within sensor range: go there
            return self.step_toward(obs.drone, obs.target)
        belief = self.belief
        if not isinstance(belief, CompleteFilter):
            raise TypeError(f"the watch planner needs the exact filter cF or aF, not "
                            f"{type(belief).__name__}")
        limit, penalty = self.setup.limit, self._penalty
        tour = tour_value(tb, obs.drone, belief.target_weights(), self.step, limit, penalty)
        best_value, best_cell, best_stop = tour.expected_cost, -1, 0
        offer = self.watch_cells(belief)
        cells = np.fromiter(offer, dtype=np.int64, count=len(offer))
        waits = np.fromiter(offer.values(), dtype=np.int64, count=len(offer))
        values, stops = self.walk_values(belief, cells, waits, cutoff=best_value)
        if len(cells) and values.min() < best_value - 1e-9:
            best = int(np.argmin(values))
            best_value, best_cell, best_stop = float(values[best]), int(cells[best]), \
                int(stops[best])
            self._plan_wait = int(waits[best])
        self._plan = best_cell
        self.info = {"plan": best_cell, "stop": best_stop, "value": best_value,
                     "tour_value": tour.expected_cost}
        if best_cell < 0:
            return self.step_toward(obs.drone, int(tb.target_index[tour.tour[0]])) \
                if tour.tour else 0
        return self.step_toward(obs.drone, best_cell)

    def watch_cells(self, belief: CompleteFilter) -> dict[int, int]:
        """The cells worth walking to and waiting at, with how long to wait there at most:
        the drone's own and its neighbours' (``wait``), the last chosen one, and for each
        responder and candidate still possible, the cells of its shortest route there from
        where it most probably is (its next few, then ever sparser up to ``route_cells``
        ahead), each for as long as the responder takes to get there (``wait`` at least)."""
        tb = self.setup.scenario.tables
        here = belief.drone
        cells = dict.fromkeys([here, *(int(j) for j in tb.neighbors[here] if j >= 0)],
                              self.config.wait)
        if self._plan >= 0:  # the walk chosen last step stays on offer, so plans only improve
            cells[self._plan] = max(self._plan_wait, cells.get(self._plan, 0))
        active = np.flatnonzero(belief.w > 0)
        for factor, speed in zip(belief.factors, self._speeds, strict=True):
            for k in active:
                codes, probs = factor.segment(int(k))
                for e in np.argsort(-probs, kind="stable")[:self.config.sources]:
                    node = int(codes[e] % tb.n_nodes)
                    for ahead in range(self.config.route_cells + 1):
                        if ahead in self._offsets:
                            wait = max(self.config.wait, int(np.ceil(ahead / speed)) + 2)
                            cells[node] = max(wait, cells.get(node, 0))
                        action = int(tb.next_hop[k, node])
                        if action == 0:
                            break
                        node = int(tb.action_next[node, action])
        return cells

    def walk_values(self, belief: CompleteFilter, cells: np.ndarray, waits: np.ndarray,
                    cutoff: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Each walk's expected cost (walking to ``cells[p]`` from the drone's node, waiting
        there ``waits[p]`` steps at most and touring, at its best stopping step; ``inf`` where
        it cannot be reached in time) and that step. With a finite ``cutoff`` (the tour's
        cost, when planning) a walk is valued only until it shows it costs at least that or
        as much as a walk before it: values are exact below those, and the best walk is."""
        tb = belief.fm.tables
        return walks_value(
            belief.w, *_flat_factors(belief), belief.fm.model, tb.neighbors, belief.drone,
            tb.distances_from(belief.drone), cells, waits, self.setup.limit - self.step,
            self.step, self.setup.limit, self._penalty, self.config.floor, self._scratch,
            self._view_pos, self._detect, self._dist_buffer, self._visited,
            self.config.max_outcomes, cutoff)

    def walk(self, belief: CompleteFilter, cell: int, wait: int) -> np.ndarray:
        """The walk :meth:`walk_values` values for ``cell``: the drone's node after each step,
        along the shortest path it would take, then waiting at ``cell`` (``wait`` steps
        beyond the first at most)."""
        tb = self.setup.scenario.tables
        here, path = belief.drone, []
        length = min(self.setup.limit - self.step, max(tb.distance(here, cell), 1) + wait)
        while len(path) < length:
            here = tb.step(here, self.step_toward(here, cell))
            path.append(here)
        return np.array(path, dtype=np.int64)

    def walk_events(self, belief: CompleteFilter, path: np.ndarray, cutoff: float = np.inf
                    ) -> tuple[float, int, np.ndarray]:
        """Walking ``path`` from ``belief``: its value at the best stopping step, that step,
        and the probability that the walk ends on each step (the drone first sees a
        responder or the target then; last, that it sees nothing all along). With a finite
        ``cutoff``, as :meth:`walk_values` follows it: the probabilities stop where it
        stopped. (:attr:`merged` then holds, per step, the probability of the sightings
        valued as one outcome: see :class:`WatchConfig`'s ``max_outcomes``.)"""
        fm = belief.fm
        tb = fm.tables
        last_dist = tb.distances_from(int(path[-1])).astype(np.int64)
        events = np.zeros(len(path) + 1)
        self.merged = np.zeros(len(path))
        value, stop = path_value(
            belief.w, *_flat_factors(belief), belief.fm.model, path, self.step,
            self.setup.limit, self._penalty, self.config.floor, last_dist, self._scratch,
            self._view_pos, self._detect, events, self.merged, self.config.max_outcomes,
            cutoff)
        return float(value), int(stop), events


def _flat_factors(belief: CompleteFilter) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The belief's responder factors as the kernels take them: offsets ``[r, k]`` into one
    array of codes and one of probabilities."""
    base = np.cumsum([0, *(len(f.codes) for f in belief.factors[:-1])])
    offsets = np.stack([f.offsets + b for f, b in zip(belief.factors, base, strict=True)])
    codes = np.concatenate([f.codes for f in belief.factors])
    probs = np.concatenate([f.probs for f in belief.factors])
    return offsets, codes, probs


def route_offsets(route_cells: int) -> frozenset[int]:
    """How far along a route the watch cells lie: 0 to 4, then about a third further each
    time, up to ``route_cells``."""
    offsets, ahead = set(range(min(route_cells, 4) + 1)), 4
    while ahead < route_cells:
        ahead = min(route_cells, max(ahead + 1, round(ahead * 4 / 3)))
        offsets.add(ahead)
    return frozenset(offsets)


def responder_speed(fm, r: int) -> float:
    """How many steps closer to its believed target responder ``r`` gets per step, on
    average over where it may start, under its assumed model (at least 0.05): how long the
    drone must wait for it to come."""
    tb = fm.tables
    compiled = fm.compiled[r]
    segments = fm.initial_segments(r)
    progress, total = 0.0, 0.0
    for seg in segments:
        for code, p in seg.items():
            believed, mode, node = fm.decode(r, code)
            goal = tb.target_dist[believed]
            nxt = compiled.next_node[believed, mode, node]
            gain = goal[node] - goal[nxt]
            progress += p * float((compiled.prob[believed, mode, node] * gain).sum())
            total += p
    return max(0.05, progress / total) if total > 0 else 1.0
