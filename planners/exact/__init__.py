"""Exact values: the certified optimum of small scenarios (expectimax over the exact belief),
the check of what is small enough, and the candidate-tour values that bound it and value
planning leaves, and the few-move expectimax over them."""

from __future__ import annotations

from planners.exact.expectimax import belief_cost, move_cost, move_costs
from planners.exact.solver import (
    MAX_SIZE,
    BeliefSolver,
    Bounds,
    SolverBudgetError,
    SolveResult,
    check_solvable,
    exact_size,
    is_solvable,
)
from planners.exact.tour_value import TourValue, seen_target_value, tour_value

__all__ = ["MAX_SIZE", "BeliefSolver", "Bounds", "SolveResult", "SolverBudgetError",
           "TourValue", "belief_cost", "check_solvable", "exact_size", "is_solvable",
           "move_cost", "move_costs", "seen_target_value", "tour_value"]
