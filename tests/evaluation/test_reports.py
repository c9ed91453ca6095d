from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from evaluation.cli import main
from evaluation.results.policy_labels import policy_labels
from evaluation.results.reports import (
    as_markdown,
    assumption_loss,
    information_use,
    markdown_table,
    robustness,
    robustness_matrix,
    table1,
    table2,
    worst_case_loss,
    write_report,
)
from evaluation.results.statistics import wilson
from evaluation.results.store import ResultsStore
from evaluation.running.runner import run_experiment
from evaluation.specification.experiment import Experiment


@pytest.fixture(scope="module")
def fixture_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("reports") / "fixture.sqlite"
    exp = Experiment.from_dict({
        "name": "fixture", "seed": 1, "trials": 6, "scenarios": ["small"],
        "responders": ["goal_seeker", "random_walk"], "assumed": [True, "goal_seeker"],
        "policies": ["oracle", "sweep",
                     {"name": "pomcp", "simulations": 40, "exploration": "chES"},
                     {"name": "pomcp", "simulations": 40, "exploration": "dfES",
                      "belief": "aF"}]})
    with ResultsStore(path) as store:
        run_experiment(exp, store, backend="serial")
        frame = store.frame()
    return path, frame


def test_wilson_interval():
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson(0, 5)[0] == pytest.approx(0.0, abs=1e-12)


def test_table1_layout_and_values(fixture_store):
    """One block per true and assumed model, nothing pooled: the store holds goal seekers
    assumed as such, and random walkers assumed as random walkers or as goal seekers."""
    _, frame = fixture_store
    table = table1(frame)
    assert list(table.columns) == ["scenario", "responder", "assumed", "metric", "chES 40 cF",
                                   "dfES 40 aF", "oracle", "sweep"]
    blocks = table[["responder", "assumed"]].drop_duplicates().values.tolist()
    assert blocks == [["goal_seeker", "goal_seeker"], ["random_walk", "goal_seeker"],
                      ["random_walk", "random_walk"]]
    assert list(table["metric"][:4]) == ["Success", "Steps (mean)", "RObs (total)", "Episodes"]
    block = table[(table["responder"] == "random_walk") & (table["assumed"] == "goal_seeker")]
    rows = block.set_index("metric")
    chosen = frame[(frame["responder"] == "random_walk") & (frame["assumed"] == "goal_seeker")]
    ches = chosen[chosen["policy"].str.contains("chES")]
    assert rows.loc["Steps (mean)", "chES 40 cF"] == pytest.approx(ches["steps"].mean())
    assert rows.loc["Episodes", "chES 40 cF"] == len(ches) == 6
    # the sweep assumes nothing: its 6 episodes on random walkers show in both blocks, once
    sweep = frame[(frame["policy"] == "sweep") & (frame["responder"] == "random_walk")]
    assert rows.loc["Episodes", "sweep"] == sweep["seed"].nunique() == 6
    assert rows.loc["RObs (total)", "sweep"] == \
        sweep.drop_duplicates("seed")["robs"].sum()
    oracle = table[table["metric"] == "Success"]["oracle"]
    assert set(oracle) == {1.0}
    counts = rows.loc[["RObs (total)", "Episodes"], list(table.columns[4:])].to_numpy().ravel()
    assert all(isinstance(v, int) for v in counts)
    text = markdown_table(table)
    assert "('small'" not in text and "| Episodes " in text
    assert "| 6 " in text and "6.000" not in text  # counts print as integers


def test_table2_layout_and_values(fixture_store):
    _, frame = fixture_store
    table = table2(frame)
    assert list(table.columns[:15]) == [
        "Scenario", "Approx", "Belief", "Rollout Pol", "Rollout Act", "Expl Strategy", "H",
        "Budget", "Sims (mean)", "steps (total)", "time (s, total)", "reward (total)",
        "reward/time (1/s)", "steps (mean)", "ms per step"]
    assert set(table["Expl Strategy"]) == {"chES", "dfES"}
    approx = table[table["Approx"]]
    assert set(approx["Belief"]) == {"aF"} and set(approx["H"]) == {"-"}
    assert set(table[table["Expl Strategy"] == "chES"]["H"]) == {"gH"}
    assert set(table["Budget"]) == {"40 sims"} and set(table["Sims (mean)"]) == {40.0}
    labels = dict(zip(policy_labels(frame), frame["policy"], strict=True))
    for _, row in table.iterrows():  # one row per configuration and pair of models
        part = frame[(frame["policy"] == labels[row["policy"]]) & (frame["responder"] ==
                     row["responder"]) & (frame["assumed"] == row["assumed"])]
        assert row["episodes"] == len(part) == 6
        assert row["steps (total)"] == part["steps"].sum()
        assert row["steps (mean)"] == pytest.approx(part["steps"].mean())
        assert row["reward (total)"] == part["total_reward"].sum()
        planning_ms = (part["plan_ms_per_step"] * part["steps"]).sum()
        assert row["ms per step"] == pytest.approx(planning_ms / part["steps"].sum())
    assert list(table["reward (total)"]) == sorted(table["reward (total)"], reverse=True)


