"""The one prediction every belief shares: a segment of a responder's states moved a step
by the step table, weighted by what the drone saw of that responder.

The filters, POMCP's tree beliefs, the solver and the watch planner differ only in what
they do with the mass afterwards (normalise, sort, truncate, keep unnormalised) and in
whether an observation weighs it, so they all call this one loop.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def responder_likelihood(node, seen, detect):
    """P(what the drone saw of a responder, ``seen`` (the node where it saw it, -1:
    nothing) | the responder at ``node``, which the drone sees with chance ``detect`` (0:
    out of view)). A sighting out of view was told or reported (a harm report, the informed
    control's cells): it is certain."""
    if seen >= 0:
        if node != seen:
            return 0.0
        return detect if detect > 0.0 else 1.0
    return 1.0 - detect


@njit(cache=True)
def predict_segment(steps, r, codes, probs, lo, hi, observed, seen, detect, tally, view_pos,
                    seen_mass, scratch, touched, count):
    """Spread the mass of responder ``r``'s states ``codes/probs[lo:hi]`` over their
    successors (``steps``, a :class:`~planners.model.Steps`) into ``scratch`` (by state
    code), appending each code reached for the first time to ``touched`` from ``count``;
    returns the new count.

    ``observed``: each successor's mass is weighted by the likelihood of ``seen`` (where the
    responder was seen, -1: not), ``detect[j]`` being the chance of seeing node ``j`` (0 out
    of view). ``tally``: the mass that steps to the ``v``-th node of the drone's view
    (``view_pos[j]``, -1 out of view) and is detected there is added to ``seen_mass[v]``
    (the watch planner's walks end on it).
    Codes reached come in the order first reached; the callers sort where they need to."""
    prob = steps.prob[r]
    code = steps.code[r]
    node = steps.node[r]
    n_slots = prob.shape[1]
    for e in range(lo, hi):
        p = probs[e]
        c = codes[e]
        for s in range(n_slots):
            q = prob[c, s]
            if q == 0.0:
                break  # (the steps that can happen come first)
            j = node[c, s]
            mass = p * q
            if tally and view_pos[j] >= 0:
                seen_mass[view_pos[j]] += mass * detect[j]
            if observed:
                mass *= responder_likelihood(j, seen, detect[j])
                if mass == 0.0:
                    continue
            nc = code[c, s]
            if scratch[nc] == 0.0:
                touched[count] = nc
                count += 1
            scratch[nc] += mass
    return count
