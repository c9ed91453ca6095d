"""The search kernel gives the same trees as the reference kernel it replaced, decision by
decision, where the random stream is unchanged.

``data/pomcp_reference.json`` was recorded once with the kernel as of the commit that added it
(before the search loop was restructured for speed): for each configuration, one episode with
a fixed seed, and at every decision the root's visit counts and values and the tree's size.
Optimisations must reproduce its visit counts and tree sizes exactly, and its values up to
rounding (a node's prediction, shared by its children, sums in another order than the one-pass
update); a change that alters the random stream or the arithmetic on purpose must say so and
re-record it. The cases marked ``recorded_with`` were re-recorded where the episode itself
changed. In two, rounding flips a tie between equally probable candidates: when new tree
nodes of cF beliefs with a range-0 sensor began to get their target weights alone (from the
complement of the drone's cell's mass), and (``large``) when children began to share their
parent's prediction; ``test_planner.py``'s ``test_lazy_node_weights_equal_the_full_update``
checks both against the one-pass update. In the two with a range-1 sensor, the drone's
belief began to absorb what it sees before its first move. The reference kernel kept every
state of a node's belief, so the planner here does too (``node_belief_tolerance=0``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from airsar_marl import Sensor, make_scenario
from evaluation.running.episode import run_episode
from planners.pomcp import POMCPPlanner

CASES = json.loads((Path(__file__).parent / "data" / "pomcp_reference.json").read_text())


@pytest.mark.parametrize("case", CASES, ids=[
    f"{c['scenario']}-{c['responders']}-" + "-".join(f"{v}" for v in c["config"].values())
    + ("-sensor" if c["sensor"] else "") for c in CASES])
def test_decisions_equal_the_reference_kernel(case):
    scenario = make_scenario(case["scenario"], **case["options"])
    planner = POMCPPlanner(**{"node_belief_tolerance": 0.0, **case["config"]})
    decisions = []

    def record(env, policy):
        if policy.info:
            decisions.append({k: policy.info[k] for k in case["decisions"][0]})

    result = run_episode(scenario, planner, ["goal_seeker"] * case["responders"],
                         seed=case["seed"], max_steps=case["max_steps"], on_step=record,
                         sensor=Sensor.of(range=case["sensor"].get("sensor_range"),
                                          detection_prob=case["sensor"].get("detection_prob")))
    assert [list(s) for s in result.trajectory] == case["trajectory"]
    assert len(decisions) == len(case["decisions"])
    for step, (got, want) in enumerate(zip(decisions, case["decisions"], strict=True)):
        assert got["root_visits"] == want["root_visits"], step
        assert got["root_values"] == pytest.approx(want["root_values"], rel=1e-12, abs=1e-15), \
            step
        assert (got["tree_nodes"], got["action_nodes"]) == \
            (want["tree_nodes"], want["action_nodes"]), step
