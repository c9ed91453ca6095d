"""``airsar run``, ``airsar sweep`` and ``airsar reproduce``: episodes at scale, stored as they
finish, with a progress bar, and their summaries."""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Callable, Iterator

import click
import pandas as pd

from airsar_marl import DEFAULT_SENSOR, Sensor
from airsar_marl.hazards import NO_HAZARDS
from evaluation import INTERRUPTED_STATUS
from evaluation.cli.options import (
    as_flag_errors,
    backend_options,
    connectivity_option,
    echo_frame,
    fleet_options,
    fleet_policy,
    hazards_option,
    json_option,
    model_spec,
    policy_entry,
    policy_options,
    responder_option,
    responders_count_option,
    scenario_option,
    seed_option,
    sensor_options,
    store_option,
)
from evaluation.results.store import ResultsStore
from evaluation.results.summary import HARM_COLUMNS, printable, run_summary, summarise
from evaluation.specification.experiment import (
    SHIPPED,
    EpisodeTask,
    Experiment,
    ExperimentError,
)
from evaluation.specification.scenarios import scenario_entry


@click.command("run")
@scenario_option()
@policy_options
@responder_option()
@click.option("--assumed", default=None,
              help="The drone's assumed model: a name, a JSON config or a .json file "
                   "(default: the true one).")
@responders_count_option()
@click.option("--episodes", default=100, show_default=True, type=click.IntRange(min=1))
@seed_option()
@sensor_options
@fleet_options
@hazards_option()
@connectivity_option()
@backend_options(default=None)
@store_option(what="Store the episodes in this results store (resumable).")
@click.option("--name", "out_name", default=None,
              help="The experiment name in --out (default: run).")
@json_option("Print one JSON summary object.")
def run_cmd(responder: str, assumed: str | None, n_responders: int, episodes: int, seed: int,
            sensor_range: int, detection_prob: float, sensor: dict, fleet: dict,
            hazards: str, connectivity: str, backend: str | None,
            workers: int | None, address: str | None, out: str | None, out_name: str | None,
            as_json: bool, scenario: str, **planner) -> None:
    """Evaluate one drone policy against one responder model.

    With no policy named, the recommended configuration for the scenario's size runs (see
    the documentation's recommended drone); POMCP options (--sims ... --time-budget-ms) ask
    for POMCP, with the paper's configuration where they are silent, and --lookahead-depth for
    the lookahead. Episodes run serially by default, on local processes (--workers) or on Ray
    (--backend ray); with --out they are stored (and resumed) like a sweep's. With --drones
    a fleet flies (coordinated by default: see --fleet). Exits with status 1 when an episode
    ended in error."""
    policy = fleet_policy(fleet, policy_entry(planner, scenario))
    try:
        true_spec = model_spec(responder)
        experiment = Experiment.from_dict({
            "name": out_name or "run", "seed": seed, "trials": episodes,
            "scenarios": [scenario_entry(scenario, connectivity=int(connectivity))],
            "responders": [[true_spec] * n_responders],
            "assumed": [True if assumed is None else model_spec(assumed)],
            "policies": [policy], "sensor_range": sensor_range,
            "detection_prob": detection_prob, **({"sensor": sensor} if sensor else {}),
            **({} if hazards == NO_HAZARDS else {"hazards": hazards}), **fleet["fields"]},
            source="airsar run", base_dir=".")
        store = ResultsStore(out or ":memory:")
    except ExperimentError as exc:  # (what the options asked for: named by the options)
        raise as_flag_errors(exc) from None
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    if backend is None:
        backend = "local" if workers and workers > 1 else "serial"
    tasks = experiment.tasks()

    def print_summary(interrupted: bool = False) -> int:
        return _summarise_run(store, tasks, seed, as_json, out, interrupted)

    with store, says_what_it_kept(tasks, store, then=lambda: print_summary(True)):
        train_missing(experiment)
        run_with_progress(tasks, store, backend, workers, address)
        errors = print_summary()
    if errors:
        sys.exit(1)


