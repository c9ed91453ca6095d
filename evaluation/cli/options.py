"""Options shared by the ``airsar`` commands, declared once, with defaults and choices read
from the configs that define them (each drone policy's ``Config``, the sensor, the episode
setup), so a default lives in one place."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click
import pandas as pd

from airsar_marl import (
    CONNECTIVITIES,
    PRESETS,
    SENSOR_KINDS,
    SHARE_MODES,
    Sensor,
    resolve_scenario,
)
from airsar_marl.hazards import NO_HAZARDS, parse_hazards
from airsar_marl.sensor import parse_falloff
from evaluation.running.runner import BACKENDS
from evaluation.specification.experiment import MAX_DRONES, ExperimentError
from planners import POLICIES
from planners.fleet import FLEETS, IndependentDrones
from planners.fleet.registry import DEFAULT_DRONES, DEFAULT_FLEET, fleet_entry
from planners.policies.registry import DEFAULT_POLICY
from planners.policy_config import CommandParameter
from responders import DEFAULT_MODEL

F = TypeVar("F", bound=Callable[..., Any])


def default_of(cls: type, name: str) -> Any:
    """The default of field or keyword parameter ``name`` of a dataclass or a class."""
    if dataclasses.is_dataclass(cls):
        for f in dataclasses.fields(cls):
            if f.name == name:
                if f.default is not dataclasses.MISSING:
                    return f.default
                return f.default_factory()  # type: ignore[misc]
    return inspect.signature(cls.__init__).parameters[name].default


def apply(command: F, options: Sequence[Callable[[F], F]]) -> F:
    """Decorate ``command`` with ``options`` in the order they are listed (as in --help)."""
    for option in reversed(options):
        command = option(command)
    return command


# -- single options ---------------------------------------------------------------------------
def json_option(what: str = "Print one JSON object.") -> Callable[[F], F]:
    return click.option("--json", "as_json", is_flag=True, help=what)


def scenario_option(default: str = "small") -> Callable[[F], F]:
    return click.option("--scenario", default=default, show_default=True,
                        callback=known_scenario,
                        help=f"A preset ({', '.join(PRESETS)}) or a map file (.map MovingAI, "
                             "anything else ASCII).")


def known_scenario(ctx: click.Context, param: click.Parameter, value: str) -> str:
    """Refuse, as a bad value of its option, a scenario that is neither a preset nor a map
    file (what is wrong inside a map file is said when it is read)."""
    try:
        resolve_scenario(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx, param) from None
    return value


#: the options of ``run`` and ``play`` by the experiment fields they fill
FLAGS_OF_FIELDS = {"responders": "--responder", "assumed": "--assumed",
                   "scenarios": "--scenario", "policies": "--policy",
                   "sensor_range": "--sensor-range", "detection_prob": "--detection-prob",
                   "sensor": "--sensor",
                   "hazards": "--hazards", "drones": "--drones", "share": "--share",
                   "trials": "--episodes", "seed": "--seed", "max_steps": "--max-steps"}


def as_flag_errors(exc: ExperimentError) -> click.UsageError:
    """An experiment's problems as the options that caused them: ``responders[0][0] =
    'goal_seker': ...`` becomes ``--responder 'goal_seker': ...`` (a usage error, exit 2)."""
    lines = []
    for problem in exc.problems:
        field = re.match(r"(\w+)(\[\d+\])*( = )?", problem)
        flag = FLAGS_OF_FIELDS.get(field.group(1)) if field else None
        lines.append(f"{flag} {problem[field.end():]}" if flag else problem)
    if len(lines) == 1:
        return click.UsageError(lines[0])
    return click.UsageError(f"{len(lines)} problems:\n" +
                            "\n".join(f"  - {line}" for line in lines))


def connectivity_option() -> Callable[[F], F]:
    return click.option("--connectivity", type=click.Choice([str(c) for c in CONNECTIVITIES]),
                        default=str(CONNECTIVITIES[0]), show_default=True,
                        help="Grid moves: 4 (N, E, S, W) or 8 (diagonals too).")


def seed_option(what: str = "Master seed: episode e has the seed of trial e of a sweep with "
                            "it.") -> Callable[[F], F]:
    return click.option("--seed", default=0, show_default=True, type=int, help=what)


def responders_count_option(what: str = "Team size.") -> Callable[[F], F]:
    return click.option("--responders", "n_responders", default=1, show_default=True,
                        type=click.IntRange(min=1), help=what)


def fleet_options(command: F) -> F:
    """A fleet's options: ``--drones`` (1: the lone drone), ``--share`` and ``--fleet``,
    folded into one keyword, ``fleet``: the experiment fields they set (``drones``,
    ``share``; empty for one drone and no ``--fleet``), and the fleet policy's name (None:
    the drone policy alone, or the default fleet for several drones)."""
    @functools.wraps(command)
    def folded(*args: Any, n_drones: int, share: str, fleet_name: str | None,
               **kwargs: Any) -> Any:
        fields = {"drones": [n_drones], "share": share} \
            if n_drones > 1 or fleet_name is not None or share != "all" else {}
        lone = None if n_drones == 1 else DEFAULT_FLEET if share == "all" else \
            IndependentDrones.name  # (drones that share nothing cannot divide a belief)
        name = fleet_name or lone
        return command(*args, fleet={"fields": fields, "name": name}, **kwargs)

    return apply(folded, [
        click.option("--drones", "n_drones", default=1, show_default=True,
                     type=click.IntRange(min=1, max=MAX_DRONES),
                     help="How many drones fly (drone_0, drone_1, ...)."),
        click.option("--share", type=click.Choice(SHARE_MODES), default=SHARE_MODES[0],
                     show_default=True,
                     help="What the drones share: all (every sighting, one belief) or none "
                          "(each its own)."),
        click.option("--fleet", "fleet_name", type=click.Choice(list(FLEETS)), default=None,
                     help="How a fleet decides: coordinated (the default for several "
                          "drones that share all: the candidates split among them, each "
                          "drone flying --policy on its part; watch where --policy is not "
                          "given), independent (each flies --policy as if alone; the "
                          "default under --share none) or partitioned_sweep (each sweeps "
                          "its part; no --policy)."),
    ])


def fleet_policy(fleet: dict[str, Any], policy: dict[str, Any]) -> dict[str, Any]:
    """The policy entry a run flies: the drone policy's ``policy``, or the fleet policy
    :func:`fleet_options` names flying it (its own default drone where ``--policy`` was not
    given)."""
    name = fleet["name"]
    default = policy == {"name": DEFAULT_POLICY}
    if name is None:
        return policy
    if name not in DEFAULT_DRONES:
        if not default:
            raise click.UsageError(f"--fleet {name} flies its own drones: give no --policy "
                                   "with it")
        return fleet_entry(name)
    return fleet_entry(name, None if default else policy)


def sensor_options(command: F) -> F:
    """The sensor's options, with its defaults: ``--sensor-range`` and ``--detection-prob``
    as the command's keywords of those names, and the camera's (``--sensor``, ``--falloff``,
    ``--confirm-range``, ``--confirm-prob``) folded into one keyword, ``sensor``: the
    :class:`~airsar_marl.sensor.Sensor` fields they set apart from the defaults (an
    experiment's ``sensor:``)."""
    @functools.wraps(command)
    def folded(*args: Any, sensor_kind: str, falloff: str, confirm_range: int | None,
               confirm_prob: float | None, **kwargs: Any) -> Any:
        kind_of, scale = parse_falloff(falloff)
        try:
            sensor = Sensor(kind=sensor_kind, falloff=kind_of, falloff_scale=scale,
                            confirm_range=confirm_range, confirm_prob=confirm_prob)
        except ValueError as exc:
            raise click.UsageError(str(exc)) from None
        return command(*args, sensor=sensor.other_fields(), **kwargs)

    return apply(folded, [
        click.option("--sensor", "sensor_kind", type=click.Choice(SENSOR_KINDS),
                     default=default_of(Sensor, "kind"), show_default=True,
                     help="How the drone senses: hops (every node within --sensor-range "
                          "hops) or los (a camera: the cells of a grid map within "
                          "--sensor-range cells in line of sight)."),
        click.option("--sensor-range", default=default_of(Sensor, "range"),
                     show_default=True, type=click.IntRange(min=0),
                     help="The drone sees within this many hops, or cells for --sensor los "
                          "(0: its own node)."),
        click.option("--detection-prob", default=default_of(Sensor, "detection_prob"),
                     show_default=True, type=click.FloatRange(0.0, 1.0, min_open=True),
                     help="Probability that the drone sees a responder in view (at distance "
                          "0, with --falloff)."),
        click.option("--falloff", default=default_of(Sensor, "falloff"), show_default=True,
                     callback=known_falloff,
                     help="How detection falls with distance: constant, linear:SCALE (to 0 "
                          "at SCALE) or exponential:SCALE (by e every SCALE)."),
        click.option("--confirm-range", type=click.IntRange(min=0), default=None,
                     help="How far the survivor is confirmed (default: --sensor-range)."),
        click.option("--confirm-prob", type=click.FloatRange(0.0, 1.0, min_open=True),
                     default=None,
                     help="Probability that the survivor in its range is confirmed (default: "
                          "--detection-prob)."),
    ])


def known_falloff(ctx: click.Context, param: click.Parameter, value: str) -> str:
    try:
        parse_falloff(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx, param) from None
    return value


def hazards_option() -> Callable[[F], F]:
    """``--hazards``: the hazard layer (:func:`airsar_marl.hazards.parse_hazards`)."""
    return click.option(
        "--hazards", default=NO_HAZARDS, show_default=True, callback=known_hazards,
        help="Hazards the responders cannot see and the drone senses: none, default (the "
             "scenario's), uniform:DENSITY, clusters:DENSITY[:COUNT[:RADIUS]], or a .json "
             "file of [node, prior] pairs.")


def known_hazards(ctx: click.Context, param: click.Parameter, value: str) -> str:
    """Refuse, as a bad value of its option, a hazard spec that does not read."""
    try:
        parse_hazards(value, "any")
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx, param) from None
    return value


