"""The symmetries of a scenario that the bound search may merge beliefs under: the mirrors
and rotations of a grid that map the graph, the drone's start, its moves, the drone's prior
over the responders and the target, and the responders' model onto themselves.

The optimal expected steps of a belief equal those of its image under such a symmetry, so
the search stores one of them (`small`'s mirror halves its graph). A symmetry is only taken
once checked on the arrays the search itself reads: its transition probabilities, its sensor
and the start belief, so a model or a map that breaks it leaves the identity alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.beliefs.base import FilterModel
from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.kernels import decode_state


@dataclass(frozen=True)
class Symmetries:
    """The symmetries kept (the identity first): per symmetry, each graph node's image
    (``nodes``), each candidate's (``targets``), each drone move's (``moves``: a move from a
    node becomes this move from the node's image)."""

    nodes: np.ndarray
    targets: np.ndarray
    moves: np.ndarray

    def __len__(self) -> int:
        return self.nodes.shape[0]


def _grid_maps(nodes: list) -> list[dict]:
    """The eight symmetries of a square's bounding box (four of a rectangle's) as maps of the
    graph's grid cells, those that map the cells onto themselves; empty when the nodes are not
    grid cells."""
    if not all(isinstance(n, tuple) and len(n) == 2 and
               all(isinstance(x, (int, np.integer)) for x in n) for n in nodes):
        return []
    rows, cols = [n[0] for n in nodes], [n[1] for n in nodes]
    r0, c0, h, w = min(rows), min(cols), max(rows) - min(rows), max(cols) - min(cols)
    transforms = [lambda r, c: (r, c), lambda r, c: (h - r, c), lambda r, c: (r, w - c),
                  lambda r, c: (h - r, w - c)]
    if h == w:
        transforms += [lambda r, c: (c, r), lambda r, c: (w - c, h - r),
                       lambda r, c: (c, h - r), lambda r, c: (w - c, r)]
    cells = set(nodes)
    maps = []
    for f in transforms:
        image = {}
        for r, c in nodes:
            fr, fc = f(r - r0, c - c0)
            image[(r, c)] = (fr + r0, fc + c0)
        if set(image.values()) == cells:
            maps.append(image)
    return maps


def _moves_map(action_next: np.ndarray, mask: np.ndarray, node_map: np.ndarray
               ) -> np.ndarray | None:
    """Per drone move, the move that takes each node's image where the move takes the node
    (None: no such move for some move, or two moves with one image)."""
    n_actions = action_next.shape[1]
    moves = np.full(n_actions, -1, dtype=np.int64)
    for a in range(n_actions):
        for b in range(n_actions):
            legal = mask[:, a]
            if np.array_equal(mask[node_map, b], legal) and np.array_equal(
                    action_next[node_map[legal], b], node_map[action_next[legal, a]]):
                moves[a] = b
                break
        if moves[a] < 0:
            return None
    return moves if len(set(moves.tolist())) == n_actions else None  # (a permutation)


def _keeps_model(fm: FilterModel, node_map: np.ndarray, target_map: np.ndarray) -> bool:
    """Whether every responder's one-step distribution over (next mode, next node) from
    (believed target, mode, node) is that of its image, and every view of the sensor the image
    of the view from the node."""
    prob, next_node, next_mode = (fm.stacked[key] for key in ("prob", "next_node", "next_mode"))
    n_resp, n_believed, n_modes_max, n_nodes, _ = prob.shape
    for r in range(n_resp):
        for b in range(n_believed):
            for m in range(n_modes_max):
                for i in range(n_nodes):
                    here = _distribution(prob, next_node, next_mode, r, b, m, i)
                    there = _distribution(prob, next_node, next_mode, r, target_map[b], m,
                                          node_map[i])
                    mapped = {(mode, int(node_map[node])): p for (mode, node), p in here.items()}
                    if mapped.keys() != there.keys() or any(
                            abs(p - there[key]) > 1e-12 for key, p in mapped.items()):
                        return False
    reach = fm.model.reach

    def view(i: int, image: np.ndarray) -> dict[int, tuple[float, float]]:
        lo, hi = reach.start[i], reach.start[i + 1]
        return dict(zip(image[reach.nodes[lo:hi]].tolist(),
                        zip(reach.detect[lo:hi].tolist(), reach.confirm[lo:hi].tolist(),
                            strict=True), strict=True))

    same = np.arange(n_nodes)
    return all(view(i, node_map) == view(int(node_map[i]), same) for i in range(n_nodes))


def _distribution(prob, next_node, next_mode, r, b, m, i) -> dict:
    out: dict = {}
    for s in np.flatnonzero(prob[r, b, m, i] > 0):
        key = (int(next_mode[r, b, m, i, s]), int(next_node[r, b, m, i, s]))
        out[key] = out.get(key, 0.0) + float(prob[r, b, m, i, s])
    return out


def _keeps_start(root: CompleteFilter, node_map: np.ndarray, target_map: np.ndarray,
                 drone: int) -> bool:
    """Whether the drone's start and its prior (target weights, each responder's states) are
    their own image."""
    if node_map[drone] != drone or not np.allclose(root.w[target_map], root.w, atol=1e-12):
        return False
    n_nodes = root.fm.tables.n_nodes
    for factor, n_modes in zip(root.factors, root.fm.stacked["n_modes"].tolist(), strict=True):
        states = {}
        for k in range(len(root.w)):
            codes, probs = factor.segment(k)
            states.update({(k, int(c)): float(p) for c, p in zip(codes, probs, strict=True)})
        image = {}
        for (k, c), p in states.items():
            b, m, i = decode_state(c, n_nodes, n_modes)
            image[(int(target_map[k]), int((target_map[b] * n_modes + m) * n_nodes +
                                           node_map[i]))] = p
        if image.keys() != states.keys() or any(abs(p - states[key]) > 1e-12
                                                 for key, p in image.items()):
            return False
    return True


def scenario_symmetries(root: CompleteFilter, identity_only: bool = False) -> Symmetries:
    """The symmetries of the search from ``root`` (a ``cF`` start belief): the identity, and
    (unless ``identity_only``) each grid mirror or rotation that keeps the graph, the drone's
    moves and start, the candidates, the start belief, the sensor and the responders'
    model."""
    fm = root.fm
    tb = fm.tables
    n_targets = len(tb.target_index)
    identity = (np.arange(tb.n_nodes), np.arange(n_targets), np.arange(tb.n_actions))
    kept = [identity]
    nodes = [tb.nodes[i] for i in range(tb.n_nodes)]
    drone = int(root.drone)
    target_of = {int(t): k for k, t in enumerate(tb.target_index)}
    if not identity_only and fm.stacked["prob"].shape[1] == n_targets:  # (candidates only)
        for image in _grid_maps(nodes)[1:]:
            node_map = np.array([tb.index[image[n]] for n in nodes], dtype=np.int64)
            if any(int(node_map[t]) not in target_of for t in tb.target_index):
                continue
            target_map = np.array([target_of[int(node_map[t])] for t in tb.target_index],
                                  dtype=np.int64)
            moves = _moves_map(tb.action_next, tb.action_mask, node_map)
            if moves is None or not _keeps_start(root, node_map, target_map, drone) or \
                    not _keeps_model(fm, node_map, target_map):
                continue
            kept.append((node_map, target_map, moves))
    return Symmetries(*(np.stack([k[j] for k in kept]).astype(np.int64) for j in range(3)))
