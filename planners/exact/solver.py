"""The reference solver: exact expectimax over the drone's beliefs, in plain Python, for small
scenarios. :class:`planners.exact.CompiledSolver` is the one the command line,
the reports and the ``optimal`` drone use; this one is what it is tested against.

The objective is the one ``airsar run`` reports: the expected number of steps until the drone
stands on the target, counting the step limit when it does not get there in time. Beliefs are
the exact filter ``cF`` under the responder models the drone assumes (for the optimum, the true
ones); a move branches on every observation it can bring, with the probability the belief gives
it. Equal beliefs reached by different histories are solved once (memoised by time, drone node
and belief). Two bounds prune and certify:

- below: every target found by the shortest path from here (what a drone that knew the target
  would need), at most the step limit;
- above: the best candidate tour from here, open loop (a policy the drone could follow), as
  :func:`planners.exact.values.tour_value.tour_value` values it.

The exact search (:meth:`BeliefSolver.exact`) tries moves best bound first and abandons one
as soon as it cannot beat the best found, with the tour as the value to beat from the start.
When it does not fit a time budget, a search limited to ``depth`` moves puts the bounds at its
frontier, so it returns a lower and an upper bound on the optimum, deepened while time lasts.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor
from planners.beliefs.base import Belief, DroneObservation
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.registry import make_belief
from planners.exact.values.tour_value import seen_target_value, tour_value
from responders import ResponderModel

#: a solve stops at this many belief nodes rather than exhaust the machine (the ``optimal``
#: policy then refuses)
DEFAULT_NODE_BUDGET = 20_000_000
#: scenarios larger than this (nodes x candidates x step limit) are not solved exactly
MAX_SIZE = 50_000


def exact_size(scenario: Scenario, limit: int | None = None) -> int:
    """The size that decides whether a scenario is solved exactly: nodes x candidates x the
    step limit (default: the scenario's)."""
    limit = scenario.max_steps if limit is None else limit
    return scenario.tables.n_nodes * len(scenario.targets) * int(limit)


def is_solvable(scenario: Scenario, limit: int | None = None) -> bool:
    """Whether the exact search takes on ``scenario`` (its size at most :data:`MAX_SIZE`)."""
    return exact_size(scenario, limit) <= MAX_SIZE


def check_solvable(scenario: Scenario, limit: int | None = None) -> None:
    """Refuse, naming its size, a scenario too large to solve exactly (see :data:`MAX_SIZE`)."""
    if not is_solvable(scenario, limit):
        size = exact_size(scenario, limit)
        limit = scenario.max_steps if limit is None else limit
        raise ValueError(f"scenario {scenario.name!r} is too large to solve exactly "
                         f"({scenario.tables.n_nodes} nodes x {len(scenario.targets)} "
                         f"candidates x {limit} steps = {size:,} > {MAX_SIZE:,})")


class SolverBudgetError(RuntimeError):
    """The belief space is larger than the solver was allowed to explore."""


class SolverTimeout(Exception):
    """The exact search ran out of its time budget (``solve`` then falls back to bounds)."""


@dataclass
class Bounds:
    """A certified interval on the optimal expected steps from one belief, the probability of
    finding the target within the limit under the best policy found, and that policy's move."""

    lower: float
    upper: float
    success_prob: float
    action: int

    @property
    def exact(self) -> bool:
        return self.upper - self.lower <= 1e-9


@dataclass
class SolveResult:
    """What a solver found: the bounds on the optimal expected steps (equal when solved), the
    probability of success under the best policy found, the search depth the bounds come
    from, nodes expanded, seconds, and why the search stopped short where it did (empty:
    solved, or the time budget spent). A find on the last step counts as many steps as a
    failure, so optimal policies can differ in success: the one given is the kept policy's,
    and two solvers can keep different ones."""

    lower: float
    upper: float
    success_prob: float
    depth: int
    nodes: int
    seconds: float
    stopped: str = ""
    exact: bool = field(init=False)

    def __post_init__(self) -> None:
        self.exact = self.upper - self.lower <= 1e-9

    @property
    def value(self) -> float | None:
        """The optimum when solved; None otherwise, since no point inside the bounds is any
        policy's value."""
        return self.upper if self.exact else None


class BeliefSolver:
    """Exact expectimax over ``cF`` beliefs of ``scenario`` with the drone assuming ``models``
    (one per responder), its sensor and the step limit (default: the scenario's).
    ``memoise=False`` searches every history (for tests); ``node_budget`` bounds the work."""

    def __init__(self, scenario: Scenario, models: Sequence[ResponderModel | str | dict], *,
                 sensor: Sensor = DEFAULT_SENSOR, limit: int | None = None,
                 memoise: bool = True, node_budget: int = DEFAULT_NODE_BUDGET) -> None:
        self.scenario = scenario
        self.tables = scenario.tables
        self.limit = int(scenario.max_steps if limit is None else limit)
        self.root = make_belief("cF", scenario, list(models), sensor=sensor)
        #: what the drone may see before its first move: (observation, probability, belief)
        self.starts = self.root.start_outcomes()
        self.memoise = memoise
        self.node_budget = node_budget
        self.nodes = 0
        self._memo: dict[tuple, Bounds] = {}
        self._deadline: float | None = None

    # -- bounds ------------------------------------------------------------------------------
    def lower_bound(self, belief: Belief, t: int) -> float:
        """Each target found by the shortest path from the drone's node, within the limit."""
        dist = self.tables.target_dist[:, belief.drone].astype(float)
        return float(np.sum(belief.target_weights() * np.minimum(t + dist, self.limit)))

    def upper_bound(self, belief: Belief, t: int) -> tuple[float, float]:
        """The best candidate tour's expected steps (late counts the limit) and success."""
        value = tour_value(self.tables, belief.drone, belief.target_weights(), t, self.limit,
                           0.0)
        return value.expected_cost, value.success_prob

    # -- the search --------------------------------------------------------------------------
    def _key(self, belief: CompleteFilter, t: int, frontier: int) -> tuple:
        """Time, frontier and the belief's fingerprint (its drone node included)."""
        return (t, frontier, *belief.fingerprint())

    def over_starts(self, bounds_of: Callable[[Belief], Bounds]) -> Bounds:
        """The bounds from the start: their expectation over what the drone sees before its
        first move, each start belief's from ``bounds_of`` (the action: the likeliest
        start's move)."""
        return start_bounds(self.starts, self.tables, self.limit, bounds_of)

    def bounds(self, belief: Belief, t: int, depth: int) -> Bounds:
        """Bounds on the optimal expected steps from ``belief`` after ``t`` steps, searching
        ``depth`` more moves exactly (the frontier holds the bounds)."""
        if t >= self.limit:
            return Bounds(float(self.limit), float(self.limit), 0.0, 0)
        if depth == 0:
            hi, success = self.upper_bound(belief, t)
            return Bounds(self.lower_bound(belief, t), hi, success, 0)
        key = self._key(belief, t, t + depth) if self.memoise else None
        if key is not None and key in self._memo:
            return self._memo[key]
        self._count_node()
        best: Bounds | None = None
        for optimistic, a, parts in self._moves(belief, t):
            if best is not None and optimistic >= best.upper - 1e-12:
                break  # sorted: no later move can do better than the best found
            lo = hi = success = 0.0
            for p, found, after, _ in parts:
                if found is not None:
                    lo += p * found[0]
                    hi += p * found[0]
                    success += p * found[1]
                    continue
                child = self.bounds(after, t + 1, depth - 1)
                lo += p * child.lower
                hi += p * child.upper
                success += p * child.success_prob
            if best is None or hi < best.upper - 1e-15 or \
                    (abs(hi - best.upper) <= 1e-15 and lo < best.lower):
                best = Bounds(min(lo, best.lower) if best else lo, hi, success, a)
            else:
                best.lower = min(best.lower, lo)
        # a pruned move's value is at least its optimistic bound, which is at least the best
        # upper bound found: the node's lower bound is the least over the moves searched
        assert best is not None
        if key is not None:
            self._memo[key] = best
        return best

    def exact(self, belief: Belief, t: int, cutoff: float = np.inf) -> Bounds:
        """The optimal expected steps from ``belief`` after ``t`` steps, searched to the step
        limit with cutoffs: moves are tried best bound first, and a move is abandoned as soon
        as what is known of it (its outcomes searched so far, bounds for the rest) reaches
        the best found or ``cutoff``; each outcome is searched with the cutoff that would make
        it decide that. The result is exact (``lower == upper``), or, when every move is at
        least ``cutoff``, only a lower bound (``upper`` is infinite). Before any move is
        searched, the best candidate tour is the value to beat: it is a policy too."""
        if t >= self.limit:
            return Bounds(float(self.limit), float(self.limit), 0.0, 0)
        key = self._key(belief, t, -1) if self.memoise else None  # -1: no frontier
        known = self._memo.get(key) if key is not None else None
        if known is not None and (known.exact or known.lower >= cutoff):
            return known
        self._count_node()
        tb = self.tables
        tour = tour_value(tb, belief.drone, belief.target_weights(), t, self.limit, 0.0)
        first = int(tb.target_index[tour.tour[0]]) if tour.tour else belief.drone
        best = Bounds(tour.expected_cost, tour.expected_cost, tour.success_prob,
                      tb.first_step(belief.drone, first))
        searched = False  # whether ``best`` is a searched move's value (else the tour's)
        least_abandoned = np.inf
        tol = 1e-12
        for optimistic, a, parts in self._moves(belief, t):
            threshold = min(best.upper, cutoff)
            if optimistic >= threshold - tol:
                least_abandoned = min(least_abandoned, optimistic)
                break  # sorted by bound: no later move can do better either
            total, success, abandoned = optimistic, 0.0, False
            for p, found, after, bound in parts:
                if found is not None:
                    success += p * found[1]
                    continue
                rest = total - p * bound
                child = self.exact(after, t + 1, (threshold - rest) / p)
                total = rest + p * child.lower
                if not child.exact:  # at least its cutoff: this move reaches the threshold
                    abandoned = True
                    break
                success += p * child.success_prob
            if abandoned:
                least_abandoned = min(least_abandoned, total)
            elif total < best.upper - 1e-15 or (not searched and total <= best.upper + tol):
                best, searched = Bounds(total, total, success, a), True
        if best.upper <= cutoff + tol and (searched or best.upper <= least_abandoned + tol):
            result = best  # exact: a searched move, or the tour when nothing beats it
        else:  # every move is at least the cutoff
            result = Bounds(max(min(best.upper, least_abandoned), cutoff), np.inf, 0.0,
                            best.action)
        if key is not None:
            self._memo[key] = result
        return result

    def _moves(self, belief: Belief, t: int) -> list[tuple[float, int, list[tuple]]]:
        """Every legal move with its optimistic value (found outcomes at their cost, the others
        at their lower bound) and its outcomes as (probability, found, belief after, bound),
        best bound first."""
        tb = self.tables
        moves = []
        for a in range(tb.n_actions):
            if a and not tb.action_mask[belief.drone, a]:
                continue
            parts, optimistic = [], 0.0
            for obs, p, after in belief.outcomes(a):
                found = sighted_walk(tb, obs, t + 1, self.limit)
                bound = found[0] if found is not None else self.lower_bound(after, t + 1)
                parts.append((p, found, after, bound))
                optimistic += p * bound
            moves.append((optimistic, a, parts))
        return sorted(moves, key=lambda m: (m[0], m[1]))

    def _count_node(self) -> None:
        """One more belief node searched: within the node budget and the deadline."""
        self.nodes += 1
        if self._deadline is not None and time.perf_counter() > self._deadline:
            raise SolverTimeout
        if self.nodes > self.node_budget:
            raise SolverBudgetError(
                f"scenario {self.scenario.name!r}: more than {self.node_budget:,} belief nodes "
                f"({self.tables.n_nodes} nodes, {len(self.scenario.targets)} candidates, "
                f"{self.limit} steps); the exact solver is for small scenarios")

    def solve(self, time_budget_s: float | None = None, depth: int | None = None
              ) -> SolveResult:
        """The optimum from the start. Without ``depth``, the exact search (given half of
        ``time_budget_s``, if any); when it cannot finish, or with ``depth``, certified
        bounds from depth-limited searches, deepened one move at a time until the budget is
        spent (the last completed depth's bounds)."""
        start = time.perf_counter()
        if depth is None:
            self._deadline = None if time_budget_s is None else start + time_budget_s / 2
            try:
                best = self.over_starts(lambda start: self.exact(start, 0))
                return SolveResult(best.lower, best.upper, best.success_prob,
                                   self.limit, self.nodes, time.perf_counter() - start)
            except (SolverTimeout, SolverBudgetError):
                if time_budget_s is None:
                    raise
            finally:
                self._deadline = None
        result: Bounds | None = None
        done = 0
        memo, self._memo = self._memo, {}  # the exact search's entries stay for best_action
        if time_budget_s is not None:
            self._deadline = start + time_budget_s
        try:
            for d in range(1, (depth or self.limit) + 1):
                if depth is not None and d < depth and time_budget_s is None:
                    continue  # a fixed depth: only that one
                self._memo = {}  # a new frontier: nothing of the last one is reused
                try:
                    result = self.over_starts(lambda start, d=d: self.bounds(start, 0, d))
                except (SolverBudgetError, SolverTimeout):
                    if result is None:  # not even one move deep: the bounds of the start
                        self._deadline = None
                        result = self.over_starts(lambda start: self.bounds(start, 0, 0))
                    break  # the last completed depth's bounds
                done = d
                if result.exact or (time_budget_s is not None and
                                    time.perf_counter() - start > time_budget_s):
                    break
        finally:
            self._memo = memo
            self._deadline = None
        return SolveResult(result.lower, result.upper, result.success_prob, done,
                           self.nodes, time.perf_counter() - start)

    def best_action(self, belief: Belief, t: int) -> int:
        """The optimal move from ``belief`` after ``t`` steps (solved now if not yet)."""
        return self.exact(belief, t).action

    def policy_tree(self, moves: int = 2) -> list[tuple[DroneObservation, float, list]]:
        """The optimal policy's first ``moves`` moves (see :func:`start_policy_tree`)."""
        return start_policy_tree(self.best_action, self.starts, moves, self.limit)


def sighted_walk(tables, obs: DroneObservation, t: int, limit: int
                 ) -> tuple[float, float] | None:
    """When ``obs``, ``t`` steps in, shows the target: the final steps (the drone walks
    straight there; the limit if it cannot make it) and whether that is in time. None
    otherwise."""
    if obs.target < 0:
        return None
    walk = seen_target_value(tables, obs.drone, obs.target, t, limit, 0.0)
    return walk.expected_cost, walk.success_prob


def start_bounds(starts: list[tuple[DroneObservation, float, Belief]], tables, limit: int,
                 bounds_of: Callable[[Belief], Bounds]) -> Bounds:
    """Bounds from the start, over what the drone sees before its first move (``starts``,
    :meth:`Belief.start_outcomes`): a sighted target's walk or the start belief's
    ``bounds_of``, weighed by the observation's probability."""
    lower = upper = success = 0.0
    action, likeliest = 0, -1.0
    for obs, p, after in starts:
        walk = sighted_walk(tables, obs, 0, limit)
        part = Bounds(walk[0], walk[0], walk[1], 0) if walk is not None else bounds_of(after)
        lower += p * part.lower
        upper += p * part.upper
        success += p * part.success_prob
        if p > likeliest:
            action, likeliest = part.action, p
    return Bounds(lower, upper, success, action)


def start_policy_tree(best_action: Callable[[Belief, int], int],
                      starts: list[tuple[DroneObservation, float, Belief]], moves: int,
                      limit: int) -> list[tuple[DroneObservation, float, list]]:
    """A policy's first ``moves`` moves after each start observation (``starts``, with its
    probability; no moves where it shows the target), as :func:`policy_tree` gives them."""
    return [(obs, p, [] if obs.target >= 0 else
             policy_tree(best_action, after, 0, moves, limit)) for obs, p, after in starts]


def policy_tree(best_action: Callable[[Belief, int], int], belief: Belief, t: int, moves: int,
                limit: int) -> list[tuple[int, list[tuple[DroneObservation, float, list]]]]:
    """A policy's first ``moves`` moves from ``belief`` after ``t`` steps, as ``best_action``
    chooses them: the move, then per observation (with its probability) the subtree below it
    (none where the target is seen)."""
    if moves == 0 or t >= limit:
        return []
    action = best_action(belief, t)
    branches = []
    for obs, p, after in belief.outcomes(action):
        below = [] if obs.target >= 0 else \
            policy_tree(best_action, after, t + 1, moves - 1, limit)
        branches.append((obs, p, below))
    return [(action, branches)]
