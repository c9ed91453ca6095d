"""Replays of stored episodes: the episode is played again from its stored configuration and
seed (every draw derives from it), checked against the stored trajectory, and drawn frame by
frame with the drone's belief as a heatmap."""

from __future__ import annotations

import json
import os
import textwrap
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no screen
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch
from PIL import Image

from airsar_marl import Scenario, SearchRescueEnv, WorldState, render
from evaluation.results.policy_labels import entry_label
from evaluation.results.store import ResultsStore, scenario_label, short_id
from evaluation.running.tasks import play_task
from evaluation.specification.experiment import EpisodeTask
from evaluation.specification.scenarios import load_scenario
from planners.drone_policy import DronePolicy
from planners.fleet import FleetPolicy
from responders import model_label


def belief_heatmap(policy: DronePolicy | FleetPolicy | None, n_nodes: int
                   ) -> np.ndarray | None:
    """Where the drone (or the fleet) believes the responders and the target are: the
    responders' node marginals plus the target marginal at the candidates (None without a
    belief, or when a person flew the drone)."""
    belief = None if policy is None else policy.belief
    if belief is None:
        return None
    heat = np.zeros(n_nodes)
    for r in range(belief.fm.n_responders):
        heat += belief.responder_weights(r)
    heat[belief.fm.tables.target_index] += belief.target_weights()
    return heat


def find_task(store: ResultsStore, key: str) -> tuple[EpisodeTask, list[list[int]]]:
    """The stored episode named ``ID:TRIAL`` or ``EXPERIMENT:ID:TRIAL`` (finished, or
    abandoned by the person playing it), and its stored trajectory. ``ID`` is the
    configuration's hash or its start (the ``id`` column of ``run``, ``sweep`` and reports),
    as long as one configuration has it."""
    parts = key.split(":")
    if len(parts) not in (2, 3) or not parts[-1].isdigit() or not parts[-2]:
        raise ValueError(f"episode key {key!r}: use ID:TRIAL or EXPERIMENT:ID:TRIAL (ID: the "
                         "id column of run, sweep and report, or a config hash)")
    frame = store.frame(parts[0] if len(parts) == 3 else None, statuses=("ok", "abandoned"))
    rows = frame[frame["config_hash"].str.startswith(parts[-2]) &
                 (frame["trial"] == int(parts[-1]))]
    if rows.empty:
        raise ValueError(f"no stored episode {key!r} (finished or abandoned) in {store.path}")
    if rows["config_hash"].nunique() > 1:
        raise ValueError(f"id {parts[-2]!r} starts several configurations' hashes "
                         f"({', '.join(sorted(rows['config_hash'].unique()))}); give more of it")
    if len(rows) > 1:
        raise ValueError(f"episode {key!r} is in several experiments "
                         f"({', '.join(rows['experiment'])}); prefix the experiment name")
    row = rows.iloc[0]
    replay = row.get("replay")
    task = EpisodeTask(row["experiment"], row["config_hash"], int(row["trial"]),
                       int(row["seed"]), json.loads(row["config"]),
                       json.loads(replay) if isinstance(replay, str) else None)
    return task, json.loads(row["trajectory"])


