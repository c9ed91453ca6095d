"""Compiled inner loops of the filters. Small on purpose: plain arrays in, plain arrays out;
the Python classes in :mod:`planners.beliefs.exact_filter` and
:mod:`planners.beliefs.particles` wrap them.

A responder state is coded ``c = (b * M + m) * N + i``: believed target ``b``, mode ``m``,
node ``i`` (``M`` modes, ``N`` nodes). The responders' steps are the compiled model's step
table (:class:`planners.model.Steps`), read by state code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.model.predict import predict_segment, responder_likelihood


@njit(cache=True, inline="always")
def decode_state(c, n_nodes, n_modes):
    """A responder state code's believed target, mode and node."""
    bm = c // n_nodes
    return bm // n_modes, bm % n_modes, c - bm * n_nodes


@njit(cache=True, inline="always")
def target_likelihood(node, drone, seen_target, confirm):
    """P(what the drone at ``drone`` saw of the target, ``seen_target`` (-1: nothing) | the
    target at ``node``, which the drone confirms with chance ``confirm`` (0: out of view)).
    Standing on the target ends the episode,
    seen or not: seen at the drone's own node it has likelihood 1, and a step that goes on
    rules the drone's node out. (``FilterModel.target_likelihood`` is this, for every
    candidate at once.)"""
    if seen_target >= 0:
        if node != seen_target:
            return 0.0
        return 1.0 if seen_target == drone else confirm
    if node == drone:
        return 0.0
    return 1.0 - confirm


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


@njit(cache=True)
def predict_observe(offsets, codes, probs, active, steps, r, seen_node, detect, scratch):
    """Responder ``r``'s factor, for every target segment: predict one step with the step
    table ``steps``, then weight by the drone's observation of that responder.

    ``offsets[k]:offsets[k+1]`` delimit target ``k``'s states; ``seen_node`` is where the
    responder was seen (-1: unseen); ``detect[j]`` is the chance that the drone sees node ``j``.
    ``scratch`` is a zeroed buffer of one responder's codes, returned zeroed. Returns the new
    segments (normalised) and each segment's observation likelihood ``z[k]`` (0: impossible).
    """
    n_targets = offsets.shape[0] - 1
    n_slots = steps.prob.shape[2]
    touched = np.empty(codes.shape[0] * n_slots, dtype=np.int64)
    new_offsets = np.zeros(n_targets + 1, dtype=np.int64)
    out_codes = np.empty(codes.shape[0] * n_slots, dtype=np.int64)
    out_probs = np.empty(codes.shape[0] * n_slots, dtype=np.float64)
    z = np.zeros(n_targets, dtype=np.float64)
    no_view = np.empty(0, dtype=np.int64)
    no_mass = np.empty(0)
    n_out = 0
    for k in range(n_targets):
        new_offsets[k] = n_out
        if not active[k]:
            continue
        count = predict_segment(steps, r, codes, probs, offsets[k], offsets[k + 1], True,
                                seen_node, detect, False, no_view, no_mass,
                                scratch, touched, 0)
        sort_in_place(touched, 0, count)
        total = 0.0
        for e in range(count):
            total += scratch[touched[e]]
        z[k] = total
        for e in range(count):
            nc = touched[e]
            if total > 0.0:
                out_codes[n_out] = nc
                out_probs[n_out] = scratch[nc] / total
                n_out += 1
            scratch[nc] = 0.0
    new_offsets[n_targets] = n_out
    return new_offsets, out_codes[:n_out].copy(), out_probs[:n_out].copy(), z


@njit(cache=True)
def sample_particles(codes, uniforms, steps, seen, detect):
    """Move every particle one step by the step table ``steps`` and weight it by the
    drone's responder observations.

    ``codes[p, r]`` is particle ``p``'s responder ``r``; ``uniforms[p, r]`` drive the draws;
    ``seen[r]`` is where responder ``r`` was seen (-1: unseen), ``detect[j]`` the chance
    that the drone sees node ``j``. Returns the new codes and the
    weights.
    """
    n_particles, n_responders = codes.shape
    prob, cum, step_code, step_node = steps.prob, steps.cum, steps.code, steps.node
    n_slots = prob.shape[2]
    new_codes = np.empty_like(codes)
    weights = np.ones(n_particles, dtype=np.float64)
    for p in range(n_particles):
        for r in range(n_responders):
            c = codes[p, r]
            u = uniforms[p, r]
            s = 0  # the first slot whose running sum passes u (the last possible one if none)
            while s < n_slots - 1 and (cum[r, c, s] <= u or prob[r, c, s] == 0.0):
                s += 1
            while prob[r, c, s] == 0.0:
                s -= 1
            j = step_node[r, c, s]
            new_codes[p, r] = step_code[r, c, s]
            weights[p] *= responder_likelihood(j, seen[r], detect[j])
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
        cum = np.empty(hi - lo)  # the running sum, in order (as np.cumsum sums)
        running = 0.0
        for e in range(lo, hi):
            running += probs[e]
            cum[e - lo] = running
        last = running
        for e in range(counts[k], counts[k + 1]):
            u = uniforms[e] * last
            left, right = 0, hi - lo  # the first running sum above u (a binary search)
            while left < right:
                mid = (left + right) >> 1
                if cum[mid] <= u:
                    left = mid + 1
                else:
                    right = mid
            out[order[e]] = codes[lo + min(left, hi - lo - 1)]
