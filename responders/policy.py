"""Models acting for responder agents of the environment."""

from __future__ import annotations

import numpy as np

from airsar_marl import Scenario
from responders.base import ResponderModel


class ResponderPolicy:
    """One responder's model and its hidden mode, acting from the agent's observation.

    The observation is the environment's ``[self, others..., believed target]`` vector; the
    action and the next mode come from one draw of the compiled tables, so the responder in the
    environment follows exactly the distribution the drone's filters simulate. Where the
    observation marks hazards (``hazards``), the model acts on the scenario that avoids them
    (:meth:`~airsar_marl.scenario.Scenario.avoiding`): it re-plans whenever a mark is added.
    """

    def __init__(self, model: ResponderModel, scenario: Scenario) -> None:
        self.model = model
        self.scenario = scenario
        model.compile(scenario)  # fail early, not at the first step
        self._target_of = {int(t): k for k, t in enumerate(scenario.tables.target_index)}
        self.mode = 0
        self._expected: int | None = None

    def _read(self, observation: dict) -> tuple[int, int]:
        vector = observation["observation"]
        node, believed = int(vector[0]), int(vector[-1])
        if believed not in self._target_of:
            raise ValueError(f"the responder believes in node index {believed}, which is not a "
                             "candidate target")
        return node, self._target_of[believed]

    def reset(self, observation: dict, rng: np.random.Generator) -> None:
        node, k = self._read(observation)
        tb = self.scenario.tables
        self.mode = self.model.start(self.scenario, tb.nodes[node], self.scenario.targets[k],
                                     rng)
        self._expected = node

    def act(self, observation: dict, rng: np.random.Generator) -> int:
        node, k = self._read(observation)
        if self._expected is None:
            raise RuntimeError("call reset() with the first observation before act()")
        if node != self._expected:
            raise RuntimeError(f"the responder is at node index {node}, but its last action led "
                               f"to {self._expected}: something else moved it")
        action, self.mode = self.model.act(self.seen_scenario(observation), node, k, self.mode,
                                           rng)
        self._expected = self.scenario.tables.step(node, action)
        return action

    def seen_scenario(self, observation: dict) -> Scenario:
        """The scenario as the responder knows it: with the hazards its observation marks."""
        marks = observation.get("hazards")
        if marks is None or not marks.any():
            return self.scenario
        nodes = self.scenario.tables.nodes
        return self.scenario.avoiding(nodes[int(i)] for i in np.flatnonzero(marks))
