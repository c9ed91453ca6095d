"""The responder model interface: one object that is a policy and a generative model.

A model's transition distribution is P(next node, next mode | node, mode, believed target).
It is written twice on purpose: :meth:`ResponderModel.transition`, plain Python from the
definition (for clarity and tests), and a vectorised compilation into :class:`CompiledModel`
arrays (for filters, simulators and acting). Tests check that the two agree on every state, and
acting samples from the compiled arrays, so a model never acts one way and is simulated another.

States are integer-coded: node index ``i`` (``scenario.tables``), mode ``m`` in
``0..n_modes-1``, believed target ``k`` as an index into ``scenario.targets``.
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario

Node = Hashable
#: Refuse to compile tables larger than this many entries (per array); see CompiledModel.
MAX_TABLE_ENTRIES = 200_000_000


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """A model's transition tables on one scenario, indexed ``[k, m, i, s]``.

    ``s`` runs over the model's successor slots; slot ``s`` of state ``(i, m)`` under believed
    target ``k`` takes action ``action`` to ``next_node`` and mode ``next_mode`` with
    probability ``prob`` (0 in padding slots). ``cum`` is the running sum over slots, for
    sampling by one uniform draw. ``initial[k, r, m]`` is the mode distribution of a responder
    starting at ``scenario.responder_starts[r]``.
    """

    model: ResponderModel
    scenario: Scenario
    action: np.ndarray
    next_node: np.ndarray
    next_mode: np.ndarray
    prob: np.ndarray
    cum: np.ndarray
    initial: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.prob.shape[1]

    @property
    def n_slots(self) -> int:
        return self.prob.shape[3]

    def sample(self, k: int, m: int, i: int, u: float) -> tuple[int, int, int]:
        """The slot chosen by uniform draw ``u`` in [0, 1): (action, next node, next mode)."""
        cum = self.cum[k, m, i]
        s = min(int(np.searchsorted(cum, u, side="right")), self.n_slots - 1)
        while self.prob[k, m, i, s] == 0.0:  # u beyond the last positive slot (rounding)
            s -= 1
        return int(self.action[k, m, i, s]), int(self.next_node[k, m, i, s]), \
            int(self.next_mode[k, m, i, s])

    def successors(self, k: int, m: int, i: int) -> dict[tuple[int, int], float]:
        """The compiled distribution of one state, merged over slots: (node, mode) -> prob."""
        out: dict[tuple[int, int], float] = {}
        for s in np.flatnonzero(self.prob[k, m, i] > 0):
            key = (int(self.next_node[k, m, i, s]), int(self.next_mode[k, m, i, s]))
            out[key] = out.get(key, 0.0) + float(self.prob[k, m, i, s])
        return out

    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in (self.action, self.next_node, self.next_mode,
                                          self.prob, self.cum, self.initial)))


@dataclass(frozen=True)
class ResponderModel(ABC):
    """Base class: a frozen dataclass of documented parameters plus the model's definition.

    Subclasses set ``name`` and implement :meth:`n_modes`, :meth:`initial_modes` and
    :meth:`transition`; the built-in models also vectorise :meth:`_compile`.
    """

    name: ClassVar[str] = ""
    #: The parameters a fit to people frees (``airsar fit``); the others keep their values,
    #: which is what tells two models of one family apart (``lazy`` is the goal seeker with
    #: ``p_still`` held at 0.8). None free: the model is scored as it stands.
    fit_params: ClassVar[tuple[str, ...]] = ()
    _cache: weakref.WeakKeyDictionary = field(default_factory=weakref.WeakKeyDictionary,
                                              init=False, repr=False, compare=False)

    # -- parameters --------------------------------------------------------------------------
    def params(self) -> dict[str, object]:
        """The model's parameters, as a config dict would give them."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.init}

    def config(self) -> dict[str, object]:
        """A config dict that :func:`responders.from_config` turns back into this model."""
        return {"model": self.name, **self.params()}

    # -- the definition ----------------------------------------------------------------------
    @abstractmethod
    def n_modes(self, scenario: Scenario) -> int:
        """How many internal modes the model has on this scenario."""

    @abstractmethod
    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        """The mode distribution of a responder starting at ``node`` believing ``target``."""

    def modes_found_at(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        """Mode distribution of a responder come upon at ``node`` mid-episode, with no other
        clue (filters use it to rebuild a belief). Default: as if it started there."""
        return self.initial_modes(scenario, node, target)

    @abstractmethod
    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        """P(next node, next mode | node, mode, believed target), as plain Python."""

    def step_distribution(self, scenario: Scenario, node: Node, target: Node,
                          mode: int = 0) -> dict[Node, float]:
        """The marginal over the next node."""
        out: dict[Node, float] = {}
        for (nxt, _), p in self.transition(scenario, node, target, mode).items():
            out[nxt] = out.get(nxt, 0.0) + p
        return out

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tables ``(action, next_mode, prob)``, each shaped [K, M, N, S]. The built-in models
        vectorise them; by default they are read from :meth:`transition` state by state
        (one slot per successor; a model of your own needs nothing more)."""
        tb = scenario.tables
        n_modes = self.n_modes(scenario)
        rows: dict[tuple[int, int, int], list[tuple[int, int, float]]] = {}
        for k, target in enumerate(scenario.targets):
            for m in range(n_modes):
                for i, node in enumerate(tb.nodes):
                    rows[k, m, i] = self._slots(scenario, node, target, m, i)
        n_slots = max((len(r) for r in rows.values()), default=1)
        shape = (len(scenario.targets), n_modes, tb.n_nodes, n_slots)
        action = np.zeros(shape, dtype=np.int64)
        next_mode = np.zeros(shape, dtype=np.int64)
        prob = np.zeros(shape)
        for (k, m, i), slots in rows.items():
            for s, (a, mode, p) in enumerate(slots):
                action[k, m, i, s], next_mode[k, m, i, s], prob[k, m, i, s] = a, mode, p
        return action, next_mode, prob

    def _slots(self, scenario: Scenario, node: Node, target: Node, mode: int,
               i: int) -> list[tuple[int, int, float]]:
        """One state's successors from :meth:`transition`, as (action, next mode, prob),
        checked: each a neighbour (or the node), a mode of the model, a probability."""
        tb = scenario.tables
        n_modes = self.n_modes(scenario)
        where = f"{self.name}.transition(node={node!r}, target={target!r}, mode={mode})"
        try:
            successors = self.transition(scenario, node, target, mode)
        except Exception as exc:
            raise ValueError(f"{where} failed: {type(exc).__name__}: {exc}") from exc
        if not isinstance(successors, Mapping):
            raise ValueError(f"{where} returned {type(successors).__name__}, not a mapping "
                             "(next node, next mode) -> probability")
        action_of = {int(tb.action_next[i, a]): a for a in range(tb.n_actions)
                     if a == 0 or tb.action_mask[i, a]}
        slots = []
        for key, p in successors.items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ValueError(f"{where}: key {key!r} is not a (next node, next mode) pair")
            nxt, next_mode = key
            try:
                j = tb.index.get(nxt)
            except TypeError:  # unhashable: not a node
                j = None
            if j is None or j not in action_of:
                raise ValueError(f"{where}: {nxt!r} is not the node or one of its "
                                 "neighbours")
            if not (isinstance(next_mode, int | np.integer) and 0 <= next_mode < n_modes):
                raise ValueError(f"{where}: next mode {next_mode!r} is not in 0..{n_modes - 1}")
            if not (isinstance(p, int | float) and 0.0 <= p <= 1.0):
                raise ValueError(f"{where}: probability {p!r} of {key!r} is not in [0, 1]")
            if p > 0:
                slots.append((action_of[j], int(next_mode), float(p)))
        return sorted(slots)  # in action order, as the built-in tables: the same draws

    # -- compiled form -----------------------------------------------------------------------
    def compile(self, scenario: Scenario) -> CompiledModel:
        """The model's tables on ``scenario``, built once and cached for that scenario."""
        compiled = self._cache.get(scenario)
        if compiled is None:
            compiled = self._build(scenario)
            self._cache[scenario] = compiled
        return compiled

    def _build(self, scenario: Scenario) -> CompiledModel:
        tb = scenario.tables
        n_targets, n_modes = len(scenario.targets), self.n_modes(scenario)
        entries = n_targets * n_modes * tb.n_nodes * self.n_slots(scenario)
        if entries > MAX_TABLE_ENTRIES:
            raise ValueError(f"{self.name} on scenario {scenario.name!r} needs tables of "
                             f"{entries:,} entries ({n_targets} targets x {n_modes} modes x "
                             f"{tb.n_nodes} nodes); use fewer candidate targets")
        action, next_mode, prob = self._compile(scenario)
        action = action.astype(np.int8)
        next_mode = next_mode.astype(np.int32)
        prob = np.ascontiguousarray(prob, dtype=np.float64)
        next_node = tb.action_next[np.arange(tb.n_nodes)[None, None, :, None],
                                   action.astype(np.int64)].astype(np.int32)
        cum = np.cumsum(prob, axis=3)
        total = cum[..., -1]
        if not np.allclose(total, 1.0, atol=1e-9):
            bad = np.argwhere(~np.isclose(total, 1.0, atol=1e-9))[0]
            raise AssertionError(f"{self.name}: probabilities of state {tuple(bad)} sum to "
                                 f"{total[tuple(bad)]}")
        cum /= total[..., None]
        initial = np.zeros((n_targets, len(scenario.responder_starts), n_modes))
        for k, target in enumerate(scenario.targets):
            for r, start in enumerate(scenario.responder_starts):
                for m, p in self.initial_modes(scenario, start, target).items():
                    initial[k, r, m] = p
        for arr in (action, next_node, next_mode, prob, cum, initial):
            arr.flags.writeable = False
        return CompiledModel(self, scenario, action, next_node, next_mode, prob, cum, initial)

    def n_slots(self, scenario: Scenario) -> int:
        """Successor slots per state the model's tables hold on ``scenario`` (checked against
        the table size limit before they are built; a wrapping model adds its own)."""
        return scenario.tables.n_actions

    # -- acting ------------------------------------------------------------------------------
    def start(self, scenario: Scenario, node: Node, target: Node,
              rng: np.random.Generator) -> int:
        """Draw the initial mode of a responder starting at ``node``."""
        modes = self.initial_modes(scenario, node, target)
        keys = sorted(modes)
        if len(keys) == 1:
            return keys[0]
        return int(keys[int(rng.choice(len(keys), p=[modes[m] for m in keys]))])

    def act(self, scenario: Scenario, node_index: int, target_index: int, mode: int,
            rng: np.random.Generator) -> tuple[int, int]:
        """Sample (action, next mode) for a responder at node index ``node_index`` believing
        candidate ``target_index``, from the compiled tables."""
        action, _, next_mode = self.compile(scenario).sample(target_index, mode, node_index,
                                                             float(rng.random()))
        return action, next_mode

    def sample_path(self, scenario: Scenario, start: Node, target: Node, n_steps: int,
                    rng: np.random.Generator) -> list[Node]:
        """A trajectory of ``n_steps`` moves from ``start`` (``n_steps + 1`` nodes)."""
        tb = scenario.tables
        k = scenario.targets.index(target)
        compiled = self.compile(scenario)
        mode, i = self.start(scenario, start, target, rng), tb.index[start]
        path = [start]
        for _ in range(n_steps):
            _, i, mode = compiled.sample(k, mode, i, float(rng.random()))
            path.append(tb.nodes[i])
        return path


class SingleModeModel(ResponderModel):
    """A model without internal state: one mode, 0. Subclasses give :meth:`moves`."""

    def n_modes(self, scenario: Scenario) -> int:
        return 1

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return {0: 1.0}

    @abstractmethod
    def moves(self, scenario: Scenario, node: Node, target: Node) -> dict[Node, float]:
        """P(next node | node, believed target)."""

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        if mode != 0:
            raise ValueError(f"{self.name} has one mode (0), got mode {mode!r}")
        return {(w, 0): p for w, p in self.moves(scenario, node, target).items()}


# -- vectorised building blocks ---------------------------------------------------------------
def goal_seeking_moves(scenario: Scenario, goal_index: int, p_still: float, p_direct: float,
                       p_back: float = 0.0) -> np.ndarray:
    """[N, A] action probabilities of the goal seeker heading for node index ``goal_index``.

    Stay with ``p_still``; otherwise, with ``p_back`` a back-tracking step (uniform over
    neighbours that do not get closer; staying where there are none), else with ``p_direct`` a
    shortest-path step (uniform over closer neighbours) and with ``1 - p_direct`` a uniformly
    random neighbour. At the goal it stays.
    """
    tb = scenario.tables
    dist = tb.distances_from(goal_index)
    valid = tb.action_mask[:, 1:] == 1
    closer = (dist[tb.action_next[:, 1:]] == dist[:, None] - 1) & valid
    not_closer = valid & ~closer
    n_valid = valid.sum(axis=1, keepdims=True)
    n_closer = closer.sum(axis=1, keepdims=True)
    n_not_closer = not_closer.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        forward = p_direct * np.where(n_closer > 0, closer / n_closer, 0.0) + \
            (1 - p_direct) * np.where(n_valid > 0, valid / n_valid, 0.0)
        back = np.where(n_not_closer > 0, not_closer / n_not_closer, 0.0)
    probs = np.zeros((tb.n_nodes, tb.n_actions))
    probs[:, 1:] = (1 - p_still) * ((1 - p_back) * forward + p_back * back)
    probs[:, 0] = 1.0 - probs[:, 1:].sum(axis=1)  # p_still, plus any mass with nowhere to go
    probs[dist == 0] = 0.0
    probs[dist == 0, 0] = 1.0
    return probs


def goal_seeking_toward_candidates(scenario: Scenario, p_still: float, p_direct: float,
                                   p_back: float = 0.0) -> np.ndarray:
    """[K, N, A]: :func:`goal_seeking_moves` toward each candidate target."""
    return np.stack([goal_seeking_moves(scenario, int(t), p_still, p_direct, p_back)
                     for t in scenario.tables.target_index])


def goal_seeking_python(scenario: Scenario, node: Node, goal: Node, p_still: float,
                        p_direct: float, p_back: float = 0.0) -> dict[Node, float]:
    """The same distribution as :func:`goal_seeking_moves`, over next nodes, in plain Python."""
    if node == goal:
        return {node: 1.0}
    tb, graph = scenario.tables, scenario.graph
    neighbours = list(graph.neighbors(node))
    here = tb.cost(node, goal)
    closer = [w for w in neighbours if tb.cost(w, goal) == here - 1]
    others = [w for w in neighbours if w not in closer]
    out: dict[Node, float] = {node: p_still}

    def add(nodes: list[Node], mass: float) -> None:
        target_nodes = nodes or [node]
        for w in target_nodes:
            out[w] = out.get(w, 0.0) + mass / len(target_nodes)

    move = 1 - p_still
    add(closer, move * (1 - p_back) * p_direct)
    add(neighbours, move * (1 - p_back) * (1 - p_direct))
    add(others, move * p_back)
    return out


def attach_modes(moves: Mapping[Node, float], mode_after: Callable[[Node], int]
                 ) -> dict[tuple[Node, int], float]:
    """Turn P(next node) into P(next node, next mode) for modes set on arrival."""
    out: dict[tuple[Node, int], float] = {}
    for w, p in moves.items():
        key = (w, mode_after(w))
        out[key] = out.get(key, 0.0) + p
    return out


def check_probability(name: str, value: float, model: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or \
            not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{model}: {name} must be a probability in [0, 1], got {value!r}")


def target_index(scenario: Scenario, target: Node) -> int:
    try:
        return scenario.targets.index(target)
    except ValueError:
        raise ValueError(f"{target!r} is not a candidate target of scenario "
                         f"{scenario.name!r}") from None


def normalised(weights: Mapping[int, float]) -> dict[int, float]:
    total = sum(weights.values())
    return {m: w / total for m, w in weights.items() if w > 0}
