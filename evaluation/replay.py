"""Replays of stored episodes: the episode is played again from its stored configuration and
seed (every draw derives from it), checked against the stored trajectory, and drawn frame by
frame with the drone's belief as a heatmap."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np
from PIL import Image

from airsar_marl import SearchRescueEnv
from evaluation.episode import run_episode
from evaluation.experiment import EpisodeTask, load_scenario
from evaluation.store import ResultsStore
from planners.drone_policy import DronePolicy
from planners.policy_registry import make_policy


def belief_heatmap(policy: DronePolicy, n_nodes: int) -> np.ndarray | None:
    """Where the drone believes the responders and the target are: the responders' node
    marginals plus the target marginal at the candidates (None without a belief)."""
    belief = policy.belief
    if belief is None:
        return None
    heat = np.zeros(n_nodes)
    for r in range(belief.fm.n_responders):
        heat += belief.responder_weights(r)
    heat[belief.fm.tables.target_index] += belief.target_weights()
    return heat


def find_task(store: ResultsStore, key: str) -> tuple[EpisodeTask, list[list[int]]]:
    """The stored episode named ``EXPERIMENT:CONFIG_HASH:TRIAL`` or ``CONFIG_HASH:TRIAL``,
    and its stored trajectory."""
    parts = key.split(":")
    if len(parts) not in (2, 3) or not parts[-1].isdigit():
        raise ValueError(f"episode key {key!r}: use CONFIG_HASH:TRIAL or "
                         "EXPERIMENT:CONFIG_HASH:TRIAL")
    frame = store.frame(parts[0] if len(parts) == 3 else None)
    rows = frame[(frame["config_hash"] == parts[-2]) & (frame["trial"] == int(parts[-1]))]
    if rows.empty:
        raise ValueError(f"no finished episode {key!r} in {store.path}")
    if len(rows) > 1:
        raise ValueError(f"episode {key!r} is in several experiments "
                         f"({', '.join(rows['experiment'])}); prefix the experiment name")
    row = rows.iloc[0]
    task = EpisodeTask(row["experiment"], row["config_hash"], int(row["trial"]),
                       int(row["seed"]), json.loads(row["config"]))
    return task, json.loads(row["trajectory"])


def replay_frames(task: EpisodeTask, stored: list[list[int]] | None = None) -> list[np.ndarray]:
    """RGB frames of the episode, one per step (and one after the reset)."""
    config = task.config
    scenario = load_scenario(config["scenario"])
    params = {k: v for k, v in config["policy"].items() if k != "name"}
    policy = make_policy(config["policy"]["name"], **params)
    frames: list[np.ndarray] = []

    def draw(env: SearchRescueEnv, policy: DronePolicy) -> None:
        heat = belief_heatmap(policy, env.tables.n_nodes)
        frames.append(env.render("rgb_array", heatmap=heat))

    result = run_episode(scenario, policy, config["responders"], seed=task.seed,
                         assumed_models=config["assumed"], sensor_range=config["sensor_range"],
                         detection_prob=config["detection_prob"],
                         max_steps=config["max_steps"], on_step=draw)
    if stored is not None and [list(s) for s in result.trajectory] != stored:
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
