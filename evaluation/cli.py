"""The ``airsar`` command line."""

from __future__ import annotations

import json
import os
import sys
import time

import click
import networkx as nx
import numpy as np
import pandas as pd

import airsar_marl
from airsar_marl import DRONE, PRESETS, MapError, load_map, make_scenario, parallel_env


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(airsar_marl.__version__, prog_name="airsar")
def main() -> None:
    """airsar-marl: human-robot search and rescue under uncertainty."""


@main.group()
def maps() -> None:
    """Inspect map files (MovingAI .map or ASCII)."""


@maps.command("show")
@click.argument("path", type=click.Path(dir_okay=False))
@click.option("--connectivity", type=click.Choice(["4", "8"]), default="4", show_default=True)
@click.option("--full/--summary", default=None,
              help="Print the whole map (default: only when it is at most 120 columns wide).")
def maps_show(path: str, connectivity: str, full: bool | None) -> None:
    """Load and validate PATH, then print its size, components and rooms, and the map."""
    start = time.perf_counter()
    try:
        graph = load_map(path, connectivity=int(connectivity))
    except MapError as exc:
        raise click.ClickException(str(exc)) from None
    elapsed = time.perf_counter() - start
    rows, cols = graph.graph["shape"]
    components = sorted((len(c) for c in nx.connected_components(graph)), reverse=True)
    rooms = {r for _, r in graph.nodes(data="room") if r is not None}
    click.echo(f"{path}: {rows} rows x {cols} columns, {graph.number_of_nodes()} passable cells, "
               f"{graph.number_of_edges()} edges ({connectivity}-connected), "
               f"loaded in {elapsed * 1000:.1f} ms")
    click.echo(f"components: {len(components)} (largest {components[0]} cells)"
               + (f"; rooms: {len(rooms)}" if rooms else ""))
    markers = graph.graph.get("markers") or {}
    for role, nodes in markers.items():
        if nodes:
            click.echo(f"{role} markers: {nodes}")
    if full or (full is None and cols <= 120):
        grid = np.full((rows, cols), "#", dtype="<U1")
        for r, c in graph.nodes:
            grid[r, c] = "."
        click.echo("\n".join("".join(row) for row in grid))


@main.group("env")
def env_group() -> None:
    """Run the PettingZoo environment."""


@env_group.command("demo")
@click.option("--scenario", default="small", show_default=True,
              help="A preset (small, large, cross, building, random64) or a map file.")
@click.option("--responders", "n_responders", default=1, show_default=True, type=int)
@click.option("--episodes", default=1, show_default=True, type=click.IntRange(min=1))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--sensor-range", default=0, show_default=True, type=click.IntRange(min=0))
@click.option("--connectivity", type=click.Choice(["4", "8"]), default="4", show_default=True)
@click.option("--show/--no-show", default=None,
              help="Print every frame (default: only for a single episode).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
def env_demo(scenario: str, n_responders: int, episodes: int, seed: int, sensor_range: int,
             connectivity: str, show: bool | None, as_json: bool) -> None:
    """Play episodes with every agent taking uniformly random legal moves.

    The random drone is a floor for every planner: its success rate and steps are what a policy
    that ignores all information achieves.
    """
    try:
        sc = make_scenario(scenario, connectivity=int(connectivity))
        env = parallel_env(scenario=sc, n_responders=n_responders, sensor_range=sensor_range,
                           render_mode="ansi")
    except (ValueError, MapError) as exc:
        raise click.ClickException(str(exc)) from None
    show = episodes == 1 if show is None else show
    seeds = np.random.SeedSequence(seed).spawn(episodes)
    found, steps, sightings = [], [], 0
    start = time.perf_counter()
    for episode_seed in seeds:
        action_rng = np.random.default_rng(episode_seed.spawn(1)[0])
        observations, _ = env.reset(seed=int(episode_seed.generate_state(1)[0]))
        if show:
            click.echo(env.render())
        success = False
        while env.agents:
            actions = {a: int(action_rng.choice(np.flatnonzero(observations[a]["action_mask"])))
                       for a in env.agents}
            observations, _, terms, _, infos = env.step(actions)
            success = terms[DRONE]
            sightings += not success and any(
                v is not None for k, v in infos[DRONE]["sightings"].items() if k != "target")
            if show:
                click.echo(env.render())
        found.append(success)
        steps.append(env.steps)
    elapsed = time.perf_counter() - start
    summary = {"scenario": sc.name, "episodes": episodes, "policy": "random",
               "success_rate": float(np.mean(found)), "mean_steps": float(np.mean(steps)),
               "robs_total": int(sightings), "seconds": round(elapsed, 3)}
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"{sc.name}: {episodes} episode(s) of a random drone with {n_responders} "
                   f"random responder(s): success {summary['success_rate']:.2f}, mean steps "
                   f"{summary['mean_steps']:.2f} (limit {env.max_cycles}), responder sightings "
                   f"{sightings}, {elapsed:.2f} s")


