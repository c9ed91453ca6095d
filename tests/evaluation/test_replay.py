"""Every stored episode replays from its seed and what the store kept of it: time-budgeted
POMCP included (each decision's simulation count is kept), named by the short id that run,
sweep and reports print."""

from __future__ import annotations

import pytest

from airsar_marl import make_scenario
from evaluation.results.store import ResultsStore
from evaluation.running.episode import run_episode
from evaluation.running.replay import find_task, replay_frames
from evaluation.running.runner import run_experiment
from evaluation.specification.experiment import Experiment
from planners import make_policy

BUDGETED = {"name": "pomcp", "time_budget_ms": 3.0, "objective": "deadline", "leaf": "tour",
            "ucb_c": 0.1, "max_depth": None}


@pytest.fixture(scope="module")
def budgeted_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "budget.sqlite"
    experiment = Experiment.from_dict({
        "name": "budget", "seed": 4, "trials": 3, "scenarios": ["small", "building"],
        "responders": ["goal_seeker"],
        "policies": [BUDGETED, {"name": "recommended"}, "sweep"]})
    with ResultsStore(path) as store:
        run_experiment(experiment, store, backend="serial")
    return path


def test_a_time_budget_decides_by_the_clock_and_the_record_replays_it():
    sc = make_scenario("small")
    first = make_policy(**BUDGETED)
    played = run_episode(sc, first, ["goal_seeker"], seed=8)
    record = first.replay_record()
    assert len(record["simulations"]) == len(played.step_ms) == played.steps
    again = make_policy(**BUDGETED)
    again.replay_with(record)
    assert run_episode(sc, again, ["goal_seeker"], seed=8).trajectory == played.trajectory
    assert make_policy("pomcp", simulations=50).replay_record() is None  # a count replays


def test_a_fleet_of_time_budgeted_drones_keeps_each_drone_s_record_and_replays_it():
    from planners.fleet import IndependentDrones

    sc = make_scenario("small")
    first = IndependentDrones(BUDGETED)
    played = run_episode(sc, first, ["goal_seeker"], seed=8, n_drones=2)
    assert sorted(played.replay) == ["drone_0", "drone_1"]
    assert all(len(r["simulations"]) == played.steps for r in played.replay.values())
    again = IndependentDrones(BUDGETED)
    again.replay_with(played.replay)
    assert run_episode(sc, again, ["goal_seeker"], seed=8, n_drones=2).trajectory == \
        played.trajectory
    assert run_episode(sc, IndependentDrones("watch"), ["goal_seeker"], seed=8,
                       n_drones=2).replay is None
    with pytest.raises(ValueError, match="outside the fleet's"):
        again.replay_with({"drone_5": played.replay["drone_0"]})
        run_episode(sc, again, ["goal_seeker"], seed=8, n_drones=2)
    with pytest.raises(ValueError, match="drone name"):
        again.replay_with({"simulations": [1]})


def test_every_stored_episode_is_found_by_its_short_id_and_each_configuration_replays(
        budgeted_store):
    """Each policy on each map replays its first trial (the others replay alike: the
    replay of one episode does not depend on another)."""
    with ResultsStore(budgeted_store) as store:
        frame = store.frame()
        assert frame["replay"].notna().sum() == 6  # the budgeted POMCP's episodes
        for row in frame.itertuples():
            task, stored = find_task(store, f"{row.id}:{row.trial}")
            assert task.config_hash == row.config_hash and len(row.id) == 8
            if row.trial == 0:
                frames = replay_frames(task, stored)  # raises when the replay differs
                assert len(frames) == len(stored)
        assert (frame["trial"] == 0).sum() == 6


def test_an_ambiguous_or_unknown_id_is_refused(tmp_path):
    with ResultsStore(tmp_path / "ids.sqlite") as store:
        for config_hash in ("abc12345aaaaaaaa", "abc12399bbbbbbbb"):
            store.write({"experiment": "e", "config_hash": config_hash, "trial": 0,
                         "status": "ok", "seed": 1, "version": "0",
                         "config": {"scenario": {"preset": "small"}, "policy": {"name": "sweep"},
                                    "responders": [{"model": "goal_seeker"}],
                                    "assumed": [{"model": "goal_seeker"}]},
                         "trajectory": [[0, 1, 2, 3]]})
        with pytest.raises(ValueError, match="'abc123' starts several configurations"):
            find_task(store, "abc123:0")
        assert find_task(store, "abc1234:0")[0].config_hash == "abc12345aaaaaaaa"
        with pytest.raises(ValueError, match="no stored episode 'ffffffff:0'"):
            find_task(store, "ffffffff:0")
        with pytest.raises(ValueError, match="use ID:TRIAL"):
            find_task(store, ":0")


def test_an_episode_stored_without_its_record_says_why_it_cannot_replay(budgeted_store,
                                                                       tmp_path):
    """A store written before records were kept: the replay cannot follow the clock, and
    when it then differs, the message says so (here the stored trajectory is altered, so that
    it differs for sure)."""
    with ResultsStore(budgeted_store) as store:
        row = store.frame().query("replay.notna()").iloc[0]
        task, stored = find_task(store, f"{row['id']}:{row['trial']}")
    old = type(task)(task.experiment, task.config_hash, task.trial, task.seed, task.config)
    altered = [list(stored[0]), *([list(stored[0])] * (len(stored) - 1))]
    with pytest.raises(RuntimeError, match="the store holds no record of them"):
        replay_frames(old, altered)
    with pytest.raises(RuntimeError, match="the library version or the configuration"):
        replay_frames(task, altered)
