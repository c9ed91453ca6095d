"""Graph builders and the checks that turn any networkx graph into a world graph.

A world graph is an undirected ``networkx.Graph`` whose nodes are the places an agent can occupy
and whose edges are single steps. Grid graphs have ``(row, col)`` nodes with a ``pos`` attribute
and carry ``graph.graph["kind"] == "grid"``, ``"shape"`` and ``"connectivity"``; rooms, where
known, are a ``room`` node attribute.
"""

from __future__ import annotations

import math
from collections.abc import Hashable

import networkx as nx
import numpy as np

Node = Hashable

#: Grid moves in action order after "stay": N, E, S, W, then the diagonals NE, SE, SW, NW.
GRID_MOVES: tuple[tuple[int, int], ...] = ((-1, 0), (0, 1), (1, 0), (0, -1),
                                           (-1, 1), (1, 1), (1, -1), (-1, -1))
GRID_ACTION_NAMES: tuple[str, ...] = ("stay", "N", "E", "S", "W", "NE", "SE", "SW", "NW")


#: the grid moves a map can have: 4 (N, E, S, W; the default) or 8 (diagonals too)
CONNECTIVITIES = (4, 8)


def _check_connectivity(connectivity: int) -> int:
    if connectivity not in CONNECTIVITIES:
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity!r}")
    return connectivity


