"""Every compiled kernel reads the model, and its other named tuples, by field name: a test
that fails when one reads a tuple by position (``problem[3]``), unpacks it or spreads it."""

from __future__ import annotations

import importlib
import pkgutil
import typing
from types import SimpleNamespace

import numba
import numpy as np
import pytest

import planners
from airsar_marl import make_scenario
from evaluation.running.episode import run_episode
from planners.exact.search.compiled_solver import CompiledSolver
from positional_reads import (
    find_tuple_params,
    kernels_of,
    package_kernels,
    positional_reads,
    tuple_fields,
)

_DEMO = '''
@njit(cache=True)
def old_style(problem, graph, n):
    limit = problem[0][0]
    node_int, node_w = graph[0], graph[2]
    return limit + node_int[n, 0] + node_w[n, 0]

@njit(cache=True)
def unpacks(model, steps):
    a, b = steps
    return helper(*model) + a + b

@njit(cache=True)
def by_name(model, counters):
    world = model.world
    return world.n_nodes + world.target_dist[0, counters[0]] + model.world.next_hop[0, 1]

@njit(cache=True)
def hands_on(model):
    return by_name(model, model.world.n_legal)

@njit(cache=True)
def nested(model):
    return model.world[0]
'''


class _Demo(typing.NamedTuple):
    world: int
    n_nodes: int


def _demo_reads(compiled=None):
    kernels = kernels_of(_DEMO, "demo")
    fields, nested = tuple_fields([_Demo, typing.NamedTuple("World", [("n_nodes", int)])])
    nested = nested | {"world"}
    find_tuple_params(kernels, compiled or {}, fields, nested)
    return {name: positional_reads(k, nested) for name, k in kernels.items()}, kernels


def test_the_check_finds_reads_by_position_and_passes_reads_by_name():
    tuple_type = numba.typeof((1, np.zeros(2)))
    # what numba's dispatcher shows: the types it compiled for
    signed = SimpleNamespace(signatures=[(tuple_type, tuple_type, numba.int64)])

    def code(found):
        return sorted(read.split(": ", 1)[1] for read in found)

    reads, kernels = _demo_reads({"old_style": signed, "unpacks": signed})
    assert kernels["old_style"].tuples == {"problem", "graph"}
    assert code(reads["old_style"]) == ["graph[0]", "graph[2]", "problem[0]"]
    assert code(reads["unpacks"]) == ["*model", "a, b = steps"]
    assert reads["by_name"] == [] and reads["hands_on"] == []
    assert kernels["by_name"].tuples >= {"model", "world"}  # an alias of a tuple field
    assert "counters" not in kernels["by_name"].tuples  # an array indexed by a constant
    assert code(reads["nested"]) == ["model.world[0]"]
    # without the signatures, nothing tells old_style's arguments are tuples
    assert _demo_reads()[0]["old_style"] == []


def _planner_modules():
    return [importlib.import_module(info.name)
            for info in pkgutil.walk_packages(planners.__path__, "planners.")]


def _kernel_modules():
    return [module for module in _planner_modules()
            if "njit" in (module.__loader__.get_source(module.__name__) or "")]


def _named_tuples(modules):
    return {obj for module in modules for obj in vars(module).values()
            if isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields")
            and obj.__module__.startswith("planners.")}


@pytest.fixture(scope="module")
def every_kernel_compiled():
    """Run the kernels once, so that their compiled signatures are known: POMCP with tree
    beliefs (whole and lazy), the particles, the watch planner and the bound search."""
    small = make_scenario("small")
    for entry in ({"name": "pomcp", "simulations": 30, "exploration": "chES"},
                  {"name": "pomcp", "simulations": 30, "rollout": "dpRS"},
                  {"name": "pomcp", "simulations": 30, "belief": "particles"},
                  {"name": "watch"}):
        run_episode(small, planners.policy_from_entry(entry), ["goal_seeker"], seed=0,
                    max_steps=2)
    CompiledSolver(small, ["goal_seeker"]).solve(time_budget_s=2.0)


def test_no_kernel_reads_a_tuple_by_position(every_kernel_compiled):
    modules = _kernel_modules()
    classes = _named_tuples(_planner_modules())
    assert {"Model", "World", "Steps", "Reach", "TreeArrays", "SolverProblem",
            "SearchGraph"} <= {c.__name__ for c in classes}
    fields, nested = tuple_fields(classes)
    kernels, compiled, resolve = package_kernels(modules)
    find_tuple_params(kernels, compiled, fields, nested, resolve)
    reads = [read for kernel in kernels.values() for read in positional_reads(kernel, nested)]
    readers = {key for key, kernel in kernels.items() if kernel.tuples}
    # the check saw the model's readers, those called from Python and those called by kernels
    assert {"planners.pomcp.search_kernel.search", "planners.pomcp.tree_beliefs.update_into",
            "planners.exact.search.graph_kernels.expand", "planners.model.predict.predict_segment",
            "planners.policies.watch_kernel.path_value",
            "planners.exact.search.colocation_bound.walk_collections"} <= readers
    assert reads == []
