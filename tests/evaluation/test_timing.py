"""What an episode's planning time counts: everything the drone spends on a step, its belief
update with the last observation and its decision, and nothing it paid once (compiling the
kernels), which a configuration's warm-up takes before its first timed episode."""

from __future__ import annotations

import time

import pytest

from airsar_marl import make_scenario
from evaluation import tasks
from evaluation.episode import run_episode
from evaluation.experiment import Experiment
from evaluation.runner import run_task
from planners.beliefs.exact_filter import CompleteFilter
from planners.policies.baselines import GreedyNearest

UPDATE_S = 0.03
DECIDE_S = 0.01


class SlowUpdate(CompleteFilter):
    def update(self, action, observation):
        time.sleep(UPDATE_S)
        return super().update(action, observation)


class SlowGreedy(GreedyNearest):
    """Greedy with a belief update and a decision of known, long cost."""

    name = "slow_greedy"

    def _make_belief(self, setup):
        return SlowUpdate(super()._make_belief(setup).fm)

    def _choose(self, obs):
        time.sleep(DECIDE_S)
        return super()._choose(obs)


def test_a_step_counts_the_belief_update_and_the_decision():
    result = run_episode(make_scenario("small"), SlowGreedy(), ["goal_seeker"], seed=1)
    assert result.steps > 2
    first, *later = result.step_ms
    assert DECIDE_S * 1000 <= first < (DECIDE_S + UPDATE_S) * 1000  # no update before step 1
    assert all(ms >= (DECIDE_S + UPDATE_S) * 1000 for ms in later)
    assert result.plan_ms_per_step == pytest.approx(sum(result.step_ms) / result.steps)


def test_a_configuration_is_warmed_up_once_per_process_before_its_timed_episodes(monkeypatch):
    experiment = Experiment.from_dict({"name": "warm", "trials": 3, "scenarios": ["small"],
                                       "responders": ["goal_seeker"],
                                       "policies": [{"name": "pomcp", "simulations": 17}]})
    played = []
    real = tasks.run_episode

    def spy(scenario, policy, *args, **kwargs):
        played.append(kwargs["max_steps"])
        return real(scenario, policy, *args, **kwargs)

    monkeypatch.setattr(tasks, "run_episode", spy)
    monkeypatch.setattr(tasks, "_WARMED", {})
    rows = [run_task(task) for task in experiment.tasks()]
    assert [row["status"] for row in rows] == ["ok"] * 3
    assert played[0] == tasks.WARM_UP_STEPS and played.count(tasks.WARM_UP_STEPS) == 1
    assert len(played) == 4  # the warm-up, then the three timed episodes
    assert tasks.warm_up(experiment.tasks()[0].config) == 0.0  # warm already
