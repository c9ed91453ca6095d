"""What an episode's planning time counts: everything the drone spends on a step, its belief
update with the last observation and its decision, and nothing it paid once (compiling the
kernels), which a configuration's warm-up takes before its first timed episode."""

from __future__ import annotations

import time

import pytest

from airsar_marl import make_scenario
from evaluation.running import tasks
from evaluation.running.episode import run_episode
from evaluation.running.runner import run_task
from evaluation.specification.experiment import Experiment
from planners.beliefs.exact_filter import CompleteFilter
from planners.policies.baselines import GreedyNearest

UPDATE_S = 0.03
DECIDE_S = 0.01


class SlowUpdate(CompleteFilter):
    #: what the drone did, in order: "update" and "decide" (kept by the policy's belief)
    calls: list[str]

    def update(self, action, observation):
        self.calls.append("update")
        time.sleep(UPDATE_S)
        return super().update(action, observation)


class SlowGreedy(GreedyNearest):
    """Greedy with a belief update and a decision of known, long cost."""

    name = "slow_greedy"

    def _make_belief(self, setup):
        belief = SlowUpdate(super()._make_belief(setup).fm)
        belief.calls = self.calls = []
        return belief

    def _choose(self, obs):
        self.calls.append("decide")
        time.sleep(DECIDE_S)
        return super()._choose(obs)


def test_a_step_counts_the_belief_update_and_the_decision():
    """Each step's time holds at least the sleeps of what the drone did in it (lower bounds
    only: a loaded machine makes a step longer, never shorter); the first step has no
    update, each later one an update and then a decision."""
    drone = SlowGreedy()
    result = run_episode(make_scenario("small"), drone, ["goal_seeker"], seed=1)
    assert result.steps > 2
    assert drone.calls == ["decide"] + ["update", "decide"] * (result.steps - 1)
    first, *later = result.step_ms
    assert first >= DECIDE_S * 1000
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
