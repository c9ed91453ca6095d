"""Training a learned drone (``airsar train``): sb3-contrib's ``MaskablePPO`` on the drone's
environment seen through its belief (:class:`planners.learned.BeliefFeatureEnv`), with
learning curves measured on the same evaluation episodes as the sweep and the recommended drone.

The output folder is a model folder (:class:`planners.learned.ModelFolder`): ``model.zip``
and ``config.json`` of the first seed; each further seed's under ``seeds/seed-N``; every
seed's checkpoints under ``checkpoints/T`` (loadable model folders too); ``curves.csv`` (one row
per seed and evaluation), TensorBoard logs under ``tensorboard`` and ``curves.png``; and
``training.json``, which says at every moment what the folder holds (a run going on,
interrupted, failed or finished, its settings and its last checkpoint).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from evaluation.learning.fleet_vectors import fleet_vec_env
from evaluation.results.statistics import Z95
from evaluation.results.store import scenario_label
from evaluation.running.episode import run_episodes
from evaluation.running.fleet_episode import run_fleet_episodes
from evaluation.specification.training_config import TrainConfig, teacher_label
from planners.fleet import CoordinatedDrones, FleetPolicy
from planners.learned import (
    CONFIG_FILE,
    LEARN_EXTRA,
    MODEL_FILE,
    LearnedDrone,
    episode_signature,
)
from planners.policies.registry import make_policy
from responders.registry import from_config, model_label

#: the evaluation episodes of a training run take master seed EVAL_SEED + the run's seed (the
#: training environments take the seed itself, so the two never share an episode)
EVAL_SEED = 1_000_000


#: the file a training run's folder says what it holds with, at every moment: its state
#: (running, interrupted, failed, finished), its settings, the seeds it finished and its last
#: checkpoint
STATUS_FILE = "training.json"
CURVES_FILE, PLOT_FILE, TENSORBOARD_DIR = "curves.csv", "curves.png", "tensorboard"
#: what a training run writes into its folder (nothing else is removed by ``replace``)
RUN_FILES = (MODEL_FILE, CONFIG_FILE, STATUS_FILE, CURVES_FILE, PLOT_FILE, TENSORBOARD_DIR,
             "checkpoints", "seeds")
#: what :func:`train` does with a folder that is not empty
EXISTING = ("refuse", "resume", "replace")


@dataclass
class RunStatus:
    """A training run's :data:`STATUS_FILE`, rewritten at each change: what the folder
    holds, and (``kept_rows``) the curves of the seeds an interrupted run finished."""

    path: Path
    training: dict[str, Any]
    seeds_done: list[int]
    kept_rows: list[dict[str, Any]]
    state: str = "running"
    seed: int | None = None
    last_checkpoint: str | None = None

    def write(self, **changes: Any) -> None:
        for name, value in changes.items():
            setattr(self, name, value)
        self.path.write_text(json.dumps({
            "state": self.state, "seed": self.seed, "seeds_done": self.seeds_done,
            "last_checkpoint": self.last_checkpoint, "training": self.training}, indent=2))


def read_status(folder: Path) -> dict[str, Any] | None:
    """What a training run's folder says it holds (its :data:`STATUS_FILE`), or None where it
    has none (a folder no training wrote, or a model shipped without one)."""
    path = folder / STATUS_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def prepare_run_folder(out: Path, config: TrainConfig, existing: str = "refuse") -> RunStatus:
    """Make ``out`` ready for ``config``'s run and return its status: a new or empty folder
    is taken; one that is not empty is refused, unless ``existing`` is ``replace`` (what a
    training run wrote there is removed; a folder holding anything else is refused) or
    ``resume`` (an interrupted run with the same settings: the seeds it finished are kept,
    what it wrote of the others is removed, to be trained again)."""
    if existing not in EXISTING:
        raise ValueError(f"existing={existing!r}: choose one of {', '.join(EXISTING)}")
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file, not a folder")
    training = _jsonable(dataclasses.asdict(config))
    entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    done: list[int] = []
    kept: list[dict[str, Any]] = []
    if entries and existing == "refuse":
        raise ValueError(f"{out} is not empty ({_listed(entries)}): give --resume to go on "
                         "with an interrupted training there, --force to replace the "
                         "training there, or another folder")
    if entries and existing == "replace":
        foreign = [e for e in entries if e not in RUN_FILES]
        if foreign:
            raise ValueError(f"{out} holds what no training writes ({_listed(foreign)}): it "
                             "is not replaced; choose another folder")
        for entry in entries:
            _remove(out / entry)
    elif entries:  # resume
        done, kept = _resumable(out, training, config)
    out.mkdir(parents=True, exist_ok=True)
    status = RunStatus(out / STATUS_FILE, training, done, kept)
    status.write()
    return status


def _resumable(out: Path, training: dict[str, Any], config: TrainConfig
               ) -> tuple[list[int], list[dict[str, Any]]]:
    """The seeds an interrupted run in ``out`` finished and their curves; what it wrote of
    the other seeds is removed."""
    status = read_status(out)
    if status is None:
        raise ValueError(f"{out} holds no {STATUS_FILE}: it is not a training run's folder, "
                         "and there is nothing to resume")
    if status.get("state") == "finished":
        raise ValueError(f"{out} holds a finished training: nothing to resume (--force "
                         "trains it again)")
    kept_training = status.get("training", {})
    differ = [f"{k}: {kept_training.get(k)!r} there, {training.get(k)!r} now"
              for k in sorted(set(training) | set(kept_training))
              if training.get(k) != kept_training.get(k)]
    if differ:
        raise ValueError(f"{out} holds a training with other settings ({'; '.join(differ)}):"
                         " resume it with its own, or --force to replace it")
    done = [int(s) for s in status.get("seeds_done", [])]
    curves = out / CURVES_FILE
    rows = pd.read_csv(curves).to_dict("records") if curves.is_file() else []
    kept = [row for row in rows if int(row["seed"]) in done]
    for seed in range(config.seed, config.seed + config.seeds):
        if seed not in done:
            _remove(out / "checkpoints" / f"seed-{seed}")
            _remove(out / "seeds" / f"seed-{seed}")
            for logs in (out / TENSORBOARD_DIR).glob(f"seed-{seed}_*"):
                _remove(logs)
    if kept:
        pd.DataFrame(kept).to_csv(curves, index=False)
    elif curves.exists():
        curves.unlink()
    return done, kept


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def _listed(names: list[str], most: int = 5) -> str:
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most
                                      else "")


def require_learn_extra() -> None:
    """Refuse, naming the extra to install, where Stable-Baselines3, sb3-contrib or torch is
    missing."""
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError:
        raise ImportError(f"airsar train needs Stable-Baselines3, sb3-contrib and torch: "
                          f"{LEARN_EXTRA}") from None


def train(config: TrainConfig, out: str | Path, progress: bool = False,
          say: Callable[[str], None] = print, existing: str = "refuse") -> pd.DataFrame:
    """Train ``config.seeds`` drones into ``out`` and return the learning curves (also in
    ``out/curves.csv``; the plot in ``out/curves.png``).

    Nothing is written before the configuration has been built (its scenario, its models).
    A folder that is not empty is refused unless ``existing`` says what to do with it
    (:func:`prepare_run_folder`): ``resume`` an interrupted run there (the seeds it finished
    are kept, the others trained again from their start, so that a seed gives the model it
    gives in one go), or ``replace`` it. The folder's :data:`STATUS_FILE` says at every
    moment what it holds; an interrupt (or a failure) leaves it saying so, with the last
    checkpoint, and is raised again."""
    require_learn_extra()
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    out = Path(out)
    torch.set_num_threads(1)  # the same arithmetic on every machine: same seed, same model
    probe = config.make_env()
    scenario, limit = probe.scenario, probe.limit
    status = prepare_run_folder(out, config, existing)
    signature = episode_signature(scenario, config.n_responders, config.drone_sensor,
                                  config.features)
    update = config.n_steps * config.n_envs * config.drones  # (every drone's steps count)
    if config.timesteps % update:
        say(f"PPO trains in whole updates of n_steps x envs x drones = {update:,} steps: "
            f"{config.timesteps:,} timesteps per seed become "
            f"{-(-config.timesteps // update) * update:,}")
    references = reference_steps(config, scenario)
    say("reference drones on the evaluation episodes: " +
        ", ".join(f"{k} {v['success']:.2f} / {v['steps']:.2f} steps" for k, v in
                  references.items()))
    rows: list[dict[str, Any]] = status.kept_rows

    def write_folder(folder: Path, model: Any, extra: dict[str, Any]) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        model.save(folder / MODEL_FILE)
        drop_optimizer_state(folder / MODEL_FILE)
        (folder / CONFIG_FILE).write_text(json.dumps({
            "trained_for": signature, "assumed": config.assumed_team,
            "features": config.features, "belief": config.belief,
            "failure_penalty": config.failure_penalty,
            "training": _jsonable(dataclasses.asdict(config)), **extra}, indent=2))

    class Evaluate(BaseCallback):
        """Every ``eval_every`` steps: a checkpoint, and its success and steps. Taken when a
        rollout starts, after the update that the steps so far paid for (a point taken in the
        middle of a rollout would grade a model one update older than its step count)."""

        def __init__(self, seed: int, started: float) -> None:
            super().__init__()
            self.seed, self.started, self.next_at = seed, started, config.eval_every

        def _on_rollout_start(self) -> None:
            if self.num_timesteps >= self.next_at:
                while self.next_at <= self.num_timesteps:
                    self.next_at += config.eval_every
                self.point()

        def _on_step(self) -> bool:
            return True

        def point(self, log: bool = True) -> dict[str, Any]:
            folder = out / "checkpoints" / f"seed-{self.seed}" / str(self.num_timesteps)
            write_folder(folder, self.model, {"timesteps": self.num_timesteps,
                                              "seed": self.seed})
            status.write(last_checkpoint=str(folder))
            row = {"seed": self.seed, "timesteps": self.num_timesteps,
                   "wall_s": round(time.perf_counter() - self.started, 1),
                   **evaluate(config, LearnedDrone(str(folder)), scenario)}
            rows.append(row)
            pd.DataFrame(rows).to_csv(out / CURVES_FILE, index=False)
            for key in ("success", "steps") if log else ():
                self.logger.record(f"eval/{key}", row[key])
            say(f"seed {self.seed}, {self.num_timesteps:,} steps ({row['wall_s']:.0f} s): "
                f"success {row['success']:.2f}, {row['steps']:.2f} steps")
            return row

    def train_seed(seed: int, started: float) -> tuple[dict[str, Any], Any]:
        """One seed's run: its last evaluation and its model."""
        if config.drones > 1:
            envs = fleet_vec_env(config)
        else:
            vec_cls = SubprocVecEnv if config.n_envs > 1 else DummyVecEnv
            envs = make_vec_env(config.make_env, n_envs=config.n_envs, seed=seed,
                                vec_env_cls=vec_cls)
        try:
            model = MaskablePPO(
                "MlpPolicy", envs, learning_rate=config.learning_rate, n_steps=config.n_steps,
                batch_size=config.batch_size, n_epochs=config.n_epochs, gamma=config.gamma,
                ent_coef=config.ent_coef, seed=seed, device="cpu",
                policy_kwargs={"net_arch": list(config.net_arch)},
                tensorboard_log=str(out / TENSORBOARD_DIR), verbose=0)
            callback = Evaluate(seed, started)
            if config.imitate is not None:
                from evaluation.learning.imitation import clone, demonstrations

                data = demonstrations(config.make_env(), config.imitate,
                                      config.imitation_episodes, seed, config.gamma)
                fit = clone(model, data, config.imitation_epochs, seed)
                say(f"seed {seed}: copied {teacher_label(config.imitate)} on "
                    f"{fit['steps']:,} steps of "
                    f"{config.imitation_episodes} episodes (its move "
                    f"{100 * fit['agreement']:.0f}% of the time)")
                callback.init_callback(model)
                callback.point(log=False)  # the curves start from the copy
            with warnings.catch_warnings():  # SB3's bar is tqdm's rich one, marked alpha
                warnings.filterwarnings("ignore", message="rich is experimental")
                model.learn(config.timesteps, callback=callback, progress_bar=progress,
                            tb_log_name=f"seed-{seed}")
            final = callback.point()  # no rollout starts after the last update
        except BaseException:  # an interrupt reaches the envs' processes too: they may be gone
            with contextlib.suppress(Exception):
                envs.close()
            raise
        envs.close()
        return final, model

    try:
        for i in range(config.seeds):
            seed = config.seed + i
            if seed in status.seeds_done:
                say(f"seed {seed}: kept from the interrupted run")
                continue
            status.write(state="running", seed=seed)
            final, model = train_seed(seed, time.perf_counter())
            folder = out if i == 0 else out / "seeds" / f"seed-{seed}"
            write_folder(folder, model, {"timesteps": model.num_timesteps, "seed": seed,
                                         "wall_s": final["wall_s"],
                                         "evaluation": {"success": final["success"],
                                                        "steps": final["steps"],
                                                        "episodes": config.eval_episodes},
                                         "references": references, "limit": limit})
            status.write(seeds_done=[*status.seeds_done, seed])
    except BaseException as exc:
        state = "interrupted" if isinstance(exc, KeyboardInterrupt) else \
            f"failed: {type(exc).__name__}: {exc}"
        status.write(state=state)
        raise
    curves = pd.DataFrame(rows)
    plot_curves(curves, references, out / PLOT_FILE, scenario.name,
                optimum(config, scenario), config.eval_episodes)
    status.write(state="finished")
    return curves


