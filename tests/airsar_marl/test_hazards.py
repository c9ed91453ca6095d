"""Hazards in the world: the prior and its draws, the marks, the harm, the responders that heed
the marks, and the episodes of before when hazards are off."""

from __future__ import annotations

import functools
import hashlib
import json
import warnings

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import responders
from airsar_marl import DRONE, SearchRescueEnv, Sensor, make_scenario, parallel_env
from airsar_marl.hazards import (
    MAX_PRIOR,
    PRESET_HAZARDS,
    Hazards,
    default_hazards,
    parse_hazards,
)
from airsar_marl.presets import scenario_from_graph
from responders.team_episode import TeamEpisode


@pytest.fixture(autouse=True)
def _no_pettingzoo_warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def detour_scenario():
    """A corridor S - a - H - b - T with a detour S - c - d - e - f - T around H: the goal
    seeker's one short path crosses H."""
    graph = nx.Graph([("S", "a"), ("a", "H"), ("H", "b"), ("b", "T"),
                      ("S", "c"), ("c", "d"), ("d", "e"), ("e", "f"), ("f", "T")])
    graph.add_edge("D", "S")
    return scenario_from_graph(graph, drone_start="D", responder_starts=["S"],
                               targets=["T"], max_steps=30, name="detour")


def walk(marked: bool, model: str = "goal_seeker"):
    """One episode of the detour with the hazard at H, marked from the start or not; the
    drone stays at its start (it never senses H). Returns the responder's path and the env."""
    sc = detour_scenario()
    team = TeamEpisode(sc, [responders.make(model, p_still=0.0, p_direct=1.0)],
                       hazards=Hazards(density=0.0))
    team.reset(0, options={"hazards": ["H"], "marked": ["H"] if marked else []})
    path = [sc.tables.nodes[team.env.state()[1]]]
    while not team.done and len(path) < 12:
        team.step({DRONE: 0})
        path.append(sc.tables.nodes[team.env.state()[1]])
        if path[-1] == "T":
            break
    return path, team.env


def test_a_responder_takes_the_detour_around_a_marked_hazard_and_is_harmed_without_the_mark():
    heeding, env = walk(marked=True)
    assert heeding[:6] == ["S", "c", "d", "e", "f", "T"] and "H" not in heeding
    assert env.harm_counts == (0,) and env.harms == []
    unwarned, env = walk(marked=False)
    assert unwarned[:4] == ["S", "a", "H", "b"]
    assert env.harm_counts == (1,) and env.harms == [(2, 0, env.tables.index["H"])]
    assert env.marked == {env.tables.index["H"]}  # harm marks the hazard for everyone


def test_harm_is_counted_once_per_responder_and_hazard():
    """A responder that stays on a hazard, leaves it and comes back is harmed by it once;
    two responders on it are harmed once each."""
    sc = detour_scenario()
    env = SearchRescueEnv(sc, n_responders=2, hazards=Hazards(density=0.0))
    env.reset(seed=1, options={"hazards": ["a", "H"], "responder_starts": ["S", "S"]})
    tb = sc.tables

    def toward(r, node):
        here = env.state()[1 + r]
        return next(a for a in range(tb.n_actions)
                    if tb.action_mask[here, a] and tb.action_next[here, a] == tb.index[node])

    moves = [("a", "S"), ("a", "a"), ("S", "a"), ("a", "H"), ("H", "H"), ("a", "b")]
    for first, second in moves:
        _, _, _, _, infos = env.step({DRONE: 0, "responder_0": toward(0, first),
                                      "responder_1": toward(1, second)})
    assert env.harm_counts == (2, 2)
    assert [(r, tb.nodes[n]) for _, r, n in env.harms] == [(0, "a"), (1, "a"), (1, "H"),
                                                            (0, "H")]
    assert infos["responder_1"]["harm"] == 2 and infos["responder_1"]["harmed"] is None


