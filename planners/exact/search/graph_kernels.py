"""Compiled kernels of the bound search over the drone's exact beliefs: a graph of belief
nodes held in flat arrays, grown by expanding a node (every legal move, every observation it
can bring) and tightened by backing bounds up from children. Plain arrays in, plain arrays
out, read by field name; :mod:`planners.exact.search.graph_arrays` holds and grows the arrays, and
:mod:`planners.exact.search.compiled_solver` drives the kernels and reads the result.

A child is kept lazily, as its parent's outcome row: probability and the bounds of a leaf
(which need only its target weights; as a node it may get a higher lower bound, the
co-location bound of :mod:`planners.exact.search.colocation_bound`, which needs its states). It
becomes a node (its responders' states computed again from the parent's, stored, and looked
up in the hash table, so that equal beliefs reached by different histories are one node)
only when a search goes into it. Most children are never entered, so the graph holds beliefs
only for the nodes searched.

The problem is a :class:`~planners.exact.search.compiled_solver.SolverProblem` (the episode's
compiled model, the step limit, the symmetries and the co-location bound's tables), the
graph a :class:`~planners.exact.search.graph_arrays.SearchGraph` of arrays the kernels fill;
both are read by field name:

- ``node_int[n]``: the columns named below (time, drone node, first action row or -1 when not
  expanded, action rows, best move, the tour's first move, hash, the trials gone through it),
  then each responder's first row in the state arena;
- ``node_real[n]``: lower bound, upper bound, success probability of the upper bound's policy,
  the best tour's cost and success, the lower bound it had as a leaf (which its children's,
  backed up, may not reach: theirs are a leaf's plain bounds until they are nodes), then each
  move's own lower bound (the co-location bound of the walks that begin with it; -inf where
  there is none);
- ``node_w[n]``: the target weights; ``node_off[n, r]``: responder ``r``'s segment offsets;
- ``state_code``, ``state_prob``: the state arena (stored nodes' factors, one after another);
- ``act_int[a]``: move, first outcome row, outcome rows; ``act_real[a]``: the expected cost
  and success of the outcomes that end the episode (target seen, or the step limit), and the
  move's own lower bound (its node's);
- ``out_child``, ``out_real``: the outcomes that go on: their node (-1: not yet one), and
  probability, lower and upper bound, success (the leaf's, until it is a node);
- ``table``: open-addressing hash table of node ids + 1 (0: empty); ``counts``: nodes,
  states, action rows, outcome rows in use.

A belief is stored canonically: a responder's segment is empty where the target's weight is
0, so that equal beliefs are equal arrays, and it is stored as its image of least hash under
the scenario's symmetries (the problem's ``sym_nodes`` and ``sym_targets``: per symmetry, each
node's and each candidate's image), so that mirror images are one node. Two beliefs are the
same node when
time, drone node, offsets and codes are equal and every probability agrees within
:data:`SAME_PROBABILITY`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.beliefs.kernels import decode_state, sort_in_place, target_likelihood
from planners.exact.search.colocation_bound import (
    DROPPED_MASS,
    NEARER_HORIZONS,
    walk_collections,
)
from planners.exact.values.tour_value import tour_charge
from planners.model.predict import predict_segment, responder_likelihood

#: probabilities that differ by no more than this are one (sums in another order)
SAME_PROBABILITY = 1e-12
#: the scale at which probabilities are rounded for hashing
HASH_SCALE = 1e12

# kernel statuses
CLOSED, WORKING, NODES_FULL, STATES_FULL, ACTIONS_FULL, OUTCOMES_FULL = 0, 1, 2, 3, 4, 5

# columns of node_int and node_real
T, DRONE, FIRST_ACT, N_ACT, BEST, TOUR_MOVE, HASH, VISITS, SEG = 0, 1, 2, 3, 4, 5, 6, 7, 8
LOWER, UPPER, SUCCESS, TOUR_COST, TOUR_SUCCESS, LEAF_LOWER = 0, 1, 2, 3, 4, 5
#: node_real's first column of the co-location bound of each first move (one per move)
MOVE_LOWER = 6
# columns of out_real
PROB = 0


@njit(cache=True)
def _mix(h, x):
    """One word into a 64-bit FNV-style hash."""
    h ^= x
    h *= 1099511628211
    h ^= h >> 29
    return h


@njit(cache=True)
def belief_hash(t, drone, w, off, codes, probs):
    """The hash of a canonical belief: ``off[r]`` delimits responder ``r``'s states in
    ``codes``/``probs`` (its segments, offsets from 0 within it, then by target)."""
    h = np.int64(-3750763034362895579)
    h = _mix(h, np.int64(t))
    h = _mix(h, np.int64(drone))
    for k in range(w.shape[0]):
        h = _mix(h, np.int64(np.round(w[k] * HASH_SCALE)))
    for r in range(off.shape[0]):
        for k in range(off.shape[1]):
            h = _mix(h, off[r, k])
    for e in range(codes.shape[0]):
        h = _mix(h, codes[e])
        h = _mix(h, np.int64(np.round(probs[e] * HASH_SCALE)))
    return h


@njit(cache=True)
def _same(graph, n, t, drone, w, off, codes, probs):
    """Whether stored node ``n`` holds this belief."""
    node_int, node_w, node_off = graph.node_int, graph.node_w, graph.node_off
    state_code, state_prob = graph.state_code, graph.state_prob
    if node_int[n, T] != t or node_int[n, DRONE] != drone:
        return False
    for k in range(w.shape[0]):
        if abs(node_w[n, k] - w[k]) > SAME_PROBABILITY:
            return False
    e = 0
    for r in range(off.shape[0]):
        for k in range(off.shape[1]):
            if node_off[n, r, k] != off[r, k]:
                return False
        start = node_int[n, SEG + r]
        for j in range(off[r, off.shape[1] - 1]):
            if state_code[start + j] != codes[e] or \
                    abs(state_prob[start + j] - probs[e]) > SAME_PROBABILITY:
                return False
            e += 1
    return True


@njit(cache=True)
def find_node(graph, t, drone, w, off, codes, probs, h):
    """The stored node holding this belief (hash ``h``), or -1, and the table slot where it
    is or would go."""
    table = graph.table
    mask = table.shape[0] - 1
    slot = h & mask
    while table[slot] != 0:
        n = table[slot] - 1
        if graph.node_int[n, HASH] == h and _same(graph, n, t, drone, w, off, codes, probs):
            return n, slot
        slot = (slot + 1) & mask
    return -1, slot


@njit(cache=True)
def rehash(graph):
    """Refill the hash table (after it was replaced by a larger one) with the nodes."""
    node_int, table, counts = graph.node_int, graph.table, graph.counts
    table[:] = 0
    mask = table.shape[0] - 1
    for n in range(counts[0]):
        slot = node_int[n, HASH] & mask
        while table[slot] != 0:
            slot = (slot + 1) & mask
        table[slot] = n + 1


@njit(cache=True)
def leaf_bounds(problem, t, drone, w, order):
    """A belief's bounds before it is expanded: below, every target found by a shortest path
    (the drone told the target); above, the best candidate tour (a policy the drone can
    follow); at the step limit, the limit. Returns lower, upper (the tour's cost), the tour's
    success and first move."""
    limit = problem.limit
    if t >= limit:
        return float(limit), float(limit), 0.0, 0
    world = problem.model.world
    target_dist_t, candidate_dist, next_hop = problem.target_dist_t, world.candidate_dist, \
        world.next_hop
    lower = 0.0
    for k in range(w.shape[0]):
        if w[k] > 0:
            lower += w[k] * min(t + target_dist_t[drone, k], limit)
    n, cost, success = tour_charge(w, target_dist_t[drone], candidate_dist, t, limit, 0.0,
                                   order)
    first = next_hop[order[0], drone] if n > 0 else 0
    return min(lower, cost), cost, success, first


@njit(cache=True)
def raised_leaf_lower(problem, t, drone, w, off, codes, probs, lower, upper, move_lower):
    """A leaf's lower bound ``lower`` raised to the co-location bound (see
    :mod:`planners.exact.search.colocation_bound`) where the problem has it, for a belief as
    the graph stores it; at most ``upper``. ``move_lower[a]`` gets the bound of the walks
    that begin with move ``a`` (-inf where none was counted): the node's bound is the least
    of them, and each bounds its move's value. Counted to the step limit by move and to each
    nearer horizon with all moves' walks at once, in one count that shares the responders'
    prediction (the best of them holds)."""
    move_lower[:] = -np.inf
    limit = problem.limit
    if not problem.colocation or t >= limit:
        return lower
    n_h = 1 + len(NEARER_HORIZONS)
    horizons = np.empty(n_h, dtype=np.int64)
    by_move = np.zeros(n_h, dtype=np.bool_)
    horizons[0], by_move[0] = limit, True
    for i in range(1, n_h):
        horizons[i] = t + 1 + int(NEARER_HORIZONS[i - 1] * (limit - t - 1))
    least = _colocation_to(problem, t, drone, w, off, codes, probs, lower, horizons, by_move,
                           move_lower)
    return min(max(lower, least), upper)


@njit(cache=True)
def _colocation_to(problem, t, drone, w, off, codes, probs, lower, horizons, by_move,
                   move_lower):
    """The co-location bound counted to each of ``horizons`` in one count (by each first
    move's walks, or all moves' at once), each move's raising ``move_lower[a]`` where
    higher; returns the best over the horizons of the least over the moves (-inf: none
    counted, for none could raise ``lower``)."""
    action_mask = problem.model.world.action_mask
    n_actions = action_mask.shape[1]
    n_h = horizons.shape[0]
    # counted step by step, each horizon's walks stop once each takes its move's bound to
    # ``lower``
    enough = np.full((n_h, n_actions), np.inf)
    for i in range(n_h):
        for a in range(n_actions):
            if a == 0 or action_mask[drone, a]:
                enough[i, a] = horizons[i] - lower
    counted, collected = walk_collections(t, drone, w, off, codes, probs, horizons,
                                          by_move, problem.model, problem.target_dist_t,
                                          problem.frontiers, problem.walk_moves, enough,
                                          DROPPED_MASS)
    best = -np.inf
    for i in range(n_h):
        if not counted[i]:
            continue
        least = np.inf
        for a in range(n_actions):
            if enough[i, a] < np.inf:
                move_lower[a] = max(move_lower[a], horizons[i] - collected[i, a])
                least = min(least, move_lower[a])
        best = max(best, least)
    return best


@njit(cache=True)
def mirror_belief(problem, g, w, off, codes, probs, w_out, off_out, codes_out, probs_out):
    """The belief's image under the scenario's symmetry ``g`` (a row of ``problem``'s
    symmetry maps): target ``k``'s weight and segment become target ``g(k)``'s, every state's
    believed target and node theirs under ``g``, each segment sorted again."""
    n_nodes = problem.model.world.n_nodes
    node_map, target_map = problem.sym_nodes[g], problem.sym_targets[g]
    n_modes = problem.model.steps.n_modes
    n_targets = w.shape[0]
    for k in range(n_targets):
        w_out[target_map[k]] = w[k]
    start = 0  # responder r's first state
    for r in range(off.shape[0]):
        for k in range(n_targets):  # the image's segment lengths, then its offsets
            off_out[r, target_map[k] + 1] = off[r, k + 1] - off[r, k]
        off_out[r, 0] = 0
        for k in range(n_targets):
            off_out[r, k + 1] += off_out[r, k]
        for k in range(n_targets):
            lo = start + off_out[r, target_map[k]]
            for e in range(off[r, k], off[r, k + 1]):
                b, m, i = decode_state(codes[start + e], n_nodes, n_modes[r])
                codes_out[lo + e - off[r, k]] = (target_map[b] * n_modes[r] + m) * n_nodes + \
                    node_map[i]
                probs_out[lo + e - off[r, k]] = probs[start + e]
        for k in range(n_targets):
            lo, hi = start + off_out[r, k], start + off_out[r, k + 1]
            order = np.argsort(codes_out[lo:hi])
            sorted_codes = codes_out[lo:hi][order]
            sorted_probs = probs_out[lo:hi][order]
            codes_out[lo:hi] = sorted_codes
            probs_out[lo:hi] = sorted_probs
        start += off[r, n_targets]
    return node_map


@njit(cache=True)
def canonicalize(problem, t, drone, w, off, codes, probs):
    """The belief as the graph stores it: its image of least hash under the scenario's
    symmetries (the first of them; symmetry 0 is the identity), written over the arguments.
    Equal beliefs, and a belief and its images, thus become one node, whose value they share.
    Returns the symmetry, the image's drone node and its hash."""
    n_symmetries = problem.sym_nodes.shape[0]
    best, best_drone, best_hash = 0, drone, belief_hash(t, drone, w, off, codes, probs)
    if n_symmetries == 1:
        return best, best_drone, best_hash
    w_g, off_g = np.empty_like(w), np.empty_like(off)  # the image being tried
    codes_g, probs_g = np.empty_like(codes), np.empty_like(probs)
    w_b, off_b = np.empty_like(w), np.empty_like(off)  # the least so far
    codes_b, probs_b = np.empty_like(codes), np.empty_like(probs)
    for g in range(1, n_symmetries):
        node_map = mirror_belief(problem, g, w, off, codes, probs, w_g, off_g, codes_g,
                                 probs_g)
        h = belief_hash(t, node_map[drone], w_g, off_g, codes_g, probs_g)
        if h < best_hash:
            best, best_drone, best_hash = g, node_map[drone], h
            w_g, w_b = w_b, w_g
            off_g, off_b = off_b, off_g
            codes_g, codes_b = codes_b, codes_g
            probs_g, probs_b = probs_b, probs_g
    if best != 0:
        w[:] = w_b
        off[:] = off_b
        codes[:] = codes_b
        probs[:] = probs_b
    return best, best_drone, best_hash


