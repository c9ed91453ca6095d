"""Certified bounds on the optimum of any scenario, compiled: heuristic search value iteration
over the drone's exact beliefs, the reference :class:`planners.exact.solver.BeliefSolver`'s
objective and beliefs in numba.

Every belief reached is a node of one graph (equal beliefs reached by different histories are
one node) holding two bounds on its optimal expected steps: below, what a drone told the
target would need (the relaxation in which the target is revealed now), raised as the node is
expanded to the expectation of its children's; above, the best of the candidate tour from
there and the moves searched (policies the drone can follow). Trials go down by the move of
least lower bound and the outcome that contributes the most to the gap, expand what they
reach, and back the bounds up; the lower bound is thus the relaxation in which the target is
revealed at the search's frontier, deepened where it matters. Run to the end, the bounds meet:
the optimum, exact. Stopped by a time budget, they are certified bounds.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from airsar_marl import Scenario, square_grid
from planners.beliefs.base import Belief, DroneObservation, FilterModel
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.registry import make_belief
from planners.exact import graph_kernels as gk
from planners.exact.solver import (
    DEFAULT_NODE_BUDGET,
    SolverBudgetError,
    SolveResult,
    policy_tree,
)
from responders import ResponderModel

#: a node whose bounds are this close is solved (the root's is the result's precision)
DEFAULT_TOLERANCE = 1e-10
#: the graph grows while its arrays, as they grow, hold at most this many GiB; then the
#: search stops
DEFAULT_MEMORY_GIB = 4.0
#: seconds the bounds of one world get when a report grades configurations against them
GRADING_BUDGET_S = 60.0
#: a batch of trials (and of node expansions) between checks of the clock, in seconds
BATCH_SECONDS = 0.25
#: ... grown at most this much from one batch to the next (later beliefs can be larger)
MAX_BATCH_GROWTH = 8.0
#: how much a full array of the graph grows: the first factor that fits the memory budget
GROWTH_FACTORS = (2.0, 1.5, 1.25, 1.125, 1.0625)


def problem_arrays(fm: FilterModel, limit: int) -> tuple:
    """The read-only arrays the kernels take, in the order :mod:`graph_kernels` reads them."""
    tb = fm.tables
    stacked = fm.stacked
    ball_start, ball_nodes = fm.ball
    candidate_of = np.full(tb.n_nodes, -1, dtype=np.int64)
    for k in range(len(tb.target_index) - 1, -1, -1):
        candidate_of[tb.target_index[k]] = k
    as_int = np.int64
    return (np.array([limit, tb.n_actions, tb.n_nodes], dtype=as_int),
            np.ascontiguousarray(tb.action_next, dtype=as_int),
            np.ascontiguousarray(tb.action_mask, dtype=np.bool_),
            np.ascontiguousarray(tb.target_dist.T, dtype=as_int),
            np.ascontiguousarray(tb.candidate_dist, dtype=as_int),
            np.ascontiguousarray(tb.next_hop, dtype=as_int),
            np.ascontiguousarray(tb.target_index, dtype=as_int),
            candidate_of,
            ball_start.astype(as_int), ball_nodes.astype(as_int),
            stacked["prob"], stacked["next_node"], stacked["next_mode"], stacked["n_modes"],
            np.array([fm.detection_prob]))


def canonical(belief: CompleteFilter) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A ``cF`` belief as the graph stores it: target weights, per responder its segments'
    offsets (empty where the target's weight is 0), then all codes and probabilities."""
    w = np.asarray(belief.w, dtype=np.float64)
    n_targets = len(w)
    off = np.zeros((len(belief.factors), n_targets + 1), dtype=np.int64)
    codes, probs = [], []
    for r, factor in enumerate(belief.factors):
        for k in range(n_targets):
            c, p = factor.segment(k) if w[k] > 0 else (factor.codes[:0], factor.probs[:0])
            off[r, k + 1] = off[r, k] + len(c)
            codes.append(c)
            probs.append(p)
    return (w, off, np.concatenate(codes).astype(np.int64),
            np.concatenate(probs).astype(np.float64))


_compiled = False


def compile_kernels() -> None:
    """Compile the search's kernels (or load them from numba's cache) on a tiny scenario,
    once a process: so that a solve's seconds are the search's, not a first run's compiling
    (21 s on this project's machine with an empty cache, 0.08 s with it)."""
    global _compiled
    if _compiled:
        return
    _compiled = True
    corridor = Scenario(square_grid(1, 4), (0, 1), ((0, 2),), ((0, 0), (0, 3)), 4,
                        name="warm-up")
    CompiledSolver(corridor, ["goal_seeker"]).solve()