def test_every_agent_hears_where_a_responder_was_harmed_on_the_step_it_was():
    sc = detour_scenario()
    env = SearchRescueEnv(sc, n_responders=2, hazards=Hazards(density=0.0))
    obs, _ = env.reset(seed=1, options={"hazards": ["a"], "responder_starts": ["S", "S"]})
    tb = sc.tables
    assert all(o["harmed"].tolist() == [-1, -1] for o in obs.values())
    into_a = next(a for a in range(tb.n_actions) if tb.action_next[tb.index["S"], a]
                  == tb.index["a"] and tb.action_mask[tb.index["S"], a])
    obs, *_ = env.step({DRONE: 0, "responder_0": 0, "responder_1": into_a})
    assert all(o["harmed"].tolist() == [-1, tb.index["a"]] for o in obs.values())
    assert all(env.observation_space(agent).contains(o) for agent, o in obs.items())
    obs, *_ = env.step({DRONE: 0, "responder_0": into_a, "responder_1": 0})
    assert all(o["harmed"].tolist() == [tb.index["a"], -1] for o in obs.values())
    obs, *_ = env.step({DRONE: 0, "responder_0": 0, "responder_1": 0})  # harmed before
    assert all(o["harmed"].tolist() == [-1, -1] for o in obs.values())


def test_the_drone_marks_the_hazards_in_its_sensor_s_reach():
    sc = detour_scenario()
    env = SearchRescueEnv(sc, hazards=Hazards(density=0.0), sensor=Sensor(range=2))
    obs, _ = env.reset(seed=0, options={"hazards": ["a", "e"]})
    tb = sc.tables
    assert env.marked == {tb.index["a"]}  # two hops from the drone's start; e is four
    assert obs[DRONE]["hazards"][tb.index["a"]] == 1 == obs["responder_0"]["hazards"][
        tb.index["a"]]
    assert obs["responder_0"]["hazards"].sum() == 1
    unsure = SearchRescueEnv(sc, hazards=Hazards(density=0.0),
                             sensor=Sensor(range=2, detection_prob=0.5))
    seen = []
    for s in range(400):
        unsure.reset(seed=s, options={"hazards": ["a"]})
        seen.append(tb.index["a"] in unsure.marked)
    share = np.mean(seen)
    assert abs(share - 0.5) < 4 * np.sqrt(0.25 / 400)


def test_hazard_draws_follow_the_seed_and_the_prior():
    sc = make_scenario("building")
    layer = default_hazards("building")
    draws = [SearchRescueEnv(sc, hazards=layer) for _ in range(2)]
    cells = []
    for env in draws:
        env.reset(seed=7)
        cells.append(env.hazard_cells)
    assert cells[0] == cells[1]
    draws[0].reset(seed=8)
    assert draws[0].hazard_cells != cells[0]
    prior = layer.prior(sc)
    tb = sc.tables
    never = [tb.index[n] for n in (sc.drone_start, *sc.responder_starts, *sc.targets)]
    assert np.all(prior[never] == 0) and prior.max() <= MAX_PRIOR
    allowed = np.ones(tb.n_nodes, dtype=bool)
    allowed[never] = False
    assert prior[allowed].mean() == pytest.approx(layer.density, rel=1e-6)
    # the draws' frequency per cell follows the prior (a binomial per cell)
    rng = np.random.default_rng(0)
    n = 2000
    counts = sum(layer.draw(sc, rng).astype(int) for _ in range(n))
    sd = np.sqrt(prior * (1 - prior) / n)
    assert np.all(np.abs(counts / n - prior) <= 5 * sd + 1e-12)


def test_the_clustered_prior_is_highest_near_its_centres_and_the_same_for_every_episode():
    sc = make_scenario("random64")
    layer = PRESET_HAZARDS["random64"]
    again = Hazards(**layer.config())
    assert np.array_equal(layer.prior(sc), again.prior(sc))
    prior = layer.prior(sc)
    assert prior.max() > 3 * layer.density  # concentrated, not uniform


@pytest.mark.parametrize(("spec", "want"), [
    ("none", None), ("off", None), ("uniform:0.1", Hazards(0.1)),
    ("clusters:0.05", Hazards(0.05, "clusters")),
    ("clusters:0.05:4", Hazards(0.05, "clusters", 4)),
    ("clusters:0.02:4:6", Hazards(0.02, "clusters", 4, 6)),
    ({"density": 0.2}, Hazards(0.2)),
])
def test_hazard_specs(spec, want):
    assert parse_hazards(spec) == want


