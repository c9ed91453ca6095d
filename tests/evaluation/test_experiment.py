from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from airsar_marl import ScenarioWarning, Sensor
from evaluation.results.store import ResultsStore
from evaluation.running import tasks
from evaluation.running.runner import run_experiment
from evaluation.specification.experiment import SHIPPED, Experiment, ExperimentError
from evaluation.specification.scenarios import MAPS_ENV
from shared_data import MAPS_DIR, MISSING

BASE = {
    "name": "t",
    "seed": 3,
    "trials": 3,
    "scenarios": ["small"],
    "responders": ["goal_seeker"],
    "policies": ["sweep"],
}


def problems(**changes) -> list[str]:
    data = {**BASE, **changes}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ExperimentError) as info:
        Experiment.from_dict(data, source="exp.yaml")
    assert str(info.value).startswith("exp.yaml: ")
    return list(info.value.problems)


@pytest.mark.parametrize(("changes", "fragment"), [
    ({"trials": 0}, "trials = 0: Input should be greater than or equal to 1"),
    ({"colour": "red"}, "colour: unknown key"),
    ({"policies": None}, "policies: required key is missing"),
    ({"scenarios": ["smal"]},
     "scenarios[0] = 'smal': unknown scenario 'smal' (did you mean 'small'?)"),
    ({"scenarios": [{"map": "nowhere.map"}]}, "does not exist"),
    ({"scenarios": [{"preset": "small", "map": "x.map"}]}, "exactly one of 'preset' or 'map'"),
    ({"responders": ["goal_seekr"]}, "responders[0] = 'goal_seekr': unknown responder model"),
    ({"responders": [{"model": "noisy_rational", "beta": -1}]},
     "beta must be a finite number >= 0"),
    ({"responders": [["goal_seeker", "flyer"]]}, "responders[0][1] = 'flyer'"),
    ({"policies": ["pomcpx"]}, "policies[0] = 'pomcpx': unknown drone policy 'pomcpx'"),
    ({"policies": [{"name": "pomcp", "simulations": -5}]}, "POMCP simulations=-5"),
    ({"policies": [{"name": "pomcp", "exploration": "xxES"}]}, "must be one of dfES"),
    ({"policies": [{"name": "sweep", "simulations": 5}]}, "takes no parameters"),
    ({"assumed": [False]}, "assumed[0] = false"),
    ({"assumed": ["psychic"]}, "assumed[0] = 'psychic'"),
    ({"detection_prob": 1.5}, "detection_prob = 1.5"),
    ({"n_responders": [0]}, "n_responders[0] = 0"),
    ({"sensor": {"kind": "sonar"}}, "sensor = {'kind': 'sonar'}: sensor kind='sonar'"),
    ({"sensor": {"falloff": "linear"}}, "a linear falloff needs falloff_scale"),
    ({"sensor": {"colour": "red"}}, "a sensor has no field 'colour'"),
    ({"sensor": {"confirm_range": -1}}, "confirm_range"),
    ({"drones": [0]}, "drones[0] = 0: a fleet has 1 to 8 drones"),
    ({"share": "some"}, "share = 'some': Input should be 'all' or 'none'"),
    ({"policies": [{"name": "coordinated", "drones": 2}]},
     "fleet policy 'coordinated' has no parameter 'drones'"),
    ({"policies": ["coordinated"], "share": "none"},
     "coordinated drones divide the fleet's belief: the drones must share"),
    ({"policies": [{"name": "partitioned_sweep", "drone": "watch"}]}, "flies its own drones"),
])
def test_documented_errors_name_key_value_and_rule(changes, fragment):
    found = problems(**changes)
    assert any(fragment in p for p in found), found


def test_all_problems_are_reported_at_once():
    # shape (the trial count) and meaning (scenario, model, POMCP option) together
    found = problems(trials=-2, scenarios=["smal", "small"], responders=["flyer"],
                     policies=[{"name": "pomcp", "simulations": 10, "explorationn": "chES"}])
    assert len(found) == 4, found
    assert found[0].startswith("trials = -2")
    assert found[1].startswith("scenarios[0] = 'smal': unknown scenario")
    assert found[2].startswith("responders[0] = 'flyer': unknown responder model")
    assert found[3].startswith("policies[0] = ") and "no parameter 'explorationn'" in found[3]
    found = problems(scenarios=["smal"], responders=["flyer"], policies=["nope"])
    assert len(found) == 3