def _backend_options(default: str | None):
    """``--backend``, ``--workers`` and ``--address``, the same on every verb that runs
    episodes."""
    def wrap(command):
        command = click.option(
            "--address", default=None,
            help="With --backend ray: the address of an existing Ray cluster.")(command)
        command = click.option(
            "--workers", default=None, type=click.IntRange(min=1),
            help="Local processes, or CPUs of a local Ray (default: one per core).")(command)
        return click.option(
            "--backend", default=default, show_default=default is not None,
            type=click.Choice(["local", "serial", "ray"]),
            help="Where episodes run" + ("" if default else
                                         " (default: serial, or local with --workers)")
            + ".")(command)
    return wrap


def _given(*names: str) -> list[str]:
    """Those of the current command's parameters ``names`` the user set (not defaults)."""
    ctx = click.get_current_context()
    return [name for name in names
            if ctx.get_parameter_source(name) != click.core.ParameterSource.DEFAULT]


def _policy_asked(policy_name: str) -> str:
    """``run``'s policy: POMCP options alone ask for POMCP, --lookahead-depth alone for the
    lookahead; options of another policy than the one named are an error."""
    options = {"pomcp": _given(*_POMCP_OPTIONS), "lookahead": _given("lookahead_depth")}
    asked = [name for name, given in options.items() if given]
    if not _given("policy_name"):
        if len(asked) > 1:
            flags = ", ".join("--" + o.replace("_", "-") for n in asked for o in options[n])
            raise click.UsageError(f"{flags}: options of different policies "
                                   f"({', '.join(asked)}); name one with --policy")
        return asked[0] if asked else policy_name
    for name in asked:
        if name != policy_name:
            flags = ", ".join("--" + o.replace("_", "-") for o in options[name])
            raise click.UsageError(f"{flags}: options of --policy {name}, not --policy "
                                   f"{policy_name}")
    return policy_name


#: ``run``'s options that configure POMCP
_POMCP_OPTIONS = ("sims", "depth", "objective", "leaf", "ucb_c", "strategy", "entropy",
                  "rollout", "rollout_action", "belief", "n_states", "time_budget_ms")


#: The drone policy's options, on ``run`` and ``play``.
_POLICY_OPTIONS = [
    click.option("--policy", "policy_name", default="recommended", show_default=True,
                 help="The drone policy: recommended (the strongest configuration measured for "
                      "the scenario), pomcp (the paper's configuration unless its options say "
                      "otherwise), lookahead, a baseline (sweep, greedy, follow, oracle), a "
                      "registered policy of your own or a package.module:Class reference. POMCP "
                      "options without --policy run POMCP."),
    click.option("--lookahead-depth", default=2, show_default=True, type=click.IntRange(1, 3),
                 help="Moves of exact expectimax, for --policy lookahead."),
    click.option("--sims", default=1000, show_default=True, type=click.IntRange(min=1),
                 help="POMCP simulations per step."),
    click.option("--depth", default=None, type=click.IntRange(min=1),
                 help="POMCP simulation depth (default: 14 for the discounted objective, the "
                      "steps left for the deadline one)."),
    click.option("--objective", default="discounted", show_default=True,
                 type=click.Choice(["discounted", "deadline"]),
                 help="POMCP's objective: the paper's discounted reward, or the steps to find "
                      "the target with a failure penalty at the step limit."),
    click.option("--leaf", default="rollout", show_default=True,
                 type=click.Choice(["rollout", "tour"]),
                 help="How POMCP values a new leaf: a rollout, or the belief's candidate tour."),
    click.option("--ucb-c", default=1.0, show_default=True, type=click.FloatRange(min=0),
                 help="POMCP's UCB1 constant (about 0.1 suits --objective deadline)."),
    click.option("--strategy", default="dfES", show_default=True,
                 type=click.Choice(["dfES", "rrES", "chES", "thES", "ehES", "fhES"])),
    click.option("--entropy", default="gH", show_default=True, type=click.Choice(["gH", "bH"])),
    click.option("--rollout", default="rRS", show_default=True,
                 type=click.Choice(["rRS", "stRS", "dnRS", "snRS", "dpRS", "spRS"])),
    click.option("--rollout-action", default="bRA", show_default=True,
                 type=click.Choice(["bRA", "sRA"])),
    click.option("--belief", default="cF", show_default=True,
                 type=click.Choice(["cF", "aF", "particles"])),
    click.option("--n-states", default=20, show_default=True, type=click.IntRange(min=1),
                 help="N_s of the aF belief."),
    click.option("--time-budget-ms", default=None, type=click.FloatRange(min=0, min_open=True),
                 help="Plan for this long per step instead of --sims simulations."),
]


def _policy_options(command):
    """The drone policy's options (--policy, --lookahead-depth and POMCP's), the same on
    ``run`` and ``play``; :func:`_policy_entry` turns them into a policy entry."""
    for option in reversed(_POLICY_OPTIONS):
        command = option(command)
    return command