def _allocate(shape: tuple[int, ...], dtype: type, zero: bool = False) -> np.ndarray:
    """An array of the graph, from numba's allocator (see :func:`graph_kernels.empty_ints`:
    with numpy's, huge pages took 1.5 s of system time in a 4-connected ``small`` search of
    6 s; 0.3 s without them)."""
    size = int(np.prod(shape))
    allocate = {np.dtype(np.int64): gk.empty_ints, np.dtype(np.float64): gk.empty_reals}
    flat = allocate[np.dtype(dtype)](size)
    if zero:
        flat[:] = 0
    return flat.reshape(shape)


@dataclass
class _Arrays:
    """The graph's arrays, grown by doubling, and by less near the memory budget (see
    :mod:`graph_kernels` for their layout)."""

    node_int: np.ndarray
    node_real: np.ndarray
    node_w: np.ndarray
    node_off: np.ndarray
    state_code: np.ndarray
    state_prob: np.ndarray
    act_int: np.ndarray
    act_real: np.ndarray
    out_child: np.ndarray
    out_real: np.ndarray
    table: np.ndarray
    counts: np.ndarray

    @classmethod
    def empty(cls, n_targets: int, n_responders: int, nodes: int = 1 << 12) -> _Arrays:
        table = cls._table_size(nodes)
        return cls(_allocate((nodes, gk.SEG + n_responders), np.int64),
                   _allocate((nodes, 5), np.float64), _allocate((nodes, n_targets), np.float64),
                   _allocate((nodes, n_responders, n_targets + 1), np.int64),
                   _allocate((nodes * 16,), np.int64), _allocate((nodes * 16,), np.float64),
                   _allocate((nodes * 4, 3), np.int64), _allocate((nodes * 4, 2), np.float64),
                   _allocate((nodes * 8,), np.int64), _allocate((nodes * 8, 4), np.float64),
                   _allocate((table,), np.int64, zero=True), np.zeros(4, dtype=np.int64))

    def as_tuple(self) -> tuple:
        return (self.node_int, self.node_real, self.node_w, self.node_off, self.state_code,
                self.state_prob, self.act_int, self.act_real, self.out_child, self.out_real,
                self.table, self.counts)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.as_tuple())

    def _new_rows(self, status: int, name: str, max_nodes: int, factor: float = 2.0) -> int:
        old = getattr(self, name).shape[0]
        rows = max(int(old * factor), old + 1)
        return min(rows, max_nodes) if status == gk.NODES_FULL else rows

    @staticmethod
    def _table_size(nodes: int) -> int:
        """The hash table for ``nodes`` nodes: a power of two at least four times as many."""
        return 1 << int(np.ceil(np.log2(4 * nodes)))

    def nbytes_after_growth(self, status: int, max_nodes: int, factor: float = 2.0) -> int:
        """What :meth:`grow` with ``factor`` would make the arrays hold, in bytes."""
        total = self.nbytes()
        for name in _GROWN[status]:
            old = getattr(self, name)
            total += (self._new_rows(status, name, max_nodes, factor) - old.shape[0]) * \
                old[:1].nbytes
        if status == gk.NODES_FULL:
            total += 8 * self._table_size(
                self._new_rows(status, "node_int", max_nodes, factor)) - self.table.nbytes
        return total

    def peak_nbytes_of_growth(self, status: int, max_nodes: int, factor: float = 2.0) -> int:
        """The most the arrays hold while :meth:`grow` runs: all of them grown, plus the old
        copy of the largest it replaces (each array is copied into its new one in turn)."""
        replaced = [getattr(self, name).nbytes for name in _GROWN[status]]
        if status == gk.NODES_FULL:
            replaced.append(self.table.nbytes)
        return self.nbytes_after_growth(status, max_nodes, factor) + max(replaced)

    def growth_within(self, status: int, max_nodes: int, max_bytes: int) -> float | None:
        """The largest of :data:`GROWTH_FACTORS` whose growth stays within ``max_bytes`` at
        its peak (None: not even the least): doubling while there is room, then what fits, so
        a search uses its memory budget instead of stopping up to half short of it."""
        for factor in GROWTH_FACTORS:
            if self.peak_nbytes_of_growth(status, max_nodes, factor) <= max_bytes:
                return factor
        return None

    def grow(self, status: int, max_nodes: int, factor: float = 2.0) -> None:
        """Grow the arrays the status names as full ``factor``-fold, nodes to at most
        ``max_nodes`` (the hash table with them, a power of two at least four times their
        number)."""
        for name in _GROWN[status]:
            old = getattr(self, name)
            new = _allocate((self._new_rows(status, name, max_nodes, factor), *old.shape[1:]),
                            old.dtype)
            new[:old.shape[0]] = old
            setattr(self, name, new)
        if status == gk.NODES_FULL:
            self.table = _allocate((self._table_size(self.node_int.shape[0]),), np.int64)
            gk.rehash(self.as_tuple())  # (which clears the table first)