def test_a_map_that_does_not_parse_is_refused_with_file_line_and_column(tmp_path):
    notes = tmp_path / "some.txt"
    notes.write_text("#####\n#...#\n#.x.#\n#####\n")
    with pytest.raises(ExperimentError) as info:
        Experiment.from_dict({**BASE, "scenarios": [{"map": "some.txt"}]},
                             source="exp.yaml", base_dir=tmp_path)
    (problem,) = info.value.problems
    assert problem.startswith("scenarios[0] = {'map': 'some.txt'}: ")
    assert f"{notes}:3:3: unknown character 'x'" in problem


def test_configurations_are_built_against_every_scenario_before_any_episode():
    # a belief option only the belief knows, and a team the POMCP option does not fit
    found = problems(scenarios=["small", "building"], n_responders=[1, 2], policies=[
        {"name": "pomcp", "belief": "aF", "belief_params": {"n_statez": 3}},
        {"name": "pomcp", "assumed_models": ["goal_seeker"]}])
    assert len(found) == 2, found
    assert "policies[0]" in found[0] and "on scenarios[0]" in found[0]
    assert "no parameter 'n_statez'" in found[0]
    assert "policies[1]" in found[1] and "with 2 responder(s)" in found[1]
    # a model whose parameters do not fit the scenario: two decoy weights for four candidates
    found = problems(responders=[{"model": "misinformed", "decoy_prior": [0.5, 0.5]}])
    assert len(found) == 1 and found[0].startswith("responders[0] = ") and \
        "on scenarios[0]" in found[0], found


def test_file_errors(tmp_path):
    with pytest.raises(ExperimentError, match="no such experiment file"):
        Experiment.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ExperimentError, match="not valid YAML"):
        Experiment.load(bad)
    other = tmp_path / "exp.json"
    other.write_text("{}")
    with pytest.raises(ExperimentError, match=r"unknown file type '\.json'"):
        Experiment.load(other)
    listed = tmp_path / "list.yaml"
    listed.write_text("- a\n- b\n")
    with pytest.raises(ExperimentError, match="must hold a mapping"):
        Experiment.load(listed)


def test_yaml_and_toml_load_the_same_experiment(tmp_path):
    (tmp_path / "e.yaml").write_text(yaml.safe_dump(BASE))
    (tmp_path / "e.toml").write_text(
        'name = "t"\nseed = 3\ntrials = 3\nscenarios = ["small"]\n'
        'responders = ["goal_seeker"]\npolicies = ["sweep"]\n')
    a, b = Experiment.load(tmp_path / "e.yaml"), Experiment.load(tmp_path / "e.toml")
    assert [t.seed for t in a.tasks()] == [t.seed for t in b.tasks()]


def test_map_paths_are_relative_to_the_file(tmp_path, maps_dir):
    (tmp_path / "e.yaml").write_text(yaml.safe_dump(
        {**BASE, "scenarios": [{"map": str(maps_dir / "room" / "room-32-32-4.map"),
                                "targets": 4}]}))
    exp = Experiment.load(tmp_path / "e.yaml")
    assert exp.configs[0]["scenario"]["map"].endswith("room-32-32-4.map")


