"""Tiny scenarios and a reference value shared by the exact solver's tests."""

from __future__ import annotations

from airsar_marl import Scenario, square_grid
from planners.exact.tour_value import seen_target_value


def grid4(limit=7):
    """A 4x4 grid, symmetric about its diagonal: the drone on it, the responder at one of
    two mirrored nodes, a candidate in each corner."""
    return Scenario(square_grid(4, 4), (1, 1), ((2, 1), (1, 2)),
                    ((0, 0), (0, 3), (3, 0), (3, 3)), limit, name="grid4")


def move_value(reference, belief, t: int, action: int) -> float:
    """The expected steps of ``action`` from ``belief`` after ``t`` steps, played optimally
    after it: the reference solver's optimum of every belief it leads to."""
    scenario = reference.scenario
    value = 0.0
    for obs, p, after in belief.outcomes(action):
        if obs.target >= 0:
            value += p * seen_target_value(scenario.tables, obs.drone, obs.target, t + 1,
                                           reference.limit, 0.0).expected_cost
        else:
            value += p * reference.exact(after, t + 1).upper
    return value