def drop_optimizer_state(path: Path) -> None:
    """Empty the optimiser's moment estimates in a saved model (two thirds of its size): a
    model folder holds a drone to play, and the network loads as before."""
    import io
    import zipfile

    import torch

    entry = "policy.optimizer.pth"
    with zipfile.ZipFile(path) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    if entry not in files:
        return
    state = torch.load(io.BytesIO(files[entry]), map_location="cpu", weights_only=False)
    state["state"] = {}
    buffer = io.BytesIO()
    torch.save(state, buffer)
    files[entry] = buffer.getvalue()
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in files.items():
            archive.writestr(name, data)


def train_experiment_drones(experiment: Any, progress: bool = False,
                            say: Callable[[str], None] = print) -> int:
    """Train the learned drones an experiment names as ``{name: learned, trained: true}``
    that its models folder lacks (a stopped run trains only what is missing); returns how
    many were trained. A folder trained with other settings is refused, not overwritten."""
    trained = 0
    for folder, settings in experiment.trainings():
        config = TrainConfig(**settings)
        status = read_status(folder)
        if (folder / MODEL_FILE).is_file() and (folder / CONFIG_FILE).is_file() and \
                (status is None or status["state"] == "finished"):
            kept = json.loads((folder / CONFIG_FILE).read_text()).get("training")
            if kept != _jsonable(dataclasses.asdict(config)):
                raise ValueError(f"{folder} holds a drone trained with other settings: "
                                 "remove it, or keep the experiment's models elsewhere")
            continue
        require_learn_extra()
        scenario = scenario_label(config.scenario) if isinstance(config.scenario, dict) \
            else config.scenario
        models = ", ".join(model_label(from_config(m).config()) for m in config.responders)
        resumed = status is not None
        say(f"training the learned drone for {scenario} assuming {models} into {folder}"
            + (" (resuming the interrupted run there)" if resumed else ""))
        train(config, folder, progress=progress, say=say,
              existing="resume" if resumed else "refuse")
        trained += 1
    return trained


