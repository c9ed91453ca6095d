"""POMCP (Silver & Veness 2010) as a drone policy, with the paper's exploration strategies,
rollout policies and beliefs selectable by their names.

Each real step runs N simulations from the current belief: a state is sampled from the belief,
the tree is descended by UCB1 over (action, observation) histories, one node is added and
estimated by a rollout, and the discounted return is backed up. After the real step the
subtree under the real action and observation is kept. The loop runs in
:mod:`planners.search_kernel`.

Available now: exploration ``dfES`` and ``rrES``; rollouts ``rRS``, ``stRS``, ``dnRS``,
``snRS`` with ``bRA`` or ``sRA``; every belief. The entropy strategies (``chES``, ``thES``,
``ehES``, ``fhES``) and the belief-driven rollouts (``dpRS``, ``spRS``) need beliefs cached at
tree nodes and are refused with a clear error until they land.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from planners import search_kernel as sk
from planners.belief import Belief, DroneObservation
from planners.beliefs import BELIEFS, make_belief
from planners.policy import DronePolicy, EpisodeSetup

EXPLORATION = ("dfES", "rrES", "chES", "thES", "ehES", "fhES")
ROLLOUTS = {"rRS": sk.R_RANDOM, "stRS": sk.R_SAMPLED, "dnRS": sk.R_NEAREST,
            "snRS": sk.R_STOCH_NEAREST, "dpRS": None, "spRS": None}
ROLLOUT_ACTIONS = {"bRA": sk.A_BEST, "sRA": sk.A_STOCH}
AVAILABLE_EXPLORATION = ("dfES", "rrES")


@dataclass(frozen=True)
class POMCPConfig:
    """POMCP's parameters, with the paper's defaults where it gives them.

    Attributes:
        simulations: simulations per real step (paper: 1000 or 100).
        max_depth: depth of a simulation, tree and rollout together (paper, small: 14).
        discount: discount of the simulated return (not given by the paper; 0.95).
        ucb_c: UCB1 exploration constant (rewards lie in [0, 1]; 1).
        exploration: ``dfES`` (task reward only) or ``rrES`` (+``responder_reward`` per
            simulated responder sighting).
        responder_reward: the rrES bonus (paper: 0.1).
        entropy: ``gH`` or ``bH`` for the entropy strategies.
        entropy_weight: weight of -H in the entropy strategies (paper: 0.2).
        rollout: ``rRS``, ``stRS``, ``dnRS``, ``snRS`` (``dpRS``, ``spRS`` to come).
        rollout_action: ``bRA`` (best move) or ``sRA`` (stochastic, by 1/distance).
        belief: ``cF``, ``aF`` or ``particles``.
        belief_params: the belief's own parameters, e.g. ``{"n_states": 20}``.
        time_budget_ms: if set, simulate for this long per step instead of a count.
        root_samples: states drawn from the belief per step (cycled through by simulations).
    """

    simulations: int = 1000
    max_depth: int = 14
    discount: float = 0.95
    ucb_c: float = 1.0
    exploration: str = "dfES"
    responder_reward: float = 0.1
    entropy: str = "gH"
    entropy_weight: float = 0.2
    rollout: str = "rRS"
    rollout_action: str = "bRA"
    belief: str = "cF"
    belief_params: dict[str, Any] = field(default_factory=dict)
    time_budget_ms: float | None = None
    root_samples: int = 1024

    def __post_init__(self) -> None:
        def fail(name: str, value: object, allowed: str) -> None:
            raise ValueError(f"POMCP {name}={value!r}: {allowed}")

        if isinstance(self.simulations, bool) or not isinstance(self.simulations, int) or \
                self.simulations < 1:
            fail("simulations", self.simulations, "must be a positive integer")
        if isinstance(self.max_depth, bool) or not isinstance(self.max_depth, int) or \
                self.max_depth < 1:
            fail("max_depth", self.max_depth, "must be a positive integer")
        if not 0.0 < self.discount <= 1.0:
            fail("discount", self.discount, "must be in (0, 1]")
        if self.ucb_c < 0:
            fail("ucb_c", self.ucb_c, "must be >= 0")
        if self.exploration not in EXPLORATION:
            fail("exploration", self.exploration, f"must be one of {', '.join(EXPLORATION)}")
        if self.exploration not in AVAILABLE_EXPLORATION:
            fail("exploration", self.exploration,
                 "needs beliefs cached in tree nodes, which are not implemented yet; "
                 f"available: {', '.join(AVAILABLE_EXPLORATION)}")
        if self.entropy not in ("gH", "bH"):
            fail("entropy", self.entropy, "must be gH or bH")
        if self.rollout not in ROLLOUTS:
            fail("rollout", self.rollout, f"must be one of {', '.join(ROLLOUTS)}")
        if ROLLOUTS[self.rollout] is None:
            fail("rollout", self.rollout, "needs the leaf node's belief, not implemented yet; "
                 "available: rRS, stRS, dnRS, snRS")
        if self.rollout_action not in ROLLOUT_ACTIONS:
            fail("rollout_action", self.rollout_action, "must be bRA or sRA")
        if self.belief not in BELIEFS:
            fail("belief", self.belief, f"must be one of {', '.join(BELIEFS)}")
        if self.time_budget_ms is not None and not self.time_budget_ms > 0:
            fail("time_budget_ms", self.time_budget_ms, "must be positive")
        if self.root_samples < 1:
            fail("root_samples", self.root_samples, "must be positive")


class _Tree:
    """Preallocated tree arrays (history nodes and action nodes)."""

    def __init__(self, max_h: int, n_actions: int) -> None:
        self.n_actions = n_actions
        self.h_visits = np.zeros(max_h, dtype=np.int64)
        self.h_first_q = np.full(max_h, -1, dtype=np.int64)
        self.h_obs = np.zeros(max_h, dtype=np.int64)
        self.h_sibling = np.full(max_h, -1, dtype=np.int64)
        max_q = max_h * n_actions
        self.q_visits = np.zeros(max_q, dtype=np.int64)
        self.q_value = np.zeros(max_q, dtype=np.float64)
        self.q_child = np.full(max_q, -1, dtype=np.int64)
        self.counters = np.zeros(3, dtype=np.int64)
        self.clear()

    def clear(self) -> None:
        self.counters[:] = (1, 0, 0)
        self.h_visits[0], self.h_first_q[0], self.h_sibling[0] = 0, -1, -1

    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.h_visits, self.h_first_q, self.h_obs, self.h_sibling, self.q_visits,
                self.q_value, self.q_child)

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
        return int(sum(a.nbytes for a in self.arrays()))


class POMCPPlanner(DronePolicy):
    """The drone's POMCP planner (policy name ``pomcp``); ``POMCPPlanner(simulations=100,
    rollout="stRS")`` or ``POMCPPlanner(POMCPConfig(...))``. After each ``act``, ``info`` holds
    the decision's simulations, tree size, root action values and visits, and time."""

    name = "pomcp"

    def __init__(self, config: POMCPConfig | None = None, **overrides: Any) -> None:
        super().__init__()
        base = config or POMCPConfig()
        known = {f.name for f in fields(POMCPConfig)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"POMCP has no parameter {unknown[0]!r}; its parameters: "
                             f"{', '.join(sorted(known))}")
        values = {f.name: getattr(base, f.name) for f in fields(POMCPConfig)}
        values.update(overrides)
        self.config = POMCPConfig(**values)
        self._trees: tuple[_Tree, _Tree] | None = None

    def _make_belief(self, setup: EpisodeSetup) -> Belief:
        return make_belief(self.config.belief, setup.scenario, list(setup.assumed_models),
                           sensor_range=setup.sensor_range,
                           detection_prob=setup.detection_prob, **self.config.belief_params)

    def reset(self, setup: EpisodeSetup) -> None:
        super().reset(setup)
        tb = setup.scenario.tables
        if len(setup.scenario.targets) > 64:
            raise ValueError(f"POMCP handles at most 64 candidate targets, scenario "
                             f"{setup.scenario.name!r} has {len(setup.scenario.targets)}")
        self.rng = np.random.default_rng(setup.seed)
        self._rng_state = np.array([self.rng.integers(1, 2**63)], dtype=np.uint64)
        max_h = 4 * self.config.simulations + 16 if self.config.time_budget_ms is None else \
            1 << 18
        if self._trees is None or self._trees[0].n_actions != tb.n_actions or \
                self._trees[0].h_visits.shape[0] != max_h:
            self._trees = (_Tree(max_h, tb.n_actions), _Tree(max_h, tb.n_actions))
        for tree in self._trees:
            tree.clear()
        self._tables = self._search_tables()

    def _search_tables(self) -> dict[str, Any]:
        fm = self.belief.fm
        tb = fm.tables
        ball_start, ball_nodes = fm.ball
        stacked = fm.stacked
        return dict(action_next=tb.action_next, action_mask=tb.action_mask,
                    target_index=tb.target_index.astype(np.int64), target_dist=tb.target_dist,
                    next_hop=tb.next_hop, cum_t=stacked["cum"], prob_t=stacked["prob"],
                    next_node_t=stacked["next_node"], next_mode_t=stacked["next_mode"],
                    n_nodes=tb.n_nodes, n_modes=stacked["n_modes"], ball_start=ball_start,
                    ball_nodes=ball_nodes, p_detect=fm.detection_prob)

    def _reuse(self, obs: DroneObservation) -> None:
        """Keep the subtree under the last real action and this observation."""
        tree, spare = self._trees
        if self._last_action is None:
            tree.clear()
            return
        code = sk.observation_code(np.array(obs.responders, dtype=np.int64), obs.target)
        child = tree.child(self._last_action, int(code))
        if child < 0:
            tree.clear()
            return
        sk.copy_subtree(child, *tree.arrays(), tree.n_actions, *spare.arrays(), spare.counters)
        self._trees = (spare, tree)

    def _choose(self, obs: DroneObservation) -> int:
        cfg = self.config
        start = time.perf_counter()
        self._reuse(obs)
        tree = self._trees[0]
        reused = int(tree.h_visits[0])
        targets, codes = self.belief.sample_batch(self.rng, cfg.root_samples)
        weights = self.belief.target_weights()
        visited = 0
        for g in np.flatnonzero(weights == 0):
            visited |= 1 << int(g)
        rollout = ROLLOUTS[cfg.rollout]
        bonus = cfg.responder_reward if cfg.exploration == "rrES" else 0.0
        done = 0
        while True:
            batch = cfg.simulations if cfg.time_budget_ms is None else 32
            ok = sk.search(batch, 0, obs.drone, np.uint64(visited), targets, codes, done,
                           *tree.arrays(), tree.counters, cfg.max_depth, cfg.discount,
                           cfg.ucb_c, rollout, ROLLOUT_ACTIONS[cfg.rollout_action], bonus,
                           rng_state=self._rng_state, **self._tables)
            done = int(tree.counters[2])
            if not ok:
                tree.clear()  # full: start afresh rather than stop planning
                reused = 0
                continue
            if cfg.time_budget_ms is None or \
                    (time.perf_counter() - start) * 1000 >= cfg.time_budget_ms:
                break
        action = self._best_action(tree, obs.drone)
        first = int(tree.h_first_q[0])
        n_actions = tree.n_actions
        self.info = {
            "simulations": done, "reused_visits": reused,
            "tree_nodes": int(tree.counters[0]), "action_nodes": int(tree.counters[1]),
            "root_values": tree.q_value[first:first + n_actions].tolist(),
            "root_visits": tree.q_visits[first:first + n_actions].tolist(),
            "ms": (time.perf_counter() - start) * 1000,
        }
        return action

    def _best_action(self, tree: _Tree, drone: int) -> int:
        tb = self.setup.scenario.tables
        first = int(tree.h_first_q[0])
        legal = [a for a in range(tb.n_actions) if tb.action_mask[drone, a]]
        if first < 0:
            return legal[0]
        visited = [a for a in legal if tree.q_visits[first + a] > 0] or legal
        return max(visited, key=lambda a: (tree.q_value[first + a], tree.q_visits[first + a]))
