"""The compiled core of POMCP: tree descent by UCB1, the generative model, rollouts, backup.

Everything is integer-coded and preallocated; :mod:`planners.pomcp` wraps it. The kernel reads
the episode's compiled model (:class:`planners.model.Model`) and its own arrays
(:mod:`planners.pomcp.tree_arrays`) by field name. The tree holds history nodes ``h`` (after
an observation) and action nodes ``q = h_first_q[h] + a``; the observation children of an
action node form a sibling list (few distinct observations follow one action). A state is
the drone's node, the target index and one code per responder (``(b * M + m) * N + i``, as in
the filters), plus a bit mask of candidates known empty.

Speed: tree steps and rollout steps share one loop in :func:`search`, and the per-step code
(UCB, the generative step, observation hashing, marking candidates visited) is written in place.
numba gives every array passed to an inlined helper an atomic reference-count increment and
decrement per call, which LLVM cannot remove across the helper's loops: on this loop that was
three quarters of the time. Helpers on the per-step path therefore take and return scalars only
(the random generator's state is a local ``uint64``). Helpers that take arrays are called where
their own work dwarfs the call: picking a rollout target (when the goal changes), a new tree
node's belief, chES's belief update at each rollout step, and an ``sRA`` move.
``tests/planners/pomcp/test_search_kernel_ir.py`` checks the compiled loop for reference counting.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners.pomcp.tree_beliefs import expand_belief, update_into, weights_into

# rollout policies, rollout actions and entropy bonuses (ids shared with planners.pomcp)
R_RANDOM, R_SAMPLED, R_NEAREST, R_STOCH_NEAREST, R_PROBABLE, R_SAMPLE_PROBABLE = range(6)
A_BEST, A_STOCH = 0, 1
BONUS_NONE, BONUS_COMPLETE, BONUS_TREE, BONUS_END, BONUS_FIRST = range(5)
MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True, inline="always")
def _xorshift(x):
    """xorshift64*: the next state and a uniform float in [0, 1) from state ``x`` (uint64;
    cast, since an int64 would silently promote the shifts to float64)."""
    x = np.uint64(x)
    x ^= x >> np.uint64(12)
    x ^= (x << np.uint64(25)) & MASK64
    x ^= x >> np.uint64(27)
    return x, float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


@njit(cache=True, inline="always")
def _mix(h, v):
    """One round of the observation hash: ``h`` (uint64) absorbs value ``v``."""
    h = (h ^ np.uint64(v + 1)) * np.uint64(0xBF58476D1CE4E5B9)
    return h ^ (h >> np.uint64(31))


@njit(cache=True, inline="always")
def _finish(h, target_seen):
    h = (h ^ np.uint64(target_seen + 1)) * np.uint64(0x94D049BB133111EB)
    h ^= h >> np.uint64(29)
    return np.int64(h & np.uint64(0x7FFFFFFFFFFFFFFF))


@njit(cache=True)
def observation_code(seen, target_seen):
    """A 64-bit hash of what the drone saw (responder nodes or -1, target node or -1); the
    drone's own node is implied by the action, so it is left out."""
    h = np.uint64(0x9E3779B97F4A7C15)
    for v in seen:
        h = _mix(h, v)
    return _finish(h, target_seen)


@njit(cache=True, inline="always")
def _bit(g):
    return np.uint64(1) << np.uint64(g)


@njit(cache=True)
def log_table(size):
    """``log(n)`` for ``n < size`` (``log(1)`` at 0), computed by the same compiled ``log`` as
    the search's, so UCB scores are the same with or without the table."""
    out = np.empty(size)
    for n in range(size):
        out[n] = np.log(max(n, 1))
    return out


