"""The paper's responder and its slower or hesitant variants."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import (
    Node,
    SingleModeModel,
    check_probability,
    goal_seeking_python,
    goal_seeking_toward_candidates,
)


@dataclass(frozen=True)
class GoalSeeker(SingleModeModel):
    """The paper's responder (Ognibene et al., "Transition function").

    Each step it stays with ``p_still`` (it is slower than the drone); otherwise it moves one
    step along a shortest path toward the target it believes in with probability ``p_direct``
    (uniform among shortest-path successors), or to a uniformly random neighbour. With
    ``p_back`` > 0 a moving step is instead, with that probability, a back-tracking step to a
    neighbour that does not get closer. At its goal it stays. One mode.

    Attributes:
        p_still: probability of staying put each step (paper: slower than the drone; 0.5).
        p_direct: probability that a move follows a shortest path (paper: 0.95).
        p_back: probability that a move backtracks (0: never, as in the paper).
    """

    name: ClassVar[str] = "goal_seeker"
    fit_params: ClassVar[tuple[str, ...]] = ("p_still", "p_direct")
    p_still: float = 0.5
    p_direct: float = 0.95
    p_back: float = 0.0

    def __post_init__(self) -> None:
        for param in ("p_still", "p_direct", "p_back"):
            check_probability(param, getattr(self, param), self.name)

    def moves(self, scenario: Scenario, node: Node, target: Node) -> dict[Node, float]:
        return goal_seeking_python(scenario, node, target, self.p_still, self.p_direct,
                                   self.p_back)

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tb = scenario.tables
        prob = goal_seeking_toward_candidates(scenario, self.p_still, self.p_direct,
                                              self.p_back)[:, None]
        action = np.broadcast_to(np.arange(tb.n_actions), prob.shape)
        return action, np.zeros(prob.shape, dtype=np.int32), prob


@dataclass(frozen=True)
class Lazy(GoalSeeker):
    """A goal seeker that mostly stands still (``p_still`` 0.8 by default): slow, so its
    direction shows late."""

    name: ClassVar[str] = "lazy"
    fit_params: ClassVar[tuple[str, ...]] = ("p_direct",)
    p_still: float = 0.8


@dataclass(frozen=True)
class Hesitant(GoalSeeker):
    """A goal seeker that backtracks: a fifth of its moves (``p_back`` 0.2 by default) step to
    a neighbour that does not bring it closer, so its path looks less efficient than it is."""

    name: ClassVar[str] = "hesitant"
    fit_params: ClassVar[tuple[str, ...]] = ("p_still", "p_direct", "p_back")
    p_back: float = 0.2
