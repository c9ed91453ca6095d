"""The drone's hazard map against enumeration of every hazard layout, and the responders'
predictions after the marks they know."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import responders
from airsar_marl import DRONE, Sensor, make_scenario
from airsar_marl.hazards import Hazards, default_hazards
from airsar_marl.presets import scenario_from_graph
from evaluation.running.episode import Episode
from planners import make_belief, make_policy
from planners.beliefs.hazard_map import HazardMap


def tiny():
    """A path of seven nodes, the drone at one end, the only candidate at the other."""
    graph = nx.path_graph(7)
    return scenario_from_graph(graph, drone_start=0, responder_starts=[1], targets=[6],
                               max_steps=20, name="tiny-path")


@st.composite
def histories(draw):
    sc = tiny()
    n = sc.tables.n_nodes
    prior = draw(st.lists(st.sampled_from([0.0, 0.1, 0.3, 0.5, 0.8]), min_size=n, max_size=n))
    detection = draw(st.sampled_from([0.4, 0.7, 1.0]))
    sensor = Sensor(range=draw(st.integers(0, 2)), detection_prob=detection)
    layer = Hazards(prior_map=tuple((sc.tables.nodes[i], p) for i, p in enumerate(prior)))
    truth = [draw(st.booleans()) and layer.prior(sc)[i] > 0 for i in range(n)]
    rng = np.random.default_rng(draw(st.integers(0, 10**6)))
    marked: set[int] = set()
    steps = []
    n_drones = draw(st.integers(1, 3))  # a fleet that shares its sightings
    for _ in range(draw(st.integers(1, 6))):
        drones = [int(d) for d in rng.integers(n, size=n_drones)]
        for drone in drones:  # the environment's own sensing, drone by drone
            for cell in sensor.reach(sc.tables, drone):
                if truth[cell] and cell not in marked and rng.random() < detection:
                    marked.add(cell)
        if rng.random() < 0.3:  # a responder harmed by a hazard marks it
            hazards = [i for i in range(n) if truth[i]]
            if hazards:
                marked.add(int(rng.choice(hazards)))
        safe = [i for i in range(n) if not truth[i]]
        seen = [int(rng.choice(safe))] if safe and rng.random() < 0.5 else [-1]
        steps.append((drones, frozenset(marked), seen))
    return sc, layer, sensor, steps


def enumerated(sc, layer, sensor, steps):
    """P(hazard) per cell by summing over all 2^n layouts."""
    n = sc.tables.n_nodes
    prior = layer.prior(sc)
    d = sensor.detection_prob
    total = np.zeros(n)
    norm = 0.0
    for layout in itertools.product([0, 1], repeat=n):
        weight = float(np.prod([prior[i] if h else 1 - prior[i] for i, h in enumerate(layout)]))
        for drones, marked, seen in steps:
            if any(not layout[c] for c in marked):
                weight = 0.0
            for cell in (c for drone in drones for c in sensor.reach(sc.tables, drone)):
                if cell not in marked and layout[cell]:
                    weight *= 1 - d
            for cell in seen:
                if cell >= 0 and cell not in marked and layout[cell]:
                    weight = 0.0
        total += weight * np.array(layout)
        norm += weight
    return total / norm


@settings(max_examples=150, deadline=None)
@given(histories())
def test_the_hazard_map_equals_enumeration_of_every_layout(history):
    sc, layer, sensor, steps = history
    belief = HazardMap(layer, sc, sensor)
    for drones, marked, seen in steps:
        belief.observe(drones, marked, seen)
    np.testing.assert_allclose(belief.probabilities, enumerated(sc, layer, sensor, steps),
                               atol=1e-12)


def detour():
    graph = nx.Graph([("S", "a"), ("a", "H"), ("H", "b"), ("b", "T"),
                      ("S", "c"), ("c", "d"), ("d", "e"), ("e", "f"), ("f", "T"), ("D", "S")])
    return scenario_from_graph(graph, drone_start="D", responder_starts=["S"], targets=["T"],
                               max_steps=30, name="detour")


@pytest.mark.parametrize("belief_name", ["cF", "aF"])
def test_the_filter_predicts_the_responders_around_the_marks_they_know(belief_name):
    """Unseen, a goal seeker that knows H is marked is where the model on the scenario that
    avoids H puts it: the filter's marginal after k steps equals the k-step distribution of
    the model compiled there (and none of it passes H)."""
    sc = detour()
    model = responders.make("goal_seeker", p_still=0.4, p_direct=1.0)
    belief = make_belief(belief_name, sc, [model])
    h = sc.tables.index["H"]
    belief.adopt_marks(frozenset({h}))
    drone = sc.tables.index["D"]
    compiled = model.compile(sc.avoiding(["H"]))
    n = sc.tables.n_nodes
    step = np.zeros((n, n))
    for i in range(n):
        for (j, _), p in compiled.successors(0, 0, i).items():
            step[i, j] += p
    want = np.zeros(n)
    want[sc.tables.index["S"]] = 1.0
    for _ in range(4):
        belief.update(0, {"observation": np.array([drone, -1, -1]),
                          "action_mask": sc.tables.action_mask[drone]})
        want = want @ step
        np.testing.assert_allclose(belief.responder_weights(0), want, atol=1e-12)
    assert belief.responder_weights(0)[h] == 0.0


def test_a_drone_in_an_episode_with_hazards_predicts_with_the_marks_and_keeps_the_map():
    sc = make_scenario("building")
    policy = make_policy("lookahead", depth=1)
    episode = Episode(sc, policy, ["goal_seeker"], seed=3, sensor=Sensor(range=1),
                      hazards=default_hazards("building"))
    saw_marks = False
    while not episode.done:
        episode.step()
        if episode.done:
            break
        marked = episode.env.marked
        assert policy.belief.fm.marked == marked
        assert policy.hazard_map.marked == marked
        assert np.all(policy.hazard_map.probabilities[list(marked)] == 1.0)
        reach = Sensor(range=1).reach(sc.tables, int(episode.env.state()[0]))
        unmarked = [c for c in reach if c not in marked]
        assert np.all(policy.hazard_map.probabilities[unmarked] == 0.0)  # seen safe
        assert episode.obs[DRONE]["hazards"].sum() == len(marked)
        saw_marks |= bool(marked)
    assert saw_marks