@njit(cache=True)
def pick_rollout_target(policy, drone, k, visited, world, rng, node_w, leaf):
    """The candidate a target-seeking rollout heads for (-1: none left) and the generator's
    new state ``rng``. ``node_w[leaf]`` are the target weights dpRS and spRS read."""
    target_dist = world.target_dist
    n_targets = target_dist.shape[0]
    if policy == R_SAMPLED:
        return k, rng
    best, best_score, total = -1, -1e300, 0.0
    for g in range(n_targets):
        if visited & _bit(g):
            continue
        if policy == R_NEAREST:
            score = -float(target_dist[g, drone])
        elif policy == R_PROBABLE:
            score = node_w[leaf, g]
        else:
            total += 1.0 / max(target_dist[g, drone], 1) if policy == R_STOCH_NEAREST \
                else node_w[leaf, g]
            continue
        if score > best_score:
            best, best_score = g, score
    if policy in (R_NEAREST, R_PROBABLE):
        return best, rng
    if total <= 0.0:  # spRS with no weight left on unvisited candidates: the nearest
        best_d = 1 << 60
        for g in range(n_targets):
            if not visited & _bit(g) and target_dist[g, drone] < best_d:
                best, best_d = g, target_dist[g, drone]
        return best, rng
    rng, u = _xorshift(rng)
    u *= total
    last = -1
    for g in range(n_targets):
        if visited & _bit(g):
            continue
        last = g
        u -= 1.0 / max(target_dist[g, drone], 1) if policy == R_STOCH_NEAREST \
            else node_w[leaf, g]
        if u <= 0.0:
            return g, rng
    return last, rng


@njit(cache=True)
def greedy_tour_return(node_w, leaf, drone, visited, world, left, settings):
    """A leaf's value without a rollout: the return of touring the candidates with weight in
    ``node_w[leaf]`` from ``drone``, the next one always the one with the most weight per step
    of travel (ties to the lower candidate index), with ``left`` steps to go; each
    candidate's share is what the simulation would have earned finding the target there (or
    failing at the horizon), under ``settings``' discount and rewards. Greedy only, and a
    discounted return, so that a leaf costs microseconds:
    :func:`planners.exact.values.tour_value.tour_value` is the exact tour (up to 8
    candidates) in expected steps, for the lookahead and the solver."""
    target_dist, target_index = world.target_dist, world.target_index
    discount, step_reward = settings.discount, settings.step_reward
    find_reward, fail_reward = settings.find_reward, settings.fail_reward
    n_targets = target_dist.shape[0]
    total_w = 0.0
    for g in range(n_targets):
        if not visited & _bit(g):
            total_w += node_w[leaf, g]
    if not total_w > 0.0:
        return _steps_return(left, discount, step_reward) + discount ** left * fail_reward
    value = 0.0
    done = np.uint64(0)
    here = drone
    arrival = 0
    for _ in range(n_targets):
        best, best_score = -1, -1.0
        for g in range(n_targets):
            w = node_w[leaf, g]
            if w > 0.0 and not (visited | done) & _bit(g):
                score = w / max(target_dist[g, here], 1)
                if score > best_score:
                    best, best_score = g, score
        if best < 0:
            break
        done |= _bit(best)
        arrival += target_dist[best, here]
        here = target_index[best]
        share = node_w[leaf, best] / total_w
        if arrival <= left:
            value += share * (_steps_return(arrival, discount, step_reward)
                              + discount ** max(arrival - 1, 0) * find_reward)
        else:
            value += share * (_steps_return(left, discount, step_reward)
                              + discount ** left * fail_reward)
    return value


@njit(cache=True, inline="always")
def _steps_return(n, discount, step_reward):
    """The discounted sum of ``n`` step rewards."""
    if step_reward == 0.0:
        return 0.0
    if discount == 1.0:
        return n * step_reward
    return step_reward * (1.0 - discount ** n) / (1.0 - discount)


