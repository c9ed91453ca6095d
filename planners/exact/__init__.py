"""Exact values: the certified optimum of small scenarios (expectimax over the exact belief)
and the candidate-tour value that bounds it and values planning leaves."""

from __future__ import annotations

from planners.exact.solver import BeliefSolver, Bounds, SolverBudgetError, SolveResult
from planners.exact.tour_value import TourValue, tour_value

__all__ = ["BeliefSolver", "Bounds", "SolveResult", "SolverBudgetError", "TourValue",
           "tour_value"]
