"""A Boltzmann-rational responder that may change its mind about the goal."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import Node, ResponderModel, check_probability, target_index


@dataclass(frozen=True)
class NoisyRational(ResponderModel):
    """Noisy-rational goal pursuit (Baker, Saxe & Tenenbaum, "Action understanding as inverse
    planning", Cognition 2009).

    The mode is the candidate the responder currently heads for, initially the one it believes
    in. Each step, unless it stands on the believed target (then it stays: it has found the
    survivor): if it stands on its current goal, that goal was empty and it turns back to the
    believed target; otherwise, with probability ``gamma``, it switches to a uniformly random
    other candidate. Then it moves with P(w) proportional to exp(-beta * d(w, goal)) over
    staying and every neighbour w (every step costs 1, so this is Boltzmann over Q-values).

    Attributes:
        beta: rationality (0: random walk; large: shortest paths). Default 2.
        gamma: goal-switching probability per step. Default 0 (no switching).
    """

    name: ClassVar[str] = "noisy_rational"
    fit_params: ClassVar[tuple[str, ...]] = ("beta", "gamma")
    beta: float = 2.0
    gamma: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.beta, bool) or not isinstance(self.beta, (int, float, np.floating)) \
                or not math.isfinite(self.beta) or self.beta < 0:
            raise ValueError(f"{self.name}: beta must be a finite number >= 0, "
                             f"got {self.beta!r}")
        check_probability("gamma", self.gamma, self.name)

    def n_modes(self, scenario: Scenario) -> int:
        return len(scenario.targets)

    def _switches(self, scenario: Scenario) -> bool:
        return self.gamma > 0 and len(scenario.targets) > 1

    def n_slots(self, scenario: Scenario) -> int:
        choices = len(scenario.targets) if self._switches(scenario) else 1
        return choices * scenario.tables.n_actions

    def initial_modes(self, scenario: Scenario, node: Node, target: Node) -> dict[int, float]:
        return {target_index(scenario, target): 1.0}

    def _boltzmann(self, scenario: Scenario, node: Node, goal: Node) -> dict[Node, float]:
        tb = scenario.tables
        options = [node, *scenario.graph.neighbors(node)]
        costs = [tb.cost(w, goal) for w in options]
        low = min(costs)
        weights = [math.exp(-self.beta * (c - low)) for c in costs]
        total = sum(weights)
        return {w: x / total for w, x in zip(options, weights, strict=True)}

    def transition(self, scenario: Scenario, node: Node, target: Node,
                   mode: int = 0) -> dict[tuple[Node, int], float]:
        n_targets = len(scenario.targets)
        if not 0 <= mode < n_targets:
            raise ValueError(f"{self.name} modes are 0..{n_targets - 1}, got {mode!r}")
        k = target_index(scenario, target)
        if node == target:
            return {(node, k): 1.0}
        if node == scenario.targets[mode]:
            goals = {k: 1.0}
        elif self._switches(scenario):
            goals = {j: self.gamma / (n_targets - 1) for j in range(n_targets) if j != mode}
            goals[mode] = 1.0 - self.gamma
        else:
            goals = {mode: 1.0}
        out: dict[tuple[Node, int], float] = {}
        for goal, p_goal in goals.items():
            for w, p in self._boltzmann(scenario, node, scenario.targets[goal]).items():
                out[(w, goal)] = out.get((w, goal), 0.0) + p_goal * p
        return out

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tb = scenario.tables
        n_targets, n_nodes, n_actions = len(scenario.targets), tb.n_nodes, tb.n_actions
        valid = tb.action_mask == 1
        moves = np.empty((n_targets, n_nodes, n_actions))  # Boltzmann toward each candidate
        for j, t in enumerate(tb.target_index):
            dist = tb.distances_from(int(t)).astype(float)
            logits = np.where(valid, -self.beta * dist[tb.action_next], -np.inf)
            logits -= logits.max(axis=1, keepdims=True)
            weights = np.exp(logits)
            moves[j] = weights / weights.sum(axis=1, keepdims=True)
        # goal choice c (the goal after switching), for each (k, m, node)
        choices = n_targets if self._switches(scenario) else 1
        p_goal = np.zeros((n_targets, n_targets, n_nodes, choices))
        goal_of = np.zeros((n_targets, n_targets, n_nodes, choices), dtype=np.int64)
        at_candidate = tb.target_index
        for m in range(n_targets):
            if choices == 1:
                goal_of[:, m, :, 0], p_goal[:, m, :, 0] = m, 1.0
            else:
                goal_of[:, m, :, :] = np.arange(n_targets)
                p_goal[:, m, :, :] = self.gamma / (n_targets - 1)
                p_goal[:, m, :, m] = 1.0 - self.gamma
            for k in range(n_targets):  # on its (wrong) current goal: back to the believed one
                if m != k:
                    i = at_candidate[m]
                    p_goal[k, m, i, :] = 0.0
                    goal_of[k, m, i, :] = k if choices == 1 else np.arange(n_targets)
                    p_goal[k, m, i, 0 if choices == 1 else k] = 1.0
        prob = p_goal[..., None] * moves[goal_of, np.arange(n_nodes)[None, None, :, None]]
        next_mode = np.broadcast_to(goal_of[..., None], prob.shape)
        action = np.broadcast_to(np.arange(n_actions), prob.shape)
        shape = (n_targets, n_targets, n_nodes, choices * n_actions)
        prob = prob.reshape(shape).copy()
        next_mode = next_mode.reshape(shape).copy()
        action = action.reshape(shape).copy()
        for k in range(n_targets):  # on the believed target: found, stay for good
            i = at_candidate[k]
            prob[k, :, i, :] = 0.0
            prob[k, :, i, 0] = 1.0
            action[k, :, i, 0] = 0
            next_mode[k, :, i, 0] = k
        return action, next_mode, prob
