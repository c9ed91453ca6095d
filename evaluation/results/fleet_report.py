"""The fleet report: steps against team size. For every fleet policy on every world (scenario,
team of responders) and every fleet size it gives success and mean steps with their
intervals, and, on the same episodes, the ratio of its mean steps to one drone's (the lone
``recommended`` drone) and the paired gain of the coordinated drones over as many independent
``recommended`` drones; and it plots steps against the number of drones.

Intervals are 95%: Student's t for means (cut to what they can be), Wilson for shares and a
percentile bootstrap over the paired episodes for ratios and gains.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from evaluation.results.episode_frame import with_policy_columns
from evaluation.results.statistics import bootstrap_interval, mean_bounds, wilson
from evaluation.results.summary import with_fleets
from planners.fleet import CoordinatedDrones

#: the one drone every fleet's steps are measured against
ONE_DRONE = "recommended"
COLUMNS = ["scenario", "n_responders", "fleet", "drones", "episodes", "success", "success_lo",
           "success_hi", "steps", "steps_lo", "steps_hi", "vs_one_drone", "vs_one_drone_lo",
           "vs_one_drone_hi", "gain_over_independent", "gain_lo", "gain_hi"]


def _fleet_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """The frame with the policy columns and ``fleet``, the policy's label without its
    fleet's size (a lone drone's rows are its fleet of one)."""
    out = with_policy_columns(frame)
    out["fleet"] = [label.split(" ×")[0] for label in out["policy_label"]]
    return out


def fleet_scaling(frame: pd.DataFrame, reference: str = ONE_DRONE, resamples: int = 2000,
                  seed: int = 0) -> pd.DataFrame:
    """One row per fleet policy, world and fleet size: success and steps with intervals,
    the ratio of its mean steps to the one drone ``reference``'s (a policy name, flown
    alone) on the same episodes, and for coordinated drones the paired gain in steps over
    independent drones flying ``reference``, as many."""
    if frame.empty or not with_fleets(frame):
        return pd.DataFrame(columns=COLUMNS)
    frame = _fleet_columns(frame)
    rng = np.random.default_rng(seed)
    rows = []
    for (scenario, n_resp), part in frame.groupby(["scenario", "n_responders"], sort=True):
        lone = part[(part["policy_name"] == reference) & (part["share"] == "-")]
        ref = lone.drop_duplicates("seed").set_index("seed")["steps"].astype(float)
        by_seed = {key: group.drop_duplicates("seed").set_index("seed")["steps"].astype(float)
                   for key, group in part.groupby(["fleet", "drones"])}
        for (fleet, drones), group in part.groupby(["fleet", "drones"], sort=True):
            steps = group["steps"].astype(float)
            wins = int(group["success"].sum())
            row = {"scenario": scenario, "n_responders": n_resp, "fleet": fleet,
                   "drones": int(drones), "episodes": len(group),
                   "success": wins / len(group), "steps": float(steps.mean())}
            row["success_lo"], row["success_hi"] = wilson(wins, len(group))
            row["steps_lo"], row["steps_hi"] = mean_bounds(steps, 0,
                                                           float(group["step_limit"].max()))
            mine = group.drop_duplicates("seed").set_index("seed")["steps"].astype(float)
            row["vs_one_drone"], row["vs_one_drone_lo"], row["vs_one_drone_hi"] = \
                _ratio(mine, ref, rng, resamples)
            row["gain_over_independent"] = row["gain_lo"] = row["gain_hi"] = np.nan
            if group["policy_name"].iloc[0] == CoordinatedDrones.name:
                other = by_seed.get((reference, drones))
                if other is not None:
                    common = mine.index.intersection(other.index)
                    gain = (other[common] - mine[common]).to_numpy()
                    if len(gain):
                        row["gain_over_independent"] = float(gain.mean())
                        row["gain_lo"], row["gain_hi"] = bootstrap_interval(gain, rng,
                                                                            resamples)
            rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)


def _ratio(mine: pd.Series, ref: pd.Series, rng: np.random.Generator, resamples: int
           ) -> tuple[float, float, float]:
    """Mean of ``mine`` over mean of ``ref`` on their common episodes, with a percentile
    interval over paired bootstrap samples (NaN below two common episodes)."""
    common = mine.index.intersection(ref.index)
    if len(common) < 2:
        return (np.nan, np.nan, np.nan)
    a, b = mine[common].to_numpy(), ref[common].to_numpy()
    picks = rng.integers(0, len(common), size=(resamples, len(common)))
    boot = a[picks].mean(axis=1) / b[picks].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return (float(a.mean() / b.mean()), float(lo), float(hi))


def plot_fleet_scaling(frame: pd.DataFrame, out_dir: str | os.PathLike) -> list[Path]:
    """Mean steps against the number of drones, a line per fleet policy with its intervals,
    one panel per responder team, one figure per scenario; returns the files written."""
    table = fleet_scaling(frame)
    written = []
    for scenario, part in table.groupby("scenario", sort=True):
        teams = sorted(part["n_responders"].unique())
        fig, axes = plt.subplots(1, len(teams), figsize=(5.2 * len(teams), 4.2),
                                 squeeze=False, sharey=True)
        for ax, team in zip(axes[0], teams, strict=True):
            rows = part[part["n_responders"] == team]
            for fleet, line in rows.groupby("fleet", sort=True):
                line = line.sort_values("drones")
                ax.errorbar(line["drones"], line["steps"],
                            yerr=[line["steps"] - line["steps_lo"],
                                  line["steps_hi"] - line["steps"]],
                            fmt="-o", ms=4, capsize=3, label=fleet)
            ax.set_xticks(sorted(rows["drones"].unique()))
            ax.set_xlabel("drones")
            ax.set_title(f"{scenario}, {team} responder(s)", fontsize=9)
        axes[0][0].set_ylabel("steps to the survivor (mean, 95% CI)")
        axes[0][-1].legend(fontsize=7)
        fig.tight_layout()
        path = Path(out_dir) / f"fleet_{_file_part(scenario)}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def _file_part(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "-" for c in label).strip("-")