class FrameDrawer:
    """Draws replay frames: the map with the agents and the drone's belief as a heatmap, the
    drone's target marginal as bars beside it, a title naming the episode, the step and the
    step limit, and a legend. One matplotlib figure is reused for every frame."""

    def __init__(self, scenario: Scenario, title: str) -> None:
        self.scenario = scenario
        candidates = [str(t) for t in scenario.targets]
        self.figure = plt.figure(figsize=(8.0, 4.6), dpi=90)
        grid = self.figure.add_gridspec(1, 2, width_ratios=(3, 2), left=0.03, right=0.97,
                                        top=0.80, bottom=0.2, wspace=0.25)
        self.map_axes = self.figure.add_subplot(grid[0])
        self.bar_axes = self.figure.add_subplot(grid[1])
        self.map_axes.set_axis_off()
        self.image = None
        y = np.arange(len(candidates))
        self.bars = self.bar_axes.barh(y, np.zeros(len(candidates)), color=_rgb(render.HEAT))
        self.bar_axes.set_yticks(y, candidates, fontsize=7)
        self.bar_axes.invert_yaxis()
        self.bar_axes.set_xlim(0, 1)
        self.bar_axes.set_xlabel("P(target) under the drone's belief", fontsize=8)
        self.bar_axes.tick_params(axis="x", labelsize=7)
        self.no_belief = self.bar_axes.text(0.5, 0.5, "", ha="center", va="center",
                                            transform=self.bar_axes.transAxes, fontsize=8)
        title = "\n".join(textwrap.fill(line, 110) for line in title.split("\n"))
        self.figure.suptitle(title, fontsize=8, y=0.985, va="top")
        self.step_text = self.figure.text(0.03, 0.83, "", fontsize=9, weight="bold")
        legend = [Patch(color=_rgb(render.DRONE), label="drone"),
                  Patch(color=_rgb(render.RESPONDER), label="responders"),
                  Patch(facecolor="none", edgecolor=_rgb(render.CANDIDATE), linewidth=2,
                        label="candidates"),
                  Patch(facecolor="none", edgecolor=_rgb(render.TARGET), linewidth=2,
                        label="target"),
                  Patch(color=_rgb(render.HEAT), alpha=0.6, label="belief (heat)")]
        self.figure.legend(handles=legend, loc="lower center", ncol=5, fontsize=8,
                           frameon=False)

    def draw(self, env: SearchRescueEnv, policy: DronePolicy | FleetPolicy | None
             ) -> np.ndarray:
        picture = env.render("rgb_array", heatmap=belief_heatmap(policy, env.tables.n_nodes))
        if self.image is None:
            self.image = self.map_axes.imshow(picture, interpolation="nearest")
        else:
            self.image.set_data(picture)
        belief = None if policy is None else policy.belief
        weights = belief.target_weights() if belief is not None else None
        for k, bar in enumerate(self.bars):
            bar.set_width(0.0 if weights is None else float(weights[k]))
        self.no_belief.set_text("" if weights is not None else
                                "a person flew the drone" if policy is None else
                                "this policy keeps no belief")
        self.step_text.set_text(f"step {env.steps} / {env.max_cycles}" + _outcome(env))
        self.figure.canvas.draw()
        return np.asarray(self.figure.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.figure)


def _outcome(env: SearchRescueEnv) -> str:
    """How the episode ended, on its last frame (nothing before)."""
    if env.agents:
        return ""
    state = WorldState.decode(env.state(), env.n_drones)
    return ": the drone found the survivor" if state.target in state.drones else \
        ": the survivor was not found within the step limit"


def _rgb(colour: np.ndarray) -> tuple[float, ...]:
    return tuple(float(c) / 255 for c in colour)


def episode_title(task: EpisodeTask) -> str:
    """Scenario, policy, true and assumed models and seed of a stored episode."""
    config = task.config
    true = "+".join(model_label(m) for m in config["responders"])
    assumed = "+".join(model_label(m) for m in config["assumed"])
    policy = entry_label(config["policy"]) + \
        (f" ×{config['drones']}" if "drones" in config else "")
    play = config.get("play")
    who = f" | {play['role']} played by {play['participant']}" if play else ""
    return (f"{scenario_label(config['scenario'])} | {policy} (id {short_id(task.config_hash)})"
            f"{who}\n"
            f"responders {true}, drone assumes {assumed} | seed {task.seed} "
            f"(trial {task.trial})")


def replay_frames(task: EpisodeTask, stored: list[list[int]] | None = None) -> list[np.ndarray]:
    """RGB frames of the episode, one per step (and one after the reset)."""
    drawer = FrameDrawer(load_scenario(task.config["scenario"]), episode_title(task))
    frames: list[np.ndarray] = []
    try:
        result = play_task(task, on_step=lambda env, pol: frames.append(drawer.draw(env, pol)),
                           recorded=stored)
    finally:
        drawer.close()
    if stored is not None and [list(s) for s in result.trajectory] != stored:
        if task.replay is None and result.replay is not None:
            raise RuntimeError("the replay differs from the stored episode: the clock decided "
                               "parts of it (a time budget) and the store holds no record of "
                               "them (it was written before such records were kept)")
        raise RuntimeError("the replay differs from the stored episode: the library version "
                           "or the configuration's meaning has changed since it was stored")
    return frames


def write_gif(frames: list[np.ndarray], path: str | os.PathLike, fps: float = 4.0) -> None:
    if not frames:
        raise ValueError("no frames to write")
    images = [Image.fromarray(f) for f in frames]
    images[0].save(os.fspath(path), save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)


def replay(store_path: str | os.PathLike, key: str, out: str | os.PathLike) -> dict[str, Any]:
    with ResultsStore(store_path) as store:
        task, trajectory = find_task(store, key)
    frames = replay_frames(task, trajectory)
    write_gif(frames, out)
    return {"episode": f"{task.experiment}:{task.config_hash}:{task.trial}",
            "frames": len(frames), "out": os.fspath(out)}
