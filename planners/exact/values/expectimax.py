"""Exact expectimax over the drone's filter belief, a few moves deep, with the best candidate
tour as the value of a leaf: what each move is worth when every observation it can bring is
weighed by the probability the belief gives it. The lookahead plays it; the learned drone's
features read its one-move values."""

from __future__ import annotations

from planners.beliefs.base import Belief
from planners.exact.values.tour_value import seen_target_value, tour_value


def move_costs(tables, belief: Belief, steps_taken: int, limit: int, failure_penalty: float,
               depth: int) -> dict[int, float]:
    """Every legal move's expected steps until the drone stands on the target (a failure
    charged ``limit + failure_penalty``), from ``belief`` ``steps_taken`` steps in, with
    ``depth`` moves of expectimax (the move itself included) and then the best tour."""
    return {a: move_cost(tables, belief, a, steps_taken, limit, failure_penalty, depth)
            for a in range(tables.n_actions) if tables.action_mask[belief.drone, a]}


def belief_cost(tables, belief: Belief, steps_taken: int, limit: int, failure_penalty: float,
                depth: int) -> float:
    """The expected cost of ``belief`` under the best of ``depth`` moves, then touring."""
    if steps_taken >= limit:
        return limit + failure_penalty
    if depth == 0:
        return tour_value(tables, belief.drone, belief.target_weights(), steps_taken, limit,
                          failure_penalty).expected_cost
    return min(move_costs(tables, belief, steps_taken, limit, failure_penalty, depth).values())


def move_cost(tables, belief: Belief, action: int, steps_taken: int, limit: int,
              failure_penalty: float, depth: int) -> float:
    """One move's expected cost (see :func:`move_costs`)."""
    total = 0.0
    for observation, probability, after in belief.outcomes(action):
        if observation.target == observation.drone:  # standing on it: found
            total += probability * (steps_taken + 1)
        elif observation.target >= 0:  # seen within range: a shortest walk to it
            total += probability * seen_target_value(
                tables, observation.drone, observation.target, steps_taken + 1, limit,
                failure_penalty).expected_cost
        else:
            total += probability * belief_cost(tables, after, steps_taken + 1, limit,
                                               failure_penalty, depth - 1)
    return total
