"""Integer tables derived from a world graph, computed once per scenario and shared.

Everything fast (environment steps, responder models, filters, the planner) works on node
*indices* ``0..n_nodes-1`` and these arrays. Memory is O(targets x nodes) plus
O(nodes x actions): distances between two arbitrary nodes are computed on demand by BFS and
cached, never stored as an all-pairs matrix.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Iterable, Sequence

import networkx as nx
import numpy as np

from airsar_marl.graphs import GRID_ACTION_NAMES, GRID_MOVES

Node = Hashable


def bfs_distances(neighbors: np.ndarray, sources: int | Sequence[int],
                  limit: int | None = None, closed: np.ndarray | None = None) -> np.ndarray:
    """Hop distances from the nearest of ``sources`` to every node (-1: unreachable, or farther
    than ``limit``). ``neighbors`` is a padded table (-1 = no neighbour). A node marked in
    ``closed`` gets its distance but is gone no further from: on an undirected graph the
    distances are then the steps to the sources that never enter a closed node (one may start
    on one)."""
    dist = np.full(neighbors.shape[0], -1, dtype=np.int32)
    frontier = np.unique(np.atleast_1d(np.asarray(sources, dtype=np.int64)))
    dist[frontier] = 0
    depth = 0
    while frontier.size and (limit is None or depth < limit):
        depth += 1
        reached = neighbors[frontier].ravel()
        reached = reached[reached >= 0]
        reached = np.unique(reached[dist[reached] < 0])
        dist[reached] = depth
        frontier = reached if closed is None else reached[~closed[reached]]
    return dist


class GraphTables:
    """Node index, neighbour and action tables, and BFS distances for one world graph.

    Actions: 0 is "stay"; on grids 1..4 are N, E, S, W (row - 1, col + 1, row + 1, col - 1) and,
    8-connected, 5..8 NE, SE, SW, NW; on other graphs slot k >= 1 is the k-th neighbour in
    node-index order. An action without an edge (a wall) leaves the agent where it is.
    """

    def __init__(self, graph: nx.Graph, targets: Sequence[Node] = (),
                 sources: Iterable[Node] = (), cache_size: int = 256) -> None:
        self.graph = graph
        self.nodes: tuple[Node, ...] = tuple(graph.nodes)
        self.index: dict[Node, int] = {node: i for i, node in enumerate(self.nodes)}
        self.n_nodes = len(self.nodes)
        self.is_grid = graph.graph.get("kind") == "grid"
        if self.is_grid:
            self._build_grid_actions(int(graph.graph["connectivity"]))
        else:
            self._build_slot_actions()
        self.neighbors = self.action_next[:, 1:].copy()
        self.neighbors[self.action_mask[:, 1:] == 0] = -1
        self.degree = self.action_mask[:, 1:].sum(axis=1).astype(np.int32)
        #: the graph's own neighbour table, symmetric (``neighbors`` less what is closed)
        self.open_neighbors = self.neighbors
        #: the nodes a walker on these tables never steps into (none: see :meth:`avoiding`)
        self.closed = np.zeros(self.n_nodes, dtype=bool)
        for arr in (self.action_next, self.action_mask, self.neighbors, self.degree,
                    self.closed):
            arr.flags.writeable = False

        self.targets: tuple[Node, ...] = tuple(targets)
        self.target_index = np.array([self.index[t] for t in self.targets], dtype=np.int32)
        self.target_dist = np.stack([bfs_distances(self.neighbors, int(t))
                                     for t in self.target_index]) if self.targets else \
            np.zeros((0, self.n_nodes), dtype=np.int32)
        #: steps between every two candidates, ``[k, j]``
        self.candidate_dist = np.ascontiguousarray(self.target_dist[:, self.target_index])
        self.next_hop = np.stack([self._next_hop(d) for d in self.target_dist]) \
            if self.targets else np.zeros((0, self.n_nodes), dtype=np.int8)
        #: node index -> the first candidate index there (see :meth:`candidate_of`)
        self._candidate_at: dict[int, int] = {}
        for k, t in enumerate(self.target_index):
            self._candidate_at.setdefault(int(t), k)
        self._rows: dict[int, np.ndarray] = {int(t): row for t, row in
                                             zip(self.target_index, self.target_dist, strict=True)}
        for node in sources:
            i = self.index[node]
            if i not in self._rows:
                self._rows[i] = bfs_distances(self.neighbors, i)
        for arr in (self.target_index, self.target_dist, self.candidate_dist, self.next_hop,
                    *self._rows.values()):
            arr.flags.writeable = False
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._balls: dict[tuple[int, int], frozenset[int]] = {}

    def avoiding(self, closed: Iterable[int]) -> GraphTables:
        """These tables as a walker who never steps into the node indices ``closed`` sees them
        (a marked hazard): moves into them masked off (leaving one stays allowed), and every
        distance the steps to its node along such moves (a node cut off by closed ones is -1:
        unreachable). Actions and node indices are unchanged; a responder model compiled on
        them plans around the closed nodes."""
        shut = self.closed.copy()
        shut[np.fromiter(closed, dtype=np.int64)] = True
        out = object.__new__(GraphTables)
        out.__dict__.update(self.__dict__)
        out.closed = shut
        out.closed.flags.writeable = False
        mask = self.action_mask.copy()
        into = mask[:, 1:]
        into[shut[self.action_next[:, 1:]]] = 0
        out.action_mask = mask
        out.neighbors = self.action_next[:, 1:].copy()
        out.neighbors[mask[:, 1:] == 0] = -1
        out.degree = mask[:, 1:].sum(axis=1).astype(np.int32)
        out.target_dist = np.stack([out._distances_to(int(t)) for t in self.target_index]) \
            if self.targets else self.target_dist
        out.candidate_dist = np.ascontiguousarray(out.target_dist[:, self.target_index])
        out.next_hop = np.stack([out._next_hop(d) for d in out.target_dist]) \
            if self.targets else self.next_hop
        out._rows = {int(t): row for t, row in
                     zip(self.target_index, out.target_dist, strict=True)}
        for i in self._rows:
            if i not in out._rows:
                out._rows[i] = out._distances_to(i)
        for arr in (out.action_mask, out.neighbors, out.degree, out.target_dist,
                    out.candidate_dist, out.next_hop, *out._rows.values()):
            arr.flags.writeable = False
        out._cache = OrderedDict()
        out._balls = {}
        return out

    def _distances_to(self, i: int) -> np.ndarray:
        """The steps from every node to node index ``i`` that never enter a closed node
        (the graph's own hops where none is)."""
        if self.open_neighbors is self.neighbors:
            return bfs_distances(self.neighbors, i)
        return bfs_distances(self.open_neighbors, i, closed=self.closed)

    # -- construction -----------------------------------------------------------------------
    def _build_grid_actions(self, connectivity: int) -> None:
        self.n_actions = 1 + connectivity
        self.action_names = GRID_ACTION_NAMES[:self.n_actions]
        slot = np.full((3, 3), -1, dtype=np.int64)  # (drow + 1, dcol + 1) -> action
        for k, (dr, dc) in enumerate(GRID_MOVES[:connectivity]):
            slot[dr + 1, dc + 1] = k + 1
        coords = np.array(self.nodes, dtype=np.int64).reshape(-1, 2)
        rows, cols = self.graph.graph["shape"]
        cell_index = np.full((rows, cols), -1, dtype=np.int64)
        cell_index[coords[:, 0], coords[:, 1]] = np.arange(self.n_nodes)
        edges = np.array(list(self.graph.edges), dtype=np.int64).reshape(-1, 4)
        iu = cell_index[edges[:, 0], edges[:, 1]]
        iv = cell_index[edges[:, 2], edges[:, 3]]
        dr, dc = edges[:, 2] - edges[:, 0], edges[:, 3] - edges[:, 1]
        ok = (np.abs(dr) <= 1) & (np.abs(dc) <= 1)
        fwd = np.where(ok, slot[np.clip(dr + 1, 0, 2), np.clip(dc + 1, 0, 2)], -1)
        back = np.where(ok, slot[np.clip(1 - dr, 0, 2), np.clip(1 - dc, 0, 2)], -1)
        if np.any(fwd < 0):
            k = int(np.flatnonzero(fwd < 0)[0])
            u, v = tuple(edges[k, :2].tolist()), tuple(edges[k, 2:].tolist())
            raise ValueError(f"grid edge ({u!r}, {v!r}) is not a {connectivity}-connected move")
        nxt = np.repeat(np.arange(self.n_nodes, dtype=np.int32)[:, None], self.n_actions, axis=1)
        mask = np.zeros((self.n_nodes, self.n_actions), dtype=np.int8)
        mask[:, 0] = 1
        nxt[iu, fwd], mask[iu, fwd] = iv, 1
        nxt[iv, back], mask[iv, back] = iu, 1
        self.action_next, self.action_mask = nxt, mask

    def _build_slot_actions(self) -> None:
        index = self.index
        adjacency = [sorted(index[w] for w in self.graph[node]) for node in self.nodes]
        max_degree = max((len(a) for a in adjacency), default=0)
        self.n_actions = 1 + max_degree
        self.action_names = ("stay", *(f"to_neighbour_{k}" for k in range(1, self.n_actions)))
        nxt = np.repeat(np.arange(self.n_nodes, dtype=np.int32)[:, None], self.n_actions, axis=1)
        mask = np.zeros((self.n_nodes, self.n_actions), dtype=np.int8)
        mask[:, 0] = 1
        for i, adj in enumerate(adjacency):
            nxt[i, 1:1 + len(adj)] = adj
            mask[i, 1:1 + len(adj)] = 1
        self.action_next, self.action_mask = nxt, mask

    def _next_hop(self, dist: np.ndarray) -> np.ndarray:
        """The first action (in action order) that lowers the distance; 0 at the target and
        where it cannot be reached."""
        closer = (dist[self.action_next[:, 1:]] == dist[:, None] - 1) & \
            (self.action_mask[:, 1:] == 1) & (dist[:, None] > 0)
        hop = (np.argmax(closer, axis=1) + 1).astype(np.int8)
        hop[~closer.any(axis=1)] = 0
        return hop

    # -- queries ----------------------------------------------------------------------------
    def distances_from(self, i: int) -> np.ndarray:
        """Hop distances from node index ``i`` to every node (read-only; cached). On tables
        that avoid closed nodes, the steps from every node to ``i`` (see :meth:`avoiding`)."""
        row = self._rows.get(i)
        if row is not None:
            return row
        row = self._cache.get(i)
        if row is None:
            row = self._distances_to(i)
            row.flags.writeable = False
            self._cache[i] = row
            if len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(i)
        return row

    def distance(self, i: int, j: int) -> int:
        """Shortest-path cost in steps between node indices ``i`` and ``j``."""
        if j in self._rows:
            return int(self._rows[j][i])
        return int(self.distances_from(i)[j])

    def cost(self, a: Node, b: Node) -> int:
        """Shortest-path cost in steps between two nodes."""
        return self.distance(self.index[a], self.index[b])

    def candidate_of(self, i: int) -> int:
        """The candidate index (position in ``targets``) at node index ``i``; -1 where none
        is."""
        return self._candidate_at.get(int(i), -1)

    def first_step(self, here: int, node: int) -> int:
        """The first action of a shortest path from node index ``here`` to node index
        ``node``: the first such action in action order, 0 (stay) once there or where
        ``node`` cannot be reached."""
        k = self.candidate_of(node)
        if k >= 0:  # candidates have their next hops tabled
            return int(self.next_hop[k, here])
        dist = self.distances_from(node)
        for a in range(1, self.n_actions):
            if self.action_mask[here, a] and dist[self.action_next[here, a]] == dist[here] - 1:
                return a
        return 0

    def nearest_first_tour(self, start: int, candidates: Sequence[int]) -> list[int]:
        """The order (positions in ``candidates``, node indices) in which a nearest-first
        tour from node index ``start`` visits them; ties go to the earlier candidate."""
        rows = [self.distances_from(int(c)) for c in candidates]
        here, left, order = start, set(range(len(candidates))), []
        while left:
            k = min(left, key=lambda j: (int(rows[j][here]), j))
            order.append(k)
            here = int(candidates[k])
            left.remove(k)
        return order

    def ball(self, i: int, radius: int) -> frozenset[int]:
        """Node indices within ``radius`` hops of ``i`` (cached)."""
        key = (i, radius)
        found = self._balls.get(key)
        if found is None:
            dist = bfs_distances(self.open_neighbors, i, limit=radius)
            found = frozenset(np.flatnonzero(dist >= 0).tolist())
            if len(self._balls) < 65536:
                self._balls[key] = found
        return found

    def within(self, i: int, j: int, radius: int) -> bool:
        """Whether ``j`` is at most ``radius`` hops from ``i``."""
        return i == j if radius == 0 else j in self.ball(i, radius)

    def step(self, i: int, action: int) -> int:
        """The node index reached from ``i`` by ``action`` (a wall means staying)."""
        return int(self.action_next[i, action])

    def nbytes(self) -> int:
        """Bytes held by the arrays (for memory reports)."""
        arrays = [self.action_next, self.action_mask, self.neighbors, self.degree,
                  self.target_dist, self.next_hop, *self._rows.values(), *self._cache.values()]
        return int(sum(a.nbytes for a in arrays))
