"""``recommended``: the strongest configuration measured for a kind of scenario, chosen when
the episode starts, so that a user who names no planner gets the best drone we know within
about 10 ms per decision on a 2-core machine (20 on maps of thousands of cells).

Where the floor plan is wide and the candidates few (at least :data:`WATCH_MIN_NODES` cells,
at most :data:`WATCH_MAX_CANDIDATES` candidates, one responder, the range-0 sensor or a camera,
``los``: ``building`` and the MovingAI maps), a sighting is worth walking several steps for,
which no one-move plan sees: there it is the ``watch`` planner, which plans walks to the
responder's routes and waits there (its cost grows with the camera's view, one responder at a
time). On smaller maps, or with more candidates (``small``, ``cross``, ``large``,
``random64``), it is the exact lookahead one move deep, whose leaves are the best candidate
tour. Its cost grows with the observations a move can bring (each responder seen in sensor
range or not, the target there or not), so large teams or sensors get the POMCP
configuration, whose time is bounded by its budget. The documentation's benchmarks page has
the measurements behind each choice and the commands that repeat them.

A study or a recipe that must keep its drone while this choice improves names that drone
(``{"name": "lookahead", "depth": 1}``), not ``recommended``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.drone_policy import DelegatingPolicy, DronePolicy, EpisodeSetup
from planners.policies.lookahead import Lookahead
from planners.policies.watch import Watch
from planners.pomcp.planner import POMCPPlanner

#: the POMCP configuration for teams and sensors the lookahead cannot afford: a simulation
#: count, not a time budget, so that a seed gives the same episode on any machine
POMCP_DEADLINE: dict[str, Any] = {"objective": "deadline", "leaf": "tour", "ucb_c": 0.1,
                                  "max_depth": None, "simulations": 100}
#: the lookahead's limit: observations a move can bring (its cost grows with them; 8 is three
#: responders at range 0)
MAX_OUTCOMES = 8
#: the watch planner's ground: at least this many cells (``building`` has 189, ``cross`` 85) ...
WATCH_MIN_NODES = 150
#: ... and at most this many candidates (the candidate tours are exact up to 8; ``random64``'s
#: ten and ``large``'s sixteen did better with the lookahead)
WATCH_MAX_CANDIDATES = 8


def move_outcomes(n_responders: int, visible_nodes: int) -> int:
    """How many responder observations one move can bring at most: each responder unseen or
    seen at one of the ``visible_nodes`` nodes in sensor range."""
    return (1 + visible_nodes) ** n_responders


def recommended_config(setup: EpisodeSetup) -> tuple[str, dict[str, Any]]:
    """The policy name and parameters ``recommended`` plays in an episode of ``setup``."""
    tb = setup.scenario.tables
    views = setup.sensor.views(tb)
    visible = int(np.diff(views.start).max())  # the widest view any node gives
    watches = views.hops == 0 or setup.sensor.kind == "los"
    if len(setup.assumed_models) == 1 and watches and \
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
