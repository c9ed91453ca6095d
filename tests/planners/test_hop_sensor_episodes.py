"""The hop sensor's episodes are fixed: recorded steps, success and harm for the same seeds,
across planners, beliefs, hazards and sensors that miss, so that a change to how sensing is
compiled cannot move them unseen."""

from __future__ import annotations

import pytest

from airsar_marl import Sensor, make_scenario
from airsar_marl.hazards import default_hazards
from evaluation.running.episode import run_episodes
from planners import make_policy

SENSORS = [Sensor(), Sensor(range=1, detection_prob=0.8), Sensor(range=2)]

RECORDED = [
    ("building", "watch", {}, 0, False,
     [(28, True, 0), (22, True, 0), (60, True, 0), (60, True, 0)]),
    ("building", "watch", {}, 1, False,
     [(22, True, 0), (27, True, 0), (26, True, 0), (57, True, 0)]),
    ("building", "watch", {}, 2, False,
     [(34, True, 0), (18, True, 0), (30, True, 0), (44, True, 0)]),
    ("building", "lookahead", {}, 1, False,
     [(34, True, 0), (14, True, 0), (33, True, 0), (27, True, 0)]),
    ("building", "pomcp", {"simulations": 60}, 1, True,
     [(47, True, 2), (45, True, 0), (46, True, 2), (60, False, 0)]),
    ("building", "pomcp", {"simulations": 60, "belief": "particles"}, 1, False,
     [(19, True, 0), (13, True, 0), (60, False, 0), (32, True, 0)]),
    ("building", "scout", {}, 2, True,
     [(35, True, 1), (21, True, 0), (29, True, 0), (23, True, 0)]),
    ("small", "informed", {}, 0, False,
     [(16, True, 0), (8, True, 0), (6, True, 0), (6, True, 0)]),
    ("small", "pomcp", {"simulations": 80}, 1, False,
     [(16, False, 0), (4, True, 0), (12, True, 0), (16, False, 0)]),
]


@pytest.mark.parametrize(("scenario", "policy", "params", "sensor", "hazards", "recorded"),
                         RECORDED)
def test_the_hop_sensor_plays_the_recorded_episodes(scenario, policy, params, sensor, hazards,
                                                    recorded):
    sc = make_scenario(scenario)
    results = run_episodes(sc, make_policy(policy, **params), ["goal_seeker"], 4, seed=3,
                           sensor=SENSORS[sensor],
                           hazards=default_hazards(scenario) if hazards else None)
    assert [(r.steps, r.success, r.harms) for r in results] == recorded