@njit(cache=True)
def stochastic_move(drone, goal, world, rng):
    """sRA: a move toward ``goal`` with probability proportional to 1 / (distance after the
    move); a move that reaches the goal is taken. Returns (action, new generator state)."""
    action_next, action_mask, target_dist = world.action_next, world.action_mask, \
        world.target_dist
    n_actions = action_next.shape[1]
    total = 0.0
    for a in range(1, n_actions):
        if action_mask[drone, a]:
            d = target_dist[goal, action_next[drone, a]]
            if d == 0:
                return a, rng
            total += 1.0 / d
    rng, u = _xorshift(rng)
    u *= total
    last = 0
    for a in range(1, n_actions):
        if action_mask[drone, a]:
            last = a
            u -= 1.0 / target_dist[goal, action_next[drone, a]]
            if u <= 0.0:
                return a, rng
    return last, rng


@njit(cache=True)
def search(n_sims, root_drone, root_visited, sample_targets, sample_codes, sample_offset,
           tree, beliefs, settings, model, work, rollout, harm, rng_state, log_table):
    """Run ``n_sims`` simulations from the root (history node 0).

    ``tree`` (:class:`~planners.pomcp.tree_arrays.TreeArrays`) is searched and grown; its
    ``counters`` = [history nodes, action nodes, simulations done, simulated steps,
    simulations that found the target]. With an entropy strategy or a belief-driven rollout
    (``settings``), every new history node gets its belief (the parent's, updated with the
    action and observation) in ``beliefs``' pool; where only its target weights are read
    (``lazy``), it gets those, and its whole belief once it has a child (``node_full`` bit 1;
    ``node_step`` keeps the step that made each node). A node's one-step prediction, shared by
    all its children, is kept at ``pred_*`` (bit 2). chES's rollouts carry their belief in
    ``rollout``.
    Every simulated step earns ``step_reward`` (plus ``observe_bonus`` for a responder seen),
    finding the target ``find_reward``, and a simulation that reaches ``max_depth`` without it
    ``fail_reward``: the paper's objective is (0, 1, 0) discounted; planning for a deadline,
    a step cost, no reward for finding and a failure penalty, undiscounted.
    With hazards (``settings.harm_reward`` > 0, ``harm``: :class:`HarmArrays`), a simulated
    responder's step into a node costs ``harm_reward`` times the node's hazard probability,
    unless the simulated drone sensed the node earlier in the simulation (it would have marked
    it, and the responder planned around it) or the responder was charged there already; the
    simulated responders keep the routes of the decision's marks (they do not plan again
    around what the simulation senses: what it senses is charged as avoided instead).
    ``rng_state[0]`` is the generator's state, read at the start and written back at the end.
    Returns 0 when done, 1 when the tree is full, 2 when the belief pool is full (the caller
    grows it and goes on).
    """
    world, steps, reach = model.world, model.steps, model.reach
    action_next, action_mask, next_hop = world.action_next, world.action_mask, world.next_hop
    target_index, candidate_of = world.target_index, world.candidate_of
    legal_actions, n_legal = world.legal_actions, world.n_legal
    step_prob, step_cum, step_code, step_node = steps.prob, steps.cum, steps.code, steps.node
    ball_start, ball_nodes = reach.start, reach.nodes
    ball_detect, ball_confirm, own_node = reach.detect, reach.confirm, reach.own_node
    h_visits, h_first_q, h_obs, h_sibling = tree.h_visits, tree.h_first_q, tree.h_obs, \
        tree.h_sibling
    q_visits, q_value, q_child, counters = tree.q_visits, tree.q_value, tree.q_child, \
        tree.counters
    node_w, node_h, node_full, node_step = beliefs.node_w, beliefs.node_h, beliefs.node_full, \
        beliefs.node_step
    node_koff, node_start = beliefs.node_koff, beliefs.node_start
    pool_codes, pool_probs, pool_used = beliefs.pool_codes, beliefs.pool_probs, \
        beliefs.pool_used
    max_depth, discount, ucb_c = settings.max_depth, settings.discount, settings.ucb_c
    rollout_policy, rollout_act = settings.rollout_policy, settings.rollout_act
    observe_bonus, step_reward = settings.observe_bonus, settings.step_reward
    find_reward, fail_reward = settings.find_reward, settings.fail_reward
    leaf_tour, bonus_mode = settings.leaf_tour, settings.bonus_mode
    entropy_kind, entropy_weight = settings.entropy_kind, settings.entropy_weight
    n_states, drop_below, pool_reserve = settings.n_states, settings.drop_below, \
        settings.pool_reserve
    harm_reward = settings.harm_reward
    hazard_p, sensed = harm.p, harm.sensed
    n_nodes = world.n_nodes
    roll_w, roll_koff, roll_start = rollout.w, rollout.koff, rollout.start
    roll_codes, roll_probs, roll_used = rollout.codes, rollout.probs, rollout.used
    n_actions = action_next.shape[1]
    n_responders = sample_codes.shape[1]
    n_slots = step_prob.shape[2]
    use_leaf_w = rollout_policy in (R_PROBABLE, R_SAMPLE_PROBABLE)
    use_beliefs = bonus_mode != BONUS_NONE or use_leaf_w or leaf_tour
    want_bh = bonus_mode != BONUS_NONE and entropy_kind == 1
    # new nodes that need only target weights get those alone, and their whole belief once they
    # have a child (exact filter, range-0 sensor; chES and bH read whole beliefs at once)
    lazy = use_beliefs and n_states == 0 and own_node and not want_bh and \
        bonus_mode != BONUS_COMPLETE
    half = roll_codes.shape[0] // 2  # chES's rollout beliefs alternate between two halves
    # (the variables that change type-stably start typed, not as literals: numba would
    # compile the helpers they are passed to once per literal)
    here = np.int64(-1)
    resp = np.empty(n_responders, dtype=np.int64)  # each responder's state code
    seen = np.empty(n_responders, dtype=np.int64)
    path_q = np.empty(max_depth + 1, dtype=np.int64)
    path_h = np.empty(max_depth + 1, dtype=np.int64)
    path_r = np.empty(max_depth + 1, dtype=np.float64)
    max_h = h_visits.shape[0]
    max_q = q_visits.shape[0]
    rng = rng_state[0]
    status = 0
    n_steps = 0
    for sim in range(n_sims):
        if counters[0] + 1 >= max_h or counters[1] + n_actions >= max_q:
            status = 1
            break
        # a simulation appends at most two beliefs: a node's prediction and its child's
        if use_beliefs and pool_used[0] + 2 * pool_reserve > pool_codes.shape[0]:
            status = 2
            break
        e = (sample_offset + sim) % sample_targets.shape[0]
        k = sample_targets[e]
        for r in range(n_responders):
            resp[r] = sample_codes[e, r]
        drone, visited, h, depth, n_path = root_drone, root_visited, np.int64(0), 0, 0
        stamp = sample_offset + sim  # this simulation's mark in ``sensed``
        target_node = target_index[k]
        tail, scale = 0.0, 1.0
        in_tree = True
        hit_target = False
        goal = np.int64(-1)
        while depth < max_depth:
            # -- the action: UCB1 in the tree, the rollout policy below it ---------------------
            if in_tree and h_first_q[h] < 0:  # a leaf: expand it, estimate it by a rollout
                h_first_q[h] = counters[1]
                for a in range(n_actions):
                    q = counters[1] + a
                    q_visits[q] = 0
                    q_value[q] = 0.0
                    q_child[q] = -1
                counters[1] += n_actions
                in_tree = False
                here = np.int64(-1)  # chES: the rollout's belief is the leaf's, in the pool
                if leaf_tour:  # the leaf's value from its belief, no rollout
                    tail = greedy_tour_return(node_w, h, drone, visited, world,
                                              max_depth - depth, settings)
                    hit_target = True  # the value holds the horizon's cost already
                    break
                if rollout_policy != R_RANDOM:
                    goal, rng = pick_rollout_target(rollout_policy, drone, k, visited, world,
                                                    rng, node_w, h if use_leaf_w else 0)
                continue
            first = h_first_q[h]
            if in_tree:
                untried = 0
                for a in range(n_actions):
                    if action_mask[drone, a] and q_visits[first + a] == 0:
                        untried += 1
                action = 0
                if untried > 0:  # untried actions first, in random order
                    rng, u = _xorshift(rng)
                    pick = int(u * untried)
                    for a in range(n_actions):
                        if action_mask[drone, a] and q_visits[first + a] == 0:
                            if pick == 0:
                                action = a
                                break
                            pick -= 1
                else:
                    best_score = -1e300
                    n_h = max(h_visits[h], 1)
                    log_n = log_table[n_h] if n_h < log_table.shape[0] else np.log(n_h)
                    for a in range(n_actions):
                        if action_mask[drone, a]:
                            q = first + a
                            score = q_value[q] + ucb_c * np.sqrt(log_n / q_visits[q])
                            if score > best_score:
                                action, best_score = a, score
            elif goal < 0:  # rRS, or nothing left to head for: a random legal action
                rng, u = _xorshift(rng)
                action = legal_actions[drone, int(u * n_legal[drone])]
            elif rollout_act == A_BEST:
                action = next_hop[goal, drone]
            else:
                action, rng = stochastic_move(drone, goal, world, rng)
            # -- the generative step: every responder moves, the drone looks -----------------
            drone = action_next[drone, action]
            n_steps += 1
            any_seen = False
            target_seen = np.int64(-1)
            harmed = 0.0
            for r in range(n_responders + 1):  # each responder moves, then all are looked for
                if r < n_responders:
                    c = resp[r]
                    rng, u = _xorshift(rng)
                    s = 0
                    while s < n_slots - 1 and (step_cum[r, c, s] <= u or
                                               step_prob[r, c, s] == 0.0):
                        s += 1
                    while step_prob[r, c, s] == 0.0:
                        s -= 1
                    resp[r] = step_code[r, c, s]
                    j = step_node[r, c, s]
                    seen[r] = -1
                    if harm_reward > 0.0 and j != c % n_nodes and hazard_p[j] > 0.0 and \
                            sensed[j] != stamp:
                        harmed += hazard_p[j]
                        sensed[j] = stamp
                else:  # the last one looked for is the target
                    j = target_node
                chance = 0.0  # of seeing it (a responder) or confirming it (the target)
                if own_node:  # (the drone's node alone: no scan)
                    if j == drone:
                        b = ball_start[drone]
                        chance = ball_detect[b] if r < n_responders else ball_confirm[b]
                else:
                    for b in range(ball_start[drone], ball_start[drone + 1]):
                        if ball_nodes[b] == j:
                            chance = ball_detect[b] if r < n_responders else ball_confirm[b]
                            break
                hit = chance >= 1.0
                if 0.0 < chance < 1.0:
                    rng, u = _xorshift(rng)
                    hit = u < chance
                if hit and r < n_responders:
                    seen[r] = j
                    any_seen = True
                elif hit:
                    target_seen = j
            if harm_reward > 0.0:  # the drone senses after the step: later steps are safe
                for b in range(ball_start[drone], ball_start[drone + 1]):
                    if ball_detect[b] >= 1.0:
                        sensed[ball_nodes[b]] = stamp
                    elif ball_detect[b] > 0.0:
                        rng, u = _xorshift(rng)
                        if u < ball_detect[b]:
                            sensed[ball_nodes[b]] = stamp
            reward = (observe_bonus if any_seen else 0.0) + step_reward - harm_reward * harmed
            found = drone == target_node
            hit_target |= found
            if not found and target_seen < 0:
                # candidates the sensor always confirms are now known empty
                for b in range(ball_start[drone], ball_start[drone + 1]):
                    g = candidate_of[ball_nodes[b]]
                    if g >= 0 and ball_confirm[b] >= 1.0:
                        visited |= _bit(g)
            if not in_tree:  # -- a rollout step -------------------------------------------
                if found:
                    tail += scale * (reward + find_reward)
                    break
                if bonus_mode == BONUS_COMPLETE:  # chES: the belief goes along, pays -w * H
                    there = 0 if here != 0 else 1
                    roll_used[0] = there * half
                    if here < 0:
                        gh, bh = update_into(
                            node_w[h], node_koff[h], node_start[h], pool_codes, pool_probs,
                            drone, seen, target_seen, model, n_states, 0.0, want_bh, work,
                            roll_w[there], roll_koff[there], roll_start[there],
                            roll_codes, roll_probs, roll_used)
                    else:
                        gh, bh = update_into(
                            roll_w[here], roll_koff[here], roll_start[here], roll_codes,
                            roll_probs, drone, seen, target_seen, model, n_states, 0.0,
                            want_bh, work, roll_w[there], roll_koff[there], roll_start[there],
                            roll_codes, roll_probs, roll_used)
                    here = there
                    reward -= entropy_weight * (gh if entropy_kind == 0 else bh)
                tail += scale * reward
                scale *= discount
                depth += 1
                if rollout_policy != R_RANDOM and (
                        goal < 0 or drone == target_index[goal] or visited & _bit(goal)):
                    if target_seen >= 0:
                        goal = k
                    else:
                        goal, rng = pick_rollout_target(rollout_policy, drone, k, visited,
                                                        world, rng, node_w,
                                                        h if use_leaf_w else 0)
                continue
            # -- a tree step: follow (or add) the observation's history node ------------------
            q = first + action
            if found:
                reward += find_reward
            path_q[n_path] = q
            path_h[n_path] = h
            n_path += 1
            depth += 1
            if found:
                path_r[n_path - 1] = reward
                break
            code = np.uint64(0x9E3779B97F4A7C15)
            for r in range(n_responders):
                code = _mix(code, seen[r])
            obs = _finish(code, target_seen)
            child = q_child[q]
            while child >= 0 and h_obs[child] != obs:
                child = h_sibling[child]
            if child < 0:
                child = counters[0]
                counters[0] += 1
                h_visits[child] = 0
                h_first_q[child] = -1
                h_obs[child] = obs
                h_sibling[child] = q_child[q]
                q_child[q] = child
                if lazy:
                    if not node_full[h] & 1:  # h has its first child: h's whole belief now
                        expand_belief(node_step[h, 0], h, node_step[h, 1], node_step[h, 3:],
                                      node_step[h, 2], model, n_states, drop_below, want_bh,
                                      work, beliefs)
                        node_full[h] = 1
                    node_h[child, 0] = weights_into(
                        node_w[h], node_koff[h], node_start[h], pool_codes, pool_probs, drone,
                        seen, target_seen, model, node_w[child])
                    node_h[child, 1] = 0.0
                    node_full[child] = 0
                    node_step[child, 0] = h
                    node_step[child, 1] = drone
                    node_step[child, 2] = target_seen
                    for r in range(n_responders):
                        node_step[child, 3 + r] = seen[r]
                elif use_beliefs:
                    expand_belief(h, child, drone, seen, target_seen, model, n_states,
                                  drop_below, want_bh, work, beliefs)
                    node_full[child] = 1
            # entropy bonuses in the tree, on the belief of the node the step leads to
            last_tree_step = h_first_q[child] < 0 or depth >= max_depth
            if bonus_mode in (BONUS_COMPLETE, BONUS_TREE) or \
                    (bonus_mode == BONUS_FIRST and depth == 1) or \
                    (bonus_mode == BONUS_END and last_tree_step):
                reward -= entropy_weight * node_h[child, entropy_kind]
            path_r[n_path - 1] = reward
            h = child
        if not hit_target:  # the horizon came first (the deadline's cost, when it is one)
            tail += scale * fail_reward
        value = tail
        for t in range(n_path - 1, -1, -1):
            value = path_r[t] + discount * value
            q = path_q[t]
            q_visits[q] += 1
            q_value[q] += (value - q_value[q]) / q_visits[q]
            h_visits[path_h[t]] += 1
        if n_path == 0:
            h_visits[0] += 1
        counters[2] += 1
        if hit_target:
            counters[4] += 1
    rng_state[0] = rng
    counters[3] += n_steps
    return status


