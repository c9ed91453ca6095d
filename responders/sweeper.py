"""A responder who ignores what it knows and searches systematically."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import (
    Node,
    ResponderModel,
    attach_modes,
    check_probability,
    goal_seeking_python,
    goal_seeking_toward_candidates,
)


@dataclass(frozen=True)
class Sweeper(ResponderModel):
    """Visits the candidates nearest-first, ignoring the target it believes in, until it
    stands on the true target (then it stays). Its path says nothing about the target beyond
    where it has already been.

    The tour is the nearest-first order from its start (ties to the lower candidate index), so
    the mode is ``r * (K + 1) + leg``: ``r`` indexes ``scenario.responder_starts`` and ``leg``
    (0..K) is how many tour candidates it has visited; leg K means done. Moves are the goal
    seeker's (``p_still``, ``p_direct``) toward the current tour candidate.

    Attributes:
        p_still: probability of staying put each step. Default 0.5.
        p_direct: probability that a move follows a shortest path. Default 0.95.
    """

    name: ClassVar[str] = "sweeper"
    fit_params: ClassVar[tuple[str, ...]] = ("p_still", "p_direct")
    p_still: float = 0.5
    p_direct: float = 0.95

    def __post_init__(self) -> None:
        check_probability("p_still", self.p_still, self.name)
        check_probability("p_direct", self.p_direct, self.name)

    def n_modes(self, scenario: Scenario) -> int:
        return len(scenario.responder_starts) * (len(scenario.targets) + 1)

    @staticmethod
    def tour(scenario: Scenario, start: Node) -> tuple[int, ...]:
        """Candidate indices in nearest-first order from ``start``."""
        tb = scenario.tables
        return tuple(tb.nearest_first_tour(tb.index[start], tb.target_index))

    def _after(self, scenario: Scenario, r: int, leg: int, node: Node, target: Node) -> int:
        """The mode after standing on ``node`` in leg ``leg`` of tour ``r``."""
        n_targets = len(scenario.targets)
        tour = self.tour(scenario, scenario.responder_starts[r])
        if node == target:
            leg = n_targets
        elif leg < n_targets and node == scenario.targets[tour[leg]]:
            leg += 1
        return r * (n_targets + 1) + leg

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        if node not in scenario.responder_starts:
            raise ValueError(f"{self.name}: its tours start at the scenario's responder starts "
                             f"{scenario.responder_starts}, not at {node!r}")
        r = scenario.responder_starts.index(node)
        return {self._after(scenario, r, 0, node, target): 1.0}

    def modes_found_at(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        """Off its start, any tour and any leg is as likely (done if on the target)."""
        if node in scenario.responder_starts:
            return self.initial_modes(scenario, node, target)
        n_targets, n_starts = len(scenario.targets), len(scenario.responder_starts)
        legs = [n_targets] if node == target else range(n_targets)
        modes = [r * (n_targets + 1) + leg for r in range(n_starts) for leg in legs]
        return {m: 1.0 / len(modes) for m in modes}

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        n_targets = len(scenario.targets)
        if not 0 <= mode < self.n_modes(scenario):
            raise ValueError(f"{self.name} modes are 0..{self.n_modes(scenario) - 1}, "
                             f"got {mode!r}")
        r, leg = divmod(mode, n_targets + 1)
        if leg == n_targets or node == target:
            return {(node, r * (n_targets + 1) + n_targets): 1.0}
        goal = scenario.targets[self.tour(scenario, scenario.responder_starts[r])[leg]]
        moves = goal_seeking_python(scenario, node, goal, self.p_still, self.p_direct)
        return attach_modes(moves, lambda w: self._after(scenario, r, leg, w, target))

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tb = scenario.tables
        n_targets, n_nodes, n_actions = len(scenario.targets), tb.n_nodes, tb.n_actions
        toward = goal_seeking_toward_candidates(scenario, self.p_still, self.p_direct)
        stay = np.zeros((n_nodes, n_actions))
        stay[:, 0] = 1.0
        shape = (n_targets, self.n_modes(scenario), n_nodes, n_actions)
        prob = np.empty(shape)
        next_mode = np.empty(shape, dtype=np.int32)
        for r, start in enumerate(scenario.responder_starts):
            tour = self.tour(scenario, start)
            for leg in range(n_targets + 1):
                m = r * (n_targets + 1) + leg
                done = r * (n_targets + 1) + n_targets
                for k in range(n_targets):
                    truth = int(tb.target_index[k])
                    if leg == n_targets:
                        prob[k, m], next_mode[k, m] = stay, done
                        continue
                    goal = int(tb.target_index[tour[leg]])
                    prob[k, m] = toward[tour[leg]]
                    prob[k, m, truth] = stay[truth]
                    next_mode[k, m] = np.where(tb.action_next == goal, m + 1, m)
                    next_mode[k, m][tb.action_next == truth] = done
        action = np.broadcast_to(np.arange(n_actions), shape)
        return action, next_mode, prob
