"""``recommended``: the strongest configuration measured for a scenario's size, chosen when the
episode starts, so that a user who names no planner gets the best drone we know within about
10 ms per decision on a 2-core machine (20 on maps of thousands of cells).

On real maps (the MovingAI benchmark maps: hundreds to tens of thousands of cells, four
candidates, one responder, the range-0 sensor) the lookahead one move deep plays the blind
sweep move for move: a sighting there is worth walking several steps for, which no one-move
plan sees. There it is the ``watch`` planner, which plans walks to the responder's routes and
waits there. On the presets, whose candidates are many and close, it is the lookahead, which
matched or beat the watch planner on ``small``, ``large`` (22.4 steps against 26.5, 100
episodes) and ``cross``. On ``building`` the watch planner now plays better (38.5 steps against
41.6, 300 paired episodes), but ``recommended`` keeps the lookahead there: it is the drone the
browser study's ``building`` case and the shipped learned ``building`` drone (a copy of this
one, then trained) were made with. Name ``watch`` to play it there.

What was measured (the paper's responder as the true and the assumed model, fresh seeds; the
documentation's benchmarks page has the figures): the exact lookahead one move deep,
whose leaves are the best candidate tour, matched or beat POMCP with the deadline objective and
tour leaves at an 8 ms budget on ``small``, ``large``, ``building`` and ``random64``; deeper
lookahead did not pay. Its cost grows with the observations a move can bring (each responder
seen in sensor range or not, the target there or not), so large teams or sensors get the POMCP
configuration, whose time is bounded by its budget.
"""

from __future__ import annotations

from typing import Any

from planners.drone_policy import DelegatingPolicy, DronePolicy, EpisodeSetup
from planners.policies.lookahead import Lookahead
from planners.policies.watch import Watch
from planners.pomcp.planner import POMCPPlanner

#: the POMCP configuration for teams and sensors the lookahead cannot afford: a simulation
#: count, not a time budget, so that a seed gives the same episode on any machine (100 took
#: 7 ms a step on random64 with three responders while node beliefs were exact, and 1.5 ms
#: with the default node-belief tolerance; 400, at 3.9 ms with four responders, did not play
#: better there on 20 episodes)
POMCP_DEADLINE: dict[str, Any] = {"objective": "deadline", "leaf": "tour", "ucb_c": 0.1,
                                  "max_depth": None, "simulations": 100}
#: the lookahead's limit: observations a move can bring (its cost grows with them). Per step,
#: belief update included (2026-12-16): three responders (8) 3.8 ms on random64; four (16) 5.4
#: on building and 6.8 on random64, five (32) 10.3 on building. Four would fit the budget, and
#: matched POMCP there on 20-30 episodes, too few to move the limit on
MAX_OUTCOMES = 8
#: the watch planner's ground: at least this many cells ...
WATCH_MIN_NODES = 500
#: ... and at most this many candidates (its tours are exact over orders, and the presets with
#: more, random64's ten among them, did better with the lookahead)
WATCH_MAX_CANDIDATES = 6


def move_outcomes(n_responders: int, visible_nodes: int) -> int:
    """How many responder observations one move can bring at most: each responder unseen or
    seen at one of the ``visible_nodes`` nodes in sensor range."""
    return (1 + visible_nodes) ** n_responders


def recommended_config(setup: EpisodeSetup) -> tuple[str, dict[str, Any]]:
    """The policy name and parameters ``recommended`` plays in an episode of ``setup``."""
    tb = setup.scenario.tables
    visible = 1
    if setup.sensor.range > 0:  # the widest view any node gives
        visible = max(len(setup.sensor.reach(tb, i)) for i in range(tb.n_nodes))
    if len(setup.assumed_models) == 1 and setup.sensor.range == 0 and \
            tb.n_nodes >= WATCH_MIN_NODES and len(tb.target_index) <= WATCH_MAX_CANDIDATES:
        return "watch", {}
    if move_outcomes(len(setup.assumed_models), visible) <= MAX_OUTCOMES:
        return "lookahead", {"depth": 1}
    return "pomcp", dict(POMCP_DEADLINE)


class Recommended(DelegatingPolicy):
    """The drone policy ``recommended``: at every reset it builds the configuration
    :func:`recommended_config` names for the episode and plays it; ``chosen`` is that policy
    (its belief is this one's) and :attr:`played` its entry."""

    name = "recommended"

    def _delegate(self, setup: EpisodeSetup) -> tuple[dict[str, Any], DronePolicy]:
        name, params = recommended_config(setup)
        entry = {"name": name, **params}
        if entry == self._chosen_entry and self.chosen is not None:
            return entry, self.chosen  # kept: POMCP keeps its trees between episodes
        return entry, {"lookahead": Lookahead, "watch": Watch}.get(name, POMCPPlanner)(**params)
