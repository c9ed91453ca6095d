"""A responder who first heads to the wrong candidate."""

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
    normalised,
    target_index,
)


@dataclass(frozen=True)
class Misinformed(ResponderModel):
    """A goal seeker sent to a decoy first: it heads for a wrong candidate drawn from its own
    prior (``decoy_prior``, default the scenario's target prior, renormalised over the wrong
    candidates) and, finding it empty, for the true target. Passing through the true target
    on the way ends the search there too.

    Modes ``0..K-1``: heading for decoy ``m``; mode ``K``: heading for the believed target.
    Moves are the goal seeker's (``p_still``, ``p_direct``).

    Attributes:
        p_still: probability of staying put each step. Default 0.5.
        p_direct: probability that a move follows a shortest path. Default 0.95.
        decoy_prior: weights over ``scenario.targets`` for the decoy, or None for the
            scenario's target prior.
    """

    name: ClassVar[str] = "misinformed"
    fit_params: ClassVar[tuple[str, ...]] = ("p_still", "p_direct")
    p_still: float = 0.5
    p_direct: float = 0.95
    decoy_prior: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        check_probability("p_still", self.p_still, self.name)
        check_probability("p_direct", self.p_direct, self.name)
        if self.decoy_prior is not None:
            prior = tuple(float(p) for p in self.decoy_prior)
            if any(not np.isfinite(p) or p < 0 for p in prior) or sum(prior) <= 0:
                raise ValueError(f"{self.name}: decoy_prior must be non-negative weights with a "
                                 f"positive sum, got {self.decoy_prior!r}")
            object.__setattr__(self, "decoy_prior", prior)

    def n_modes(self, scenario: Scenario) -> int:
        return len(scenario.targets) + 1

    def _prior(self, scenario: Scenario) -> tuple[float, ...]:
        if self.decoy_prior is None:
            return scenario.target_prior
        if len(self.decoy_prior) != len(scenario.targets):
            raise ValueError(f"{self.name}: decoy_prior has {len(self.decoy_prior)} weights for "
                             f"the {len(scenario.targets)} targets of scenario {scenario.name!r}")
        return self.decoy_prior

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        k, n_targets = target_index(scenario, target), len(scenario.targets)
        prior = self._prior(scenario)
        weights = {j: prior[j] for j in range(n_targets) if j != k}
        if node == target or sum(weights.values()) <= 0:
            return {n_targets: 1.0}
        modes: dict[int, float] = {}
        for j, p in normalised(weights).items():
            mode = n_targets if node == scenario.targets[j] else j  # already at the decoy
            modes[mode] = modes.get(mode, 0.0) + p
        return modes

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        n_targets = len(scenario.targets)
        if not 0 <= mode <= n_targets:
            raise ValueError(f"{self.name} modes are 0..{n_targets}, got {mode!r}")
        goal = target if mode == n_targets else scenario.targets[mode]
        moves = goal_seeking_python(scenario, node, goal, self.p_still, self.p_direct)
        return attach_modes(moves, lambda w: n_targets if w in (goal, target) else mode)

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tb = scenario.tables
        n_targets, n_nodes, n_actions = len(scenario.targets), tb.n_nodes, tb.n_actions
        toward = goal_seeking_toward_candidates(scenario, self.p_still, self.p_direct)
        shape = (n_targets, n_targets + 1, n_nodes, n_actions)
        prob = np.empty(shape)
        next_mode = np.empty(shape, dtype=np.int32)
        for k in range(n_targets):
            truth = int(tb.target_index[k])
            for m in range(n_targets + 1):
                goal = k if m == n_targets else m
                prob[k, m] = toward[goal]
                arrived = (tb.action_next == int(tb.target_index[goal])) | \
                    (tb.action_next == truth)
                next_mode[k, m] = np.where(arrived, n_targets, m)
        action = np.broadcast_to(np.arange(n_actions), shape)
        return action, next_mode, prob
