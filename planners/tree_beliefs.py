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
                  scratch, in_range, node_w, node_h, node_start, node_koff, pool_codes,
                  pool_probs, pool_used):
    """A new tree node's belief: its parent's, updated once with the step's observation."""
    w, koffs, cl, pl = load_node(parent, node_w, node_start, node_koff, pool_codes, pool_probs,
                                 node_start.shape[1])
    w, koffs, cl, pl, gh, bh = belief_step(
        w, koffs, cl, pl, drone, seen, target_seen, target_index, prob_t, next_node_t,
        next_mode_t, n_nodes, n_modes, ball_start, ball_nodes, p_detect, n_states, scratch,
        in_range)
    store_node(child, w, koffs, cl, pl, gh, bh, node_w, node_h, node_start, node_koff,
               pool_codes, pool_probs, pool_used)