def _policy_entry(options: dict) -> dict:
    """The policy entry (``{"name": ..., parameters}``) the options of
    :func:`_policy_options` ask for."""
    from planners import POLICIES

    policy_name = _policy_asked(options["policy_name"])
    try:
        POLICIES.get_class(policy_name)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--policy") from None
    policy: dict = {"name": policy_name}
    if policy_name == "lookahead":
        policy["depth"] = options["lookahead_depth"]
    if policy_name == "pomcp":
        depth, objective = options["depth"], options["objective"]
        policy.update(simulations=options["sims"], exploration=options["strategy"],
                      entropy=options["entropy"], rollout=options["rollout"],
                      rollout_action=options["rollout_action"], belief=options["belief"],
                      max_depth=depth if depth is not None or objective == "deadline" else 14)
        if objective != "discounted":
            policy["objective"] = objective
        if options["leaf"] != "rollout":
            policy["leaf"] = options["leaf"]
        if options["ucb_c"] != 1.0:
            policy["ucb_c"] = options["ucb_c"]
        if options["time_budget_ms"] is not None:
            policy["time_budget_ms"] = options["time_budget_ms"]
        if options["belief"] == "aF":
            policy["belief_params"] = {"n_states": options["n_states"]}
    return policy


@main.command("run")
@click.option("--scenario", default="small", show_default=True,
              help="A preset (small, large, cross, building, random64) or a map file.")
@_policy_options
@click.option("--responder", default="goal_seeker", show_default=True,
              help="The responders' true model: a name or a JSON config "
                   "('{\"model\": \"noisy_rational\", \"beta\": 2}').")
@click.option("--assumed", default=None, help="The drone's assumed model (default: the true).")
@click.option("--responders", "n_responders", default=1, show_default=True,
              type=click.IntRange(min=1))
@click.option("--episodes", default=100, show_default=True, type=click.IntRange(min=1))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--sensor-range", default=0, show_default=True, type=click.IntRange(min=0))
@click.option("--detection-prob", default=1.0, show_default=True,
              type=click.FloatRange(0.0, 1.0, min_open=True))
@click.option("--connectivity", type=click.Choice(["4", "8"]), default="4", show_default=True)
@_backend_options(default=None)
@click.option("--out", default=None, type=click.Path(dir_okay=False),
              help="Store the episodes in this results store (resumable).")
@click.option("--name", "out_name", default=None,
              help="The experiment name in --out (default: run).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON summary object.")
