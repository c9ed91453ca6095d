"""The compiled inner loop of the ``watch`` planner: the exact value of walking a fixed path
and stopping to tour, over every observation the path can bring.

The belief is the exact filter's: target weights ``w`` and, per responder, a factor of state
codes and probabilities per target (responder state ``c = (b * M + m) * N + i``, as in
:mod:`planners.beliefs.kernels`). A walk ends at the first step on which the drone sees
anything (a responder or the target): the drone then tours from its posterior (or walks to the
target it saw). While it sees nothing the belief is carried forward exactly, conditioned on
seeing nothing, and the value of stopping to tour is known at every step; the path is worth
its best stopping step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.exact.values.tour_value import tour_charge
from planners.model.predict import predict_segment


@njit(cache=True)
def _predict_unseen(offsets, codes, probs, active, steps, r, n_nodes, detect, view_pos,
                    n_views, scratch, seen_mass, frozen, floor, last_dist, budget,
                    out_offsets, out_codes, out_probs, touched):
    """Responder ``r``'s factor one step on, its mass not seen kept (unnormalised: each
    target's states hold what is left of its probability); ``seen_mass[k, v]`` receives the
    mass seen at the drone's ``v``-th view node (``view_pos[j]``: that position of node ``j``,
    -1 out of view; ``detect[j]``: the chance of seeing a responder there). States that can
    no longer be seen are not moved on: their mass joins ``frozen[k]``. Those are the states at
    nodes more than ``budget`` steps from the path's last cell (``last_dist[i]``: node ``i``'s
    distance, -1 beyond the search), which is exact, and those under ``floor`` times their
    target's mass, which changes the value by less than ``floor`` times the states dropped. (The
    states moved on are gathered at the front of their segment, in their order: the factor is
    the walk's own copy.)

    The factor one step on goes to ``out_offsets``, ``out_codes`` and ``out_probs`` (each
    target's states in the order first reached; room for every slot of every state), and
    their count is returned; ``touched`` is scratch as long."""
    n_targets = offsets.shape[0] - 1
    n_out = 0
    for k in range(n_targets):
        out_offsets[k] = n_out
        for v in range(n_views):
            seen_mass[k, v] = 0.0
        if not active[k]:
            continue
        total = frozen[k]
        for e in range(offsets[k], offsets[k + 1]):
            total += probs[e]
        moved = offsets[k]
        for e in range(offsets[k], offsets[k + 1]):
            p = probs[e]
            i = codes[e] % n_nodes
            if p < floor * total or last_dist[i] < 0 or last_dist[i] > budget:
                frozen[k] += p
                continue
            codes[moved] = codes[e]
            probs[moved] = p
            moved += 1
        count = predict_segment(steps, r, codes, probs, offsets[k], moved, True, -1, detect,
                                True, view_pos, seen_mass[k], scratch, touched, 0)
        for e in range(count):
            nc = touched[e]
            out_codes[n_out] = nc
            out_probs[n_out] = scratch[nc]
            n_out += 1
            scratch[nc] = 0.0
    out_offsets[n_targets] = n_out
    return n_out


@njit(cache=True)
def path_value(w0, offsets0, codes0, probs0, model, path, steps_taken, limit, failure_penalty,
               floor, last_dist, scratch, view_pos, detect, events, merged, max_outcomes,
               cutoff):
    """The expected cost of walking ``path`` (the drone's node after each step) and then
    touring, for the best stopping step: returns that cost and the step (1..len(path)).

    With a finite ``cutoff`` the walk is followed only while a later step could still stop
    below both it and the best stop so far (each state unseen still has its target's walk to
    go): the cost and step are exact where the cost is below ``cutoff``, and the cost is at
    least ``cutoff`` elsewhere. ``events`` then ends where the walk was left, its last entry
    the probability that nothing was seen by then. Planning needs no more, and most walks
    are left early (``inf``: followed to the end).

    Responder ``r``'s factor is ``codes0/probs0[offsets0[r, k]:offsets0[r, k + 1]]`` for
    target ``k``; its steps are the model's (:class:`planners.model.Model`), and the drone's
    view after step ``t`` is the sensor's from ``path[t]`` (``model.reach``); ``last_dist``
    holds each node's distance from the path's last cell (-1: farther than the path is
    long). States that can no longer be seen are not moved on (see
    :func:`_predict_unseen`). ``scratch`` (zeros, one responder's state space), ``view_pos``
    (-1 for every node) and ``detect`` (0 for every node) are returned as they came.
    ``events[t]`` receives the probability that the walk ends on step ``t + 1`` (the drone
    sees something first then) and ``events[len(path)]`` that it sees nothing.

    A step's sightings are valued one by one, each by the tour from its posterior, while
    they number at most ``max_outcomes`` (each responder unseen or seen at each node in
    view). Beyond, as a camera's view over a team brings, the sightings of one responder
    alone still are, and those of two or more at once are toured as one outcome: the tour of
    a mixture costs at least the mixture of its parts' tours, so the value is an upper bound,
    above the exact one by at most the probability of those sightings (``merged[t]`` on step
    ``t + 1``, 0 when exact) times the failure cost, ``limit + failure_penalty``.
    """
    world, steps = model.world, model.steps
    n_nodes, target_index, target_dist = world.n_nodes, world.target_index, world.target_dist
    cand_dist = world.candidate_dist
    reach = model.reach
    sensor_range = reach.hops
    n_resp = offsets0.shape[0]
    n_targets = w0.shape[0]
    w = w0.copy()
    n_slots = steps.prob.shape[2]
    factor_offsets = [offsets0[r].copy() for r in range(n_resp)]
    factor_codes = [codes0[:1].copy() for r in range(n_resp)]
    factor_probs = [probs0[:1].copy() for r in range(n_resp)]
    for r in range(n_resp):  # each responder's factor, with offsets from 0
        lo = offsets0[r, 0]
        hi = offsets0[r, n_targets]
        factor_codes[r] = codes0[lo:hi].copy()
        factor_probs[r] = probs0[lo:hi].copy()
        factor_offsets[r] -= lo
    # each factor one step on is written to its spare, which then swaps with it (the spares
    # grow as the factors do, so that a walk allocates a few times, not every step)
    spare_offsets = [offsets0[r].copy() for r in range(n_resp)]
    spare_codes = [np.empty(factor_offsets[r][n_targets] * n_slots, dtype=np.int64)
                   for r in range(n_resp)]
    spare_probs = [np.empty(spare_codes[r].shape[0]) for r in range(n_resp)]
    touched = np.empty(max([spare_codes[r].shape[0] for r in range(n_resp)]), dtype=np.int64)
    order = np.empty(n_targets, dtype=np.int64)
    max_views = 0
    for t in range(path.shape[0]):
        max_views = max(max_views, reach.start[path[t] + 1] - reach.start[path[t]])
    seen_mass = np.zeros((n_resp, n_targets, max_views))
    z_unseen = np.zeros((n_resp, n_targets))
    frozen = np.zeros((n_resp, n_targets))
    mass = np.ones((n_resp, n_targets))  # each factor's probability left, per target
    detected = np.zeros(n_targets)
    u = np.zeros(n_targets)
    choice = np.zeros(n_resp, dtype=np.int64)
    quiet = 1.0  # P(nothing seen so far)
    ended = 0.0  # expected cost of the walks that ended on a sighting, times their probability
    best = np.inf
    best_step = 0
    events[:] = 0.0
    for t in range(path.shape[0]):
        drone = path[t]
        now = steps_taken + t + 1
        lo = reach.start[drone]
        n_views = reach.start[drone + 1] - lo
        for v in range(n_views):
            view_pos[reach.nodes[lo + v]] = v
            detect[reach.nodes[lo + v]] = reach.detect[lo + v]
        active = w > 0
        for r in range(n_resp):
            room = factor_offsets[r][n_targets] * n_slots  # (offsets from 0)
            if spare_codes[r].shape[0] < room:
                spare_codes[r] = np.empty(2 * room, dtype=np.int64)
                spare_probs[r] = np.empty(2 * room)
            if touched.shape[0] < room:
                touched = np.empty(2 * room, dtype=np.int64)
            _predict_unseen(
                factor_offsets[r], factor_codes[r], factor_probs[r], active, steps, r, n_nodes,
                detect, view_pos, n_views, scratch, seen_mass[r], frozen[r], floor,
                last_dist, path.shape[0] - t + sensor_range, spare_offsets[r], spare_codes[r],
                spare_probs[r], touched)
            factor_offsets[r], spare_offsets[r] = spare_offsets[r], factor_offsets[r]
            factor_codes[r], spare_codes[r] = spare_codes[r], factor_codes[r]
            factor_probs[r], spare_probs[r] = spare_probs[r], factor_probs[r]
            off, prb = factor_offsets[r], factor_probs[r]
            for k in range(n_targets):  # as probabilities given the target, so far unseen
                if not active[k]:
                    continue
                left = frozen[r, k]
                for e in range(off[k], off[k + 1]):
                    left += prb[e]
                z_unseen[r, k] = left / mass[r, k]
                for v in range(n_views):
                    seen_mass[r, k, v] /= mass[r, k]
                mass[r, k] = left
        for k in range(n_targets):  # the chance of confirming each candidate
            v = view_pos[target_index[k]]
            detected[k] = reach.confirm[lo + v] if v >= 0 else 0.0
        for v in range(n_views):
            view_pos[reach.nodes[lo + v]] = -1
            detect[reach.nodes[lo + v]] = 0.0
        step_cost = 0.0
        for k in range(n_targets):  # the target seen: walk to it
            if w[k] > 0 and detected[k] > 0:
                arrival = now + target_dist[k, drone]
                charged = arrival if arrival <= limit else limit + failure_penalty
                step_cost += w[k] * detected[k] * charged
        # a responder seen (any sighting but "none"): tour from the posterior
        merged[t] = 0.0
        one_by_one = False  # (n_views + 1) ** n_resp, counted without overflowing
        count = 1
        for _ in range(n_resp):
            count *= n_views + 1
            if count > max_outcomes:
                one_by_one = True
                break
        if one_by_one:
            for r in range(n_resp):  # responder r seen at its v-th view node, no other
                for v in range(n_views):
                    total = 0.0
                    for k in range(n_targets):
                        value = w[k] * (1.0 - detected[k]) * seen_mass[r, k, v]
                        for q in range(n_resp):
                            if q != r:
                                value *= z_unseen[q, k]
                        u[k] = value
                        total += value
                    if total > 0.0:
                        _, cost, _ = tour_charge(u, target_dist[:, drone], cand_dist, now,
                                                 limit, failure_penalty, order)
                        step_cost += total * cost
            total = 0.0  # two or more seen at once: one outcome
            for k in range(n_targets):
                everything, nobody, alone = 1.0, 1.0, 0.0
                for q in range(n_resp):
                    seen_q = 0.0
                    for v in range(n_views):
                        seen_q += seen_mass[q, k, v]
                    everything *= z_unseen[q, k] + seen_q
                    nobody *= z_unseen[q, k]
                    only = seen_q
                    for q2 in range(n_resp):
                        if q2 != q:
                            only *= z_unseen[q2, k]
                    alone += only
                u[k] = w[k] * (1.0 - detected[k]) * max(0.0, everything - nobody - alone)
                total += u[k]
            if total > 0.0:
                _, cost, _ = tour_charge(u, target_dist[:, drone], cand_dist, now, limit,
                                         failure_penalty, order)
                step_cost += total * cost
                merged[t] = quiet * total
        for r in range(n_resp):
            choice[r] = 0
        while not one_by_one:
            r = 0
            while r < n_resp:  # next combination: per responder, unseen (0) or view v + 1
                choice[r] += 1
                if choice[r] <= n_views:
                    break
                choice[r] = 0
                r += 1
            if r == n_resp:
                break
            total = 0.0
            for k in range(n_targets):
                value = w[k] * (1.0 - detected[k])
                for q in range(n_resp):
                    value *= z_unseen[q, k] if choice[q] == 0 else seen_mass[q, k, choice[q] - 1]
                u[k] = value
                total += value
            if total > 0.0:
                _, cost, _ = tour_charge(u, target_dist[:, drone], cand_dist, now, limit,
                                         failure_penalty, order)
                step_cost += total * cost
        ended += quiet * step_cost
        total = 0.0
        for k in range(n_targets):  # nothing seen: the belief goes on
            value = w[k] * (1.0 - detected[k])
            for q in range(n_resp):
                value *= z_unseen[q, k]
            w[k] = value
            total += value
        events[t] = quiet * (1.0 - total)
        quiet *= total
        events[path.shape[0]] = quiet
        if quiet <= 0.0:
            if ended < best:
                best, best_step = ended, t + 1
            break
        for k in range(n_targets):
            w[k] /= total
        _, cost, _ = tour_charge(w, target_dist[:, drone], cand_dist, now, limit,
                                 failure_penalty, order)
        stop = ended + quiet * cost
        if stop < best:
            best, best_step = stop, t + 1
        if cutoff < np.inf:
            rest = 0.0  # the least any later stop can charge the states still unseen
            for k in range(n_targets):
                if w[k] > 0:
                    rest += w[k] * min(now + max(target_dist[k, drone], 1),
                                       limit + failure_penalty)
            if ended + quiet * rest > min(best, cutoff):
                break
    return best, best_step


@njit(cache=True)
def _bounded_bfs(neighbors, source, radius, dist, visited):
    """Hop distances from ``source`` up to ``radius`` into ``dist`` (which must hold -1
    everywhere); ``visited`` receives the nodes reached, nearest first. Returns their count
    (reset ``dist`` at those nodes to use it again)."""
    dist[source] = 0
    visited[0] = source
    count = 1
    head = 0
    while head < count:
        node = visited[head]
        head += 1
        if dist[node] >= radius:
            continue
        for slot in range(neighbors.shape[1]):
            nxt = neighbors[node, slot]
            if nxt >= 0 and dist[nxt] < 0:
                dist[nxt] = dist[node] + 1
                visited[count] = nxt
                count += 1
    return count


@njit(cache=True)
def walks_value(w, offsets, codes, probs, model, neighbors, drone, dist_drone, cells, waits,
                steps_left, steps_taken, limit, failure_penalty, floor, scratch, view_pos,
                detect, dist_buffer, visited, max_outcomes, cutoff):
    """Every walk's value (:func:`path_value`) and best stopping step: the walk to
    ``cells[p]`` from the drone's node ``drone`` along the shortest path whose every move is
    the first closer one in move order (as the drone's policies walk; ``neighbors`` is in
    move order, ``dist_drone`` each node's distance from the drone), then waiting there,
    ``waits[p]`` steps beyond the first at most, ``steps_left`` in all at most. A cell the drone
    cannot reach in time is worth ``inf``. ``dist_buffer`` (-1 for every node) and
    ``visited`` (a node's worth) are scratch, returned as they came. A walk that cannot cost
    less than ``cutoff`` or than a walk before it is valued only as far as it shows that
    (:func:`path_value`): each value is exact where it is below those, and at least the
    least of them elsewhere, so the best walk and its stop are exact (``inf``: every walk
    exact)."""
    reach = model.reach
    values = np.full(cells.shape[0], np.inf)
    stops = np.zeros(cells.shape[0], dtype=np.int64)
    for p in range(cells.shape[0]):
        cell = cells[p]
        d = dist_drone[cell]
        if d < 0 or d >= steps_left:
            continue
        length = min(steps_left, max(d, 1) + waits[p])
        count = _bounded_bfs(neighbors, cell, length + reach.hops, dist_buffer, visited)
        path = np.full(length, cell, dtype=np.int64)
        node = drone
        for t in range(d):  # the first move in move order that gets closer, as the drone's
            for slot in range(neighbors.shape[1]):
                nxt = neighbors[node, slot]
                if nxt >= 0 and 0 <= dist_buffer[nxt] < dist_buffer[node]:
                    node = nxt
                    break
            path[t] = node
        values[p], stops[p] = path_value(
            w, offsets, codes, probs, model, path, steps_taken, limit, failure_penalty, floor,
            dist_buffer, scratch, view_pos, detect, np.empty(length + 1), np.empty(length),
            max_outcomes, cutoff)
        cutoff = min(cutoff, values[p])
        for e in range(count):
            dist_buffer[visited[e]] = -1
    return values, stops
