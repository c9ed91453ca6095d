"""Certified bounds on a scenario's optimum within a time budget, as ``airsar solve``,
``airsar report --optimum`` and ``airsar bench solver`` give them: the bound search over the
drone's exact beliefs (:class:`planners.exact.CompiledSolver`), whose lower bound is the only
one there is, and whose upper bound is its best policy found; then, with the time left, the
exact values of drone policies that play better than the policies the search finds
(:class:`planners.exact.policy_value.PolicyEvaluation`), the least of which is the upper bound.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from airsar_marl import Scenario
from evaluation.policy_labels import entry_label
from planners.exact.policy_value import PolicyBound, PolicyEvaluation
from planners.exact.search.compiled_solver import DEFAULT_MEMORY_GIB, CompiledSolver
from planners.exact.solver import SolveResult
from planners.policies.registry import policy_from_entry
from responders import ResponderModel


def _bound_policies() -> tuple[Mapping[str, Any], ...]:
    return ({"name": "lookahead", "depth": 2, "failure_penalty": 0.0}, {"name": "watch"})


@dataclass(frozen=True)
class BoundsConfig:
    """How a time budget is spent on certified bounds.

    Attributes:
        policies: the drone policies (entries as experiment files name them) whose exact
            values bound the optimum from above, evaluated in turn with the time the search
            leaves. By default the lookahead two moves deep, charged as the solver charges
            (``failure_penalty`` 0), and the watch planner: on ``building`` and ``large``
            each plays better than any policy the search finds within its budget.
        policy_share: the share of the time budget kept for the policies (the search gets the
            rest, and what it leaves when its memory stops it goes to the policies too).
    """

    policies: tuple[Mapping[str, Any], ...] = field(default_factory=_bound_policies)
    policy_share: float = 0.2

    def __post_init__(self) -> None:
        if not (isinstance(self.policy_share, int | float) and 0 <= self.policy_share < 1):
            raise ValueError(f"policy_share={self.policy_share!r}: must be a number in [0, 1)")
        for entry in self.policies:
            if not isinstance(entry, Mapping) or not isinstance(entry.get("name"), str):
                raise ValueError(f"bound policy {entry!r}: must be a policy entry "
                                 "({\"name\": ..., parameters})")


@dataclass(frozen=True)
class CertifiedBounds:
    """The bounds: ``result`` (the search's, with its upper bound and success replaced by the
    best policy's where one does better; ``upper_from`` names it, "search" otherwise), each
    policy's bound, why a policy gave none, and the solver (its graph holds the optimal moves
    where the search ended), and the search's seconds (``result.seconds`` counts the
    policies' too)."""

    result: SolveResult
    upper_from: str
    policies: tuple[PolicyBound, ...]
    refused: tuple[str, ...]
    solver: CompiledSolver
    search_seconds: float


def certified_bounds(scenario: Scenario, models: Sequence[ResponderModel | str | dict], *,
                     sensor_range: int = 0, detection_prob: float = 1.0,
                     limit: int | None = None, time_budget_s: float | None = None,
                     memory_gib: float = DEFAULT_MEMORY_GIB,
                     config: BoundsConfig | None = None) -> CertifiedBounds:
    """Certified bounds on the optimal expected steps of ``scenario`` under ``models`` (the
    responders' models, as the drone assumes them): the optimum where the search ends
    (without ``time_budget_s`` it runs to the end, and no policy is needed), else the
    search's lower bound and the least upper bound of the search and ``config``'s policies
    within ``time_budget_s`` seconds in all."""
    config = config or BoundsConfig()
    solver = CompiledSolver(scenario, models, sensor_range=sensor_range,
                            detection_prob=detection_prob, limit=limit, memory_gib=memory_gib)
    start = time.perf_counter()  # as the search's clock: after its kernels are compiled
    search_budget = time_budget_s
    if time_budget_s is not None and config.policies:
        search_budget = time_budget_s * (1 - config.policy_share)
    result = solver.solve(time_budget_s=search_budget)
    search_seconds = result.seconds
    bounds: list[PolicyBound] = []
    refused: list[str] = []
    upper_from = "search"
    if time_budget_s is not None and not result.exact:
        evaluations = []
        for entry in config.policies:
            label = entry_label(entry)
            try:
                evaluations.append(PolicyEvaluation(
                    scenario, models, policy_from_entry(entry), sensor_range=sensor_range,
                    detection_prob=detection_prob, limit=solver.limit, label=label))
            except (ValueError, TypeError, ImportError) as exc:
                refused.append(f"{label}: {exc}")
        for i, evaluation in enumerate(evaluations):  # each in turn, with a share of what is left
            left = max(0.0, time_budget_s - (time.perf_counter() - start))
            bound = evaluation.run(left / (len(evaluations) - i))
            bounds.append(bound)
            if bound.upper < result.upper:
                result = dataclasses.replace(result, upper=bound.upper,
                                             success_prob=bound.success_prob)
                upper_from = bound.label
        result = dataclasses.replace(result, seconds=time.perf_counter() - start)
    return CertifiedBounds(result, upper_from, tuple(bounds), tuple(refused), solver,
                           search_seconds)
