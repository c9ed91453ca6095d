"""A responder that does not always heed the marked hazards: for robustness studies.

The drone's marks only help a responder who acts on them. This model plans as its base does
on the scenario with the marks (around them) with probability 1 - ``p_ignore`` each step, and
as if nothing were marked with probability ``p_ignore``, so a drone can be tested against
responders who sometimes walk into what it marked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import Node, check_probability
from responders.wrapping import WrappingModel


@dataclass(frozen=True)
class Heedless(WrappingModel):
    """``Heedless(GoalSeeker(), p_ignore=0.3)``: each step, the base's step around the marked
    hazards with probability 1 - ``p_ignore``, else its step as if none were marked. Written
    ``{"model": "heedless", "base": {...}, "p_ignore": 0.3}``. Without marks, the base."""

    name: ClassVar[str] = "heedless"
    own_fit_params: ClassVar[tuple[str, ...]] = ("p_ignore",)
    p_ignore: float = 0.3

    def __post_init__(self) -> None:
        super().__post_init__()
        check_probability("p_ignore", self.p_ignore, self.name)

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        out = {key: (1.0 - self.p_ignore) * p for key, p in
               self.base.transition(scenario, node, target, mode).items()}
        for key, p in self.base.transition(scenario.unmarked, node, target, mode).items():
            out[key] = out.get(key, 0.0) + self.p_ignore * p
        return out

    def n_slots(self, scenario: Scenario) -> int:
        return 2 * self.base.n_slots(scenario)

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base's slots around the marks, weighted 1 - p_ignore, then its slots without
        them, weighted p_ignore."""
        heeding = self.base.compile(scenario)
        ignoring = self.base.compile(scenario.unmarked)
        width = max(heeding.n_slots, ignoring.n_slots)

        def padded(c, weight: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            pad = [(0, 0)] * 3 + [(0, width - c.n_slots)]
            return (np.pad(c.action, pad), np.pad(c.next_mode, pad),
                    np.pad(weight * c.prob, pad))

        parts = [padded(heeding, 1.0 - self.p_ignore), padded(ignoring, self.p_ignore)]
        return tuple(np.concatenate([a[i] for a in parts], axis=3) for i in range(3))