@njit(cache=True)
def add_node(problem, graph, t, drone, w, off, codes, probs):
    """The node of this belief (``codes``/``probs`` may be at the state arena's end already):
    found, or added with the bounds of a leaf (a belief at the step limit is exact), as
    :func:`canonicalize` writes it over the arguments. Returns its id, or -(status) when an
    array is full."""
    node_int, node_real, node_w, node_off = graph.node_int, graph.node_real, graph.node_w, \
        graph.node_off
    state_code, state_prob = graph.state_code, graph.state_prob
    table, counts = graph.table, graph.counts
    _, drone, h = canonicalize(problem, t, drone, w, off, codes, probs)
    n, slot = find_node(graph, t, drone, w, off, codes, probs, h)
    if n >= 0:
        return n
    n = counts[0]
    if n >= node_int.shape[0] or 2 * (n + 1) > table.shape[0]:
        return -NODES_FULL
    if counts[1] + codes.shape[0] > state_code.shape[0]:
        return -STATES_FULL
    node_int[n, T] = t
    node_int[n, DRONE] = drone
    node_int[n, FIRST_ACT] = -1
    node_int[n, N_ACT] = 0
    node_int[n, HASH] = h
    node_int[n, VISITS] = 0
    node_w[n] = w
    node_off[n] = off
    e = counts[1]
    for r in range(off.shape[0]):
        node_int[n, SEG + r] = e
        e += off[r, off.shape[1] - 1]
    state_code[counts[1]:e] = codes  # a no-op where the caller wrote them in place
    state_prob[counts[1]:e] = probs
    counts[1] = e
    lower, cost, success, first = leaf_bounds(problem, t, drone, w,
                                              np.empty(w.shape[0], dtype=np.int64))
    node_int[n, BEST] = first
    node_int[n, TOUR_MOVE] = first
    lower = raised_leaf_lower(problem, t, drone, w, off, codes, probs, lower, cost,
                              node_real[n, MOVE_LOWER:])
    node_real[n, LOWER] = lower
    node_real[n, LEAF_LOWER] = lower
    node_real[n, UPPER] = cost
    node_real[n, SUCCESS] = success
    node_real[n, TOUR_COST] = cost
    node_real[n, TOUR_SUCCESS] = success
    table[slot] = n + 1
    counts[0] = n + 1
    return n


