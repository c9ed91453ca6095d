"""Compile every numba kernel before anything is timed.

The kernels are compiled on first call (about 20 s on a fresh install, about 1 s from numba's
cache), so without this the first episode a process plays carries that cost in its planning
time, whichever configuration it is. :func:`warm_up` plays one short episode of each kind of
drone on ``small`` once per process; the evaluation calls it before its first timed episode.
"""

from __future__ import annotations

import time

#: seconds the warm-up took in this process (None: not yet run)
_WARM_UP_S: float | None = None

#: one configuration per family of kernels: the filters (cF, aF), the particle belief, the
#: search with and without tree beliefs, and the exact candidate tour of the lookahead
_KERNEL_POLICIES = (
    ("pomcp", {"simulations": 20, "belief": "particles"}),
    ("pomcp", {"simulations": 20, "exploration": "chES", "rollout": "dpRS", "belief": "aF"}),
    ("pomcp", {"simulations": 20, "objective": "deadline", "leaf": "tour", "max_depth": None}),
    ("lookahead", {"depth": 1}),
)


def warm_up() -> float:
    """Compile the kernels in this process, once; returns the seconds it took (0 when they
    were already compiled here)."""
    global _WARM_UP_S
    if _WARM_UP_S is not None:
        return 0.0
    from airsar_marl import make_scenario
    from evaluation.episode import run_episode
    from planners.policies.registry import make_policy

    start = time.perf_counter()
    scenario = make_scenario("small")
    for name, params in _KERNEL_POLICIES:
        run_episode(scenario, make_policy(name, **params), ["goal_seeker"], seed=0,
                    max_steps=3)
    _WARM_UP_S = time.perf_counter() - start
    return _WARM_UP_S