def _summarise_run(store: ResultsStore, tasks: list[EpisodeTask], seed: int, as_json: bool,
                   out: str | None, interrupted: bool) -> int:
    """Print the summary of the run's finished episodes (an interrupted run's too); returns
    how many ended in error."""
    first = tasks[0]  # one configuration; --out may hold other runs too
    every = store.frame(first.experiment, include_errors=True)
    every = every[every["config_hash"] == first.config_hash]
    errors = say_errors(every, out)
    if (every["status"] == "ok").sum() == 0:
        if not interrupted:
            raise click.ClickException(f"every episode ended in error ({errors})")
        return errors
    summary = run_summary(every, first.config, seed)
    if as_json:
        click.echo(json.dumps(summary))
    else:
        _print_run_table(summary)
    return errors


def _print_run_table(summary: dict) -> None:
    from responders import model_label

    row = {"id": summary["id"], "scenario": summary["scenario"], "policy": summary["label"],
           "responder": model_label(summary["responder"]),
           "assumed": model_label(summary["assumed"]),
           **{key: summary[key] for key in ("episodes", "errors", "success_rate",
                                            "success_ci95", "mean_steps", "steps_sem",
                                            "robs_total", "plan_ms_per_step")},
           **{key: summary[key] for key in HARM_COLUMNS if key in summary},
           **{key: summary[key] for key in ("drones", "share") if key in summary}}
    click.echo(printable(pd.DataFrame([row])).to_string(
        index=False, na_rep="-", float_format=lambda x: f"{x:.3f}"))


@click.command("sweep")
@click.argument("experiment_file", type=click.Path(dir_okay=False))
@store_option(required=True, what="The results store (SQLite); a stopped sweep resumes from "
                                  "it.")
@backend_options(default="local")
@click.option("--assumed", default=None,
              help="Replace the file's assumed models with this one: a name, a JSON config "
                   "or a .json file (e.g. what airsar fit wrote).")
