"""Every figure a person reads (the report's plots and the replay's frames) at a few and at
100+ configurations: a bounded size, and no text over its neighbour or off the page."""

from __future__ import annotations

import json
from importlib import resources

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
import yaml

from evaluation.results.reports import (
    MAX_BARS,
    configuration_stats,
    configurations_figure,
    robustness,
    robustness_figure,
    write_report,
)
from evaluation.results.store import ResultsStore
from evaluation.running.replay import FrameDrawer, episode_title, find_task
from evaluation.running.runner import run_experiment
from evaluation.running.tasks import play_task
from evaluation.specification.experiment import Experiment
from evaluation.specification.scenarios import load_scenario
from figures import pixel_size, text_flaws

MAX_PIXELS = 2400


@pytest.fixture(scope="module")
def shipped_quick(tmp_path_factory):
    """The shipped Table 1 experiment (18 configurations on two scenarios, two trials each)
    and the robustness one on building (56 configurations, one trial each)."""
    path = tmp_path_factory.mktemp("figures") / "shipped.sqlite"
    with ResultsStore(path) as store:
        for name in ("table1", "robustness"):
            spec = yaml.safe_load((resources.files("evaluation") / "experiments" /
                                   f"{name}.yaml").read_text())
            spec = {**spec, "trials": 2} if name == "table1" else \
                {**spec, "trials": 1, "scenarios": ["building"]}
            run_experiment(Experiment.from_dict(spec), store, backend="local", workers=2)
        frame = store.frame()
    return path, frame


def _check(fig: plt.Figure) -> None:
    width, height = pixel_size(fig, 120)
    assert width <= MAX_PIXELS and height <= MAX_PIXELS, (width, height)
    overlapping, cut_off = text_flaws(fig)
    assert overlapping == []
    assert cut_off == []
    plt.close(fig)


@pytest.mark.slow
def test_the_reports_of_shipped_experiments_read_well(shipped_quick, tmp_path):
    _, frame = shipped_quick
    for experiment, part in frame.groupby("experiment"):
        stats = configuration_stats(part)
        for scenario in stats["scenario"].unique():
            _check(configurations_figure(stats[stats["scenario"] == scenario], scenario))
        rows = robustness(part)
        for (scenario, policy), cell in rows.groupby(["scenario", "policy"]):
            if cell["true"].nunique() > 1 or cell["assumed"].nunique() > 1:
                _check(robustness_figure(rows, scenario, policy))
        write_report(part, tmp_path / experiment)
        names = [p.name for p in (tmp_path / experiment).glob("*.png")]
        assert names and all(len(n) < 120 for n in names)


@pytest.mark.slow
def test_every_replay_frame_reads_well(shipped_quick):
    path, frame = shipped_quick
    with ResultsStore(path) as store:
        firsts = frame[frame["trial"] == 0].drop_duplicates(["experiment", "scenario",
                                                             "policy"])
        for row in firsts.itertuples():  # each policy on each scenario, once
            task, _ = find_task(store, f"{row.experiment}:{row.id}:0")
            drawer = FrameDrawer(load_scenario(task.config["scenario"]), episode_title(task))
            flaws = []  # (frame, overlapping texts, texts cut off) of every frame drawn

            def check(env, pol, d=drawer, found=flaws):
                d.draw(env, pol)
                found.append((len(found), *text_flaws(d.figure)))

            play_task(task, on_step=check)
            assert flaws
            assert [f for f in flaws if f[1] or f[2]] == [], row.policy
            assert "survivor" in drawer.step_text.get_text()  # the outcome, on the last frame
            drawer.close()


def test_a_hundred_configurations_are_summarised_not_crammed():
    rows = []
    mixture = "goal_seeker|lazy|noisy_rational"
    for k in range(120):
        policy = {"name": "pomcp", "simulations": 10 + k, "exploration": "chES"}
        for trial in range(3):
            rows.append({"scenario": "building", "policy": f"pomcp(simulations={10 + k})",
                         "responder": "goal_seeker", "assumed": mixture if k % 2 else
                         "goal_seeker", "id": f"{k:08d}", "trial": trial, "seed": trial,
                         "success": bool((k + trial) % 3), "steps": 20 + k % 7,
                         "robs": 0, "config": json.dumps({"policy": policy})})
    frame = pd.DataFrame(rows)
    stats = configuration_stats(frame)
    assert len(stats) == 120 and stats["label"].is_unique
    fig = configurations_figure(stats, "building")
    assert len(fig.axes[0].get_yticks()) == MAX_BARS
    assert f"the best {MAX_BARS} of 120" in fig._suptitle.get_text()
    _check(fig)
    matrix_rows = robustness(frame.assign(policy="pomcp(simulations=10)", config=json.dumps(
        {"policy": {"name": "pomcp", "simulations": 10, "exploration": "chES"}})))
    fig = robustness_figure(matrix_rows, "building", matrix_rows["policy"].iloc[0])
    assert any("gs|lazy|nr = goal_seeker|lazy|noisy_rational" in t.get_text()
               for t in fig.texts)  # the mixture's short label, with its key
    _check(fig)


def test_agents_on_one_cell_are_all_drawn():
    import airsar_marl
    from airsar_marl.render import DRONE, RESPONDER

    env = airsar_marl.parallel_env(scenario="small", n_responders=2, render_mode="rgb_array")
    env.reset(seed=0)
    env._positions[1:] = env._positions[0]  # both responders under the drone
    image = env.render()
    assert (image == DRONE).all(-1).any() and (image == RESPONDER).all(-1).any()
    assert np.sum((image == RESPONDER).all(-1)) >= np.sum((image == DRONE).all(-1))


def test_the_markers_of_a_benchmark_map_s_replay_are_legible(maps_dir):
    """ht_chantry (7,461 cells): cells a pixel or two wide in the frame, markers a fortieth
    of the map's side at least, so that the drone, each responder and each candidate are
    squares several pixels wide in the replay frame as saved."""
    from airsar_marl import make_scenario, parallel_env
    from airsar_marl.render import CANDIDATE, DRONE, RESPONDER

    sc = make_scenario(str(maps_dir / "dao2-buildings" / "ht_chantry.map"))
    env = parallel_env(scenario=sc, n_responders=2, render_mode="rgb_array")
    env.reset(seed=0)
    drawer = FrameDrawer(sc, "ht_chantry")
    frame = drawer.draw(env, None)
    drawer.close()

    def extent(colour):
        rows, cols = np.nonzero((frame == colour).all(-1))
        return (rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) if len(rows) \
            else (0, 0)

    assert min(extent(DRONE)) >= 8 and min(extent(RESPONDER)) >= 5
    rings = (frame == CANDIDATE).all(-1).sum()
    assert rings >= len(sc.targets) * 4 * 8  # four sides of 8 pixels or more each
