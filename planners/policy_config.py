"""A drone policy's parameters, declared once: the frozen dataclass each policy names as its
``Config``, whose fields carry their defaults, checks, labels and, where a field is meant to
be set from the command line, the option that sets it (:func:`command_option`)."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

#: the key of a field's metadata that holds its :class:`CommandOption`
COMMAND_OPTION = "command_option"


@dataclass(frozen=True)
class CommandOption:
    """How one of a policy's parameters is set on ``airsar run`` and ``airsar play``.

    Attributes:
        help: what the option does, as ``--help`` prints it.
        flag: the flag (default: ``--`` and the parameter's name with dashes).
        minimum, maximum: the range a number must lie in (None: unbounded).
        min_open, max_open: whether the range excludes its ends.
        choices: the words the option takes (empty: a number or a path).
        folder: the value is a folder's path, handed on resolved.
        scenario_default: the default depends on the scenario (the help says how), so none
            is shown and the policy's :meth:`PolicyConfig.command_entry` fills it in.
    """

    help: str
    flag: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple[str, ...] = ()
    folder: bool = False
    scenario_default: bool = False

    def flag_of(self, parameter: str) -> str:
        return self.flag or "--" + parameter.replace("_", "-")


def command_option(help: str, **settings: Any) -> dict[str, CommandOption]:
    """The metadata of a field the command line sets: ``field(default=2,
    metadata=command_option("Moves of exact expectimax.", flag="--lookahead-depth",
    minimum=1, maximum=3))``."""
    return {COMMAND_OPTION: CommandOption(help, **settings)}


@dataclass(frozen=True)
class CommandParameter:
    """A parameter the command line sets: its option, its default and its value's type."""

    name: str
    option: CommandOption
    default: Any
    kind: type


@dataclass(frozen=True)
class PolicyConfig:
    """A drone policy's parameters, declared once: a frozen dataclass whose fields are the
    policy's parameters with their defaults, checked in ``__post_init__``, named as the
    policy's :attr:`~planners.DronePolicy.Config`. ``make_policy``, experiment files and the
    commands read a policy's parameters, defaults, options and simulation count from it,
    never from the policy's name. This base declares none."""

    #: the fields a policy's short label always shows (so never among those that vary)
    labelled: ClassVar[tuple[str, ...]] = ()
    #: whether an experiment file may train the policy for each configuration it plays
    #: (its entry then says ``trained``)
    trainable: ClassVar[bool] = False

    def simulations_per_step(self) -> int | None:
        """The simulations each decision runs where a fixed count decides them (None: the
        policy runs none, or a clock decides)."""
        return None

    def label(self, name: str, given: Mapping[str, Any], varying: Sequence[str] = ()) -> str:
        """The short label tables and replays print: the policy's name with the parameters
        its entry gives (``lookahead depth=2``); ``varying`` are the fields that differ
        between the configurations shown together (a policy may name them instead)."""
        return " ".join([name, *(f"{k}={compact(v)}" for k, v in sorted(given.items()))])

    @property
    def shares_label(self) -> bool:
        """Whether configurations that differ still share one label (the drones an
        experiment trained, one per assumed model, are one ``learned (trained)``)."""
        return False

    def report_columns(self) -> dict[str, Any]:
        """Parameters the reports tabulate as columns of their own (POMCP's: its budget,
        strategy, rollout, belief)."""
        return {}

    @classmethod
    def parameters(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def command_parameters(cls) -> list[CommandParameter]:
        """The parameters the command line sets: the fields declared with
        :func:`command_option`, in their order."""
        hints = typing.get_type_hints(cls)
        found = []
        for f in dataclasses.fields(cls):
            option = f.metadata.get(COMMAND_OPTION)
            if option is None:
                continue
            default = f.default if f.default is not dataclasses.MISSING else \
                f.default_factory()  # type: ignore[misc]
            found.append(CommandParameter(f.name, option, default, value_kind(hints[f.name])))
        return found

    @classmethod
    def command_entry(cls, given: Mapping[str, Any], scenario: str) -> dict[str, Any]:
        """The parameters of the policy entry that the options ``given`` on the command line
        (by parameter name) ask for on ``scenario``: the options as they are; a policy whose
        defaults depend on the scenario fills them in here."""
        return dict(given)

    @classmethod
    def build(cls, owner: str, args: tuple[Any, ...] = (),
              overrides: Mapping[str, Any] | None = None) -> PolicyConfig:
        """The configuration a policy's constructor was given: a configuration (and
        overrides of some of its fields), or the fields' values, positionally in their
        order and by name; an unknown or doubly given parameter is named."""
        overrides = dict(overrides or {})
        names = cls.parameters()
        if len(args) == 1 and isinstance(args[0], cls):
            base, args = args[0], ()
        else:
            base = None
        if len(args) > len(names):
            raise ValueError(f"{owner} takes {len(names)} parameter(s) ({', '.join(names)}), "
                             f"got {len(args)} positional values")
        for name, value in zip(names, args, strict=False):
            if name in overrides:
                raise ValueError(f"{owner}: parameter {name!r} given twice")
            overrides[name] = value
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise ValueError(f"{owner} has no parameter {unknown[0]!r}; its parameters: "
                             f"{', '.join(names) or 'none'}")
        return dataclasses.replace(base, **overrides) if base is not None else cls(**overrides)


def value_kind(hint: Any) -> type:
    """The type a command-line value of a field annotated ``hint`` takes: its first of int,
    float and str (``int | str | None`` takes integers)."""
    members = typing.get_args(hint) or (hint,)
    for kind in (bool, int, float, str):
        if kind in members:
            return kind
    raise TypeError(f"a command option needs an int, float or str field, not {hint!r}")


def compact(value: Any) -> str:
    """A parameter's value as a label prints it."""
    if isinstance(value, Mapping):
        return ",".join(f"{k}:{compact(v)}" for k, v in value.items()) or "{}"
    if isinstance(value, list | tuple):
        return "+".join(compact(v) for v in value)
    return str(value)