def test_budgets_are_never_pooled_and_labels_are_brief():
    base = {"success": True, "steps": 5, "robs": 0, "total_reward": 1.0,
            "plan_ms_per_step": 1.0, "scenario": "small", "responder": "goal_seeker",
            "assumed": "goal_seeker"}
    rows = []
    for sims in (100, 1000):
        for trial in range(3):
            policy = {"name": "pomcp", "simulations": sims, "exploration": "chES"}
            rows.append({**base, "trial": trial, "seed": trial, "steps": 5 + sims // 100,
                         "policy": f"pomcp(exploration=chES,simulations={sims})",
                         "config": json.dumps({"policy": policy})})
    rows.append({**base, "trial": 0, "seed": 0, "policy": "pomcp(exploration=dfES,rollout=dpRS)",
                 "config": json.dumps({"policy": {"name": "pomcp", "exploration": "dfES",
                                                  "rollout": "dpRS"}})})
    budgeted = {"name": "pomcp", "exploration": "dfES", "time_budget_ms": 8.0}
    rows.append({**base, "trial": 0, "seed": 0, "policy": "pomcp(time_budget_ms=8)",
                 "replay": json.dumps({"simulations": [300, 500]}),
                 "config": json.dumps({"policy": budgeted})})
    frame = pd.DataFrame(rows)
    table = table2(frame)
    assert sorted(table["Budget"]) == ["100 sims", "1000 sims", "1000 sims", "8 ms"]
    assert set(table["episodes"]) == {1, 3}
    assert sorted(table["steps (total)"]) == [5, 5, 18, 45]
    assert table.set_index("Budget").loc["8 ms", "Sims (mean)"] == 400.0
    labels = set(policy_labels(frame))
    assert labels == {"chES 100 rRS", "chES 1000 rRS", "dfES 1000 dpRS", "dfES 8ms rRS"}
    assert list(table1(frame).columns[4:]) == ["chES 1000 rRS", "dfES 1000 dpRS",
                                               "dfES 8ms rRS", "chES 100 rRS"]


def test_robustness_matrix(fixture_store):
    _, frame = fixture_store
    rows = robustness(frame)
    matrix = robustness_matrix(rows, "small", "sweep")
    assert set(matrix.index) == {"goal_seeker", "random_walk"}
    assert set(matrix.columns) == {"goal_seeker", "random_walk"}
    part = frame[(frame["policy"] == "sweep") & (frame["responder"] == "random_walk")
                 & (frame["assumed"] == "goal_seeker")]
    assert matrix.loc["random_walk", "goal_seeker"] == pytest.approx(part["success"].mean())
    sweep = rows[rows["policy"] == "sweep"]
    assert np.all(sweep["success_lo"] <= sweep["success"])
    assert np.all(sweep["success"] <= sweep["success_hi"])


def test_write_report_files(fixture_store, tmp_path):
    _, frame = fixture_store
    write_report(frame, tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"table1.md", "table1.csv", "table2.md", "robustness.csv",
            "configurations.png"} <= names
    assert any(n.startswith("robustness_small_sweep") for n in names)
    assert (tmp_path / "configurations.png").read_bytes()[:4] == b"\x89PNG"
    stats = pd.read_csv(tmp_path / "configurations.csv")
    assert len(stats) == 4 * 3  # policies x (true, assumed) pairs
    assert stats["label"].is_unique and stats["label"].str.len().max() <= 40
    assert set(stats["label"].str.split(" | ", regex=False).str[0]) == {
        "oracle", "sweep", "chES 40 cF", "dfES 40 aF"}
    assert "pomcp(belief=aF,exploration=dfES,simulations=40)" in set(stats["policy"])
    assert "random_walk→goal_seeker" in " ".join(stats["label"])


