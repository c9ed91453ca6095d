"""A guard for the search kernel's speed: no reference counting on its per-step path.

numba increments and decrements a reference count for every array handed to an inlined helper,
at every call, and LLVM cannot remove those atomic operations across the helper's loops: that
was three quarters of the search's time. The compiled search may touch reference counts only
around the calls whose own work dwarfs them (a new tree node's belief, a goal change, chES's
belief update), never in the tree or rollout step itself. A benchmark figure is not a test, but
this count is. (On the kernel this one replaced, where helpers taking arrays were inlined into
the loop, the check flags 51 blocks.)
"""

from __future__ import annotations

import numba
import pytest

from airsar_marl import make_scenario
from evaluation.running.episode import run_episode
from llvm_loops import function_blocks, refcounts_in_loops
from planners.pomcp import POMCPPlanner
from planners.pomcp import search_kernel as sk

#: helpers whose own work dwarfs a call: a goal change, a new node's belief or weights, chES's
#: belief update in a rollout step, an sRA move
ONCE_PER_ROLLOUT = ("pick_rollout_target", "expand_belief", "update_into", "weights_into",
                    "stochastic_move", "greedy_tour_return")

# The shape of what numba emits, by hand: a loop whose body increments and decrements a
# reference count (an inlined array helper), or does so around a call, or not at all.
_IR = """
define i32 @_ZN5tests4demo4loopB2v1Ex(ptr %a) {
entry:
  br label %B10
B10:
  br i1 %c, label %B20, label %exit
B20:
  WORK
  br label %B10
exit:
  ret i32 0
}
"""
_INC, _DEC = "tail call void @NRT_incref(ptr %a)", "tail call void @NRT_decref(ptr %a)"
_CALL = "%r = call i32 @_ZN5tests4demo6helperB2v1(ptr %a)"


def test_the_check_tells_refcounting_in_a_loop_from_refcounting_around_a_call():
    inlined = function_blocks(_IR.replace("WORK", f"{_INC}\n  {_DEC}"), "tests.demo.loop")
    assert [b.name for b in inlined] == ["entry", "B10", "B20", "exit"]
    assert refcounts_in_loops(inlined, ()) == ["B20: 2 reference count operation(s)"]
    around = function_blocks(_IR.replace("WORK", f"{_INC}\n  {_CALL}\n  {_DEC}"),
                             "tests.demo.loop")
    assert refcounts_in_loops(around, ("6helper",)) == []
    assert refcounts_in_loops(around, ()) == ["B20: 2 reference count operation(s)"]
    clean = function_blocks(_IR.replace("WORK", "%x = add i64 1, 2"), "tests.demo.loop")
    assert refcounts_in_loops(clean, ()) == []


def _llvm_of(function, signature) -> str:
    """The LLVM IR of ``function`` compiled afresh (numba shows none for cached code)."""
    fresh = numba.njit(function.py_func)
    fresh.compile(signature)
    return fresh.inspect_llvm(signature)


@pytest.mark.parametrize("config", [dict(rollout="rRS"),
                                    dict(rollout="dpRS", exploration="chES",
                                         rollout_action="sRA")])
def test_the_search_loop_does_no_reference_counting(config):
    run_episode(make_scenario("small"), POMCPPlanner(simulations=20, **config),
                ["goal_seeker"], seed=0, max_steps=2)
    assert sk.search.signatures
    for signature in sk.search.signatures:
        blocks = function_blocks(_llvm_of(sk.search, signature),
                                 "planners.pomcp.search_kernel.search")
        assert len(blocks) > 50  # the real function, not its wrapper
        assert refcounts_in_loops(blocks, ONCE_PER_ROLLOUT) == []