def run_cmd(responder: str, assumed: str | None, n_responders: int, episodes: int, seed: int,
            sensor_range: int, detection_prob: float, connectivity: str, backend: str | None,
            workers: int | None, address: str | None, out: str | None, out_name: str | None,
            as_json: bool, scenario: str, **planner) -> None:
    """Evaluate one drone policy against one responder model.

    With no policy named, the recommended configuration for the scenario's size runs (see the
    README's recommended settings); POMCP options (--sims ... --time-budget-ms) ask for POMCP,
    with the paper's configuration where they are silent, and --lookahead-depth for the
    lookahead. Episodes run
    serially by default, on local processes (--workers) or on Ray (--backend ray); with --out
    they are stored (and resumed) like a sweep's. Exits with status 1 when an episode ended in
    error."""
    from evaluation.experiment import Experiment, ExperimentError, load_scenario
    from evaluation.reports import wilson
    from evaluation.store import ResultsStore
    from planners import EpisodeSetup, recommended_config

    policy = _policy_entry(planner)
    policy_name = policy["name"]
    kind = "preset" if scenario in PRESETS else "map"
    try:
        true_spec = _model_spec(responder)
        experiment = Experiment.from_dict({
            "name": out_name or "run", "seed": seed, "trials": episodes,
            "scenarios": [{kind: scenario, "connectivity": int(connectivity)}],
            "responders": [[true_spec] * n_responders],
            "assumed": [True if assumed is None else _model_spec(assumed)],
            "policies": [policy], "sensor_range": sensor_range,
            "detection_prob": detection_prob}, source="airsar run", base_dir=".")
        store = ResultsStore(out or ":memory:")
    except (ExperimentError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    if backend is None:
        backend = "local" if workers and workers > 1 else "serial"
    with store:
        _run_with_progress(experiment, store, backend, workers, address)
        key = experiment.tasks()[0].config_hash  # --out may hold other runs too
        every = store.frame(experiment.spec.name, include_errors=True)
        every = every[every["config_hash"] == key]
        frame = every[every["status"] == "ok"]
        errors = _say_errors(every, out)
    if frame.empty:
        raise click.ClickException(f"every episode ended in error ({errors})")
    config = experiment.configs[0]
    n = len(frame)
    steps = frame["steps"].astype(float)
    summary = {
        "scenario": frame["scenario"].iloc[0], "policy": policy_name,
        "planner": {k: v for k, v in policy.items() if k != "name"},
        "responder": config["responders"][0], "assumed": config["assumed"][0],
        "responders": n_responders, "episodes": n, "errors": errors, "seed": seed,
        "success_rate": float(frame["success"].mean()),
        "success_ci95": tuple(round(x, 4) for x in wilson(int(frame["success"].sum()), n)),
        "mean_steps": float(steps.mean()),
        "steps_sem": float(steps.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0,
        "robs_total": int(frame["robs"].sum()),
        "plan_ms_per_step": float(frame["plan_ms_per_step"].mean()),
        "sims_per_s": None if frame["sims_per_s"].isna().all() else
        float(frame["sims_per_s"].mean()),
    }
    if policy_name == "recommended":
        chosen, params = recommended_config(EpisodeSetup(
            load_scenario(config["scenario"]), tuple(config["assumed"]),
            sensor_range=sensor_range, detection_prob=detection_prob))
        summary["planner"] = {"chosen": chosen, **params}
    if as_json:
        click.echo(json.dumps(summary))
    else:
        label = {"pomcp": "pomcp {strategy}/{rollout}/{rollout_action}/{belief} {sims} sims"
                 .format(**planner),
                 "lookahead": f"lookahead depth {planner['lookahead_depth']}",
                 "recommended": "recommended: " + " ".join(
                     f"{v}" if k == "chosen" else f"{k}={v}"
                     for k, v in summary["planner"].items())}.get(policy_name, policy_name)
        _print_run_table(summary, label)
    if errors:
        sys.exit(1)


def _print_run_table(summary: dict, label: str) -> None:
    from responders import model_label

    lo, hi = summary["success_ci95"]
    table = pd.DataFrame([{
        "scenario": summary["scenario"], "policy": label,
        "responder": model_label(summary["responder"]), "episodes": summary["episodes"],
        "errors": summary["errors"], "success": summary["success_rate"],
        "95% CI": f"{lo:.2f}-{hi:.2f}", "steps": summary["mean_steps"],
        "± sem": summary["steps_sem"], "RObs": summary["robs_total"],
        "plan ms": summary["plan_ms_per_step"]}])
    click.echo(table.to_string(index=False, float_format=lambda x: f"{x:.3f}"))


@main.command("solve")
@click.argument("scenario")
@click.option("--connectivity", type=click.Choice(["4", "8"]), default="4", show_default=True)
@click.option("--responder", default="goal_seeker", show_default=True,
              help="The responders' model (the drone assumes it): a name or a JSON config.")
@click.option("--responders", "n_responders", default=1, show_default=True,
              type=click.IntRange(min=1))
@click.option("--time-budget", "time_budget", default=None,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds: half for the exact search, then certified bounds from searches "
                   "deepened while the rest lasts.")
@click.option("--moves", default=2, show_default=True, type=click.IntRange(0, 6),
              help="How many of the optimal policy's first moves to print.")
@click.option("--json", "as_json", is_flag=True,
              help="Print value, lower, upper, success_prob, seconds, nodes as JSON.")
def solve_cmd(scenario: str, connectivity: str, responder: str, n_responders: int,
              time_budget: float | None, moves: int, as_json: bool) -> None:
    """The optimal expected steps of SCENARIO (a preset or a map file), certified: exact
    expectimax over the drone's exact belief, its responder model as the drone assumes it,
    the sensor of range 0 and the scenario's step limit. Prints the value, the success
    probability, the bounds (equal when solved), the work and the first optimal moves."""
    from airsar_marl import make_scenario
    from planners.exact.solver import BeliefSolver, SolverBudgetError
    from planners.policies.optimal import MAX_SIZE

    try:
        sc = make_scenario(scenario, connectivity=int(connectivity))
        size = sc.tables.n_nodes * len(sc.targets) * sc.max_steps
        if size > MAX_SIZE and time_budget is None:
            raise ValueError(f"scenario {sc.name!r} is too large to solve exactly "
                             f"({sc.tables.n_nodes} nodes x {len(sc.targets)} candidates x "
                             f"{sc.max_steps} steps = {size:,} > {MAX_SIZE:,}); give "
                             "--time-budget for certified bounds")
        models = [_model_spec(responder)] * n_responders
        solver = BeliefSolver(sc, models)
        result = solver.solve(time_budget_s=time_budget)
    except SolverBudgetError as exc:
        raise click.ClickException(str(exc)) from None
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    summary = {"scenario": sc.name, "value": result.value, "lower": result.lower,
               "upper": result.upper, "exact": result.exact,
               "success_prob": result.success_prob, "seconds": round(result.seconds, 3),
               "nodes": result.nodes, "depth": result.depth}
    if as_json:
        click.echo(json.dumps(summary))
        return
    state = "exact" if result.exact else f"bounds from a search {result.depth} moves deep"
    click.echo(f"{sc.name}: E[steps] {result.value:.6f} ({state}: [{result.lower:.6f}, "
               f"{result.upper:.6f}]), P(success) {result.success_prob:.4f}, "
               f"{result.nodes:,} belief nodes, {result.seconds:.1f} s")
    if moves and result.exact:
        click.echo("optimal first moves:")
        tb = sc.tables
        for line in _policy_lines(solver.policy_tree(moves=moves), tb, 1):
            click.echo(line)


def _policy_lines(tree: list, tables, indent: int) -> list[str]:
    """A policy tree as indented lines: the move, then per observation its subtree."""
    lines = []
    for action, branches in tree:
        lines.append("  " * indent + f"move {tables.action_names[action]}")
        for obs, p, below in branches:
            seen = ", ".join("responder at " + str(tables.nodes[n]) if n >= 0 else
                             "responder unseen" for n in obs.responders)
            what = "target found" if obs.target >= 0 else seen
            lines.append("  " * (indent + 1) + f"{p:.3f}: {what}")
            lines += _policy_lines(below, tables, indent + 2)
    return lines


@main.command("play")
@click.option("--scenario", default="small", show_default=True,
              help="A preset (small, large, cross, building, random64) or a map file.")
@click.option("--role", default="responder", show_default=True,
              type=click.Choice(["responder", "drone"]),
              help="What the person plays: responder_0 beside the live drone, or the drone "
                   "against simulated responders.")
@_policy_options
@click.option("--responder", default="goal_seeker", show_default=True,
              help="The simulated responders' model (every responder the person does not "
                   "play): a name, a JSON config or a .json file.")
@click.option("--assumed", default=None,
              help="The drone's assumed model of every responder, the person included: a "
                   "name, a JSON config or a .json file such as airsar fit writes (default: "
                   "--responder).")
@click.option("--responders", "n_responders", default=1, show_default=True,
              type=click.IntRange(min=1), help="Team size, the person included.")
@click.option("--out", default="play.sqlite", show_default=True,
              type=click.Path(dir_okay=False), help="The results store episodes go to.")
@click.option("--experiment", default="play", show_default=True,
              help="The experiment name the episodes are stored under.")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Where to listen; only this machine unless you say otherwise.")
@click.option("--port", default=8765, show_default=True, type=click.IntRange(0, 65535),
              help="The port (0: any free one; the address is printed).")
@click.option("--participant", default=None,
              help="The participant id stored with every episode (default: the page asks).")
@click.option("--condition", default=None, help="A study condition label stored with it.")
@click.option("--seed", default=0, show_default=True, type=int,
              help="Master seed: a person's n-th episode is trial n of a sweep with it.")
@click.option("--step-time-limit", default=30.0, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds a person has for a step; then they stay (recorded as a time-out).")
@click.option("--drone-intent/--no-drone-intent", default=True, show_default=True,
              help="Show a person playing a responder the drone's belief and its next move "
                   "(a study condition; the drone itself is always shown).")
@click.option("--sensor-range", default=0, show_default=True, type=click.IntRange(min=0))
@click.option("--detection-prob", default=1.0, show_default=True,
              type=click.FloatRange(0.0, 1.0, min_open=True))
@click.option("--max-steps", default=None, type=click.IntRange(min=1),
              help="The step limit (default: the scenario's).")
@click.option("--connectivity", type=click.Choice(["4", "8"]), default="4", show_default=True)
@click.option("--no-browser", is_flag=True, help="Print the address but open no browser.")
def play_cmd(scenario: str, role: str, responder: str, assumed: str | None, n_responders: int,
             out: str, experiment: str, host: str, port: int, participant: str | None,
             condition: str | None, seed: int, step_time_limit: float, drone_intent: bool,
             sensor_range: int, detection_prob: float, max_steps: int | None,
             connectivity: str, no_browser: bool, **planner) -> None:
    """Serve a study in the browser: a person plays a responder (or the drone) while the
    drone plans live; every episode goes to --out, finished or abandoned. Several people
    can play at once, each in their own tab. Needs pip install 'airsar-marl[play]'."""
    from evaluation.play.session import PlaySettings

    given = _given("policy_name", "lookahead_depth", *_POMCP_OPTIONS)
    if role == "drone" and given:
        flags = ", ".join("--" + n.replace("_name", "").replace("_", "-") for n in given)
        raise click.UsageError(f"{flags}: the person flies the drone with --role drone")
    try:
        from evaluation.play.server import serve
    except ImportError as exc:
        raise click.ClickException(str(exc)) from None
    try:
        settings = PlaySettings(
            scenario=scenario, connectivity=int(connectivity), role=role,
            policy=_policy_entry(planner) if role == "responder" else {"name": "human"},
            responder=_model_spec(responder),
            assumed=None if assumed is None else _model_spec(assumed),
            n_responders=n_responders, participant=participant, condition=condition,
            seed=seed, experiment=experiment, step_time_limit_s=step_time_limit,
            drone_intent=drone_intent, sensor_range=sensor_range,
            detection_prob=detection_prob, max_steps=max_steps)
        serve(settings, out, host=host, port=port, open_browser=not no_browser)
    except ValueError as exc:  # ExperimentError included: a study that cannot run
        raise click.ClickException(str(exc)) from None


@main.command("fit")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--experiment", default="play", show_default=True,
              help="The experiment the people's episodes are stored under.")
@click.option("--models", default=",".join(("goal_seeker", "noisy_rational", "lazy",
                                            "hesitant", "random_walk")), show_default=True,
              help="Comma-separated models to fit (names, or package.module:Class).")
@click.option("--per-participant", is_flag=True, help="Also fit and rank for each person.")
@click.option("--lapses", is_flag=True,
              help="Also fit each model with lapses: with a fitted rate epsilon, a step "
                   "uniform over staying and the neighbours (model 'lapse').")
@click.option("--criterion", default="aic", show_default=True, type=click.Choice(["aic", "bic"]),
              help="What ranks the models.")
@click.option("--out", default="fitted.json", show_default=True,
              type=click.Path(dir_okay=False),
              help="Where the best model's config goes (--assumed takes it); with "
                   "--per-participant each person's best also goes to OUT with the id "
                   "before the suffix (fitted.P01.json).")
@click.option("--json", "as_json", is_flag=True, help="Print the table as JSON rows.")
def fit_cmd(results: str, experiment: str, models: str, per_participant: bool,
            lapses: bool, criterion: str, out: str, as_json: bool) -> None:
    """Fit responder models to the trajectories people played (airsar play) by maximum
    likelihood and rank them; write the best one's config for the drone to assume."""
    from evaluation.fit_people import fit_people
    from responders import model_label

    names = [m.strip() for m in models.split(",") if m.strip()]
    if not names:
        raise click.BadParameter("name at least one model", param_hint="--models")
    try:
        table, best = fit_people(results, experiment, names, per_participant, criterion,
                                 lapses)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    if as_json:
        click.echo(table.to_json(orient="records"))
    else:
        click.echo(table.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    if "all" not in best:
        raise click.ClickException("no model explains every trajectory (log-likelihood "
                                   "-inf for all); nothing written")
    stem, suffix = os.path.splitext(out)
    written = []
    for scope, config in best.items():
        path = out if scope == "all" else f"{stem}.{scope}{suffix or '.json'}"
        with open(path, "w") as handle:
            json.dump(config, handle, indent=2)
            handle.write("\n")
        written.append(path)
    click.echo(f"best by {criterion.upper()}: {model_label(best['all'])}; wrote "
               f"{', '.join(written)} (use it with --assumed)", err=True)


@main.command("report")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--experiment", default=None, help="Only this experiment of the store.")
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False),
              help="Where to write the tables (Markdown, CSV) and plots (PNG); default: "
                   "RESULTS without its suffix, plus '-report'.")
@click.option("--optimum", is_flag=True,
              help="Also solve every scenario small enough (airsar solve) and give each "
                   "configuration's gap to the optimum.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the tables as one JSON object of record lists.")
def report_cmd(results: str, experiment: str | None, out_dir: str | None, optimum: bool,
               as_json: bool) -> None:
    """Print and write the paper's Table 1 and Table 2 layouts, the robustness matrix and
    plots for the episodes in RESULTS."""
    from evaluation.reports import as_markdown, write_report
    from evaluation.store import ResultsStore

    try:
        with ResultsStore(results) as store:
            frame = store.frame(experiment)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    if frame.empty:
        raise click.ClickException(f"{results}: no finished episodes"
                                   + (f" for experiment {experiment!r}" if experiment else ""))
    target = out_dir or os.path.splitext(results)[0] + "-report"
    tables = write_report(frame, target, optimum=optimum)
    if as_json:
        click.echo(json.dumps({name: json.loads(table.reset_index().to_json(orient="records"))
                               for name, table in tables.items()}))
    else:
        click.echo(as_markdown(tables))
    click.echo(f"(tables and plots written to {target}/)", err=True)


@main.command("replay")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--episode", "key", required=True,
              help="CONFIG_HASH:TRIAL or EXPERIMENT:CONFIG_HASH:TRIAL (columns of the store).")
