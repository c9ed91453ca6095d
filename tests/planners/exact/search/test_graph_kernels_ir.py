"""A guard for the bound search's speed: no reference counting on the path a trial walks.

A trial visits a node per step (its bounds backed up on the way down and again on the way
up) and expands one only now and then. numba counts a reference for every array handed to
a helper, at every call, atomically; when ``backup`` read each outcome's bounds through such
a helper, nearly all of its time went there (1.7 us a call on 4-connected ``small``,
0.09 us without). The trial loop may count references only around the calls that do a
node's worth of work (expanding one, making an outcome a node).
"""

from __future__ import annotations

import numba

from airsar_marl import make_scenario
from llvm_loops import function_blocks, refcounts_in_loops
from planners.exact.search import graph_kernels as gk
from planners.exact.search.compiled_solver import CompiledSolver

#: a node's worth of work: the trial loop may count references around these calls
ONCE_PER_NODE = ("6expand", "11materialize")


def _blocks(function, signature):
    """The basic blocks of ``function`` compiled afresh (numba shows no IR for cached code)."""
    fresh = numba.njit(function.py_func)
    fresh.compile(signature)
    return function_blocks(fresh.inspect_llvm(signature),
                           f"planners.exact.search.graph_kernels.{function.__name__}")


def test_a_trial_and_a_backup_count_no_references_in_their_loops():
    solver = CompiledSolver(make_scenario("small"), ["goal_seeker"])
    solver.solve(time_budget_s=0.1)
    graph = numba.typeof(solver._arrays.as_tuple())
    backup = _blocks(gk.backup, (graph, numba.int64, numba.float64))
    assert len(backup) > 10  # the real function, not its wrapper
    assert refcounts_in_loops(backup, ()) == []
    assert gk.run_trials.signatures
    for signature in gk.run_trials.signatures:
        trials = _blocks(gk.run_trials, signature)
        assert len(trials) > 30
        assert refcounts_in_loops(trials, ONCE_PER_NODE) == []
