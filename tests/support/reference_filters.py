"""Slow, obviously-correct references for the filters: enumeration of whole state histories,
and a dense joint filter that does not use the factored form. Both use the models' plain
Python definitions (``transition``), not the compiled tables the filters read."""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np


def hop_chances(tb, sensor_range, p_detect):
    """``chance(drone, node, survivor)`` of a hop sensor of one detection probability."""
    def chance(drone, node, survivor=False):
        return p_detect if tb.within(drone, node, sensor_range) else 0.0
    return chance


def _obs_likelihood(drone, node, seen, chance, survivor=False):
    """P(the drone's reading of one thing at ``node``: ``seen`` (-1 unseen) | drone), the
    thing seen with ``chance(drone, node, survivor)``; ``drone`` may be a fleet's nodes (a
    tuple), whose pooled reading sees what any of them sees."""
    drones = drone if isinstance(drone, tuple) else (drone,)
    missed = 1.0
    for d in drones:
        missed *= 1.0 - chance(d, node, survivor)
    if seen >= 0:
        return 1.0 - missed if node == seen else 0.0
    return missed


def _target_likelihood(drone, node, seen, chance):
    """As ``_obs_likelihood`` for the target, which ends the episode when a drone stands on
    it, seen or not: a step that goes on rules the drones' nodes out."""
    if node in (drone if isinstance(drone, tuple) else (drone,)):
        return 1.0 if seen == node else 0.0
    return _obs_likelihood(drone, node, seen, chance, survivor=True)


def brute_force_posterior(scenario, models, observations, sensor_range=0, p_detect=1.0,
                          start=None, chance=None, n_drones=1):
    """P(target k, final responder (node, mode)s | observations) by enumerating every joint
    history. ``observations`` are the drone's observation vectors after each step; ``start``
    the one before its first move (none: not observed). ``chance`` (default: the hop sensor
    of ``sensor_range`` and ``p_detect``) is the sensor's, as
    :func:`reference_sight.sight_chances` gives it. With ``n_drones`` above 1 the
    observations are a fleet's pooled ones, ``[drones..., responders..., target]``."""
    tb = scenario.tables

    def split(obs):
        drones = tuple(int(d) for d in obs[:n_drones])
        return (drones if n_drones > 1 else drones[0]), obs[n_drones:-1], obs[-1]

    chance = chance or hop_chances(tb, sensor_range, p_detect)
    R = len(models)
    targets = scenario.targets

    @cache
    def step(r, node, target, mode):
        return tuple((tb.index[w], m, p) for (w, m), p in
                     models[r].transition(scenario, tb.nodes[node], target, mode).items()
                     if p > 0)

    post = {}
    for k, target in enumerate(targets):
        pk = scenario.target_prior[k]
        starts = [(tb.index[s], p) for s, p in zip(scenario.responder_starts,
                                                   scenario.responder_start_prior, strict=True)]
        initial = []
        for r in range(R):
            options = []
            for node, ps in starts:
                for mode, pm in models[r].initial_modes(scenario, tb.nodes[node], target).items():
                    options.append(((node, mode), ps * pm))
            initial.append(options)
        for combo in itertools.product(*initial):
            states = tuple(s for s, _ in combo)
            weight = pk * float(np.prod([p for _, p in combo]))
            if start is not None:
                drone, seen, seen_target = split(start)
                weight *= _target_likelihood(drone, tb.target_index[k], seen_target, chance)
                for r, (node, _) in enumerate(states):
                    weight *= _obs_likelihood(drone, node, seen[r], chance)
            if weight == 0.0:
                continue
            frontier = [(states, weight)]
            for obs in observations:
                drone, seen, seen_target = split(obs)
                lt = _target_likelihood(drone, tb.target_index[k], seen_target, chance)
                nxt = []
                for states_now, w in frontier:
                    per_r = [step(r, n, target, m) for r, (n, m) in enumerate(states_now)]
                    for moves in itertools.product(*per_r):
                        like = lt
                        for r, (node, _, _) in enumerate(moves):
                            like *= _obs_likelihood(drone, node, seen[r], chance)
                        if like == 0.0:
                            continue
                        p = w * like * float(np.prod([q for _, _, q in moves]))
                        nxt.append((tuple((n, m) for n, m, _ in moves), p))
                frontier = nxt
            for states_now, w in frontier:
                key = (k, states_now)
                post[key] = post.get(key, 0.0) + w
    total = sum(post.values())
    return {key: w / total for key, w in post.items()}


def joint_from_belief(belief):
    """The factored belief multiplied out: P(k, ((node, mode) per responder))."""
    fm = belief.fm
    out = {}
    for k in np.flatnonzero(belief.w > 0):
        per_r = []
        for r, factor in enumerate(belief.factors):
            codes, probs = factor.segment(int(k))
            per_r.append([((fm.decode(r, c)[2], fm.decode(r, c)[1]), p)
                          for c, p in zip(codes, probs, strict=True)])
        for combo in itertools.product(*per_r):
            key = (int(k), tuple(s for s, _ in combo))
            out[key] = out.get(key, 0.0) + belief.w[k] * float(np.prod([p for _, p in combo]))
    return out


def brute_force_outcomes(scenario, models, observations, next_drone, sensor_range=0,
                         p_detect=1.0, start=None, chance=None):
    """P(what the drone sees at node index ``next_drone`` after its next move | the
    ``observations`` so far), by enumeration: every joint history's posterior
    (:func:`brute_force_posterior`), every joint move of the responders from it, and every
    reading of the sensor there. Keys: (responders seen (-1 unseen) ..., target seen)."""
    tb = scenario.tables
    chance = chance or hop_chances(tb, sensor_range, p_detect)
    post = brute_force_posterior(scenario, models, observations, start=start, chance=chance)

    def readings(node, is_target):
        if is_target and node == next_drone:
            return [(node, 1.0)]  # standing on it: found
        p = chance(next_drone, node, is_target)
        return [(node, p), (-1, 1.0 - p)] if p > 0 else [(-1, 1.0)]

    out = {}
    for (k, states), w in post.items():
        target = scenario.targets[k]
        per_r = [[(tb.index[v], p) for (v, _), p in
                  models[r].transition(scenario, tb.nodes[n], target, m).items() if p > 0]
                 for r, (n, m) in enumerate(states)]
        for moves in itertools.product(*per_r):
            p_moves = float(np.prod([p for _, p in moves]))
            views = [readings(n, False) for n, _ in moves] + \
                [readings(int(tb.target_index[k]), True)]
            for combo in itertools.product(*views):
                p = w * p_moves * float(np.prod([q for _, q in combo]))
                if p > 0:
                    key = tuple(v for v, _ in combo)
                    out[key] = out.get(key, 0.0) + p
    return out
