"""A responder of unknown type: a weighted mixture of models, for a drone that hedges over who
it works with.

The type is drawn once, at the start, and then kept: it is part of the responder's mode (the
component's modes, side by side), so a filter over modes is a filter over types too, and its
posterior over types is exact. Each responder of a team carries its own type.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import Node, ResponderModel


@dataclass(frozen=True)
class Mixture(ResponderModel):
    """``Mixture((GoalSeeker(), Lazy()), weights=(0.5, 0.5))``: each component with its
    weight (default: uniform), normalised. Modes ``offset[t] .. offset[t] + M_t - 1`` are
    component ``t``'s modes (``M_t`` of them)."""

    name: ClassVar[str] = "mixture"
    components: tuple[ResponderModel, ...] = ()
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        components = tuple(self.components)
        if len(components) < 2:
            raise ValueError(f"a mixture needs at least two models, got {len(components)}")
        for c in components:
            if not isinstance(c, ResponderModel) or isinstance(c, Mixture):
                raise ValueError(f"a mixture's components are responder models (not "
                                 f"mixtures), got {c!r}")
        weights = (1.0,) * len(components) if self.weights is None else \
            tuple(float(w) for w in self.weights)
        if len(weights) != len(components):
            raise ValueError(f"a mixture of {len(components)} models has {len(weights)} "
                             "weights")
        if any(not np.isfinite(w) or w < 0 for w in weights) or sum(weights) <= 0:
            raise ValueError(f"mixture weights must be non-negative with a positive sum, got "
                             f"{self.weights!r}")
        total = sum(weights)
        object.__setattr__(self, "components", components)
        object.__setattr__(self, "weights", tuple(w / total for w in weights))

    # -- parameters --------------------------------------------------------------------------
    def params(self) -> dict[str, object]:
        return {"components": [c.config() for c in self.components],
                "weights": list(self.weights)}

    # -- the definition ----------------------------------------------------------------------
    def offsets(self, scenario: Scenario) -> list[int]:
        """Where each component's modes start (and, last, how many modes there are)."""
        out = [0]
        for c in self.components:
            out.append(out[-1] + c.n_modes(scenario))
        return out

    def component_of(self, scenario: Scenario, mode: int) -> tuple[int, int]:
        """(component, the component's own mode) of a mixture mode."""
        offsets = self.offsets(scenario)
        if not 0 <= mode < offsets[-1]:
            raise ValueError(f"mode {mode!r} is not in 0..{offsets[-1] - 1} of this mixture")
        t = int(np.searchsorted(offsets, mode, side="right")) - 1
        return t, mode - offsets[t]

    def n_modes(self, scenario: Scenario) -> int:
        return self.offsets(scenario)[-1]

    def _spread(self, scenario: Scenario, per_component: Sequence[Mapping[int, float]]
                ) -> dict[int, float]:
        offsets = self.offsets(scenario)
        return {offsets[t] + m: w * p
                for t, (w, modes) in enumerate(zip(self.weights, per_component, strict=True))
                for m, p in modes.items() if w * p > 0}

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return self._spread(scenario, [c.initial_modes(scenario, node, target)
                                       for c in self.components])

    def modes_found_at(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return self._spread(scenario, [c.modes_found_at(scenario, node, target)
                                       for c in self.components])

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        t, own = self.component_of(scenario, mode)
        offset = self.offsets(scenario)[t]
        return {(nxt, offset + m): p for (nxt, m), p in
                self.components[t].transition(scenario, node, target, own).items()}

    def n_slots(self, scenario: Scenario) -> int:
        return max(c.n_slots(scenario) for c in self.components)

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The components' tables side by side along the mode axis (padded to the most
        slots), their next modes shifted to the component's range: no switching of type."""
        compiled = [c.compile(scenario) for c in self.components]
        n_slots = max(c.n_slots for c in compiled)
        shape = (len(scenario.targets), self.n_modes(scenario), scenario.tables.n_nodes,
                 n_slots)
        action = np.zeros(shape, dtype=np.int64)
        next_mode = np.zeros(shape, dtype=np.int64)
        prob = np.zeros(shape)
        for offset, c in zip(self.offsets(scenario), compiled, strict=False):
            modes, slots = slice(offset, offset + c.n_modes), slice(0, c.n_slots)
            action[:, modes, :, slots] = c.action
            next_mode[:, modes, :, slots] = c.next_mode + offset
            prob[:, modes, :, slots] = c.prob
        return action, next_mode, prob


def mixture_from_config(config: Mapping[str, Any] | str, make_model) -> Mixture:
    """A mixture from ``{"mixture": [models...], "weights": [...]}``, the stored form
    ``{"model": "mixture", "components": [...], "weights": [...]}``, or ``"a|b|c"`` (uniform);
    ``make_model`` builds each component from its config."""
    if isinstance(config, str):
        names = [part.strip() for part in config.split("|")]
        if not all(names):
            raise ValueError(f"mixture {config!r}: an empty model name between '|'")
        return Mixture(tuple(make_model(n) for n in names))
    key = "mixture" if "mixture" in config else "components"
    extra = sorted(set(config) - {key, "weights", "model"})
    if extra:
        raise ValueError(f"a mixture config has 'mixture' (or 'components') and 'weights', "
                         f"not {extra}")
    components = config.get(key)
    if not isinstance(components, list | tuple):
        raise ValueError(f"a mixture's {key!r} is a list of models, got {components!r}")
    return Mixture(tuple(make_model(c) for c in components), config.get("weights"))
