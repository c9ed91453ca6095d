"""The tour's order: the pruned Held-Karp programme against every order and against the
programme without pruning, on arbitrary distances and weights (ties included)."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.exact.values.tour_value import _exact_order


def expected_arrival(order, start, between, weights) -> float:
    arrival, here, total = 0, -1, 0.0
    for j in order:
        arrival += start[j] if here < 0 else between[here, j]
        here = j
        total += weights[j] * arrival
    return total


@st.composite
def tours(draw):
    n = draw(st.integers(1, 7))
    start = np.array(draw(st.lists(st.integers(0, 12), min_size=n, max_size=n)), dtype=np.int64)
    between = np.zeros((n, n), dtype=np.int64)
    for a, b in itertools.combinations(range(n), 2):
        between[a, b] = between[b, a] = draw(st.integers(0, 12))
    # weights from a few values, so that orders tie
    weights = np.array(draw(st.lists(st.sampled_from([0.05, 0.1, 0.125, 0.2, 0.3]),
                                     min_size=n, max_size=n)))
    return start, between, np.round(weights / weights.sum(), 12)


@settings(max_examples=300, deadline=None)
@given(tours())
def test_the_pruned_programme_finds_the_best_order_and_the_full_programme_s(case):
    start, between, weights = case
    order = list(_exact_order(start, between, weights))
    assert sorted(order) == list(range(len(weights)))
    best = min(expected_arrival(p, start, between, weights)
               for p in itertools.permutations(range(len(weights))))
    assert expected_arrival(order, start, between, weights) <= best + 1e-12
    assert order == list(_exact_order(start, between, weights, False))
