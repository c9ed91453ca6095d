"""Where the responders are heading, as risk: the expected harm each unmarked cell threatens,
step by step, and what a drone path averts of it.

The drone's belief gives each responder's states under each candidate target (where it is, what
it believes, its mode); moving them forward with the responders' own model (as they plan, around
the hazards marked now) gives the expected number of times a responder steps into each cell at
each step ahead. Times the cell's probability of an unmarked hazard (the drone's hazard map),
that is the harm the cell threatens then. A drone that senses the cell first marks the hazard
(with its detection probability), and the responder then plans around it: the harm is averted.

The prediction weighs each candidate by the belief's target posterior, which is what the
drone has learnt of the responders' goals (goal recognition), or, for comparison, uniformly
over the candidates still possible (``intention="uniform"``: the same planner blind to where the
responders are heading).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planners.beliefs.exact_filter import CompleteFilter
from planners.beliefs.hazard_map import HazardMap

#: how the route prediction weighs the candidates: by the target posterior, or uniformly
INTENTIONS = ("belief", "uniform")


def likely_route(belief: CompleteFilter, r: int, k: int, limit: int) -> list[int]:
    """Responder ``r``'s route to candidate ``k`` as it plans it (around the marks it knows),
    from its most probable node under ``k``: that node, then up to ``limit`` steps; empty
    where the belief holds no state of it under ``k``."""
    codes, probs = belief.factors[r].segment(int(k))
    if len(codes) == 0:
        return []
    their = belief.fm.compiled[r].scenario.tables
    route = [int(codes[int(np.argmax(probs))] % belief.fm.n_nodes)]
    while len(route) <= limit:
        action = int(their.next_hop[k, route[-1]])
        if action == 0:
            break
        route.append(int(their.action_next[route[-1], action]))
    return route


def entries_ahead(belief: CompleteFilter, horizon: int, intention: str = "belief"
                  ) -> np.ndarray:
    """``[k, t, node]``: the expected number of steps into each node (from another) that the
    responders take at step ``t + 1`` from now with the survivor at candidate ``k`` (weighted
    by the candidate's probability), over ``horizon`` steps, under the belief's model (the
    marks it knows)."""
    if intention not in INTENTIONS:
        raise ValueError(f"intention={intention!r}: one of {', '.join(INTENTIONS)}")
    fm = belief.fm
    steps = fm.model.steps
    n_nodes = fm.n_nodes
    active = belief.w > 0
    weights = np.where(active, belief.w, 0.0) if intention == "belief" else \
        active / max(active.sum(), 1)
    out = np.zeros((len(weights), horizon, n_nodes))
    for r, factor in enumerate(belief.factors):
        for k in np.flatnonzero(weights > 0):
            codes, probs = factor.segment(int(k))
            mass = np.zeros(steps.prob.shape[1])
            np.add.at(mass, codes, weights[k] * probs)
            for t in range(horizon):
                here = np.flatnonzero(mass > 0)
                if here.size == 0:
                    break
                moved = mass[here, None] * steps.prob[r, here]
                to_node = steps.node[r, here]
                entering = (to_node != (here % n_nodes)[:, None]) & (moved > 0)
                np.add.at(out[k, t], to_node[entering], moved[entering])
                mass = np.zeros_like(mass)
                live = moved > 0
                np.add.at(mass, steps.code[r, here][live], moved[live])
    return out


def threatened_harm(belief: CompleteFilter, hazard_map: HazardMap, horizon: int,
                    intention: str = "belief") -> np.ndarray:
    """``[k, t, node]``: the expected harm each node threatens at step ``t + 1`` with the
    survivor at candidate ``k``: the responders' entries into it times its probability of an
    unmarked hazard."""
    p = hazard_map.probabilities.copy()
    if hazard_map.marked:
        p[list(hazard_map.marked)] = 0.0
    return entries_ahead(belief, horizon, intention) * p[None, None, :]


def path_harm(threat: np.ndarray, views: Sequence[tuple[Sequence[int], Sequence[float]]],
              ends: Sequence[int] | None = None) -> float:
    """The expected harm left when the drone senses ``views[s]`` after its step ``s + 1``
    (the cells its sensor reaches from the path's cell, and the chance it sees a hazard on
    each), of ``threat`` (``[k, t, node]``): an entry at step ``t`` into a cell is averted by
    each sensing of the cell at an earlier step, with its chance; after the path, the drone
    senses nothing more. With
    the survivor at candidate ``k`` the episode ends at the path's step ``ends[k] + 1`` (where
    it reaches the candidate; past the path: never), and no harm comes after."""
    horizon = threat.shape[1]
    left = threat.copy()
    for s, (cells, chances) in enumerate(views[:horizon - 1]):
        cells = np.asarray(cells, dtype=np.int64)
        left[:, s + 1:, cells] *= 1.0 - np.asarray(chances, dtype=np.float64)
    if ends is not None:
        for k, end in enumerate(ends):
            left[k, end + 1:] = 0.0
    return float(left.sum())