@njit(cache=True)
def predict_factor(offsets, codes, probs, weights, steps, r, scratch):
    """Responder ``r``'s factor predicted one step by the step table ``steps``; targets
    without weight are skipped. ``scratch`` is a zeroed buffer of one responder's codes,
    returned zeroed. Returns the predicted states of target ``k`` as ``codes[off[k]:off[k +
    1]]`` (sorted) with their probabilities. The prediction does not depend on the drone's
    move, so a node's moves share it. (The filter's ``predict_observe`` does prediction and
    one observation in one pass; a move's every view from one prediction is cheaper here.)"""
    n_targets = offsets.shape[0] - 1
    n_slots = steps.prob.shape[2]
    touched = np.empty(codes.shape[0] * n_slots, dtype=np.int64)
    pred_off = np.zeros(n_targets + 1, dtype=np.int64)
    pred_mass = np.empty(codes.shape[0] * n_slots)
    no_view = np.empty(0, dtype=np.int64)
    no_view_chance = np.empty(0)
    count = 0
    for k in range(n_targets):
        pred_off[k] = count
        if not weights[k] > 0:
            continue
        first = count
        count = predict_segment(steps, r, codes, probs, offsets[k], offsets[k + 1], False, -1,
                                no_view_chance, False, no_view, pred_mass, scratch, touched,
                                count)
        sort_in_place(touched, first, count)
        for e in range(first, count):
            pred_mass[e] = scratch[touched[e]]
            scratch[touched[e]] = 0.0
    pred_off[n_targets] = count
    return pred_off, touched[:count], pred_mass[:count]


