"""Reports from a results store: the paper's Table 1 and Table 2 layouts, the robustness matrix
(true responder model x the drone's assumed model), and plots.

Every figure is computed from the stored episodes; intervals are 95%: Wilson for success rates,
1.96 standard errors for mean steps.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no screen
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from planners.pomcp import POMCPConfig

ENTROPY_STRATEGIES = ("chES", "thES", "ehES", "fhES")
Z95 = 1.96


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a success rate."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # the interval always holds p (exactly at 0 and 1, where rounding would put it outside)
    return (float(min(max(centre - half, 0.0), p)), float(max(min(centre + half, 1.0), p)))


def with_policy_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """The store's frame plus the drone policy's parameters as columns (POMCP defaults filled
    in): policy_name, simulations, exploration, entropy, rollout, rollout_action, belief."""
    out = frame.copy()
    rows = []
    for text in out["config"]:
        policy = json.loads(text)["policy"]
        row: dict[str, Any] = {"policy_name": policy["name"]}
        if policy["name"] == "pomcp":
            cfg = POMCPConfig(**{k: v for k, v in policy.items() if k != "name"})
            row.update(simulations=cfg.simulations, exploration=cfg.exploration,
                       entropy=cfg.entropy if cfg.exploration in ENTROPY_STRATEGIES else "-",
                       rollout=cfg.rollout, rollout_action=cfg.rollout_action,
                       belief=cfg.belief)
        rows.append(row)
    extra = pd.DataFrame(rows, index=out.index)
    for column in ("simulations", "exploration", "entropy", "rollout", "rollout_action",
                   "belief"):
        if column not in extra:
            extra[column] = None
    return pd.concat([out, extra], axis=1)


def table1(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 1 layout, per scenario: rows Success, Steps, RObs (and Episodes); one
    column per (simulations, exploration strategy) of the POMCP runs, in the paper's order,
    and one per baseline beside them."""
    frame = with_policy_columns(frame)
    blocks = []
    for scenario, part in frame.groupby("scenario", sort=True):
        columns: dict[tuple[str, str], dict[str, float]] = {}
        pomcp = part[part["policy_name"] == "pomcp"]
        for (sims, strategy), group in pomcp.groupby(["simulations", "exploration"]):
            columns[(f"{int(sims)} sims", strategy)] = _table1_column(group)
        for name, group in part[part["policy_name"] != "pomcp"].groupby("policy_name"):
            columns[("baseline", name)] = _table1_column(group)
        block = pd.DataFrame(columns)
        block = block.reindex(sorted(block.columns, key=_column_order), axis=1)
        block.columns = [f"{group} {name}" if group != "baseline" else name
                         for group, name in block.columns]
        block.index = pd.MultiIndex.from_product([[scenario], block.index],
                                                 names=["scenario", ""])
        blocks.append(block)
    return pd.concat(blocks) if blocks else pd.DataFrame()


def _column_order(column: tuple[str, str]) -> tuple:
    group, name = column
    strategies = ("chES", "rrES", "thES", "dfES", "ehES", "fhES")  # the paper's order
    if group == "baseline":
        return (1, 0, name)
    sims = -int(group.split()[0])
    return (0, sims, strategies.index(name) if name in strategies else 99)


def _table1_column(group: pd.DataFrame) -> dict[str, float]:
    return {"Success": float(group["success"].mean()), "Steps": float(group["steps"].mean()),
            "RObs": int(group["robs"].sum()), "Episodes": len(group)}


