"""The tree beliefs' own bookkeeping against plain Python: the sort of a target's new codes and
aF's truncation (each responder's ``n_states`` best states by weight times probability, ties
to the earlier), on random cases with many ties."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.pomcp.tree_beliefs import _heap_sort, _truncate_in_place


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-5, 5) | st.integers(-10**12, 10**12), max_size=80),
       st.integers(0, 5))
def test_the_heap_sort_sorts_the_prefix_and_leaves_the_rest(values, tail):
    a = np.array(values + [7] * tail, dtype=np.int64)
    n = len(values)
    _heap_sort(a, n)
    assert a[:n].tolist() == sorted(values) and a[n:].tolist() == [7] * tail


def truncated(w, koff, start, codes, probs, n_states):
    """aF's truncation, written plainly: per responder, the ``n_states`` entries of largest
    weight times probability (ties to the earlier entry), in their order, each target's
    probabilities renormalised; the weights times the kept mass of every responder."""
    n_targets = len(w)
    kept_all = np.ones(n_targets)
    out_koff, out_codes, out_probs = [], [], []
    for r in range(koff.shape[0]):
        lo, n = start[r], koff[r, n_targets]
        target_of = [k for k in range(n_targets) for _ in range(koff[r, k], koff[r, k + 1])]
        if n <= n_states:
            chosen = list(range(n))
        else:
            ranked = sorted(range(n), key=lambda e: (-(w[target_of[e]] * probs[lo + e]), e))
            chosen = sorted(ranked[:n_states])
        kept = np.zeros(n_targets)
        for e in chosen:
            kept[target_of[e]] += probs[lo + e]
        if n <= n_states:  # nothing dropped: kept whole, as they are
            kept = np.array([1.0 if koff[r, k + 1] > koff[r, k] else 0.0
                             for k in range(n_targets)])
        row_koff = [0] * (n_targets + 1)
        for e in chosen:
            row_koff[target_of[e] + 1] += 1
            out_codes.append(codes[lo + e])
            out_probs.append(probs[lo + e] / (kept[target_of[e]] if n > n_states else 1.0))
        out_koff.append(np.cumsum(row_koff).tolist())
        kept_all *= kept
    new_w = np.asarray(w) * kept_all
    if new_w.sum() > 0:
        new_w = new_w / new_w.sum()
    return new_w, out_koff, out_codes, out_probs


@st.composite
def pools(draw):
    n_targets = draw(st.integers(1, 4))
    n_responders = draw(st.integers(1, 2))
    w = np.array(draw(st.lists(st.sampled_from([0.1, 0.2, 0.25, 0.5]), min_size=n_targets,
                               max_size=n_targets)))
    w = w / w.sum()
    koff = np.zeros((n_responders, n_targets + 1), dtype=np.int64)
    codes, probs, start = [], [], []
    for r in range(n_responders):
        start.append(len(codes))
        for k in range(n_targets):
            m = draw(st.integers(0, 6))
            raw = draw(st.lists(st.sampled_from([1.0, 2.0, 3.0]), min_size=m, max_size=m))
            probs += [p / sum(raw) for p in raw]
            codes += sorted(draw(st.lists(st.integers(0, 500), min_size=m, max_size=m,
                                          unique=True)))
            koff[r, k + 1] = koff[r, k] + m
    return (w, koff, np.array(start, dtype=np.int64), np.array(codes, dtype=np.int64),
            np.array(probs, dtype=np.float64), draw(st.integers(1, 8)))


@settings(max_examples=300, deadline=None)
@given(pools())
def test_the_truncation_keeps_each_responder_s_best_states_ties_to_the_earlier(pool):
    w, koff, start, codes, probs, n_states = pool
    want_w, want_koff, want_codes, want_probs = truncated(w, koff, start, codes, probs,
                                                          n_states)
    got_w, got_koff, got_start = w.copy(), koff.copy(), start.copy()
    got_codes, got_probs = codes.copy(), probs.copy()
    used = np.array([len(codes)], dtype=np.int64)
    _truncate_in_place(got_w, got_koff, got_start, got_codes, got_probs, used, n_states,
                       np.empty(1, dtype=np.int64), np.empty(1))
    np.testing.assert_allclose(got_w, want_w, rtol=1e-12, atol=1e-15)
    assert got_koff.tolist() == want_koff
    assert used[0] == len(want_codes)
    laid = np.concatenate([got_codes[got_start[r]:got_start[r] + got_koff[r, -1]]
                           for r in range(len(start))])
    assert laid.tolist() == want_codes
    laid_p = np.concatenate([got_probs[got_start[r]:got_start[r] + got_koff[r, -1]]
                             for r in range(len(start))])
    np.testing.assert_allclose(laid_p, want_probs, rtol=1e-12)