@njit(cache=True)
def view_likelihoods(pred_off, pred_codes, pred_mass, n_nodes, view_nodes, detect):
    """How likely each thing the drone may see of a responder is, given its predicted factor
    and the target: ``z[v, k]`` for view 0 unseen and view ``v`` seen at
    ``view_nodes[v - 1]`` (0: impossible); ``detect[j]`` is the chance of seeing node ``j``."""
    n_targets = pred_off.shape[0] - 1
    n_views = 1 + view_nodes.shape[0]
    z = np.zeros((n_views, n_targets))
    for v in range(n_views):
        seen = -1 if v == 0 else view_nodes[v - 1]
        for k in range(n_targets):
            total = 0.0
            for e in range(pred_off[k], pred_off[k + 1]):
                j = pred_codes[e] % n_nodes
                total += pred_mass[e] * responder_likelihood(j, seen, detect[j])
            z[v, k] = total
    return z


@njit(cache=True)
def predict_node(problem, graph, n, scratch):
    """Each responder's factor of stored node ``n`` predicted one step (see
    :func:`predict_factor`): a list of (offsets, codes, probabilities)."""
    steps = problem.model.steps
    node_int, node_w, node_off = graph.node_int, graph.node_w, graph.node_off
    state_code, state_prob = graph.state_code, graph.state_prob
    n_targets = node_w.shape[1]
    predicted = []
    for r in range(node_off.shape[1]):
        start = node_int[n, SEG + r]
        size = node_off[n, r, n_targets]
        predicted.append(predict_factor(node_off[n, r], state_code[start:start + size],
                                        state_prob[start:start + size], node_w[n], steps, r,
                                        scratch))
    return predicted


