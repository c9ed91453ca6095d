"""A responder that now and then does something else: a model with lapses.

People do not follow any model to the letter: they step off their goal, press the wrong key,
look around. A lapse-rate model (the psychophysics term) keeps a model's behaviour and, with
probability ``epsilon`` per step, replaces it by a uniform choice among staying and the
neighbours. Fitted to people, it keeps one stray step from ruling a model out; assumed by the
drone, it keeps the drone's filter from being surprised by one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import Node, check_probability
from responders.wrapping import WrappingModel


@dataclass(frozen=True)
class Lapse(WrappingModel):
    """``Lapse(GoalSeeker(p_still=0.3), epsilon=0.05)``: the base model's step with
    probability 1 - epsilon, else a uniform step among staying and the neighbours (the
    base's mode kept). Written ``{"model": "lapse", "base": {...}, "epsilon": 0.05}``."""

    name: ClassVar[str] = "lapse"
    own_fit_params: ClassVar[tuple[str, ...]] = ("epsilon",)
    epsilon: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        check_probability("epsilon", self.epsilon, self.name)

    # -- the definition ----------------------------------------------------------------------
    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        out = {key: (1.0 - self.epsilon) * p for key, p in
               self.base.transition(scenario, node, target, mode).items()}
        options = [node, *scenario.graph.neighbors(node)]
        for w in options:
            out[w, mode] = out.get((w, mode), 0.0) + self.epsilon / len(options)
        return out

    def n_slots(self, scenario: Scenario) -> int:
        return self.base.n_slots(scenario) + scenario.tables.n_actions

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base's slots, weighted 1 - epsilon, then one slot per action for the lapse."""
        tb = scenario.tables
        c = self.base.compile(scenario)
        n_targets, n_modes, n_nodes, _ = c.prob.shape
        shape = (n_targets, n_modes, n_nodes, tb.n_actions)
        allowed = tb.action_mask.astype(float)
        allowed[:, 0] = 1.0  # staying
        lapse = np.broadcast_to(self.epsilon * allowed / allowed.sum(axis=1, keepdims=True),
                                shape)
        action = np.broadcast_to(np.arange(tb.n_actions), shape)
        mode = np.broadcast_to(np.arange(n_modes)[None, :, None, None], shape)
        return (np.concatenate([c.action, action], axis=3),
                np.concatenate([c.next_mode, mode], axis=3),
                np.concatenate([(1.0 - self.epsilon) * c.prob, lapse], axis=3))