@json_option("Print the summary as JSON rows.")
def sweep_cmd(experiment_file: str, out: str, backend: str, workers: int | None,
              address: str | None, assumed: str | None, as_json: bool) -> None:
    """Run every episode of EXPERIMENT_FILE (YAML or TOML) not yet in --out. Exits with
    status 1 when an episode ended in error."""
    try:
        overrides = None if assumed is None else {"assumed": [model_spec(assumed)]}
        experiment = Experiment.load(experiment_file, overrides)
        store = ResultsStore(out)
        experiment = experiment.with_models_dir(models_dir(store.path, experiment))
    except (ExperimentError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    name, tasks = experiment.spec.name, experiment.tasks()
    with store, says_what_it_kept(tasks, store):
        train_missing(experiment)
        counts = run_with_progress(tasks, store, backend, workers, address)
        every = store.frame(name, include_errors=True)
    click.echo(f"{name}: ran {counts['ok']} episode(s), {counts['error']} error(s), "
               f"{counts['skipped']} already in {out}", err=True)
    summary = summarise(every)
    if as_json:
        echo_frame(summary, as_json)
    else:
        echo_frame(printable(summary), as_json)
    if say_errors(every, out):
        sys.exit(1)


@click.command("reproduce")
@click.argument("name", type=click.Choice(list(SHIPPED)))
@click.option("--quick", is_flag=True, help="Fewer trials, for a first look.")
@store_option(what="The results store (default: NAME.sqlite, or NAME-quick.sqlite).")
@backend_options(default="local")
@sensor_options
def reproduce_cmd(name: str, quick: bool, out: str | None, backend: str,
                  workers: int | None, address: str | None, sensor_range: int,
                  detection_prob: float, sensor: dict) -> None:
    """Run one of the shipped experiments (the paper's, and building/random64 with POMCP,
    lookahead, sweep and oracle side by side), then print its tables. A sensor given
    (--sensor los --sensor-range 8 ...) replaces the experiment's, and its label joins the
    experiment's name (maps-los8-d0.9-c2), so its results keep apart. Exits with status 1
    when an episode ended in error."""
    from evaluation.results.reports import as_markdown, write_report

    given = Sensor(range=sensor_range, detection_prob=detection_prob, **sensor)
    try:
        experiment = Experiment.shipped(name, quick=quick,
                                        sensor=None if given == DEFAULT_SENSOR else given)
        store = ResultsStore(out or f"{experiment.spec.name}.sqlite")
        experiment = experiment.with_models_dir(models_dir(store.path, experiment))
    except (ExperimentError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    tasks = experiment.tasks()
    with store, says_what_it_kept(tasks, store):
        train_missing(experiment)
        run_with_progress(tasks, store, backend, workers, address)
        frame = store.frame(experiment.spec.name)
        errors = say_errors(store.frame(experiment.spec.name, include_errors=True), store.path)
    tables = write_report(frame, os.path.splitext(store.path)[0] + "-report",
                          optimum=experiment.spec.optimum)
    click.echo(as_markdown(tables))
    if errors:
        sys.exit(1)


def train_missing(experiment: Experiment) -> None:
    """Train the learned drones ``experiment`` trains and does not have yet, saying so on
    stderr."""
    if not experiment.trainings():
        return
    from evaluation.learning.training import train_experiment_drones

    try:
        train_experiment_drones(experiment, progress=True,
                                say=lambda line: click.echo(line, err=True))
    except (ValueError, ImportError) as exc:
        raise click.ClickException(str(exc)) from None


def run_with_progress(tasks: list[EpisodeTask], store: ResultsStore, backend: str,
                      workers: int | None, address: str | None = None) -> dict[str, int]:
    """Run what ``store`` lacks of ``tasks`` (one experiment's) under a progress bar with
    ETA (stderr)."""
    from evaluation.running.runner import finished_tasks, run_tasks

    name, total = tasks[0].experiment, len(tasks)
    before = len(finished_tasks(tasks, store))
    if before:
        click.echo(f"{name}: {before} of {total} episodes already in {store.path}, "
                   f"{total - before} to run", err=True)
    with click.progressbar(length=total, label=f"{name}: {total} episodes", file=sys.stderr,
                           show_eta=True) as bar:
        bar.update(before)
        try:
            return run_tasks(tasks, store, backend=backend, workers=workers, address=address,
                             on_result=lambda row: bar.update(1))
        except ValueError as exc:
            raise click.ClickException(str(exc)) from None


@contextlib.contextmanager
def says_what_it_kept(tasks: list[EpisodeTask], store: ResultsStore,
                      then: Callable[[], object] | None = None) -> Iterator[None]:
    """An interrupt (Ctrl-C, SIGTERM) inside ends the command with a line saying how many
    of ``tasks`` (one experiment's episodes) finished and how to resume, after ``then``
    (e.g. the summary of those episodes), and the interrupt's exit status."""
    try:
        yield
    except KeyboardInterrupt:
        from evaluation.running.runner import finished_tasks

        name, total = tasks[0].experiment, len(tasks)
        kept = len(finished_tasks(tasks, store))
        if then is not None and kept:
            then()
        if store.path == ":memory:":
            where = ("nothing was stored: give --out FILE to keep the episodes and resume "
                     "from them")
        else:
            where = f"they are in {store.path}, and the same command resumes from there"
        click.echo(f"\ninterrupted: {kept} of {total} episodes of {name} finished; {where}",
                   err=True)
        sys.exit(INTERRUPTED_STATUS)


def models_dir(store_path: str, experiment: Experiment) -> str:
    """Where an experiment's trained drones are kept: beside its store (``NAME-models``
    for ``NAME.sqlite``)."""
    if store_path == ":memory:":
        return f"{experiment.spec.name}-models"
    return os.path.splitext(store_path)[0] + "-models"


def say_errors(every: pd.DataFrame, out: str | None) -> int:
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