@njit(cache=True)
def views_of_move(problem, predicted, d2, view):
    """Each predicted factor's view likelihoods from ``d2`` (see :func:`view_likelihoods`),
    and the number of views; ``view[0]`` (``view[1]``) is set to the chance of seeing a
    responder (confirming the survivor) at each node from ``d2`` (the caller clears it)."""
    n_nodes = problem.model.world.n_nodes
    reach = problem.model.reach
    lo, hi = reach.start[d2], reach.start[d2 + 1]
    view_nodes = reach.nodes[lo:hi]
    for j in range(lo, hi):
        view[0, reach.nodes[j]] = reach.detect[j]
        view[1, reach.nodes[j]] = reach.confirm[j]
    zs = []
    for pred_off, pred_codes, pred_mass in predicted:
        zs.append(view_likelihoods(pred_off, pred_codes, pred_mass, n_nodes, view_nodes,
                                   view[0]))
    return zs, 1 + hi - lo


@njit(cache=True)
def write_child(problem, graph, predicted, zs, d2, view, combo, n_views, child_w,
                child_off):
    """The states of the child seen from ``d2`` as view combination ``combo`` (responder
    ``r``'s view is its digit base ``n_views``): the predicted factors weighted by what is
    seen and normalised per target, written at the arena's end with their offsets into
    ``child_off``. Returns the end row, or -1 when the arena is full."""
    n_nodes = problem.model.world.n_nodes
    ball_start, ball_nodes = problem.model.reach.start, problem.model.reach.nodes
    detect = view[0]
    state_code, state_prob, counts = graph.state_code, graph.state_prob, graph.counts
    n_targets = child_w.shape[0]
    e = counts[1]
    rest = combo
    for r in range(len(predicted)):
        v = rest % n_views
        rest //= n_views
        seen = -1 if v == 0 else ball_nodes[ball_start[d2] + v - 1]
        pred_off, pred_codes, pred_mass = predicted[r]
        z = zs[r]
        child_off[r, 0] = 0
        for k in range(n_targets):
            kept = 0
            if child_w[k] > 0:
                for i in range(pred_off[k], pred_off[k + 1]):
                    j = pred_codes[i] % n_nodes
                    mass = pred_mass[i] * responder_likelihood(j, seen, detect[j])
                    if mass == 0.0:
                        continue
                    if e >= state_code.shape[0]:
                        return -1
                    state_code[e] = pred_codes[i]
                    state_prob[e] = mass / z[v, k]
                    e += 1
                    kept += 1
            child_off[r, k + 1] = child_off[r, k] + kept
    return e


