"""The fleet's split of the candidates: the parts, one per drone, whose tours find the
survivor soonest in expectation, by exact dynamic programming over subsets.

A drone touring a set of candidates finds the survivor, if it is there, on arriving at its
candidate; the expected cost of a split is the sum over candidates of their weight times
their drone's arrival time. Visiting ``S`` from its first candidate ``c`` costs ``g[S, c]``
(arrival times counted from ``c``): ``g[S, c] = min over c' of dist[c, c'] * w(S - c) +
g[S - c, c']``. A drone at distance ``d`` from ``c`` pays ``d * w(S)`` more. The parts then
come from a second recursion over the drones, each taking a subset of what is left.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: the most candidates split exactly (the cost grows as the drones times 3 to this power)
MAX_SPLIT_CANDIDATES = 12


@njit(cache=True)
def _part_costs(candidate_dist: np.ndarray, drone_dist: np.ndarray, w: np.ndarray
                ) -> np.ndarray:
    """``cost[d, S]``: the expected cost of drone ``d`` touring the candidate set ``S`` (a
    bit mask) at its best, each candidate weighted by ``w``; 0 for the empty set."""
    n, k = len(w), drone_dist.shape[0]
    full = 1 << n
    weight = np.zeros(full)
    for s in range(1, full):
        low = s & -s
        c = 0
        while (low >> c) != 1:
            c += 1
        weight[s] = weight[s ^ low] + w[c]
    g = np.full((full, n), np.inf)
    for s in range(1, full):
        for c in range(n):
            if not (s >> c) & 1:
                continue
            rest = s ^ (1 << c)
            if rest == 0:
                g[s, c] = 0.0
                continue
            best = np.inf
            for nxt in range(n):
                if (rest >> nxt) & 1:
                    value = candidate_dist[c, nxt] * weight[rest] + g[rest, nxt]
                    if value < best:
                        best = value
            g[s, c] = best
    cost = np.zeros((k, full))
    for d in range(k):
        for s in range(1, full):
            best = np.inf
            for c in range(n):
                if (s >> c) & 1:
                    value = drone_dist[d, c] * weight[s] + g[s, c]
                    if value < best:
                        best = value
            cost[d, s] = best
    return cost


@njit(cache=True)
def _split(cost: np.ndarray) -> np.ndarray:
    """Each drone's subset (bit masks), the summed part costs least: drone ``d`` takes a
    subset of what drones ``0..d-1`` left, the last all that is left."""
    k, full = cost.shape
    everything = full - 1
    best = np.zeros((k, full))  # best[d, S]: drones d.. covering S
    choice = np.zeros((k, full), dtype=np.int64)
    for s in range(full):
        best[k - 1, s] = cost[k - 1, s]
        choice[k - 1, s] = s
    for d in range(k - 2, -1, -1):
        for s in range(full):
            b, pick = np.inf, 0
            t = s
            while True:  # every subset t of s, s itself first
                value = cost[d, t] + best[d + 1, s ^ t]
                if value < b - 1e-12:
                    b, pick = value, t
                if t == 0:
                    break
                t = (t - 1) & s
            best[d, s] = b
            choice[d, s] = pick
    parts = np.zeros(k, dtype=np.int64)
    left = everything
    for d in range(k):
        parts[d] = choice[d, left]
        left ^= parts[d]
    return parts


def fleet_split(candidate_dist: np.ndarray, drone_dist: np.ndarray, weights: np.ndarray
                ) -> list[list[int]]:
    """Each drone's part of the candidates (indices), the split whose tours find the
    survivor soonest in expectation: ``candidate_dist[c, c']`` the candidates' distances,
    ``drone_dist[d, c]`` each drone's distance to each, ``weights`` the candidates' (those of
    weight 0 are in no part). Beyond :data:`MAX_SPLIT_CANDIDATES` with weight, the most
    probable are split and each other candidate goes to the part of its nearest one."""
    order = np.argsort(-weights, kind="stable")
    order = order[weights[order] > 0]
    kept = np.sort(order[:MAX_SPLIT_CANDIDATES])
    n_drones = drone_dist.shape[0]
    if len(kept) == 0:
        return [[] for _ in range(n_drones)]
    cost = _part_costs(np.ascontiguousarray(candidate_dist[np.ix_(kept, kept)], dtype=float),
                       np.ascontiguousarray(drone_dist[:, kept], dtype=float),
                       np.ascontiguousarray(weights[kept], dtype=float))
    masks = _split(cost)
    parts = [[int(kept[c]) for c in range(len(kept)) if (int(m) >> c) & 1] for m in masks]
    for c in order[MAX_SPLIT_CANDIDATES:]:
        nearest = kept[int(np.argmin(candidate_dist[c, kept]))]
        for part in parts:
            if nearest in part:
                part.append(int(c))
    return [sorted(part) for part in parts]
