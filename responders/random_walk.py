"""A responder that carries no information about the target."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from airsar_marl import Scenario
from responders.base import Node, SingleModeModel


@dataclass(frozen=True)
class RandomWalk(SingleModeModel):
    """Uniform over staying and every neighbour, whatever the target: a drone that reads
    intentions into this responder can only be misled. One mode, no parameters."""

    name: ClassVar[str] = "random_walk"

    def moves(self, scenario: Scenario, node: Node, target: Node) -> dict[Node, float]:
        options = [node, *scenario.graph.neighbors(node)]
        return {w: 1.0 / len(options) for w in options}

    def _compile(self, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tb = scenario.tables
        mask = tb.action_mask.astype(float)
        per_state = mask / mask.sum(axis=1, keepdims=True)
        shape = (len(scenario.targets), 1, tb.n_nodes, tb.n_actions)
        prob = np.broadcast_to(per_state, shape)
        action = np.broadcast_to(np.arange(tb.n_actions), shape)
        return action, np.zeros(shape, dtype=np.int32), prob