@njit(cache=True)
def move_outcomes(problem, t, d2, w, zs, n_views, view, combos, totals, weights):
    """What a move to ``d2`` can show, from target weights ``w`` and each responder's view
    likelihoods ``zs``: the outcomes that go on, in a fixed order, as their view combination
    (responder ``r``'s view is its digit base ``n_views``), probability and target weights
    (into ``combos``, ``totals``, ``weights``); returns how many, and the expected cost and
    success of the outcomes that end the episode (the target seen, or the step limit)."""
    limit = problem.limit
    world = problem.model.world
    target_dist_t, target_index, candidate_of = problem.target_dist_t, world.target_index, \
        world.candidate_of
    ball_start, ball_nodes = problem.model.reach.start, problem.model.reach.nodes
    confirm = view[1]
    n_targets = w.shape[0]
    n_resp = len(zs)
    lo, hi = ball_start[d2], ball_start[d2 + 1]
    tl = np.empty(n_targets)
    child_w = np.empty(n_targets)
    found_cost = 0.0
    found_success = 0.0
    n_out = 0
    # what is seen of the target: nothing (-1), or a candidate in range
    for tv in range(-1, hi - lo):
        seen_target = -1 if tv < 0 else ball_nodes[lo + tv]
        if seen_target >= 0 and (candidate_of[seen_target] < 0 or (
                confirm[seen_target] == 0.0 and seen_target != d2)):
            continue
        for k in range(n_targets):
            tl[k] = target_likelihood(target_index[k], d2, seen_target,
                                      confirm[target_index[k]])
        for combo in range(n_views ** n_resp):
            rest = combo
            for k in range(n_targets):
                child_w[k] = 1.0
            for r in range(n_resp):
                v = rest % n_views
                rest //= n_views
                for k in range(n_targets):
                    child_w[k] *= zs[r][v, k]
            total = 0.0
            for k in range(n_targets):
                child_w[k] = w[k] * tl[k] * child_w[k]
                total += child_w[k]
            if not (total > 0.0 and np.isfinite(total)):
                continue
            if seen_target >= 0:
                arrival = t + 1 + target_dist_t[d2, candidate_of[seen_target]]
                found_cost += total * min(arrival, limit)
                if arrival <= limit:
                    found_success += total
            elif t + 1 >= limit:
                found_cost += total * limit
            else:
                combos[n_out] = combo
                totals[n_out] = total
                for k in range(n_targets):
                    weights[n_out, k] = child_w[k] / total
                n_out += 1
    return n_out, found_cost, found_success


@njit(cache=True)
def _outcome_buffers(n_views, n_resp, n_targets):
    """Room for every outcome of one move."""
    size = (n_views ** n_resp) * (1 + n_views)
    return np.empty(size, dtype=np.int64), np.empty(size), np.empty((size, n_targets))


@njit(cache=True)
def expand(problem, graph, n):
    """Every legal move of node ``n`` with every observation it can bring under the belief:
    the outcomes that end the episode summed into the move's row, the others as outcome rows
    with the bounds of a leaf, each move's row with the move's own co-location bound (kept
    with the node). Returns WORKING, or the status of the array that is full (nothing of
    ``n`` is kept)."""
    action_next, action_mask = problem.model.world.action_next, problem.model.world.action_mask
    ball_start, ball_nodes = problem.model.reach.start, problem.model.reach.nodes
    n_actions, n_nodes = problem.model.world.action_next.shape[1], problem.model.world.n_nodes
    node_int, node_real, node_w = graph.node_int, graph.node_real, graph.node_w
    act_int, act_real, out_child, out_real = graph.act_int, graph.act_real, \
        graph.out_child, graph.out_real
    counts = graph.counts
    n_targets = node_w.shape[1]
    t = node_int[n, T]
    drone = node_int[n, DRONE]
    w = node_w[n].copy()
    first_act, first_out = counts[2], counts[3]
    view = np.zeros((2, n_nodes))
    scratch = np.zeros(problem.model.steps.prob.shape[1])
    order = np.empty(n_targets, dtype=np.int64)
    predicted = predict_node(problem, graph, n, scratch)
    for a in range(n_actions):
        if a > 0 and not action_mask[drone, a]:
            continue
        d2 = action_next[drone, a]
        zs, n_views = views_of_move(problem, predicted, d2, view)
        combos, totals, weights = _outcome_buffers(n_views, len(zs), n_targets)
        n_out, found_cost, found_success = move_outcomes(problem, t, d2, w, zs, n_views,
                                                         view, combos, totals, weights)
        for j in range(ball_start[d2], ball_start[d2 + 1]):
            view[0, ball_nodes[j]] = 0.0
            view[1, ball_nodes[j]] = 0.0
        row = counts[2]
        if row >= act_int.shape[0] or counts[3] + n_out > out_child.shape[0]:
            counts[2], counts[3] = first_act, first_out
            return ACTIONS_FULL if row >= act_int.shape[0] else OUTCOMES_FULL
        for i in range(n_out):
            lower, cost, success, _ = leaf_bounds(problem, t + 1, d2, weights[i], order)
            j = counts[3] + i
            out_child[j] = -1
            out_real[j, PROB] = totals[i]
            out_real[j, 1 + LOWER] = lower
            out_real[j, 1 + UPPER] = cost
            out_real[j, 1 + SUCCESS] = success
        act_int[row, 0] = a
        act_int[row, 1] = counts[3]
        act_int[row, 2] = n_out
        act_real[row, 0] = found_cost
        act_real[row, 1] = found_success
        act_real[row, 2] = node_real[n, MOVE_LOWER + a]
        counts[2] = row + 1
        counts[3] += n_out
    node_int[n, FIRST_ACT] = first_act
    node_int[n, N_ACT] = counts[2] - first_act
    return WORKING


