"""Certified bounds on a scenario's optimum within a time budget, as ``airsar solve``,
``airsar report --optimum`` and ``airsar bench solver`` give them: the bound search over the
drone's exact beliefs (:class:`planners.exact.CompiledSolver`), whose lower bound is the only
one there is, and whose upper bound is its best policy found; and the exact values of drone
policies that play better than the policies the search finds
(:class:`planners.exact.policy_value.PolicyEvaluation`), the least of which is the upper bound.
With more than one core the policies are valued in a process of their own beside the search,
so that the search gets the whole budget and the policies share it in turn; on one core they
follow the search.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event as ProcessEvent
from typing import Any

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor
from evaluation.results.policy_labels import entry_label
from planners.exact.policy_value import PolicyBound, PolicyEvaluation
from planners.exact.search.compiled_solver import (
    DEFAULT_MEMORY_GIB,
    INTERRUPTED,
    CompiledSolver,
    warm_up_scenario,
)
from planners.exact.solver import SolveResult
from planners.policies.registry import policy_from_entry
from responders import ResponderModel

#: seconds the bounds of one world get when a report grades configurations against them
GRADING_BUDGET_S = 60.0
#: seconds a bound policy is valued for between two looks at whether the search has ended
POLICY_SLICE_S = 0.5
#: seconds past the deadline the policies' process may take to hand its bounds over
HANDOVER_S = 10.0
#: what building a bound policy for a scenario raises where it cannot be valued there
_UNBUILDABLE = (ValueError, TypeError, ImportError)


def _bound_policies() -> tuple[Mapping[str, Any], ...]:
    return ({"name": "lookahead", "depth": 2, "failure_penalty": 0.0}, {"name": "watch"})


@dataclass(frozen=True)
class BoundsConfig:
    """How a time budget is spent on certified bounds.

    Attributes:
        policies: the drone policies (entries as experiment files name them) whose exact
            values bound the optimum from above, evaluated in turn, beside the search or
            with the time it leaves. By default the lookahead two moves deep, charged as the
            solver charges (``failure_penalty`` 0), and the watch planner: on ``building``
            and ``large`` each plays better than any policy the search finds within its
            budget.
        policy_share: where the policies are valued after the search (one core, or
            ``beside_search`` False), the share of the time budget kept for them (the search
            gets the rest, and what it leaves when its memory stops it goes to the policies
            too).
        beside_search: value the policies in a process beside the search, each in turn with
            a share of the whole budget, where this process has more than one core and can
            fork (:func:`beside_search_possible`).
    """

    policies: tuple[Mapping[str, Any], ...] = field(default_factory=_bound_policies)
    policy_share: float = 0.2
    beside_search: bool = True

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
                     sensor: Sensor = DEFAULT_SENSOR, limit: int | None = None,
                     time_budget_s: float | None = None, memory_gib: float = DEFAULT_MEMORY_GIB,
                     config: BoundsConfig | None = None) -> CertifiedBounds:
    """Certified bounds on the optimal expected steps of ``scenario`` under ``models`` (the
    responders' models, as the drone assumes them): the optimum where the search ends
    (without ``time_budget_s`` it runs to the end, and no policy is needed), else the
    search's lower bound and the least upper bound of the search and ``config``'s policies
    within ``time_budget_s`` seconds in all."""
    config = config or BoundsConfig()
    valued = _PolicyValues(config.policies, scenario, models, sensor, limit)
    solver = CompiledSolver(scenario, models, sensor=sensor, limit=limit,
                            memory_gib=memory_gib)
    if time_budget_s is not None:
        valued.warm_up()
    start = time.perf_counter()  # as the search's clock: after its and the policies' compiling
    if time_budget_s is None or not config.policies:
        result = solver.solve(time_budget_s=time_budget_s)
    elif config.beside_search and beside_search_possible():
        result = _search_beside_policies(solver, valued, start + time_budget_s)
    else:
        result = solver.solve(time_budget_s=time_budget_s * (1 - config.policy_share))
        if not result.exact and result.stopped != INTERRUPTED and \
                valued.run(start + time_budget_s, threading.Event()):
            result = dataclasses.replace(result, stopped=INTERRUPTED)
    search_seconds = result.seconds
    if result.exact:
        return CertifiedBounds(result, "search", (), (), solver, search_seconds)
    upper_from = "search"
    for bound in valued.bounds:
        if bound.upper < result.upper:
            result = dataclasses.replace(result, upper=bound.upper,
                                         success_prob=bound.success_prob)
            upper_from = bound.label
    if time_budget_s is not None:
        result = dataclasses.replace(result, seconds=time.perf_counter() - start)
    return CertifiedBounds(result, upper_from, tuple(valued.bounds), tuple(valued.refused),
                           solver, search_seconds)


def beside_search_possible() -> bool:
    """Whether the policies can be valued beside the search: more than one core for this
    process, and processes that can be forked."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    return cores > 1 and "fork" in multiprocessing.get_all_start_methods()


def _search_beside_policies(solver: CompiledSolver, valued: _PolicyValues, deadline: float
                            ) -> SolveResult:
    """The search until ``deadline`` (``time.perf_counter``) while ``valued`` values the
    policies in a process forked for them (a process, not a thread: a thread valuing the
    lookahead beside the search halved its nodes); their bounds are kept in ``valued``. The
    policies stop where the search ends."""
    context = multiprocessing.get_context("fork")  # (fast, and nothing is pickled in)
    stop = context.Event()
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=valued.run_and_send, args=(deadline, stop, sender),
                              daemon=True)
    process.start()
    sender.close()
    try:
        result = solver.solve(time_budget_s=max(0.0, deadline - time.perf_counter()))
        if result.stopped == INTERRUPTED:  # the policies' bounds so far, at once
            stop.set()
            deadline = time.perf_counter()
        if not result.exact:  # (where it is, no policy is needed)
            _receive(valued, receiver, process, deadline)
        return result
    finally:
        stop.set()
        process.join(1.0)
        if process.is_alive():
            process.terminate()


