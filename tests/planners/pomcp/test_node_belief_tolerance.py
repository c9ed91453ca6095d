"""Tree-node beliefs that drop improbable predicted states play as the exact ones do: on the
same episodes (paired seeds), POMCP with the default tolerance and POMCP with exact node
beliefs differ in success and in steps by no more than three standard errors of the paired
differences."""

from __future__ import annotations

import numpy as np
import pytest

from airsar_marl import make_scenario
from evaluation.running.episode import run_episodes
from planners.pomcp import POMCPConfig, POMCPPlanner


@pytest.mark.parametrize(("scenario", "config", "episodes"), [
    ("small", {"simulations": 300, "max_depth": 14}, 150),
    ("large", {"simulations": 300, "max_depth": 40}, 80),
    ("building", {"simulations": 100, "max_depth": 60}, 50),
])
def test_success_and_steps_are_the_exact_node_beliefs(scenario, config, episodes):
    sc = make_scenario(scenario)
    tolerance = POMCPConfig().node_belief_tolerance
    assert tolerance > 0
    played = {}
    for tol in (0.0, tolerance):
        planner = POMCPPlanner(rollout="dpRS", node_belief_tolerance=tol, **config)
        results = run_episodes(sc, planner, ["goal_seeker"], episodes, seed=20261218)
        played[tol] = (np.array([r.steps for r in results], dtype=float),
                       np.array([r.success for r in results], dtype=float))
    for column in (0, 1):
        diff = played[tolerance][column] - played[0.0][column]
        standard_error = diff.std(ddof=1) / np.sqrt(episodes)
        assert abs(diff.mean()) <= 3 * standard_error + 1e-12, (column, diff.mean())


def test_the_tolerance_is_checked():
    for bad in (-1e-3, 1.0, "small", True):
        with pytest.raises(ValueError, match="node_belief_tolerance"):
            POMCPConfig(node_belief_tolerance=bad)