@click.option("--out", default="episode.gif", show_default=True,
              type=click.Path(dir_okay=False))
def replay_cmd(results: str, key: str, out: str) -> None:
    """Render a stored episode frame by frame (GIF), the drone's belief as a heatmap."""
    from evaluation.replay import replay

    try:
        info = replay(results, key, out)
    except (ValueError, RuntimeError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"{info['episode']}: {info['frames']} frames written to {info['out']}")


@main.command("reproduce")
@click.argument("name", type=click.Choice(["table1", "table2", "large", "robustness",
                                           "building", "random64"]))
@click.option("--quick", is_flag=True, help="Fewer trials, for a first look.")
@click.option("--out", default=None, type=click.Path(dir_okay=False),
              help="The results store (default: NAME.sqlite, or NAME-quick.sqlite).")
@_backend_options(default="local")
def reproduce_cmd(name: str, quick: bool, out: str | None, backend: str,
                  workers: int | None, address: str | None) -> None:
    """Run one of the paper's experiments as shipped, then print its tables. Exits with
    status 1 when an episode ended in error."""
    from evaluation.experiment import Experiment, ExperimentError
    from evaluation.reports import as_markdown, write_report
    from evaluation.store import ResultsStore

    try:
        experiment = Experiment.shipped(name, quick=quick)
        store = ResultsStore(out or f"{experiment.spec.name}.sqlite")
    except (ExperimentError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    with store:
        _run_with_progress(experiment, store, backend, workers, address)
        frame = store.frame(experiment.spec.name)
        errors = _say_errors(store.frame(experiment.spec.name, include_errors=True), store.path)
    tables = write_report(frame, os.path.splitext(store.path)[0] + "-report")
    click.echo(as_markdown(tables))
    if errors:
        sys.exit(1)


@main.command("sweep")
@click.argument("experiment_file", type=click.Path(dir_okay=False))
@click.option("--out", required=True, type=click.Path(dir_okay=False),
              help="The results store (SQLite); a stopped sweep resumes from it.")
@_backend_options(default="local")
@click.option("--assumed", default=None,
              help="Replace the file's assumed models with this one: a name, a JSON config "
                   "or a .json file (e.g. what airsar fit wrote).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON rows.")
def sweep_cmd(experiment_file: str, out: str, backend: str, workers: int | None,
              address: str | None, assumed: str | None, as_json: bool) -> None:
    """Run every episode of EXPERIMENT_FILE (YAML or TOML) not yet in --out. Exits with
    status 1 when an episode ended in error."""
    from evaluation.experiment import Experiment, ExperimentError
    from evaluation.store import ResultsStore

    try:
        overrides = None if assumed is None else {"assumed": [_model_spec(assumed)]}
        experiment = Experiment.load(experiment_file, overrides)
        store = ResultsStore(out)
    except (ExperimentError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    name = experiment.spec.name
    with store:
        counts = _run_with_progress(experiment, store, backend, workers, address)
        every = store.frame(name, include_errors=True)
    click.echo(f"{name}: ran {counts['ok']} episode(s), {counts['error']} error(s), "
               f"{counts['skipped']} already in {out}", err=True)
    summary = summarise(every)
    if as_json:
        click.echo(summary.to_json(orient="records"))
    else:
        click.echo(summary.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    if _say_errors(every, out):
        sys.exit(1)


def _run_with_progress(experiment, store, backend: str, workers: int | None,
                       address: str | None = None) -> dict[str, int]:
    """Run what ``store`` lacks of ``experiment`` under a progress bar with ETA (stderr)."""
    from evaluation.runner import run_experiment

    name = experiment.spec.name
    total = len(experiment.tasks())
    with click.progressbar(length=total, label=f"{name}: {total} episodes", file=sys.stderr,
                           show_eta=True) as bar:
        bar.update(len(store.finished(name)))
        try:
            return run_experiment(experiment, store, backend=backend, workers=workers,
                                  address=address, on_result=lambda row: bar.update(1))
        except ValueError as exc:
            raise click.ClickException(str(exc)) from None


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Per configuration: finished episodes, episodes that ended in error, success rate, mean
    steps (and its standard error), RObs, planning time (metrics over finished episodes)."""
    keys = ["scenario", "policy", "responder", "assumed", "n_responders"]
    columns = [*keys, "episodes", "errors", "success_rate", "mean_steps", "steps_sem",
               "robs_total", "plan_ms_per_step"]
    if frame.empty:
        return pd.DataFrame(columns=columns)
    frame = frame.assign(ok=frame["status"] == "ok", failed=frame["status"] == "error")
    finished = frame[frame["ok"]]
    counts = frame.groupby(keys, sort=True).agg(episodes=("ok", "sum"),
                                                errors=("failed", "sum"))
    metrics = finished.groupby(keys, sort=True).agg(
        success_rate=("success", "mean"), mean_steps=("steps", "mean"),
        steps_sem=("steps", "sem"), robs_total=("robs", "sum"),
        plan_ms_per_step=("plan_ms_per_step", "mean"))
    out = counts.join(metrics).reset_index()
    out["episodes"] = out["episodes"].astype(int)
    out["errors"] = out["errors"].astype(int)
    return out[columns]


def _say_errors(every: pd.DataFrame, out: str | None) -> int:
    """Tell (stderr) how many episodes ended in error and where their tracebacks are; returns
    the count."""
    failed = every[every["status"] == "error"]
    if failed.empty:
        return 0
    if out and out != ":memory:":
        click.echo(f"{len(failed)} episode(s) ended in error (after a retry); their tracebacks "
                   f"are in {out}: rows with status 'error', e.g. "
                   f"ResultsStore({out!r}).frame(include_errors=True)", err=True)
    else:
        click.echo(f"{len(failed)} episode(s) ended in error (after a retry); give --out to "
                   "keep every traceback. The first:\n" + str(failed["error"].iloc[0]),
                   err=True)
    return len(failed)


def _model_spec(text: str) -> object:
    """A model name, a JSON config object, or a ``.json`` file holding one (``airsar fit``
    writes them)."""
    from evaluation.experiment import read_model_file

    text = text.strip()
    if text.startswith("{"):
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"responder config {text!r} is not valid JSON: {exc}") from None
    if text.lower().endswith(".json"):
        return read_model_file(text)
    return text


def _emit(rows: list[dict], as_json: bool, columns: list[str]) -> None:
    """Benchmark rows as one JSON list, or as a table of ``columns``."""
    if as_json:
        click.echo(json.dumps(rows))
        return
    frame = pd.DataFrame(rows, columns=columns)
    for column in columns[1:]:  # numbers with gaps (None) become floats with NaN
        frame[column] = pd.to_numeric(frame[column])
    click.echo(frame.to_string(index=False, na_rep="-", float_format=lambda x: f"{x:,.3f}"))


@main.group()
def bench() -> None:
    """Benchmarks that print medians (speed is measured here, never in tests)."""


@bench.command("maps")
@click.argument("specs", nargs=-1)
@click.option("--repeats", default=5, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_maps(specs: tuple[str, ...], repeats: int, as_json: bool) -> None:
    """Map loading, scenario and graph-table building for SPECS (presets or map files;
    default: every preset)."""
    from evaluation.bench import bench_map

    rows = []
    for spec in specs or tuple(PRESETS):
        try:
            rows.append(bench_map(spec, repeats))
        except (ValueError, MapError) as exc:
            raise click.ClickException(str(exc)) from None
    _emit(rows, as_json, ["case", "nodes", "targets", "load_ms", "scenario_ms", "tables_ms",
                          "tables_mib", "peak_python_mib"])
    if not as_json:
        click.echo(f"(medians of {repeats} runs; scenario includes loading the map)")


@bench.command("responders")
@click.option("--scenario", default="random64", show_default=True)
@click.option("--repeats", default=5, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_responders_cmd(scenario: str, repeats: int, as_json: bool) -> None:
    """Compile time and table size of every responder model on SCENARIO."""
    from evaluation.bench import bench_responders

    try:
        rows = bench_responders(scenario, repeats)
    except (ValueError, MapError) as exc:
        raise click.ClickException(str(exc)) from None
    _emit(rows, as_json, ["case", "modes", "slots", "compile_ms", "tables_mib"])
    if not as_json:
        click.echo(f"(medians of {repeats} runs)")


@bench.command("beliefs")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(min=1))
@click.option("--steps", default=100, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_beliefs_cmd(episodes: int, steps: int, as_json: bool) -> None:
    """One belief update (cF, aF, particles) on random64 with 6 targets, and the recogniser."""
    from evaluation.bench import bench_beliefs

    rows = bench_beliefs(episodes, steps)
    _emit(rows, as_json, ["case", "median_ms", "p90_ms", "updates", "mean_support"])
    if not as_json:
        click.echo("(random64, one candidate per room; random drone, goal-seeker responders)")


@bench.command("planner")
@click.option("--episodes", default=30, show_default=True, type=click.IntRange(min=1),
              help="Episodes per case: a decision's cost follows the belief's size, which "
                   "varies with the episode, so fewer episodes give noisier medians.")
@click.option("--decisions", default=30, show_default=True, type=click.IntRange(min=1),
              help="At most this many decisions per episode are timed.")
@click.option("--no-compile", is_flag=True, help="Skip the cold/warm compile measurement.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_planner_cmd(episodes: int, decisions: int, no_compile: bool, as_json: bool) -> None:
    """POMCP simulations/s and ms per decision (medians), and first-call compile time."""
    from evaluation.bench import bench_planner, compile_times

    rows = bench_planner(episodes, decisions)
    if not no_compile:
        times = compile_times()
        for cache in ("cold", "warm"):
            rows.append({"case": f"first decision, {cache} numba cache",
                         "ms_per_decision": times[cache] * 1000, "decisions": 1})
    _emit(rows, as_json, ["case", "ms_per_decision", "sims_per_s", "ns_per_step",
                          "steps_per_sim", "decisions", "tree_mib"])
    if not as_json:
        click.echo("(medians over every timed decision; a decision includes the belief "
                   "update; ns_per_step: decision time per simulated step, tree and rollout)")


@bench.command("pomdp-py")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_pomdp_py_cmd(episodes: int, as_json: bool) -> None:
    """Our POMCP beside pomdp_py's on the same model (small, 1000 simulations, depth 14);
    needs pip install 'airsar-marl[compare]'."""
    from evaluation.bench import bench_pomdp_py

    try:
        rows = bench_pomdp_py(episodes)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    _emit(rows, as_json, ["case", "ms_per_decision", "sims_per_s", "decisions", "speedup"])


@bench.command("play")
@click.option("--episodes", default=5, show_default=True, type=click.IntRange(min=1),
              help="Episodes per case, played by a scripted person who stays.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_play_cmd(episodes: int, as_json: bool) -> None:
    """What a person waits for in airsar play: a move sent to the next step shown (the
    drone's next decision and the stored row included), on a real local server."""
    from evaluation.bench import bench_play

    try:
        rows = bench_play(episodes)
    except ImportError as exc:
        raise click.ClickException(str(exc)) from None
    _emit(rows, as_json, ["case", "steps", "median_ms", "p90_ms", "max_ms"])


@bench.command("solver")
@click.option("--case", "cases", multiple=True,
              help="Only this case (repeatable); default: every case.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_solver_cmd(cases: tuple[str, ...], as_json: bool) -> None:
    """The exact solver on small: 4-connected with the goal seeker's p_still 0.5, 0 and 0.8
    (5 minutes each at most), 8-connected (10 minutes): value, bounds, nodes, seconds."""
    from evaluation.bench import SOLVER_CASES, bench_solver

    known = [c[0] for c in SOLVER_CASES]
    unknown = [c for c in cases if c not in known]
    if unknown:
        raise click.BadParameter(f"unknown case {unknown[0]!r}; cases: {'; '.join(known)}",
                                 param_hint="--case")
    rows = bench_solver(list(cases) or None)
    _emit(rows, as_json, ["case", "value", "lower", "upper", "gap", "success_prob", "nodes",
                          "seconds", "budget_s"])


@bench.command("sweep")
@click.option("--episodes", default=200, show_default=True, type=click.IntRange(min=2))
@click.option("--sims", default=1000, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON list of objects.")
def bench_sweep_cmd(episodes: int, sims: int, as_json: bool) -> None:
    """Episodes/s of a fixed sweep with 1 and with 2 local workers, and the speed-up."""
    from evaluation.bench import bench_sweep

    _emit(bench_sweep(episodes, sims), as_json,
          ["case", "episodes", "seconds", "episodes_per_s", "speedup"])


if __name__ == "__main__":
    main()
