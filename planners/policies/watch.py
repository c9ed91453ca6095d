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

import numpy as np

from planners.beliefs.base import DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.tour_value import tour_value
from planners.policies.watch_kernel import walks_value


class Watch(DronePolicy):
    """``Watch(route_cells=8, wait=16, failure_penalty=None)``: walks to the cells up to
    ``route_cells`` steps along each responder's likely route to each candidate, each followed
    by up to ``wait`` steps of waiting there; ``failure_penalty`` is added to the step limit
    for an episode that fails (default: the step limit). After each ``act``, ``info`` holds the
    chosen cell (``plan``, -1 for touring now), its value and the tour's."""

    name = "watch"

    def __init__(self, route_cells: int = 8, wait: int = 16,
                 failure_penalty: float | None = None, floor: float = 1e-5) -> None:
        super().__init__()
        for param, value in (("route_cells", route_cells), ("wait", wait)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"watch {param}={value!r}: must be an integer >= 0")
        if failure_penalty is not None and not (isinstance(failure_penalty, int | float)
                                                and failure_penalty >= 0):
            raise ValueError(f"watch failure_penalty={failure_penalty!r}: must be a number >= 0")
        self.route_cells = route_cells
        self.wait = wait
        self.failure_penalty = failure_penalty
        self.floor = floor

    @property
    def _penalty(self) -> float:
        return float(self.setup.limit if self.failure_penalty is None else self.failure_penalty)

    def _start(self, setup: EpisodeSetup) -> None:
        fm = self.belief.fm
        tables = fm.stacked
        self._tables = (tables["prob"], tables["next_node"], tables["next_mode"],
                        tables["n_modes"])
        self._scratch = np.zeros(fm.n_targets * int(tables["n_modes"].max()) * fm.n_nodes)
        self._view_pos = np.full(fm.n_nodes, -1, dtype=np.int64)
        self._dist_buffer = np.full(fm.n_nodes, -1, dtype=np.int64)
        self._visited = np.zeros(fm.n_nodes, dtype=np.int64)
        self._plan = -1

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
        cells = np.array(self.watch_cells(belief), dtype=np.int64)
        values, stops = self.walk_values(belief, cells)
        if len(cells) and values.min() < best_value - 1e-9:
            best = int(np.argmin(values))
            best_value, best_cell, best_stop = float(values[best]), int(cells[best]), \
                int(stops[best])
        self._plan = best_cell
        self.info = {"plan": best_cell, "stop": best_stop, "value": best_value,
                     "tour_value": tour.expected_cost}
        if best_cell < 0:
            return self.step_toward(obs.drone, int(tb.target_index[tour.tour[0]])) \
                if tour.tour else 0
        return self.step_toward(obs.drone, best_cell)

    def watch_cells(self, belief: CompleteFilter) -> list[int]:
        """The cells worth walking to and waiting at: the drone's own and its neighbours', and
        for each responder and candidate still possible, the responder's most probable node
        under that candidate and the next ``route_cells`` cells of its shortest route there."""
        tb = self.setup.scenario.tables
        here = belief.drone
        cells = dict.fromkeys([here, *(int(j) for j in tb.neighbors[here] if j >= 0)])
        if self._plan >= 0:  # the walk chosen last step stays on offer, so plans only improve
            cells[self._plan] = None
        active = np.flatnonzero(belief.w > 0)
        for factor in belief.factors:
            for k in active:
                codes, probs = factor.segment(int(k))
                if len(codes) == 0:
                    continue
                node = int(codes[int(np.argmax(probs))] % tb.n_nodes)
                cells[node] = None
                for _ in range(self.route_cells):
                    action = int(tb.next_hop[k, node])
                    if action == 0:
                        break
                    node = int(tb.action_next[node, action])
                    cells[node] = None
        return list(cells)

    def walk_values(self, belief: CompleteFilter, cells: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Each walk's expected cost (walking to ``cells[p]`` from the drone's node, waiting
        there and touring, at its best stopping step; ``inf`` where it cannot be reached in
        time) and that step."""
        fm = belief.fm
        tb = fm.tables
        base = np.cumsum([0, *(len(f.codes) for f in belief.factors[:-1])])
        offsets = np.stack([f.offsets + b for f, b in zip(belief.factors, base, strict=True)])
        codes = np.concatenate([f.codes for f in belief.factors])
        probs = np.concatenate([f.probs for f in belief.factors])
        prob, next_node, next_mode, n_modes = self._tables
        return walks_value(
            belief.w, offsets, codes, probs, prob, next_node, next_mode, n_modes, tb.neighbors,
            belief.drone, tb.distances_from(belief.drone), cells, self.wait, self.setup.limit - self.step,
            fm.sensor_range, fm.detection_prob, tb.target_index, tb.target_dist,
            tb.candidate_dist, self.step, self.setup.limit, self._penalty, self.floor,
            self._scratch, self._view_pos, self._dist_buffer, self._visited)
