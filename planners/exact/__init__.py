"""Exact values: certified bounds on the optimum of any scenario and the optimum itself where
the search ends (the compiled bound search over the exact belief, and the Python expectimax
it is tested against), the check of what is small enough to solve without a time budget, the
candidate-tour values that bound it and value planning leaves, the few-move expectimax over
them, and the exact value of a drone policy (an upper bound on the optimum)."""

from __future__ import annotations

from planners.exact.policy_value import PolicyBound, PolicyEvaluation
from planners.exact.search.compiled_solver import CompiledSolver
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
from planners.exact.values.expectimax import belief_cost, move_cost, move_costs
from planners.exact.values.tour_value import TourValue, seen_target_value, tour_value

__all__ = ["MAX_SIZE", "BeliefSolver", "Bounds", "CompiledSolver",
           "PolicyBound", "PolicyEvaluation", "SolveResult", "SolverBudgetError",
           "TourValue", "belief_cost", "check_solvable", "exact_size", "is_solvable",
           "move_cost", "move_costs", "seen_target_value", "tour_value"]