def optimum(config: TrainConfig, scenario: Any) -> float | None:
    """The certified optimum of the training scenario under the assumed models, where it is
    small enough to solve within ``optimum_budget_s`` (None otherwise)."""
    from planners.exact import CompiledSolver, is_solvable

    if config.optimum_budget_s <= 0 or not is_solvable(scenario):
        return None
    solver = CompiledSolver(scenario, config.assumed_team, sensor=config.drone_sensor)
    result = solver.solve(time_budget_s=config.optimum_budget_s)
    return result.value if result.exact else None


def evaluate(config: TrainConfig, policy: Any, scenario: Any) -> dict[str, float]:
    """Success rate and mean steps of ``policy`` on the training run's evaluation episodes
    (a drone policy trained for a fleet flies it, coordinated)."""
    options = {"seed": EVAL_SEED + config.seed, "assumed_models": config.assumed_team,
               "sensor": config.drone_sensor}
    if isinstance(policy, FleetPolicy) or config.drones > 1:
        fleet = policy if isinstance(policy, FleetPolicy) else CoordinatedDrones(policy)
        results = run_fleet_episodes(scenario, fleet, config.team, config.eval_episodes,
                                     n_drones=config.drones, **options)
    else:
        results = run_episodes(scenario, policy, config.team, config.eval_episodes, **options)
    steps = np.array([r.steps for r in results], dtype=np.float64)
    return {"success": round(float(np.mean([r.success for r in results])), 4),
            "steps": round(float(steps.mean()), 3),
            "steps_se": round(float(steps.std(ddof=1) / np.sqrt(len(steps))), 3)
            if len(steps) > 1 else 0.0}