def test_expansion_and_seeds():
    exp = Experiment.from_dict({**BASE, "responders": ["goal_seeker", ["lazy", "hesitant"]],
                                "n_responders": [1, 2], "policies": ["sweep", "greedy"],
                                "assumed": [True, "random_walk"]})
    # (1 + 1 team sizes) + 1 fixed team, x 2 assumed x 2 policies
    assert len(exp.configs) == 3 * 2 * 2
    tasks = exp.tasks()
    assert len(tasks) == len(exp.configs) * 3
    assert len({(t.config_hash, t.trial) for t in tasks}) == len(tasks)
    # every policy and assumed model meets the same episodes (common random numbers)
    by_world = {}
    for t in tasks:
        world = (str(t.config["responders"]), t.trial)
        by_world.setdefault(world, set()).add(t.seed)
    assert all(len(seeds) == 1 for seeds in by_world.values())
    again = Experiment.from_dict({**BASE, "responders": ["goal_seeker", ["lazy", "hesitant"]],
                                  "n_responders": [1, 2], "policies": ["sweep", "greedy"],
                                  "assumed": [True, "random_walk"], "seed": 3})
    assert [t.seed for t in again.tasks()] == [t.seed for t in tasks]
    other = Experiment.from_dict({**BASE, "seed": 4})
    assert other.tasks()[0].seed != exp.tasks()[0].seed


SMALL_SWEEP = {**BASE, "trials": 4, "scenarios": ["small", "building"],
               "responders": ["goal_seeker", {"model": "noisy_rational", "beta": 1}],
               "policies": ["sweep", "greedy", {"name": "pomcp", "simulations": 30,
                                                 "max_depth": 20}]}


def _frames_on(backends, exp, tmp_path):
    """The store's frame after running ``exp`` on each backend (two workers), every episode
    finished."""
    frames = []
    for backend in backends:
        with ResultsStore(tmp_path / f"{backend}.sqlite") as store:
            counts = run_experiment(exp, store, backend=backend, workers=2)
            assert counts == {"ok": len(exp.tasks()), "error": 0, "skipped": 0}
            frames.append(store.frame())
    return frames


def test_serial_and_two_processes_give_identical_rows(tmp_path):
    frames = _frames_on(("serial", "local"), Experiment.from_dict(SMALL_SWEEP), tmp_path)
    cols = ["config_hash", "trial", "seed", "success", "steps", "robs", "total_reward",
            "trajectory"]
    assert frames[0][cols].equals(frames[1][cols])


FLEET_SWEEP = {**BASE, "trials": 2, "scenarios": ["small"], "drones": [1, 2],
               "n_responders": [1, 2],
               "policies": ["sweep", "coordinated", "partitioned_sweep",
                            {"name": "independent", "drone": {"name": "pomcp",
                                                              "simulations": 20,
                                                              "rollout": "stRS"}}]}


def test_fleets_expand_into_configurations_and_a_lone_drone_keeps_its_hash():
    exp = Experiment.from_dict(FLEET_SWEEP)
    assert len(exp.configs) == 2 * 4 * 2  # teams x policies x fleet sizes
    lone = [c for c in exp.configs if "drones" not in c]
    assert [c["policy"] for c in lone] == [{"name": "sweep"}] * 2  # the drone policy alone
    assert {c["drones"] for c in exp.configs if c["policy"]["name"] == "coordinated"} == {1, 2}
    assert all(c["share"] == "all" for c in exp.configs if "drones" in c)
    coordinated = next(c for c in exp.configs if c["policy"]["name"] == "coordinated")
    assert coordinated["policy"] == {"name": "coordinated", "drone": {"name": "watch"}}
    before = Experiment.from_dict({**BASE, "trials": 3})
    assert before.tasks()[0].config_hash in {t.config_hash for t in exp.tasks()}


def test_fleets_give_the_same_rows_serially_and_on_two_processes(tmp_path):
    frames = _frames_on(("serial", "local"), Experiment.from_dict(FLEET_SWEEP), tmp_path)
    cols = ["config_hash", "trial", "seed", "success", "steps", "robs", "trajectory",
            "drones", "share"]
    assert frames[0][cols].equals(frames[1][cols])
    assert set(frames[0]["drones"]) == {1, 2}


@pytest.mark.slow
def test_ray_gives_a_fleet_s_rows_as_serial(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'airsar-marl[ray]')")
    exp = Experiment.from_dict({**FLEET_SWEEP, "trials": 1, "n_responders": [1]})
    frames = _frames_on(("serial", "ray"), exp, tmp_path)
    cols = ["config_hash", "trial", "seed", "success", "steps", "trajectory", "drones"]
    assert frames[0][cols].equals(frames[1][cols])


