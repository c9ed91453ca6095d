"""Certified bounds on the optimum of any scenario, compiled: heuristic search value iteration
over the drone's exact beliefs, the reference :class:`planners.exact.solver.BeliefSolver`'s
objective and beliefs in numba.

Every belief reached is a node of one graph (equal beliefs reached by different histories are
one node) holding two bounds on its optimal expected steps: below, what a drone told the
target would need (the relaxation in which the target is revealed now), raised as the node is
expanded to its least move's, each move's the higher of its outcomes' expectation and its own
co-location bound; above, the best of the candidate tour from there and the moves searched
(policies the drone can follow). Trials go down by the move of least lower bound and the
outcome of most probability-weighted gap per trial already gone into it, expand what they
reach until a node whose gap is a share of theirs, and back the bounds up. Weighed per trial,
an outcome gets trials in proportion to its weighted gap (what sampling outcomes by it, as
bounded real-time dynamic programming does, gives on average, here without randomness):
the likeliest outcome does not take every trial while its gap shrinks slowly, and the less
likely ones, whose bounds rise fastest when first searched, get their share. The lower bound
is thus a relaxation (the target revealed, or with a range-0 sensor the co-location bound of
:mod:`planners.exact.search.colocation_bound`) at the search's frontier, deepened where it
matters.
Run to the end, the bounds meet: the optimum, exact. Stopped by a time budget, they are
certified bounds.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor, square_grid
from planners.beliefs.base import Belief, DroneObservation, FilterModel
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.registry import make_belief
from planners.exact.search import graph_kernels as gk
from planners.exact.search.colocation_bound import (
    MAX_WALK_CANDIDATES,
    WalkFrontiers,
    walk_frontiers,
    walk_moves,
)
from planners.exact.search.graph_arrays import GraphArrays
from planners.exact.search.symmetry import Symmetries, scenario_symmetries
from planners.exact.solver import (
    DEFAULT_NODE_BUDGET,
    Bounds,
    SolverBudgetError,
    SolveResult,
    start_bounds,
    start_policy_tree,
)
from planners.model import Model
from responders import ResponderModel

#: a node whose bounds are this close is solved (the root's is the result's precision)
DEFAULT_TOLERANCE = 1e-10
#: a trial ends at a node whose gap is within this share of its root's (heuristic search
#: value iteration's excess uncertainty), so that trials go where the root's gap lives rather
#: than down one history to the step limit
DEFAULT_TRIAL_SHARE = 0.9
#: the graph grows while its arrays, as they grow, hold at most this many GiB; then the
#: search stops
DEFAULT_MEMORY_GIB = 4.0
#: a batch of trials (and of node expansions) between checks of the clock, in seconds
BATCH_SECONDS = 0.25
#: ... grown at most this much from one batch to the next (later beliefs can be larger)
MAX_BATCH_GROWTH = 8.0
#: why a search stopped that an interrupt (Ctrl-C, or SIGTERM in the command) stopped
INTERRUPTED = "interrupted"


class SolverProblem(NamedTuple):
    """What the bound search's kernels read (by field name): the episode's compiled model,
    the step limit, the scenario's symmetries and, where it holds, the co-location bound's
    tables (placeholders where it does not)."""

    model: Model
    limit: int
    #: whether the co-location bound holds and is tabulated (see :func:`colocation_applies`)
    colocation: bool
    #: ``[node, k]`` graph distance to candidate ``k``
    target_dist_t: np.ndarray
    #: ``[g, node]``, ``[g, k]``: each node's and candidate's image under symmetry ``g``
    sym_nodes: np.ndarray
    sym_targets: np.ndarray
    frontiers: WalkFrontiers
    #: ``[r, code, slot]`` the drone's move along each responder step (:func:`walk_moves`)
    walk_moves: np.ndarray


def solver_problem(fm: FilterModel, limit: int, symmetries: Symmetries,
                   colocation: bool = True) -> SolverProblem:
    """The problem the kernels read; with ``colocation``, the co-location bound's tables
    too, where it holds (see :func:`colocation_applies`)."""
    tb = fm.tables
    model = fm.model
    colocation = colocation and colocation_applies(fm)
    none = np.zeros(1, dtype=np.int64)
    frontiers = walk_frontiers(tb.target_dist.T, tb.candidate_dist, limit,
                               symmetries.nodes, symmetries.targets) if colocation \
        else WalkFrontiers(none, none, none, none)
    moves = walk_moves(model.steps, model.world) if colocation \
        else np.zeros((1, 1, 1), dtype=np.int64)
    return SolverProblem(model=model, limit=int(limit), colocation=bool(colocation),
                         target_dist_t=np.ascontiguousarray(tb.target_dist.T, dtype=np.int64),
                         sym_nodes=symmetries.nodes, sym_targets=symmetries.targets,
                         frontiers=frontiers, walk_moves=moves)


def colocation_applies(fm: FilterModel) -> bool:
    """Whether the co-location bound holds and is tabulated: a range-0 sensor, and at most
    :data:`MAX_WALK_CANDIDATES` candidates."""
    return fm.sensor.range == 0 and fm.n_targets <= MAX_WALK_CANDIDATES


def canonical(belief: CompleteFilter) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A ``cF`` belief as the graph stores it: target weights, per responder its segments'
    offsets (empty where the target's weight is 0), then all codes and probabilities: new
    arrays, which the kernels may map in place without touching the belief."""
    w = np.array(belief.w, dtype=np.float64)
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


