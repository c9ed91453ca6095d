"""Exact values: the certified optimum of small scenarios (expectimax over the exact belief),
the check of what is small enough, and the candidate-tour values that bound it and value
planning leaves."""

from __future__ import annotations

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
           "TourValue", "check_solvable", "exact_size", "is_solvable", "seen_target_value",
           "tour_value"]
