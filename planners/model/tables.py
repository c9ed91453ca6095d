"""The episode's model as typed named tuples of arrays, so that numba compiles one
specialisation of each kernel and a kernel says which part of the model it reads.

A responder state is coded ``c = (b * M_r + m) * N + i``: believed target ``b``, mode ``m``
(``M_r`` modes for responder ``r``), node ``i`` (``N`` nodes). Every integer array is int64
and C-contiguous; a new field is added here and read by name where it is needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from airsar_marl.sensor import Sensor
from airsar_marl.tables import GraphTables
from responders import CompiledModel


class World(NamedTuple):
    """The room graph and the candidates, as the drone moves on them."""

    n_nodes: int
    #: ``[node, action]`` the node an action leads to (a blocked move stays)
    action_next: np.ndarray
    #: ``[node, action]`` whether the action is legal there
    action_mask: np.ndarray
    #: ``legal_actions[i, :n_legal[i]]``: node ``i``'s legal actions, in action order
    legal_actions: np.ndarray
    n_legal: np.ndarray
    #: ``[k]`` candidate ``k``'s node
    target_index: np.ndarray
    #: ``[k, node]`` graph distance from candidate ``k``
    target_dist: np.ndarray
    #: ``[k, k']`` distance between candidates
    candidate_dist: np.ndarray
    #: ``[k, node]`` the action from a node one step toward candidate ``k``
    next_hop: np.ndarray
    #: ``[node]`` the lowest candidate index at a node (-1: none)
    candidate_of: np.ndarray


class Steps(NamedTuple):
    """Every responder's step from each of its state codes, ``[r, code, slot]``; the slots
    that can happen come first, so a loop over slots stops at the first zero probability."""

    prob: np.ndarray
    #: the running sum of ``prob`` over the slots (as the responder model draws its step)
    cum: np.ndarray
    #: the next state's code
    code: np.ndarray
    #: the next state's node
    node: np.ndarray
    #: ``[r]`` responder ``r``'s mode count ``M_r``
    n_modes: np.ndarray


class Reach(NamedTuple):
    """The sensor compiled: what the drone senses from each node, and how surely."""

    #: ``nodes[start[i]:start[i + 1]]`` are the nodes sensed from node ``i``, ascending
    start: np.ndarray
    nodes: np.ndarray
    #: each entry's chance that a responder (or hazard) there is seen (0: out of its view)
    detect: np.ndarray
    #: each entry's chance that the survivor there is confirmed (0: out of its view)
    confirm: np.ndarray
    #: whether whatever is in view is always seen (every ``detect`` and ``confirm`` 0 or 1)
    exact: bool
    #: a bound on the hops from a node to any node it senses
    hops: int
    #: whether the drone senses its own node alone (range 0)
    own_node: bool


class Model(NamedTuple):
    """One episode setup's model: the world, the responders as the drone assumes them, the
    sensor, and the prior over the candidates."""

    world: World
    steps: Steps
    reach: Reach
    prior: np.ndarray


def _int64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


def compile_world(tables: GraphTables) -> World:
    mask = tables.action_mask == 1
    candidate_of = np.full(tables.n_nodes, -1, dtype=np.int64)
    for k in range(len(tables.target_index) - 1, -1, -1):
        candidate_of[tables.target_index[k]] = k
    return World(
        n_nodes=int(tables.n_nodes), action_next=_int64(tables.action_next),
        action_mask=np.ascontiguousarray(mask),
        legal_actions=_int64(np.argsort(~mask, axis=1, kind="stable")),
        n_legal=_int64(mask.sum(axis=1)), target_index=_int64(tables.target_index),
        target_dist=_int64(tables.target_dist), candidate_dist=_int64(tables.candidate_dist),
        next_hop=_int64(tables.next_hop), candidate_of=candidate_of)


def compile_steps(responders: Sequence[CompiledModel], n_targets: int, n_nodes: int) -> Steps:
    n_modes = np.array([c.n_modes for c in responders], dtype=np.int64)
    n_slots = max(c.n_slots for c in responders)
    n_codes = n_targets * int(n_modes.max()) * n_nodes
    shape = (len(responders), n_codes, n_slots)
    prob, cum = np.zeros(shape), np.ones(shape)
    code, node = np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64)
    for r, c in enumerate(responders):
        slots = c.n_slots
        for b in range(n_targets):
            for m in range(c.n_modes):
                rows = slice((b * c.n_modes + m) * n_nodes, (b * c.n_modes + m + 1) * n_nodes)
                j = c.next_node[b, m].astype(np.int64)
                prob[r, rows, :slots] = c.prob[b, m]
                cum[r, rows, :slots] = c.cum[b, m]
                node[r, rows, :slots] = j
                code[r, rows, :slots] = (b * c.n_modes + c.next_mode[b, m]) * n_nodes + j
    order = np.argsort(prob == 0.0, axis=2, kind="stable")
    return Steps(*(np.ascontiguousarray(np.take_along_axis(a, order, axis=2))
                   for a in (prob, cum, code, node)), n_modes=n_modes)


def compile_reach(tables: GraphTables, sensor: Sensor) -> Reach:
    views = sensor.views(tables)
    return Reach(start=views.start, nodes=views.nodes, detect=views.detect,
                 confirm=views.confirm, exact=sensor.exact, hops=views.hops,
                 own_node=views.hops == 0)


def compile_model(tables: GraphTables, responders: Sequence[CompiledModel],
                  prior: np.ndarray, sensor: Sensor) -> Model:
    """The model the kernels read, from the scenario's tables, the drone's compiled
    responder models (one per responder) and the sensor."""
    return Model(world=compile_world(tables),
                 steps=compile_steps(responders, len(tables.target_index), tables.n_nodes),
                 reach=compile_reach(tables, sensor),
                 prior=np.ascontiguousarray(prior, dtype=np.float64))
