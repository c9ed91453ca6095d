"""Training a fleet (tiny budgets): its environment is a PettingZoo parallel environment of
the drones, SuperSuit stacks every drone of every copy into one vector environment, and one
network trained on it flies a coordinated fleet better than random moves."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("sb3_contrib", reason="the learn extra (stable-baselines3, sb3-contrib)")
pytest.importorskip("supersuit", reason="the learn extra (supersuit)")

from pettingzoo.test import parallel_api_test

from airsar_marl import make_scenario
from evaluation.cli import main
from evaluation.learning.fleet_vectors import fleet_vec_env
from evaluation.learning.training import TrainConfig, evaluate, train
from planners.fleet import IndependentDrones
from planners.fleet.fleet_env import FleetFeatureEnv
from planners.learned import LearnedDrone
from random_moves import RandomMoves

TINY = {"drones": 2, "timesteps": 4096, "n_steps": 512, "batch_size": 64, "eval_every": 4096,
        "eval_episodes": 20, "n_envs": 1, "optimum_budget_s": 0.0}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("fleet")
    curves = train(TrainConfig(**TINY), out, say=lambda _: None)
    return out, curves


def test_the_fleet_s_environment_is_a_parallel_environment_of_its_drones():
    env = FleetFeatureEnv("small", ["goal_seeker"], n_drones=3)
    parallel_api_test(env, num_cycles=60)
    assert env.possible_agents == ["drone_0", "drone_1", "drone_2"]


def test_every_drone_of_every_copy_is_a_slot_with_its_own_mask():
    vec = fleet_vec_env(TrainConfig(**{**TINY, "n_envs": 2}))
    vec.seed(5)
    observations = vec.reset()
    assert vec.num_envs == 4 and observations.shape[0] == 4
    masks = np.stack(vec.env_method("action_masks"))
    tb = make_scenario("small").tables
    start = tb.index[make_scenario("small").drone_start]
    assert (masks == tb.action_mask[start].astype(bool)).all()
    vec.close()


def test_a_tiny_fleet_training_beats_random_moves(trained):
    out, curves = trained
    assert (out / "model.zip").exists() and set(curves["timesteps"]) == {4096}
    config = TrainConfig(**{**TINY, "eval_episodes": 100})
    scenario = make_scenario("small")
    learned = evaluate(config, LearnedDrone(str(out)), scenario)
    random = evaluate(config, IndependentDrones(RandomMoves()), scenario)
    # success rates over 100 paired episodes: a difference beyond 3 standard errors of it
    se = np.sqrt((learned["success"] * (1 - learned["success"]) +
                  random["success"] * (1 - random["success"])) / 100)
    assert learned["success"] - random["success"] > 3 * max(se, 0.02)


def test_the_cli_flies_the_learned_fleet(trained):
    out, _ = trained
    result = CliRunner().invoke(main, ["run", "--policy", "learned", "--model", str(out),
                                       "--drones", "2", "--episodes", "3", "--json"])
    assert result.exit_code == 0, result.output
    assert '"drones": 2' in result.output and "coordinated learned" in result.output
    refused = CliRunner().invoke(main, ["train", "--out", str(out / "x"), "--drones", "2",
                                        "--shaping", "0.5", "--no-progress"])
    assert refused.exit_code == 1 and "no imitate, no shaping" in refused.output
