"""Options shared by the ``airsar`` commands, declared once, with defaults and choices read
from the configs and tables that define them (POMCP's :class:`~planners.pomcp.POMCPConfig`,
the beliefs, the lookahead, the episode setup), so a default lives in one place."""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click
import pandas as pd

from airsar_marl import CONNECTIVITIES, PRESETS, Sensor, resolve_scenario
from evaluation.running.runner import BACKENDS
from evaluation.specification.experiment import ExperimentError
from planners import BELIEFS, POLICIES, belief_parameters
from planners.policies.lookahead import DEPTHS, LookaheadConfig
from planners.policies.registry import DEFAULT_POLICY
from planners.pomcp import (
    ENTROPIES,
    EXPLORATION,
    LEAVES,
    OBJECTIVES,
    ROLLOUT_ACTIONS,
    ROLLOUTS,
    POMCPConfig,
    paper_configuration,
)
from responders import DEFAULT_MODEL

F = TypeVar("F", bound=Callable[..., Any])

#: POMCP's defaults, the paper's where it gives them
POMCP_DEFAULTS = POMCPConfig()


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


def sensor_options(command: F) -> F:
    """``--sensor-range`` and ``--detection-prob``, with the sensor's defaults."""
    return apply(command, [
        click.option("--sensor-range", default=default_of(Sensor, "range"),
                     show_default=True, type=click.IntRange(min=0),
                     help="The drone sees within this many hops (0: its own node)."),
        click.option("--detection-prob", default=default_of(Sensor, "detection_prob"),
                     show_default=True, type=click.FloatRange(0.0, 1.0, min_open=True),
                     help="Probability that the drone sees what is in range."),
    ])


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
#: the options that configure POMCP, by parameter name
POMCP_OPTIONS = ("sims", "depth", "objective", "leaf", "ucb_c", "strategy", "entropy",
                 "rollout", "rollout_action", "belief", "n_states", "node_belief_tolerance",
                 "time_budget_ms")
#: the options that configure the lookahead
LOOKAHEAD_OPTIONS = ("lookahead_depth",)
#: the options that configure the learned drone
LEARNED_OPTIONS = ("model",)
_N_STATES = belief_parameters("aF")["n_states"]


def _choice(names: Sequence[str], default: str, what: str | None = None
            ) -> dict[str, Any]:
    return {"default": default, "show_default": True, "type": click.Choice(list(names)),
            **({"help": what} if what else {})}


def _paper_choice(names: Sequence[str], what: str, paper: str) -> dict[str, Any]:
    """A POMCP option whose default is the paper's configuration for the scenario."""
    return {"default": None, "type": click.Choice(list(names)),
            "help": f"{what} (default: the paper's for the scenario, {paper})."}


POLICY_OPTIONS: list[Callable[[F], F]] = [
    click.option("--policy", "policy_name", default=DEFAULT_POLICY, show_default=True,
                 help="The drone policy: recommended (the strongest configuration measured "
                      "for the scenario), pomcp (the paper's configuration unless its options "
                      "say otherwise), lookahead, watch, learned (a trained drone, --model), "
                      "a baseline (sweep, greedy, follow, and the "
                      "privileged oracle and informed, told the target or the responders' "
                      "cells), "
                      "optimal, a registered policy of your own or a package.module:Class "
                      "reference; or a JSON policy entry with its parameters ('{\"name\": "
                      "\"watch\", \"route_cells\": 8}'). POMCP options without --policy run "
                      "POMCP."),
    click.option("--model", "model", default=None, type=click.Path(file_okay=False),
                 help="For --policy learned: the trained drone's folder (airsar train --out; "
                      "default: the model shipped for the preset)."),
    click.option("--lookahead-depth", default=default_of(LookaheadConfig, "depth"),
                 show_default=True, type=click.IntRange(min(DEPTHS), max(DEPTHS)),
                 help="Moves of exact expectimax, for --policy lookahead."),
    click.option("--sims", default=None, type=click.IntRange(min=1),
                 help="POMCP simulations per step (default: the paper's for the scenario, "
                      "1000 on small, 100 elsewhere)."),
    click.option("--depth", default=None, type=click.IntRange(min=1),
                 help="POMCP simulation depth (default: the paper's for the scenario, 14, or "
                      "the step limit on large and cross; the steps left for the deadline "
                      "objective)."),
    click.option("--objective", **_choice(
        OBJECTIVES, POMCP_DEFAULTS.objective,
        "POMCP's objective: the paper's discounted reward, or the steps to find the target "
        "with a failure penalty at the step limit.")),
    click.option("--leaf", **_choice(
        LEAVES, POMCP_DEFAULTS.leaf,
        "How POMCP values a new leaf: a rollout, or the belief's candidate tour.")),
    click.option("--ucb-c", default=POMCP_DEFAULTS.ucb_c, show_default=True,
                 type=click.FloatRange(min=0),
                 help="POMCP's UCB1 constant (about 0.1 suits --objective deadline)."),
    click.option("--strategy", **_paper_choice(EXPLORATION, "POMCP's exploration strategy",
                                               "dfES on small, chES on large and cross, ehES "
                                               "elsewhere")),
    click.option("--entropy", **_paper_choice(ENTROPIES, "The entropy the entropy "
                                                         "strategies read", "gH")),
    click.option("--rollout", **_paper_choice(ROLLOUTS, "POMCP's rollout policy",
                                              "rRS on the grids, snRS elsewhere")),
    click.option("--rollout-action", **_paper_choice(ROLLOUT_ACTIONS,
                                                     "The rollout's action rule", "bRA")),
    click.option("--belief", **_paper_choice(BELIEFS, "POMCP's belief", "cF")),
    click.option("--n-states", default=_N_STATES, show_default=True,
                 type=click.IntRange(min=1), help="N_s of the aF belief."),
    click.option("--node-belief-tolerance", default=POMCP_DEFAULTS.node_belief_tolerance,
                 show_default=True, type=click.FloatRange(0.0, 1.0, max_open=True),
                 help="Tree nodes' beliefs drop predicted states under this fraction of "
                      "their target's mass (0: exact; the drone's own belief stays exact)."),
    click.option("--time-budget-ms", default=None, type=click.FloatRange(min=0, min_open=True),
                 help="Plan for this long per step instead of --sims simulations."),
]


