"""The scenario: a world graph and everything the episode's initial state is drawn from."""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np

from airsar_marl.graphs import prepare_graph
from airsar_marl.maps import describe_cell
from airsar_marl.tables import GraphTables

Node = Hashable

#: How responders come to believe in a target: ``"true"`` (the paper: they know it) or
#: ``"prior"`` (each draws its own belief from the target prior, independently of the truth).
BELIEVED_TARGET_MODES = ("true", "prior")
#: how many sets of marks a scenario keeps its responders' view of (:meth:`Scenario.avoiding`)
AVOIDING_KEPT = 16


class ScenarioWarning(UserWarning):
    """Something about a scenario was changed to make it usable (e.g. a disconnected map)."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """A search-and-rescue problem: graph, starts, candidate targets and the step limit.

    Attributes:
        graph: the world graph (unit steps; see :func:`airsar_marl.graphs.prepare_graph`).
        drone_start: the drone's start node (known to everybody).
        responder_starts: the nodes a responder may start at; each responder draws its own
            start independently from ``responder_start_prior``.
        targets: candidate target nodes; the true target is drawn from ``target_prior``.
        max_steps: the step limit (truncation).
        responder_start_prior: probabilities aligned with ``responder_starts`` (default uniform).
        target_prior: probabilities aligned with ``targets`` (default uniform).
        name: for reports.
        believed_target: ``"true"`` (default, the paper) or ``"prior"``; see
            :data:`BELIEVED_TARGET_MODES`.

    Construction validates everything and reduces a disconnected graph to the drone's component
    (with a :class:`ScenarioWarning`); priors are normalised.
    """

    graph: nx.Graph
    drone_start: Node
    responder_starts: tuple[Node, ...]
    targets: tuple[Node, ...]
    max_steps: int
    responder_start_prior: tuple[float, ...] | None = None
    target_prior: tuple[float, ...] | None = None
    name: str = "custom"
    believed_target: str = "true"

    def __post_init__(self) -> None:
        where = f"scenario {self.name!r}"
        graph = prepare_graph(self.graph)
        set_ = object.__setattr__
        if self.drone_start not in graph:
            raise ValueError(f"{where}: drone start {describe_cell(graph, self.drone_start)}")
        responder_starts = _node_tuple(self.responder_starts, "responder_starts", where)
        targets = _node_tuple(self.targets, "targets", where)
        for role, nodes in (("responder start", responder_starts), ("target", targets)):
            for node in nodes:
                if node not in graph:
                    raise ValueError(f"{where}: {role} {describe_cell(graph, node)}")
        if self.drone_start in targets:
            raise ValueError(f"{where}: the drone's start {self.drone_start!r} is also a "
                             "candidate target; the search would be over before it starts")
        if not nx.is_connected(graph):
            component = nx.node_connected_component(graph, self.drone_start)
            for role, nodes in (("responder start", responder_starts), ("target", targets)):
                for node in nodes:
                    if node not in component:
                        raise ValueError(f"{where}: {role} {node!r} is unreachable from the "
                                         f"drone's start {self.drone_start!r}")
            warnings.warn(f"{where}: the graph is disconnected; keeping the "
                          f"{len(component)} of {graph.number_of_nodes()} nodes reachable from "
                          f"the drone's start {self.drone_start!r}", ScenarioWarning,
                          stacklevel=3)
            graph = graph.subgraph([n for n in graph.nodes if n in component]).copy()
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, (int, np.integer)) \
                or self.max_steps < 1:
            raise ValueError(f"{where}: max_steps must be a positive integer, "
                             f"got {self.max_steps!r}")
        if self.believed_target not in BELIEVED_TARGET_MODES:
            raise ValueError(f"{where}: believed_target must be one of {BELIEVED_TARGET_MODES}, "
                             f"got {self.believed_target!r}")
        set_(self, "graph", graph)
        set_(self, "responder_starts", responder_starts)
        set_(self, "targets", targets)
        set_(self, "max_steps", int(self.max_steps))
        set_(self, "responder_start_prior", _prior(self.responder_start_prior,
                                                   len(responder_starts),
                                                   "responder_start_prior", where))
        set_(self, "target_prior", _prior(self.target_prior, len(targets), "target_prior", where))

    @cached_property
    def tables(self) -> GraphTables:
        """The scenario's graph tables, built on first use and then shared."""
        return GraphTables(self.graph, targets=self.targets,
                           sources=(self.drone_start, *self.responder_starts))

    @property
    def marked(self) -> frozenset[Node]:
        """The nodes a responder on this scenario knows to avoid (none: see
        :meth:`avoiding`)."""
        return self.__dict__.get("_marked", frozenset())

    @property
    def unmarked(self) -> Scenario:
        """The scenario without marks (itself, where it has none)."""
        return self.__dict__.get("_base", self)

    def avoiding(self, marked: Iterable[Node]) -> Scenario:
        """The scenario as responders see it once ``marked`` nodes are known hazards: the
        same world and episode, whose :attr:`tables` mask every move into a marked node and
        measure every distance along the moves left (:meth:`GraphTables.avoiding`), and whose
        graph (built when first read) is directed the same way (no edge into a marked node),
        so a responder model
        compiled or evaluated on it plans around the marks; a node cut off by them is
        unreachable. Built once per set of marks (the last few kept) and never pickled on its
        own (it pickles as this call)."""
        base = self.unmarked
        marks = frozenset(marked) | base.marked
        if not marks:
            return base
        views = base.__dict__.setdefault("_avoiding", OrderedDict())
        found = views.get(marks)
        if found is None:
            unknown = [n for n in marks if n not in base.tables.index]
            if unknown:
                raise ValueError(f"scenario {base.name!r}: marked {unknown[0]!r} is not a node")
            found = object.__new__(Scenario)
            found.__dict__.update({k: v for k, v in base.__dict__.items()
                                   if k not in ("_avoiding", "tables", "graph")})
            found.__dict__.update(_marked=marks, _base=base,
                                  tables=base.tables.avoiding(base.tables.index[n]
                                                              for n in marks))
            views[marks] = found
            if len(views) > AVOIDING_KEPT:
                views.popitem(last=False)
        else:
            views.move_to_end(marks)
        return found

    def __getattr__(self, name: str):
        """The graph of a view that avoids marks, built when first asked for (what a model's
        plain-Python ``transition`` reads; the compiled tables do not need it)."""
        if name == "graph" and "_base" in self.__dict__:
            marks = self.__dict__["_marked"]
            directed = self.__dict__["_base"].graph.to_directed()
            directed.remove_edges_from([(u, v) for u, v in directed.in_edges(marks)])
            self.__dict__["graph"] = directed
            return directed
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __reduce__(self):
        if "_base" in self.__dict__:
            return (Scenario.avoiding, (self.unmarked, self.marked))
        return super().__reduce__()

    @property
    def is_grid(self) -> bool:
        return self.graph.graph.get("kind") == "grid"

    @property
    def connectivity(self) -> int | None:
        """4 or 8 on grids, ``None`` on other graphs."""
        return self.graph.graph.get("connectivity") if self.is_grid else None

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("tables", None)  # rebuilt on first use, not shipped to workers
        state.pop("_avoiding", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def __repr__(self) -> str:
        return (f"Scenario(name={self.name!r}, nodes={self.graph.number_of_nodes()}, "
                f"drone_start={self.drone_start!r}, responder_starts={self.responder_starts!r}, "
                f"targets={len(self.targets)}, max_steps={self.max_steps})")


def _node_tuple(nodes: Sequence[Node], field: str, where: str) -> tuple[Node, ...]:
    if isinstance(nodes, (str, bytes)) or not isinstance(nodes, Sequence):
        raise ValueError(f"{where}: {field} must be a sequence of nodes, got {nodes!r}")
    out = tuple(nodes)
    if not out:
        raise ValueError(f"{where}: {field} is empty")
    if len(set(out)) != len(out):
        seen: set = set()
        dup = next(n for n in out if n in seen or seen.add(n))
        raise ValueError(f"{where}: {field} lists {dup!r} twice")
    return out


def _prior(prior: Sequence[float] | None, n: int, field: str, where: str) -> tuple[float, ...]:
    if prior is None:
        return (1.0 / n,) * n
    try:
        values = [float(p) for p in prior]
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {field} must be a sequence of numbers, got {prior!r}") from None
    if len(values) != n:
        raise ValueError(f"{where}: {field} has {len(values)} entries for {n} nodes")
    bad = [p for p in values if not math.isfinite(p) or p < 0]
    if bad:
        raise ValueError(f"{where}: {field} has an entry {bad[0]!r}; probabilities must be "
                         "finite and non-negative")
    total = sum(values)
    if total <= 0:
        raise ValueError(f"{where}: {field} sums to 0")
    return tuple(p / total for p in values)
