"""The fleet report: its figures against the episodes they come from, and its plot."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.results.fleet_report import fleet_scaling
from evaluation.results.reports import write_report
from evaluation.results.store import ResultsStore
from evaluation.running.runner import run_experiment
from evaluation.specification.experiment import Experiment


@pytest.fixture(scope="module")
def fleet_frame(tmp_path_factory):
    exp = Experiment.from_dict({"name": "f", "seed": 1, "trials": 6, "scenarios": ["small"],
                                "responders": ["goal_seeker"], "drones": [1, 2],
                                "policies": ["recommended", "coordinated",
                                             "partitioned_sweep"]})
    with ResultsStore(tmp_path_factory.mktemp("fleet") / "f.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        return store.frame("f")


def _steps(frame, policy, drones):
    rows = frame[(frame["policy"] == policy) & (frame["drones"] == drones)]
    return rows.sort_values("seed")["steps"].to_numpy(float)


def test_the_fleet_table_is_the_episodes_figures(fleet_frame):
    table = fleet_scaling(fleet_frame).set_index(["fleet", "drones"])
    assert len(table) == 3 * 2
    one = _steps(fleet_frame, "recommended", 1)
    assert table.loc[("recommended", 1), "vs_one_drone"] == 1.0
    coordinated = "coordinated(drone={'name': 'watch'})"
    for drones in (1, 2):
        mine = _steps(fleet_frame, coordinated, drones)
        row = table.loc[("coordinated watch", drones)]
        assert row["episodes"] == 6 and row["steps"] == pytest.approx(mine.mean())
        assert row["vs_one_drone"] == pytest.approx(mine.mean() / one.mean())
        assert row["vs_one_drone_lo"] <= row["vs_one_drone"] <= row["vs_one_drone_hi"]
        independent = _steps(fleet_frame, "recommended", drones)
        assert row["gain_over_independent"] == pytest.approx((independent - mine).mean())
    assert np.isnan(table.loc[("partitioned_sweep", 2), "gain_over_independent"])


def test_the_report_has_the_fleet_table_and_plot(fleet_frame, tmp_path):
    tables = write_report(fleet_frame, tmp_path)
    assert not tables["fleet"].empty
    assert (tmp_path / "fleet.md").exists() and (tmp_path / "fleet_small.png").exists()
    labels = set(tables["configurations"]["label"])
    assert {"coordinated watch ×2", "recommended ×2", "recommended"} <= labels