@pytest.mark.slow
def test_ray_local_gives_the_same_rows_as_serial(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'airsar-marl[ray]')")
    exp = Experiment.from_dict({**SMALL_SWEEP, "trials": 2})
    frames = []
    for backend in ("serial", "ray"):
        with ResultsStore(tmp_path / f"{backend}.sqlite") as store:
            counts = run_experiment(exp, store, backend=backend, workers=2)
            assert counts["ok"] == len(exp.tasks())
            frames.append(store.frame())
    cols = ["config_hash", "trial", "seed", "success", "steps", "robs", "trajectory"]
    assert frames[0][cols].equals(frames[1][cols])


def test_a_second_run_only_runs_what_is_missing(tmp_path):
    exp = Experiment.from_dict(SMALL_SWEEP)
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        assert run_experiment(exp, store, backend="serial") == \
            {"ok": 0, "error": 0, "skipped": len(exp.tasks())}


def test_failures_are_recorded_retried_once_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = tasks.run_episode
    calls = []

    def flaky(scenario, policy, *args, seed, **kwargs):
        if kwargs["max_steps"] != tasks.WARM_UP_STEPS:  # a configuration's warm-up aside
            calls.append(seed)
            if policy.name == "greedy":
                raise RuntimeError("greedy exploded")
        return real(scenario, policy, *args, seed=seed, **kwargs)

    monkeypatch.setattr(tasks, "run_episode", flaky)
    monkeypatch.setattr(tasks, "_WARMED", {})  # warmed by an earlier test or not, the same
    exp = Experiment.from_dict({**BASE, "policies": ["sweep", "greedy"]})
    with ResultsStore(tmp_path / "r.sqlite") as store:
        counts = run_experiment(exp, store, backend="serial")
        assert counts == {"ok": 3, "error": 3, "skipped": 0}
        errors = store.frame(include_errors=True).query("status == 'error'")
        assert len(errors) == 3 and all(errors["attempts"] == 2)
        assert all("greedy exploded" in e for e in errors["error"])
    assert len(calls) == 3 + 2 * 3  # each greedy episode tried twice


def test_export_csv_and_parquet(tmp_path):
    exp = Experiment.from_dict(BASE)
    with ResultsStore(tmp_path / "r.sqlite") as store:
        run_experiment(exp, store, backend="serial")
        store.export(tmp_path / "r.csv")
        pytest.importorskip("pyarrow", reason="pyarrow is not installed (extra 'parquet')")
        store.export(tmp_path / "r.parquet")
        import pandas as pd
        back = pd.read_parquet(tmp_path / "r.parquet")
        assert list(back["steps"]) == list(store.frame()["steps"])
        with pytest.raises(ValueError, match=r"use a \.csv or \.parquet"):
            store.export(tmp_path / "r.xlsx")
    text = (tmp_path / "r.csv").read_text().splitlines()
    assert len(text) == 1 + 3 and "success" in text[0]


def test_not_a_store(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ValueError, match="not a results store"):
        ResultsStore(junk)


