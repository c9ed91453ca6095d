"""What a belief is worth at a planning leaf: the expected number of steps until the drone
stands on the target if it now tours the candidates, under the belief's target weights and
the episode's step limit.

The tour is the one that minimises the expected arrival time: exactly (a dynamic programme over
subsets of candidates, the weighted "travelling repairman" problem) for up to
:data:`EXACT_CANDIDATES` candidates with weight, and by the greedy rule "next, the candidate
with the most weight per step of travel" beyond. It is then charged as ``run`` reports: a
target reached on step ``s`` within the limit costs ``s``; one reached after it costs the limit
plus a failure penalty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

#: tours over at most this many candidates with weight are optimal; longer ones greedy
EXACT_CANDIDATES = 8


@dataclass(frozen=True)
class TourValue:
    """A leaf value: the tour (candidate indices, in order), the expected cost and the
    probability of reaching the target within the limit."""

    tour: tuple[int, ...]
    expected_cost: float
    success_prob: float


@njit(cache=True)
def _exact_order(start_dist, between, weights):
    """The order of candidates ``0..n-1`` minimising sum_j w_j * arrival_j, from a start at
    ``start_dist[j]`` steps of each, ``between[i, j]`` steps apart (Held-Karp over subsets:
    each leg costs its length times the weight not yet reached)."""
    n = weights.shape[0]
    full = (1 << n) - 1
    reached = np.zeros(1 << n)
    for subset in range(1, 1 << n):
        low = subset & -subset
        j = 0
        while (1 << j) != low:
            j += 1
        reached[subset] = reached[subset ^ low] + weights[j]
    total = reached[full]
    cost = np.full((1 << n, n), np.inf)
    back = np.full((1 << n, n), -1, dtype=np.int64)
    for j in range(n):
        cost[1 << j, j] = start_dist[j] * total
    for subset in range(1, 1 << n):
        remaining = total - reached[subset]
        for i in range(n):
            if not (subset >> i) & 1 or cost[subset, i] == np.inf:
                continue
            for j in range(n):
                if (subset >> j) & 1:
                    continue
                nxt = subset | (1 << j)
                c = cost[subset, i] + between[i, j] * remaining
                if c < cost[nxt, j]:
                    cost[nxt, j] = c
                    back[nxt, j] = i
    last = 0
    for j in range(1, n):
        if cost[full, j] < cost[full, last]:
            last = j
    order = np.empty(n, dtype=np.int64)
    subset = full
    for position in range(n - 1, -1, -1):
        order[position] = last
        previous = back[subset, last]
        subset ^= 1 << last
        last = previous
    return order


def charge(arrival: int, limit: int, failure_penalty: float) -> float:
    """What reaching the target on step ``arrival`` costs, as ``run`` reports it: the step,
    or the limit plus ``failure_penalty`` when it comes after the limit."""
    return float(arrival) if arrival <= limit else float(limit + failure_penalty)


def seen_target_value(tables, drone: int, target: int, steps_taken: int, limit: int,
                      failure_penalty: float) -> TourValue:
    """The value of walking from node index ``drone`` straight to the target seen at node
    index ``target``, ``steps_taken`` steps in (a tour of one candidate that holds all the
    weight)."""
    k = tables.candidate_of(target)
    arrival = steps_taken + int(tables.target_dist[k, drone])
    return TourValue((k,), charge(arrival, limit, failure_penalty), float(arrival <= limit))


def _greedy_order(start_dist: np.ndarray, between: np.ndarray, weights: np.ndarray
                  ) -> np.ndarray:
    order: list[int] = []
    left = set(range(len(weights)))
    dist = start_dist.astype(float)
    while left:
        j = max(left, key=lambda c: (weights[c] / max(dist[c], 1.0), -dist[c], -c))
        order.append(j)
        left.remove(j)
        dist = between[j].astype(float)
    return np.array(order, dtype=np.int64)


def tour_value(tables, drone: int, weights: np.ndarray, steps_taken: int, limit: int,
               failure_penalty: float) -> TourValue:
    """The value of touring the candidates from node index ``drone`` with target weights
    ``weights`` (one per candidate; candidates without weight are skipped), ``steps_taken``
    steps into an episode of ``limit`` steps."""
    weights = np.asarray(weights, dtype=float)
    candidates = np.flatnonzero(weights > 0)
    if len(candidates) == 0:
        return TourValue((), float(limit + failure_penalty), 0.0)
    w = weights[candidates] / weights[candidates].sum()
    start_dist = tables.target_dist[candidates, drone].astype(np.int64)
    between = tables.target_dist[np.ix_(candidates, tables.target_index[candidates])] \
        .astype(np.int64)
    order = _exact_order(start_dist, between, w) if len(candidates) <= EXACT_CANDIDATES \
        else _greedy_order(start_dist, between, w)
    arrival, here, cost, success = steps_taken, -1, 0.0, 0.0
    for j in order:
        arrival += int(start_dist[j] if here < 0 else between[here, j])
        here = j
        cost += w[j] * charge(arrival, limit, failure_penalty)
        success += w[j] * (arrival <= limit)
    return TourValue(tuple(int(candidates[j]) for j in order), float(cost), float(success))
