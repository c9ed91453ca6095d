from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from evaluation.cli import main
from evaluation.experiment import Experiment
from evaluation.reports import robustness, robustness_matrix, table1, table2, wilson, write_report
from evaluation.runner import run_experiment
from evaluation.store import ResultsStore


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
    _, frame = fixture_store
    table = table1(frame)
    assert list(table.index.get_level_values(1)) == ["Success", "Steps", "RObs", "Episodes"]
    assert list(table.columns) == ["40 sims chES", "40 sims dfES", "oracle", "sweep"]
    oracle = frame[frame["policy"] == "oracle"]
    assert table.loc[("small", "Steps"), "oracle"] == pytest.approx(oracle["steps"].mean())
    assert table.loc[("small", "Success"), "oracle"] == 1.0
    sweep = frame[frame["policy"] == "sweep"]
    assert table.loc[("small", "RObs"), "sweep"] == sweep["robs"].sum()
    # goal_seeker assumed for a goal_seeker is "assumed: true" again: 3 configurations, not 4
    assert table.loc[("small", "Episodes"), "sweep"] == len(sweep) == 6 * 3


def test_table2_layout_and_values(fixture_store):
    _, frame = fixture_store
    table = table2(frame)
    assert list(table.columns[:9]) == ["Scenario", "Approx", "Belief", "Rollout Pol",
                                       "Rollout Act", "Expl Strategy", "H", "steps", "time"]
    assert set(table["Expl Strategy"]) == {"chES", "dfES"}
    approx = table[table["Approx"]]
    assert list(approx["Belief"]) == ["aF"] and list(approx["H"]) == ["-"]
    assert list(table[table["Expl Strategy"] == "chES"]["H"]) == ["gH"]
    df = frame[frame["policy"].str.contains("dfES")]
    row = table[table["Expl Strategy"] == "dfES"].iloc[0]
    assert row["steps"] == df["steps"].sum() and row["reward"] == df["total_reward"].sum()
    assert list(table["reward"]) == sorted(table["reward"], reverse=True)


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


def test_report_cli(fixture_store, tmp_path):
    path, _ = fixture_store
    result = CliRunner().invoke(main, ["report", str(path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "Table 1 layout" in result.stdout and "oracle" in result.stdout
    as_json = CliRunner().invoke(main, ["report", str(path), "--out", str(tmp_path / "j"),
                                        "--json"])
    tables = json.loads(as_json.stdout)
    assert set(tables) == {"table1", "table2", "robustness"}
    empty = CliRunner().invoke(main, ["report", str(path), "--experiment", "nothing"])
    assert empty.exit_code == 1 and "no finished episodes" in empty.output


def test_reproduce_table1_quick(tmp_path):
    out = tmp_path / "t1.sqlite"
    result = CliRunner().invoke(main, ["reproduce", "table1", "--quick", "--out", str(out),
                                       "--workers", "2"])
    assert result.exit_code == 0, result.output
    assert "1000 sims chES" in result.stdout and "100 sims dfES" in result.stdout
    with ResultsStore(out) as store:
        frame = store.frame("table1-quick")
    assert len(frame) == 20 * 9 * 2  # quick trials x policies x connectivities
    config = json.loads(frame["config"].iloc[0])
    assert config["scenario"]["preset"] == "small"
    assert (tmp_path / "t1-report" / "table1.md").exists()


def test_replay_renders_the_stored_episode(fixture_store, tmp_path):
    path, frame = fixture_store
    from PIL import Image

    from evaluation.replay import replay
    for policy in ("sweep", "pomcp(belief=aF,exploration=dfES,simulations=40)"):
        row = frame[frame["policy"] == policy].iloc[0]
        out = tmp_path / f"{row['config_hash']}.gif"
        info = replay(path, f"{row['config_hash']}:{row['trial']}", out)
        assert info["frames"] == row["steps"] + 1
        with Image.open(out) as gif:
            assert gif.n_frames == row["steps"] + 1
    result = CliRunner().invoke(main, ["replay", str(path), "--episode", "nope:0"])
    assert result.exit_code == 1 and "no finished episode 'nope:0'" in result.output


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
    from evaluation.replay import replay
    with pytest.raises(RuntimeError, match="differs from the stored episode"):
        replay(copy, f"fixture:{row['config_hash']}:{row['trial']}", tmp_path / "x.gif")
