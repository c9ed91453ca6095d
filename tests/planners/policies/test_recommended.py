"""The ``recommended`` policy plays the configuration chosen for the episode's size."""

from __future__ import annotations

import pytest

from airsar_marl import Sensor, make_scenario
from evaluation.running.episode import run_episode
from planners import EpisodeSetup, Lookahead, POMCPPlanner, make_policy, recommended_config
from planners.policies.recommended import MAX_OUTCOMES, POMCP_DEADLINE, move_outcomes


@pytest.mark.parametrize(("team", "sensor_range", "expected"), [
    (1, 0, "lookahead"), (3, 0, "lookahead"), (4, 0, "pomcp"), (1, 1, "lookahead"),
    (2, 1, "pomcp"), (1, 2, "pomcp")])
def test_the_choice_follows_what_a_move_can_show(team, sensor_range, expected):
    """On a 4-connected grid a range-1 sensor sees up to 5 nodes, range 2 up to 13: the
    lookahead branches on each responder unseen or seen at each, so its cost grows as
    (1 + seen nodes) ** team; with a range-0 sensor, 2 ** team."""
    sc = make_scenario("large")
    setup = EpisodeSetup(sc, ("goal_seeker",) * team, sensor=Sensor(range=sensor_range))
    name, params = recommended_config(setup)
    assert name == expected
    visible = {0: 1, 1: 5, 2: 13}[sensor_range]
    assert (move_outcomes(team, visible) <= MAX_OUTCOMES) == (name == "lookahead")
    assert params == ({"depth": 1} if name == "lookahead" else POMCP_DEADLINE)


@pytest.mark.parametrize(("preset", "expected"), [
    ("small", "lookahead"), ("cross", "lookahead"), ("large", "lookahead"),
    ("random64", "lookahead"), ("building", "watch")])
def test_each_preset_gets_the_drone_measured_best_on_it(preset, expected):
    """The paper's team of one, range 0: the watch planner where the plan is wide and the
    candidates few (building), the lookahead on the small maps and where candidates are many."""
    assert recommended_config(EpisodeSetup(make_scenario(preset), ("goal_seeker",)))[0] == \
        expected


def test_it_plays_the_chosen_policy_move_for_move():
    sc = make_scenario("cross")
    policy = make_policy("recommended")
    mine = run_episode(sc, policy, ["goal_seeker"], seed=5, max_steps=15)
    theirs = run_episode(sc, Lookahead(depth=1), ["goal_seeker"], seed=5, max_steps=15)
    assert mine.trajectory == theirs.trajectory
    assert policy.info["policy"] == "lookahead" and "action_costs" in policy.info
    building = make_scenario("building")
    mine = run_episode(building, policy, ["goal_seeker"], seed=5, max_steps=15)
    theirs = run_episode(building, make_policy("watch"), ["goal_seeker"], seed=5, max_steps=15)
    assert mine.trajectory == theirs.trajectory and mine.played == {"name": "watch"}
    assert policy.belief is policy.chosen.belief
    policy.reset(EpisodeSetup(building, ("goal_seeker",) * 4))  # a team too many to branch on
    assert isinstance(policy.chosen, POMCPPlanner)
    assert {k: getattr(policy.chosen.config, k) for k in POMCP_DEADLINE} == POMCP_DEADLINE


def test_the_chosen_policy_is_kept_between_episodes_of_one_kind():
    sc = make_scenario("small")
    policy = make_policy("recommended")
    policy.reset(sc, seed=1)
    first = policy.chosen
    policy.reset(sc, seed=2)
    assert policy.chosen is first and policy.step == 0
    policy.reset(sc, seed=2, n_responders=4)
    assert isinstance(policy.chosen, POMCPPlanner)
    with pytest.raises(RuntimeError, match="reset"):
        make_policy("recommended").act([0, -1, -1])


def test_on_a_big_map_with_few_candidates_it_plays_the_watch_planner():
    from airsar_marl import scenario_from_graph, square_grid
    from planners.policies.recommended import WATCH_MAX_CANDIDATES, WATCH_MIN_NODES

    grid = square_grid(23)  # 529 cells
    assert grid.number_of_nodes() >= WATCH_MIN_NODES
    few = scenario_from_graph(grid, targets=4, seed=1)
    many = scenario_from_graph(grid, targets=WATCH_MAX_CANDIDATES + 1, seed=1)
    assert recommended_config(EpisodeSetup(few, ("goal_seeker",)))[0] == "watch"
    assert recommended_config(EpisodeSetup(many, ("goal_seeker",)))[0] == "lookahead"
    # a team, or a sensor that sees further, keeps the rules measured for them
    assert recommended_config(EpisodeSetup(few, ("goal_seeker",) * 2))[0] == "lookahead"
    assert recommended_config(EpisodeSetup(few, ("goal_seeker",), sensor=Sensor(range=1)))[0] == \
        "lookahead"
    # a camera: the watch planner for one responder, POMCP for a team
    camera = Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2)
    assert recommended_config(EpisodeSetup(few, ("goal_seeker",), sensor=camera))[0] == "watch"
    assert recommended_config(EpisodeSetup(few, ("goal_seeker",) * 2, sensor=camera))[0] == \
        "pomcp"
    policy = make_policy("recommended")
    result = run_episode(few, policy, ["goal_seeker"], seed=3)
    assert result.played == {"name": "watch"} and policy.chosen.name == "watch"
