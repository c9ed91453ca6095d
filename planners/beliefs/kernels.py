"""Compiled inner loops of the filters. Small on purpose: plain arrays in, plain arrays out;
the Python classes in :mod:`planners.beliefs.exact_filter` and
:mod:`planners.beliefs.particles` wrap them.

A responder state is coded ``c = (b * M + m) * N + i``: believed target ``b``, mode ``m``,
node ``i`` (``M`` modes, ``N`` nodes). Transition tables are a responder model's compiled
arrays, indexed ``[b, m, i, slot]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def decode_state(c, n_nodes, n_modes):
    """A responder state code's believed target, mode and node."""
    bm = c // n_nodes
    return bm // n_modes, bm % n_modes, c - bm * n_nodes


@njit(cache=True, inline="always")
def target_likelihood(node, drone, seen_target, in_range, p_detect):
    """P(what the drone at ``drone`` saw of the target, ``seen_target`` (-1: nothing) | the
    target at ``node``, in sensor range or not). Standing on the target ends the episode,
    seen or not: seen at the drone's own node it has likelihood 1, and a step that goes on
    rules the drone's node out. (``FilterModel.target_likelihood`` is this, for every
    candidate at once.)"""
    if seen_target >= 0:
        if node != seen_target:
            return 0.0
        return 1.0 if seen_target == drone else p_detect
    if node == drone:
        return 0.0
    return 1.0 - p_detect if in_range else 1.0


@njit(cache=True, inline="always")
def responder_likelihood(node, seen, in_range, p_detect):
    """P(what the drone saw of a responder, ``seen`` (the node where it saw it, -1:
    nothing) | the responder at ``node``, in sensor range or not)."""
    if seen >= 0:
        return p_detect if node == seen else 0.0
    return 1.0 - p_detect if in_range else 1.0


@njit(cache=True)
def sort_in_place(keys, lo, hi):
    """Sort ``keys[lo:hi]`` where it is (by insertion for the short runs of one segment)."""
    if hi - lo > 32:
        keys[lo:hi].sort()
        return
    for i in range(lo + 1, hi):
        key = keys[i]
        j = i - 1
        while j >= lo and keys[j] > key:
            keys[j + 1] = keys[j]
            j -= 1
        keys[j + 1] = key


@njit(cache=True, inline="always")
def sample_slot(cum, prob, u):
    """The successor slot chosen by uniform ``u`` from one state's cumulative row (slots with
    probability 0, padding included, are never chosen)."""
    n_slots = cum.shape[0]
    s = 0
    while s < n_slots - 1 and (cum[s] <= u or prob[s] == 0.0):
        s += 1
    while prob[s] == 0.0:
        s -= 1
    return s