#: the arrays each kernel status names as full
_GROWN = {gk.NODES_FULL: ("node_int", "node_real", "node_w", "node_off"),
          gk.STATES_FULL: ("state_code", "state_prob"),
          gk.ACTIONS_FULL: ("act_int", "act_real"),
          gk.OUTCOMES_FULL: ("out_child", "out_real")}


class CompiledSolver:
    """Bounds on the optimal expected steps of ``scenario`` with the drone assuming ``models``
    (one per responder), its sensor and the step limit (default: the scenario's): the same
    objective and beliefs as :class:`planners.exact.solver.BeliefSolver`, which it is tested
    against. ``memory_gib`` and ``node_budget`` bound the graph; ``tolerance`` is how close
    bounds must be for a node to count as solved."""

    def __init__(self, scenario: Scenario, models: Sequence[ResponderModel | str | dict], *,
                 sensor_range: int = 0, detection_prob: float = 1.0, limit: int | None = None,
                 memory_gib: float = DEFAULT_MEMORY_GIB, node_budget: int = DEFAULT_NODE_BUDGET,
                 tolerance: float = DEFAULT_TOLERANCE) -> None:
        if not memory_gib > 0:
            raise ValueError(f"memory_gib must be > 0, got {memory_gib!r}")
        compile_kernels()
        self.scenario = scenario
        self.tables = scenario.tables
        self.limit = int(scenario.max_steps if limit is None else limit)
        if self.limit < 1:
            raise ValueError(f"the step limit must be at least 1, got {self.limit}")
        self.root = make_belief("cF", scenario, list(models), sensor_range=sensor_range,
                                detection_prob=detection_prob)
        self.problem = problem_arrays(self.root.fm, self.limit)
        self.memory_bytes = int(memory_gib * 2 ** 30)
        self.node_budget = node_budget
        self.tolerance = tolerance
        self.seconds = 0.0
        self._arrays = self._empty_graph()
        self._path = np.empty(self.limit + 2, dtype=np.int64)
        self.root_node = self.node_of(self.root, 0)

    # -- the graph ---------------------------------------------------------------------------
    def _empty_graph(self) -> _Arrays:
        return _Arrays.empty(len(self.scenario.targets), self.root.fm.n_responders,
                             nodes=min(1 << 12, self.node_budget + 1))

    @property
    def nodes(self) -> int:
        """Belief nodes in the graph."""
        return int(self._arrays.counts[0])

    @property
    def expanded(self) -> int:
        """Belief nodes expanded (searched one move deeper)."""
        a = self._arrays
        return int(np.count_nonzero(a.node_int[:a.counts[0], gk.FIRST_ACT] >= 0))

    def _grow(self, status: int) -> None:
        """Make room, or refuse beyond the memory budget and the node budget."""
        if status == gk.NODES_FULL and self.nodes > self.node_budget:
            raise SolverBudgetError(
                f"scenario {self.scenario.name!r}: more than {self.node_budget:,} belief nodes "
                f"({self.tables.n_nodes} nodes, {len(self.scenario.targets)} candidates, "
                f"{self.limit} steps)")
        factor = self._arrays.growth_within(status, self.node_budget + 1, self.memory_bytes)
        if factor is None:
            raise SolverBudgetError(
                f"scenario {self.scenario.name!r}: the belief graph outgrew its memory budget "
                f"({self.memory_bytes / 2 ** 30:.3g} GiB at {self.nodes:,} belief nodes)")
        self._arrays.grow(status, self.node_budget + 1, factor)

    def node_of(self, belief: CompleteFilter, t: int) -> int:
        """The graph node of ``belief`` after ``t`` steps (added if it is new)."""
        w, off, codes, probs = canonical(belief)
        while True:
            n = gk.add_node(self.problem, self._arrays.as_tuple(), int(t), int(belief.drone),
                            w, off, codes, probs)
            if n >= 0:
                return int(n)
            self._grow(-n)

    def bounds_of(self, n: int) -> tuple[float, float, float, int]:
        """Node ``n``'s lower bound, upper bound, the upper bound's success and first move."""
        a = self._arrays
        return (float(a.node_real[n, gk.LOWER]), float(a.node_real[n, gk.UPPER]),
                float(a.node_real[n, gk.SUCCESS]), int(a.node_int[n, gk.BEST]))

    # -- searching ---------------------------------------------------------------------------
    def search(self, node: int, time_budget_s: float | None = None) -> bool:
        """Trials from ``node`` until its bounds meet (True) or ``time_budget_s`` is spent
        (False). Raises :class:`SolverBudgetError` when the graph outgrows its budgets."""
        start = time.perf_counter()
        batch = 1  # trials and expansions per call: scaled to BATCH_SECONDS as they are timed
        stalled = 0
        try:
            while True:
                before = self._progress(node)
                began = time.perf_counter()
                status, _, _ = gk.run_trials(self.problem, self._arrays.as_tuple(), node,
                                             batch, batch, self.tolerance, self._path)
                if status == gk.CLOSED:
                    return True
                if status != gk.WORKING:
                    self._grow(status)
                    continue
                took = time.perf_counter() - began
                scale = min(BATCH_SECONDS / max(took, 1e-6), MAX_BATCH_GROWTH)
                batch = int(min(max(batch * scale, 1), 1 << 20))
                stalled = stalled + 1 if self._progress(node) == before else 0
                if stalled >= 3:  # nothing grew and no bound moved: what is left is rounding
                    return False
                if time_budget_s is not None and \
                        time.perf_counter() - start >= time_budget_s:
                    return False
        finally:
            self.seconds += time.perf_counter() - start

    def _progress(self, node: int) -> tuple:
        """What a batch of trials changes when it does anything: the nodes, the expansions
        (action rows) and ``node``'s bounds."""
        counts = self._arrays.counts
        return (int(counts[0]), int(counts[2]), *self.bounds_of(node)[:2])

    def solve(self, time_budget_s: float | None = None, depth: int | None = None
              ) -> SolveResult:
        """The optimum from the start: exact when the search ends within ``time_budget_s``
        (none: it runs to the end), else certified bounds. With ``depth``, the bounds of the
        search limited to ``depth`` moves with every move searched (for tests and for the
        reference solver's depth-limited bounds)."""
        start = time.perf_counter()
        stopped = ""
        if depth is not None:
            self._search_to_depth(int(depth))
        else:
            try:
                self.search(self.root_node, time_budget_s)
            except SolverBudgetError as exc:
                if time_budget_s is None:
                    raise
                stopped = str(exc)
        lower, upper, success, _ = self.bounds_of(self.root_node)
        exact = upper - lower <= 1e-9
        a = self._arrays
        expanded = a.node_int[:a.counts[0], gk.FIRST_ACT] >= 0
        deepest = int(a.node_int[:a.counts[0], gk.T][expanded].max()) + 1 if expanded.any() \
            else 0
        return SolveResult(lower, upper, success,
                           self.limit if exact else deepest, self.nodes,
                           time.perf_counter() - start, stopped)

    def _search_to_depth(self, depth: int) -> None:
        """A fresh graph searched ``depth`` moves deep, every move."""
        self._arrays = self._empty_graph()
        self.root_node = self.node_of(self.root, 0)
        while True:
            status = gk.expand_to_depth(self.problem, self._arrays.as_tuple(), self.root_node,
                                        depth)
            if status == gk.CLOSED:
                return
            self._grow(status)

    # -- the policy --------------------------------------------------------------------------
    def best_action(self, belief: Belief, t: int) -> int:
        """The optimal move from ``belief`` after ``t`` steps (solved now if not yet)."""
        n = self.node_of(belief, t)
        lower, upper, _, action = self.bounds_of(n)
        if upper - lower > self.tolerance:
            self.search(n)
            action = self.bounds_of(n)[3]
        return action

    def policy_tree(self, belief: Belief | None = None, t: int = 0, moves: int = 2
                    ) -> list[tuple[int, list[tuple[DroneObservation, float, list]]]]:
        """The optimal policy's first ``moves`` moves (see
        :func:`planners.exact.solver.policy_tree`)."""
        return policy_tree(self.best_action, self.root if belief is None else belief, t,
                           moves, self.limit)