@njit(cache=True)
def materialize(problem, graph, n, row, j):
    """Outcome row ``j`` (of node ``n``'s action row ``row``) as a node: the child's states
    computed again from ``n``'s, then found or added. Returns its id, or -(status) when an
    array is full."""
    node_int, node_w = graph.node_int, graph.node_w
    act_int, out_child = graph.act_int, graph.out_child
    if out_child[j] >= 0:
        return out_child[j]
    n_targets = node_w.shape[1]
    n_nodes = problem.model.world.n_nodes
    t = node_int[n, T]
    d2 = problem.model.world.action_next[node_int[n, DRONE], act_int[row, 0]]
    view = np.zeros((2, n_nodes))
    scratch = np.zeros(problem.model.steps.prob.shape[1])
    predicted = predict_node(problem, graph, n, scratch)
    zs, n_views = views_of_move(problem, predicted, d2, view)
    combos, totals, weights = _outcome_buffers(n_views, len(zs), n_targets)
    move_outcomes(problem, t, d2, node_w[n], zs, n_views, view, combos, totals, weights)
    i = j - act_int[row, 1]
    w = weights[i].copy()
    child_off = np.zeros((len(zs), n_targets + 1), dtype=np.int64)
    start = graph.counts[1]
    end = write_child(problem, graph, predicted, zs, d2, view, combos[i], n_views, w,
                      child_off)
    if end < 0:
        return -STATES_FULL
    child = add_node(problem, graph, t + 1, d2, w, child_off, graph.state_code[start:end],
                     graph.state_prob[start:end])
    if child >= 0:
        out_child[j] = child
    return child


@njit(cache=True)
def backup(graph, n, tol):
    """Node ``n``'s bounds from its moves' (expanded nodes): below, the least move's lower
    bound (its outcomes', or its own where that is higher), or the node's own as a leaf where
    that is higher; above, the best of its tour and its moves' upper bounds, with that
    policy's success and first move. Returns the row of the move to explore (least lower
    bound, then least upper bound) and its outcome of most probability-weighted gap per
    trial gone into it (one more than its node's visits; so that trials share in proportion
    to the weighted gap) among those whose gap exceeds ``tol`` (-1: none). (One loop with the
    arrays at hand: a helper taking arrays would pay an atomic reference count per array at
    every outcome, which was most of this function's time.)"""
    node_int, node_real, act_int, act_real = graph.node_int, graph.node_real, graph.act_int, \
        graph.act_real
    out_child, out_real = graph.out_child, graph.out_real
    best_lo = np.inf
    best_lo_hi = np.inf
    explore = -1
    widest = -1
    best_hi = node_real[n, TOUR_COST]
    success = node_real[n, TOUR_SUCCESS]
    best_move = node_int[n, TOUR_MOVE]
    tour_best = True
    for row in range(node_int[n, FIRST_ACT], node_int[n, FIRST_ACT] + node_int[n, N_ACT]):
        lo = hi = act_real[row, 0]
        s = act_real[row, 1]
        row_widest = -1
        weight = 0.0
        for j in range(act_int[row, 1], act_int[row, 1] + act_int[row, 2]):
            p = out_real[j, PROB]
            c = out_child[j]
            if c >= 0:
                c_lo, c_hi, c_s = node_real[c, LOWER], node_real[c, UPPER], node_real[c, SUCCESS]
            else:
                c_lo, c_hi, c_s = out_real[j, 1 + LOWER], out_real[j, 1 + UPPER], \
                    out_real[j, 1 + SUCCESS]
            lo += p * c_lo
            hi += p * c_hi
            s += p * c_s
            # weighted gap per trial that went in: trials share in proportion to it
            per_trial = p * (c_hi - c_lo) / (1.0 + (node_int[c, VISITS] if c >= 0 else 0))
            if c_hi - c_lo > tol and per_trial > weight:
                row_widest, weight = j, per_trial
        lo = max(lo, act_real[row, 2])  # the move's own co-location bound, where higher
        if lo < best_lo - 1e-15 or (lo <= best_lo + 1e-15 and hi < best_lo_hi):
            best_lo, best_lo_hi, explore, widest = lo, hi, row, row_widest
        # a searched move is preferred to the tour when they tie
        if hi < best_hi - 1e-15 or (tour_best and hi <= best_hi + 1e-12):
            best_hi, success, best_move, tour_best = hi, s, act_int[row, 0], False
    node_real[n, LOWER] = min(max(best_lo, node_real[n, LEAF_LOWER]), best_hi)
    node_real[n, UPPER] = best_hi
    node_real[n, SUCCESS] = success
    node_int[n, BEST] = best_move
    return explore, widest


