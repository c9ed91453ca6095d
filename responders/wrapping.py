"""Models that change another model's steps and keep its modes: a wrapped model's ``base``.

A wrapping model is written ``{"model": NAME, "base": {...}, PARAMETER: value}`` (the base
default: the paper's goal seeker); its fit frees its own parameters and its base's
(``base.p_still``, ...).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from airsar_marl import Scenario
from responders.base import Node, ResponderModel
from responders.goal_seeker import GoalSeeker


@dataclass(frozen=True)
class WrappingModel(ResponderModel):
    """Base class: a model over ``base``, with the base's modes and starts."""

    base: ResponderModel = field(default_factory=GoalSeeker)
    #: the wrapper's own parameters a fit frees
    own_fit_params: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.base, ResponderModel) or isinstance(self.base, type(self)):
            raise ValueError(f"a {self.name} model's base is a responder model (not another "
                             f"{self.name} model), got {self.base!r}")

    @property
    def fit_params(self) -> tuple[str, ...]:  # type: ignore[override]
        """Its own parameters and the base's (``base.p_still``, ...)."""
        return (*self.own_fit_params, *(f"base.{p}" for p in self.base.fit_params))


    def params(self) -> dict[str, object]:
        return {"base": self.base.config(),
                **{f.name: getattr(self, f.name) for f in fields(self)
                   if f.init and f.name != "base"}}

    def n_modes(self, scenario: Scenario) -> int:
        return self.base.n_modes(scenario)

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return self.base.initial_modes(scenario, node, target)

    def modes_found_at(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return self.base.modes_found_at(scenario, node, target)

    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    make_model: Callable[[Any], ResponderModel]) -> WrappingModel:
        """The model ``{"model": NAME, "base": model, PARAMETER: value}`` names (each left out
        takes its default); ``make_model`` builds the base from its config."""
        own = [f.name for f in fields(cls) if f.init]
        extra = sorted(set(config) - {"model", *own})
        if extra:
            raise ValueError(f"a {cls.name} config has {', '.join(repr(n) for n in own)}, not "
                             f"{extra}")
        params = {k: v for k, v in config.items() if k in own}
        if "base" in params:
            params["base"] = make_model(params["base"])
        return cls(**params)
