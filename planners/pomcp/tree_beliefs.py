"""Beliefs cached at POMCP tree nodes, compiled: the filter update of ``cF`` (and the
truncation of ``aF``) on a pool of sparse factors, with each node's entropies and target
weights stored once, when the node is created.

Node ``h`` keeps target weights ``node_w[h]``, entropies ``node_h[h] = (gH, bH)`` and, per
responder ``r``, its states in ``pool_codes/pool_probs[node_start[h, r] + node_koff[h, r, k] :
... node_koff[h, r, k + 1]]`` for each target ``k``; its one-step prediction, once a child
needs it, likewise at ``pred_w``, ``pred_start`` and ``pred_koff`` (a
:class:`~planners.pomcp.tree_arrays.NodeBeliefs`). The world, the responders' steps and the
sensor come from the compiled model (:class:`planners.model.Model`), the buffers an update
reuses from a :class:`~planners.pomcp.tree_arrays.Workspace`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.beliefs.kernels import target_likelihood
from planners.model.predict import predict_segment


@njit(cache=True)
def entropy_of(p):
    total = 0.0
    for x in p:
        if x > 0.0:
            total -= x * np.log(x)
    return total


@njit(cache=True, inline="always")
def _div(c, n, inv_n):
    """``c // n`` for non-negative integers below 2**52, by a multiplication and a
    correction (an integer division costs tens of cycles)."""
    q = int(c * inv_n)
    if q * n > c:
        q -= 1
    elif (q + 1) * n <= c:
        q += 1
    return q


@njit(cache=True)
def expand_belief(parent, child, drone, seen, target_seen, model, n_states, drop_below,
                  want_bh, work, beliefs):
    """A new tree node's belief: its parent's, predicted one step, weighted by the step's
    observation, normalised (and truncated), appended to the pool with its entropies. The
    parent's prediction is the same for every action and observation, so it is computed
    once, at the parent's first such child, and kept in the pool (``node_full`` bit 2); it
    drops the states under ``drop_below`` of their target's mass (0: none). aF's truncation
    keeps its most probable states, which rounding may reorder where two tie: there the
    update is the filter's own, in one pass, so the tree keeps what the drone would."""
    b = beliefs
    if n_states > 0:
        gh, bh = update_into(
            b.node_w[parent], b.node_koff[parent], b.node_start[parent], b.pool_codes,
            b.pool_probs, drone, seen, target_seen, model, n_states, 0.0, want_bh, work,
            b.node_w[child], b.node_koff[child], b.node_start[child], b.pool_codes,
            b.pool_probs, b.pool_used)
        b.node_h[child, 0] = gh
        b.node_h[child, 1] = bh
        return
    if not b.node_full[parent] & 2:  # (n_states is 0 here: the prediction is not truncated)
        update_into(b.node_w[parent], b.node_koff[parent], b.node_start[parent], b.pool_codes,
                    b.pool_probs, np.int64(-1), seen, target_seen, model, n_states,
                    drop_below, want_bh, work, b.pred_w[parent], b.pred_koff[parent],
                    b.pred_start[parent], b.pool_codes, b.pool_probs, b.pool_used)
        b.node_full[parent] |= 2
    gh, bh = observe_into(
        b.pred_w[parent], b.pred_koff[parent], b.pred_start[parent], b.pool_codes,
        b.pool_probs, drone, seen, target_seen, model, n_states, want_bh, work,
        b.node_w[child], b.node_koff[child], b.node_start[child], b.pool_codes, b.pool_probs,
        b.pool_used)
    b.node_h[child, 0] = gh
    b.node_h[child, 1] = bh


@njit(cache=True, inline="always")
def _reweigh(w, koff, start, codes, probs, seen, n_nodes, detect, out_w, out_koff, out_start,
             out_codes, out_probs, at):
    """A predicted belief weighted by whether each responder was seen, normalised per target
    (what ``_propagate`` does with evidence, on states already moved). Returns the next free
    position."""
    n_targets = w.shape[0]
    inv_nodes = 1.0 / n_nodes
    for k in range(n_targets):
        out_w[k] = w[k]
    for r in range(koff.shape[0]):
        out_start[r] = at
        seen_r = seen[r]
        for k in range(n_targets):
            out_koff[r, k] = at - out_start[r]
            if not w[k] > 0.0:
                out_w[k] *= 0.0
                continue
            first = at
            z = 0.0
            for e in range(start[r] + koff[r, k], start[r] + koff[r, k + 1]):
                c = codes[e]
                j = c - _div(c, n_nodes, inv_nodes) * n_nodes
                if seen_r >= 0:
                    if j != seen_r:
                        continue
                    mass = probs[e] * (detect[j] if detect[j] > 0.0 else 1.0)  # (as told)
                else:
                    mass = probs[e] * (1.0 - detect[j])
                if mass == 0.0:
                    continue
                out_codes[at] = c
                out_probs[at] = mass
                z += mass
                at += 1
            for e in range(first, at):
                out_probs[e] /= z
            out_w[k] *= z
        out_koff[r, n_targets] = at - out_start[r]
    return at