@pytest.mark.parametrize(("spec", "fragment"), [
    ("uniform", "give none, default"), ("clusters:x", "the density is a number"),
    ("uniform:0.1:3", "too many fields"), ("uniform:1.5", r"density must be a number in"),
    ("clusters:0.1:0", "clusters=0"), ("default", "needs the scenario"),
    ({"density": 0.1, "shape": "x"}, "shape"), ("missing.json", "does not exist"),
])
def test_bad_hazard_specs_are_refused_by_name(spec, fragment):
    with pytest.raises(ValueError, match=fragment):
        parse_hazards(spec)


@settings(max_examples=60, deadline=None)
@given(st.floats(0, MAX_PRIOR, allow_nan=False), st.sampled_from(["uniform", "clusters"]),
       st.integers(1, 9), st.integers(1, 9))
def test_a_layer_s_config_reads_back_as_the_layer(density, layout, clusters, radius):
    layer = Hazards(density, layout, clusters, radius)
    back = parse_hazards(layer.config())
    sc = make_scenario("small")
    assert back.prior(sc).tolist() == layer.prior(sc).tolist()
    assert back.config() == layer.config()


def test_a_prior_map_from_a_file(tmp_path):
    sc = make_scenario("small")
    cell = next(n for n in sc.tables.nodes if n not in sc.targets and n != sc.drone_start
                and n not in sc.responder_starts)
    path = tmp_path / "prior.json"
    path.write_text(json.dumps([[list(cell), 0.7], [list(sc.targets[0]), 0.9]]))
    layer = parse_hazards(str(path))
    prior = layer.prior(sc)
    assert prior[sc.tables.index[cell]] == 0.7 and prior.sum() == pytest.approx(0.7)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([[[99, 99], 0.5]]))
    with pytest.raises(ValueError, match=r"\(99, 99\) is not a node"):
        parse_hazards(str(bad)).prior(sc)


def test_with_hazards_off_the_episodes_are_those_of_before():
    """A fingerprint of twelve episodes (two responders, a noisy sensor of range 1, the
    drone moving at random) recorded before hazards existed."""
    digest = hashlib.sha256()
    for scenario in ("building", "small"):
        team = TeamEpisode(scenario, [responders.make("goal_seeker"),
                                      responders.make("noisy_rational")],
                           sensor_range=1, detection_prob=0.7)
        for seed in range(6):
            team.reset(seed)
            moves = np.random.default_rng(seed)
            while not team.done:
                assert set(team.obs[DRONE]) == {"observation", "action_mask"}
                mask = team.obs[DRONE]["action_mask"]
                team.step({DRONE: int(moves.choice(np.flatnonzero(mask)))})
                digest.update(team.env.state().tobytes())
                digest.update(np.concatenate([team.obs[a]["observation"]
                                              for a in team.obs]).tobytes())
    assert digest.hexdigest()[:16] == "32dfd7c8e7390c97"


@pytest.mark.parametrize(("scenario", "n"), [("small", 2), ("building", 1)])
def test_pettingzoo_s_api_tests_pass_with_hazards(scenario, n):
    make = functools.partial(parallel_env, scenario=scenario, n_responders=n,
                             hazards="default", sensor_range=1)
    parallel_api_test(make(), num_cycles=200)
    api_test(parallel_to_aec(make()), num_cycles=100)
    parallel_seed_test(make, 100)


def test_a_heedless_responder_walks_into_marks_as_often_as_it_ignores_them():
    harmed = 0
    for seed in range(200):
        sc = detour_scenario()
        team = TeamEpisode(sc, [responders.from_config(
            {"model": "heedless", "base": {"model": "goal_seeker", "p_still": 0.0,
                                           "p_direct": 1.0}, "p_ignore": 0.5})],
            hazards=Hazards(density=0.0))
        team.reset(seed, options={"hazards": ["H"], "marked": ["H"]})
        for _ in range(8):
            team.step({DRONE: 0})
            if team.done:
                break
        harmed += team.env.harm_counts[0]
    # from S it steps to a (toward H) with 1/2, else onto the detour (safe for good); from a
    # into H with 1/2, else back to S: harmed with p = 1/2 (1/2 + p/2), p = 1/3 (within the
    # 8 steps: 0.332), and never twice
    p = 1 / 3
    assert abs(harmed / 200 - p) < 4 * np.sqrt(p * (1 - p) / 200)
