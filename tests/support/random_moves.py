"""A drone that moves at random: the floor a learned drone must beat."""

from __future__ import annotations

import numpy as np

from planners import DronePolicy


class RandomMoves(DronePolicy):
    """Uniform over the moves that have an edge, from the episode's seed."""

    name = "random_moves"

    def _start(self, setup):
        self.rng = np.random.default_rng(setup.seed)

    def _choose(self, obs):
        mask = self.setup.scenario.tables.action_mask[obs.drone]
        return int(self.rng.choice(np.flatnonzero(mask)))
