"""Reports from a results store: the paper's Table 1 and Table 2 layouts, the robustness matrix
(true responder model x the drone's assumed model) with what each wrong assumption costs against
the matched drone and its worst case, the information use of each configuration (how much of
the sweep-to-oracle gap it closes), and plots.

Every figure is computed from the stored episodes, per true and assumed model (nothing is
pooled across them); each configuration has one short label everywhere, which
``configurations.csv`` maps to its full configuration. Intervals are 95%: Wilson for success
rates, Student's t for mean steps, a paired percentile bootstrap for differences (so a
difference of success rates stays in [-1, 1]). Sections without content are left out, and the
report says which and why.
"""

from __future__ import annotations

import json
import os
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no screen
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from airsar_marl.hazards import DEFAULT_HARM_COST
from evaluation.results.certified_bounds import GRADING_BUDGET_S, certified_bounds
from evaluation.results.episode_frame import with_policy_columns
from evaluation.results.fleet_report import fleet_scaling, plot_fleet_scaling
from evaluation.results.safety_report import plot_safety_fronts, safety
from evaluation.results.statistics import (
    bootstrap_interval,
    clip_interval,
    mean_bounds,
    wilson,
)
from evaluation.results.summary import with_fleets, with_hazards
from evaluation.specification.experiment import config_sensor


