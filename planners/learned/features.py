"""What a learned drone sees: features of the drone's belief (the exact filter), of one fixed
length for a scenario and team, so any reinforcement-learning library can train on them.

Two feature sets:

- ``belief`` (the default): where the probable candidates are from here. The target marginal;
  per candidate, its distance from the drone and whether it can still be reached in time; per
  action, the probability mass of the candidates it is a first shortest step toward, whether
  it is the first step of the belief's candidate tour, and its expected cost (a move, then
  the tour, over every observation it can bring) above the best move's; the tour's expected
  steps left and the steps left; per responder, whether it is seen now, the probability that
  it is on the drone's node and on each node one move away, and its expected distance from the
  drone; the drone's position (one-hot on scenarios of at most ``ONEHOT_MAX_NODES`` nodes, its grid
  coordinates on grids).
- ``onehot``: the drone's node one-hot, the target marginal and the fraction of the step limit
  used (enough on ``small``, not on a floor plan).

Distances and step counts are divided by the step limit, so every feature lies in [-1, 1]
(a distance beyond the limit reads 1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from airsar_marl import Scenario
from planners.beliefs.exact_filter import CompleteFilter
from planners.exact.values.expectimax import move_costs
from planners.exact.values.tour_value import penalty_or_limit, tour_value

#: scenarios up to this many nodes get the drone's node one-hot in the ``belief`` features
ONEHOT_MAX_NODES = 512


@dataclass(frozen=True)
class FeatureLayout:
    """The features of one scenario and team: their names, in order, and how many."""

    names: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.names)


class BeliefFeatures:
    """The feature vector of a belief, ``steps_taken`` steps into an episode of ``limit``
    steps, for one scenario, team size and feature set (``belief`` or ``onehot``); a failed
    episode is charged ``failure_penalty`` steps beyond the limit in the tour's value (default:
    the limit), as the planners charge it."""

    def __init__(self, scenario: Scenario, n_responders: int, feature_set: str = "belief",
                 limit: int | None = None, failure_penalty: float | None = None) -> None:
        if feature_set not in FEATURE_SETS:
            raise ValueError(f"feature set {feature_set!r}: choose one of "
                             f"{', '.join(FEATURE_SETS)}")
        if n_responders < 1:
            raise ValueError(f"n_responders={n_responders}: a team has at least one responder")
        self.scenario = scenario
        self.tables = scenario.tables
        self.n_responders = n_responders
        self.feature_set = feature_set
        self.limit = int(limit if limit is not None else scenario.max_steps)
        self.failure_penalty = penalty_or_limit(failure_penalty, self.limit)
        self._compute, names = FEATURE_SETS[feature_set](self)
        self.layout = FeatureLayout(tuple(names))

    @property
    def size(self) -> int:
        return self.layout.size

    def __call__(self, belief: CompleteFilter, steps_taken: int,
                 seen: tuple[int, ...] | None = None) -> np.ndarray:
        """The features (float32); ``seen`` are the responders' node indices in the last
        observation (-1 where unseen; default: none seen)."""
        seen = seen if seen is not None else (-1,) * self.n_responders
        out = np.asarray(self._compute(belief, int(steps_taken), seen), dtype=np.float32)
        if out.shape != (self.size,):
            raise AssertionError(f"{self.feature_set} features: {out.shape}, expected "
                                 f"({self.size},)")
        return out

    def tour(self, belief: CompleteFilter, steps_taken: int):
        """The belief's candidate tour from the drone's node (its value charges failures as
        the features do)."""
        return tour_value(self.tables, belief.drone, belief.target_weights(), steps_taken,
                          self.limit, self.failure_penalty)

    # -- the feature sets ---------------------------------------------------------------------
    def _onehot_set(self) -> tuple[Callable, list[str]]:
        tb = self.tables
        names = [f"at[{i}]" for i in range(tb.n_nodes)] + \
            [f"w[{k}]" for k in range(len(tb.targets))] + ["time_used"]

        def compute(belief: CompleteFilter, steps_taken: int, seen: tuple[int, ...]):
            at = np.zeros(tb.n_nodes)
            at[belief.drone] = 1.0
            return np.concatenate([at, belief.target_weights(),
                                   [min(steps_taken / self.limit, 1.0)]])

        return compute, names

    def _belief_set(self) -> tuple[Callable, list[str]]:
        tb = self.tables
        k_range, a_range = range(len(tb.targets)), range(tb.n_actions)
        onehot = tb.n_nodes <= ONEHOT_MAX_NODES
        coords = _grid_coordinates(self.scenario)
        names = [f"w[{k}]" for k in k_range] + [f"dist[{k}]" for k in k_range] + \
            [f"reachable[{k}]" for k in k_range] + [f"toward[{a}]" for a in a_range] + \
            [f"tour_step[{a}]" for a in a_range] + [f"move_cost[{a}]" for a in a_range] + \
            ["tour_left", "steps_left"]
        for r in range(self.n_responders):
            names += [f"r{r}.seen", f"r{r}.here", *(f"r{r}.next[{a}]" for a in a_range),
                      f"r{r}.dist"]
        if coords is not None:
            names += ["row", "col"]
        if onehot:
            names += [f"at[{i}]" for i in range(tb.n_nodes)]
        limit = self.limit

        def compute(belief: CompleteFilter, steps_taken: int, seen: tuple[int, ...]):
            drone = belief.drone
            w = belief.target_weights()
            left = limit - steps_taken
            dist = tb.target_dist[:, drone].astype(np.float64)
            toward = np.zeros(tb.n_actions)
            np.add.at(toward, tb.next_hop[:, drone], w)
            tour = self.tour(belief, steps_taken)
            tour_step = np.zeros(tb.n_actions)
            if tour.tour:
                tour_step[tb.first_step(drone, int(tb.target_index[tour.tour[0]]))] = 1.0
            move_cost = np.ones(tb.n_actions)  # a move without an edge: the worst
            costs = move_costs(tb, belief, steps_taken, limit, self.failure_penalty, 1)
            best = min(costs.values())
            for a, cost in costs.items():
                move_cost[a] = min((cost - best) / limit, 1.0)
            parts = [w, np.minimum(dist / limit, 1.0), (dist <= left).astype(np.float64),
                     toward, tour_step, move_cost,
                     [min((tour.expected_cost - steps_taken) / limit, 1.0), left / limit]]
            moves, movable = tb.action_next[drone], tb.action_mask[drone]
            from_drone = tb.distances_from(drone)
            reach = np.where(from_drone >= 0, np.minimum(from_drone / limit, 1.0), 1.0)
            for r in range(self.n_responders):
                where = belief.responder_weights(r)
                total = where.sum()
                where = where / total if total > 0 else where
                parts += [[1.0 if seen[r] >= 0 else 0.0, where[drone]], where[moves] * movable,
                          [float(where @ reach)]]
            if coords is not None:
                parts.append(coords[drone])
            if onehot:
                at = np.zeros(tb.n_nodes)
                at[drone] = 1.0
                parts.append(at)
            return np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])

        return compute, names


#: the feature sets by name: each builds its computation and its feature names
FEATURE_SETS: dict[str, Callable[[BeliefFeatures], tuple[Callable, list[str]]]] = {
    "belief": BeliefFeatures._belief_set,
    "onehot": BeliefFeatures._onehot_set,
}


def _grid_coordinates(scenario: Scenario) -> np.ndarray | None:
    """Each node's (row, col) scaled to [0, 1] on grid scenarios; None on other graphs."""
    if not scenario.is_grid:
        return None
    cells = np.array(scenario.tables.nodes, dtype=np.float64)
    span = np.maximum(cells.max(axis=0) - cells.min(axis=0), 1.0)
    return (cells - cells.min(axis=0)) / span