def table2(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 2 layout, one row per POMCP configuration, best reward first: Approx
    (aF), Rollout Pol, Rollout Act, Expl Strategy, H, steps, time (planning seconds), reward,
    reward/time."""
    frame = with_policy_columns(frame)
    pomcp = frame[frame["policy_name"] == "pomcp"].copy()
    if pomcp.empty:
        return pd.DataFrame(columns=["Approx", "Rollout Pol", "Rollout Act", "Expl Strategy",
                                     "H", "steps", "time", "reward", "reward/time"])
    pomcp["seconds"] = pomcp["plan_ms_per_step"] * pomcp["steps"] / 1000
    keys = ["belief", "rollout", "rollout_action", "exploration", "entropy", "scenario"]
    rows = []
    for (belief, rollout, act, strategy, entropy, scenario), group in pomcp.groupby(keys):
        seconds = float(group["seconds"].sum())
        reward = float(group["total_reward"].sum())
        rows.append({"Scenario": scenario, "Approx": belief == "aF", "Belief": belief,
                     "Rollout Pol": rollout, "Rollout Act": act, "Expl Strategy": strategy,
                     "H": entropy, "steps": int(group["steps"].sum()),
                     "time": round(seconds, 3), "reward": reward,
                     "reward/time": round(reward / seconds, 3) if seconds > 0 else np.nan,
                     "episodes": len(group)})
    return pd.DataFrame(rows).sort_values(["reward", "reward/time"], ascending=False,
                                          ignore_index=True)


def robustness(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (policy, true responder model, assumed model): episodes, success rate with
    its Wilson interval, mean steps with a 95% interval."""
    rows = []
    keys = ["scenario", "policy", "responder", "assumed"]
    for (scenario, policy, true, assumed), group in frame.groupby(keys):
        n = len(group)
        wins = int(group["success"].sum())
        lo, hi = wilson(wins, n)
        steps = group["steps"].astype(float)
        half = Z95 * steps.std(ddof=1) / np.sqrt(n) if n > 1 else np.nan
        rows.append({"scenario": scenario, "policy": policy, "true": true,
                     "assumed": assumed, "episodes": n,
                     "success": wins / n, "success_lo": lo, "success_hi": hi,
                     "steps": float(steps.mean()), "steps_lo": float(steps.mean() - half),
                     "steps_hi": float(steps.mean() + half)})
    return pd.DataFrame(rows)


def robustness_matrix(rows: pd.DataFrame, scenario: str, policy: str,
                      value: str = "success") -> pd.DataFrame:
    """The matrix of one policy on one scenario: true model (rows) x assumed model
    (columns)."""
    chosen = rows[(rows["policy"] == policy) & (rows["scenario"] == scenario)]
    return chosen.pivot(index="true", columns="assumed", values=value)


def plot_configurations(frame: pd.DataFrame, path: str | os.PathLike) -> None:
    """Success rate and mean steps per configuration, with 95% error bars."""
    summary = frame.groupby(["scenario", "policy", "responder", "assumed"])
    stats = summary.agg(n=("success", "size"), wins=("success", "sum"),
                        steps=("steps", "mean"), sem=("steps", "sem")).reset_index()
    labels = [f"{r.scenario} | {r.policy} | {r.responder}->{r.assumed}"
              for r in stats.itertuples()]
    rate = stats["wins"] / stats["n"]
    bounds = np.array([wilson(int(w), int(n)) for w, n in zip(stats["wins"], stats["n"],
                                                             strict=True)])
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.4 * len(stats) + 1.5), sharey=True)
    y = np.arange(len(stats))
    axes[0].barh(y, rate, xerr=[rate - bounds[:, 0], bounds[:, 1] - rate], color="tab:green",
                 capsize=3)
    axes[0].set_xlim(0, 1)
    axes[0].set_xlabel("success rate (95% Wilson)")
    axes[1].barh(y, stats["steps"], xerr=Z95 * stats["sem"].fillna(0), color="tab:blue",
                 capsize=3)
    axes[1].set_xlabel("mean steps (95%)")
    axes[0].set_yticks(y, labels, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_robustness(rows: pd.DataFrame, scenario: str, policy: str,
                    path: str | os.PathLike) -> None:
    """The robustness matrix of one policy on one scenario as a heatmap of success rates."""
    matrix = robustness_matrix(rows, scenario, policy)
    fig, ax = plt.subplots(figsize=(1.6 * matrix.shape[1] + 2, 1.0 * matrix.shape[0] + 1.5))
    image = ax.imshow(matrix.to_numpy(dtype=float), vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(matrix.shape[1]), matrix.columns, rotation=30, ha="right")
    ax.set_yticks(range(matrix.shape[0]), matrix.index)
    for (i, j), v in np.ndenumerate(matrix.to_numpy(dtype=float)):
        if np.isfinite(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", color="w" if v < 0.6 else "k")
    ax.set_xlabel("drone's assumed model")
    ax.set_ylabel("true responder model")
    ax.set_title(f"success on {scenario}: {policy}", fontsize=8)
    fig.colorbar(image, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(frame: pd.DataFrame, out_dir: str | os.PathLike) -> dict[str, Any]:
    """Write every table (Markdown and CSV) and plot (PNG) to ``out_dir``; returns the
    tables."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables: dict[str, pd.DataFrame] = {"table1": table1(frame), "table2": table2(frame),
                                       "robustness": robustness(frame)}
    for name, table in tables.items():
        table.to_csv(out / f"{name}.csv")
        (out / f"{name}.md").write_text(table.to_markdown(floatfmt=".3f") + "\n")
    if not frame.empty:
        plot_configurations(frame, out / "configurations.png")
        pairs = tables["robustness"][["scenario", "policy"]].drop_duplicates()
        for scenario, policy in pairs.itertuples(index=False):
            safe = "".join(c if c.isalnum() else "_" for c in f"{scenario}_{policy}")[:80]
            plot_robustness(tables["robustness"], scenario, policy,
                            out / f"robustness_{safe}.png")
    return tables


def as_markdown(tables: Mapping[str, pd.DataFrame]) -> str:
    parts = []
    titles = {"table1": "Table 1 layout: success, steps, RObs",
              "table2": "Table 2 layout: POMCP configurations",
              "robustness": "Robustness: true model x assumed model"}
    for name, table in tables.items():
        parts.append(f"## {titles.get(name, name)}\n\n{table.to_markdown(floatfmt='.3f')}\n")
    return "\n".join(parts)