def warm_up_scenario() -> Scenario:
    """The tiny scenario compiled code is first run on (a corridor of four cells), so that
    its compiling (or loading from numba's cache) is not counted against a time budget."""
    return Scenario(square_grid(1, 4), (0, 1), ((0, 2),), ((0, 0), (0, 3)), 4,
                    name="warm-up")


def compile_kernels() -> None:
    """Compile the search's kernels (or load them from numba's cache) on
    :func:`warm_up_scenario`, once a process: so that a solve's seconds are the search's, not
    a first run's compiling (21 s on this project's machine with an empty cache, 0.08 s with
    it)."""
    global _compiled
    if _compiled:
        return
    _compiled = True
    CompiledSolver(warm_up_scenario(), ["goal_seeker"]).solve()


class CompiledSolver:
    """Bounds on the optimal expected steps of ``scenario`` with the drone assuming ``models``
    (one per responder), its sensor and the step limit (default: the scenario's): the same
    objective and beliefs as :class:`planners.exact.solver.BeliefSolver`, which it is tested
    against. ``memory_gib`` and ``node_budget`` bound the graph; ``tolerance`` is how close
    bounds must be for a node to count as solved. With ``symmetric`` (the default) a belief
    and its images under the scenario's symmetries (:mod:`planners.exact.search.symmetry`) are one
    node; with ``colocation`` (the default) a node's lower bound is raised to the co-location
    bound where it holds; a trial ends, once it has expanded a node, where the gap is within
    ``trial_share`` of its start's (0: only where a node is solved)."""

    def __init__(self, scenario: Scenario, models: Sequence[ResponderModel | str | dict], *,
                 sensor: Sensor = DEFAULT_SENSOR, limit: int | None = None,
                 memory_gib: float = DEFAULT_MEMORY_GIB, node_budget: int = DEFAULT_NODE_BUDGET,
                 tolerance: float = DEFAULT_TOLERANCE, symmetric: bool = True,
                 colocation: bool = True, trial_share: float = DEFAULT_TRIAL_SHARE) -> None:
        if not memory_gib > 0:
            raise ValueError(f"memory_gib must be > 0, got {memory_gib!r}")
        if not 0 <= trial_share <= 1:
            raise ValueError(f"trial_share must be in [0, 1], got {trial_share!r}")
        compile_kernels()
        self.scenario = scenario
        self.tables = scenario.tables
        self.limit = int(scenario.max_steps if limit is None else limit)
        if self.limit < 1:
            raise ValueError(f"the step limit must be at least 1, got {self.limit}")
        self.root = make_belief("cF", scenario, list(models), sensor=sensor)
        self.symmetries = scenario_symmetries(self.root, identity_only=not symmetric)
        self.problem = solver_problem(self.root.fm, self.limit, self.symmetries, colocation)
        self.memory_bytes = int(memory_gib * 2 ** 30)
        self.node_budget = node_budget
        self.tolerance = tolerance
        self.trial_share = trial_share
        self.seconds = 0.0
        self._arrays = self._empty_graph()
        self._path = np.empty(self.limit + 2, dtype=np.int64)
        #: what the drone may see before its first move: (observation, probability, belief)
        self.starts = self.root.start_outcomes()
        self._place_starts()

    # -- the graph ---------------------------------------------------------------------------
    def _empty_graph(self) -> GraphArrays:
        return GraphArrays.empty(len(self.scenario.targets), self.root.fm.n_responders,
                                 self.tables.n_actions, nodes=min(1 << 12, self.node_budget + 1))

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
                f"({self.memory_bytes / 2 ** 30:.3g} GiB at {self.nodes:,} belief nodes; a "
                "larger one searches on)")
        try:
            self._arrays.grow(status, self.node_budget + 1, factor)
        except MemoryError as exc:
            raise SolverBudgetError(f"scenario {self.scenario.name!r}: {exc} at "
                                    f"{self.nodes:,} belief nodes") from None

    def node_of(self, belief: CompleteFilter, t: int) -> int:
        """The graph node of ``belief`` after ``t`` steps (added if it is new; it may hold
        the belief's image under a symmetry, see :meth:`symmetry_of`)."""
        while True:
            w, off, codes, probs = canonical(belief)  # (afresh: the kernel maps them)
            n = gk.add_node(self.problem, self._arrays.as_tuple(), int(t), int(belief.drone),
                            w, off, codes, probs)
            if n >= 0:
                return int(n)
            self._grow(-n)

    def _place_starts(self) -> None:
        """The graph nodes of the start beliefs: ``start_nodes`` (probability, node) where the
        target is not in sight, ``root_node`` the likeliest's."""
        self.start_nodes = [(p, self.node_of(after, 0)) for obs, p, after in self.starts
                            if obs.target < 0]
        self.root_node = max(self.start_nodes)[1] if self.start_nodes else -1

    def start_bounds(self) -> Bounds:
        """The bounds from the start: their expectation over what the drone sees before its
        first move (the action: the likeliest start's move)."""
        def bounds_of(belief: Belief) -> Bounds:
            return Bounds(*self.bounds_of(self.node_of(belief, 0)))

        return start_bounds(self.starts, self.tables, self.limit, bounds_of)

    def symmetry_of(self, belief: CompleteFilter, t: int) -> int:
        """The symmetry (a row of :attr:`symmetries`) whose image of ``belief`` its node
        holds."""
        w, off, codes, probs = canonical(belief)
        return int(gk.canonicalize(self.problem, int(t), int(belief.drone), w, off, codes,
                                   probs)[0])

    def bounds_of(self, n: int) -> tuple[float, float, float, int]:
        """Node ``n``'s lower bound, upper bound, the upper bound's success and first move."""
        a = self._arrays
        return (float(a.node_real[n, gk.LOWER]), float(a.node_real[n, gk.UPPER]),
                float(a.node_real[n, gk.SUCCESS]), int(a.node_int[n, gk.BEST]))

    def leaf_lower(self, belief: CompleteFilter, t: int) -> float:
        """The lower bound a belief after ``t`` steps gets as a new node, before it is
        searched: the higher of the drone told the target and the co-location bound where it
        holds."""
        return self._leaf_lower(belief, t)[0]

    def move_lower_bounds(self, belief: CompleteFilter, t: int) -> np.ndarray:
        """Each first move's lower bound from the co-location bound, as a new node keeps it
        for its moves (-inf where the move has none above the drone told the target, or the
        drone lacks it)."""
        return self._leaf_lower(belief, t)[1]

    def _leaf_lower(self, belief: CompleteFilter, t: int) -> tuple[float, np.ndarray]:
        w, off, codes, probs = canonical(belief)
        lower, cost, _, _ = gk.leaf_bounds(self.problem, int(t), int(belief.drone), w,
                                           np.empty(len(w), dtype=np.int64))
        moves = np.empty(self.tables.n_actions)
        raised = gk.raised_leaf_lower(self.problem, int(t), int(belief.drone), w, off, codes,
                                      probs, lower, cost, moves)
        return float(raised), moves

    def _gap(self, n: int) -> float:
        a = self._arrays
        return float(a.node_real[n, gk.UPPER] - a.node_real[n, gk.LOWER])

    def _visits(self, n: int) -> int:
        """The trials that have gone through node ``n``."""
        return int(self._arrays.node_int[n, gk.VISITS])

    # -- searching ---------------------------------------------------------------------------
    def search(self, node: int, time_budget_s: float | None = None) -> bool:
        """Trials from ``node`` until its bounds meet (True) or ``time_budget_s`` is spent
        (False). Raises :class:`SolverBudgetError` when the graph outgrows its budgets."""
        return self._search([(1.0, node)], time_budget_s)

    def _search(self, weighted: list[tuple[float, int]], time_budget_s: float | None) -> bool:
        """Trials from the (probability, node) pairs ``weighted``, each batch from the node
        whose weighted gap per trial gone into it is the most, until every one's bounds meet
        (True) or ``time_budget_s`` is spent (False)."""
        start = time.perf_counter()
        batch = 1  # trials and expansions per call: scaled to BATCH_SECONDS as they are timed
        stalled = 0
        try:
            while True:
                open_gaps = [(p * self._gap(n) / (1 + self._visits(n)), n) for p, n in weighted
                             if self._gap(n) > self.tolerance]
                if not open_gaps:
                    return True
                node = max(open_gaps)[1]
                before = self._progress(weighted)
                began = time.perf_counter()
                status, _, _ = gk.run_trials(self.problem, self._arrays.as_tuple(), node,
                                             batch, batch, self.tolerance, self.trial_share,
                                             self._path)
                if status == gk.CLOSED:  # this node: the others are checked above
                    continue
                if status != gk.WORKING:
                    self._grow(status)
                    continue
                took = time.perf_counter() - began
                scale = min(BATCH_SECONDS / max(took, 1e-6), MAX_BATCH_GROWTH)
                batch = int(min(max(batch * scale, 1), 1 << 20))
                stalled = stalled + 1 if self._progress(weighted) == before else 0
                if stalled >= 3:  # nothing grew and no bound moved: what is left is rounding
                    return False
                if time_budget_s is not None and \
                        time.perf_counter() - start >= time_budget_s:
                    return False
        finally:
            self.seconds += time.perf_counter() - start

    def _progress(self, weighted: list[tuple[float, int]]) -> tuple:
        """What a batch of trials changes when it does anything: the nodes, the expansions
        (action rows) and the searched nodes' bounds."""
        counts = self._arrays.counts
        return (int(counts[0]), int(counts[2]),
                *(b for _, n in weighted for b in self.bounds_of(n)[:2]))

    def solve(self, time_budget_s: float | None = None, depth: int | None = None
              ) -> SolveResult:
        """The optimum from the start: exact when the search ends within ``time_budget_s``
        (none: it runs to the end), else certified bounds; an interrupt (Ctrl-C) stops the
        search with its bounds so far (``stopped`` is :data:`INTERRUPTED`). With ``depth``,
        the bounds of the search limited to ``depth`` moves with every move searched (for
        tests and for the reference solver's depth-limited bounds)."""
        start = time.perf_counter()
        stopped = ""
        if depth is not None:
            self._search_to_depth(int(depth))
        else:
            try:
                self._search(self.start_nodes, time_budget_s)
            except SolverBudgetError as exc:
                if time_budget_s is None:
                    raise
                stopped = str(exc)
            except KeyboardInterrupt:  # the bounds so far stand: each batch leaves them sound
                stopped = INTERRUPTED
        bounds = self.start_bounds()
        lower, upper, success = bounds.lower, bounds.upper, bounds.success_prob
        a = self._arrays
        expanded = a.node_int[:a.counts[0], gk.FIRST_ACT] >= 0
        deepest = int(a.node_int[:a.counts[0], gk.T][expanded].max()) + 1 if expanded.any() \
            else 0
        result = SolveResult(lower, upper, success, deepest, self.nodes,
                             time.perf_counter() - start, stopped)
        if result.exact:  # the bounds come from the whole horizon
            result.depth = self.limit
        return result

    def _search_to_depth(self, depth: int) -> None:
        """A fresh graph searched ``depth`` moves deep, every move."""
        self._arrays = self._empty_graph()
        self._place_starts()  # the graph's first nodes, so one breadth-first pass takes all
        first = min((n for _, n in self.start_nodes), default=None)
        while first is not None:
            status = gk.expand_to_depth(self.problem, self._arrays.as_tuple(), first, depth)
            if status == gk.CLOSED:
                return
            self._grow(status)

    # -- the policy --------------------------------------------------------------------------
    def best_action(self, belief: Belief, t: int) -> int:
        """The optimal move from ``belief`` after ``t`` steps (solved now if not yet): its
        node's, mapped back from the image the node holds."""
        n = self.node_of(belief, t)
        if self._gap(n) > self.tolerance:
            self.search(n)
        action = self.bounds_of(n)[3]
        moves = self.symmetries.moves[self.symmetry_of(belief, t)]
        return int(np.flatnonzero(moves == action)[0])

    def policy_tree(self, moves: int = 2) -> list[tuple[DroneObservation, float, list]]:
        """The optimal policy's first ``moves`` moves (see
        :func:`planners.exact.solver.start_policy_tree`)."""
        return start_policy_tree(self.best_action, self.starts, moves, self.limit)
