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

Next to the responders the credit is large and the bound weak; once they have walked off, it
is close to a sweep's value, far above what a drone told the target would need (the other
leaf bound).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: walks are tabulated through every subset of the candidates up to this many of them
MAX_WALK_CANDIDATES = 16
#: where the bound counted to the step limit does not bite, it is counted to these shares of
#: the steps left too (the best of them holds)
NEARER_HORIZONS = (0.5,)


def walk_frontiers(target_dist_t: np.ndarray, candidate_dist: np.ndarray, limit: int,
                   node_images: np.ndarray, target_images: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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
    return (offsets, *(np.concatenate([part[i] for part in ordered]).astype(np.int64)
                       for i in range(3)))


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
def walk_collections(t, drone, w, off, codes, probs, horizon, by_move, action_next,
                     action_mask, target_dist_t, frontiers, steps, enough):
    """For each first move from ``drone`` after ``t`` steps, the most any one walk that
    begins with it collects by step ``horizon`` (at most the step limit; without
    ``by_move``, over any one walk, the same for every move). On each step a walk collects
    the most candidate weight a walk as long ending where it stands can have stood on
    (:func:`found_row` over ``frontiers``, :func:`walk_frontiers`' four arrays), and
    what meeting a responder there could save: the probability that a responder stands on
    the walk's node and did not on the step before (on the first step, whether or not it
    did), times the horizon less the meeting's step and the walk from there to the target
    (nothing at the target, where meeting is finding), summed over the responders. The move's
    bound is the horizon less what its walks collect. The belief is ``w`` and each
    responder's segments (``off[r]``, ``codes``, ``probs`` in the layout the search stores),
    predicted with the responders' steps as :func:`responder_steps` tabulates them
    (``steps``). Step by step, the walks collect more: once every move's best collects its
    ``enough``, the counting stops and returns False with what was collected so far (each
    at least that); True once counted to the horizon. A move the drone does not have is left
    at 0 (and not waited for)."""
    step_prob, step_code, step_node, step_move = steps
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
    offsets, masks, ends, lengths = frontiers
    # what each move's walks can have found, a row per step as the count reaches it (by
    # move, walks from the move's node, one step shorter)
    shift = 1 if by_move else 0
    n_found = n_actions if by_move else 1
    endings = np.zeros((n_found, n_targets, max(horizon - t - shift, 0)))
    found = np.zeros((n_found, n_nodes))
    for f in range(n_found):
        if not by_move:
            walk_endings(w, drone, offsets, masks, ends, lengths, endings[f])
        elif f == 0 or action_mask[drone, f]:
            walk_endings(w, action_next[drone, f], offsets, masks, ends, lengths, endings[f])
    for step in range(t + 1, horizon):  # every step the target may still be unfound after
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
        for f in range(n_found):  # (all moves' walks as move 0's)
            if f > 0 and not action_mask[drone, f]:
                continue
            found_row(endings[f], step - t - shift, target_dist_t, found[f])
            if step == t + 1:
                for a in range(n_actions):
                    if (by_move and a != f) or (a > 0 and not action_mask[drone, a]):
                        continue
                    y = action_next[drone, a]
                    best[f, y] = met[y] + found[f, y]
                    collected[f] = max(collected[f], best[f, y])
            else:
                nxt[:] = -np.inf
                for x in range(n_nodes):
                    if best[f, x] == -np.inf:
                        continue
                    for a in range(n_actions):
                        if a > 0 and not action_mask[x, a]:
                            continue
                        y = action_next[x, a]
                        gain = best[f, x] + met[y] + found[f, y] - followed[x, a]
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
    """What each move's walks collect: its own, or all walks' (move 0's) for every move it
    has."""
    by_moves = np.maximum(collected, 0.0)
    if not by_move:
        for a in range(1, by_moves.shape[0]):
            by_moves[a] = by_moves[0] if action_mask[drone, a] else 0.0
    return by_moves


def responder_steps(state_steps: tuple[np.ndarray, np.ndarray, np.ndarray],
                    action_next: np.ndarray, action_mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each responder's step from each of its state codes, flat for :func:`walk_collections`:
    the filter model's ``state_steps`` (``[r, code, slot]`` the step's probability, the next
    state's code and node, the steps that can happen first) and the drone's legal move along
    the same edge (-1: the drone has none)."""
    step_prob, step_code, step_node = state_steps
    n_nodes, n_actions = action_next.shape
    move_to = np.full((n_nodes, n_nodes), -1, dtype=np.int64)
    for a in range(n_actions - 1, -1, -1):  # the stay where a blocked move stays too
        legal = np.ones(n_nodes, dtype=bool) if a == 0 else action_mask[:, a].astype(bool)
        move_to[np.flatnonzero(legal), action_next[legal, a]] = a
    nodes = (np.arange(step_prob.shape[1]) % n_nodes)[None, :, None]
    return step_prob, step_code, step_node, move_to[nodes, step_node]
