"""Beliefs cached at POMCP tree nodes, compiled: the filter update of ``cF`` (and the
truncation of ``aF``) on a pool of sparse factors, with each node's entropies and target
weights stored once, when the node is created.

Node ``h`` keeps target weights ``node_w[h]``, entropies ``node_h[h] = (gH, bH)`` and, per
responder ``r``, its states in ``pool_codes/pool_probs[node_start[h, r] + node_koff[h, r, k] :
... node_koff[h, r, k + 1]]`` for each target ``k``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.kernels import predict_observe


@njit(cache=True)
def entropy_of(p):
    total = 0.0
    for x in p:
        if x > 0.0:
            total -= x * np.log(x)
    return total


@njit(cache=True)
def _truncate(koff, codes, probs, w, n_states):
    """Keep the ``n_states`` most probable (target, state) pairs; returns the new factor and
    the kept mass per target."""
    n_targets = koff.shape[0] - 1
    n = codes.shape[0]
    kept = np.zeros(n_targets)
    if n <= n_states:
        for k in range(n_targets):
            if koff[k + 1] > koff[k]:
                kept[k] = 1.0
        return koff, codes, probs, kept
    joint = np.empty(n)
    owner = np.empty(n, dtype=np.int64)
    for k in range(n_targets):
        for e in range(koff[k], koff[k + 1]):
            joint[e] = w[k] * probs[e]
            owner[e] = k
    order = np.argsort(-joint, kind="mergesort")[:n_states]
    order = np.sort(order)
    new_koff = np.zeros(n_targets + 1, dtype=np.int64)
    for e in order:
        new_koff[owner[e] + 1] += 1
        kept[owner[e]] += probs[e]
    for k in range(n_targets):
        new_koff[k + 1] += new_koff[k]
    new_codes = np.empty(order.shape[0], dtype=np.int64)
    new_probs = np.empty(order.shape[0])
    for j in range(order.shape[0]):
        e = order[j]
        new_codes[j] = codes[e]
        new_probs[j] = probs[e] / kept[owner[e]]
    return new_koff, new_codes, new_probs, kept


@njit(cache=True)
def entropies(w, koffs, probs_list):
    """(gH, bH) of a factored belief: the target marginal's entropy, and the whole belief's
    (gH plus the responders' entropies given the target)."""
    g = entropy_of(w)
    conditional = 0.0
    for r in range(len(probs_list)):
        koff, probs = koffs[r], probs_list[r]
        for k in range(w.shape[0]):
            if w[k] > 0.0:
                conditional += w[k] * entropy_of(probs[koff[k]:koff[k + 1]])
    return g, g + conditional


@njit(cache=True)
def store_node(h, w, koffs, codes_list, probs_list, g_entropy, b_entropy, node_w, node_h,
               node_start, node_koff, pool_codes, pool_probs, pool_used):
    """Write one node's belief and its entropies into the pool."""
    node_w[h, :] = w
    node_h[h, 0] = g_entropy
    node_h[h, 1] = b_entropy
    for r in range(len(codes_list)):
        koff, codes, probs = koffs[r], codes_list[r], probs_list[r]
        start = pool_used[0]
        node_start[h, r] = start
        node_koff[h, r, :] = koff
        for e in range(codes.shape[0]):
            pool_codes[start + e] = codes[e]
            pool_probs[start + e] = probs[e]
        pool_used[0] = start + codes.shape[0]


@njit(cache=True)
def belief_step(w, koffs, codes_list, probs_list, drone, seen, target_seen, target_index,
                prob_t, next_node_t, next_mode_t, n_nodes, n_modes, ball_start, ball_nodes,
                p_detect, n_states, scratch, in_range):
    """One filter update (predict, observe, normalise, truncate when ``n_states`` > 0).
    Observations the (truncated) belief calls impossible fall back to prediction alone, so a
    simulation never empties the belief. Returns the new (w, koffs, codes, probs) and its
    entropies (gH, bH), taken before the truncation as the paper says."""
    n_targets = w.shape[0]
    n_responders = len(codes_list)
    for e in range(ball_start[drone], ball_start[drone + 1]):
        in_range[ball_nodes[e]] = True
    no_evidence = np.zeros(n_nodes, dtype=np.bool_)
    active = w > 0.0
    total = 0.0
    new_koffs, new_codes, new_probs = [koffs[0]], [codes_list[0]], [probs_list[0]]
    new_w = w.copy()
    for attempt in range(2):
        new_w = w.copy()
        new_koffs.clear()
        new_codes.clear()
        new_probs.clear()
        for r in range(n_responders):
            obs_r = seen[r] if attempt == 0 else -1
            off, c, p, z = predict_observe(
                koffs[r], codes_list[r], probs_list[r], active, prob_t[r], next_node_t[r],
                next_mode_t[r], n_nodes, n_modes[r], obs_r, p_detect if attempt == 0 else 1.0,
                in_range if attempt == 0 else no_evidence, scratch[r])
            new_koffs.append(off)
            new_codes.append(c)
            new_probs.append(p)
            for k in range(n_targets):
                new_w[k] *= z[k]
        if attempt == 0:
            for k in range(n_targets):
                t = target_index[k]
                if target_seen >= 0:
                    new_w[k] *= p_detect if t == target_seen else 0.0
                elif in_range[t]:
                    new_w[k] *= 1.0 - p_detect
        total = new_w.sum()
        if total > 0.0:
            break
    for e in range(ball_start[drone], ball_start[drone + 1]):
        in_range[ball_nodes[e]] = False
    if total > 0.0:
        new_w /= total
    else:
        new_w = w.copy()
    g_entropy, b_entropy = entropies(new_w, new_koffs, new_probs)
    if n_states > 0:
        kept_all = np.ones(n_targets)
        for r in range(n_responders):
            off, c, p, kept = _truncate(new_koffs[r], new_codes[r], new_probs[r], new_w,
                                        n_states)
            new_koffs[r], new_codes[r], new_probs[r] = off, c, p
            kept_all *= kept
        new_w = new_w * kept_all
        s = new_w.sum()
        if s > 0.0:
            new_w /= s
    return new_w, new_koffs, new_codes, new_probs, g_entropy, b_entropy


@njit(cache=True)
def load_node(h, node_w, node_start, node_koff, pool_codes, pool_probs, n_responders):
    """A node's belief as (w, koffs, codes, probs) lists (copies)."""
    koffs, codes_list, probs_list = [], [], []
    for r in range(n_responders):
        start = node_start[h, r]
        koff = node_koff[h, r, :]
        n = koff[koff.shape[0] - 1]
        koffs.append(koff.copy())
        codes_list.append(pool_codes[start:start + n].copy())
        probs_list.append(pool_probs[start:start + n].copy())
    return node_w[h, :].copy(), koffs, codes_list, probs_list


@njit(cache=True)
def expand_belief(parent, child, drone, seen, target_seen, target_index, prob_t, next_node_t,
                  next_mode_t, n_nodes, n_modes, ball_start, ball_nodes, p_detect, n_states,
                  want_bh, scratch, in_range, touched, node_w, node_h, node_start, node_koff,
                  pool_codes, pool_probs, pool_used):
    """A new tree node's belief: its parent's, updated once with the step's observation, and
    appended to the pool with its entropies."""
    gh, bh = update_into(
        node_w[parent], node_koff[parent], node_start[parent], pool_codes, pool_probs, drone,
        seen, target_seen, target_index, prob_t, next_node_t, next_mode_t, n_nodes, n_modes,
        ball_start, ball_nodes, p_detect, n_states, want_bh, scratch, in_range, touched,
        node_w[child], node_koff[child], node_start[child], pool_codes, pool_probs, pool_used)
    node_h[child, 0] = gh
    node_h[child, 1] = bh


@njit(cache=True)
def _segment_out(scratch, touched, count, lo_code, hi_code, out_codes, out_probs, at):
    """Write one target segment's accumulated masses (in ``scratch`` at the ``count`` codes
    of ``touched``, between ``lo_code`` and ``hi_code``) to ``out_*[at:]`` in ascending code
    order, normalised, zeroing ``scratch``; returns (entries written, the segment's mass).
    A short code range is scanned, a long one sorted: the order, and so every sum, is the
    same either way."""
    span = hi_code - lo_code + 1
    if span <= 8 * count:
        n = 0
        for c in range(lo_code, hi_code + 1):
            if scratch[c] != 0.0:
                touched[n] = c
                n += 1
    else:
        touched[:count].sort()
    total = 0.0
    for e in range(count):
        total += scratch[touched[e]]
    n = 0
    for e in range(count):
        c = touched[e]
        if total > 0.0:
            out_codes[at + n] = c
            out_probs[at + n] = scratch[c] / total
            n += 1
        scratch[c] = 0.0
    return n, total


@njit(cache=True)
def update_into(w, koff, start, codes, probs, drone, seen, target_seen, target_index, prob_t,
                next_node_t, next_mode_t, n_nodes, n_modes, ball_start, ball_nodes, p_detect,
                n_states, want_bh, scratch, in_range, touched, out_w, out_koff, out_start,
                out_codes, out_probs, out_used):
    """One filter update, allocation-free: the belief ``w`` with, for responder ``r``, target
    ``k``'s states at ``codes/probs[start[r] + koff[r, k] : start[r] + koff[r, k + 1]]``, is
    predicted, weighted by the observation, normalised and (``n_states`` > 0) truncated; the
    result is appended to ``out_codes/out_probs`` at ``out_used[0]``, its layout written to
    ``out_w``, ``out_koff`` and ``out_start``. As :func:`belief_step`, an observation the
    belief calls impossible falls back to prediction alone, and the entropies (gH, and bH when
    ``want_bh``, else 0) are taken before truncation. ``touched`` holds one output
    responder's worth of codes."""
    n_targets = w.shape[0]
    n_responders = koff.shape[0]
    for e in range(ball_start[drone], ball_start[drone + 1]):
        in_range[ball_nodes[e]] = True
    base = out_used[0]
    total = 0.0
    for attempt in range(2):
        evidence = attempt == 0
        at = base
        for k in range(n_targets):
            out_w[k] = w[k]
        for r in range(n_responders):
            out_start[r] = at
            n_slots = prob_t[r].shape[3]
            for k in range(n_targets):
                out_koff[r, k] = at - out_start[r]
                if not w[k] > 0.0:
                    out_w[k] *= 0.0
                    continue
                count = 0
                lo_code, hi_code = 1 << 62, -1
                for e in range(start[r] + koff[r, k], start[r] + koff[r, k + 1]):
                    c = codes[e]
                    p = probs[e]
                    i = c % n_nodes
                    bm = c // n_nodes
                    m = bm % n_modes[r]
                    b = bm // n_modes[r]
                    for s in range(n_slots):
                        q = prob_t[r, b, m, i, s]
                        if q == 0.0:
                            continue
                        j = next_node_t[r, b, m, i, s]
                        if evidence and seen[r] >= 0:
                            if j != seen[r]:
                                continue
                            like = p_detect
                        elif evidence and in_range[j]:
                            like = 1.0 - p_detect
                        else:
                            like = 1.0
                        mass = p * q * like
                        if mass == 0.0:
                            continue
                        nc = (b * n_modes[r] + next_mode_t[r, b, m, i, s]) * n_nodes + j
                        if scratch[r, nc] == 0.0:
                            touched[count] = nc
                            count += 1
                            lo_code = min(lo_code, nc)
                            hi_code = max(hi_code, nc)
                        scratch[r, nc] += mass
                n, z = _segment_out(scratch[r], touched, count, lo_code, hi_code, out_codes,
                                    out_probs, at)
                at += n
                out_w[k] *= z
            out_koff[r, n_targets] = at - out_start[r]
        if evidence:
            for k in range(n_targets):
                t = target_index[k]
                if target_seen >= 0:
                    out_w[k] *= p_detect if t == target_seen else 0.0
                elif in_range[t]:
                    out_w[k] *= 1.0 - p_detect
        total = out_w.sum()
        if total > 0.0:
            break
    for e in range(ball_start[drone], ball_start[drone + 1]):
        in_range[ball_nodes[e]] = False
    if total > 0.0:
        out_w /= total
    else:
        out_w[:] = w
    g_entropy = entropy_of(out_w)
    b_entropy = 0.0
    if want_bh:
        conditional = 0.0
        for r in range(n_responders):
            for k in range(n_targets):
                if out_w[k] > 0.0:
                    seg = 0.0
                    for e in range(out_start[r] + out_koff[r, k],
                                   out_start[r] + out_koff[r, k + 1]):
                        x = out_probs[e]
                        if x > 0.0:
                            seg -= x * np.log(x)
                    conditional += out_w[k] * seg
        b_entropy = g_entropy + conditional
    out_used[0] = at
    if n_states > 0:
        _truncate_in_place(out_w, out_koff, out_start, out_codes, out_probs, out_used,
                           n_states)
    return g_entropy, b_entropy


@njit(cache=True)
def _truncate_in_place(w, koff, start, codes, probs, used, n_states):
    """aF's truncation of a belief just written at the pool's end: each responder keeps its
    ``n_states`` most probable (target, state) pairs (by weight times probability, ties to the
    earlier), compacted in place; the weights are reweighted by the kept mass."""
    n_targets = w.shape[0]
    kept_all = np.ones(n_targets)
    write = start[0]
    for r in range(koff.shape[0]):
        lo = start[r]
        n = koff[r, n_targets]
        kept = np.zeros(n_targets)
        if n <= n_states:
            for k in range(n_targets):
                if koff[r, k + 1] > koff[r, k]:
                    kept[k] = 1.0
            for e in range(n):  # compact after an earlier responder's truncation
                codes[write + e] = codes[lo + e]
                probs[write + e] = probs[lo + e]
            start[r] = write
            write += n
        else:
            joint = np.empty(n)
            owner = np.empty(n, dtype=np.int64)
            for k in range(n_targets):
                for e in range(koff[r, k], koff[r, k + 1]):
                    joint[e] = w[k] * probs[lo + e]
                    owner[e] = k
            order = np.sort(np.argsort(-joint, kind="mergesort")[:n_states])
            counts = np.zeros(n_targets + 1, dtype=np.int64)
            for e in order:
                counts[owner[e] + 1] += 1
                kept[owner[e]] += probs[lo + e]
            for k in range(n_targets):
                counts[k + 1] += counts[k]
            for j in range(order.shape[0]):
                e = order[j]
                codes[write + j] = codes[lo + e]
                probs[write + j] = probs[lo + e] / kept[owner[e]]
            koff[r, :] = counts
            start[r] = write
            write += order.shape[0]
        for k in range(n_targets):
            kept_all[k] *= kept[k]
    used[0] = write
    for k in range(n_targets):
        w[k] = w[k] * kept_all[k]
    s = w.sum()
    if s > 0.0:
        w /= s
