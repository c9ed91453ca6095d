"""The safety task's report. For every drone on every world with hazards, it gives:

- harm per episode and the share of episodes with any harm, beside success and steps, with
  their intervals;
- the mission's cost, steps plus λ per harm;
- against the survivor-only drone on the same episodes, the ratio of harm and the ratio of
  steps, with paired bootstrap intervals;
- a plot per world of steps against harm, where a drone that prices harm (a ``harm_cost``
  parameter) draws its front over λ.

Intervals are 95%: Student's t for means (cut to what they can be), Wilson for shares, and a
percentile bootstrap over the paired episodes for the ratios.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from airsar_marl.hazards import DEFAULT_HARM_COST
from evaluation.results.episode_frame import with_policy_columns
from evaluation.results.policy_labels import entry_config
from evaluation.results.statistics import mean_bounds, wilson
from evaluation.results.summary import with_hazards

#: the drone whose harm and steps the others' are measured against: the default drone, which
#: looks for the survivor alone
SURVIVOR_ONLY = "recommended"
COLUMNS = ["scenario", "hazards", "policy", "responder", "assumed", "episodes", "success",
           "steps", "steps_lo", "steps_hi", "harm", "harm_lo", "harm_hi", "harmed",
           "harmed_lo", "harmed_hi", "mission", "harm_ratio", "harm_ratio_lo",
           "harm_ratio_hi", "steps_ratio", "steps_ratio_lo", "steps_ratio_hi"]


def safety(frame: pd.DataFrame, reference: str = SURVIVOR_ONLY,
           harm_cost: float = DEFAULT_HARM_COST, resamples: int = 2000, seed: int = 0
           ) -> pd.DataFrame:
    """One row per drone and world with hazards (scenario, layer, true and assumed model):
    success, steps, harm per episode, the share of episodes with harm, the mission's cost
    (steps + ``harm_cost`` x harm), and the ratios of harm and of steps to the drone
    ``reference`` (a policy name) on the same episodes (NaN where it did not play them)."""
    if frame.empty or not with_hazards(frame):
        return pd.DataFrame(columns=COLUMNS)
    frame = with_policy_columns(frame[frame["hazards"] != "-"])
    rng = np.random.default_rng(seed)
    rows = []
    keys = ["scenario", "hazards", "responder", "assumed"]
    for (scenario, hazards, true, assumed), part in frame.groupby(keys, sort=True):
        ref = part[part["policy_name"] == reference].drop_duplicates("seed").set_index("seed")
        for policy, group in part.groupby("policy_label", sort=True):
            harm = group["harms"].fillna(0).astype(float)
            steps = group["steps"].astype(float)
            limit = float(group["step_limit"].max())
            harmed = int((harm > 0).sum())
            row = {"scenario": scenario, "hazards": hazards, "policy": policy,
                   "responder": true, "assumed": assumed, "episodes": len(group),
                   "success": float(group["success"].mean()), "steps": float(steps.mean()),
                   "harm": float(harm.mean()), "harmed": harmed / len(group),
                   "mission": float(steps.mean() + harm_cost * harm.mean())}
            row["steps_lo"], row["steps_hi"] = mean_bounds(steps, 0, limit)
            row["harm_lo"], row["harm_hi"] = mean_bounds(harm, 0, np.inf)
            row["harmed_lo"], row["harmed_hi"] = wilson(harmed, len(group))
            row.update(_ratios(group.drop_duplicates("seed").set_index("seed"), ref, rng,
                               resamples))
            rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)


def _ratios(mine: pd.DataFrame, ref: pd.DataFrame, rng: np.random.Generator,
            resamples: int) -> dict[str, float]:
    """Harm and steps of ``mine`` over ``ref``'s on their common episodes, with percentile
    intervals of the ratio of means over paired bootstrap samples."""
    common = mine.index.intersection(ref.index)
    out = {}
    for name, column in (("harm_ratio", "harms"), ("steps_ratio", "steps")):
        value = lo = hi = np.nan
        if len(common) >= 2:
            a = mine.loc[common, column].fillna(0).to_numpy(float)
            b = ref.loc[common, column].fillna(0).to_numpy(float)
            if b.mean() > 0:
                value = a.mean() / b.mean()
                picks = rng.integers(0, len(common), size=(resamples, len(common)))
                den = b[picks].mean(axis=1)
                boot = a[picks].mean(axis=1)[den > 0] / den[den > 0]
                lo, hi = np.percentile(boot, [2.5, 97.5])
        out.update({name: float(value), f"{name}_lo": float(lo), f"{name}_hi": float(hi)})
    return out


def plot_safety_fronts(frame: pd.DataFrame, out_dir: str | os.PathLike) -> list[Path]:
    """Per world with hazards, mean steps against harm per episode for every drone (with
    their intervals), a drone's configurations that differ only in ``harm_cost`` joined in
    order of it (its front over λ); returns the files written."""
    table = safety(frame)
    if table.empty:
        return []
    costs = _harm_costs(frame)
    written = []
    for (scenario, hazards), part in table.groupby(["scenario", "hazards"], sort=True):
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        fronts: dict[str, list[tuple[float, float, float]]] = {}
        for _, row in part.iterrows():
            ax.errorbar(row["harm"], row["steps"],
                        xerr=[[row["harm"] - row["harm_lo"]], [row["harm_hi"] - row["harm"]]],
                        yerr=[[row["steps"] - row["steps_lo"]],
                              [row["steps_hi"] - row["steps"]]], fmt="o", ms=4, alpha=0.8)
            ax.annotate(row["policy"], (row["harm"], row["steps"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
            family, cost = costs.get(row["policy"], (None, None))
            if family is not None:
                fronts.setdefault(family, []).append((cost, row["harm"], row["steps"]))
        fronts = {family: points for family, points in fronts.items() if len(points) > 1}
        for family, points in fronts.items():
            points.sort()
            ax.plot([p[1] for p in points], [p[2] for p in points], "-", lw=1,
                    label=f"{family} over harm_cost")
        ax.set_xlabel("harm per episode")
        ax.set_ylabel("steps to the survivor (mean)")
        ax.set_title(f"{scenario}, hazards {hazards}", fontsize=9)
        if fronts:
            ax.legend(fontsize=7)
        fig.tight_layout()
        path = Path(out_dir) / f"safety_{_file_part(scenario)}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def _harm_costs(frame: pd.DataFrame) -> dict[str, tuple[str, float]]:
    """Each policy label whose configuration prices harm: its family (the policy's name and
    what else sets it apart) and its ``harm_cost``."""
    labelled = with_policy_columns(frame)
    out = {}
    for label, text in zip(labelled["policy_label"], labelled["config"], strict=True):
        entry = json.loads(text)["policy"]
        cost = getattr(entry_config(entry), "harm_cost", None)
        if cost is not None:
            rest = {k: v for k, v in sorted(entry.items()) if k not in ("harm_cost", "name")}
            family = " ".join([str(entry.get("name")), *(f"{k}={v}" for k, v in rest.items())])
            out[label] = (family, float(cost))
    return out


def _file_part(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "-" for c in text).strip("-")
