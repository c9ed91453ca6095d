"""Beliefs by their paper names: ``make_belief("cF" | "aF" | "particles", scenario, models)``."""

from __future__ import annotations

import inspect
from collections.abc import Sequence

from airsar_marl import DEFAULT_SENSOR, SHARE_MODES, Scenario, Sensor
from planners.beliefs.base import Belief, FilterModel
from planners.beliefs.exact_filter import CompleteFilter, TruncatedFilter
from planners.beliefs.particles import ParticleBelief
from responders import ResponderModel

BELIEFS: dict[str, type[Belief]] = {"cF": CompleteFilter, "aF": TruncatedFilter,
                                    "particles": ParticleBelief}
#: the beliefs that are exact filters (``aF`` truncates one): what needs the whole posterior
#: (the learned drone's features, the lookahead's outcomes) takes these
EXACT_BELIEFS = tuple(name for name, cls in BELIEFS.items() if issubclass(cls, CompleteFilter))


def belief_parameters(name: str) -> dict[str, object]:
    """A belief's own parameters and their defaults."""
    cls = _belief_class(name)
    params = inspect.signature(cls.__init__).parameters
    return {n: p.default for n, p in params.items() if n not in ("self", "fm")}


def _belief_class(name: str) -> type[Belief]:
    try:
        return BELIEFS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown belief {name!r}; known: {', '.join(BELIEFS)}") from None


def make_belief(name: str, scenario: Scenario,
                models: Sequence[ResponderModel | str | dict], *, sensor: Sensor = DEFAULT_SENSOR,
                n_drones: int = 1, share: str = "all", **params: object) -> Belief:
    """A belief over ``scenario`` assuming ``models`` (one per responder).

    ``sensor`` must be the environment's, and ``n_drones`` and ``share`` its fleet's: under
    ``all`` the belief is the fleet's, updated with every drone's sightings at once (any
    drone's observation carries them); under ``none``, one drone's own. ``params`` are the
    belief's own (see :func:`belief_parameters`): ``aF`` takes ``n_states`` (N_s, 20);
    ``cF`` and ``aF`` take ``recognizer_beta`` (1); ``particles`` takes ``n_particles``
    (1000) and ``seed`` or ``rng``.
    """
    cls = _belief_class(name)
    allowed = belief_parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"belief {name!r} has no parameter {unknown[0]!r}; its parameters: "
                         f"{', '.join(allowed)}")
    if share not in SHARE_MODES:
        raise ValueError(f"share={share!r}: must be one of {', '.join(SHARE_MODES)}")
    fm = FilterModel(scenario, models, sensor, n_drones=n_drones, pooled=share == "all")
    return cls(fm, **params)  # type: ignore[arg-type]
