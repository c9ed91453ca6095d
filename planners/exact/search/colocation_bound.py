"""A lower bound on the optimal expected steps for a drone with a range-0 sensor, which learns
where the target is only by standing on a candidate or where a responder stands.

Until it meets a responder, such a drone sees nothing but "not here", so it follows one fixed
walk whatever its policy. Its expected steps are the sum, over the steps, of the probability
that it has not yet found the target. On each step that is at least one less the most target
weight a walk as long, ending where this one stands, can have stood on
(:func:`found_row`, from each start's walks of least length through each set of
candidates, :func:`walk_frontiers`), less what meetings could have told it by then. A meeting
can only shorten an episode to its step plus the walk from there to the target; the drone is
credited with that for every step it could meet a responder that it did not meet on the step
before (but not on the target, where meeting it is finding the target). Both are counted
along one walk, the one that collects the most (:func:`walk_collections`), so that a walk
that waits where the responders come is not also credited with a sweep's finds. The bound is
counted for each first move (the node's bound is the least of them).

Counted to a horizon ``h`` before the step limit instead, it holds too: the steps from ``h``
on are left out (each adds a probability, nonnegative), and a meeting can save only the steps
before ``h``. Near the responders, where the credit counted to the limit is large, a nearer
horizon keeps a bound above the told drone's.

The responders' prediction follows a state only while it holds at least
:data:`DROPPED_MASS`. What the states left off could still have been credited with is at most
their probability times, on every other step after, the most a meeting then saves (on two
steps running, the second is the step after a meeting), so every walk is credited, on each
step, half their probability times that. The bound holds, a hair lower, and the count follows
far fewer states (a goal seeker's random moves spread it thin over the map).

Next to the responders the credit is large and the bound weak; once they have walked off, it
is close to a sweep's value, far above what a drone told the target would need (the other
leaf bound).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from planners.model import Steps, World

#: walks are tabulated through every subset of the candidates up to this many of them
MAX_WALK_CANDIDATES = 16
#: besides the step limit, the bound is counted to these shares of the steps left, in the
#: same count (the best of them holds)
NEARER_HORIZONS = (0.2, 0.4, 0.6, 0.8)
#: in the count, a predicted responder state holding less probability than this is no longer
#: followed; every walk is credited instead, on each step after, with half the probability
#: left off times the most a meeting could then save, so that the bound holds, a little lower
#: (on random beliefs of ``large`` and ``building`` by 0.006 steps on average, for a count
#: 1.2-1.7 times as fast)
DROPPED_MASS = 1e-7


class WalkFrontiers(NamedTuple):
    """:func:`walk_frontiers`' table, flat by start node: ``offsets[v]:offsets[v + 1]``
    index the candidate sets (bit masks), the candidate each ends on, and its least
    length."""

    offsets: np.ndarray
    masks: np.ndarray
    ends: np.ndarray
    lengths: np.ndarray


def walk_frontiers(target_dist_t: np.ndarray, candidate_dist: np.ndarray, limit: int,
                   node_images: np.ndarray, target_images: np.ndarray) -> WalkFrontiers:
    """From each node, every set of candidates (a bit mask) with the candidate a walk ends
    on, and the least steps a walk from the node through all of them ending there takes, of
    those within ``limit`` steps that no walk through one candidate more ends on as soon
    (the most weight a walk can have stood on is some such set's). Flat, by start node:
    ``offsets[v]:offsets[v + 1]`` index ``masks``, ``ends``, ``lengths``. A node that is the
    image of one already counted under a symmetry of the graph (``node_images[g]``,
    ``target_images[g]``: each node's and candidate's image) gets that one's sets, mapped. For
    at most :data:`MAX_WALK_CANDIDATES` candidates."""
    m = candidate_dist.shape[0]
    if m > MAX_WALK_CANDIDATES:
        raise ValueError(f"{m} candidates: walks are tabulated for at most "
                         f"{MAX_WALK_CANDIDATES}")
    dist_t = np.ascontiguousarray(target_dist_t, dtype=np.int64)
    dist = np.ascontiguousarray(candidate_dist, dtype=np.int64)
    preimages = np.argsort(node_images, axis=1)  # (each image a permutation of the nodes)
    parts: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for v in range(dist_t.shape[0]):
        for g in range(node_images.shape[0]):
            u = int(preimages[g, v])
            if u in parts:
                masks, ends, lengths = parts[u]
                parts[v] = (_mapped_masks(masks, target_images[g]), target_images[g][ends],
                            lengths)
                break
        else:
            parts[v] = _frontier_from(v, dist_t, dist, limit)
    ordered = [parts[v] for v in range(dist_t.shape[0])]
    offsets = np.zeros(len(ordered) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(masks) for masks, _, _ in ordered])
    return WalkFrontiers(offsets, *(np.concatenate([part[i] for part in ordered]).astype(
        np.int64) for i in range(3)))


@njit(cache=True)
def _mapped_masks(masks, images):
    mapped = np.zeros_like(masks)
    for i in range(masks.shape[0]):
        for k in range(images.shape[0]):
            if (masks[i] >> k) & 1:
                mapped[i] |= 1 << images[k]
    return mapped


@njit(cache=True)
def _frontier_from(start, target_dist_t, dist, limit):
    m = dist.shape[0]
    full = 1 << m
    unreached = limit + 1
    # least steps from start through exactly the candidates of mask, ending at e (Held-Karp;
    # a walk through a set passes its subsets, so this grows with the set)
    ending = np.full((full, m), unreached, dtype=np.int32)
    for e in range(m):
        ending[1 << e, e] = min(target_dist_t[start, e], unreached)
    for mask in range(1, full):
        for e in range(m):
            here = ending[mask, e]
            if here >= limit:
                continue
            for v in range(m):
                if not (mask >> v) & 1:
                    longer = mask | (1 << v)
                    if here + dist[e, v] < ending[longer, v]:
                        ending[longer, v] = here + dist[e, v]
    kept = np.zeros((full, m), dtype=np.bool_)
    n = 0
    for mask in range(1, full):
        for e in range(m):
            here = ending[mask, e]
            if not (mask >> e) & 1 or here > limit:
                continue
            kept[mask, e] = True
            for v in range(m):
                if not (mask >> v) & 1 and ending[mask | (1 << v), e] <= here:
                    kept[mask, e] = False  # one candidate more, as soon
                    break
            n += kept[mask, e]
    masks = np.empty(n, dtype=np.int64)
    ends = np.empty(n, dtype=np.int64)
    lengths = np.empty(n, dtype=np.int64)
    n = 0
    for mask in range(1, full):
        for e in range(m):
            if kept[mask, e]:
                masks[n], ends[n], lengths[n] = mask, e, ending[mask, e]
                n += 1
    return masks, ends, lengths


@njit(cache=True)
def walk_endings(w, start, offsets, masks, ends, lengths, ending):
    """``ending[e, l]`` (zeros in, ``l`` up to its last column): the most weight ``w`` of
    candidates that a walk of at most ``l`` steps from ``start`` ending on candidate ``e``
    can have stood on, from ``start``'s :func:`walk_frontiers`."""
    m, columns = ending.shape
    for i in range(offsets[start], offsets[start + 1]):
        length = lengths[i]
        if length >= columns:
            continue
        mask = masks[i]
        weight = 0.0
        k = 0
        while mask:
            if mask & 1:
                weight += w[k]
            mask >>= 1
            k += 1
        if weight > ending[ends[i], length]:
            ending[ends[i], length] = weight
    for e in range(m):
        for length in range(1, columns):
            ending[e, length] = max(ending[e, length], ending[e, length - 1])


@njit(cache=True)
def found_row(ending, length, target_dist_t, row):
    """``row[v]``: the most weight a walk of ``length`` steps ending at ``v`` can have stood
    on, from its :func:`walk_endings` (its last candidate, then the way to ``v``)."""
    m = ending.shape[0]
    for v in range(row.shape[0]):
        best = 0.0
        for e in range(m):
            d = target_dist_t[v, e]
            if d <= length and ending[e, length - d] > best:
                best = ending[e, length - d]
        row[v] = best


@njit(cache=True)
def walk_collections(t, drone, w, off, codes, probs, horizons, by_move, model, target_dist_t,
                     frontiers, step_move, enough, dropped_mass):
    """For each horizon ``horizons[i]`` (at most the step limit) and each first move from ``drone``
    after ``t`` steps, the most any one walk that begins with it collects by that step
    (``collected[i, a]``; where ``by_move[i]`` is False, over any one walk, the same for every
    move). On each step a walk collects the most candidate weight a walk as long, ending where
    it stands, can have stood on (:func:`found_row` over ``frontiers``, the
    :class:`WalkFrontiers` of :func:`walk_frontiers`), and what meeting a responder there could
    save: the probability that a responder stands on the walk's node and did not on the step
    before (on the first step, whether or not it did), times the horizon less the meeting's step
    and the walk from there to the target (nothing at the target, where meeting is finding),
    summed over the responders. A move's bound is the horizon less what its walks collect. The
    belief is ``w`` and each responder's segments (``off[r]``, ``codes``, ``probs`` in the
    layout the search stores), predicted with the model's step table (``model.steps``;
    ``step_move``: the drone's move along each step, :func:`walk_moves`); the horizons share the
    responders' prediction, which costs most. Step by step, the walks collect more: once every
    move's best collects its ``enough[i, a]``, horizon ``i`` is left (``counted[i]`` False, with
    what was collected so far, each at least that); ``counted[i]`` is True once counted to the
    horizon. A move the drone does not have is left at 0 (and not waited for). A predicted state
    of less probability than ``dropped_mass`` is left off, and every walk credited on each later
    step with half the probability left off times the most a meeting then saves (0: every state
    followed; a walk never collects less than then)."""
    steps, world = model.steps, model.world
    step_prob, step_code, step_node = steps.prob, steps.code, steps.node
    action_next, action_mask = world.action_next, world.action_mask
    n_nodes, n_actions = action_next.shape
    n_targets = w.shape[0]
    n_resp = off.shape[0]
    n_codes, n_slots = step_prob.shape[1], step_prob.shape[2]
    n_h = horizons.shape[0]
    farthest = horizons.max()
    by_horizon = np.argsort(-horizons, kind="mergesort")
    live_at = np.empty(n_h, dtype=np.int64)
    nearer_by = np.empty(n_h, dtype=np.int64)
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
    met = np.zeros((n_h, n_nodes))
    followed = np.zeros((n_h, n_nodes, n_actions))
    # best[i, f, x]: the most the walks that began with move f (f 0: any move, where not
    # by move) collect by horizon i, ending at x
    best = np.full((n_h, n_actions, n_nodes), -np.inf)
    nxt = np.empty(n_nodes)
    collected = np.full((n_h, n_actions), -np.inf)
    live = np.zeros(n_h, dtype=np.bool_)
    counted = np.zeros(n_h, dtype=np.bool_)
    left_off = np.zeros(n_h)  # the probability no longer followed, by horizon ...
    credited = np.zeros(n_h)  # ... and what every walk is credited for it so far
    for i in range(n_h):
        live[i] = horizons[i] > t + 1
        counted[i] = True
    offsets, masks, ends, lengths = frontiers.offsets, frontiers.masks, frontiers.ends, \
        frontiers.lengths
    # what the walks can have found, a row per step as the count reaches it: row f < n_actions
    # for move f's (walks from its node, one step shorter), the last for any move's
    any_by_move = False
    any_together = False
    for i in range(n_h):
        any_by_move |= by_move[i]
        any_together |= not by_move[i]
    endings = np.zeros((n_actions + 1, n_targets, max(farthest - t, 0)))
    found = np.zeros((n_actions + 1, n_nodes))
    for f in range(n_actions):
        if any_by_move and (f == 0 or action_mask[drone, f]):
            walk_endings(w, action_next[drone, f], offsets, masks, ends, lengths, endings[f])
    if any_together:
        walk_endings(w, drone, offsets, masks, ends, lengths, endings[n_actions])
    for step in range(t + 1, farthest):  # every step the target may still be unfound after
        most = farthest - step  # what a meeting on this step can save at most
        for i in range(n_h):
            # what the states left off before this step could bring any walk, at most,
            # spread over the steps: a state's meeting saves less than horizon - step and is
            # not credited on two steps running (the second is followed), so over the steps
            # after it was left off, half of that each step is more
            if live[i]:
                credited[i] += 0.5 * left_off[i] * (horizons[i] - step)
        n_live = 0  # the horizons counted on, farthest first, and how much nearer each is
        for i in by_horizon:
            if live[i]:
                met[i] = 0.0
                followed[i] = 0.0
                live_at[n_live], nearer_by[n_live] = i, farthest - horizons[i]
                n_live += 1
        for g in range(n_resp * n_targets):
            r, k = g // n_targets, g % n_targets
            n_next = 0
            for e in range(count[g]):
                c = cur_codes[g, e]
                p = cur_probs[g, e]
                x = c % n_nodes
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
                        a = step_move[r, c, s] if step > t + 1 else -1
                        for u in range(n_live):  # a nearer horizon saves that much less
                            saved = saving - nearer_by[u]
                            if saved <= 0:
                                break  # (and the nearer ones after it)
                            i = live_at[u]
                            met[i, j] += saved * pq
                            if a >= 0:
                                followed[i, x, a] += saved * pq
                    elif step_prob[r, nc, 0] == 1.0 and step_code[r, nc, 0] == nc:
                        continue  # on the target for good: it saves nothing from now on
                    if mass[nc] == 0.0:
                        touched[n_next] = nc
                        n_next += 1
                    mass[nc] += pq
            kept = 0
            for e in range(n_next):
                nc = touched[e]
                pq = mass[nc]
                mass[nc] = 0.0
                if pq >= dropped_mass:
                    cur_codes[g, kept] = nc
                    cur_probs[g, kept] = pq
                    kept += 1
                    continue
                saving = most - target_dist_t[nc % n_nodes, k]
                for i in range(n_h):  # left off where it could still save by horizon i
                    if saving > farthest - horizons[i]:
                        left_off[i] += pq
            count[g] = kept
        by_move_live = together_live = False  # (only the rows a horizon still counts)
        for i in range(n_h):
            by_move_live |= live[i] and by_move[i]
            together_live |= live[i] and not by_move[i]
        for f in range(n_actions):
            if by_move_live and (f == 0 or action_mask[drone, f]):
                found_row(endings[f], step - t - 1, target_dist_t, found[f])
        if together_live:
            found_row(endings[n_actions], step - t, target_dist_t, found[n_actions])
        anything = False
        for i in range(n_h):
            if not live[i]:
                continue
            done = True
            for f in range(n_actions if by_move[i] else 1):
                if f > 0 and not action_mask[drone, f]:
                    continue
                here = found[f] if by_move[i] else found[n_actions]
                if step == t + 1:
                    for a in range(n_actions):
                        if (by_move[i] and a != f) or (a > 0 and not action_mask[drone, a]):
                            continue
                        y = action_next[drone, a]
                        best[i, f, y] = met[i, y] + here[y]
                        collected[i, f] = max(collected[i, f], best[i, f, y])
                else:
                    nxt[:] = -np.inf
                    for x in range(n_nodes):
                        if best[i, f, x] == -np.inf:
                            continue
                        for a in range(n_actions):
                            if a > 0 and not action_mask[x, a]:
                                continue
                            y = action_next[x, a]
                            gain = best[i, f, x] + met[i, y] + here[y] - followed[i, x, a]
                            if gain > nxt[y]:
                                nxt[y] = gain
                    best[i, f, :] = nxt
                    collected[i, f] = nxt.max() + credited[i]
                for a in range(n_actions):  # the moves these walks bound
                    if (by_move[i] and a != f) or (a > 0 and not action_mask[drone, a]):
                        continue
                    if collected[i, f] < enough[i, a]:
                        done = False
            if done:  # horizon i cannot raise a bound: left
                live[i] = False
                counted[i] = False
            elif step + 1 >= horizons[i]:
                live[i] = False  # counted to its horizon
            anything |= live[i]
        if not anything:
            break
    for i in range(n_h):
        _by_move(collected[i], by_move[i], drone, action_mask)
    return counted, collected


@njit(cache=True)
def _by_move(collected, by_move, drone, action_mask):
    """What each move's walks collect, in place: its own, or all walks' (move 0's) for every
    move it has."""
    for a in range(collected.shape[0]):
        collected[a] = max(collected[a], 0.0)
    if not by_move:
        for a in range(1, collected.shape[0]):
            collected[a] = collected[0] if action_mask[drone, a] else 0.0


def walk_moves(steps: Steps, world: World) -> np.ndarray:
    """``[r, code, slot]``: the drone's legal move along the same edge as each responder step
    of the step table (-1: the drone has none), for :func:`walk_collections`."""
    n_nodes, n_actions = world.action_next.shape
    move_to = np.full((n_nodes, n_nodes), -1, dtype=np.int64)
    for a in range(n_actions - 1, -1, -1):  # the stay where a blocked move stays too
        legal = np.ones(n_nodes, dtype=bool) if a == 0 else world.action_mask[:, a]
        move_to[np.flatnonzero(legal), world.action_next[legal, a]] = a
    nodes = (np.arange(steps.prob.shape[1]) % n_nodes)[None, :, None]
    return np.ascontiguousarray(move_to[nodes, steps.node])
