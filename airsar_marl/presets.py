"""The paper's scenarios and the registry that makes a scenario from a name, a map file or a
graph.

Presets: ``small`` (SE), ``large`` (LE), ``cross`` (CE), ``building`` and
``random64``. Each takes ``connectivity`` (4, the default, or 8), since the paper does not say
which it used.
"""

from __future__ import annotations

import difflib
import itertools
import os
from collections.abc import Callable, Hashable, Sequence
from pathlib import Path

import networkx as nx
import numpy as np

from airsar_marl.graphs import (
    building_grid,
    cross_grid,
    prepare_graph,
    random_rooms_grid,
    square_grid,
)
from airsar_marl.maps import describe_cell, load_map
from airsar_marl.scenario import Scenario
from airsar_marl.tables import GraphTables, bfs_distances

Node = Hashable

#: Room labels that are passages, not places where a survivor is searched for.
PASSAGE_LABELS = frozenset({"corridor", "door"})


def _four_neighbours(r: int, c: int) -> tuple[Node, ...]:
    return ((r - 1, c), (r, c + 1), (r + 1, c), (r, c - 1))


def small(connectivity: int = 4) -> Scenario:
    """SE: 5x5 grid, drone at the centre, responder at (1, 2) or (2, 1), target in a corner."""
    return Scenario(square_grid(5, connectivity=connectivity), drone_start=(2, 2),
                    responder_starts=((1, 2), (2, 1)),
                    targets=((0, 0), (0, 4), (4, 0), (4, 4)), max_steps=16, name="small")


def _corner_squares(size: int) -> tuple[Node, ...]:
    lo, hi = (0, 1), (size - 2, size - 1)
    return tuple((r, c) for rows in (lo, hi) for cols in (lo, hi) for r in rows for c in cols)


def large(connectivity: int = 4) -> Scenario:
    """LE: 11x11 grid, drone at the centre, responder next to it, 16 targets (2x2 per corner)."""
    return Scenario(square_grid(11, connectivity=connectivity), drone_start=(5, 5),
                    responder_starts=_four_neighbours(5, 5), targets=_corner_squares(11),
                    max_steps=40, name="large")


def cross(connectivity: int = 4) -> Scenario:
    """CE: 11x11 cross with arms 5 wide; targets at the corner cells of the 4 arm ends."""
    ends = ((0, 3), (0, 7), (3, 10), (7, 10), (10, 3), (10, 7), (3, 0), (7, 0))
    return Scenario(cross_grid(11, 5, connectivity=connectivity), drone_start=(5, 5),
                    responder_starts=_four_neighbours(5, 5), targets=ends, max_steps=40,
                    name="cross")


def building(connectivity: int = 4) -> Scenario:
    """A 15x15 building: 4 rooms off a corridor, the drone at the entrance (7, 0), responders
    next to it, two targets per room in the room's far corners."""
    graph = building_grid(15, 3, connectivity=connectivity)
    targets = ((0, 0), (0, 6), (0, 8), (0, 14), (14, 0), (14, 6), (14, 8), (14, 14))
    entrance = (7, 0)
    return Scenario(graph, drone_start=entrance,
                    responder_starts=tuple(n for n in _four_neighbours(*entrance) if n in graph),
                    targets=targets, max_steps=60, name="building")


def random64(seed: int = 0, connectivity: int = 4) -> Scenario:
    """64x64, 6 rooms joined by corridors (seeded); the drone on a corridor cell, responders
    next to it, 1-2 targets per room, 200 steps."""
    rng = np.random.default_rng(seed)
    graph = random_rooms_grid(64, 64, 6, seed=rng, connectivity=connectivity)
    rooms = _rooms(graph)
    corridor = [n for n, room in graph.nodes(data="room") if room == "corridor"]
    drone = corridor[int(rng.integers(len(corridor)))]
    targets: list[Node] = []
    for label in sorted(rooms):
        cells = rooms[label]
        picks = rng.choice(len(cells), size=int(rng.integers(1, 3)), replace=False)
        targets.extend(cells[int(i)] for i in sorted(picks))
    return Scenario(graph, drone_start=drone, responder_starts=tuple(graph.neighbors(drone)),
                    targets=tuple(targets), max_steps=200, name=f"random64-{seed}")


