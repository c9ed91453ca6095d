"""What POMCP's compiled search reads and writes besides the model, as named tuples: the
tree, the beliefs at its nodes, the buffers an update reuses, the beliefs a chES rollout
carries, and one decision's settings. The search kernel reads every field by name."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TreeArrays(NamedTuple):
    """History nodes ``h`` and action nodes ``q = h_first_q[h] + a``; the observation
    children of an action node form a sibling list."""

    h_visits: np.ndarray
    h_first_q: np.ndarray
    h_obs: np.ndarray
    h_sibling: np.ndarray
    q_visits: np.ndarray
    q_value: np.ndarray
    q_child: np.ndarray
    #: history nodes, action nodes, simulations done, simulated steps, simulations that
    #: found the target
    counters: np.ndarray


class NodeBeliefs(NamedTuple):
    """The beliefs cached at history nodes (see :mod:`planners.pomcp.tree_beliefs`)."""

    node_w: np.ndarray
    node_h: np.ndarray
    node_start: np.ndarray
    node_koff: np.ndarray
    #: bit 1: the node's whole belief is in the pool; bit 2: its prediction is
    node_full: np.ndarray
    #: the step that made a node: (parent, drone node, target seen, responders seen...)
    node_step: np.ndarray
    pred_w: np.ndarray
    pred_start: np.ndarray
    pred_koff: np.ndarray
    pool_codes: np.ndarray
    pool_probs: np.ndarray
    pool_used: np.ndarray


class Workspace(NamedTuple):
    """Buffers a belief update reuses, returned as they came (``scratch`` zeroed per
    responder's code; ``detect`` and ``confirm`` zeroed per node: the chance of seeing a
    responder there, and of confirming the survivor, from where the drone is)."""

    scratch: np.ndarray
    detect: np.ndarray
    confirm: np.ndarray
    touched: np.ndarray
    work: np.ndarray


class RolloutBeliefs(NamedTuple):
    """chES's rollout beliefs, alternating between two halves of one buffer."""

    w: np.ndarray
    koff: np.ndarray
    start: np.ndarray
    codes: np.ndarray
    probs: np.ndarray
    used: np.ndarray


class HarmArrays(NamedTuple):
    """The safety objective's arrays: P(an unmarked hazard) per node (the drone's hazard map;
    a marked one, 1, harms a responder that ignores it), and per node the simulation that
    last sensed it or saw it harm (a simulation charges a responder's step into a node it has
    not sensed, once)."""

    p: np.ndarray
    sensed: np.ndarray


class SearchSettings(NamedTuple):
    """One decision's settings, as the kernel's ids (see :mod:`planners.pomcp.config`)."""

    max_depth: int
    discount: float
    ucb_c: float
    rollout_policy: int
    rollout_act: int
    observe_bonus: float
    step_reward: float
    find_reward: float
    fail_reward: float
    leaf_tour: bool
    bonus_mode: int
    entropy_kind: int
    entropy_weight: float
    n_states: int
    drop_below: float
    #: room a simulation may need in the belief pool
    pool_reserve: int
    #: what a simulated harm costs, in the objective's reward (0: the survivor alone)
    harm_reward: float = 0.0
