"""Training a learned drone (tiny budgets): it learns, the same seed gives the same model, a
saved model plays the same episodes again, and what it cannot play is refused."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

pytest.importorskip("sb3_contrib", reason="the learn extra (stable-baselines3, sb3-contrib)")

from airsar_marl import make_scenario
from evaluation.cli import main
from evaluation.learning.training import TrainConfig, evaluate, train
from evaluation.running.episode import run_episodes
from planners.learned import LearnedDrone, ModelFolder
from planners.policies.registry import make_policy
from random_moves import RandomMoves

TINY = {"timesteps": 6144, "n_steps": 512, "batch_size": 64, "eval_every": 6144,
        "eval_episodes": 40, "n_envs": 1, "optimum_budget_s": 0.0}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("learned")
    curves = train(TrainConfig(**TINY), out, say=lambda _: None)
    return out, curves


def test_a_tiny_training_run_beats_random_moves(trained):
    out, _ = trained
    config = TrainConfig(**{**TINY, "eval_episodes": 200})
    scenario = make_scenario("small")
    learned = evaluate(config, LearnedDrone(str(out)), scenario)
    random = evaluate(config, RandomMoves(), scenario)
    # success rates over 200 paired episodes: a difference beyond 3 standard errors of it
    se = np.sqrt((learned["success"] * (1 - learned["success"]) +
                  random["success"] * (1 - random["success"])) / 200)
    assert learned["success"] - random["success"] > 3 * max(se, 0.02)


def test_the_folder_holds_model_config_and_curves(trained):
    out, curves = trained
    for name in ("model.zip", "config.json", "curves.csv", "curves.png"):
        assert (out / name).is_file()
    assert any((out / "tensorboard").iterdir())
    config = json.loads((out / "config.json").read_text())
    assert config["trained_for"]["scenario"]["name"] == "small"
    assert config["training"]["timesteps"] == TINY["timesteps"]
    assert set(config["references"]) == {"sweep", "recommended"}
    assert list(curves.columns[:3]) == ["seed", "timesteps", "wall_s"]
    checkpoint = out / "checkpoints" / "seed-0" / str(int(curves["timesteps"].iloc[0]))
    ModelFolder.open(checkpoint)  # each checkpoint is a model folder too


def test_a_saved_model_replays_its_episodes(trained):
    out, _ = trained
    scenario = make_scenario("small")
    config = json.loads((out / "config.json").read_text())
    runs = [run_episodes(scenario, LearnedDrone(str(out)), ["goal_seeker"], 20, seed=5)
            for _ in range(2)]
    assert [r.trajectory for r in runs[0]] == [r.trajectory for r in runs[1]]
    again = evaluate(TrainConfig(**TINY), LearnedDrone(str(out)), scenario)
    assert again["success"] == config["evaluation"]["success"]
    assert again["steps"] == config["evaluation"]["steps"]


def test_same_seed_same_model(tmp_path):
    import torch

    small = {**TINY, "timesteps": 1024, "n_steps": 256, "eval_every": 1024,
             "eval_episodes": 5}
    params = []
    for name in ("a", "b"):
        train(TrainConfig(**small), tmp_path / name, say=lambda _: None)
        network = ModelFolder.open(tmp_path / name).load()
        params.append(torch.cat([p.flatten() for p in network.policy.parameters()]))
    assert torch.equal(params[0], params[1])


def test_refusals(trained, tmp_path):
    out, _ = trained
    drone = LearnedDrone(str(out))
    with pytest.raises(ValueError, match=r"trained for scenario 'small'.*not 'large'"):
        drone.reset(make_scenario("large"))
    with pytest.raises(ValueError, match="team of 1, not 2"):
        drone.reset(make_scenario("small"), n_responders=2)
    with pytest.raises(ValueError, match="no model folder"):
        LearnedDrone(str(tmp_path / "nowhere"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"has no model\.zip"):
        LearnedDrone(str(tmp_path / "empty"))
    with pytest.raises(ValueError, match="no model is shipped for scenario 'large'"):
        LearnedDrone().reset(make_scenario("large"))
    with pytest.raises(ValueError, match="timesteps"):
        TrainConfig(timesteps=0)
    with pytest.raises(ValueError, match="features"):
        TrainConfig(features="pixels")


def test_cli_trains_and_runs_the_learned_drone(trained, tmp_path):
    out, _ = trained
    result = CliRunner().invoke(main, ["run", "--policy", "learned", "--model", str(out),
                                       "--episodes", "3", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["episodes"] == 3
    wrong = CliRunner().invoke(main, ["run", "--policy", "sweep", "--model", str(out)])
    assert wrong.exit_code != 0 and "--model: options of --policy learned" in wrong.output
    trained_here = CliRunner().invoke(main, [
        "train", "--out", str(tmp_path / "m"), "--timesteps", "256", "--eval-every", "256",
        "--eval-episodes", "3", "--envs", "1", "--optimum-budget", "0",
        "--no-progress"])
    assert trained_here.exit_code == 0, trained_here.output
    assert "wrote" in trained_here.output and (tmp_path / "m" / "model.zip").is_file()


def test_the_shipped_models_play_and_beat_the_sweep():
    from planners.learned import SHIPPED_MODELS

    assert sorted(p.name for p in SHIPPED_MODELS.iterdir() if p.is_dir()) == ["building",
                                                                              "small"]
    small = run_episodes(make_scenario("small"), LearnedDrone(), ["goal_seeker"], 20, seed=3)
    assert all(r.success for r in small)
    building = make_scenario("building")
    n = 60
    learned = run_episodes(building, LearnedDrone(), ["goal_seeker"], n, seed=3)
    sweep = run_episodes(building, make_policy("sweep"), ["goal_seeker"], n, seed=3)
    wins = [np.mean([r.success for r in runs]) for runs in (learned, sweep)]
    # measured 0.84 against 0.46 (300 episodes); 3 standard errors of the difference
    se = np.sqrt(sum(p * (1 - p) for p in wins) / n)
    assert wins[0] - wins[1] > 3 * se


def test_the_numpy_forward_pass_equals_torch():
    from planners.learned import BeliefFeatureEnv, action_probabilities
    from planners.learned.policy import MoveNetwork
    from responders import DroneGymEnv

    network = ModelFolder.shipped("building").load()
    moves = MoveNetwork.of(network)
    assert moves is not None
    env = BeliefFeatureEnv(DroneGymEnv("building", "goal_seeker"))
    features, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(30):
        mask = env.action_masks()
        torch_probs = action_probabilities(network, features, mask)
        assert np.allclose(moves.probabilities(features, mask), torch_probs, atol=1e-5)
        features, *_ = env.step(int(rng.choice(np.flatnonzero(mask))))


def test_a_person_plays_beside_the_learned_drone_and_the_episode_replays(tmp_path):
    from evaluation.people.protocol import Move
    from evaluation.people.session import PlayedEpisode, PlaySettings
    from evaluation.results.store import ResultsStore
    from evaluation.running.replay import find_task, replay_frames

    settings = PlaySettings(scenario="building", policy={"name": "learned"})
    store = ResultsStore(tmp_path / "p.sqlite")
    episode = PlayedEpisode(settings, settings.base_config(), "P01", store)
    rng = np.random.default_rng(0)
    while not episode.done:
        view = episode.view()
        moves = sorted(view["moves"])
        episode.move(Move(view["step"], action=moves[int(rng.integers(len(moves)))]))
    task, stored = find_task(store, episode.episode_key)
    assert task.config["policy"] == {"name": "learned"}
    assert len(replay_frames(task, stored)) == len(stored)  # raises if it plays otherwise


QUICK = {**TINY, "timesteps": 1024, "n_steps": 256, "eval_every": 512, "eval_episodes": 5}


def _parameters(folder):
    import torch

    network = ModelFolder.open(folder).load()
    return torch.cat([p.flatten() for p in network.policy.parameters()])


def _interrupt_evaluation(monkeypatch, at_call: int) -> None:
    """The ``at_call``-th evaluation (the two reference drones' come first) raises
    KeyboardInterrupt, as Ctrl-C in the middle of a training does."""
    from evaluation.learning import training

    real, calls = training.evaluate, []

    def evaluate(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(training, "evaluate", evaluate)


def test_an_interrupted_training_says_so_and_resumes_to_the_models_it_gives_in_one_go(
        tmp_path, monkeypatch):
    import torch

    config = TrainConfig(**{**QUICK, "seeds": 2})
    whole = tmp_path / "whole"
    train(config, whole, say=lambda _: None)
    stopped = tmp_path / "stopped"
    with monkeypatch.context() as patch:
        _interrupt_evaluation(patch, 5)  # seed 1's first checkpoint: seed 0 is finished
        with pytest.raises(KeyboardInterrupt):
            train(config, stopped, say=lambda _: None)
    status = json.loads((stopped / "training.json").read_text())
    assert status["state"] == "interrupted" and status["seeds_done"] == [0]
    assert status["last_checkpoint"] == str(stopped / "checkpoints" / "seed-1" / "512")
    ModelFolder.open(status["last_checkpoint"])  # a model folder to play
    with pytest.raises(ValueError, match="is not empty"):
        train(config, stopped, say=lambda _: None)
    other = TrainConfig(**{**QUICK, "seeds": 2, "eval_episodes": 6})
    with pytest.raises(ValueError, match=r"other settings \(eval_episodes: 5 there, 6 now\)"):
        train(other, stopped, say=lambda _: None, existing="resume")
    said = []
    curves = train(config, stopped, say=said.append, existing="resume")
    assert "seed 0: kept from the interrupted run" in said
    assert json.loads((stopped / "training.json").read_text())["state"] == "finished"
    assert curves[["seed", "timesteps"]].values.tolist() == \
        pd.read_csv(whole / "curves.csv")[["seed", "timesteps"]].values.tolist()
    for part in (".", "seeds/seed-1"):
        assert torch.equal(_parameters(stopped / part), _parameters(whole / part))
    with pytest.raises(ValueError, match="holds a finished training: nothing to resume"):
        train(config, stopped, say=lambda _: None, existing="resume")


def test_train_refuses_a_folder_it_would_overwrite_and_makes_nothing_before_its_input_is_good(
        tmp_path):
    runner = CliRunner()
    quick = ["--timesteps", "256", "--eval-every", "256", "--eval-episodes", "3", "--envs",
             "1", "--optimum-budget", "0", "--no-progress"]
    broken = tmp_path / "broken.map"
    broken.write_text("type octile\nheight 2\nwidth 3\nmap\n..\n...\n")  # a ragged row
    for bad in (["--scenario", "smal"], ["--imitate", "wach"], ["--responder", "goal_seker"],
                ["--scenario", str(broken)]):
        out = tmp_path / "never"
        result = runner.invoke(main, ["train", "--out", str(out), *bad, *quick])
        assert result.exit_code != 0 and not out.exists(), (bad, result.output)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    result = runner.invoke(main, ["train", "--out", str(mine), *quick])
    assert result.exit_code != 0 and "is not empty (notes.txt)" in result.output
    assert "--resume" in result.output and "--force" in result.output
    result = runner.invoke(main, ["train", "--out", str(mine), "--force", *quick])
    assert result.exit_code != 0 and "holds what no training writes (notes.txt)" in result.output
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    model = tmp_path / "model"
    assert runner.invoke(main, ["train", "--out", str(model), *quick]).exit_code == 0
    again = runner.invoke(main, ["train", "--out", str(model), "--seed", "1", *quick])
    assert again.exit_code != 0 and "is not empty" in again.output
    forced = runner.invoke(main, ["train", "--out", str(model), "--seed", "1", "--force",
                                  *quick])
    assert forced.exit_code == 0, forced.output
    assert json.loads((model / "config.json").read_text())["training"]["seed"] == 1
    assert [p.name for p in (model / "checkpoints").iterdir()] == ["seed-1"]
    both = runner.invoke(main, ["train", "--out", str(model), "--force", "--resume", *quick])
    assert both.exit_code == 2 and "give one" in both.output


def test_an_interrupted_train_command_names_its_last_checkpoint(tmp_path, monkeypatch):
    _interrupt_evaluation(monkeypatch, 3)  # the first checkpoint (after the 2 references)
    out = tmp_path / "m"
    result = CliRunner().invoke(main, [
        "train", "--out", str(out), "--timesteps", "512", "--eval-every", "256",
        "--eval-episodes", "3", "--envs", "1", "--optimum-budget", "0", "--no-progress"])
    assert result.exit_code == 130, result.output
    last = json.loads((out / "training.json").read_text())["last_checkpoint"]
    assert f"the last checkpoint is {last}" in result.output
    assert "the same command with --resume goes on" in result.output
