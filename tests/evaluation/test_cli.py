from __future__ import annotations

import json

import click
import pytest
from click.testing import CliRunner

from airsar_marl import SENSOR_KINDS, Sensor
from evaluation.cli import main


def run(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_help_on_every_verb():
    for verb in ([], ["maps"], ["maps", "show"], ["env"], ["env", "demo"], ["run"], ["sweep"],
                 ["report"], ["reproduce"], ["replay"], ["bench", "planner"],
                 ["bench", "sweep"], ["bench", "solver"], ["solve"], ["bench"],
                 ["bench", "maps"], ["bench", "responders"], ["bench", "beliefs"],
                 ["bench", "play"], ["play"], ["fit"]):
        result = run(*verb, "--help")
        assert result.exit_code == 0 and "Usage" in result.output


def test_maps_show(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("D..\n.#T\n")
    result = run("maps", "show", str(path))
    assert result.exit_code == 0
    assert "2 rows x 3 columns, 5 passable cells" in result.output
    assert "...\n.#." in result.output
    assert "drone markers: [(0, 0)]" in result.output
    assert "rooms: none labelled" in result.output  # a map file labels no rooms


def test_maps_show_reports_bad_maps(tmp_path):
    path = tmp_path / "bad.map"
    path.write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.\n")
    result = CliRunner().invoke(main, ["maps", "show", str(path)])
    assert result.exit_code == 1
    assert f"{path}:6: ragged row" in result.output


def test_maps_show_shared_map(maps_dir):
    result = run("maps", "show", str(maps_dir / "maze" / "maze-32-32-2.map"))
    assert result.exit_code == 0 and "666 passable cells" in result.output


def test_env_demo_json_is_a_real_summary():
    one = run("env", "demo", "--json")  # one episode: no frames before the JSON
    assert json.loads(one.output)["episodes"] == 1
    result = run("env", "demo", "--episodes", "40", "--seed", "3", "--json")
    summary = json.loads(result.output)
    assert summary["episodes"] == 40 and 0.0 <= summary["success_rate"] <= 1.0
    assert 1 <= summary["mean_steps"] <= 16
    again = json.loads(run("env", "demo", "--episodes", "40", "--seed", "3", "--json").output)
    assert {k: v for k, v in again.items() if k != "seconds"} == \
        {k: v for k, v in summary.items() if k != "seconds"}


def test_env_demo_shows_frames_and_rejects_bad_input():
    result = run("env", "demo", "--scenario", "building", "--responders", "2")
    assert result.exit_code == 0 and "step 0" in result.output and "D" in result.output
    bad = CliRunner().invoke(main, ["env", "demo", "--scenario", "nowhere"])
    assert bad.exit_code == 2 and "Invalid value for '--scenario': unknown scenario 'nowhere'" \
        in bad.output
    bad = CliRunner().invoke(main, ["env", "demo", "--responders", "0"])
    assert bad.exit_code == 2 and "'--responders': 0 is not in the range" in bad.output


@pytest.mark.slow
def test_bench_responders_and_beliefs_json():
    rows = json.loads(run("bench", "responders", "--scenario", "small", "--repeats", "1",
                          "--json").output)
    assert {r["model"] for r in rows} >= {"goal_seeker", "sweeper"}
    rows = json.loads(run("bench", "beliefs", "--episodes", "1", "--steps", "3", "--json").output)
    assert {r["belief"] for r in rows} == {"cF", "aF", "particles", "recogniser"}
    assert all(r["median_ms"] > 0 for r in rows)


def test_bench_visibility_json():
    rows = json.loads(run("bench", "visibility", "--side", "6", "--radius", "2",
                          "--repeats", "1", "--json").stdout)
    assert rows[0]["case"] == "open grid 6x6 (36 cells), radius 2"
    # an open 6 x 6 grid: each cell sees the cells within 2 of it (13 in the middle)
    assert 6 < rows[0]["cells_in_view"] < 13


def test_bench_replanning_json():
    rows = json.loads(run("bench", "replanning", "--side", "12", "--marks", "2",
                          "--json").output)
    assert [r["case"].split(": ")[1] for r in rows] == ["view", "responder model",
                                                         "filter model", "a mark in all"]
    assert rows[-1]["median_ms"] >= max(r["median_ms"] for r in rows[:-1]) > 0


def test_run_baselines_json():
    out = json.loads(run("run", "--policy", "sweep", "--episodes", "20", "--json").stdout)
    assert out["episodes"] == 20 and out["success_rate"] == 1.0
    assert out["mean_steps"] in {4 * k / 20 for k in range(20, 81)}
    assert set(out) >= {"episodes", "success_rate", "mean_steps", "robs_total",
                        "plan_ms_per_step"}
    again = json.loads(run("run", "--policy", "sweep", "--episodes", "20", "--json").stdout)
    assert again["mean_steps"] == out["mean_steps"]
    text = run("run", "--policy", "greedy", "--scenario", "building", "--responders", "2",
               "--responder", '{"model": "noisy_rational", "beta": 1}', "--assumed", "lazy",
               "--episodes", "3").output
    assert "building" in text and "noisy_rational" in text
    bad = CliRunner().invoke(main, ["run", "--responder", "flyer"])  # named by its option
    assert bad.exit_code == 2 and "--responder 'flyer': unknown responder model 'flyer'" \
        in bad.output


def test_run_pomcp_json():
    out = json.loads(run("run", "--policy", "pomcp", "--sims", "100", "--episodes", "5",
                         "--strategy", "ehES", "--rollout", "dpRS", "--belief", "aF",
                         "--json").stdout)
    assert out["episodes"] == 5 and out["planner"]["exploration"] == "ehES"
    assert out["sims_per_s"] > 0 and 0 <= out["success_rate"] <= 1
    bad = CliRunner().invoke(main, ["run", "--strategy", "chES", "--belief", "particles"])
    assert bad.exit_code == 2 and "needs a filter" in bad.output


def test_run_takes_a_json_policy_entry():
    out = json.loads(run("run", "--policy", '{"name": "watch", "route_cells": 8}', "--episodes",
                         "3", "--json").stdout)
    assert out["policy"] == "watch" and out["planner"] == {"route_cells": 8}
    assert out["label"] == "watch route_cells=8" and out["episodes"] == 3
    for args, code, message in [
            (['{"name": "watch", "route_cells": -1}'], 2, "route_cells=-1: must be an integer"),
            (['{"name": "watch", "rute": 3}'], 2, "has no parameter 'rute'"),
            (['{"name": "wach"}'], 2, "unknown drone policy 'wach'"),
            (['{"name": "watch"'], 2, "is not valid JSON"),
            (['{"route_cells": 8}'], 2, 'must be a JSON object with a "name"'),
            (['{"name": "lookahead"}', "--lookahead-depth", "2"], 2,
             "--lookahead-depth: with --policy as a JSON entry")]:
        bad = CliRunner().invoke(main, ["run", "--policy", *args, "--episodes", "1"])
        assert bad.exit_code == code and message in bad.output, (args, bad.output)


def test_run_in_parallel_and_stored(tmp_path):
    out = tmp_path / "r.sqlite"
    serial = json.loads(run("run", "--policy", "greedy", "--episodes", "12", "--json").stdout)
    parallel = json.loads(run("run", "--policy", "greedy", "--episodes", "12", "--workers",
                              "2", "--out", str(out), "--json").stdout)
    assert parallel["mean_steps"] == serial["mean_steps"]
    assert parallel["robs_total"] == serial["robs_total"]
    other = json.loads(run("run", "--policy", "sweep", "--episodes", "5", "--out", str(out),
                           "--json").stdout)
    assert other["episodes"] == 5  # a second configuration in the same store stays apart
    again = run("run", "--policy", "greedy", "--episodes", "12", "--out", str(out), "--json")
    assert json.loads(again.stdout)["mean_steps"] == serial["mean_steps"]


def test_sweep_end_to_end(tmp_path):
    exp = tmp_path / "e.yaml"
    exp.write_text("name: cli\ntrials: 3\nscenarios: [small]\nresponders: [goal_seeker]\n"
                   "policies: [sweep, oracle]\n")
    out = tmp_path / "r.sqlite"
    result = run("sweep", str(exp), "--out", str(out), "--backend", "serial", "--json")
    rows = json.loads(result.stdout)
    assert {r["policy"] for r in rows} == {"sweep", "oracle"}
    assert all(r["episodes"] == 3 for r in rows)
    oracle = next(r for r in rows if r["policy"] == "oracle")
    assert oracle["success_rate"] == 1.0 and oracle["mean_steps"] == 4.0
    again = run("sweep", str(exp), "--out", str(out), "--backend", "serial")
    assert "ran 0 episode(s), 0 error(s), 6 already in" in again.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: cli\nscenarios: [smal]\nresponders: [goal_seeker]\n"
                   "policies: [sweep]\n")
    failed = CliRunner().invoke(main, ["sweep", str(bad), "--out", str(out)])
    assert failed.exit_code == 1
    assert "unknown scenario 'smal' (did you mean 'small'?)" in failed.output


@pytest.mark.slow
def test_bench_sweep_and_planner_on_tiny_budgets():
    rows = json.loads(run("bench", "sweep", "--episodes", "4", "--sims", "5", "--json").stdout)
    assert [r["episodes"] for r in rows] == [4, 4] and rows[1]["speedup"] > 0
    rows = json.loads(run("bench", "planner", "--episodes", "1", "--decisions", "1",
                          "--drone-steps", "2", "--no-compile", "--json").stdout)
    assert {"case", "sims_per_s", "ms_per_decision", "ns_per_step", "steps_per_sim"} <= \
        set(rows[0])
    from evaluation.bench.timings import DRONE_CASES, FLEET_CASES, PLANNER_CASES
    fleets = [r for r in rows if "per_drone_ms" in r]
    drones = [r for r in rows if "median_ms" in r and "per_drone_ms" not in r]
    rows = [r for r in rows if "median_ms" not in r]
    assert len(fleets) == len(FLEET_CASES)
    assert all(0 < r["per_drone_ms"] < r["median_ms"] for r in fleets)
    assert [r["case"] for r in rows] == [case[0] for case in PLANNER_CASES]
    # the drone policies: every preset case, and the map cases where the maps are
    assert len(drones) >= sum(not spec.endswith(".map") for _, spec, _ in DRONE_CASES)
    assert all(r["median_ms"] > 0 and 0 < r["steps"] <= 2 * 3 for r in drones)
    assert all(r["ms_per_decision"] > 0 and r["ns_per_step"] > 0 for r in rows)
    assert all(r["steps_per_sim"] >= 1 for r in rows)


def test_bench_solver_prints_its_table_words_and_all():
    """The table has a column of words (what gives the upper bound) beside the numbers."""
    out = run("bench", "solver", "--case", "small 4-connected, p_still 0").stdout
    row = out.splitlines()[1]
    assert "search" in row and "8.727" in row, out


@pytest.mark.slow
def test_bench_maps_json():
    rows = json.loads(run("bench", "maps", "small", "--repeats", "1", "--json").output)
    assert rows[0]["case"] == "small" and rows[0]["nodes"] == 25


def _greedy_explodes(monkeypatch):
    from evaluation.running import tasks

    real = tasks.run_episode

    def flaky(scenario, policy, *args, seed, **kwargs):
        if policy.name == "greedy" and (seed // 7) % 2:
            raise RuntimeError("greedy exploded")
        return real(scenario, policy, *args, seed=seed, **kwargs)

    monkeypatch.setattr(tasks, "run_episode", flaky)


def test_run_and_sweep_exit_nonzero_on_episode_errors(tmp_path, monkeypatch):
    _greedy_explodes(monkeypatch)
    result = CliRunner().invoke(main, ["run", "--policy", "greedy", "--episodes", "8",
                                       "--json"])
    summary = json.loads(result.stdout)
    assert result.exit_code == 1 and summary["errors"] > 0
    assert summary["episodes"] + summary["errors"] == 8
    assert f"{summary['errors']} episode(s) ended in error" in result.stderr
    assert "RuntimeError: greedy exploded" in result.stderr  # no store: the first traceback
    exp = tmp_path / "e.yaml"
    exp.write_text("name: cli\ntrials: 6\nscenarios: [small]\nresponders: [goal_seeker]\n"
                   "policies: [sweep, greedy]\n")
    out = tmp_path / "r.sqlite"
    result = CliRunner().invoke(main, ["sweep", str(exp), "--out", str(out), "--backend",
                                       "serial", "--json"])
    rows = {r["policy"]: r for r in json.loads(result.stdout)}
    assert result.exit_code == 1
    assert rows["sweep"]["errors"] == 0 and rows["sweep"]["episodes"] == 6
    greedy = rows["greedy"]
    assert greedy["errors"] > 0 and greedy["episodes"] + greedy["errors"] == 6
    assert f"{greedy['errors']} episode(s) ended in error" in result.stderr
    assert f"tracebacks are in {out}" in result.stderr
    monkeypatch.undo()  # a clean run of the same store succeeds, and resumes only the errors
    again = CliRunner().invoke(main, ["sweep", str(exp), "--out", str(out), "--backend",
                                      "serial"])
    assert again.exit_code == 0, again.output
    assert f"ran {greedy['errors']} episode(s), 0 error(s), " in again.stderr


def test_run_takes_the_sweep_backends():
    serial = json.loads(run("run", "--policy", "greedy", "--episodes", "6", "--backend",
                            "serial", "--json").stdout)
    local = json.loads(run("run", "--policy", "greedy", "--episodes", "6", "--backend",
                           "local", "--workers", "2", "--json").stdout)
    assert local["mean_steps"] == serial["mean_steps"]
    bad = CliRunner().invoke(main, ["run", "--backend", "cloud"])
    assert bad.exit_code == 2 and "'cloud' is not one of" in bad.output


def test_run_flies_a_fleet():
    two = json.loads(run("run", "--scenario", "building", "--drones", "2", "--episodes", "3",
                         "--json").stdout)
    assert (two["label"], two["drones"], two["share"]) == ("coordinated watch", 2, "all")
    sweep = json.loads(run("run", "--scenario", "building", "--drones", "2", "--fleet",
                           "partitioned_sweep", "--episodes", "3", "--json").stdout)
    assert sweep["label"] == "partitioned_sweep" and sweep["success_rate"] == 1.0
    alone = json.loads(run("run", "--drones", "2", "--share", "none", "--episodes", "2",
                           "--json").stdout)
    assert (alone["label"], alone["share"]) == ("independent recommended", "none")
    for args, message in ((["--drones", "2", "--fleet", "partitioned_sweep", "--policy",
                            "watch"], "--fleet partitioned_sweep flies its own drones"),
                          (["--drones", "2", "--share", "none", "--fleet", "coordinated"],
                           "coordinated drones divide the fleet's belief"),
                          (["--drones", "9"], "9 is not in the range 1<=x<=8")):
        bad = CliRunner().invoke(main, ["run", "--episodes", "1", *args])
        assert bad.exit_code == 2 and message in bad.output, bad.output


@pytest.mark.slow
def test_bench_pomdp_py_plays_the_same_model():
    import pytest
    pytest.importorskip("pomdp_py", reason="pomdp_py is not installed (extra 'compare')")
    rows = json.loads(run("bench", "pomdp-py", "--episodes", "1", "--json").stdout)
    assert [r["case"].split(": ")[1] for r in rows] == ["airsar POMCP", "pomdp_py POMCP"]
    assert all(r["decisions"] >= 1 and r["ms_per_decision"] > 0 for r in rows)
    from airsar_marl import make_scenario
    from evaluation.bench.pomdp_py_baseline import PomdpPyPOMCP
    from evaluation.running.episode import run_episode

    sc = make_scenario("small")
    result = run_episode(sc, PomdpPyPOMCP(simulations=200), ["goal_seeker"], seed=3)
    assert 1 <= result.steps <= sc.max_steps and len(result.trajectory) == result.steps + 1


def test_run_without_a_policy_plays_the_recommended_one():
    out = json.loads(run("run", "--episodes", "4", "--json").stdout)
    assert out["policy"] == "recommended"
    assert out["planner"] == {"chosen": "lookahead", "depth": 1}
    look = json.loads(run("run", "--policy", "lookahead", "--lookahead-depth", "1",
                          "--episodes", "4", "--json").stdout)
    assert (out["mean_steps"], out["success_rate"]) == (look["mean_steps"],
                                                        look["success_rate"])
    pomcp = json.loads(run("run", "--sims", "30", "--episodes", "2", "--json").stdout)
    assert pomcp["policy"] == "pomcp" and pomcp["planner"]["simulations"] == 30
    assert pomcp["planner"]["exploration"] == "dfES"  # the paper's, where the options are silent
    for args, message in ((["--policy", "sweep", "--sims", "10"],
                           "--sims: options of --policy pomcp, not --policy sweep"),
                          (["--lookahead-depth", "2", "--leaf", "tour"],
                           "options of different policies (pomcp, lookahead)")):
        bad = CliRunner().invoke(main, ["run", *args])
        assert bad.exit_code == 2 and message in bad.output, bad.output


def test_policy_option_defaults_are_the_configs_defaults():
    """Each default lives in one place: the command line's policy options are the fields
    each policy's configuration declares, with its defaults and choices; the sensor's come
    from the sensor."""
    from evaluation.cli.options import (
        option_owners,
        policy_command_parameters,
        policy_options,
        sensor_options,
    )
    from planners import belief_parameters
    from planners.policies.lookahead import Lookahead
    from planners.pomcp import EXPLORATION, ROLLOUTS, POMCPConfig

    @click.command()
    @policy_options
    @sensor_options
    def probe(**options):
        pass

    defaults = {p.name: p.default for p in probe.params}
    choices = {p.name: list(p.type.choices) for p in probe.params
               if isinstance(p.type, click.Choice)}
    config = POMCPConfig()
    assert (defaults["ucb_c"], defaults["objective"], defaults["leaf"]) == \
        (config.ucb_c, config.objective, config.leaf)
    # the paper's part comes from its configuration for the scenario
    assert all(defaults[o] is None for o in ("sims", "depth", "strategy", "entropy", "rollout",
                                             "rollout_action", "belief"))
    assert defaults["n_states"] == belief_parameters("aF")["n_states"]
    assert defaults["lookahead_depth"] == Lookahead().depth
    assert choices["strategy"] == list(EXPLORATION) and choices["rollout"] == list(ROLLOUTS)
    sensor = Sensor()
    assert (defaults["sensor_range"], defaults["detection_prob"], defaults["sensor_kind"],
            defaults["falloff"], defaults["confirm_range"], defaults["confirm_prob"]) == \
        (sensor.range, sensor.detection_prob, sensor.kind, sensor.falloff, None, None)
    assert choices["sensor_kind"] == list(SENSOR_KINDS)
    # every option a policy declares, and no other
    owners = option_owners()
    sensor_params = {"sensor_range", "detection_prob", "sensor_kind", "falloff",
                     "confirm_range", "confirm_prob"}
    assert set(owners) == {p.name for p in probe.params} - {"policy_name"} - sensor_params
    assert (owners["lookahead_depth"], owners["model"], owners["sims"]) == \
        ("lookahead", "learned", "pomcp")
    assert policy_command_parameters()["lookahead"]["lookahead_depth"].name == "depth"


def test_a_policy_of_one_s_own_gets_its_options_from_its_config():
    """A policy's options come from its configuration's declarations alone: a new policy
    that declares one gets a flag that asks for it, with its range checked."""
    import dataclasses

    from evaluation.cli import options
    from planners import POLICIES, DronePolicy
    from planners.policy_config import PolicyConfig, command_option

    @dataclasses.dataclass(frozen=True)
    class SpiralConfig(PolicyConfig):
        turns: int = dataclasses.field(default=3, metadata=command_option(
            "Turns of the spiral.", minimum=1))

    class Spiral(DronePolicy):
        name = "spiral"
        Config = SpiralConfig

        def _choose(self, obs):
            return 0

    with POLICIES.scoped() as scoped:
        scoped.register("spiral", Spiral)

        @click.command()
        @options.policy_options
        def probe(**given):
            click.echo(json.dumps(options.policy_entry(given, "small")))

        ok = CliRunner().invoke(probe, ["--turns", "5"])
        assert ok.exit_code == 0 and json.loads(ok.output) == {"name": "spiral", "turns": 5}
        bad = CliRunner().invoke(probe, ["--turns", "0"])
        assert bad.exit_code == 2 and "--turns" in bad.output
        other = CliRunner().invoke(probe, ["--policy", "sweep", "--turns", "2"])
        assert other.exit_code == 2 and "--turns: options of --policy spiral" in other.output


def test_run_records_what_recommended_played(tmp_path):
    from evaluation.results.store import ResultsStore

    out = tmp_path / "r.sqlite"
    summary = json.loads(run("run", "--episodes", "2", "--out", str(out), "--json").stdout)
    assert summary["planner"] == {"chosen": "lookahead", "depth": 1}
    assert summary["label"] == "recommended → lookahead depth=1"
    frame = ResultsStore(out).frame()
    assert [json.loads(p) for p in frame["played"]] == [{"name": "lookahead", "depth": 1}] * 2


def test_one_message_for_an_unknown_scenario_everywhere(tmp_path):
    from airsar_marl.presets import unknown_scenario

    said = unknown_scenario("smal")  # the presets and the closest one, before the path
    experiment = tmp_path / "x.yaml"
    experiment.write_text("name: x\nscenarios: [smal]\nresponders: [goal_seeker]\n"
                          "policies: [sweep]\n")
    # a bad value of an option is a usage error (2, as click's own); in an argument or a file, 1
    for args, code in ((["run", "--scenario", "smal"], 2),
                       (["env", "demo", "--scenario", "smal"], 2), (["solve", "smal"], 1),
                       (["play", "--scenario", "smal", "--no-browser"], 2),
                       (["sweep", str(experiment), "--out", str(tmp_path / "x.sqlite")], 1)):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == code and said in result.output, (args, result.output)
        assert "did you mean 'small'?" in result.output and "Traceback" not in result.output


def test_outputs_that_cannot_be_written_are_refused_in_one_line_before_any_work(tmp_path):
    store = tmp_path / "r.sqlite"
    run("run", "--policy", "sweep", "--episodes", "1", "--out", str(store))
    missing = tmp_path / "missing" / "x"
    cases = (["replay", str(store), "--episode", "x:0", "--out", f"{missing}.gif"],
             ["report", str(store), "--out", str(tmp_path / "r.sqlite" / "sub")],
             ["fit", str(store), "--out", f"{missing}.json"],
             ["run", "--episodes", "1", "--out", f"{missing}.sqlite"],
             ["sweep", "nothing.yaml", "--out", f"{missing}.sqlite"],
             ["run", "--episodes", "1", "--out", str(tmp_path)])
    for args in cases:
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2 and "Invalid value for '--out'" in result.output, args
        assert "Traceback" not in result.output and result.output.count("Error") == 1
    assert not (tmp_path / "missing").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.sqlite"]  # nothing left behind


def test_run_names_the_assumed_model_in_its_table():
    result = run("run", "--policy", "greedy", "--episodes", "2", "--responder", "lazy",
                 "--assumed", "goal_seeker")
    header, row = result.output.strip().splitlines()[-2:]
    assert header.split()[:5] == ["id", "scenario", "policy", "responder", "assumed"]
    assert row.split()[3:5] == ["lazy", "goal_seeker"]
