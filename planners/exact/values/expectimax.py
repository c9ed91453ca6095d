"""Exact expectimax over the drone's filter belief, a few moves deep, with the best candidate
tour as the value of a leaf: what each move is worth when every observation it can bring is
weighed by the probability the belief gives it. The lookahead plays it; the learned drone's
features read its one-move values."""

from __future__ import annotations

from planners.beliefs.base import Belief
from planners.beliefs.exact_filter import CompleteFilter, TruncatedFilter
from planners.exact.values.tour_value import seen_target_value, tour_value

#: a last move that can show more outcomes than this (a camera's views) is valued from its
#: outcomes' target weights alone (:meth:`CompleteFilter.outcome_weights`), the same values
#: up to rounding; below, from its outcomes' beliefs, as deeper moves always are
LEAF_WEIGHTS_FROM = 64
#: the outcomes of a last move valued one by one; beyond (a camera over a team), two or more
#: responders seen at once are valued as one outcome, from above
MAX_LEAF_OUTCOMES = 4096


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
    if depth == 1 and _values_leaves_by_weights(belief, action):
        return _leaf_move_cost(tables, belief, action, steps_taken, limit, failure_penalty)[0]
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


def _values_leaves_by_weights(belief: Belief, action: int) -> bool:
    """Whether the exact filter's move shows more outcomes than :data:`LEAF_WEIGHTS_FROM`
    (aF truncates after an update, which moves its target weights: it keeps the beliefs)."""
    if not isinstance(belief, CompleteFilter) or isinstance(belief, TruncatedFilter):
        return False
    _, views, targets = belief.views(action)
    return len(views) ** belief.fm.n_responders * len(targets) > LEAF_WEIGHTS_FROM


def _leaf_move_cost(tables, belief: CompleteFilter, action: int, steps_taken: int, limit: int,
                    failure_penalty: float, max_outcomes: int = MAX_LEAF_OUTCOMES
                    ) -> tuple[float, float]:
    """A last move's expected cost from its outcomes' target weights, and the probability
    of the outcomes valued as one (see :meth:`CompleteFilter.outcome_weights`)."""
    drone, outcomes, merged = belief.outcome_weights(action, max_outcomes)
    total = 0.0
    for target, probability, weights in outcomes:
        if target == drone:  # standing on it: found
            total += probability * (steps_taken + 1)
        elif target >= 0:  # seen within range: a shortest walk to it
            total += probability * seen_target_value(
                tables, drone, target, steps_taken + 1, limit, failure_penalty).expected_cost
        elif steps_taken + 1 >= limit:
            total += probability * (limit + failure_penalty)
        else:
            total += probability * tour_value(tables, drone, weights, steps_taken + 1, limit,
                                              failure_penalty).expected_cost
    return total, merged
