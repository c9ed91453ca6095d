"""Responder models by name, from keyword arguments or config dicts: the built-in ones, those
registered with :func:`register` or an ``airsar.responders`` entry point, and
``package.module:Class`` references."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from airsar_marl.plugins import PluginError, Registry
from responders.base import ResponderModel
from responders.goal_seeker import GoalSeeker, Hesitant, Lazy
from responders.heedless import Heedless
from responders.lapse import Lapse
from responders.misinformed import Misinformed
from responders.mixture import Mixture, mixture_from_config
from responders.noisy_rational import NoisyRational
from responders.random_walk import RandomWalk
from responders.sweeper import Sweeper
from responders.wrapping import WrappingModel

#: the paper's responder: the true and the assumed model wherever none is named
DEFAULT_MODEL = GoalSeeker.name

#: every responder model known by name (a live view: plugins join it once used)
MODELS: Registry[ResponderModel] = Registry(
    "responder model", ResponderModel, "airsar.responders",
    {cls.name: cls for cls in (GoalSeeker, NoisyRational, RandomWalk, Misinformed, Sweeper,
                               Lazy, Hesitant)})


#: the models over another model (``{"model": NAME, "base": {...}, ...}``), by name
WRAPPERS: dict[str, type[WrappingModel]] = {cls.name: cls for cls in (Lapse, Heedless)}


def register(name: str, cls: type[ResponderModel]) -> type[ResponderModel]:
    """Make a model class of your own known as ``name`` everywhere a model is named
    (experiment files, ``--responder``/``--assumed``). It is a frozen dataclass subclass of
    :class:`ResponderModel` defining ``n_modes``, ``initial_modes`` and ``transition``; its
    tables are compiled from ``transition``. Its ``name`` must be ``name`` (or unset)."""
    if getattr(cls, "name", "") not in ("", name):
        raise PluginError(f"responder model {name!r}: {cls.__qualname__}.name is "
                          f"{cls.name!r}; register it under that name")
    return MODELS.register(name, cls)


def parameters(name: str) -> dict[str, object]:
    """A model's parameters and their defaults."""
    cls = _model_class(name)
    return {f.name: f.default for f in dataclasses.fields(cls) if f.init}


def _model_class(name: str) -> type[ResponderModel]:
    return MODELS.get_class(name)


def make(name: str, **params: object) -> ResponderModel:
    """``make("goal_seeker", p_still=0.5)``: a model by registry name."""
    cls = _model_class(name)
    allowed = parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        listed = ", ".join(allowed) or "none"
        raise ValueError(f"responder model {name!r} has no parameter {unknown[0]!r}; "
                         f"its parameters: {listed}")
    return cls(**params)


def from_config(config: Mapping[str, object] | str | ResponderModel) -> ResponderModel:
    """A model from ``{"model": "noisy_rational", "beta": 2}``, a bare name, or a model; a
    mixture of types from ``{"mixture": [models...], "weights": [...]}`` or ``"a|b|c"``; a
    model over another (:data:`WRAPPERS`) from ``{"model": "lapse", "base": model, "epsilon":
    0.05}``."""
    if isinstance(config, ResponderModel):
        return config
    if isinstance(config, str):
        if "|" in config:
            return mixture_from_config(config, from_config)
        return WRAPPERS[config]() if config in WRAPPERS else make(config)
    if isinstance(config, Mapping) and ("mixture" in config or
                                        config.get("model") == Mixture.name):
        return mixture_from_config(config, from_config)
    if isinstance(config, Mapping) and config.get("model") in WRAPPERS:
        return WRAPPERS[config["model"]].from_config(config, from_config)
    if not isinstance(config, Mapping) or "model" not in config:
        raise ValueError(f"a responder config is a mapping with a 'model' key (or a "
                         f"'mixture' of models), got {config!r}")
    params = {k: v for k, v in config.items() if k != "model"}
    return make(str(config["model"]), **params)  # type: ignore[arg-type]


def model_label(config: Mapping[str, object]) -> str:
    """A model config's short name in tables: its model's, ``a|b|c`` for a mixture,
    ``lapse(a)`` for a model over another."""
    if "mixture" in config or config.get("model") == Mixture.name:
        parts = config.get("mixture", config.get("components"))
        return "|".join(model_label(p) if isinstance(p, Mapping) else str(p)
                        for p in parts)  # type: ignore[union-attr]
    wrapper = WRAPPERS.get(str(config.get("model")))
    if wrapper is not None:
        base = config.get("base", wrapper().base.config())
        return f"{wrapper.name}({model_label(base) if isinstance(base, Mapping) else base})"
    return str(config["model"])
