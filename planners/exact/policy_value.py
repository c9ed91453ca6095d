"""Certified upper bounds from a drone policy's exact value: the policy followed down every
history an episode can take, each weighed by the probability the drone's exact belief gives
it, so that the expected steps are the policy's own (nothing sampled), and the optimum is at
most that.

Following every history of a long episode costs too much, so histories are followed most
probable first while the budget lasts. On a history not followed (yet), the drone tours the
candidates from its belief (:func:`planners.exact.tour_value`); on every history it
tours whenever that is worth less than following the policy on. Each is a policy a drone can
follow, so the value is a certified upper bound at every moment, and it only tightens as
histories are followed. The objective is the exact solver's: the expected number of steps
until the drone stands on the target, counting the step limit when it does not (once it sees
the target, the drone walks straight there).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor
from planners.beliefs.base import Belief, DroneObservation
from planners.beliefs.registry import make_belief
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.solver import sighted_walk
from planners.exact.values.tour_value import tour_value
from responders import ResponderModel


@dataclass(frozen=True)
class PolicyBound:
    """What evaluating a policy found: its label, the expected steps of the policy played
    (certified: a policy the drone can follow, valued exactly) and its success probability,
    the histories followed, the probability of those left to the tour, seconds, and what
    stopped it before its budget (empty: the budget, or every history followed)."""

    label: str
    upper: float
    success_prob: float
    histories: int
    open_prob: float
    seconds: float
    stopped: str = ""


class PolicyEvaluation:
    """``PolicyEvaluation(scenario, models, policy, sensor=Sensor(), limit=None,
    tour_switch=True)``: ``policy`` (a :class:`DronePolicy`, reset here) valued
    exactly under the exact filter over ``models`` (the responders' true models, which the
    policy is told it assumes), with that sensor and step limit (default: the scenario's).
    :meth:`run` follows more histories; it may be called again to follow more. With
    ``tour_switch=False`` the drone tours only where a history is not followed yet, so that
    once every history is followed the value is the policy's own.

    The policy must decide from its history alone (a seeded policy's draws are part of its
    history: :meth:`DronePolicy.fork` copies its generator). The histories begin with what
    the drone sees before its first move, where a responder start or a candidate is in
    range."""

    def __init__(self, scenario: Scenario, models: Sequence[ResponderModel | str | dict],
                 policy: DronePolicy, *, sensor: Sensor = DEFAULT_SENSOR,
                 limit: int | None = None, label: str | None = None,
                 tour_switch: bool = True) -> None:
        self.tables = scenario.tables
        self.limit = int(scenario.max_steps if limit is None else limit)
        self.label = label or policy.name
        self.tour_switch = tour_switch
        belief = make_belief("cF", scenario, list(models), sensor=sensor)
        policy.reset(EpisodeSetup(scenario, tuple(models), sensor, max_steps=self.limit))
        # per history (node): its parent, step, probability, the tour's value and success,
        # the expected cost and success of the outcomes that end the episode there, its
        # children (outcome probability, node), and its value and success as played
        self.parent: list[int] = []
        self.t: list[int] = []
        self.prob: list[float] = []
        self.tour: list[tuple[float, float]] = []
        self.ending: list[tuple[float, float]] = []
        self.children: list[list[tuple[float, int]]] = []
        self.value: list[float] = []
        self.success: list[float] = []
        #: the histories not followed yet: the policy there, the belief and the observation
        self._open: dict[int, tuple[DronePolicy, Belief, np.ndarray]] = {}
        self._queue: list[tuple[float, int]] = []
        self.histories = 0
        #: why following stopped for good (a policy's failure), and that history's probability
        self.failed = ""
        self._failed_prob = 0.0
        # the start (node 0): a chance over what the drone sees before its first move
        self._add(-1, 0, 1.0, policy, belief, None)
        self._branch(0, 0, belief.start_outcomes(), policy)
        self._back_up(0)

    def _add(self, parent: int, t: int, prob: float, policy: DronePolicy, belief: Belief,
             observation: np.ndarray | None) -> int:
        """A history not followed yet (none: the start, before its observation): valued by
        the tour from its belief."""
        n = len(self.t)
        tour = tour_value(self.tables, belief.drone, belief.target_weights(), t, self.limit,
                          0.0)
        self.parent.append(parent)
        self.t.append(t)
        self.prob.append(prob)
        self.tour.append((tour.expected_cost, tour.success_prob))
        self.ending.append((0.0, 0.0))
        self.children.append([])
        self.value.append(tour.expected_cost)
        self.success.append(tour.success_prob)
        if observation is not None:
            self._open[n] = (policy, belief, observation)
            heapq.heappush(self._queue, (-prob, n))
        return n

    def _follow(self, n: int) -> None:
        """Follow history ``n`` one move: the policy's, every observation it can bring."""
        policy, belief, observation = self._open.pop(n)
        action = policy.act(observation)
        self._branch(n, self.t[n] + 1, belief.outcomes(action), policy)
        self.histories += 1
        self._back_up(n)

    def _branch(self, n: int, t: int, outcomes: list[tuple[DroneObservation, float, Belief]],
                policy: DronePolicy) -> None:
        """History ``n`` parts by ``outcomes``, ``t`` steps in: those that show the target
        end it, the others are new histories (``policy`` forked for each)."""
        cost = success = 0.0
        going_on = []
        for obs, q, after in outcomes:
            walk = sighted_walk(self.tables, obs, t, self.limit)
            if walk is not None:  # seen: walk straight there
                cost += q * walk[0]
                success += q * walk[1]
            elif t >= self.limit:
                cost += q * self.limit
            else:
                going_on.append((q, after, obs))
        played = [policy.fork() for _ in going_on[1:]] + [policy] * bool(going_on)
        self.ending[n] = (cost, success)  # nothing failed: the history is followed
        for (q, after, obs), fork in zip(going_on, played, strict=True):
            child = self._add(n, t, self.prob[n] * q, fork, after, obs.vector())
            self.children[n].append((q, child))

    def _back_up(self, n: int) -> None:
        """From history ``n`` up: the better of following on and touring now."""
        while n >= 0:
            cost, success = self.ending[n]
            for q, child in self.children[n]:
                cost += q * self.value[child]
                success += q * self.success[child]
            self.value[n], self.success[n] = (cost, success) \
                if not self.tour_switch or cost <= self.tour[n][0] else self.tour[n]
            n = self.parent[n]

    @property
    def finished(self) -> bool:
        """Whether every history is followed (or a policy's failure stopped following)."""
        return not self._queue

    def run(self, time_budget_s: float | None = None, max_histories: int | None = None
            ) -> PolicyBound:
        """Follow histories, most probable first, until every one ends, ``time_budget_s``
        seconds pass or ``max_histories`` more are followed; the bound then. A policy that
        fails on a history stops the evaluation there, its bound kept (that history is
        toured) and the failure named."""
        start = time.perf_counter()
        followed = 0
        while self._queue and (max_histories is None or followed < max_histories) and \
                (time_budget_s is None or time.perf_counter() - start < time_budget_s):
            _, n = heapq.heappop(self._queue)
            try:
                self._follow(n)
            except Exception as exc:  # any policy's failure: the bound so far stands
                self.failed = f"{self.label} failed {self.t[n]} steps into a history: " \
                              f"{type(exc).__name__}: {exc}"
                self._failed_prob = self.prob[n]
                self._queue.clear()
                break
            followed += 1
        return PolicyBound(self.label, self.value[0], self.success[0], self.histories,
                           float(sum(self.prob[n] for n in self._open)) + self._failed_prob,
                           time.perf_counter() - start, self.failed)