def writable_file(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    """Refuse, before any work, an output file that cannot be written (its folder missing or
    read-only, or a folder in its place)."""
    if value is None or value == ":memory:":
        return value
    path = Path(value)
    if path.is_dir():
        raise click.BadParameter(f"{value} is a folder, not a file", ctx, param)
    _check_folder(path.parent, value, ctx, param)
    existed = path.exists()
    try:  # what the file system says, whatever the permission bits claim (root, /proc)
        with open(path, "a"):
            pass
    except OSError as exc:
        raise click.BadParameter(f"cannot write {value}: {exc.strerror}", ctx, param) from None
    if not existed:
        path.unlink()
    return value


def writable_folder(ctx: click.Context, param: click.Parameter, value: str | None
                    ) -> str | None:
    """Refuse, before any work, an output folder that cannot be made or written; a folder
    that is not there yet is left to the command to make once its input has been checked."""
    if value is None:
        return value
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise click.BadParameter(f"{value} is a file, not a folder", ctx, param)
    if not path.is_dir():
        _check_folder(_nearest_existing(path), value, ctx, param)
        return value
    _check_folder(path, value, ctx, param)
    try:
        probe = path / ".airsar-write-check"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise click.BadParameter(f"cannot write into {value}: {exc.strerror}", ctx,
                                 param) from None
    return value


def _nearest_existing(path: Path) -> Path:
    """The nearest of ``path``'s parents that exists (a folder made later goes there)."""
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path(path.anchor)


def _check_folder(folder: Path, value: str, ctx: click.Context,
                  param: click.Parameter) -> None:
    if not folder.is_dir():
        raise click.BadParameter(f"cannot write {value}: the folder {folder} does not exist",
                                 ctx, param)
    if not os.access(folder, os.W_OK):
        raise click.BadParameter(f"cannot write {value}: the folder {folder} is read-only",
                                 ctx, param)


def store_option(*, default: str | None = None, required: bool = False,
                 what: str = "The results store (SQLite); a stopped run resumes from it."
                 ) -> Callable[[F], F]:
    """``--out``, the results store episodes are written to."""
    return click.option("--out", default=default, required=required,
                        show_default=default is not None, type=click.Path(dir_okay=False),
                        callback=writable_file, help=what)


def backend_options(default: str | None) -> Callable[[F], F]:
    """``--backend``, ``--workers`` and ``--address``, the same on every command that runs
    episodes."""
    def wrap(command: F) -> F:
        return apply(command, [
            click.option("--backend", default=default, show_default=default is not None,
                         type=click.Choice(list(BACKENDS)),
                         help="Where episodes run" + ("" if default else
                                                      " (default: serial, or local with "
                                                      "--workers)") + "."),
            click.option("--workers", default=None, type=click.IntRange(min=1),
                         help="Local processes, or CPUs of a local Ray (default: one per "
                              "core)."),
            click.option("--address", default=None,
                         help="With --backend ray: the address of an existing Ray cluster."),
        ])
    return wrap


# -- the drone policy -------------------------------------------------------------------------
def policy_command_parameters() -> dict[str, dict[str, CommandParameter]]:
    """Each policy known now, with its command-line parameters by their option's destination
    (the flag without its dashes): what its ``Config`` declares with ``command_option``."""
    return {name: {p.option.flag_of(p.name).removeprefix("--").replace("-", "_"): p
                   for p in POLICIES.get_class(name).Config.command_parameters()}
            for name in POLICIES}


def option_owners() -> dict[str, str]:
    """Each policy option's destination -> the first policy that declares it (the one its
    flag asks for when --policy is not given)."""
    owners: dict[str, str] = {}
    for name, parameters in policy_command_parameters().items():
        for dest in parameters:
            owners.setdefault(dest, name)
    return owners


def _policy_option(dest: str, parameter: CommandParameter) -> Callable[[F], F]:
    """The click option a policy's parameter declares: its type, range or choices from the
    declaration and the field's type, its default the field's (none where the scenario's
    decides it)."""
    option = parameter.option
    bounds = {"min": option.minimum, "max": option.maximum, "min_open": option.min_open,
              "max_open": option.max_open}
    if option.choices:
        kind: Any = click.Choice(list(option.choices))
    elif option.folder:
        kind = click.Path(file_okay=False, resolve_path=True)
    elif parameter.kind is int:
        kind = click.IntRange(**bounds)
    elif parameter.kind is float:
        kind = click.FloatRange(**bounds)
    else:
        kind = click.BOOL if parameter.kind is bool else str
    default = None if option.scenario_default else parameter.default
    return click.option(option.flag_of(parameter.name), dest, default=default,
                        show_default=default is not None, type=kind, help=option.help)


#: what ``--policy`` takes
POLICY_OPTION = click.option(
    "--policy", "policy_name", default=DEFAULT_POLICY, show_default=True,
    help="The drone policy: recommended (the strongest configuration measured for the "
         "scenario), pomcp (the paper's configuration unless its options say otherwise), "
         "lookahead, watch, learned (a trained drone, --model), a baseline (sweep, greedy, "
         "follow, and the privileged oracle and informed, told the target or the responders' "
         "cells), optimal, a registered policy of your own or a package.module:Class "
         "reference; or a JSON policy entry with its parameters ('{\"name\": \"watch\", "
         "\"route_cells\": 8}'). A policy's options without --policy run that policy.")


def policy_options(command: F) -> F:
    """``--policy`` and the options every policy known now declares in its configuration,
    the same on ``run`` and ``play``; :func:`policy_entry` turns them into a policy
    entry."""
    parameters = policy_command_parameters()
    return apply(command, [POLICY_OPTION,
                           *[_policy_option(dest, parameters[owner][dest])
                             for dest, owner in option_owners().items()]])


def given(*names: str) -> list[str]:
    """Those of the current command's parameters ``names`` the user set (not defaults)."""
    ctx = click.get_current_context()
    return [name for name in names
            if ctx.get_parameter_source(name) != click.core.ParameterSource.DEFAULT]


def flags(names: Sequence[str]) -> str:
    """Parameter names as the flags a user types."""
    return ", ".join("--" + n.removesuffix("_name").replace("_", "-") for n in names)


def policy_asked(policy_name: str) -> str:
    """The policy the options ask for: one policy's options alone ask for it (POMCP's for
    POMCP, --lookahead-depth for the lookahead, --model for the learned drone); options that
    the policy named does not take are an error."""
    owners = option_owners()
    options = given(*owners)
    if not given("policy_name"):
        asked = list(dict.fromkeys(owners[dest] for dest in options))
        if len(asked) > 1:
            raise click.UsageError(f"{flags(options)}: options of different policies "
                                   f"({', '.join(asked)}); name one with --policy")
        return asked[0] if asked else policy_name
    taken = policy_command_parameters().get(policy_name, {})
    foreign = [dest for dest in options if dest not in taken]
    if foreign:
        owner = owners[foreign[0]]
        raise click.UsageError(f"{flags([d for d in foreign if owners[d] == owner])}: "
                               f"options of --policy {owner}, not --policy {policy_name}")
    return policy_name


def policy_entry(options: dict[str, Any], scenario: str) -> dict[str, Any]:
    """The policy entry (``{"name": ..., parameters}``) the options of
    :func:`policy_options` ask for on ``scenario`` (the --scenario given): the options given,
    and what the policy's configuration fills in for the scenario
    (:meth:`~planners.policy_config.PolicyConfig.command_entry`: POMCP's, the paper's
    configuration where the options are silent). A ``--policy`` given as a JSON entry is
    taken as it is, and no other policy option may come with it."""
    text = options["policy_name"]
    as_json = text.lstrip().startswith("{")
    try:
        policy = _json_policy_entry(text) if as_json else {"name": policy_asked(text)}
        config = POLICIES.get_class(policy["name"]).Config
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--policy") from None
    if as_json:
        return policy
    parameters = policy_command_parameters().get(policy["name"], {})
    values = {parameters[dest].name: options[dest] for dest in given(*parameters)}
    return {**policy, **config.command_entry(values, scenario)}


def _json_policy_entry(text: str) -> dict[str, Any]:
    besides = given(*option_owners())
    if besides:
        raise click.UsageError(f"{flags(besides)}: with --policy as a JSON entry, give the "
                               "policy's parameters in the entry")
    return policy_spec(text)


# -- models and output ------------------------------------------------------------------------
def model_spec(text: str) -> object:
    """A model name, a JSON config object, or a ``.json`` file holding one (``airsar fit``
    writes them)."""
    from evaluation.specification.experiment import read_model_file

    text = text.strip()
    if text.startswith("{"):
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"responder config {text!r} is not valid JSON: {exc}") from None
    if text.lower().endswith(".json"):
        return read_model_file(text)
    return text


