"""What ``airsar run`` and ``airsar sweep`` print: per configuration, the episodes and errors,
the success rate with its Wilson interval, the mean steps with its standard error, RObs and
the planning time, from the store's frame (every status, so errors are counted); with
hazards, the harm per episode (with its standard error) and the share of episodes with any
harm (with its Wilson interval)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import pandas as pd

from evaluation.results.policy_labels import entry_label
from evaluation.results.statistics import mean_interval, wilson

#: what identifies a configuration in a summary (``id``: its short id, which ``replay`` takes)
KEYS = ["id", "scenario", "policy", "responder", "assumed", "n_responders"]
COLUMNS = [*KEYS, "episodes", "errors", "success_rate", "success_ci95", "mean_steps",
           "steps_sem", "robs_total", "plan_ms_per_step"]
#: how a printed summary names its columns (the JSON keeps the names above);
#: ``plan_ms_per_step`` is all the drone spends on a step: its belief update and its decision
HEADERS = {"success_rate": "success", "success_ci95": "success 95% CI", "mean_steps": "steps",
           "steps_sem": "± sem", "robs_total": "RObs", "plan_ms_per_step": "drone ms/step",
           "harm_per_episode": "harm/ep", "harm_sem": "± sem ", "harmed_share": "harmed",
           "harmed_ci95": "harmed 95% CI"}
#: the columns a summary of episodes with hazards adds
HARM_COLUMNS = ["hazards", "harm_per_episode", "harm_sem", "harmed_share", "harmed_ci95"]


def with_fleets(frame: pd.DataFrame) -> bool:
    """Whether any of the frame's configurations is flown by a fleet."""
    return "drones" in frame and bool((frame["share"] != "-").any())


def with_hazards(frame: pd.DataFrame) -> bool:
    """Whether any of the frame's configurations has hazards."""
    return "hazards" in frame and bool((frame["hazards"] != "-").any())


def harm(finished: pd.DataFrame) -> dict[str, Any]:
    """Harm per episode (mean, standard error) and the share of episodes with any harm (with
    its Wilson interval), over finished episodes."""
    counts = finished["harms"].fillna(0).astype(float)
    mean, error, _ = mean_interval(counts)
    harmed = int((counts > 0).sum())
    return {"harm_per_episode": mean, "harm_sem": error,
            "harmed_share": harmed / len(counts) if len(counts) else float("nan"),
            "harmed_ci95": tuple(round(x, 4) for x in wilson(harmed, len(counts)))}


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Per configuration: finished episodes, episodes that ended in error, success rate, mean
    steps (and its standard error), RObs, planning time (metrics over finished episodes)."""
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    hazards = with_hazards(frame)
    fleets = ["drones", "share"] if with_fleets(frame) else []
    keys = [*KEYS, *fleets, *(["hazards"] if hazards else [])]
    columns = [*KEYS, *fleets, *COLUMNS[len(KEYS):], *(HARM_COLUMNS if hazards else [])]
    rows = []
    for key, group in frame.groupby(keys, sort=True):
        finished = group[group["status"] == "ok"]
        none = finished.empty  # every episode of the configuration ended in error
        mean, error, _ = mean_interval(finished["steps"])
        rows.append({**dict(zip(keys, key, strict=True)), "episodes": len(finished),
                     "errors": int((group["status"] == "error").sum()),
                     "success_rate": float("nan") if none else
                     float(finished["success"].mean()),
                     "success_ci95": tuple(round(x, 4) for x in wilson(
                         int(finished["success"].sum()), len(finished))),
                     "mean_steps": mean, "steps_sem": error,
                     "robs_total": int(finished["robs"].sum()),
                     "plan_ms_per_step": float("nan") if none else
                     float(finished["plan_ms_per_step"].mean()),
                     **(harm(finished) if hazards else {})})
    return pd.DataFrame(rows, columns=columns)


def printable(summary: pd.DataFrame) -> pd.DataFrame:
    """A summary as ``run`` and ``sweep`` print it: the same columns under the same names,
    the success interval as ``lo-hi``."""
    shown = summary.copy()
    for column in ("success_ci95", "harmed_ci95"):
        if column in shown:
            shown[column] = [f"{lo:.2f}-{hi:.2f}" if lo == lo else "-"
                             for lo, hi in shown[column]]
    return shown.rename(columns=HEADERS)


def played_entry(frame: pd.DataFrame) -> dict[str, Any] | None:
    """The policy entry that played a configuration's episodes when its policy delegated
    (``recommended``: the configuration it chose), as the store recorded it."""
    if "played" not in frame:
        return None
    stored = frame["played"].dropna()
    return json.loads(stored.iloc[0]) if len(stored) else None


def run_summary(every: pd.DataFrame, config: Mapping[str, Any], seed: int) -> dict[str, Any]:
    """The summary of one configuration's episodes ``every`` (every status) that ``airsar
    run`` prints: its parameters, counts, success with its 95% interval, steps with their
    standard error (None below two episodes), RObs, planning time and simulations/s."""
    frame = every[every["status"] == "ok"]
    n = len(frame)
    policy = dict(config["policy"])
    planner = {k: v for k, v in policy.items() if k != "name"}
    played = played_entry(frame)
    if played is not None:
        planner = {"chosen": played["name"], **{k: v for k, v in played.items()
                                                if k != "name"}}
    mean, error, _ = mean_interval(frame["steps"])
    successes = int(frame["success"].sum())
    return {
        "id": frame["id"].iloc[0], "scenario": frame["scenario"].iloc[0],
        "policy": policy["name"], "planner": planner,
        "label": run_label(policy, played), "responder": config["responders"][0],
        "assumed": config["assumed"][0], "responders": len(config["responders"]),
        "episodes": n, "errors": int((every["status"] == "error").sum()), "seed": seed,
        "success_rate": successes / n,
        "success_ci95": tuple(round(x, 4) for x in wilson(successes, n)),
        "mean_steps": mean, "steps_sem": None if n < 2 else error,
        "robs_total": int(frame["robs"].sum()),
        "plan_ms_per_step": float(frame["plan_ms_per_step"].mean()),
        "sims_per_s": None if frame["sims_per_s"].isna().all() else
        float(frame["sims_per_s"].mean()),
        **({"hazards": frame["hazards"].iloc[0], **harm(frame)} if with_hazards(frame)
           else {}),
        **({"drones": int(frame["drones"].iloc[0]), "share": frame["share"].iloc[0]}
           if with_fleets(frame) else {}),
    }


def run_label(policy: Mapping[str, Any], played: Mapping[str, Any] | None = None) -> str:
    """A policy's short label as reports give it, followed by what it chose when it
    delegated (``recommended → lookahead depth=1``)."""
    label = entry_label(policy)
    return label if played is None else f"{label} → {entry_label(played)}"