@njit(cache=True)
def run_trials(problem, graph, root, max_trials, max_expansions, tol, share, path):
    """Trials from ``root`` (heuristic search value iteration): go down by the move of least
    lower bound and the outcome of most probability-weighted gap per trial gone into it
    (among those whose gap exceeds ``tol``; see :func:`backup`), counting each node's visits
    and expanding what is not expanded, until a node within ``tol`` or, once it
    has expanded a node, within ``share`` of the root's gap; then back the bounds up the path.
    Stops when the root is within ``tol``, after ``max_trials``, once ``max_expansions`` nodes
    were expanded (in the middle of a trial, whose path is backed up), or when an array is
    full. ``path`` holds at least the step limit + 1 node ids. Returns the status, the trials
    begun and the nodes expanded."""
    node_int, node_real = graph.node_int, graph.node_real
    limit = problem.limit
    trials = 0
    expanded = 0
    status = WORKING
    while trials < max_trials and expanded < max_expansions:
        if node_real[root, UPPER] - node_real[root, LOWER] <= tol:
            return CLOSED, trials, expanded
        depth = 0
        n = root
        # once it has expanded a node, a trial ends where the gap is a share of the root's
        enough = max(tol, share * (node_real[root, UPPER] - node_real[root, LOWER]))
        grew = False
        while True:
            path[depth] = n
            depth += 1
            node_int[n, VISITS] += 1
            if node_int[n, T] >= limit:
                break
            if node_int[n, FIRST_ACT] < 0:
                if expanded >= max_expansions:
                    break
                status = expand(problem, graph, n)
                if status != WORKING:
                    break
                expanded += 1
                grew = True
            row, chosen = backup(graph, n, tol)
            gap = node_real[n, UPPER] - node_real[n, LOWER]
            if gap <= tol or (grew and gap <= enough) or row < 0 or chosen < 0:
                break
            child = materialize(problem, graph, n, row, chosen)
            if child < 0:
                status = -child
                break
            n = child
        for i in range(depth - 1, -1, -1):
            if node_int[path[i], FIRST_ACT] >= 0:
                backup(graph, path[i], 0.0)
        if status != WORKING:
            return status, trials, expanded
        trials += 1
    return WORKING, trials, expanded


@njit(cache=True)
def expand_to_depth(problem, graph, root, depth):
    """Expand every node reachable from ``root`` (added first, at time 0) before time
    ``depth``, breadth first, then back bounds up from the deepest: the search limited to
    ``depth`` moves with every move searched. Resumable after an array was full."""
    node_int, act_int, counts = graph.node_int, graph.act_int, graph.counts
    n = root
    while n < counts[0]:
        if node_int[n, T] < depth:
            if node_int[n, FIRST_ACT] < 0:
                status = expand(problem, graph, n)
                if status != WORKING:
                    return status
            if node_int[n, T] + 1 < depth:
                first = node_int[n, FIRST_ACT]
                for row in range(first, first + node_int[n, N_ACT]):
                    for j in range(act_int[row, 1], act_int[row, 1] + act_int[row, 2]):
                        child = materialize(problem, graph, n, row, j)
                        if child < 0:
                            return -child
        n += 1
    for n in range(counts[0] - 1, root - 1, -1):
        if node_int[n, FIRST_ACT] >= 0:
            backup(graph, n, 0.0)
    return CLOSED
