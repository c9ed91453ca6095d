"""Cost-based goal recognition: which candidate is a responder heading for, judged only by
how efficient its observed path is for each candidate.

Two scores, both from shortest-path costs ``c`` on the scenario's graph:

* :func:`efficiency_ratio`, the paper's rule for rebuilding ``aF`` (Ramirez & Geffner 2009):
  ``c(l_old, g) / (c(l_old, l*) + c(l*, g))``, 1 for a detour-free path.
* :class:`CostGoalRecognizer`, Masters & Sardina 2017 ("Cost-based goal recognition for
  path-planning", AAMAS): with cost difference ``d = cost(observed path) + c(last, g) -
  c(start, g)``, P(path | g) = 1 / (1 + exp(beta * d)) and P(g | path) is proportional to
  P(g) P(path | g). The observed path's cost is the sum of costs between consecutive
  sightings, so only sightings are needed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Hashable, Mapping, Sequence

import numpy as np

from airsar_marl import Scenario

Node = Hashable


def efficiency_ratio(scenario: Scenario, previous: int, seen: int, goal: int) -> float:
    """The paper's weight of goal node index ``goal`` for a responder last at ``previous``
    and now seen at ``seen``."""
    tb = scenario.tables
    detour = tb.distance(previous, seen) + tb.distance(seen, goal)
    return 1.0 if detour == 0 else tb.distance(previous, goal) / detour


class CostGoalRecognizer:
    """P(goal | observed responder path) over a scenario's candidate targets.

    Args:
        scenario: the world and its candidates.
        beta: rationality; 0 ignores the path, large values trust only efficient paths.
    """

    def __init__(self, scenario: Scenario, beta: float = 1.0) -> None:
        if not math.isfinite(beta) or beta < 0:
            raise ValueError(f"beta must be a finite number >= 0, got {beta!r}")
        self.scenario = scenario
        self.beta = float(beta)

    def cost_difference(self, path: Sequence[int], goal: int) -> float:
        """Extra cost of reaching node index ``goal`` through the observed ``path`` (node
        indices, start first) instead of directly."""
        tb = self.scenario.tables
        observed = sum(tb.distance(a, b) for a, b in itertools.pairwise(path))
        return observed + tb.distance(path[-1], goal) - tb.distance(path[0], goal)

    def likelihoods(self, path: Sequence[int]) -> np.ndarray:
        """P(path | g) for every candidate g."""
        if len(path) == 0:
            raise ValueError("the observed path is empty")
        diffs = np.array([self.cost_difference(path, int(g))
                          for g in self.scenario.tables.target_index], dtype=float)
        # 1 / (1 + exp(beta d)), written to stay finite for large beta * d
        return np.exp(-np.logaddexp(0.0, self.beta * diffs))

    def posterior(self, path: Sequence[Node], prior: Sequence[float] | None = None
                  ) -> dict[Node, float]:
        """P(g | path) for a path of nodes (start first), under ``prior`` (default the
        scenario's target prior)."""
        tb = self.scenario.tables
        indices = []
        for t, node in enumerate(path):
            if node not in tb.index:
                raise ValueError(f"path step {t}: {node!r} is not a node of the map")
            indices.append(tb.index[node])
        weights = self.posterior_weights(indices, prior)
        return {g: float(w) for g, w in zip(self.scenario.targets, weights, strict=True)}

    def posterior_weights(self, path: Sequence[int], prior: Sequence[float] | None = None
                          ) -> np.ndarray:
        prior_arr = np.asarray(self.scenario.target_prior if prior is None else prior, float)
        weights = prior_arr * self.likelihoods(path)
        total = weights.sum()
        return weights / total if total > 0 else prior_arr / prior_arr.sum()


def mixture_weight(score, starts: Mapping[int, float], seen: int, goal: int) -> float:
    """``score(previous, seen, goal)`` averaged over a distribution of previous nodes."""
    return sum(p * score(previous, seen, goal) for previous, p in starts.items())
