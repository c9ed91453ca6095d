"""``airsar play`` and ``airsar fit``: people in the loop, and the models that explain them."""

from __future__ import annotations

import json
import os

import click

from evaluation.cli.options import (
    as_flag_errors,
    connectivity_option,
    default_of,
    echo_frame,
    flags,
    given,
    hazards_option,
    json_option,
    model_spec,
    option_owners,
    policy_entry,
    policy_options,
    responder_option,
    responders_count_option,
    scenario_option,
    seed_option,
    sensor_options,
    store_option,
    writable_file,
)
from evaluation.people.fitting import CRITERIA, DEFAULT_MODELS
from evaluation.people.protocol import DEFAULT_HOST, DEFAULT_PORT
from evaluation.people.session import ROLES, PlaySettings
from evaluation.specification.experiment import MAX_DRONES, ExperimentError


def _play(name: str):  # PlaySettings' default of ``name``
    return default_of(PlaySettings, name)


@click.command("play")
@scenario_option(_play("scenario"))
@click.option("--role", default=_play("role"), show_default=True, type=click.Choice(ROLES),
              help="What the person plays: responder_0 beside the live drone, or the drone "
                   "against simulated responders.")
@policy_options
@responder_option("The simulated responders' model (every responder the person does not "
                  "play): a name, a JSON config or a .json file.")
@click.option("--assumed", default=None,
              help="The drone's assumed model of every responder, the person included: a "
                   "name, a JSON config or a .json file such as airsar fit writes (default: "
                   "--responder).")
@responders_count_option("Team size, the person included.")
@store_option(default="play.sqlite", what="The results store episodes go to.")
@click.option("--experiment", default=_play("experiment"), show_default=True,
              help="The experiment name the episodes are stored under.")
@click.option("--host", default=DEFAULT_HOST, show_default=True,
              help="Where to listen; only this machine unless you say otherwise.")
@click.option("--port", default=DEFAULT_PORT, show_default=True, type=click.IntRange(0, 65535),
              help="The port (0: any free one; the address is printed).")
@click.option("--participant", default=None,
              help="The participant id stored with every episode (default: the page asks).")
@click.option("--condition", default=None, help="A study condition label stored with it.")
@seed_option("Master seed: a person's n-th episode is trial n of a sweep with it.")
@click.option("--step-time-limit", default=_play("step_time_limit_s"), show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds a person has for a step; then they stay (recorded as a time-out).")
@click.option("--drone-intent/--no-drone-intent", default=_play("drone_intent"),
              show_default=True,
              help="Show the person the drones' belief and their next moves, playing a "
                   "responder or flying one drone of a fleet (a study condition; the drones "
                   "themselves are always shown).")
@sensor_options
@hazards_option()
@click.option("--max-steps", default=None, type=click.IntRange(min=1),
              help="The step limit (default: the scenario's).")
@connectivity_option()
@click.option("--drones", default=_play("drones"), show_default=True,
              type=click.IntRange(min=1, max=MAX_DRONES),
              help="The drones: above 1, a coordinated fleet sharing every sighting, each "
                   "drone flying --policy on its part; with --role drone the person flies "
                   "drone_0 and the fleet the others.")
@click.option("--no-browser", is_flag=True, help="Print the address but open no browser.")
def play_cmd(scenario: str, role: str, responder: str, assumed: str | None, n_responders: int,
             out: str, experiment: str, host: str, port: int, participant: str | None,
             condition: str | None, seed: int, step_time_limit: float, drone_intent: bool,
             sensor_range: int, detection_prob: float, sensor: dict, hazards: str,
             max_steps: int | None, connectivity: str, drones: int, no_browser: bool,
             **planner) -> None:
    """Serve a study in the browser: a person plays a responder (or the drone) while the
    drone plans live (or a fleet of drones, --drones); every episode goes to --out, finished
    or abandoned. Several people can play at once, each in their own tab. Needs pip install
    'airsar-marl[play]'."""
    named = given("policy_name", *option_owners())
    if role == "drone" and named and drones == 1:
        raise click.UsageError(f"{flags(named)}: the person flies the drone with --role drone "
                               "(with --drones 2 or more, the other drones fly the policy)")
    try:
        from evaluation.people.server import serve
    except ImportError as exc:
        raise click.ClickException(str(exc)) from None
    try:
        settings = PlaySettings(
            scenario=scenario, connectivity=int(connectivity), role=role,
            policy=policy_entry(planner, scenario) if role == "responder" or drones > 1
            else {"name": "human"},
            responder=model_spec(responder),
            assumed=None if assumed is None else model_spec(assumed),
            n_responders=n_responders, participant=participant, condition=condition,
            seed=seed, experiment=experiment, step_time_limit_s=step_time_limit,
            drone_intent=drone_intent, sensor_range=sensor_range, hazards=hazards,
            detection_prob=detection_prob, sensor=sensor, max_steps=max_steps,
            drones=drones)
        serve(settings, out, host=host, port=port, open_browser=not no_browser)
    except ExperimentError as exc:  # (what the options asked for: named by the options)
        raise as_flag_errors(exc) from None
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None


@click.command("fit")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--experiment", default=_play("experiment"), show_default=True,
              help="The experiment the people's episodes are stored under.")
@click.option("--models", default=",".join(DEFAULT_MODELS), show_default=True,
              help="Comma-separated models to fit (names, or package.module:Class).")
@click.option("--per-participant", is_flag=True, help="Also fit and rank for each person.")
@click.option("--lapses", is_flag=True,
              help="Also fit each model with lapses: with a fitted rate epsilon, a step "
                   "uniform over staying and the neighbours (model 'lapse').")
@click.option("--criterion", default=CRITERIA[0], show_default=True,
              type=click.Choice(CRITERIA), help="What ranks the models.")
@click.option("--out", default="fitted.json", show_default=True,
              type=click.Path(dir_okay=False), callback=writable_file,
              help="Where the best model's config goes (--assumed takes it); with "
                   "--per-participant each person's best also goes to OUT with the id "
                   "before the suffix (fitted.P01.json).")
@json_option("Print the table as JSON rows.")
def fit_cmd(results: str, experiment: str, models: str, per_participant: bool,
            lapses: bool, criterion: str, out: str, as_json: bool) -> None:
    """Fit responder models to the trajectories people played (airsar play) by maximum
    likelihood and rank them; write the best one's config for the drone to assume."""
    from evaluation.people.fitting import fit_people
    from responders import model_label

    names = [m.strip() for m in models.split(",") if m.strip()]
    if not names:
        raise click.BadParameter("name at least one model", param_hint="--models")
    try:
        table, best = fit_people(results, experiment, names, per_participant, criterion,
                                 lapses)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    echo_frame(table, as_json, digits=2)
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
