"""A lower bound on the optimal expected steps for a drone with a range-0 sensor, which learns
where the target is only by standing on a candidate or where a responder stands.

Until it meets a responder, such a drone sees nothing but "not here", so it follows one fixed
walk whatever its policy. Along that walk every candidate is reached at some step, and the
``j``-th candidate reached is at least a shortest stroll through ``j`` candidates away, so the
expected steps are at least the candidates' weights, most probable first, against those
strolls' lengths (:func:`blind_arrival_bound`). A meeting can only shorten an episode to its
step plus the walk from there to the target; the drone is credited with that for every step
it could meet a responder that it did not meet on the step before (but not on the target,
where meeting it is finding the target), the most any one walk collects
(:func:`meeting_allowances`). The bound is the first less the second, counted for each
first move (the node's bound is the least of them).

Counted to a horizon ``h`` before the step limit instead, it holds too: the steps after
``h`` are left out of both (the candidates' arrivals are cut at ``h``, and a meeting can
save only the steps before ``h``). Near the responders, where the credit counted to the limit
is more than the strolls' margin, a nearer horizon keeps a bound above the told drone's.

Next to the responders the credit is large and the bound weak; once they have walked off, it
is close to a sweep's value, far above what a drone told the target would need (the other
leaf bound).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: strolls are tabulated for every subset of the candidates up to this many of them
MAX_STROLL_CANDIDATES = 16
#: a stroll length no walk has (more candidates than the subset holds)
NO_STROLL = np.iinfo(np.int16).max
#: where the bound counted to the step limit does not bite, it is counted to these shares of
#: the steps left too (the best of them holds)
NEARER_HORIZONS = (0.5,)


def stroll_table(candidate_dist: np.ndarray) -> np.ndarray:
    """``strolls[S, f, j]``: the length of the shortest walk from candidate ``f`` through
    ``j`` distinct candidates of the subset ``S`` (a bit mask), ``f`` counted; ``NO_STROLL``
    where ``S`` lacks ``f`` or holds fewer than ``j``. For at most
    :data:`MAX_STROLL_CANDIDATES` candidates."""
    m = candidate_dist.shape[0]
    if m > MAX_STROLL_CANDIDATES:
        raise ValueError(f"{m} candidates: strolls are tabulated for at most "
                         f"{MAX_STROLL_CANDIDATES}")
    return _strolls(np.ascontiguousarray(candidate_dist, dtype=np.int64))


@njit(cache=True)
def _strolls(dist):
    m = dist.shape[0]
    full = 1 << m
    # shortest walk through exactly the candidates of mask, ending at e (Held-Karp; the
    # distances are symmetric, so it is also the shortest from e)
    ending = np.full((full, m), NO_STROLL, dtype=np.int64)
    for v in range(m):
        ending[1 << v, v] = 0
    for mask in range(1, full):
        for e in range(m):
            here = ending[mask, e]
            if not (mask >> e) & 1 or here >= NO_STROLL:
                continue
            for v in range(m):
                if (mask >> v) & 1:
                    continue
                longer = mask | (1 << v)
                cost = here + dist[e, v]
                if cost < ending[longer, v]:
                    ending[longer, v] = cost
    strolls = np.full((full, m, m + 1), NO_STROLL, dtype=np.int16)
    for mask in range(1, full):
        j = 0
        for v in range(m):
            j += (mask >> v) & 1
        for f in range(m):
            if ending[mask, f] < NO_STROLL:
                strolls[mask, f, j] = min(ending[mask, f], NO_STROLL - 1)
    for bit in range(m):  # the least over the subsets of each mask
        for mask in range(full):
            if (mask >> bit) & 1:
                fewer = mask ^ (1 << bit)
                for f in range(m):
                    for j in range(m + 1):
                        if strolls[fewer, f, j] < strolls[mask, f, j]:
                            strolls[mask, f, j] = strolls[fewer, f, j]
    return strolls


@njit(cache=True)
def blind_arrival_bound(w, t, drone, target_dist_t, strolls, limit):
    """At least the expected steps of any walk from ``drone`` after ``t`` steps that learns
    nothing on the way, for target weights ``w`` (summing to 1): the ``j``-th most probable
    candidate against the ``j``-th candidate reached, at least the shortest stroll through
    ``j`` of the candidates with weight away (counting the step limit where it is later)."""
    m = w.shape[0]
    support = 0
    n = 0
    for k in range(m):
        if w[k] > 0:
            support |= 1 << k
            n += 1
    order = np.argsort(-w)
    total = 0.0
    for j in range(1, n + 1):
        shortest = NO_STROLL
        for f in range(m):
            if (support >> f) & 1:
                via = target_dist_t[drone, f] + strolls[support, f, j]
                if via < shortest:
                    shortest = via
        total += w[order[j - 1]] * min(t + shortest, limit)
    return total


@njit(cache=True)
def meeting_allowances(t, drone, w, off, codes, probs, horizon, by_move, action_next,
                       action_mask, target_dist_t, step_prob, step_code, step_node, step_move,
                       enough):
    """For each first move from ``drone`` after ``t`` steps, the most steps by step
    ``horizon`` (at most the step limit) that meetings can save the drone over any one walk
    that begins with it (without ``by_move``: over any one walk, the same for every move):
    on each step, the probability that a responder stands on the drone's node and did not
    on the step before (on the first step, whether or not it did), weighted by what meeting
    it there could save by the horizon at most (the horizon less the meeting's step and the
    walk from there to the target; nothing at the target, where meeting is finding), summed
    over the responders and along the walk that collects the most. The belief is ``w`` and
    each responder's segments (``off[r]``, ``codes``, ``probs`` in the layout the search
    stores), predicted with the responders' steps as :func:`responder_steps` tabulates them.
    Step by step, the walks collect more: once every move's best collects its ``enough``,
    the counting stops and returns False with what was collected so far (each allowance at
    least that); True once counted to the horizon. A move the drone does not have is left
    at 0 (and not waited for)."""
    n_nodes, n_actions = action_next.shape
    n_targets = w.shape[0]
    n_resp = off.shape[0]
    n_codes, n_slots = step_prob.shape[1], step_prob.shape[2]
    # each (responder, target)'s predicted states, one row each, and the next step's
    count = np.zeros(n_resp * n_targets, dtype=np.int64)
    cur_codes = np.empty((n_resp * n_targets, n_codes), dtype=np.int64)
    cur_probs = np.empty((n_resp * n_targets, n_codes))
    start = 0
    for r in range(n_resp):
        for k in range(n_targets):
            g = r * n_targets + k
            if w[k] > 0:
                for e in range(start + off[r, k], start + off[r, k + 1]):
                    cur_codes[g, count[g]] = codes[e]
                    cur_probs[g, count[g]] = w[k] * probs[e]
                    count[g] += 1
        start += off[r, n_targets]
    mass = np.zeros(n_codes)
    touched = np.empty(n_codes, dtype=np.int64)
    met = np.zeros(n_nodes)
    followed = np.zeros((n_nodes, n_actions))
    # best[f, x]: the most the walks that began with move f collect, ending at x
    best = np.full((n_actions, n_nodes), -np.inf)
    nxt = np.empty(n_nodes)
    collected = np.full(n_actions, -np.inf)
    for step in range(t + 1, horizon):  # a meeting on the last step saves nothing
        most = horizon - step  # what a meeting on this step can save at most
        met[:] = 0.0
        followed[:] = 0.0
        for g in range(n_resp * n_targets):
            r, k = g // n_targets, g % n_targets
            n_next = 0
            for e in range(count[g]):
                c = cur_codes[g, e]
                p = cur_probs[g, e]
                i = c % n_nodes
                for s in range(n_slots):
                    q = step_prob[r, c, s]
                    if q == 0.0:
                        break  # (the steps that can happen come first)
                    j = step_node[r, c, s]
                    saving = most - target_dist_t[j, k]
                    if saving <= 0:
                        continue  # a step brings the target at most one nearer: nor later
                    nc = step_code[r, c, s]
                    pq = p * q
                    if saving < most:  # (not on the target)
                        met[j] += saving * pq
                        a = step_move[r, c, s]
                        if step > t + 1 and a >= 0:
                            followed[i, a] += saving * pq
                    elif step_prob[r, nc, 0] == 1.0 and step_code[r, nc, 0] == nc:
                        continue  # on the target for good: it saves nothing from now on
                    if mass[nc] == 0.0:
                        touched[n_next] = nc
                        n_next += 1
                    mass[nc] += pq
            for e in range(n_next):
                cur_codes[g, e] = touched[e]
                cur_probs[g, e] = mass[touched[e]]
                mass[touched[e]] = 0.0
            count[g] = n_next
        done = True
        for f in range(n_actions if by_move else 1):  # (all moves' walks as move 0's)
            if f > 0 and not action_mask[drone, f]:
                continue
            if step == t + 1:
                for a in range(n_actions):
                    if (by_move and a != f) or (a > 0 and not action_mask[drone, a]):
                        continue
                    y = action_next[drone, a]
                    best[f, y] = met[y]
                    collected[f] = max(collected[f], met[y])
            else:
                nxt[:] = -np.inf
                for x in range(n_nodes):
                    if best[f, x] == -np.inf:
                        continue
                    for a in range(n_actions):
                        if a > 0 and not action_mask[x, a]:
                            continue
                        y = action_next[x, a]
                        gain = best[f, x] + met[y] - followed[x, a]
                        if gain > nxt[y]:
                            nxt[y] = gain
                best[f, :] = nxt
                collected[f] = nxt.max()
            for a in range(n_actions):  # the moves these walks bound
                if (by_move and a != f) or (a > 0 and not action_mask[drone, a]):
                    continue
                if collected[f] < enough[a]:
                    done = False
        if done:
            return False, _by_move(collected, by_move, drone, action_mask)
    return True, _by_move(collected, by_move, drone, action_mask)


@njit(cache=True)
def _by_move(collected, by_move, drone, action_mask):
    """Each move's allowance: its own walks', or all walks' (move 0's) for every move it
    has."""
    allowances = np.maximum(collected, 0.0)
    if not by_move:
        for a in range(1, allowances.shape[0]):
            allowances[a] = allowances[0] if action_mask[drone, a] else 0.0
    return allowances


def responder_steps(stacked: dict[str, np.ndarray], action_next: np.ndarray,
                    action_mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each responder's step from each of its state codes, flat for
    :func:`meeting_allowances`: ``[r, code, slot]`` its probability, the next state's code and
    node, and the drone's legal move along the same edge (-1: the drone has none); the steps
    that can happen first."""
    prob, next_node, next_mode = stacked["prob"], stacked["next_node"], stacked["next_mode"]
    n_resp, n_beliefs, _, n_nodes, n_slots = prob.shape
    n_actions = action_next.shape[1]
    move_to = np.full((n_nodes, n_nodes), -1, dtype=np.int64)
    for a in range(n_actions - 1, -1, -1):  # the stay where a blocked move stays too
        legal = np.ones(n_nodes, dtype=bool) if a == 0 else action_mask[:, a].astype(bool)
        move_to[np.flatnonzero(legal), action_next[legal, a]] = a
    n_codes = n_beliefs * int(stacked["n_modes"].max()) * n_nodes
    step_prob = np.zeros((n_resp, n_codes, n_slots))
    step_code = np.zeros((n_resp, n_codes, n_slots), dtype=np.int64)
    step_node = np.zeros((n_resp, n_codes, n_slots), dtype=np.int64)
    step_move = np.full((n_resp, n_codes, n_slots), -1, dtype=np.int64)
    nodes = np.arange(n_nodes)[:, None]
    for r in range(n_resp):
        modes = int(stacked["n_modes"][r])
        for b in range(n_beliefs):
            for m in range(modes):
                rows = slice((b * modes + m) * n_nodes, (b * modes + m + 1) * n_nodes)
                j = next_node[r, b, m].astype(np.int64)
                step_prob[r, rows] = prob[r, b, m]
                step_node[r, rows] = j
                step_code[r, rows] = (b * modes + next_mode[r, b, m]) * n_nodes + j
                step_move[r, rows] = move_to[nodes, j]
    # the steps that can happen first in each row, so that a loop stops at the first zero
    order = np.argsort(step_prob == 0.0, axis=2, kind="stable")
    return tuple(np.take_along_axis(a, order, axis=2)
                 for a in (step_prob, step_code, step_node, step_move))