PRESETS: dict[str, Callable[..., Scenario]] = {
    "small": small, "large": large, "cross": cross, "building": building, "random64": random64,
}


def _rooms(graph: nx.Graph) -> dict[object, list[Node]]:
    rooms: dict[object, list[Node]] = {}
    for node, room in graph.nodes(data="room"):
        if room is not None and room not in PASSAGE_LABELS:
            rooms.setdefault(room, []).append(node)
    return rooms


def choose_targets(tables: GraphTables, how: str | int, rng: np.random.Generator,
                   exclude: Sequence[Node] = ()) -> tuple[Node, ...]:
    """Candidate targets on a connected graph: ``"per_room"`` (one random cell of each room)
    or ``k`` cells spread out by farthest-point sampling from a random first cell. ``exclude``
    is never chosen."""
    excluded = set(exclude)
    if how == "per_room":
        rooms = _rooms(tables.graph)
        if not rooms:
            raise ValueError("targets='per_room' needs room labels, and this graph has none; "
                             "give the number of targets instead")
        chosen = []
        for label in sorted(rooms, key=str):
            cells = [n for n in rooms[label] if n not in excluded]
            if cells:
                chosen.append(cells[int(rng.integers(len(cells)))])
        return tuple(chosen)
    if isinstance(how, bool) or not isinstance(how, (int, np.integer)) or how < 1:
        raise ValueError(f"targets must be a list of nodes, 'per_room' or a positive number, "
                         f"got {how!r}")
    allowed = np.ones(tables.n_nodes, dtype=bool)
    allowed[[tables.index[n] for n in excluded if n in tables.index]] = False
    if int(how) > int(allowed.sum()):
        raise ValueError(f"cannot choose {how} targets among {int(allowed.sum())} free nodes")
    candidates = np.flatnonzero(allowed)
    picked = [int(candidates[rng.integers(len(candidates))])]
    nearest = bfs_distances(tables.neighbors, picked[0]).astype(np.int64)
    for _ in range(int(how) - 1):
        score = np.where(allowed, nearest, -1)
        score[picked] = -1
        nxt = int(np.argmax(score))
        picked.append(nxt)
        nearest = np.minimum(nearest, bfs_distances(tables.neighbors, nxt))
    return tuple(tables.nodes[i] for i in picked)


def sweep_length(tables: GraphTables, start: Node, targets: Sequence[Node]) -> int:
    """Steps of the nearest-first tour from ``start`` through every target (connected graph)."""
    here = tables.index[start]
    candidates = [tables.index[t] for t in targets]
    stops = [here] + [candidates[k] for k in tables.nearest_first_tour(here, candidates)]
    return sum(tables.distance(a, b) for a, b in itertools.pairwise(stops))


