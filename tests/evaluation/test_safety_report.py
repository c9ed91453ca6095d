"""The safety task end to end: an experiment with hazards runs, stores each episode's harm,
and its report gives the safety table (against plain arithmetic on the stored rows) and the
plot of steps against harm."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from evaluation.cli import main
from evaluation.results.safety_report import safety
from evaluation.results.store import ResultsStore
from evaluation.running.runner import run_experiment
from evaluation.specification.experiment import Experiment, ExperimentError

SPEC = {"name": "safe", "seed": 3, "trials": 6, "scenarios": ["small"], "hazards":
        "uniform:0.3", "responders": [{"model": "goal_seeker", "p_still": 0.2}],
        "policies": ["recommended", {"name": "scout", "harm_cost": 30}, "sweep"]}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("safety") / "r.sqlite"
    with ResultsStore(path) as results:
        counts = run_experiment(Experiment.from_dict(SPEC), results, backend="serial")
        assert counts["error"] == 0
    return path


def test_the_safety_table_is_the_stored_harm(store):
    with ResultsStore(store) as results:
        frame = results.frame("safe")
    assert set(frame["hazards"]) == {"uniform 0.3"} and frame["harms"].notna().all()
    table = safety(frame).set_index("policy")
    for policy, row in table.iterrows():
        stored = frame[frame["policy"] == frame.loc[frame["policy"].str.startswith(
            policy.split()[0]), "policy"].iloc[0]]
        assert row["episodes"] == 6 == len(stored)
        assert row["harm"] == pytest.approx(stored["harms"].mean())
        assert row["harmed"] == pytest.approx((stored["harms"] > 0).mean())
        assert row["harm_lo"] <= row["harm"] <= row["harm_hi"]
        assert row["harmed_lo"] <= row["harmed"] <= row["harmed_hi"]
        assert row["mission"] == pytest.approx(row["steps"] + 50 * row["harm"])
    ref = frame[frame["policy"] == "recommended"].set_index("seed")
    sweep = frame[frame["policy"] == "sweep"].set_index("seed")
    assert ref["harms"].sum() > 0  # the layer is dense enough that the ratio is defined
    want = sweep.loc[ref.index, "harms"].mean() / ref["harms"].mean()
    assert table.loc["sweep", "harm_ratio"] == pytest.approx(want)
    assert table.loc["recommended", "harm_ratio"] == pytest.approx(1.0)
    steps = sweep.loc[ref.index, "steps"].mean() / ref["steps"].mean()
    assert table.loc["sweep", "steps_ratio"] == pytest.approx(steps)


def test_the_report_writes_the_safety_table_and_plot(store, tmp_path):
    result = CliRunner().invoke(main, ["report", str(store), "--out", str(tmp_path / "rep")])
    assert result.exit_code == 0, result.output
    assert "Safety: harm per episode" in result.output
    assert (tmp_path / "rep" / "safety.csv").exists()
    assert (tmp_path / "rep" / "safety_small.png").exists()


def test_a_bad_hazard_layer_is_named_in_the_experiment():
    with pytest.raises(ExperimentError, match="hazards = 'clusters:2'"):
        Experiment.from_dict({**SPEC, "hazards": "clusters:2"})


def test_without_hazards_a_configuration_s_hash_is_the_one_of_before():
    plain = {k: v for k, v in SPEC.items() if k != "hazards"}
    config = Experiment.from_dict(plain).configs[0]
    assert "hazards" not in config
    assert "hazards" in Experiment.from_dict(SPEC).configs[0]
