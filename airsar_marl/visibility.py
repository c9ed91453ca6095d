"""Line of sight on a grid map: which cells a camera over a cell sees within a radius.

Cell ``(row, col)`` is the closed unit square around its centre. A cell sees another when the
segment between their centres meets no blocked cell, touching included (the segment's
*supercover*): a view through the shared corner of two cells needs both of them free, as a step
between diagonal cells does on the grids here, and the relation is symmetric. Cells off the map
are blocked. The radius is Euclidean, in cells, between centres.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from airsar_marl.tables import GraphTables


@njit(cache=True)
def _clear(blocked, r0, c0, r1, c1):
    """Whether the segment between the centres of ``(r0, c0)`` and ``(r1, c1)`` meets no
    blocked cell: the cells it meets, in order, from the crossings of the cell borders
    (at t = (2k + 1) / (2 |dr|) for rows, (2m + 1) / (2 |dc|) for columns)."""
    n_rows, n_cols = blocked.shape
    dr, dc = r1 - r0, c1 - c0
    sr, sc = (1 if dr > 0 else -1), (1 if dc > 0 else -1)
    ar, ac = abs(dr), abs(dc)
    i, j, k, m = r0, c0, 0, 0
    while k < ar or m < ac:
        if m >= ac:
            row_first, both = True, False
        elif k >= ar:
            row_first, both = False, False
        else:  # compare (2k + 1) / ar with (2m + 1) / ac
            left, right = (2 * k + 1) * ac, (2 * m + 1) * ar
            row_first, both = left < right, left == right
        if both:  # through a corner: the four cells around it
            for a, b in ((i + sr, j), (i, j + sc), (i + sr, j + sc)):
                if not (0 <= a < n_rows and 0 <= b < n_cols) or blocked[a, b]:
                    return False
            i, j, k, m = i + sr, j + sc, k + 1, m + 1
        elif row_first:
            i, k = i + sr, k + 1
        else:
            j, m = j + sc, m + 1
        if not (0 <= i < n_rows and 0 <= j < n_cols) or blocked[i, j]:
            return False
    return True


@njit(cache=True)
def _visible_sets(blocked, index, cells, offsets_r, offsets_c):
    """For every node (``cells[v]`` the cell of node ``v``; ``index`` the node of each cell,
    -1 where none), the nodes it sees among the ``offsets`` (sorted by distance)."""
    n = cells.shape[0]
    n_rows, n_cols = blocked.shape
    start = np.zeros(n + 1, dtype=np.int64)
    seen = np.empty(n * offsets_r.shape[0], dtype=np.int64)
    count = 0
    for v in range(n):
        r0, c0 = cells[v, 0], cells[v, 1]
        for e in range(offsets_r.shape[0]):
            r1, c1 = r0 + offsets_r[e], c0 + offsets_c[e]
            if 0 <= r1 < n_rows and 0 <= c1 < n_cols and index[r1, c1] >= 0 and \
                    _clear(blocked, r0, c0, r1, c1):
                seen[count] = index[r1, c1]
                count += 1
        start[v + 1] = count
    return start, seen[:count].copy()


@dataclass(frozen=True, eq=False)
class Visibility:
    """What is in view from every node of a grid map, within ``radius`` cells.

    Attributes:
        radius: the reach, in cells between centres.
        start: ``seen[start[v]:start[v + 1]]`` are the node indices node ``v`` sees (itself
            first, then by distance).
        seen: those node indices, node after node.
        distance: each entry's distance from its node, in cells.
    """

    radius: float
    start: np.ndarray
    seen: np.ndarray
    distance: np.ndarray

    def of(self, node: int) -> np.ndarray:
        """The node indices that node index ``node`` sees."""
        return self.seen[self.start[node]:self.start[node + 1]]

    def sees(self, observer: int, other: int) -> bool:
        return bool(np.any(self.of(observer) == other))


def view_offsets(radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (row, column) offsets within ``radius`` cells, nearest first (ties in row, then
    column order), and their distances."""
    reach = int(np.floor(radius))
    dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    dr, dc = dr.ravel(), dc.ravel()
    dist = np.hypot(dr, dc)
    keep = dist <= radius + 1e-9
    order = np.lexsort((dc[keep], dr[keep], dist[keep]))
    return dr[keep][order].astype(np.int64), dc[keep][order].astype(np.int64), \
        dist[keep][order]


def grid_visibility(tables: GraphTables, free: np.ndarray, radius: float) -> Visibility:
    """Line of sight within ``radius`` cells on the grid whose open cells are ``free`` (a
    boolean matrix; what is not free blocks the view), for the nodes of ``tables``: free
    ``(row, col)`` cells (a map's open cells that no node stands for, such as an unreachable
    pocket, are seen through but not seen)."""
    if isinstance(radius, bool) or not isinstance(radius, int | float) or not radius >= 0:
        raise ValueError(f"a line-of-sight radius must be a number >= 0, got {radius!r}")
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2:
        raise ValueError(f"a grid's free cells must be a 2-D matrix, got shape {free.shape}")
    n_rows, n_cols = free.shape
    cells = np.array(tables.nodes, dtype=np.int64).reshape(-1, 2)
    inside = (cells >= 0).all(axis=1) & (cells[:, 0] < n_rows) & (cells[:, 1] < n_cols)
    if not inside.all() or not free[cells[:, 0], cells[:, 1]].all():
        bad = tables.nodes[int(np.flatnonzero(~inside)[0])] if not inside.all() else \
            tables.nodes[int(np.flatnonzero(~free[cells[:, 0], cells[:, 1]])[0])]
        raise ValueError(f"node {bad!r} is not a free cell of the {n_rows} x {n_cols} grid")
    index = np.full((n_rows, n_cols), -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    offsets_r, offsets_c, _ = view_offsets(radius)
    start, seen = _visible_sets(~free, index, cells, offsets_r, offsets_c)
    owner = np.repeat(np.arange(len(cells)), np.diff(start))
    distance = np.hypot(*(cells[seen] - cells[owner]).T)
    return Visibility(float(radius), start, seen, distance)


_CACHE: weakref.WeakKeyDictionary[GraphTables, dict[float, Visibility]] = \
    weakref.WeakKeyDictionary()


def line_of_sight(tables: GraphTables, radius: float) -> Visibility:
    """The line of sight within ``radius`` cells on the grid map ``tables`` describes (its
    graph's nodes are the map's open cells), computed once per map and radius."""
    graph = tables.graph
    if graph.graph.get("kind") != "grid" or "shape" not in graph.graph:
        raise ValueError("line of sight needs a grid map (a map file, or a preset: they are "
                         "grids); this graph has no cells to see across")
    per_radius = _CACHE.setdefault(tables, {})
    key = float(radius)
    if key not in per_radius:
        free = np.zeros(tuple(graph.graph["shape"]), dtype=bool)
        cells = np.array(tables.nodes, dtype=np.int64).reshape(-1, 2)
        free[cells[:, 0], cells[:, 1]] = True
        per_radius[key] = grid_visibility(tables, free, radius)
    return per_radius[key]