@njit(cache=True, inline="always")
def _observe_target(out_w, drone, target_seen, target_index, confirm):
    """The target weights times the likelihood of what the drone saw of the target."""
    for k in range(out_w.shape[0]):
        t = target_index[k]
        out_w[k] *= target_likelihood(t, drone, target_seen, confirm[t])


@njit(cache=True)
def observe_into(w, koff, start, codes, probs, drone, seen, target_seen, model, n_states,
                 want_bh, work, out_w, out_koff, out_start, out_codes, out_probs, out_used):
    """``update_into`` from a belief already predicted: weighted by the observation,
    normalised, appended, with its entropies (and aF's truncation)."""
    reach = model.reach
    detect, confirm = work.detect, work.confirm
    for e in range(reach.start[drone], reach.start[drone + 1]):
        detect[reach.nodes[e]] = reach.detect[e]
        confirm[reach.nodes[e]] = reach.confirm[e]
    base = out_used[0]
    at = _reweigh(w, koff, start, codes, probs, seen, model.world.n_nodes, detect, out_w,
                  out_koff, out_start, out_codes, out_probs, base)
    _observe_target(out_w, drone, target_seen, model.world.target_index, confirm)
    total = out_w.sum()
    for e in range(reach.start[drone], reach.start[drone + 1]):
        detect[reach.nodes[e]] = 0.0
        confirm[reach.nodes[e]] = 0.0
    if not total > 0.0:  # impossible: the prediction alone
        at = base
        for r in range(koff.shape[0]):
            out_start[r] = at
            n = koff[r, koff.shape[1] - 1]
            for e in range(n):
                out_codes[at + e] = codes[start[r] + e]
                out_probs[at + e] = probs[start[r] + e]
            for k in range(koff.shape[1]):
                out_koff[r, k] = koff[r, k]
            at += n
        for k in range(w.shape[0]):
            out_w[k] = w[k]
        total = out_w.sum()
    out_used[0] = at
    return _conclude(w, total, want_bh, n_states, work, out_w, out_koff, out_start,
                     out_codes, out_probs, out_used)


@njit(cache=True)
def update_into(w, koff, start, codes, probs, drone, seen, target_seen, model, n_states,
                drop_below, want_bh, work, out_w, out_koff, out_start, out_codes, out_probs,
                out_used):
    """One filter update, allocation-free: the belief ``w`` with, for responder ``r``, target
    ``k``'s states at ``codes/probs[start[r] + koff[r, k] : start[r] + koff[r, k + 1]]``, is
    predicted, weighted by the observation (``drone`` -1: none, the prediction alone, without
    bH), normalised and (``n_states`` > 0) truncated; the result is appended to
    ``out_codes/out_probs`` at ``out_used[0]``, its layout written to ``out_w``, ``out_koff``
    and ``out_start``. As in the drone's own filter, an observation the belief calls
    impossible falls back to prediction alone, and the entropies (gH, and bH when
    ``want_bh``, else 0) are taken before truncation. States under ``drop_below`` of their
    target's mass are dropped and the rest renormalised (0: none; the target's likelihood is
    the whole mass's). ``work.scratch[r]`` is a zeroed buffer of one responder's codes (left
    zeroed); ``work.touched`` and ``work.work`` hold as many codes.

    A target's new states come out in ascending code order (sorted by insertion, by a scan
    of a dense code range, or by heap sort, by size): the order, so every sum, is the same.
    """
    n_targets = w.shape[0]
    n_responders = koff.shape[0]
    reach = model.reach
    steps = model.steps
    scratch, detect, confirm, touched = work.scratch, work.detect, work.confirm, work.touched
    observed = drone >= 0
    want_bh = want_bh and observed
    if observed:
        for e in range(reach.start[drone], reach.start[drone + 1]):
            detect[reach.nodes[e]] = reach.detect[e]
            confirm[reach.nodes[e]] = reach.confirm[e]
    base = out_used[0]
    total = 0.0
    at = base
    for attempt in range(2 if observed else 1):
        evidence = observed and attempt == 0
        at = base
        for k in range(n_targets):
            out_w[k] = w[k]
        for r in range(n_responders):
            out_start[r] = at
            seen_r = seen[r] if evidence else -1
            row = scratch[r]
            for k in range(n_targets):
                out_koff[r, k] = at - out_start[r]
                if not w[k] > 0.0:
                    out_w[k] *= 0.0
                    continue
                count = predict_segment(steps, r, codes, probs, start[r] + koff[r, k],
                                        start[r] + koff[r, k + 1], evidence, seen_r, detect,
                                        False, touched, out_probs, row, touched, 0)
                # (no tally: the view arguments are placeholders)
                lo_code, hi_code = 1 << 62, -1
                for e in range(count):
                    lo_code = min(lo_code, touched[e])
                    hi_code = max(hi_code, touched[e])
                if count <= 24:  # few codes: sorted by insertion
                    for e in range(1, count):
                        c = touched[e]
                        f = e
                        while f > 0 and touched[f - 1] > c:
                            touched[f] = touched[f - 1]
                            f -= 1
                        touched[f] = c
                elif hi_code - lo_code + 1 <= 4 * count:  # a dense range: scanned
                    n = 0
                    for c in range(lo_code, hi_code + 1):
                        if row[c] != 0.0:
                            touched[n] = c
                            n += 1
                else:
                    _heap_sort(touched, count)
                z = 0.0
                for e in range(count):
                    z += row[touched[e]]
                floor = drop_below * z
                kept = z
                if floor > 0.0:
                    kept = 0.0
                    for e in range(count):
                        if row[touched[e]] >= floor:
                            kept += row[touched[e]]
                for e in range(count):
                    c = touched[e]
                    if z > 0.0 and row[c] >= floor:
                        out_codes[at] = c
                        out_probs[at] = row[c] / kept
                        at += 1
                    row[c] = 0.0
                out_w[k] *= z
            out_koff[r, n_targets] = at - out_start[r]
        if evidence:
            _observe_target(out_w, drone, target_seen, model.world.target_index, confirm)
        total = out_w.sum()
        if total > 0.0:
            break
    if observed:
        for e in range(reach.start[drone], reach.start[drone + 1]):
            detect[reach.nodes[e]] = 0.0
            confirm[reach.nodes[e]] = 0.0
    out_used[0] = at
    return _conclude(w, total, want_bh, n_states, work, out_w, out_koff, out_start,
                     out_codes, out_probs, out_used)