def test_report_cli(fixture_store, tmp_path):
    path, _ = fixture_store
    result = CliRunner().invoke(main, ["report", str(path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "Table 1 layout" in result.stdout and "oracle" in result.stdout
    as_json = CliRunner().invoke(main, ["report", str(path), "--out", str(tmp_path / "j"),
                                        "--json"])
    tables = json.loads(as_json.stdout)
    assert set(tables) == {"table1", "table2", "robustness", "information_use",
                           "assumption_loss", "worst_case_loss", "configurations"}
    empty = CliRunner().invoke(main, ["report", str(path), "--experiment", "nothing"])
    assert empty.exit_code == 1 and "no finished episodes" in empty.output


def test_reproduce_table1_quick(tmp_path):
    out = tmp_path / "t1.sqlite"
    result = CliRunner().invoke(main, ["reproduce", "table1", "--quick", "--out", str(out),
                                       "--workers", "2"])
    assert result.exit_code == 0, result.output
    assert "| chES 1000 " in result.stdout and "| dfES 100 " in result.stdout
    with ResultsStore(out) as store:
        frame = store.frame("table1-quick")
    assert len(frame) == 20 * 10 * 2  # quick trials x policies x connectivities
    assert "## Information use" in result.stdout and "| chES 1000 " in result.stdout
    config = json.loads(frame["config"].iloc[0])
    assert config["scenario"]["preset"] == "small"
    assert (tmp_path / "t1-report" / "table1.md").exists()


def test_replay_renders_the_stored_episode(fixture_store, tmp_path):
    path, frame = fixture_store
    from PIL import Image

    from evaluation.running.replay import replay
    for policy in ("sweep", "pomcp(belief=aF,exploration=dfES,simulations=40)"):
        row = frame[frame["policy"] == policy].iloc[0]
        out = tmp_path / f"{row['config_hash']}.gif"
        info = replay(path, f"{row['config_hash']}:{row['trial']}", out)
        assert info["frames"] == row["steps"] + 1
        with Image.open(out) as gif:
            assert gif.n_frames == row["steps"] + 1
    result = CliRunner().invoke(main, ["replay", str(path), "--episode", "nope:0"])
    assert result.exit_code == 1 and "no stored episode 'nope:0'" in result.output


def test_replay_frames_carry_title_step_legend_and_belief_bars(fixture_store):
    from airsar_marl import render
    from evaluation.running.replay import episode_title, find_task, replay_frames

    path, frame = fixture_store

    def bar_pixels(image):  # the target-marginal bars, right of the map, in the heat colour
        right = image[:, int(image.shape[1] * 0.6):]
        return int(np.all(np.abs(right.astype(int) - render.HEAT) <= 2, axis=2).sum())

    with ResultsStore(path) as store:
        for policy, label, has_belief in (
                ("sweep", "sweep", False),
                ("pomcp(exploration=chES,simulations=40)", "chES 40", True)):
            row = frame[(frame["policy"] == policy) & (frame["responder"] == "goal_seeker")]
            task, _ = find_task(store, f"{row['config_hash'].iloc[0]}:0")
            title = episode_title(task)  # the configuration's label and its id
            assert title.startswith(f"small | {label} (id {row['id'].iloc[0]})")
            assert "responders goal_seeker, drone assumes goal_seeker" in title
            assert f"seed {task.seed}" in title
            frames = replay_frames(task)
            assert len({f.shape for f in frames}) == 1 and frames[0].shape[1] > 600
            assert (bar_pixels(frames[0]) > 0) == has_belief
            assert not np.array_equal(frames[0], frames[1])  # the step count moves on


def test_replay_notices_a_changed_episode(fixture_store, tmp_path):
    import shutil
    import sqlite3

    path, frame = fixture_store
    copy = tmp_path / "copy.sqlite"
    shutil.copy(path, copy)
    row = frame[frame["policy"] == "oracle"].iloc[0]
    with sqlite3.connect(copy) as db:
        db.execute("UPDATE episodes SET trajectory = '[[0, 0, 0, 0]]' WHERE config_hash = ? "
                   "AND trial = ?", (row["config_hash"], int(row["trial"])))
    from evaluation.running.replay import replay
    with pytest.raises(RuntimeError, match="differs from the stored episode"):
        replay(copy, f"fixture:{row['config_hash']}:{row['trial']}", tmp_path / "x.gif")


def test_information_use_is_the_share_of_the_sweep_to_oracle_gap_on_paired_episodes():
    rows = []
    for seed in range(6):  # sweep 10 steps, oracle 4, the planner 7 or 5: closes 1/2 or 5/6
        for policy, steps in (("sweep", 10), ("oracle", 4), ("pomcp", 7 if seed % 2 else 5)):
            rows.append({"scenario": "s", "responder": "goal_seeker", "assumed": "goal_seeker",
                         "policy": policy, "seed": seed, "steps": steps})
    rows.append({"scenario": "s", "responder": "goal_seeker", "assumed": "goal_seeker",
                 "policy": "pomcp", "seed": 99, "steps": 1})  # no sweep on this episode
    for row in rows:
        row["config"] = json.dumps({"policy": {"name": row["policy"]}})
    table = information_use(pd.DataFrame(rows))
    (row,) = table.itertuples()
    assert row.policy == "dfES 1000" and row.episodes == 6  # POMCP's label
    assert row.information_use == pytest.approx((10 - 6) / (10 - 4))
    assert 0.5 - 1e-12 <= row.lo <= row.information_use <= row.hi <= 5 / 6 + 1e-12
    assert information_use(pd.DataFrame(rows)).equals(table)  # a seeded bootstrap


def test_information_use_on_a_store(fixture_store):
    _, frame = fixture_store
    table = information_use(frame)
    assert set(table["policy"]) == {"chES 40 cF", "dfES 40 aF"}  # the labels of Table 1
    row = table[(table["responder"] == "goal_seeker") & (table["policy"] == "chES 40 cF")]
    row = row.iloc[0]
    part = frame[frame["responder"] == "goal_seeker"]
    full = "pomcp(exploration=chES,simulations=40)"
    mean = {p: part[part["policy"] == p].drop_duplicates("seed")["steps"].mean()
            for p in ("sweep", "oracle", full)}
    assert row["information_use"] == pytest.approx(
        (mean["sweep"] - mean[full]) / (mean["sweep"] - mean["oracle"]))
    assert row["lo"] <= row["information_use"] <= row["hi"]


def test_assumption_loss_against_the_matched_drone_and_its_worst_case():
    """Two true models, three assumed (the two and a mixture), four paired episodes each: the
    losses are the mean paired differences, with paired bootstrap intervals inside [-1, 1];
    the matched pairs (no loss by definition) and policies that assume nothing are left out."""
    rows = []
    outcomes = {  # (true, assumed): (success per seed, steps per seed)
        ("a", "a"): ([1, 1, 1, 1], [10, 12, 14, 16]),
        ("a", "b"): ([1, 0, 1, 0], [12, 20, 14, 20]),
        ("a", "a|b"): ([1, 1, 1, 0], [11, 12, 15, 20]),
        ("b", "b"): ([1, 1, 0, 1], [8, 9, 20, 9]),
        ("b", "a"): ([0, 1, 0, 1], [20, 9, 20, 11]),
        ("b", "a|b"): ([1, 1, 0, 1], [8, 10, 20, 9]),
    }
    for policy in ("greedy", "sweep"):
        for (true, assumed), (wins, steps) in outcomes.items():
            for seed, (w, n) in enumerate(zip(wins, steps, strict=True)):
                rows.append({"scenario": "s", "policy": policy, "responder": true,
                             "assumed": assumed, "seed": seed, "success": w, "steps": n,
                             "config": json.dumps({"policy": {"name": policy}})})
    losses = assumption_loss(pd.DataFrame(rows))
    assert set(losses["policy"]) == {"greedy"}  # the sweep assumes nothing
    losses = losses.set_index(["true", "assumed"])
    assert ("a", "a") not in losses.index and ("b", "b") not in losses.index
    row = losses.loc[("a", "b")]
    assert row["success_loss"] == pytest.approx(0.5)
    assert 0.0 <= row["success_loss_lo"] <= 0.5 <= row["success_loss_hi"] <= 1.0
    assert row["steps_loss"] == pytest.approx(np.mean([2, 8, 0, 4]))
    assert losses.loc[("b", "a|b"), "steps_loss"] == pytest.approx(0.25)
    assert (losses["success_loss_lo"] >= -1).all() and (losses["success_loss_hi"] <= 1).all()
    worst = worst_case_loss(losses.reset_index()).set_index("assumed")
    assert worst.loc["a|b", "worst_success_loss"] == pytest.approx(0.25)
    assert worst.loc["a|b", "worst_for"] == "a"
    assert worst.loc["a", "worst_success_loss"] == pytest.approx(0.25)  # under true b
    assert worst.loc["b", "worst_success_loss"] == pytest.approx(0.5)
    assert worst["true_models"].to_dict() == {"a": 1, "a|b": 2, "b": 1}


def test_sections_without_content_are_left_out_saying_why(tmp_path):
    """Only baselines and matched models: no Table 2, no assumption costs; the report names
    what it left out and what its episodes can tell apart."""
    exp = Experiment.from_dict({"name": "plain", "seed": 2, "trials": 3, "scenarios": ["small"],
                                "responders": ["goal_seeker"], "policies": ["sweep", "greedy"]})
    with ResultsStore(tmp_path / "p.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        frame = store.frame()
    tables = write_report(frame, tmp_path / "report")
    text = as_markdown(tables)
    assert "## Table 2" not in text and "## What a wrong assumption costs" not in text
    assert "- Table 2 layout: no POMCP configuration in the store" in text
    assert "- What a wrong assumption costs: no drone assumed a model other than" in text
    assert "small: at least 3 episode(s) per configuration" in text
    assert not (tmp_path / "report" / "table2.md").exists()
    assert "| greedy " in text and "## Configurations" in text  # the legend, with the ids
    assert frame["id"].iloc[0] in text


def _episodes(steps_of: dict[str, list[int]], scenario: str = "small") -> pd.DataFrame:
    """Stored rows of paired episodes: ``steps_of[policy]`` the steps of each seed (a
    failure at the step limit, 16 on small)."""
    rows = []
    for policy, steps in steps_of.items():
        for seed, n in enumerate(steps):
            rows.append({"scenario": scenario, "responder": "goal_seeker",
                         "assumed": "goal_seeker", "policy": policy, "seed": seed,
                         "steps": n, "success": n < 16, "id": policy, "robs": 0,
                         "config": json.dumps({"policy": {"name": policy},
                                               "scenario": {"preset": scenario}})})
    return pd.DataFrame(rows)


def test_intervals_on_tiny_samples_lie_within_what_is_possible():
    from evaluation.results.reports import configuration_stats, optimum_gap

    frame = _episodes({"sweep": [2, 16, 16], "oracle": [2, 3, 2], "greedy": [2, 16, 3]})
    rows = robustness(frame)
    assert (rows["steps_lo"] >= 0).all() and (rows["steps_hi"] <= 16).all()
    assert (rows["steps_lo"] <= rows["steps"]).all() and (rows["steps"] <= rows["steps_hi"]).all()
    stats = configuration_stats(frame)
    assert (stats["steps_lo"] >= 0).all() and (stats["steps_hi"] <= 16).all()
    assert ((stats["success_lo"] >= 0) & (stats["success_hi"] <= 1)).all()
    gaps = optimum_gap(frame.assign(config=[json.dumps(
        {"policy": {"name": p}, "scenario": {"preset": "small"}, "responders": ["goal_seeker"],
         "sensor_range": 0, "detection_prob": 1.0, "max_steps": None})
        for p in frame["policy"]]))
    assert (gaps["gap_lo"] >= -gaps["optimum_lower"] - 1e-9).all()
    assert (gaps["gap_hi"] <= 16 - gaps["optimum_lower"] + 1e-9).all()


def test_information_use_stays_at_most_one_and_says_when_the_episodes_are_too_few():
    # three episodes, two where the sweep ties the oracle: a bootstrap sample without the
    # third has no gap to share (in 30% of them), so no share is claimed
    close = information_use(_episodes({"sweep": [4, 16, 3], "oracle": [4, 2, 3],
                                       "greedy": [4, 2, 3]}))
    (row,) = close.itertuples()
    assert np.isnan(row.information_use) and np.isnan(row.lo) and "too few" in row.note
    wide = information_use(_episodes({"sweep": [16, 16, 16, 16, 9], "oracle": [2, 3, 2, 3, 2],
                                      "greedy": [2, 16, 3, 16, 16]}))
    (row,) = wide.itertuples()
    floor = (np.mean([16, 16, 16, 16, 9]) - 16) / (np.mean([16, 16, 16, 16, 9]) - 2.4)
    assert floor <= row.lo <= row.information_use <= row.hi <= 1 and row.note == ""


def test_a_label_with_a_bar_keeps_the_markdown_table_whole():
    table = pd.DataFrame({"label": ["small | chES 1000"], "a|b": [1.0]})
    lines = markdown_table(table).splitlines()
    assert all(line.count("|") - line.count("\\|") == 3 for line in lines)
    assert "small \\| chES 1000" in lines[2]