def policy_spec(text: str) -> dict[str, Any]:
    """A drone policy entry: a policy name, or a JSON object with its ``name`` and
    parameters."""
    text = text.strip()
    if not text.startswith("{"):
        return {"name": text}
    try:
        entry = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"policy entry {text!r} is not valid JSON: {exc}") from None
    if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
        raise ValueError(f"policy entry {text!r} must be a JSON object with a \"name\"")
    return entry


def responder_option(what: str = "The responders' true model: a name, a JSON config "
                                 "('{\"model\": \"noisy_rational\", \"beta\": 2}') or a .json "
                                 "file.") -> Callable[[F], F]:
    return click.option("--responder", default=DEFAULT_MODEL, show_default=True, help=what)


def emit(rows: list[dict], as_json: bool, columns: list[str]) -> None:
    """Rows as one JSON list, or as a table of ``columns`` (numbers with gaps printed -)."""
    if as_json:
        click.echo(json.dumps(rows))
        return
    frame = pd.DataFrame(rows, columns=columns)
    for column in columns[1:]:  # numbers with gaps (None) become floats with NaN
        try:
            frame[column] = pd.to_numeric(frame[column])
        except (ValueError, TypeError):  # a column of words stays one
            continue
    click.echo(frame.to_string(index=False, na_rep="-", float_format=lambda x: f"{x:,.3f}"))


def echo_frame(frame: pd.DataFrame, as_json: bool, digits: int = 3) -> None:
    """A table as JSON rows, or printed with ``digits`` decimals."""
    if as_json:
        click.echo(frame.to_json(orient="records"))
    else:
        click.echo(frame.to_string(index=False, float_format=lambda x: f"{x:.{digits}f}"))