def reference_steps(config: TrainConfig, scenario: Any) -> dict[str, dict[str, float]]:
    """The sweep's and the recommended drone's figures on the evaluation episodes."""
    out = {name: evaluate(dataclasses.replace(config, drones=1), make_policy(name), scenario)
           for name in ("sweep", "recommended")}
    if config.drones > 1:
        out[f"coordinated watch ×{config.drones}"] = evaluate(config, CoordinatedDrones(),
                                                               scenario)
    return out


def plot_curves(curves: pd.DataFrame, references: dict[str, dict[str, float]], path: Path,
                title: str, optimum: float | None = None, episodes: int | None = None
                ) -> None:
    """Success and mean steps against timesteps (each seed with its 95% error bars, and their
    mean), the reference drones as lines in their 95% bands (means of ``episodes`` evaluation
    episodes: a sampled mean can lie below the optimum, an expectation), and the optimum
    where known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def half_width(key: str, figures: Mapping[str, float] | pd.DataFrame) -> Any:
        if key == "steps":
            return Z95 * figures["steps_se"]
        if episodes is None:
            return 0.0
        p = figures["success"]
        return Z95 * np.sqrt(p * (1 - p) / episodes)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key in zip(axes, ("success", "steps"), strict=True):
        for seed, part in curves.groupby("seed"):
            ax.errorbar(part["timesteps"], part[key], yerr=half_width(key, part), alpha=0.45,
                        marker=".", capsize=2, label=f"seed {seed} (95%)")
        mean = curves.groupby("timesteps")[key].mean()
        ax.plot(mean.index, mean.values, color="black", label="mean over seeds")
        for (name, figures), style in zip(references.items(), ("--", ":"), strict=False):
            ax.axhline(figures[key], linestyle=style, color="grey", label=f"{name} (95% band)")
            half = half_width(key, figures)
            ax.axhspan(figures[key] - half, figures[key] + half, color="grey", alpha=0.12)
        if key == "steps" and optimum is not None:
            ax.axhline(optimum, linestyle="-.", color="green", label="optimum (expected)")
        ax.set_xlabel("timesteps")
        ax.set_ylabel("success rate" if key == "success" else "mean steps")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"learned drone on {title}"
                 + (f" ({episodes} evaluation episodes a point)" if episodes else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _jsonable(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    return value
