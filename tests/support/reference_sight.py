"""Slow, obviously-correct references for what the drone's sensor senses: line of sight by
exact segment-square clipping in fractions, hop distances by networkx, and the fall-off by
its formula, never the compiled tables the library reads."""

from __future__ import annotations

import math
from fractions import Fraction

import networkx as nx
import numpy as np


def meets(p0, p1, cell) -> bool:
    """Whether the closed segment p0-p1 meets the closed unit square around ``cell``'s centre:
    Liang-Barsky clipping in exact fractions."""
    lo, hi = Fraction(0), Fraction(1)
    for axis in (0, 1):
        start, delta = Fraction(p0[axis]), Fraction(p1[axis] - p0[axis])
        low, high = Fraction(cell[axis]) - Fraction(1, 2), Fraction(cell[axis]) + Fraction(1, 2)
        if delta == 0:
            if not low <= start <= high:
                return False
            continue
        t0, t1 = (low - start) / delta, (high - start) / delta
        lo, hi = max(lo, min(t0, t1)), min(hi, max(t0, t1))
    return lo <= hi


def brute_force_view(mask: np.ndarray, radius: float) -> dict[tuple, set[tuple]]:
    """Every free cell's view: the free cells within the radius whose segment meets no
    blocked cell of the grid (the grid's border is a wall)."""
    rows, cols = mask.shape
    free = [tuple(int(x) for x in c) for c in np.argwhere(mask)]
    blocked = [(r, c) for r in range(-1, rows + 1) for c in range(-1, cols + 1)
               if not (0 <= r < rows and 0 <= c < cols) or not mask[r, c]]
    view = {}
    for a in free:
        view[a] = {b for b in free if np.hypot(a[0] - b[0], a[1] - b[1]) <= radius + 1e-9
                   and not any(meets(a, b, w) for w in blocked if _near(a, b, w))}
    return view


def _near(a, b, cell) -> bool:
    """Whether ``cell`` lies in the segment's bounding box grown by one (no other cell can
    meet it: a shortcut, not a rule)."""
    return all(min(a[i], b[i]) - 1 <= cell[i] <= max(a[i], b[i]) + 1 for i in (0, 1))


def fallen_off(sensor, prob: float, distance: float) -> float:
    if sensor.falloff == "linear":
        return prob * max(0.0, 1.0 - distance / sensor.falloff_scale)
    if sensor.falloff == "exponential":
        return prob * math.exp(-distance / sensor.falloff_scale)
    return prob


def sight_chances(scenario, sensor):
    """``chance(drone, node, survivor)``: the chance that the drone on node index ``drone``
    sees a responder on ``node`` (confirms the survivor there, with ``survivor``), from
    the sensor's definition."""
    tb = scenario.tables
    far = max(sensor.range, sensor.survivor_range)
    if sensor.kind == "los":
        mask = np.zeros(tuple(scenario.graph.graph["shape"]), dtype=bool)
        for cell in tb.nodes:
            mask[cell] = True
        view = brute_force_view(mask, far)

        def distance(a, b):
            return math.hypot(a[0] - b[0], a[1] - b[1]) if b in view[a] else math.inf
    else:
        lengths = dict(nx.all_pairs_shortest_path_length(scenario.graph, cutoff=far))

        def distance(a, b):
            return lengths[a].get(b, math.inf)

    def chance(drone, node, survivor=False):
        d = distance(tb.nodes[drone], tb.nodes[node])
        reach, prob = (sensor.survivor_range, sensor.survivor_prob) if survivor else \
            (sensor.range, sensor.detection_prob)
        return fallen_off(sensor, prob, d) if d <= reach + 1e-9 else 0.0

    return chance
