"""The drone plans assuming responders with lapses (their tables carry extra slots)."""

from __future__ import annotations

import pytest

import responders
from airsar_marl import make_scenario
from evaluation.running.episode import run_episode
from planners import make_policy
from responders import Lapse


@pytest.mark.parametrize("policy", [("recommended", {}), ("pomcp", {"simulations": 50})],
                         ids=lambda p: p[0])
def test_the_drone_plans_assuming_lapses(policy):
    sc = make_scenario("building")
    name, params = policy
    assumed = Lapse(responders.make("goal_seeker"), epsilon=0.1)
    result = run_episode(sc, make_policy(name, **params), ["goal_seeker"], seed=3,
                         assumed_models=[assumed])
    assert result.steps >= 1 and len(result.trajectory) == result.steps + 1
    belief = make_policy("recommended")
    belief.reset(sc, assumed_models=(assumed,))
    assert belief.belief.target_weights().sum() == pytest.approx(1.0)