def policy_options(command: F) -> F:
    """The drone policy's options (--policy, --lookahead-depth and POMCP's), the same on
    ``run`` and ``play``; :func:`policy_entry` turns them into a policy entry."""
    return apply(command, POLICY_OPTIONS)


def given(*names: str) -> list[str]:
    """Those of the current command's parameters ``names`` the user set (not defaults)."""
    ctx = click.get_current_context()
    return [name for name in names
            if ctx.get_parameter_source(name) != click.core.ParameterSource.DEFAULT]


def flags(names: Sequence[str]) -> str:
    """Parameter names as the flags a user types."""
    return ", ".join("--" + n.removesuffix("_name").replace("_", "-") for n in names)


def policy_asked(policy_name: str) -> str:
    """The policy the options ask for: POMCP options alone ask for POMCP, --lookahead-depth
    alone for the lookahead, --model alone for the learned drone; options of another policy
    than the one named are an error."""
    options = {"pomcp": given(*POMCP_OPTIONS), "lookahead": given(*LOOKAHEAD_OPTIONS),
               "learned": given(*LEARNED_OPTIONS)}
    asked = [name for name, named in options.items() if named]
    if not given("policy_name"):
        if len(asked) > 1:
            raise click.UsageError(f"{flags([o for n in asked for o in options[n]])}: options "
                                   f"of different policies ({', '.join(asked)}); name one "
                                   "with --policy")
        return asked[0] if asked else policy_name
    for name in asked:
        if name != policy_name:
            raise click.UsageError(f"{flags(options[name])}: options of --policy {name}, not "
                                   f"--policy {policy_name}")
    return policy_name


#: POMCP's options that the paper's configuration for a scenario sets, by parameter name
PAPER_OPTIONS = {"simulations": "sims", "max_depth": "depth", "exploration": "strategy",
                 "entropy": "entropy", "rollout": "rollout", "rollout_action": "rollout_action",
                 "belief": "belief"}


def policy_entry(options: dict[str, Any], scenario: str) -> dict[str, Any]:
    """The policy entry (``{"name": ..., parameters}``) the options of
    :func:`policy_options` ask for on ``scenario`` (the --scenario given): parameters that
    keep their defaults are left out, but POMCP's, which are the paper's configuration for
    the scenario (:func:`planners.pomcp.paper_configuration`) where the options are silent.
    A ``--policy`` given as a JSON entry is taken as it is, and no other policy option may
    come with it."""
    text = options["policy_name"]
    as_json = text.lstrip().startswith("{")
    try:
        policy = _json_policy_entry(text) if as_json else {"name": policy_asked(text)}
        POLICIES.get_class(policy["name"])
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--policy") from None
    if as_json:
        return policy
    name = policy["name"]
    if name == "lookahead":
        policy["depth"] = options["lookahead_depth"]
    if name == "learned" and options["model"] is not None:
        policy["path"] = str(Path(options["model"]).resolve())
    if name == "pomcp":
        # (a map file: the building table's)
        policy.update(paper_configuration(scenario, options["objective"]))
        policy.update({key: options[option] for key, option in PAPER_OPTIONS.items()
                       if options[option] is not None})
        for key, option in (("objective", "objective"), ("leaf", "leaf"),
                            ("ucb_c", "ucb_c"), ("time_budget_ms", "time_budget_ms"),
                            ("node_belief_tolerance", "node_belief_tolerance")):
            if options[option] != getattr(POMCP_DEFAULTS, key):
                policy[key] = options[option]
        if policy["belief"] == "aF":
            policy["belief_params"] = {"n_states": options["n_states"]}
    return policy


def _json_policy_entry(text: str) -> dict[str, Any]:
    besides = given(*POMCP_OPTIONS, *LOOKAHEAD_OPTIONS, *LEARNED_OPTIONS)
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
