"""``lookahead``: exact expectimax over the drone's filter belief, a few moves deep, with the
best candidate tour as the value of a leaf.

At each decision every legal move is scored by the expected number of steps until the drone
stands on the target (a failure costs the step limit plus a penalty): the belief is branched
on every observation the move can bring (the target here or not; each responder seen, at each
node in sensor range, or not), each with the probability the belief gives it, to ``depth``
moves; below that the belief is worth its best tour (:mod:`planners.exact.values.expectimax`).
It plans for the deadline: it knows the step limit and the steps taken. A baseline users can
run, and a yardstick for POMCP.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planners.beliefs.base import Belief, DroneObservation
from planners.drone_policy import DronePolicy
from planners.exact.values.expectimax import move_costs
from planners.exact.values.tour_value import check_failure_penalty, penalty_or_limit
from planners.policy_config import PolicyConfig, command_option

#: the depths the lookahead takes (its cost grows about tenfold a move)
DEPTHS = (1, 2, 3)


@dataclass(frozen=True)
class LookaheadConfig(PolicyConfig):
    """The lookahead's parameters.

    Attributes:
        depth: moves of exact expectimax (1 to 3).
        failure_penalty: added to the step limit for an episode that fails (None: the step
            limit, so failing costs twice the limit).
    """

    depth: int = field(default=2, metadata=command_option(
        "Moves of exact expectimax, for --policy lookahead.", flag="--lookahead-depth",
        minimum=min(DEPTHS), maximum=max(DEPTHS)))
    failure_penalty: float | None = None

    def __post_init__(self) -> None:
        depth = self.depth
        if isinstance(depth, bool) or not isinstance(depth, int) or depth not in DEPTHS:
            raise ValueError(f"lookahead depth={depth!r}: must be an integer from "
                             f"{DEPTHS[0]} to {DEPTHS[-1]}")
        check_failure_penalty("lookahead", self.failure_penalty)


class Lookahead(DronePolicy):
    """``Lookahead(depth=2, failure_penalty=None)`` (:class:`LookaheadConfig`): ``depth``
    moves of exact expectimax. After each ``act``, ``info`` holds every legal move's expected
    cost."""

    name = "lookahead"
    Config = LookaheadConfig

    @property
    def depth(self) -> int:
        return self.config.depth

    @property
    def _penalty(self) -> float:
        return penalty_or_limit(self.config.failure_penalty, self.setup.limit)

    def _choose(self, obs: DroneObservation) -> int:
        costs = self.action_costs(self.belief, self.step, self.config.depth)
        self.info = {"action_costs": costs}
        return min(costs, key=lambda a: (costs[a], a))

    def action_costs(self, belief: Belief, steps_taken: int, depth: int) -> dict[int, float]:
        """Every legal move's expected cost from ``belief``, ``steps_taken`` steps in."""
        return move_costs(self.setup.scenario.tables, belief, steps_taken, self.setup.limit,
                          self._penalty, depth)