@njit(cache=True)
def _heap_sort(a, n):
    """Sort ``a[:n]`` in place, ascending (numba's own sort takes longer to compile than the
    update that calls it): a heap is built, then its top moved to the end, ``n - 1`` times."""
    for phase in range(2 * n - 1):
        if phase < n // 2:  # building: sift down each parent, the last first
            root, size = n // 2 - 1 - phase, n
        elif phase >= n:  # sorting: the top goes to the end, and the rest is a heap again
            size = 2 * n - 1 - phase
            a[0], a[size] = a[size], a[0]
            root = 0
        else:
            continue
        value = a[root]
        while True:
            child = 2 * root + 1
            if child >= size:
                break
            if child + 1 < size and a[child + 1] > a[child]:
                child += 1
            if not a[child] > value:
                break
            a[root] = a[child]
            root = child
        a[root] = value


@njit(cache=True, inline="always")
def _conclude(w, total, want_bh, n_states, work, out_w, out_koff, out_start, out_codes,
              out_probs, out_used):
    """A just-written belief's weights normalised by ``total`` (``w`` kept when nothing is
    left), its entropies taken and (``n_states`` > 0) aF's truncation applied."""
    n_targets = out_w.shape[0]
    if total > 0.0:
        out_w /= total
    else:
        for k in range(n_targets):
            out_w[k] = w[k]
    g_entropy = entropy_of(out_w)
    b_entropy = 0.0
    if want_bh:
        conditional = 0.0
        for r in range(out_koff.shape[0]):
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
    if n_states > 0:
        _truncate_in_place(out_w, out_koff, out_start, out_codes, out_probs, out_used,
                           n_states, work.touched, work.work)
    return g_entropy, b_entropy


