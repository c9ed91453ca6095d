"""``optimal``: the drone that plays the exact solver's policy, for small scenarios.

Each decision is the solver's best move from the drone's own belief (the exact filter, updated
as the solver's beliefs are, so it is found in the solver's belief graph): what it has not
solved yet it solves then. One solver serves every episode of the same kind in a process
(evaluation builds a policy per episode), so later episodes reuse its graph.
"""

from __future__ import annotations

from dataclasses import dataclass

from planners.beliefs.base import DroneObservation
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.search.compiled_solver import CompiledSolver
from planners.exact.solver import DEFAULT_NODE_BUDGET, SolverBudgetError, check_solvable
from planners.policy_config import PolicyConfig
from responders import from_config

#: the process's solvers, by scenario, assumed models, sensor, step limit and budget (each
#: keeps its scenario, so the id in its key stays that scenario's)
_SOLVERS: dict[tuple, CompiledSolver] = {}


@dataclass(frozen=True)
class OptimalConfig(PolicyConfig):
    """The optimal drone's parameters.

    Attributes:
        node_budget: the most belief nodes its solver may store.
    """

    node_budget: int = DEFAULT_NODE_BUDGET

    def __post_init__(self) -> None:
        budget = self.node_budget
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise ValueError(f"optimal node_budget={budget!r}: must be a positive integer")


class OptimalPolicy(DronePolicy):
    """``OptimalPolicy(node_budget=...)`` (:class:`OptimalConfig`): refuses, naming the
    scenario's size, a scenario too large to solve exactly
    (:func:`planners.exact.solver.check_solvable`) at reset, and one whose belief space needs
    more than ``node_budget`` belief nodes to solve when it gets there."""

    name = "optimal"
    Config = OptimalConfig

    def __init__(self, *args, **params) -> None:
        super().__init__(*args, **params)
        self.solver: CompiledSolver | None = None

    def _start(self, setup: EpisodeSetup) -> None:
        sc = setup.scenario
        try:
            check_solvable(sc, setup.limit)
        except ValueError as exc:
            raise ValueError(f"policy optimal: {exc}") from None
        models = tuple(from_config(m) for m in setup.assumed_models)
        key = (id(sc), models, setup.sensor, setup.limit, self.config.node_budget)
        solver = _SOLVERS.get(key)
        if solver is None or solver.scenario is not sc:
            solver = CompiledSolver(sc, models, sensor=setup.sensor, limit=setup.limit,
                                    node_budget=self.config.node_budget)
            _SOLVERS[key] = solver
        self.solver = solver

    def _shared(self) -> tuple:
        return (self.solver,)

    def _choose(self, obs: DroneObservation) -> int:
        try:
            action = self.solver.best_action(self.belief, self.step)
        except SolverBudgetError as exc:
            raise ValueError(f"policy optimal: {exc}") from None
        self.info = {"solver_nodes": self.solver.nodes}
        return action
