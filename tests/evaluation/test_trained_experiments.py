"""Experiments that train their learned drones (``{name: learned, trained: true}``), and the
imitation warm start: tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

pytest.importorskip("sb3_contrib", reason="the learn extra (stable-baselines3, sb3-contrib)")

from evaluation.cli import main
from evaluation.learning.imitation import clone, demonstrations
from evaluation.learning.training import TrainConfig, train_experiment_drones
from evaluation.results.store import ResultsStore
from evaluation.specification.experiment import Experiment, ExperimentError
from planners.learned import ModelFolder

TINY_TRAIN = {"timesteps": 512, "n_steps": 256, "eval_every": 512, "eval_episodes": 3,
              "n_envs": 1, "optimum_budget_s": 0.0}


def experiment(**changes):
    data = {"name": "trained", "seed": 3, "trials": 4, "scenarios": ["small"],
            "responders": ["goal_seeker", "lazy"], "assumed": [True, "goal_seeker"],
            "policies": [{"name": "learned", "trained": True}, "sweep"],
            "train": TINY_TRAIN, **changes}
    return data


def test_each_assumed_model_gets_its_own_trained_drone(tmp_path):
    exp = Experiment.from_dict(experiment()).with_models_dir(tmp_path)
    trainings = exp.trainings()
    # assumed true under goal_seeker and lazy, and goal_seeker under lazy: two drones
    assert sorted(s["responders"][0]["model"] for _, s in trainings) == ["goal_seeker", "lazy"]
    assert all(folder.parent == tmp_path for folder, _ in trainings)
    learned = [c["policy"] for c in exp.configs if c["policy"]["name"] == "learned"]
    assert {p["path"] for p in learned} == {str(f) for f, _ in trainings}
    # another training setting, another folder
    other = Experiment.from_dict(experiment(train={**TINY_TRAIN, "timesteps": 1024}))
    assert {f.name for f, _ in other.with_models_dir(tmp_path).trainings()}.isdisjoint(
        {f.name for f, _ in trainings})


def test_bad_trained_entries_are_refused_with_their_place():
    cases = [
        (experiment(policies=[{"name": "learned", "trained": "yes"}]), "trained must be true"),
        (experiment(policies=[{"name": "learned", "trained": True, "beta": 2}]),
         "beta cannot go with trained"),
        (experiment(train={"scenario": "large"}), "scenario come from each configuration"),
        (experiment(train={"timesteps": 0}), "timesteps=0"),
        (experiment(train={"imitate": "nobody"}), "nobody"),
    ]
    for data, message in cases:
        with pytest.raises(ExperimentError, match=message):
            Experiment.from_dict(data)


def test_a_sweep_trains_what_it_lacks_then_plays_the_trained_drones(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(experiment()))
    store = tmp_path / "runs.sqlite"
    first = CliRunner().invoke(main, ["sweep", str(path), "--out", str(store), "--backend",
                                      "serial"])
    assert first.exit_code == 0, first.output
    models = tmp_path / "runs-models"
    assert len(list(models.glob("*/model.zip"))) == 2
    for folder in models.iterdir():
        config = ModelFolder.open(folder).config
        assert config["training"]["timesteps"] == TINY_TRAIN["timesteps"]
    with ResultsStore(str(store)) as results:
        frame = results.frame("trained")
    assert len(frame) == 3 * 2 * 4  # (2 learned + 1 sweep configs) per true model
    again = CliRunner().invoke(main, ["sweep", str(path), "--out", str(store), "--backend",
                                      "serial"])
    assert again.exit_code == 0 and "training the learned drone" not in again.output
    # a folder trained with other settings is refused, not overwritten
    folder = next(models.iterdir())
    config = json.loads((folder / "config.json").read_text())
    config["training"]["timesteps"] = 99
    (folder / "config.json").write_text(json.dumps(config))
    exp = Experiment.load(path).with_models_dir(models)
    with pytest.raises(ValueError, match="trained with other settings"):
        train_experiment_drones(exp, say=lambda _: None)


def test_the_report_labels_every_trained_drone_alike(tmp_path):
    from evaluation.results.reports import assumption_loss

    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(experiment()))
    store = tmp_path / "runs.sqlite"
    CliRunner().invoke(main, ["sweep", str(path), "--out", str(store), "--backend", "serial"])
    with ResultsStore(str(store)) as results:
        losses = assumption_loss(results.frame("trained"))
    # the drone trained on goal_seeker, under lazy, against the one trained on lazy
    row = losses[losses["policy"] == "learned (trained)"]
    assert len(row) == 1 and row["true"].iloc[0].startswith("lazy")


def test_imitation_copies_the_teacher_and_its_returns_add_up():
    config = TrainConfig(**TINY_TRAIN)
    env = config.make_env()
    data = demonstrations(env, "recommended", 30, seed=0, gamma=1.0)
    n = len(data.actions)
    assert data.features.shape == (n, env.features.size) and data.masks[np.arange(n),
                                                                         data.actions].all()
    # undiscounted, with every teacher episode on small a success, the returns count down
    # the steps left: -k / limit k steps before the end, so each episode ends on -1 / limit
    # and rises by 1 / limit a step
    last = np.isclose(data.returns, -1.0 / env.limit)
    assert last.sum() == 30 and last[-1]
    rises = np.diff(data.returns)[~last[:-1]]
    assert np.allclose(rises, 1.0 / env.limit)
    from sb3_contrib import MaskablePPO

    model = MaskablePPO("MlpPolicy", env, seed=0, device="cpu")
    fit = clone(model, data, epochs=30, seed=0)
    assert fit["steps"] == n and fit["agreement"] >= 0.9


def test_reproduce_learned_trains_one_drone_per_assumed_model(tmp_path):
    quick = Experiment.shipped("learned", quick=True).with_models_dir(tmp_path)
    full = Experiment.shipped("learned").with_models_dir(tmp_path)
    models = sorted(s["responders"][0]["model"] for _, s in quick.trainings())
    assert models == ["goal_seeker", "lazy", "mixture", "noisy_rational"]
    assert {s["timesteps"] for _, s in quick.trainings()} == {8192}
    assert {s["timesteps"] for _, s in full.trainings()} == {100000}
    assert full.spec.optimum and quick.spec.trials < full.spec.trials
    names = {c["policy"]["name"] for c in full.configs}
    assert names == {"learned", "recommended", "pomcp", "sweep", "oracle"}


def test_training_with_imitation_starts_its_curves_from_the_copy(tmp_path):
    from evaluation.learning.training import train

    # (20 episodes of the teacher, about 200 moves, leave a copy that agrees on 82% of them:
    # too few for a network to play every candidate's route; 40 copy it)
    config = TrainConfig(**{**TINY_TRAIN, "eval_episodes": 10}, imitate="recommended",
                         imitation_episodes=40)
    curves = train(config, tmp_path / "m", say=lambda _: None)
    first = curves.iloc[0]
    assert first["timesteps"] == 0
    assert first["success"] == 1.0  # the copy of the recommended drone, on small
    assert ModelFolder.open(tmp_path / "m").config["training"]["imitate"] == "recommended"