def table1(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 1 layout: per scenario and pair of true and assumed models the rows
    Success, Steps (mean), RObs (total) and Episodes (columns ``scenario``, ``responder``,
    ``assumed`` and ``metric``), one column per drone policy (labelled by
    :func:`policy_labels`), POMCP by budget then in the paper's strategy order, baselines
    last. A policy that assumes nothing (the sweep, the oracle) plays the same episodes under
    every assumed model, and shows in each."""
    frame = with_policy_columns(frame)
    order = _column_order_of(frame)
    labels = sorted(order, key=order.get)
    rows = []
    for (scenario, true), part in frame.groupby(["scenario", "responder"], sort=True):
        assuming = part[part["uses_assumed_models"]]
        models = sorted(assuming["assumed"].unique()) or sorted(part["assumed"].unique())
        for assumed in models:
            chosen = part[(part["assumed"] == assumed) | ~part["uses_assumed_models"]]
            columns = {label: _table1_column(group)
                       for label, group in chosen.groupby("policy_label")}
            for metric in TABLE1_METRICS:
                rows.append({"scenario": scenario, "responder": true, "assumed": assumed,
                             "metric": metric,
                             **{label: columns[label][metric] if label in columns else None
                                for label in labels}})
    return pd.DataFrame(rows, columns=["scenario", "responder", "assumed", "metric", *labels],
                        dtype=object)


def _column_order_of(frame: pd.DataFrame) -> dict[str, tuple]:
    strategies = ("chES", "rrES", "thES", "dfES", "ehES", "fhES")  # the paper's order
    keys = {}
    for row in frame.drop_duplicates("policy_label").itertuples():
        if pd.isna(row.exploration):  # (a policy without a search budget and strategy)
            keys[row.policy_label] = (1, 0, 0, row.policy_label)
        else:
            keys[row.policy_label] = (0, -int(row.simulations),
                                      strategies.index(row.exploration), row.policy_label)
    return keys


#: Table 1's rows per scenario and models, with their units
TABLE1_METRICS = ("Success", "Steps (mean)", "RObs (total)", "Episodes")


def _table1_column(group: pd.DataFrame) -> dict[str, float | int]:
    group = group.drop_duplicates("seed")  # a policy that assumes nothing shows once per seed
    return {"Success": float(group["success"].mean()),
            "Steps (mean)": float(group["steps"].mean()),
            "RObs (total)": int(group["robs"].sum()), "Episodes": len(group)}


TABLE2_COLUMNS = ["Scenario", "Approx", "Belief", "Rollout Pol", "Rollout Act",
                  "Expl Strategy", "H", "Budget", "Sims (mean)", "steps (total)",
                  "time (s, total)", "reward (total)", "reward/time (1/s)", "steps (mean)",
                  "ms per step", "episodes", "responder", "assumed", "policy"]


def table2(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 2 layout, one row per POMCP configuration and pair of models (nothing
    is pooled), best reward first. The paper's totals over the episodes (steps, planning
    seconds, reward, reward per planning second) stand beside the means that compare with
    Table 1 and ``plan_ms_per_step`` (steps per episode, ms per step); ``Budget`` is the
    simulation count or the time budget, and ``Sims (mean)`` what a step ran on average (the
    store's replay records give it for a time budget)."""
    frame = with_policy_columns(frame)
    pomcp = frame[frame["exploration"].notna()].copy()  # (the configurations with a strategy)
    if pomcp.empty:
        return pd.DataFrame(columns=TABLE2_COLUMNS)
    pomcp["seconds"] = pomcp["plan_ms_per_step"] * pomcp["steps"] / 1000
    rows = []
    for (scenario, true, assumed, label), group in pomcp.groupby(
            ["scenario", "responder", "assumed", "policy_label"]):
        first = group.iloc[0]
        seconds = float(group["seconds"].sum())
        reward = float(group["total_reward"].sum())
        steps = int(group["steps"].sum())
        spec = json.loads(first["config"])["policy"]
        budget_ms = spec.get("time_budget_ms")
        rows.append({"Scenario": scenario, "Approx": first["belief"] == "aF",
                     "Belief": first["belief"], "Rollout Pol": first["rollout"],
                     "Rollout Act": first["rollout_action"],
                     "Expl Strategy": first["exploration"], "H": first["entropy"],
                     "Budget": f"{budget_ms:g} ms" if budget_ms is not None else
                     f"{int(first['simulations'])} sims",
                     "Sims (mean)": _mean_simulations(group, int(first["simulations"]),
                                                      budget_ms),
                     "steps (total)": steps, "time (s, total)": round(seconds, 3),
                     "reward (total)": reward,
                     "reward/time (1/s)": round(reward / seconds, 3) if seconds > 0 else np.nan,
                     "steps (mean)": steps / len(group),
                     "ms per step": 1000 * seconds / steps if steps else np.nan,
                     "episodes": len(group), "responder": true, "assumed": assumed,
                     "policy": label})
    return pd.DataFrame(rows, columns=TABLE2_COLUMNS).sort_values(
        ["reward (total)", "reward/time (1/s)"], ascending=False, ignore_index=True)


def _mean_simulations(group: pd.DataFrame, simulations: int, budget_ms: float | None
                      ) -> float:
    """Simulations per step: the count, or under a time budget the recorded ones."""
    if budget_ms is None:
        return float(simulations)
    counts = [n for text in group.get("replay", pd.Series(dtype=object)).dropna()
              for n in json.loads(text).get("simulations", [])]
    return float(np.mean(counts)) if counts else np.nan


def robustness(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (policy, true responder model, assumed model): episodes, success rate with
    its Wilson interval, mean steps with a 95% t interval. Policies by their short labels."""
    hazards = with_hazards(frame)
    frame = with_policy_columns(frame)
    rows = []
    keys = ["scenario", "policy_label", "responder", "assumed"]
    for (scenario, policy, true, assumed), group in frame.groupby(keys):
        n = len(group)
        wins = int(group["success"].sum())
        lo, hi = wilson(wins, n)
        steps_lo, steps_hi = mean_bounds(group["steps"], 0, group["step_limit"].max())
        row = {"scenario": scenario, "policy": policy, "true": true,
               "assumed": assumed, "episodes": n,
               "success": wins / n, "success_lo": lo, "success_hi": hi,
               "steps": float(group["steps"].mean()), "steps_lo": steps_lo,
               "steps_hi": steps_hi}
        if hazards:  # harm per episode, as its own matrix
            harm = group["harms"].fillna(0).astype(float)
            row["harm"] = float(harm.mean())
            row["harm_lo"], row["harm_hi"] = mean_bounds(harm, 0, np.inf)
        rows.append(row)
    return pd.DataFrame(rows, columns=["scenario", "policy", "true", "assumed", "episodes",
                                       "success", "success_lo", "success_hi", "steps",
                                       "steps_lo", "steps_hi",
                                       *(("harm", "harm_lo", "harm_hi") if hazards else ())])


def information_use(frame: pd.DataFrame, resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """How much of the gap between the sweep (which reads nothing from the responders) and
    the oracle (which knows the target) each configuration closes: (sweep steps - its steps) /
    (sweep steps - oracle steps), on the same episodes (paired by seed within a scenario and
    true model), with a 95% percentile interval from ``resamples`` paired bootstrap samples
    (seeded: the same store gives the same interval). 1 is the oracle's steps, 0 the sweep's,
    below 0 worse than the sweep. Where the store holds the informed control (told the
    responders' cells), ``watching_use`` is the same share of the sweep-to-informed gap: how
    much of the value of watching the drone collects."""
    columns = ["scenario", "policy", "responder", "assumed", "episodes", "information_use",
               "lo", "hi", "watching_use", "watching_lo", "watching_hi"]
    frame = with_policy_columns(frame)
    rng = np.random.default_rng(seed)
    rows = []
    for (scenario, true), part in frame.groupby(["scenario", "responder"], sort=True):
        reference = {name: part[part["policy_name"] == name].drop_duplicates("seed")
                     .set_index("seed")["steps"].astype(float)
                     for name in ("sweep", "oracle", "informed")}
        if reference["sweep"].empty or reference["oracle"].empty:
            continue
        for (policy, assumed), group in part.groupby(["policy_label", "assumed"], sort=True):
            if group["policy_name"].iloc[0] == "sweep" or group["privileged"].iloc[0]:
                continue
            steps = group.drop_duplicates("seed").set_index("seed")["steps"].astype(float)
            common = steps.index.intersection(reference["sweep"].index) \
                .intersection(reference["oracle"].index)
            if len(common) < 2:
                continue
            picks = rng.integers(0, len(common), size=(resamples, len(common)))
            sweep, mine = reference["sweep"][common].to_numpy(), steps[common].to_numpy()
            row = {"scenario": scenario, "policy": policy, "responder": true,
                   "assumed": assumed, "episodes": len(common)}
            limit = float(group["step_limit"].max())
            row["information_use"], row["lo"], row["hi"] = _gap_share(
                sweep, mine, reference["oracle"][common].to_numpy(), picks, limit)
            informed = reference["informed"]
            value = lo = hi = np.nan
            if common.isin(informed.index).all():
                value, lo, hi = _gap_share(sweep, mine, informed[common].to_numpy(), picks,
                                           limit)
            row.update(watching_use=value, watching_lo=lo, watching_hi=hi)
            row["note"] = "" if np.isfinite(row["lo"]) else TOO_FEW
            rows.append(row)
    return pd.DataFrame(rows, columns=[*columns, "note"])


#: what an information use says where its episodes cannot tell the sweep from the reference
TOO_FEW = "too few episodes: the sweep-to-reference gap is within noise"


def _gap_share(sweep: np.ndarray, mine: np.ndarray, best: np.ndarray, picks: np.ndarray,
               limit: float) -> tuple[float, float, float]:
    """(sweep - mine) / (sweep - best) in mean steps, with the percentile interval of the
    paired bootstrap samples ``picks``, both within what the share can be: at most 1 (no
    drone finds the target sooner than the reference told where it is; above 1 is noise) and
    at least (sweep - limit) / (sweep - best) (no drone takes more than the step limit). Where
    the samples' gap (sweep - best) reaches 0 in more than 2.5% of them, the 95% interval is
    unbounded: the share and its interval are NaN (:data:`TOO_FEW`)."""
    gaps = sweep[picks].mean(1) - best[picks].mean(1)
    gap = sweep.mean() - best.mean()
    if gap <= 0 or np.mean(gaps <= 0) > 0.025:
        return (np.nan, np.nan, np.nan)
    boot = (sweep[picks].mean(1) - mine[picks].mean(1))[gaps > 0] / gaps[gaps > 0]
    floor = (sweep.mean() - limit) / gap
    lo, hi = clip_interval(tuple(np.percentile(boot, [2.5, 97.5])), floor, 1.0)
    value = min(max((sweep.mean() - mine.mean()) / gap, floor), 1.0)
    return float(value), lo, hi


def assumption_loss(frame: pd.DataFrame, resamples: int = 2000, seed: int = 0
                    ) -> pd.DataFrame:
    """What a wrong assumption costs: for each (scenario, policy, true model, assumed model)
    with the assumed model not the true one, the matched drone's (assumed = true) success
    minus this one's, and this one's steps minus the matched one's, on the same episodes
    (paired by seed), each with a 95% paired bootstrap interval (seeded). Positive is a loss.
    Policies that assume nothing (the sweep, the oracle) are left out: no assumption of theirs
    can be wrong."""
    columns = ["scenario", "policy", "true", "assumed", "episodes", "success_loss",
               "success_loss_lo", "success_loss_hi", "steps_loss", "steps_loss_lo",
               "steps_loss_hi"]
    frame = with_policy_columns(frame)
    frame = frame[frame["uses_assumed_models"].astype(bool)]
    rng = np.random.default_rng(seed)
    rows = []
    for (scenario, policy, true), part in frame.groupby(["scenario", "policy_label",
                                                        "responder"]):
        matched = part[part["assumed"] == true].drop_duplicates("seed").set_index("seed")
        if matched.empty:
            continue
        for assumed, group in part.groupby("assumed"):
            if assumed == true:
                continue
            mine = group.drop_duplicates("seed").set_index("seed")
            common = mine.index.intersection(matched.index)
            if len(common) < 2:
                continue
            row = {"scenario": scenario, "policy": policy, "true": true, "assumed": assumed,
                   "episodes": len(common)}
            for name, sign, column in (("success", 1.0, "success"), ("steps", -1.0, "steps")):
                diff = sign * (matched.loc[common, column].astype(float).to_numpy()
                               - mine.loc[common, column].astype(float).to_numpy())
                lo, hi = bootstrap_interval(diff, rng, resamples)
                row.update({f"{name}_loss": float(diff.mean()), f"{name}_loss_lo": lo,
                            f"{name}_loss_hi": hi})
            rows.append(row)
    return pd.DataFrame(rows, columns=columns)


def worst_case_loss(losses: pd.DataFrame) -> pd.DataFrame:
    """Each assumed model's worst case over the true models (of :func:`assumption_loss`):
    its largest success loss, with the true model it happens under and its interval, and its
    largest steps loss."""
    columns = ["scenario", "policy", "assumed", "true_models", "worst_success_loss",
               "lo", "hi", "worst_for", "worst_steps_loss", "worst_steps_for"]
    rows = []
    for (scenario, policy, assumed), group in losses.groupby(["scenario", "policy", "assumed"]):
        worst = group.loc[group["success_loss"].idxmax()]
        slow = group.loc[group["steps_loss"].idxmax()]
        rows.append({"scenario": scenario, "policy": policy, "assumed": assumed,
                     "true_models": len(group), "worst_success_loss": worst["success_loss"],
                     "lo": worst["success_loss_lo"], "hi": worst["success_loss_hi"],
                     "worst_for": worst["true"], "worst_steps_loss": slow["steps_loss"],
                     "worst_steps_for": slow["true"]})
    return pd.DataFrame(rows, columns=columns)


def optimum_gap(frame: pd.DataFrame, time_budget_s: float = GRADING_BUDGET_S) -> pd.DataFrame:
    """How far each configuration is from the best possible drone: for every world in the
    store (scenario, true responders as the drone's assumed models, sensor, step limit), the
    certified bounds on the optimum of E[steps] that
    :func:`evaluation.results.certified_bounds.certified_bounds` finds within ``time_budget_s`` (the
    bound search, its upper bound lowered by the bound policies' exact values; equal where it
    is solved: then ``optimum`` is the value),
    and each configuration's mean steps above the lower bound with a 95% t interval: what it
    may lose against the optimum at most (``gap``), and at least (``gap_to_upper``, above the
    upper bound; negative when the bounds are apart). Privileged baselines (the oracle, told
    the target) are left out: the optimum is for a drone that is not told it."""
    from evaluation.specification.scenarios import load_scenario
    from planners.exact import SolverBudgetError

    columns = ["scenario", "policy", "responder", "assumed", "episodes", "steps", "exact",
               "optimum", "optimum_lower", "optimum_upper", "gap", "gap_lo", "gap_hi",
               "gap_to_upper", "solve_seconds"]
    frame = with_policy_columns(frame)
    frame = frame[~frame["privileged"].astype(bool)]
    rows = []
    worlds: dict[str, Any] = {}
    for text in frame["config"].unique():
        config = json.loads(text)
        world = json.dumps({k: config.get(k) for k in ("scenario", "responders", "max_steps",
                                                        "sensor_range", "detection_prob",
                                                        "sensor")},
                           sort_keys=True)
        worlds.setdefault(world, []).append(text)
    for world, texts in worlds.items():
        spec = json.loads(world)
        sc = load_scenario(spec["scenario"])
        limit = spec["max_steps"] or sc.max_steps
        try:
            sensor = config_sensor({k: v for k, v in spec.items() if v is not None})
            best = certified_bounds(sc, spec["responders"], sensor=sensor, limit=limit,
                                    time_budget_s=time_budget_s).result
        except SolverBudgetError:
            continue
        part = frame[frame["config"].isin(texts)]
        for (policy, true, assumed), group in part.groupby(["policy_label", "responder",
                                                            "assumed"]):
            steps = group["steps"].astype(float)
            mean = float(steps.mean())
            lo, hi = mean_bounds(steps, 0, limit)
            gap = float(mean - best.lower)
            rows.append({"scenario": group["scenario"].iloc[0], "policy": policy,
                         "responder": true, "assumed": assumed, "episodes": len(steps),
                         "steps": float(steps.mean()), "exact": best.exact,
                         "optimum": best.value if best.exact else float("nan"),
                         "optimum_lower": best.lower, "optimum_upper": best.upper,
                         "gap": gap, "gap_lo": lo - best.lower, "gap_hi": hi - best.lower,
                         "gap_to_upper": float(mean - best.upper),
                         "solve_seconds": round(best.seconds, 1)})
    return pd.DataFrame(rows, columns=columns)


def robustness_matrix(rows: pd.DataFrame, scenario: str, policy: str,
                      value: str = "success") -> pd.DataFrame:
    """The matrix of one policy on one scenario: true model (rows) x assumed model
    (columns)."""
    chosen = rows[(rows["policy"] == policy) & (rows["scenario"] == scenario)]
    return chosen.pivot(index="true", columns="assumed", values=value)


def configuration_stats(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration (scenario, policy, true and assumed models): a short
    ``label``, its ``id`` (which ``replay ID:TRIAL`` takes), episodes, success rate with its
    Wilson interval, mean steps with a 95% interval, and the full policy configuration."""
    frame = with_policy_columns(frame)
    keys = ["scenario", "policy", "responder", "assumed", "id"]
    stats = frame.groupby(keys).agg(
        policy_label=("policy_label", "first"), privileged=("privileged", "first"),
        episodes=("success", "size"),
        successes=("success", "sum"), steps=("steps", "mean")).reset_index()
    order = _column_order_of(frame)
    stats = stats.sort_values(["scenario", "policy_label", "responder", "assumed"],
                              key=lambda c: c.map(order) if c.name == "policy_label" else c,
                              ignore_index=True)
    stats["successes"] = stats["successes"].astype(int)
    stats["success"] = stats["successes"] / stats["episodes"]
    bounds = [wilson(int(w), int(n)) for w, n in zip(stats["successes"], stats["episodes"],
                                                     strict=True)]
    stats["success_lo"] = [lo for lo, _ in bounds]
    stats["success_hi"] = [hi for _, hi in bounds]
    bounds_of = {key: mean_bounds(group["steps"], 0, group["step_limit"].max())
                 for key, group in frame.groupby(keys)}  # (NaN below two episodes: the mean)
    steps_bounds = np.array([bounds_of[tuple(key)]
                             for key in stats[keys].itertuples(index=False)]).reshape(-1, 2)
    mean = stats["steps"].to_numpy()[:, None]
    steps_bounds = np.where(np.isfinite(steps_bounds), steps_bounds, mean)
    stats["steps_lo"], stats["steps_hi"] = steps_bounds[:, 0], steps_bounds[:, 1]
    label = stats["policy_label"].astype(str)
    if stats["scenario"].nunique() > 1:  # scenario and models are named only where they vary
        label = stats["scenario"].astype(str) + " | " + label
    if stats["responder"].nunique() > 1 or stats["assumed"].nunique() > 1:
        models = [short_model(true) if true == assumed else
                  f"{short_model(true)}→{short_model(assumed)}"
                  for true, assumed in zip(stats["responder"], stats["assumed"], strict=True)]
        label = label + " | " + pd.Series(models, index=stats.index)
    repeated = label.duplicated(keep=False)  # configurations alike but for what is not shown
    label = label.where(~repeated, label + " [" + stats["id"] + "]")
    stats.insert(0, "label", label)
    return stats.drop(columns="policy_label")


#: bars in one configurations plot at most: beyond, the best by success, then steps
MAX_BARS = 20
#: characters of a label on one line of a plot
LABEL_WIDTH = 34


def short_model(label: str) -> str:
    """A model label short enough for a plot: a mixture's components by their initials
    (``goal_seeker|lazy|noisy_rational`` is ``gs|lazy|nr``); the tables keep the full one."""
    if "|" not in label or len(label) <= LABEL_WIDTH // 2:
        return label
    return "|".join(part if len(part) <= 5 else "".join(w[0] for w in part.split("_"))
                    for part in label.split("|"))


def plot_configurations(frame: pd.DataFrame, out_dir: str | os.PathLike) -> pd.DataFrame:
    """Success rate and mean steps per configuration, with 95% error bars, one plot per
    scenario (``configurations.png``, or ``configurations_<scenario>.png`` for several), each
    bar labelled briefly (``chES 1000``); beyond :data:`MAX_BARS` configurations, the best
    ones, the title saying how many of how many. Returns the statistics of every
    configuration, full configurations included, that :func:`write_report` writes beside the
    plots as ``configurations.csv``."""
    stats = configuration_stats(frame)
    scenarios = list(dict.fromkeys(stats["scenario"]))
    for scenario in scenarios:
        part = stats[stats["scenario"] == scenario]
        name = "configurations" if len(scenarios) == 1 else \
            f"configurations_{_file_name(scenario)}"
        fig = configurations_figure(part, scenario)
        fig.savefig(Path(out_dir) / f"{name}.png", dpi=120)
        plt.close(fig)
    return stats


def configurations_figure(stats: pd.DataFrame, scenario: str) -> plt.Figure:
    """The figure of :func:`plot_configurations` for one scenario's configurations."""
    shown = stats
    title = f"{scenario}: {len(stats)} configuration(s)"
    if len(stats) > MAX_BARS:
        shown = stats.sort_values(["success", "steps"], ascending=[False, True]) \
            .head(MAX_BARS)
        title = (f"{scenario}: the best {MAX_BARS} of {len(stats)} configurations by success, "
                 "then steps (every one in configurations.csv)")
    labels = [textwrap.fill(label.removeprefix(f"{scenario} | "), LABEL_WIDTH)
              for label in shown["label"]]
    lines = sum(label.count("\n") + 1 for label in labels)
    fig, axes = plt.subplots(1, 2, figsize=(10, 0.2 * lines + 0.15 * len(shown) + 1.8),
                             sharey=True)
    y = np.arange(len(shown))
    rate = shown["success"]
    axes[0].barh(y, rate, xerr=[rate - shown["success_lo"], shown["success_hi"] - rate],
                 color="tab:green", capsize=3)
    axes[0].set_xlim(0, 1)
    axes[0].set_xlabel("success rate (95% Wilson)")
    mean = shown["steps"]
    axes[1].barh(y, mean, xerr=[mean - shown["steps_lo"], shown["steps_hi"] - mean],
                 color="tab:blue", capsize=3)
    axes[1].set_xlim(left=0)
    axes[1].set_xlabel("mean steps (95% t, within [0, the step limit])")
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    for ax in axes:
        ax.tick_params(axis="x", labelsize=8)
    fig.suptitle(textwrap.fill(title, 100), fontsize=9)
    fig.tight_layout(w_pad=2.5)
    return fig


def _wrap_model(label: str, width: int) -> str:
    """A model label on lines of at most ``width`` characters, broken after a ``|``."""
    lines = [""]
    for part in label.replace("|", "|\0").split("\0"):
        if lines[-1] and len(lines[-1]) + len(part) > width:
            lines.append("")
        lines[-1] += part
    return "\n".join(lines)


def plot_robustness(rows: pd.DataFrame, scenario: str, policy: str,
                    path: str | os.PathLike) -> None:
    """The robustness matrix of one policy on one scenario as a heatmap of success rates."""
    fig = robustness_figure(rows, scenario, policy)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def robustness_figure(rows: pd.DataFrame, scenario: str, policy: str) -> plt.Figure:
    """The heatmap of :func:`plot_robustness`: mixtures by their components' initials, with
    a key beneath when any label was shortened."""
    matrix = robustness_matrix(rows, scenario, policy)
    columns = [short_model(c) for c in matrix.columns]
    index = [short_model(i) for i in matrix.index]
    key = sorted({f"{short_model(m)} = {m}" for m in (*matrix.columns, *matrix.index)
                  if short_model(m) != m})
    width = 0.85 * matrix.shape[1] + 4.0  # square cells, and room for labels and the bar
    height = 0.85 * matrix.shape[0] + 2.6 + 0.2 * len(key)
    fig, ax = plt.subplots(figsize=(width, height))
    image = ax.imshow(matrix.to_numpy(dtype=float), vmin=0, vmax=1, cmap="viridis")
    ax.set_xticks(range(matrix.shape[1]), [_wrap_model(c, 14) for c in columns],
                  rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(matrix.shape[0]), [_wrap_model(i, 18) for i in index], fontsize=8)
    for (i, j), v in np.ndenumerate(matrix.to_numpy(dtype=float)):
        if np.isfinite(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8,
                    color="w" if v < 0.6 else "k")
    ax.set_xlabel("drone's assumed model", fontsize=8)
    ax.set_ylabel("true responder model", fontsize=8)
    ax.set_title(textwrap.fill(f"success on {scenario}: {policy}", int(width * 9)),
                 fontsize=9)
    fig.colorbar(image, ax=ax)
    if key:
        fig.text(0.01, 0.01, textwrap.fill("; ".join(key), int(width * 12)), fontsize=7,
                 va="bottom")
    fig.tight_layout(rect=(0, 0.03 + 0.04 * len(key), 1, 1))
    return fig


def write_report(frame: pd.DataFrame, out_dir: str | os.PathLike,
                 optimum: bool = False, optimum_budget_s: float = GRADING_BUDGET_S
                 ) -> dict[str, Any]:
    """Write every table with content (Markdown and CSV), the legend of the labels
    (``configurations.csv``) and the plots (PNG) to ``out_dir``; returns every table, empty
    ones included (:func:`as_markdown` says why they are empty). With ``optimum``, each
    configuration graded against the certified bounds on the optimum too (each world given
    ``optimum_budget_s`` seconds)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables: dict[str, pd.DataFrame] = {"table1": table1(frame), "table2": table2(frame),
                                       "robustness": robustness(frame),
                                       "information_use": information_use(frame)}
    tables["assumption_loss"] = assumption_loss(frame)
    tables["worst_case_loss"] = worst_case_loss(tables["assumption_loss"])
    if optimum:
        tables["optimum_gap"] = optimum_gap(frame, optimum_budget_s)
    if with_hazards(frame):
        tables["safety"] = safety(frame)
    if with_fleets(frame):
        tables["fleet"] = fleet_scaling(frame)
    for name, table in tables.items():
        if not table.empty:
            table.to_csv(out / f"{name}.csv", index=False)
            (out / f"{name}.md").write_text(markdown_table(table) + "\n")
    if not frame.empty:
        stats = plot_configurations(frame, out)
        stats.to_csv(out / "configurations.csv", index=False)
        tables["configurations"] = stats[["label", "id", "policy", "privileged", "responder",
                                          "assumed", "episodes"]]
        rows = tables["robustness"]
        for (scenario, policy), part in rows.groupby(["scenario", "policy"]):
            if part["true"].nunique() > 1 or part["assumed"].nunique() > 1:  # a matrix
                plot_robustness(rows, scenario, policy,
                                out / f"robustness_{_file_name(scenario, policy)}.png")
        plot_safety_fronts(frame, out)
        plot_fleet_scaling(frame, out)
    return tables


def _file_name(*parts: str) -> str:
    """A file name from labels: letters, digits and ``-``, each part kept whole."""
    return "_".join("".join(c if c.isalnum() or c in "-." else "-" for c in part).strip("-")
                    for part in parts)


#: the report's sections, and why one is left out when it has nothing to show
SECTIONS = {
    "table1": ("Table 1 layout: success, steps, RObs (per true and assumed model)",
               "no finished episodes"),
    "table2": ("Table 2 layout: POMCP configurations (the paper's totals, and the means)",
               "no POMCP configuration in the store"),
    "robustness": ("Robustness: true model x assumed model; success rate and mean steps "
                   "(95% Wilson and t intervals)",
                   "no finished episodes"),
    "information_use": ("Information use: (sweep - policy) / (sweep - oracle) steps, and "
                        "watching use: the same over (sweep - informed), paired episodes, 95% "
                        "bootstrap intervals, each at most 1 and at least (sweep - step "
                        "limit) / (sweep - oracle); NaN with a note where the episodes cannot "
                        "tell the sweep from the oracle",
                        "it needs the sweep, the oracle and a policy beside them on the same "
                        "episodes"),
    "assumption_loss": ("What a wrong assumption costs: the matched drone's success minus this "
                        "one's, this one's steps minus the matched one's (paired, 95% "
                        "bootstrap intervals)",
                        "no drone assumed a model other than the true one beside a matched "
                        "drone (the sweep and the oracle assume nothing)"),
    "worst_case_loss": ("Each assumed model's worst case over the true models",
                        "no wrong assumption was measured"),
    "optimum_gap": ("Mean steps above the certified lower bound on the optimum (the optimum "
                    "itself where it is solved; 95% t intervals); gap_to_upper: above the "
                    "upper bound. Privileged baselines such as the oracle are left out",
                    "no world in the store could be bounded within the solver's budgets"),
    "safety": ("Safety: harm per episode and the share of episodes with harm beside success "
               f"and steps (95% t and Wilson intervals), the mission's cost (steps + "
               f"{DEFAULT_HARM_COST:g} per "
               f"harm), and harm and steps over the survivor-only drone's (recommended) on "
               "the same episodes (paired bootstrap intervals)",
               "no episodes with hazards"),
    "fleet": ("Fleets: success and steps per fleet policy and number of drones (95% Wilson "
              "and t intervals), the mean steps over the lone recommended drone's and the "
              "coordinated drones' gain in steps over as many independent recommended drones "
              "(paired bootstrap intervals)",
              "no fleet in the store"),
    "configurations": ("Configurations: each label, its id (replay ID:TRIAL) and its full "
                       "configuration; privileged ones are told what a real drone is not",
                       "no finished episodes"),
}


def as_markdown(tables: Mapping[str, pd.DataFrame]) -> str:
    """The tables with content as Markdown sections; then which sections were left out and
    why, and what the episodes per configuration can tell apart."""
    parts, left_out = [], []
    for name, table in tables.items():
        title, why = SECTIONS.get(name, (name, "empty"))
        if table.empty:
            left_out.append(f"- {title.split(':')[0]}: {why}")
            continue
        parts.append(f"## {title}\n\n{markdown_table(table)}\n")
    if left_out:
        parts.append("## Left out\n\n" + "\n".join(left_out) + "\n")
    resolution = _resolution(tables.get("robustness"))
    if resolution:
        parts.append("## What these episodes can tell apart\n\n" + resolution + "\n")
    return "\n".join(parts)


def _resolution(rows: pd.DataFrame | None) -> str:
    """Per scenario, the fewest episodes of a configuration and the half-width of a success
    rate's interval at 0.5 with so many: configurations closer than that are not ranked."""
    if rows is None or rows.empty:
        return ""
    lines = []
    for scenario, part in rows.groupby("scenario"):
        n = int(part["episodes"].min())
        lo, hi = wilson(n // 2, n) if n else (0.0, 1.0)
        lines.append(f"- {scenario}: at least {n} episode(s) per configuration; success rates "
                     f"closer than ±{(hi - lo) / 2:.2f} cannot be told apart at 95%")
    return "\n".join(lines)


def markdown_table(table: pd.DataFrame) -> str:
    """A table as Markdown: rates and means with three decimals, counts as integers, gaps
    as ``-``, a ``|`` inside a cell or a header escaped (it would end the cell)."""
    def cell(value: Any) -> str:
        if value is None or (isinstance(value, float) and np.isnan(value)):
            return "-"
        if isinstance(value, bool | np.bool_):
            return str(bool(value))
        if isinstance(value, int | np.integer):
            return str(int(value))
        if isinstance(value, float | np.floating):
            return f"{value:.3f}"
        return str(value).replace("|", "\\|")

    shown = table.map(cell) if not table.empty else table
    shown = shown.rename(columns=lambda name: str(name).replace("|", "\\|"))
    return shown.to_markdown(index=False, disable_numparse=True)