def grid_from_mask(
    passable: np.ndarray,
    connectivity: int = 4,
    *,
    rooms: np.ndarray | None = None,
    source: str | None = None,
    first_row_line: int | None = None,
) -> nx.Graph:
    """A grid graph over the ``True`` cells of a boolean matrix.

    On 8-connected grids a diagonal step needs both orthogonal cells free (no corner cutting, as
    in the MovingAI benchmarks). ``rooms`` is an optional object array of room labels (``None``
    for no label). ``source`` and ``first_row_line`` (1-based line of row 0 in the file) let later
    errors point into the map file.
    """
    _check_connectivity(connectivity)
    mask = np.asarray(passable, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"a grid mask must be 2-D, got shape {mask.shape}")
    n_rows, n_cols = mask.shape
    graph = nx.Graph(kind="grid", shape=(n_rows, n_cols), connectivity=connectivity,
                     source=source, first_row_line=first_row_line)
    cells = np.argwhere(mask)
    if rooms is None:
        graph.add_nodes_from(((int(r), int(c)), {"pos": (int(r), int(c))}) for r, c in cells)
    else:
        for r, c in cells:
            node = (int(r), int(c))
            label = rooms[r, c]
            attrs = {"pos": node} if label is None else {"pos": node, "room": label}
            graph.add_node(node, **attrs)
    moves = GRID_MOVES[1:3] if connectivity == 4 else (GRID_MOVES[1], GRID_MOVES[2],
                                                       GRID_MOVES[5], GRID_MOVES[6])
    for dr, dc in moves:  # east, south and (8-conn) south-east, south-west: each edge once
        r0, r1 = max(0, -dr), n_rows - max(0, dr)
        c0, c1 = max(0, -dc), n_cols - max(0, dc)
        both = mask[r0:r1, c0:c1] & mask[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        if dr and dc:  # diagonal: both orthogonal neighbours must be free
            both &= mask[r0 + dr:r1 + dr, c0:c1] & mask[r0:r1, c0 + dc:c1 + dc]
        graph.add_edges_from(((int(r) + r0, int(c) + c0), (int(r) + r0 + dr, int(c) + c0 + dc))
                             for r, c in np.argwhere(both))
    return graph


def square_grid(rows: int, cols: int | None = None, connectivity: int = 4) -> nx.Graph:
    """An open ``rows x cols`` grid (square when ``cols`` is omitted)."""
    cols = rows if cols is None else cols
    _check_positive_int("rows", rows)
    _check_positive_int("cols", cols)
    return grid_from_mask(np.ones((rows, cols), dtype=bool), connectivity, source="square_grid")


def cross_grid(size: int = 11, arm_width: int = 5, connectivity: int = 4) -> nx.Graph:
    """A plus-shaped grid: a ``size x size`` square keeping only the two centred bands."""
    _check_positive_int("size", size)
    _check_positive_int("arm_width", arm_width)
    if arm_width > size:
        raise ValueError(f"arm_width ({arm_width}) must not exceed size ({size})")
    lo = (size - arm_width) // 2
    band = np.zeros(size, dtype=bool)
    band[lo:lo + arm_width] = True
    mask = band[:, None] | band[None, :]
    return grid_from_mask(mask, connectivity, source="cross_grid")


def building_grid(size: int = 15, corridor_width: int = 3, connectivity: int = 4) -> nx.Graph:
    """Four rooms, two above and two below a corridor that crosses the building west to east.

    Walls one cell thick separate each room from the corridor and the west rooms from the east
    ones; each room has one door into the corridor, in the middle of its wall. The entrance is
    the corridor's west end, ``(size // 2, 0)``. Rooms are labelled ``NW``, ``NE``, ``SW``,
    ``SE``; the corridor ``corridor`` and door cells ``door``.
    """
    _check_positive_int("size", size)
    _check_positive_int("corridor_width", corridor_width)
    if size % 2 == 0 or corridor_width % 2 == 0:
        raise ValueError(f"size and corridor_width must be odd, got {size} and {corridor_width}")
    mid = size // 2
    top_wall = mid - corridor_width // 2 - 1
    bottom_wall = mid + corridor_width // 2 + 1
    if top_wall < 1:
        raise ValueError(f"corridor_width {corridor_width} leaves no room in a {size}x{size} "
                         "building")
    labels = np.full((size, size), None, dtype=object)
    mask = np.ones((size, size), dtype=bool)
    mask[top_wall, :] = mask[bottom_wall, :] = False
    mask[:top_wall, mid] = mask[bottom_wall + 1:, mid] = False
    labels[top_wall + 1:bottom_wall, :] = "corridor"
    labels[:top_wall, :mid] = "NW"
    labels[:top_wall, mid + 1:] = "NE"
    labels[bottom_wall + 1:, :mid] = "SW"
    labels[bottom_wall + 1:, mid + 1:] = "SE"
    for wall in (top_wall, bottom_wall):
        for door_col in (mid // 2, mid + 1 + (size - mid - 1) // 2):
            mask[wall, door_col] = True
            labels[wall, door_col] = "door"
    labels[~mask] = None
    return grid_from_mask(mask, connectivity, rooms=labels, source="building_grid")


def random_rooms_grid(
    rows: int = 64,
    cols: int = 64,
    n_rooms: int = 6,
    seed: int | np.random.Generator = 0,
    room_size: tuple[int, int] = (6, 14),
    connectivity: int = 4,
) -> nx.Graph:
    """Rectangular rooms placed at random, joined by one-cell corridors along a spanning tree.

    Rooms never touch (a wall of at least one cell separates them); corridors are L-shaped
    between room centres, following the minimum spanning tree of the centres (Manhattan
    distance), so every room is reachable. Room cells are labelled ``room_<i>``, corridor cells
    ``corridor``. Same seed, same map.
    """
    _check_positive_int("rows", rows)
    _check_positive_int("cols", cols)
    _check_positive_int("n_rooms", n_rooms)
    lo, hi = room_size
    if not (1 <= lo <= hi):
        raise ValueError(f"room_size must be (min, max) with 1 <= min <= max, got {room_size}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    rects: list[tuple[int, int, int, int]] = []  # top, left, height, width
    for _ in range(200 * n_rooms):
        if len(rects) == n_rooms:
            break
        h = int(rng.integers(lo, hi + 1))
        w = int(rng.integers(lo, hi + 1))
        if h > rows - 2 or w > cols - 2:
            continue
        top = int(rng.integers(1, rows - h))
        left = int(rng.integers(1, cols - w))
        if all(top + h + 1 <= t or t + th + 1 <= top or left + w + 1 <= lf or lf + tw + 1 <= left
               for t, lf, th, tw in rects):
            rects.append((top, left, h, w))
    if len(rects) < n_rooms:
        raise ValueError(f"could not place {n_rooms} non-touching rooms of side {lo}..{hi} in a "
                         f"{rows}x{cols} grid; ask for fewer or smaller rooms or a larger grid")
    mask = np.zeros((rows, cols), dtype=bool)
    labels = np.full((rows, cols), None, dtype=object)
    centres = []
    for i, (top, left, h, w) in enumerate(rects):
        mask[top:top + h, left:left + w] = True
        labels[top:top + h, left:left + w] = f"room_{i}"
        centres.append((top + h // 2, left + w // 2))
    tree = nx.minimum_spanning_tree(nx.Graph(
        (i, j, {"weight": abs(a[0] - b[0]) + abs(a[1] - b[1])})
        for i, a in enumerate(centres) for j, b in enumerate(centres) if i < j))
    for i, j in sorted(tree.edges()):
        (r0, c0), (r1, c1) = centres[i], centres[j]
        path = ([(r0, c) for c in _span(c0, c1)] + [(r, c1) for r in _span(r0, r1)]
                if rng.random() < 0.5 else
                [(r, c0) for r in _span(r0, r1)] + [(r1, c) for c in _span(c0, c1)])
        for r, c in path:
            if not mask[r, c]:
                mask[r, c] = True
                labels[r, c] = "corridor"
    return grid_from_mask(mask, connectivity, rooms=labels, source="random_rooms_grid")


def _span(a: int, b: int) -> range:
    return range(a, b + 1) if a <= b else range(a, b - 1, -1)


def _check_positive_int(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def expand_edge_lengths(graph: nx.Graph) -> nx.Graph:
    """Replace every edge of integer ``length`` L > 1 by a chain of L unit steps.

    Chain nodes are named ``("edge", u, v, k)`` for k = 1..L-1 from ``u``; each takes the edge's
    ``room`` attribute, else the room of its nearer end, so room-level reports still work. Where
    both ends have a ``pos``, chain nodes get interpolated positions.
    """
    out = nx.Graph(**{k: v for k, v in graph.graph.items() if k != "kind"}, kind="graph")
    out.add_nodes_from(graph.nodes(data=True))
    for u, v, data in graph.edges(data=True):
        length = data.get("length", 1)
        if isinstance(length, float) and length.is_integer():
            length = int(length)
        if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or length < 1:
            raise ValueError(f"edge ({u!r}, {v!r}) has length {length!r}; lengths must be "
                             "positive integers (steps)")
        if length == 1:
            out.add_edge(u, v)
            continue
        pu, pv = graph.nodes[u].get("pos"), graph.nodes[v].get("pos")
        chain = [u]
        for k in range(1, int(length)):
            node = ("edge", u, v, k)
            attrs = {}
            room = data.get("room", graph.nodes[u if 2 * k <= length else v].get("room"))
            if room is not None:
                attrs["room"] = room
            if pu is not None and pv is not None:
                frac = k / length
                attrs["pos"] = tuple(a + (b - a) * frac for a, b in zip(pu, pv, strict=True))
            out.add_node(node, **attrs)
            chain.append(node)
        chain.append(v)
        nx.add_path(out, chain)
    return out


def _looks_like_grid(graph: nx.Graph) -> int | None:
    """The connectivity (4 or 8) if every node is an integer (row, col) and every edge a king
    move, else ``None``."""
    for node in graph.nodes:
        if not (isinstance(node, tuple) and len(node) == 2
                and all(isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                        for x in node)):
            return None
    diagonal = False
    for (r0, c0), (r1, c1) in graph.edges:
        dr, dc = abs(r0 - r1), abs(c0 - c1)
        if max(dr, dc) != 1:
            return None
        diagonal |= dr == dc == 1
    return 8 if diagonal else 4


def prepare_graph(graph: nx.Graph) -> nx.Graph:
    """Check a user's graph and return a world graph (unit steps, grid attributes where it is
    a grid). The input is never modified."""
    if not isinstance(graph, nx.Graph):
        raise TypeError(f"expected a networkx.Graph, got {type(graph).__name__}")
    if graph.is_directed():
        raise ValueError("the world graph must be undirected (moves are reversible); "
                         "convert it with graph.to_undirected()")
    if graph.is_multigraph():
        raise ValueError("the world graph must be a simple graph, not a multigraph")
    if graph.number_of_nodes() == 0:
        raise ValueError("the world graph has no nodes")
    loops = list(nx.selfloop_edges(graph))
    if loops:
        raise ValueError(f"the world graph has self-loops, e.g. at {loops[0][0]!r}; "
                         "staying is always allowed and needs no edge")
    if graph.graph.get("kind") == "grid":
        return graph
    if any("length" in d for _, _, d in graph.edges(data=True)):
        return expand_edge_lengths(graph)
    connectivity = _looks_like_grid(graph)
    out = graph.copy()
    if connectivity is None:
        out.graph["kind"] = "graph"
        return out
    rows = 1 + max(r for r, _ in graph.nodes)
    cols = 1 + max(c for _, c in graph.nodes)
    if min(min(r, c) for r, c in graph.nodes) < 0:
        out.graph["kind"] = "graph"
        return out
    out.graph.update(kind="grid", shape=(int(rows), int(cols)), connectivity=connectivity)
    for node in out.nodes:
        out.nodes[node].setdefault("pos", (int(node[0]), int(node[1])))
    return out


def layout_positions(graph: nx.Graph) -> dict[Node, tuple[float, float]]:
    """(row, col)-like drawing positions: ``pos`` where every node has one, else a seeded
    spring layout (deterministic, so frames of one episode line up)."""
    pos = nx.get_node_attributes(graph, "pos")
    if len(pos) == graph.number_of_nodes() and all(len(p) == 2 for p in pos.values()):
        return {n: (float(p[0]), float(p[1])) for n, p in pos.items()}
    scale = max(1.0, math.sqrt(graph.number_of_nodes()))
    layout = nx.spring_layout(graph, seed=0)
    return {n: (float(-xy[1]) * scale, float(xy[0]) * scale) for n, xy in layout.items()}