def _receive(valued: _PolicyValues, receiver: Connection, process: BaseProcess,
             deadline: float) -> None:
    """The policies' bounds and refusals from their process into ``valued``, or why there
    are none."""
    try:
        if receiver.poll(max(0.0, deadline - time.perf_counter()) + HANDOVER_S):
            valued.bounds, valued.refused = receiver.recv()
        else:
            valued.refused.append(f"the bound policies: no bounds {HANDOVER_S:g} s after "
                                  "the budget")
    except EOFError:  # the process ended without a word
        process.join(1.0)
        valued.refused.append(f"the bound policies: their process ended (exit code "
                              f"{process.exitcode}) without bounds")


class _PolicyValues:
    """The bound policies valued in turn, each with a share of the time left before a
    deadline, in slices of :data:`POLICY_SLICE_S` so that a stop event ends them between two;
    what they gave (:attr:`bounds`) and why a policy gave none on this scenario
    (:attr:`refused`). An entry no scenario could value (an unknown policy or parameter, a
    bad value) is refused at once, before any budget is spent."""

    def __init__(self, entries: Sequence[Mapping[str, Any]], scenario: Scenario,
                 models: Sequence[ResponderModel | str | dict], sensor: Sensor,
                 limit: int | None) -> None:
        for entry in entries:
            try:
                policy_from_entry(entry)
            except _UNBUILDABLE as exc:
                raise ValueError(f"bound policy: {exc}") from None
        self._entries = entries
        self._world = (scenario, models)
        self._setting = {"sensor": sensor, "limit": limit}
        self.bounds: list[PolicyBound] = []
        self.refused: list[str] = []

    def warm_up(self) -> tuple[str, ...]:
        """Each policy followed down one history of :func:`warm_up_scenario`, so that its
        compiled code is built (or loaded from numba's cache) before a budget's clock starts,
        as the search's is; the labels of those followed. A policy that cannot be played
        there is left to :meth:`run`, which names why it gives no bound."""
        scenario = warm_up_scenario()
        warmed = []
        for entry in self._entries:
            try:
                PolicyEvaluation(scenario, ["goal_seeker"],
                                 policy_from_entry(entry)).run(max_histories=1)
            except _UNBUILDABLE:
                continue
            warmed.append(entry_label(entry))
        return tuple(warmed)

    def run(self, deadline: float, stop: threading.Event | ProcessEvent) -> bool:
        """Value every policy that can be valued until ``deadline`` (``time.perf_counter``)
        or ``stop`` (an event) is set; whether an interrupt stopped them (the bounds so far
        are kept)."""
        evaluations = []
        for entry in self._entries:
            label = entry_label(entry)
            try:
                evaluations.append(PolicyEvaluation(*self._world, policy_from_entry(entry),
                                                    label=label, **self._setting))
            except _UNBUILDABLE as exc:
                self.refused.append(f"{label}: {exc}")
        for i, evaluation in enumerate(evaluations):
            until = time.perf_counter() + \
                max(0.0, deadline - time.perf_counter()) / (len(evaluations) - i)
            bound = evaluation.run(max_histories=0)
            seconds, interrupted = 0.0, False
            try:
                while not (stop.is_set() or evaluation.finished) and \
                        time.perf_counter() < until:
                    bound = evaluation.run(min(until - time.perf_counter(), POLICY_SLICE_S))
                    seconds += bound.seconds
            except KeyboardInterrupt:  # the last slice's bound stands
                interrupted = True
            self.bounds.append(dataclasses.replace(bound, seconds=seconds))
            if interrupted:
                return True
        return False

    def run_and_send(self, deadline: float, stop: ProcessEvent, sender: Connection) -> None:
        """:meth:`run`, then its bounds and refusals sent down ``sender`` (a pipe's end): in
        the policies' own process. A failure that stops them is sent as a refusal; an
        interrupt is the parent's to handle (it stops this process)."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self.run(deadline, stop)
        except Exception as exc:  # any failure: the bounds so far stand
            self.refused.append(f"the bound policies: {type(exc).__name__}: {exc}")
        sender.send((self.bounds, self.refused))
        sender.close()