def scenario_from_graph(
    graph: nx.Graph,
    *,
    drone_start: Node | None = None,
    responder_starts: Sequence[Node] | None = None,
    targets: Sequence[Node] | str | int | None = None,
    max_steps: int | None = None,
    seed: int = 0,
    name: str = "custom",
    **fields: object,
) -> Scenario:
    """A scenario on any graph, with defaults for whatever is not given.

    Defaults: ASCII-map markers where present; else the drone starts on a random corridor cell
    (any cell when there are no rooms) of the largest component, responders next to it, targets
    one per room (4 spread-out cells on maps without rooms), and ``max_steps`` the length of the
    nearest-first tour through the targets. Every random choice comes from ``seed``.
    """
    graph = prepare_graph(graph)
    rng = np.random.default_rng(seed)
    markers = graph.graph.get("markers") or {}
    components = list(nx.connected_components(graph))
    if drone_start is None and markers.get("drone"):
        if len(markers["drone"]) > 1:
            raise ValueError(f"{graph.graph.get('source')}: {len(markers['drone'])} drone "
                             "markers 'D'; a map has at most one")
        drone_start = markers["drone"][0]
    if drone_start is None:
        largest = max(components, key=len)
        cells = [n for n in graph.nodes if n in largest
                 and graph.nodes[n].get("room") == "corridor"] or \
            [n for n in graph.nodes if n in largest]
        drone_start = cells[int(rng.integers(len(cells)))]
    if drone_start not in graph:
        raise ValueError(f"scenario {name!r}: drone start {describe_cell(graph, drone_start)}")
    if responder_starts is None:
        responder_starts = markers.get("responder") or list(graph.neighbors(drone_start)) or \
            [drone_start]
    if targets is None or isinstance(targets, (str, int, np.integer)) or max_steps is None:
        component = next(c for c in components if drone_start in c)
        reachable = graph if len(components) == 1 else \
            graph.subgraph([n for n in graph.nodes if n in component]).copy()
        tables = GraphTables(reachable)
        if targets is None:
            targets = markers.get("target") or ("per_room" if _rooms(graph) else 4)
        if isinstance(targets, (str, int, np.integer)):
            targets = choose_targets(tables, targets, rng,
                                     exclude=(drone_start, *responder_starts))
        if max_steps is None:
            # An unreachable target is left for Scenario to report.
            max_steps = max(1, sweep_length(tables, drone_start, targets)) \
                if all(t in component for t in targets) else 1
    return Scenario(graph, drone_start=drone_start, responder_starts=tuple(responder_starts),
                    targets=tuple(targets), max_steps=max_steps, name=name, **fields)


def resolve_scenario(spec: str | os.PathLike, base_dir: str | os.PathLike | None = None
                     ) -> tuple[str, str]:
    """What a scenario name means: ``("preset", name)``, or ``("map", path)`` for a map file
    (relative to ``base_dir`` when given). Every command and experiment file asks here, so a
    name that is neither gets one message: the presets, the closest one, and where no map file
    was found."""
    text = os.fspath(spec)
    if text in PRESETS:
        return "preset", text
    path = Path(text) if base_dir is None or os.path.isabs(text) else Path(base_dir) / text
    if path.is_file():
        return "map", str(path.resolve() if base_dir is not None else path)
    raise ValueError(unknown_scenario(text, path))


def unknown_scenario(text: str, path: str | os.PathLike | None = None) -> str:
    """The message for a scenario name that is neither a preset nor a map file."""
    close = difflib.get_close_matches(text, list(PRESETS), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    where = f" and no map file at {os.fspath(path)!r}" if path is not None else ""
    return f"unknown scenario {text!r}{hint}: not a preset ({', '.join(PRESETS)}){where}"


def make_scenario(spec: str | os.PathLike | Scenario | nx.Graph = "small",
                  **kwargs: object) -> Scenario:
    """A scenario from a preset name, a map file path, a networkx graph, or a Scenario.

    Keyword arguments go to the preset (e.g. ``connectivity=8``, ``seed`` for ``random64``) or
    to :func:`scenario_from_graph` for maps and graphs (plus ``connectivity`` for map files).
    """
    if isinstance(spec, Scenario):
        if kwargs:
            raise ValueError("make_scenario: options cannot be applied to a ready Scenario")
        return spec
    if isinstance(spec, nx.Graph):
        return scenario_from_graph(spec, **kwargs)
    kind, name = resolve_scenario(spec)
    if kind == "preset":
        try:
            return PRESETS[name](**kwargs)
        except TypeError as exc:
            raise ValueError(f"preset {name!r}: {exc}") from None
    path = name
    connectivity = int(kwargs.pop("connectivity", 4))  # type: ignore[call-overload]
    graph = load_map(path, connectivity=connectivity)
    kwargs.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    return scenario_from_graph(graph, **kwargs)  # type: ignore[arg-type]