@njit(cache=True)
def _truncate_in_place(w, koff, start, codes, probs, used, n_states, order, joint):
    """aF's truncation of a belief just written at the pool's end: each responder keeps its
    ``n_states`` most probable (target, state) pairs by weight times probability, ties to the
    earlier (as a stable sort would), compacted in place; the weights are reweighted by the
    kept mass. ``order`` and ``joint`` are work buffers of at least ``n_states`` plus a few
    entries per target (replaced when too small)."""
    n_targets = w.shape[0]
    if order.shape[0] < n_states + n_targets + 1 or joint.shape[0] < n_states + 2 * n_targets:
        order = np.empty(n_states + n_targets + 1, dtype=np.int64)
        joint = np.empty(n_states + 2 * n_targets)
    # the work buffers' tails hold the kept mass per target, its product and the new offsets
    kept = joint[n_states:n_states + n_targets]
    kept_all = joint[n_states + n_targets:n_states + 2 * n_targets]
    kept_all[:] = 1.0
    new_koff = order[n_states:n_states + n_targets + 1]
    write = start[0]
    for r in range(koff.shape[0]):
        lo = start[r]
        n = koff[r, n_targets]
        kept[:] = 0.0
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
            # the n_states best values (joint[:size], best first; of equal values, the
            # earlier), then the entries that hold them, in index order, into order[:size]
            size = 0
            for k in range(n_targets):
                for e in range(koff[r, k], koff[r, k + 1]):
                    value = w[k] * probs[lo + e]
                    if size == n_states and not value > joint[size - 1]:
                        continue
                    slot = size if size < n_states else n_states - 1
                    while slot > 0 and joint[slot - 1] < value:
                        joint[slot] = joint[slot - 1]
                        slot -= 1
                    joint[slot] = value
                    if size < n_states:
                        size += 1
            threshold = joint[size - 1]
            at_threshold = 0  # how many kept values equal the threshold: the earliest ones
            for j in range(size):
                if joint[j] == threshold:
                    at_threshold += 1
            j = 0
            for k in range(n_targets):
                for e in range(koff[r, k], koff[r, k + 1]):
                    value = w[k] * probs[lo + e]
                    if value > threshold or (value == threshold and at_threshold > 0):
                        if not value > threshold:
                            at_threshold -= 1
                        order[j] = e
                        j += 1
            new_koff[:] = 0
            k = 0
            for j in range(size):  # the kept mass per target, in index order
                e = order[j]
                while e >= koff[r, k + 1]:
                    k += 1
                new_koff[k + 1] += 1
                kept[k] += probs[lo + e]
            k = 0
            for j in range(size):  # compact: write + j <= lo + e, so nothing unread is lost
                e = order[j]
                while e >= koff[r, k + 1]:
                    k += 1
                codes[write + j] = codes[lo + e]
                probs[write + j] = probs[lo + e] / kept[k]
            for k in range(n_targets):
                new_koff[k + 1] += new_koff[k]
            for k in range(n_targets + 1):
                koff[r, k] = new_koff[k]
            start[r] = write
            write += size
        for k in range(n_targets):
            kept_all[k] *= kept[k]
    used[0] = write
    for k in range(n_targets):
        w[k] = w[k] * kept_all[k]
    s = w.sum()
    if s > 0.0:
        w /= s


@njit(cache=True)
def _lower_bound(codes, lo, hi, code):
    """The first position in sorted ``codes[lo:hi]`` holding at least ``code``."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if codes[mid] < code:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def weights_into(w, koff, start, codes, probs, drone, seen, target_seen, model, out_w):
    """The target weights alone after one step, from a stored belief, for a sensor of range
    0: each responder's likelihood of what the drone saw at ``drone`` needs only the mass of
    states that can step there (the node itself and its neighbours), found by binary search in
    each target's sorted states. Exact, up to rounding (the full update sums the complement).
    Returns gH, the entropy of the new weights."""
    n_targets = w.shape[0]
    n_responders = koff.shape[0]
    world, steps = model.world, model.steps
    n_nodes = world.n_nodes
    action_next, action_mask = world.action_next, world.action_mask
    p_detect = model.reach.detect[model.reach.start[drone]]  # (its own node alone)
    step_prob, step_node = steps.prob, steps.node
    n_actions = action_next.shape[1]
    n_slots = step_prob.shape[2]
    total = 0.0
    for k in range(n_targets):
        out_w[k] = 0.0
        if not w[k] > 0.0:
            continue
        z = w[k]
        for r in range(n_responders):
            mass = 0.0  # P(responder r's next node is the drone's | target k)
            pos, hi = start[r] + koff[r, k], start[r] + koff[r, k + 1]
            while pos < hi:  # one block of states per (believed target, mode)
                bm = codes[pos] // n_nodes
                end = _lower_bound(codes, pos, hi, (bm + 1) * n_nodes)
                for a in range(n_actions):  # stay (slot 0) and every neighbour of the drone
                    if a > 0 and not action_mask[drone, a]:
                        continue
                    i = drone if a == 0 else action_next[drone, a]
                    c = bm * n_nodes + i
                    e = _lower_bound(codes, pos, end, c)
                    if e < end and codes[e] == c:
                        for s in range(n_slots):
                            q = step_prob[r, c, s]
                            if q == 0.0:
                                break
                            if step_node[r, c, s] == drone:
                                mass += probs[e] * q
                pos = end
            if seen[r] >= 0:
                z *= p_detect * mass
            else:
                z *= 1.0 - p_detect * mass
        z *= target_likelihood(world.target_index[k], drone, target_seen, 0.0)
        out_w[k] = z
        total += z
    if total > 0.0:
        for k in range(n_targets):
            out_w[k] /= total
    else:  # an observation the belief calls impossible: prediction alone keeps the weights
        for k in range(n_targets):
            out_w[k] = w[k]
    return entropy_of(out_w)


