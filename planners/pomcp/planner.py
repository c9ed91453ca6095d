"""POMCP (Silver & Veness 2010) as a drone policy, with the paper's exploration strategies,
rollout policies and beliefs selectable by their names.

Each real step runs N simulations from the current belief: a state is sampled from the belief,
the tree is descended by UCB1 over (action, observation) histories, one node is added and
estimated by a rollout, and the discounted return is backed up. After the real step the
subtree under the real action and observation is kept. The loop runs in
:mod:`planners.pomcp.search_kernel`.

The entropy strategies (``chES``, ``thES``, ``ehES``, ``fhES``) and the belief-driven rollouts
(``dpRS``, ``spRS``) read beliefs cached at tree nodes (:mod:`planners.pomcp.tree_beliefs`):
each new node's belief is its parent's, updated once with the node's action and observation
by the drone's filter (``cF``, or ``aF`` truncated to N_s states), and its entropies are
stored with it. They need a filter belief (``cF`` or ``aF``), not ``particles``. With ``cF``,
a range-0 sensor and a configuration that reads only target weights and gH at new nodes (dpRS,
spRS, thES, ehES, fhES with gH), a new node gets those alone and its whole belief once it has
a child: most nodes never do, and the weights need only the states next to the drone.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np

from planners.beliefs.base import Belief, DroneObservation
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.values.tour_value import penalty_or_limit, tour_value
from planners.pomcp import search_kernel as sk
from planners.pomcp.config import EXPLORATION, ROLLOUT_ACTIONS, ROLLOUTS, POMCPConfig
from planners.pomcp.tree_arrays import (
    HarmArrays,
    NodeBeliefs,
    RolloutBeliefs,
    SearchSettings,
    TreeArrays,
    Workspace,
)

_LOG_TABLE = sk.log_table(1 << 16)  # UCB's log(visits), read-only and shared
#: root action values this close to the best tie
TIE_TOLERANCE = 1e-12


def _sorted_segments(offsets: np.ndarray, codes: np.ndarray, probs: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """A factor with each target's states in ascending code order, as tree nodes keep them
    (the filters already write them so; this only checks, and sorts if ever needed)."""
    rising = np.diff(codes) > 0
    inner = offsets[(offsets > 0) & (offsets < len(codes))]
    rising[inner - 1] = True  # codes may fall from one target's segment to the next
    if rising.all():
        return codes, probs
    owner = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    order = np.lexsort((codes, owner))
    return codes[order], probs[order]


class _Tree:
    """Preallocated tree arrays (history nodes and action nodes) and, when the search uses
    them, the beliefs of the history nodes (a growable pool)."""

    def __init__(self, max_h: int, n_actions: int, n_targets: int, n_responders: int,
                 beliefs: bool, pool_capacity: int) -> None:
        self.n_actions = n_actions
        self.h_visits = np.zeros(max_h, dtype=np.int64)
        self.h_first_q = np.full(max_h, -1, dtype=np.int64)
        self.h_obs = np.zeros(max_h, dtype=np.int64)
        self.h_sibling = np.full(max_h, -1, dtype=np.int64)
        max_q = max_h * n_actions
        self.q_visits = np.zeros(max_q, dtype=np.int64)
        self.q_value = np.zeros(max_q, dtype=np.float64)
        self.q_child = np.full(max_q, -1, dtype=np.int64)
        #: history nodes, action nodes, simulations done, simulated steps, simulations that
        #: found the target
        self.counters = np.zeros(5, dtype=np.int64)
        nodes = max_h if beliefs else 1
        self.node_w = np.zeros((nodes, n_targets))
        self.node_h = np.zeros((nodes, 2))
        self.node_start = np.zeros((nodes, n_responders), dtype=np.int64)
        self.node_koff = np.zeros((nodes, n_responders, n_targets + 1), dtype=np.int64)
        # whether a node's whole belief is in the pool, and the step that made it:
        # (parent, drone node, target seen, responders seen)
        self.node_full = np.zeros(nodes, dtype=np.int64)
        self.node_step = np.zeros((nodes, 3 + n_responders), dtype=np.int64)
        # a node's one-step prediction (before any observation), shared by its children
        self.pred_w = np.zeros((nodes, n_targets))
        self.pred_start = np.zeros((nodes, n_responders), dtype=np.int64)
        self.pred_koff = np.zeros((nodes, n_responders, n_targets + 1), dtype=np.int64)
        capacity = pool_capacity if beliefs else 1
        self.pool_codes = np.zeros(capacity, dtype=np.int64)
        self.pool_probs = np.zeros(capacity)
        self.pool_used = np.zeros(1, dtype=np.int64)
        self.clear()

    def clear(self) -> None:
        self.counters[:] = (1, 0, 0, 0, 0)
        self.h_visits[0], self.h_first_q[0], self.h_sibling[0] = 0, -1, -1
        self.pool_used[0] = 0

    def grow_pool(self) -> None:
        used = int(self.pool_used[0])
        for name in ("pool_codes", "pool_probs"):
            old = getattr(self, name)
            new = np.zeros(2 * old.shape[0], dtype=old.dtype)
            new[:used] = old[:used]
            setattr(self, name, new)

    def set_root_belief(self, belief: Belief) -> None:
        """Node 0 carries the drone's real belief (exact, whatever the tree computed); it is
        appended to the pool, after the beliefs of a reused subtree."""
        self.node_w[0] = belief.w
        for r, factor in enumerate(belief.factors):
            n = len(factor.codes)
            while self.pool_used[0] + n > self.pool_codes.shape[0]:
                self.grow_pool()
            start = int(self.pool_used[0])
            codes, probs = _sorted_segments(factor.offsets, factor.codes, factor.probs)
            self.pool_codes[start:start + n] = codes
            self.pool_probs[start:start + n] = probs
            self.node_start[0, r] = start
            self.node_koff[0, r] = factor.offsets
            self.pool_used[0] = start + n
        self.node_h[0] = (belief.entropy("gH"), belief.entropy("bH"))
        self.node_full[0] = 1

    def arrays(self) -> TreeArrays:
        return TreeArrays(self.h_visits, self.h_first_q, self.h_obs, self.h_sibling,
                          self.q_visits, self.q_value, self.q_child, self.counters)

    def belief_arrays(self) -> NodeBeliefs:
        """The node beliefs as the kernels read them (made anew: the pool may have grown)."""
        return NodeBeliefs(self.node_w, self.node_h, self.node_start, self.node_koff,
                           self.node_full, self.node_step, self.pred_w, self.pred_start,
                           self.pred_koff, self.pool_codes, self.pool_probs, self.pool_used)

    def child(self, action: int, obs_code: int) -> int:
        """The history node after ``action`` and observation ``obs_code`` from the root."""
        first = self.h_first_q[0]
        if first < 0:
            return -1
        child = self.q_child[first + action]
        while child >= 0 and self.h_obs[child] != obs_code:
            child = self.h_sibling[child]
        return int(child)

    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in (*self.arrays(), *self.belief_arrays())))


class BlindSearchWarning(UserWarning):
    """No simulation of a POMCP decision found the target: its values carry no task reward,
    and its move comes from the tie-break (the belief's candidate tour)."""


class POMCPPlanner(DronePolicy):
    """The drone's POMCP planner (policy name ``pomcp``); ``POMCPPlanner(simulations=100,
    rollout="stRS")`` or ``POMCPPlanner(POMCPConfig(...))``. After each ``act``, ``info`` holds
    the decision's simulations and simulated steps, tree size, root action values and visits,
    and time."""

    name = "pomcp"

    Config = POMCPConfig

    def __init__(self, *args: Any, **params: Any) -> None:
        super().__init__(*args, **params)
        self._trees: tuple[_Tree, _Tree] | None = None
        self._tree_shape: tuple | None = None
        self._counts: list[int] = []  # this episode's simulations per decision
        self._schedule: list[int] | None = None  # a replayed episode's, decision by decision
        self._next_schedule: list[int] | None = None
        self._said_blind = False  # the warning that no simulation found the target, once

    @property
    def tree(self) -> _Tree:
        """The search tree of the last decision (its root is the belief it decided from), for
        inspection: visit counts, values and children in preallocated arrays."""
        if self._trees is None:
            raise RuntimeError("call reset() before asking for the tree")
        return self._trees[0]

    def tree_nbytes(self) -> int:
        """Bytes held by the planner's trees (it keeps two: the one searched and a spare)."""
        return 0 if self._trees is None else sum(tree.nbytes() for tree in self._trees)

    def replay_record(self) -> dict[str, Any] | None:
        """With a time budget, the simulations each decision ran (the clock decided them);
        None otherwise (the seed replays the episode)."""
        if self.config.time_budget_ms is None:
            return None
        return {"simulations": list(self._counts)}

    def replay_with(self, record: dict[str, Any] | None) -> None:
        if record is None:
            return
        counts = record.get("simulations") if isinstance(record, dict) else None
        if self.config.time_budget_ms is None or set(record) != {"simulations"} or \
                not isinstance(counts, list) or \
                not all(isinstance(n, int) and n >= 0 for n in counts):
            raise ValueError(f"POMCP replays a time-budgeted episode from "
                             f"{{'simulations': [count per decision]}}, got {record!r}")
        self._next_schedule = counts

    def _adjust(self, setup: EpisodeSetup) -> EpisodeSetup:
        models = self.config.assumed_models
        if models is None:
            return setup
        if len(models) != len(setup.assumed_models):
            raise ValueError(f"POMCP assumes {len(models)} responder models, the episode has "
                             f"{len(setup.assumed_models)} responders")
        return dataclasses.replace(setup, assumed_models=tuple(models))

    def _make_belief(self, setup: EpisodeSetup) -> Belief:
        return setup.make_belief(self.config.belief, **self.config.belief_params)

    def _start(self, setup: EpisodeSetup) -> None:
        self._counts = []
        self._schedule, self._next_schedule = self._next_schedule, None
        tb = setup.scenario.tables
        if len(setup.scenario.targets) > 64:
            raise ValueError(f"POMCP handles at most 64 candidate targets, scenario "
                             f"{setup.scenario.name!r} has {len(setup.scenario.targets)}")
        self.rng = np.random.default_rng(setup.seed)
        self._harm: HarmArrays | None = None
        self._searched_marks: frozenset[int] = frozenset()
        self._rng_state = np.array([self.rng.integers(1, 2**63)], dtype=np.uint64)
        max_h = 4 * self.config.simulations + 16 if self.config.time_budget_ms is None else \
            1 << 18
        cfg = self.config
        fm = self.belief.fm
        n_targets = len(setup.scenario.targets)
        codes = [fm.scratch[r].shape[0] for r in range(fm.n_responders)]  # B * M * N each
        # room for one more belief as an update writes it: before aF's truncation, N_s states
        # per responder times their successors; for cF every (target, state) pair
        self._reserve = sum(min(n_targets * codes[r], cfg.n_states * c.n_slots)
                            if cfg.n_states else n_targets * codes[r]
                            for r, c in enumerate(fm.compiled))
        pool = max(1 << 16, 4 * self._reserve) if cfg.tree_beliefs else 1
        shape = (max_h, tb.n_actions, n_targets, fm.n_responders, cfg.tree_beliefs)
        if self._trees is None or self._tree_shape != shape:
            self._trees = tuple(_Tree(*shape, pool) for _ in range(2))
            self._tree_shape = shape
        else:  # the next episode of the same kind: the trees and their grown pools are kept
            for tree in self._trees:
                tree.clear()
        self._work = Workspace(np.zeros((fm.n_responders, max(codes))),
                               np.zeros(tb.n_nodes), np.zeros(tb.n_nodes),
                               np.zeros(max(codes), dtype=np.int64), np.zeros(max(codes)))
        # chES's rollouts carry a belief, alternating between two halves of one buffer
        carries = cfg.exploration == "chES"
        halves, size = (2, 2 * self._reserve) if carries else (1, 1)
        self._rollout_beliefs = RolloutBeliefs(
            np.zeros((halves, n_targets)),
            np.zeros((halves, fm.n_responders, n_targets + 1), dtype=np.int64),
            np.zeros((halves, fm.n_responders), dtype=np.int64),
            np.zeros(size, dtype=np.int64), np.zeros(size), np.zeros(1, dtype=np.int64))

    def _reuse(self, obs: DroneObservation) -> None:
        """Keep the subtree under the last real action and this observation."""
        tree, spare = self._trees
        marks = frozenset() if self.hazard_map is None else self.hazard_map.marked
        fresh_marks, self._searched_marks = marks != self._searched_marks, marks
        if self._last_action is None or fresh_marks:  # new marks: the responders' new routes
            tree.clear()
            return
        code = sk.observation_code(np.array(obs.responders, dtype=np.int64), obs.target)
        child = tree.child(self._last_action, int(code))
        if child < 0:
            tree.clear()
            return
        while spare.pool_codes.shape[0] < tree.pool_codes.shape[0]:
            spare.grow_pool()
        sk.copy_subtree(child, tree.arrays(), tree.belief_arrays(), self.config.tree_beliefs,
                        spare.arrays(), spare.belief_arrays())
        self._trees = (spare, tree)

    def _choose(self, obs: DroneObservation) -> int:
        cfg = self.config
        start = time.perf_counter()
        self._reuse(obs)
        tree = self._trees[0]
        if cfg.tree_beliefs:
            tree.set_root_belief(self.belief)
        reused = int(tree.h_visits[0])
        targets, codes = self.belief.sample_batch(self.rng, cfg.root_samples)
        weights = self.belief.target_weights()
        visited = 0
        for g in np.flatnonzero(weights == 0):
            visited |= 1 << int(g)
        depth, discount, (step_reward, find_reward, fail_reward) = self._objective()
        settings = SearchSettings(
            max_depth=int(depth), discount=float(discount), ucb_c=float(cfg.ucb_c),
            rollout_policy=ROLLOUTS[cfg.rollout],
            rollout_act=ROLLOUT_ACTIONS[cfg.rollout_action],
            observe_bonus=float(cfg.responder_reward if cfg.exploration == "rrES" else 0.0),
            step_reward=step_reward, find_reward=find_reward, fail_reward=fail_reward,
            leaf_tour=cfg.leaf == "tour", bonus_mode=EXPLORATION[cfg.exploration],
            entropy_kind=0 if cfg.entropy == "gH" else 1,
            entropy_weight=float(cfg.entropy_weight), n_states=int(cfg.n_states),
            drop_below=float(cfg.node_belief_tolerance), pool_reserve=int(self._reserve),
            harm_reward=self._harm_reward(discount))
        harm = self._harm_arrays()
        model = self.belief.fm.model
        budget = self._simulation_budget()
        done = 0
        tree.counters[3:] = 0
        while True:
            todo = budget - done if budget is not None else 32
            status = sk.search(todo, obs.drone, np.uint64(visited), targets, codes, done,
                               tree.arrays(), tree.belief_arrays(), settings, model,
                               self._work, self._rollout_beliefs, harm, self._rng_state,
                               _LOG_TABLE)
            done = int(tree.counters[2])
            if status == 1:  # the tree is full: start afresh rather than stop planning
                kept = tree.counters[2:].copy()
                tree.clear()
                tree.counters[2:] = kept
                if cfg.tree_beliefs:
                    tree.set_root_belief(self.belief)
                reused = 0
                continue
            if status == 2:
                tree.grow_pool()
                continue
            if budget is not None or \
                    (time.perf_counter() - start) * 1000 >= cfg.time_budget_ms:
                break
        self._counts.append(done)
        found = int(tree.counters[4])
        action, tied = self._best_action(tree, obs.drone)
        if not found and tied and not self._said_blind:
            self._said_blind = True
            warnings.warn(
                f"POMCP on {self.setup.scenario.name!r}: none of the {done} simulations of "
                f"step {self.step + 1} found the target (depth {self._objective()[0]}, "
                f"rollout {cfg.rollout}), and its values tie: the drone follows its "
                "belief's candidate tour where they do. A deeper --depth or a target-seeking "
                "--rollout (stRS, dnRS, dpRS, ...) lets the search see the target. (Said "
                "once.)",
                BlindSearchWarning, stacklevel=3)  # (where act() was called)
        first = int(tree.h_first_q[0])
        n_actions = tree.n_actions
        self.info = {
            "simulations": done, "simulated_steps": int(tree.counters[3]),
            "found_target": found, "tied": tied,
            "reused_visits": reused,
            "tree_nodes": int(tree.counters[0]), "action_nodes": int(tree.counters[1]),
            "root_values": tree.q_value[first:first + n_actions].tolist(),
            "root_visits": tree.q_visits[first:first + n_actions].tolist(),
            "ms": (time.perf_counter() - start) * 1000,
        }
        return action

    def _simulation_budget(self) -> int | None:
        """This decision's simulation count: the configured one, a replayed episode's, or
        None when the clock decides (in batches of 32 until the time budget has passed)."""
        if self._schedule is None:
            return self.config.simulations if self.config.time_budget_ms is None else None
        if self.step >= len(self._schedule):
            raise ValueError(f"the replay record holds {len(self._schedule)} decisions; the "
                             f"episode asks for decision {self.step + 1}")
        return self._schedule[self.step]

    def _harm_reward(self, discount: float) -> float:
        """What one harm costs in the objective's reward: ``harm_cost`` steps (under the
        deadline objective a step costs 1 / (limit + penalty); under the discounted one a
        step's delay costs about 1 - discount of finding); 0 without hazards."""
        cfg = self.config
        if self.hazard_map is None or cfg.harm_cost == 0:
            return 0.0
        if cfg.objective == "discounted":
            return float(cfg.harm_cost * (1.0 - discount))
        limit = self.setup.limit
        return float(cfg.harm_cost / (limit + penalty_or_limit(cfg.failure_penalty, limit)))

    def _harm_arrays(self) -> HarmArrays:
        """The hazard map for this decision's simulations, and a fresh record of what each
        simulation has sensed."""
        n = self.setup.scenario.tables.n_nodes
        if self._harm is None or self._harm.p.shape[0] != n:
            self._harm = HarmArrays(np.zeros(n), np.full(n, -1, dtype=np.int64))
        if self.hazard_map is not None and self.config.harm_cost > 0:
            self._harm.p[:] = self.hazard_map.probabilities
            self._harm.sensed[:] = -1
        return self._harm

    def _objective(self) -> tuple[int, float, tuple[float, float, float]]:
        """This decision's simulation depth, discount and (step, find, fail) rewards."""
        cfg = self.config
        left = max(self.steps_left, 1)
        depth = left if cfg.max_depth is None else cfg.max_depth
        if cfg.objective == "discounted":
            return depth, cfg.discount, (0.0, 1.0, 0.0)
        depth = min(depth, left)
        limit = self.setup.limit
        penalty = penalty_or_limit(cfg.failure_penalty, limit)
        scale = limit + penalty
        fail = -penalty / scale if depth == left else 0.0
        return depth, 1.0, (-1.0 / scale, 0.0, fail)

    def _best_action(self, tree: _Tree, drone: int) -> tuple[int, bool]:
        """The root's best action, and whether it was chosen among actions whose values tie
        (a search none of whose simulations found the target values every action 0): there,
        the first move of the belief's candidate tour, so that a blind search still moves the
        drone on."""
        tb = self.setup.scenario.tables
        first = int(tree.h_first_q[0])
        legal = [a for a in range(tb.n_actions) if tb.action_mask[drone, a]]
        visited = [a for a in legal if tree.q_visits[first + a] > 0] if first >= 0 else []
        if not visited:
            tied = legal
        else:
            best = max(tree.q_value[first + a] for a in visited)
            tied = [a for a in visited if tree.q_value[first + a] >= best - TIE_TOLERANCE]
        if len(tied) == 1:
            return tied[0], False
        tour = tour_value(tb, drone, self.belief.target_weights(), self.step,
                          self.setup.limit, 0.0).tour
        if tour:
            toward = self.step_toward(drone, int(tb.target_index[tour[0]]))
            if toward in tied:
                return toward, True
        return max(tied, key=lambda a: tree.q_visits[first + a] if first >= 0 else 0), True
