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
def _exact_order(start_dist, between, weights, pruned=True):
    """The order of candidates ``0..n-1`` minimising sum_j w_j * arrival_j, from a start at
    ``start_dist[j]`` steps of each, ``between[i, j]`` steps apart (Held-Karp over subsets:
    each leg costs its length times the weight not yet reached).

    ``pruned``: a partial tour that cannot beat the greedy order's cost, even if its every
    later leg were as short as its next one can be, is not extended. That bound is consistent
    (no extension lowers it), so every partial tour of an optimal one is extended and the
    order is the one the full programme (``pruned=False``) finds."""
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
    beaten = np.inf  # what a partial tour must stay within to be extended
    greedy = np.arange(n)
    if pruned:
        greedy = _greedy_order(start_dist, between, weights)
        beaten, here, left = 0.0, -1, total
        for position in range(n):
            j = greedy[position]
            beaten += (start_dist[j] if here < 0 else between[here, j]) * left
            left -= weights[j]
            here = j
        beaten += 1e-9 * (abs(beaten) + 1.0)  # (rounding must not cut the greedy order)
    cost = np.full((1 << n, n), np.inf)
    back = np.full((1 << n, n), -1, dtype=np.int64)
    for j in range(n):
        cost[1 << j, j] = start_dist[j] * total
    for subset in range(1, 1 << n):
        remaining = total - reached[subset]
        for i in range(n):
            if not (subset >> i) & 1 or cost[subset, i] == np.inf:
                continue
            nearest = -1
            for j in range(n):
                if not (subset >> j) & 1 and (nearest < 0 or between[i, j] < nearest):
                    nearest = between[i, j]
            if nearest >= 0 and cost[subset, i] + nearest * remaining > beaten:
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
    if cost[full, last] == np.inf:  # (cannot happen: the greedy order is never cut)
        return greedy
    order = np.empty(n, dtype=np.int64)
    subset = full
    for position in range(n - 1, -1, -1):
        order[position] = last
        previous = back[subset, last]
        subset ^= 1 << last
        last = previous
    return order


def check_failure_penalty(owner: str, failure_penalty: float | None) -> None:
    """Refuse a failure penalty that is not ``None`` (the policy's default) or a number >= 0,
    naming the policy ``owner``."""
    if failure_penalty is not None and not (isinstance(failure_penalty, int | float)
                                            and failure_penalty >= 0):
        raise ValueError(f"{owner} failure_penalty={failure_penalty!r}: must be a number >= 0")


def penalty_or_limit(failure_penalty: float | None, limit: int) -> float:
    """The failure penalty in force: the one given, or (``None``) the step limit."""
    return float(limit if failure_penalty is None else failure_penalty)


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


@njit(cache=True)
def _greedy_order(start_dist, between, weights):
    """Next, the candidate with the most weight per step of travel (ties: the nearer, then
    the lower index)."""
    n = weights.shape[0]
    order = np.empty(n, dtype=np.int64)
    left = np.ones(n, dtype=np.bool_)
    here = -1
    for position in range(n):
        best = -1
        best_ratio = 0.0
        best_dist = 0
        for j in range(n):
            if not left[j]:
                continue
            dist = start_dist[j] if here < 0 else between[here, j]
            ratio = weights[j] / max(dist, 1)
            if best < 0 or ratio > best_ratio or (ratio == best_ratio and dist < best_dist):
                best, best_ratio, best_dist = j, ratio, dist
        order[position] = best
        left[best] = False
        here = best
    return order


@njit(cache=True)
def tour_charge(weights, start_dist, cand_dist, steps_taken, limit, failure_penalty, order_out):
    """The compiled tour value: candidates ``k`` with ``weights[k] > 0`` (normalised here),
    ``start_dist[k]`` steps from the drone and ``cand_dist[k, j]`` steps apart, toured in the
    best order (exact up to ``EXACT_CANDIDATES``, greedy beyond) from ``steps_taken`` steps
    in. Writes the tour (candidate indices) into ``order_out`` and returns its length, the
    expected charge and the probability of arriving within ``limit``."""
    n_all = weights.shape[0]
    n = 0
    total = 0.0
    for k in range(n_all):
        if weights[k] > 0:
            n += 1
            total += weights[k]
    if n == 0:
        return 0, float(limit + failure_penalty), 0.0
    candidates = np.empty(n, dtype=np.int64)
    w = np.empty(n)
    start = np.empty(n, dtype=np.int64)
    between = np.empty((n, n), dtype=np.int64)
    j = 0
    for k in range(n_all):
        if weights[k] > 0:
            candidates[j] = k
            w[j] = weights[k] / total
            start[j] = start_dist[k]
            j += 1
    for a in range(n):
        for b in range(n):
            between[a, b] = cand_dist[candidates[a], candidates[b]]
    # the order from weights rounded to 12 decimals, so that weights equal but for rounding
    # (the same belief reached by two computations) tie exactly and give the same tour
    rounded = np.empty(n)
    np.round(w, 12, rounded)
    order = _exact_order(start, between, rounded) if n <= EXACT_CANDIDATES else \
        _greedy_order(start, between, rounded)
    arrival = steps_taken
    here = -1
    cost = 0.0
    success = 0.0
    for position in range(n):
        j = order[position]
        arrival += start[j] if here < 0 else between[here, j]
        here = j
        if arrival <= limit:
            cost += w[j] * arrival
            success += w[j]
        else:
            cost += w[j] * (limit + failure_penalty)
        order_out[position] = candidates[j]
    return n, cost, success


def tour_value(tables, drone: int, weights: np.ndarray, steps_taken: int, limit: int,
               failure_penalty: float) -> TourValue:
    """The value of touring the candidates from node index ``drone`` with target weights
    ``weights`` (one per candidate; candidates without weight are skipped), ``steps_taken``
    steps into an episode of ``limit`` steps."""
    weights = np.asarray(weights, dtype=np.float64)
    order = np.empty(len(weights), dtype=np.int64)
    n, cost, success = tour_charge(weights, tables.target_dist[:, drone],
                                   tables.candidate_dist, int(steps_taken), int(limit),
                                   float(failure_penalty), order)
    return TourValue(tuple(int(k) for k in order[:n]), float(cost), float(success))