def _rows(path: Path) -> int:
    try:
        with sqlite3.connect(path) as db:
            return db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def test_resume_after_kill_minus_nine_loses_nothing(tmp_path):
    spec = {**BASE, "name": "killme", "trials": 40, "scenarios": ["small"],
            "policies": [{"name": "pomcp", "simulations": 300}]}
    exp_file = tmp_path / "killme.yaml"
    exp_file.write_text(yaml.safe_dump(spec))
    store = tmp_path / "killed.sqlite"
    command = [sys.executable, "-m", "evaluation.cli", "sweep", str(exp_file), "--out",
               str(store), "--backend", "serial"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while _rows(store) < 5 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = _rows(store)
    assert 5 <= partial < 40, partial
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    reference = tmp_path / "whole.sqlite"
    with ResultsStore(reference) as whole:
        run_experiment(Experiment.load(exp_file), whole, backend="serial")
    with ResultsStore(store) as resumed, ResultsStore(reference) as whole:
        a, b = resumed.frame(), whole.frame()
    assert len(a) == 40 and a["trial"].is_unique
    cols = ["config_hash", "trial", "seed", "success", "steps", "robs", "trajectory"]
    assert a[cols].equals(b[cols])


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    """Running, as opposed to gone or a zombie waiting for a new parent to reap it."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_local_workers_exit_when_their_parent_is_killed(tmp_path):
    spec = {**BASE, "name": "orphans", "trials": 60,
            "policies": [{"name": "pomcp", "simulations": 400}]}
    exp_file = tmp_path / "orphans.yaml"
    exp_file.write_text(yaml.safe_dump(spec))
    store = tmp_path / "orphans.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "evaluation.cli", "sweep", str(exp_file),
                             "--out", str(store), "--backend", "local", "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while _rows(store) < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    workers = [p for p in _children(proc.pid) if _alive(p)]
    assert proc.poll() is None and len(workers) >= 2, workers  # mid-sweep, workers busy
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while any(_alive(p) for p in workers) and time.time() < deadline:
        time.sleep(0.05)
    left = [p for p in workers if _alive(p)]
    for p in left:  # do not leave them behind for the rest of the suite
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_experiment_is_valid(name, monkeypatch):
    if name == "maps":  # it reads the third-party benchmark maps
        if not MAPS_DIR.is_dir():
            pytest.skip(MISSING)
        monkeypatch.setenv(MAPS_ENV, str(MAPS_DIR))
    for quick in (False, True):
        exp = Experiment.shipped(name, quick=quick)
        assert exp.tasks() and len({t.config_hash for t in exp.tasks()}) == len(exp.configs)


def test_a_benchmark_entry_runs_on_every_map_the_folder_holds(tmp_path, monkeypatch, maps_dir):
    monkeypatch.setenv(MAPS_ENV, str(maps_dir))
    exp = Experiment.from_dict({**BASE, "scenarios": [{"benchmark": "room/*.map",
                                                       "targets": 3}],
                                "policies": ["sweep"]})
    maps = sorted((maps_dir / "room").glob("*.map"))
    assert [c["scenario"] for c in exp.configs] == [{"map": str(m.resolve()), "targets": 3}
                                                    for m in maps]
    with pytest.raises(ExperimentError, match=r"no benchmark map matches 'nowhere/\*\.map'"):
        Experiment.from_dict({**BASE, "scenarios": [{"benchmark": "nowhere/*.map"}]})
    monkeypatch.setenv(MAPS_ENV, str(tmp_path / "absent"))
    with pytest.raises(ExperimentError, match=r"benchmark maps not found at .*set AIRSAR_MAPS"):
        Experiment.from_dict({**BASE, "scenarios": [{"benchmark": "**/*.map"}]})


def test_without_the_benchmark_maps_an_experiment_runs_on_its_other_worlds(tmp_path,
                                                                           monkeypatch):
    monkeypatch.setenv(MAPS_ENV, str(tmp_path / "absent"))
    exp = Experiment.from_dict({**BASE, "scenarios": ["small", {"benchmark": "**/*.map"}],
                                "policies": ["sweep"]})
    with pytest.warns(ScenarioWarning, match=r"scenarios \[1\] left out: benchmark maps "
                                             r"not found at .*set AIRSAR_MAPS"):
        configs = exp.configs
    assert [c["scenario"] for c in configs] == [{"preset": "small"}]


def test_a_camera_goes_into_every_configuration_and_a_shipped_experiment_takes_one():
    camera = {"kind": "los", "confirm_range": 2}
    exp = Experiment.from_dict({**BASE, "sensor_range": 8, "detection_prob": 0.9,
                                "sensor": camera})
    assert all(c["sensor"] == camera and c["sensor_range"] == 8 for c in exp.configs)
    assert "sensor" not in Experiment.from_dict(BASE).configs[0]  # the hashes of before
    assert tasks.episode_options(exp.configs[0])["sensor"] == Sensor(
        kind="los", range=8, detection_prob=0.9, confirm_range=2)
    given = Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2)
    shipped = Experiment.shipped("building", quick=True, sensor=given)
    assert shipped.spec.name == "building-quick-los8-d0.9-c2"
    assert {tasks.episode_options(c)["sensor"] for c in shipped.configs} == {given}