@njit(cache=True)
def _copy_belief(koff, start, codes, probs, out_koff, out_start, out_codes, out_probs,
                 out_used):
    """Append one stored belief's states to another pool."""
    for r in range(start.shape[0]):
        n = koff[r, koff.shape[1] - 1]
        dest = out_used[0]
        out_start[r] = dest
        for k in range(koff.shape[1]):
            out_koff[r, k] = koff[r, k]
        for e in range(n):
            out_codes[dest + e] = codes[start[r] + e]
            out_probs[dest + e] = probs[start[r] + e]
        out_used[0] = dest + n


@njit(cache=True)
def copy_subtree(root, tree, beliefs, copy_beliefs, out_tree, out_beliefs):
    """Copy the subtree under history node ``root`` (and, with ``copy_beliefs``, the nodes'
    beliefs: weights and entropies, whole beliefs where a node has one, the step that made a
    node, its prediction where it has one) into ``out_tree`` and ``out_beliefs``, root at 0:
    subtree reuse after a real step. ``out_tree.counters`` receives the new node counts."""
    h_visits, h_first_q, h_obs, h_sibling = tree.h_visits, tree.h_first_q, tree.h_obs, \
        tree.h_sibling
    q_visits, q_value, q_child = tree.q_visits, tree.q_value, tree.q_child
    b, out = beliefs, out_beliefs
    n_actions = q_visits.shape[0] // h_visits.shape[0]
    stack = np.empty(h_visits.shape[0], dtype=np.int64)
    new_of = np.full(h_visits.shape[0], -1, dtype=np.int64)
    n_h, n_q = 1, 0
    new_of[root] = 0
    out_tree.h_sibling[0] = -1
    out.pool_used[0] = 0
    stack[0] = root
    top = 1
    while top > 0:
        top -= 1
        old = stack[top]
        new = new_of[old]
        out_tree.h_visits[new] = h_visits[old]
        out_tree.h_obs[new] = h_obs[old]
        if copy_beliefs:
            for k in range(b.node_w.shape[1]):
                out.node_w[new, k] = b.node_w[old, k]
            for k in range(b.node_h.shape[1]):
                out.node_h[new, k] = b.node_h[old, k]
            # the new root's belief is the drone's own, so its prediction is made again
            out.node_full[new] = b.node_full[old] if old != root else b.node_full[old] & 1
            for k in range(b.node_step.shape[1]):
                out.node_step[new, k] = b.node_step[old, k]
            out.node_step[new, 0] = new_of[b.node_step[old, 0]] if old != root else -1
            if b.node_full[old] & 1:
                _copy_belief(b.node_koff[old], b.node_start[old], b.pool_codes, b.pool_probs,
                             out.node_koff[new], out.node_start[new], out.pool_codes,
                             out.pool_probs, out.pool_used)
            if out.node_full[new] & 2:
                for k in range(b.pred_w.shape[1]):
                    out.pred_w[new, k] = b.pred_w[old, k]
                _copy_belief(b.pred_koff[old], b.pred_start[old], b.pool_codes, b.pool_probs,
                             out.pred_koff[new], out.pred_start[new], out.pool_codes,
                             out.pool_probs, out.pool_used)
        if h_first_q[old] < 0:
            out_tree.h_first_q[new] = -1
            continue
        out_tree.h_first_q[new] = n_q
        base = n_q
        n_q += n_actions
        for a in range(n_actions):
            oq, nq = h_first_q[old] + a, base + a
            out_tree.q_visits[nq] = q_visits[oq]
            out_tree.q_value[nq] = q_value[oq]
            out_tree.q_child[nq] = -1
            child = q_child[oq]
            while child >= 0:
                nc = n_h
                n_h += 1
                new_of[child] = nc
                out_tree.h_sibling[nc] = out_tree.q_child[nq]
                out_tree.q_child[nq] = nc
                stack[top] = child
                top += 1
                child = h_sibling[child]
    counters = out_tree.counters
    counters[0] = n_h
    counters[1] = n_q
    counters[2] = 0
    counters[3] = 0
    counters[4] = 0