@njit(cache=True)
def predict_observe(offsets, codes, probs, active, prob_t, next_node_t, next_mode_t,
                    n_nodes, n_modes, seen_node, p_detect, in_range, scratch):
    """One responder's factor, for every target segment: predict one step with the model,
    then weight by the drone's observation of that responder.

    ``offsets[k]:offsets[k+1]`` delimit target ``k``'s states; ``seen_node`` is where the
    responder was seen (-1: unseen); ``in_range[j]`` says whether node ``j`` is in sensor range.
    ``scratch`` is a zeroed buffer of size B*M*N, returned zeroed. Returns the new segments
    (normalised) and each segment's observation likelihood ``z[k]`` (0: impossible).
    """
    n_targets = offsets.shape[0] - 1
    n_slots = prob_t.shape[3]
    touched = np.empty(codes.shape[0] * n_slots, dtype=np.int64)
    new_offsets = np.zeros(n_targets + 1, dtype=np.int64)
    out_codes = np.empty(codes.shape[0] * n_slots, dtype=np.int64)
    out_probs = np.empty(codes.shape[0] * n_slots, dtype=np.float64)
    z = np.zeros(n_targets, dtype=np.float64)
    n_out = 0
    for k in range(n_targets):
        new_offsets[k] = n_out
        if not active[k]:
            continue
        count = 0
        for e in range(offsets[k], offsets[k + 1]):
            p = probs[e]
            b, m, i = decode_state(codes[e], n_nodes, n_modes)
            for s in range(n_slots):
                q = prob_t[b, m, i, s]
                if q == 0.0:
                    continue
                j = next_node_t[b, m, i, s]
                mass = p * q * responder_likelihood(j, seen_node, in_range[j], p_detect)
                if mass == 0.0:
                    continue
                nc = (b * n_modes + next_mode_t[b, m, i, s]) * n_nodes + j
                if scratch[nc] == 0.0:
                    touched[count] = nc
                    count += 1
                scratch[nc] += mass
        sort_in_place(touched, 0, count)
        keys = touched
        total = 0.0
        for e in range(count):
            total += scratch[keys[e]]
        z[k] = total
        for e in range(count):
            nc = keys[e]
            if total > 0.0:
                out_codes[n_out] = nc
                out_probs[n_out] = scratch[nc] / total
                n_out += 1
            scratch[nc] = 0.0
    new_offsets[n_targets] = n_out
    return new_offsets, out_codes[:n_out].copy(), out_probs[:n_out].copy(), z


@njit(cache=True)
def sample_particles(codes, uniforms, cum_tables, prob_tables, next_node_tables,
                     next_mode_tables, n_nodes, n_modes, seen, p_detect, in_range):
    """Move every particle one step and weight it by the drone's responder observations.

    ``codes[p, r]`` is particle ``p``'s responder ``r``; tables are stacked per responder
    (``[r, b, m, i, slot]``); ``uniforms[p, r]`` drive the draws; ``seen[r]`` is where
    responder ``r`` was seen (-1: unseen). Returns the new codes and the weights.
    """
    n_particles, n_responders = codes.shape
    new_codes = np.empty_like(codes)
    weights = np.ones(n_particles, dtype=np.float64)
    for p in range(n_particles):
        for r in range(n_responders):
            c = codes[p, r]
            i = c % n_nodes
            bm = c // n_nodes
            m = bm % n_modes[r]
            b = bm // n_modes[r]
            s = sample_slot(cum_tables[r, b, m, i], prob_tables[r, b, m, i], uniforms[p, r])
            j = next_node_tables[r, b, m, i, s]
            new_codes[p, r] = (b * n_modes[r] + next_mode_tables[r, b, m, i, s]) * n_nodes + j
            weights[p] *= responder_likelihood(j, seen[r], in_range[j], p_detect)
    return new_codes, weights


@njit(cache=True)
def sample_segments(targets, offsets, codes, probs, uniforms, out):
    """Draw one state per row from target ``targets[row]``'s segment of a factor, by inverse
    CDF: rows are served by target in ascending order, and within a target in row order, each
    taking the next of ``uniforms``; ``out[row]`` receives the code."""
    n = targets.shape[0]
    n_targets = offsets.shape[0] - 1
    counts = np.zeros(n_targets + 1, dtype=np.int64)
    for row in range(n):
        counts[targets[row] + 1] += 1
    for k in range(n_targets):
        counts[k + 1] += counts[k]
    order = np.empty(n, dtype=np.int64)
    fill = counts[:n_targets].copy()
    for row in range(n):
        order[fill[targets[row]]] = row
        fill[targets[row]] += 1
    for k in range(n_targets):
        if counts[k + 1] == counts[k]:
            continue
        lo, hi = offsets[k], offsets[k + 1]
        cum = np.cumsum(probs[lo:hi])
        last = cum[cum.shape[0] - 1]
        for e in range(counts[k], counts[k + 1]):
            pick = np.searchsorted(cum, uniforms[e] * last, side="right")
            out[order[e]] = codes[lo + min(pick, hi - lo - 1)]
