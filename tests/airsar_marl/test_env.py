from __future__ import annotations

import functools
import pickle
import types
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)
from pettingzoo.utils.conversions import parallel_to_aec

import airsar_marl
from airsar_marl import DRONE, UNSEEN, WorldState, make_scenario, parallel_env

CASES = [("small", 1), ("small", 3), ("building", 1), ("building", 3), ("cross", 2)]


@pytest.fixture(autouse=True)
def _no_pettingzoo_warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


@pytest.mark.parametrize(("scenario", "n"), CASES)
def test_parallel_api(scenario, n):
    parallel_api_test(parallel_env(scenario=scenario, n_responders=n), num_cycles=200)


@pytest.mark.parametrize(("scenario", "n"), CASES)
def test_aec_api(scenario, n):
    api_test(parallel_to_aec(parallel_env(scenario=scenario, n_responders=n)), num_cycles=200)


@pytest.mark.parametrize(("scenario", "n"), CASES)
def test_seeding(scenario, n):
    seed_test(functools.partial(airsar_marl.env, scenario=scenario, n_responders=n), 100)
    parallel_seed_test(functools.partial(parallel_env, scenario=scenario, n_responders=n), 100)


@pytest.mark.parametrize(("scenario", "n"), [("small", 1), ("random64", 3)])
def test_render(scenario, n):
    render_test(functools.partial(airsar_marl.env, scenario=scenario, n_responders=n))


@pytest.mark.parametrize(("scenario", "n"), CASES)
def test_state(scenario, n):
    state_test(airsar_marl.env(scenario=scenario, n_responders=n),
               parallel_env(scenario=scenario, n_responders=n))


@pytest.mark.parametrize("n", [1, 3])
def test_max_cycles(n):
    # On "large" every candidate is >= 8 steps from the drone: 4 random steps never find it.
    module = types.SimpleNamespace(
        parallel_env=functools.partial(parallel_env, scenario="large", n_responders=n),
        env=functools.partial(airsar_marl.env, scenario="large", n_responders=n))
    max_cycles_test(module)


def test_map_file_env_with_two_responders(maps_dir):
    env = parallel_env(scenario=str(maps_dir / "room" / "room-32-32-4.map"), n_responders=2,
                       render_mode="rgb_array")
    parallel_api_test(env, num_cycles=100)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3


def _random_rollout(env, seed, steps):
    """Observations, rewards and infos of ``steps`` random masked steps, resetting as needed."""
    rng = np.random.default_rng(seed)
    trace = []
    obs, infos = env.reset(seed=seed)
    trace.append((obs, infos))
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            trace.append((obs, infos))
            continue
        actions = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(actions)
        trace.append((obs, rew, term, trunc, infos, env.state()))
    return trace


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize(("scenario", "n"), [("small", 1), ("building", 3)])
def test_hundred_steps_across_resets_are_deterministic(scenario, n):
    one = _random_rollout(parallel_env(scenario=scenario, n_responders=n), 11, 100)
    two = _random_rollout(parallel_env(scenario=scenario, n_responders=n), 11, 100)
    assert sum(len(t) == 2 for t in one) >= 2  # the run really crossed a reset
    assert _same(one, two)
    other = _random_rollout(parallel_env(scenario=scenario, n_responders=n), 12, 100)
    assert not _same(one, other)


def test_observation_layout_and_infos():
    env = parallel_env(scenario="small", n_responders=2)
    obs, infos = env.reset(seed=0, options={"target": (0, 4),
                                            "responder_starts": [(2, 1), (2, 2)]})
    tb = env.tables
    idx = tb.index
    # drone at the centre shares its node with responder_1 only
    assert obs[DRONE]["observation"].tolist() == [idx[(2, 2)], UNSEEN, idx[(2, 2)], UNSEEN]
    assert infos[DRONE]["sightings"] == {"responder_0": None, "responder_1": (2, 2),
                                         "target": None}
    assert obs["responder_1"]["observation"].tolist() == [idx[(2, 2)], idx[(2, 2)], UNSEEN,
                                                          idx[(0, 4)]]
    assert infos["responder_0"]["believed_target"] == (0, 4)
    assert infos["responder_0"]["position"] == (2, 1)
    shapes = {o["observation"].shape for o in obs.values()}
    assert shapes == {(4,)}
    assert all(o["action_mask"].dtype == np.int8 for o in obs.values())


def test_drone_finds_target_and_everybody_is_rewarded():
    env = parallel_env(scenario="small", n_responders=2)
    env.reset(seed=0, options={"target": (0, 4)})
    stay = {a: 0 for a in env.agents}
    for action in (1, 1, 2):  # N, N, E: (2,2) -> (0,2) -> (0,3)
        obs, rew, term, trunc, infos = env.step({**stay, DRONE: action})
        assert not any(term.values()) and set(rew.values()) == {0.0}
    obs, rew, term, trunc, infos = env.step({**stay, DRONE: 2})
    assert infos[DRONE]["position"] == (0, 4)
    assert infos[DRONE]["sightings"]["target"] == (0, 4)
    assert obs[DRONE]["observation"][-1] == env.tables.index[(0, 4)]
    assert rew == dict.fromkeys(env.possible_agents, 1.0)
    assert all(term.values()) and not any(trunc.values())
    assert env.agents == [] and env.steps == 4
    with pytest.raises(ValueError, match="episode is over"):
        env.step({})


def test_truncation_at_the_step_limit():
    env = parallel_env(scenario="small", max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, _ = env.step(dict.fromkeys(env.agents, 0))
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    env = parallel_env(scenario="small")
    assert env.max_cycles == 16


def test_responder_find_option():
    env = parallel_env(scenario="small", end_on_responder_find=True)
    env.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 0)]})
    _, rew, term, _, _ = env.step({DRONE: 0, "responder_0": 1})
    assert all(term.values()) and rew["responder_0"] == 1.0
    env = parallel_env(scenario="small")
    env.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 0)]})
    _, _, term, _, _ = env.step({DRONE: 0, "responder_0": 1})
    assert not any(term.values())


def test_moving_into_a_wall_is_a_stay():
    env = parallel_env(scenario="small")
    env.reset(seed=0, options={"responder_starts": [(2, 1)]})
    stay = dict.fromkeys(env.agents, 0)
    env.step({**stay, DRONE: 4})  # W: (2, 1)
    env.step({**stay, DRONE: 4})  # W: (2, 0)
    _, _, _, _, infos = env.step({**stay, DRONE: 4})  # W: wall
    assert infos[DRONE]["position"] == (2, 0)


@pytest.mark.parametrize("action", [5, -1, 2.0, "N", None, True, np.array([1, 2])])
def test_bad_actions_raise_clear_errors(action):
    env = parallel_env(scenario="small")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="drone_0"):
        env.step({DRONE: action, "responder_0": 0})


def test_numpy_actions_are_accepted():
    env = parallel_env(scenario="small")
    env.reset(seed=0)
    env.step({DRONE: np.int64(1), "responder_0": np.array(0)})


def test_missing_and_unknown_agents():
    env = parallel_env(scenario="small")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no action for"):
        env.step({DRONE: 0})
    with pytest.raises(ValueError, match="not in the episode"):
        env.step({DRONE: 0, "responder_0": 0, "responder_7": 0})


@pytest.mark.parametrize(("kwargs", "fragment"), [
    ({"n_responders": 0}, "n_responders must be an integer >= 1"),
    ({"sensor_range": -1}, "sensor_range"),
    ({"detection_prob": 1.5}, "detection_prob"),
    ({"max_cycles": 0}, "max_cycles"),
    ({"render_mode": "video"}, "render_mode"),
    ({"scenario": "nowhere"}, "unknown scenario"),
])
def test_bad_parameters(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        parallel_env(**kwargs)


def test_bad_reset_options():
    env = parallel_env(scenario="small")
    with pytest.raises(ValueError, match="not a candidate target"):
        env.reset(seed=0, options={"target": (2, 3)})
    with pytest.raises(ValueError, match="needs 1 nodes"):
        env.reset(seed=0, options={"responder_starts": [(0, 1), (0, 2)]})


def test_sensor_range_and_detection_probability():
    env = parallel_env(scenario="large", sensor_range=2)
    _, infos = env.reset(seed=0, options={"responder_starts": [(4, 5)]})
    assert infos[DRONE]["sightings"]["responder_0"] == (4, 5)
    assert infos["responder_0"]["sightings"][DRONE] == (5, 5)
    env = parallel_env(scenario="large", sensor_range=2, detection_prob=0.5)
    seen = 0
    trials = 400
    for seed in range(trials):
        _, infos = env.reset(seed=seed, options={"responder_starts": [(4, 5)]})
        seen += infos[DRONE]["sightings"]["responder_0"] is not None
    # binomial(400, 0.5): sd 10, so +-4 sd is +-40
    assert abs(seen - trials * 0.5) <= 40
    env = parallel_env(scenario="large", sensor_range=0)
    _, infos = env.reset(seed=0, options={"responder_starts": [(4, 5)]})
    assert infos[DRONE]["sightings"]["responder_0"] is None


def test_initial_state_follows_the_priors():
    env = parallel_env(scenario="large", n_responders=2)
    counts = {}
    trials = 1600
    for seed in range(trials):
        env.reset(seed=seed)
        target = env.tables.nodes[env.state()[3]]
        counts[target] = counts.get(target, 0) + 1
    assert set(counts) == set(env.scenario.targets)
    # each of 16 targets: binomial(1600, 1/16), mean 100, sd ~9.7; 5 sd bound
    assert max(abs(c - 100) for c in counts.values()) <= 50


def test_believed_target_from_prior():
    sc = make_scenario("small")
    from dataclasses import replace
    misled = replace(sc, believed_target="prior")
    env = parallel_env(scenario=misled, n_responders=3)
    differs = 0
    for seed in range(50):
        env.reset(seed=seed)
        state = env.state()
        differs += int(np.any(state[5:] != state[4]))
    assert differs > 20  # with 4 uniform targets, P(all 3 agree with truth) = 1/64


def test_render_modes_and_heatmap():
    env = parallel_env(scenario="small", render_mode="ansi")
    env.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 2)]})
    text = env.render()
    lines = text.splitlines()
    assert lines[1:6] == ["T...o", "..0..", "..D..", ".....", "o...o"]
    img = env.render("rgb_array")
    heat = env.render("rgb_array", heatmap={(4, 4): 1.0})
    assert img.shape == heat.shape and img.dtype == np.uint8
    assert not np.array_equal(img, heat)
    cell = img.shape[0] // 5
    centre = heat[4 * cell + cell // 2, 4 * cell + cell // 2]
    assert centre[0] > centre[1]  # the heat shows (red) inside the framed candidate
    with pytest.raises(ValueError, match="not a node"):
        env.render("rgb_array", heatmap={(9, 9): 1.0})
    with pytest.raises(ValueError, match="one value per node"):
        env.render("rgb_array", heatmap=np.ones(3))


def test_a_fleet_is_drawn_drone_by_drone():
    env = parallel_env(scenario="small", render_mode="ansi", n_drones=2)
    env.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 2)]})
    env.step({"drone_0": 0, "drone_1": 1, "responder_0": 0})
    lines = env.render().splitlines()
    assert sum(line.count("D") for line in lines[1:6]) == 2
    assert "drone_0 at (2, 2)" in lines[-1] and "drone_1 at " in lines[-1]
    single = parallel_env(scenario="small", render_mode="rgb_array", n_drones=1)
    double = parallel_env(scenario="small", render_mode="rgb_array", n_drones=2)
    for e in (single, double):
        e.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 2)]})
        e.step({**{f"drone_{k}": k for k in range(e.n_drones)}, "responder_0": 0})
    assert not np.array_equal(single.render(), double.render())


def test_render_of_a_general_graph():
    import networkx as nx
    topo = nx.Graph()
    topo.add_edge("a", "b", length=3)
    topo.add_edge("b", "c", length=2)
    sc = make_scenario(topo, drone_start="a", responder_starts=["a"], targets=["c"])
    env = parallel_env(scenario=sc, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.dtype == np.uint8
    assert "target at 'c'" in env.render("ansi")


def test_env_pickles():
    env = parallel_env(scenario="building", n_responders=2)
    env.reset(seed=3)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.n_responders == 2 and clone.scenario.name == "building"


@given(st.lists(st.integers(0, 10_000), min_size=1, max_size=5), st.integers(0, 10_000),
       st.data())
def test_world_state_decodes_what_state_encodes(responders, target, data):
    believed = data.draw(st.lists(st.integers(0, 10_000), min_size=len(responders),
                                  max_size=len(responders)))
    drone = data.draw(st.integers(0, 10_000))
    state = WorldState.decode(np.array([drone, *responders, target, *believed]))
    assert (state.drone, state.responders, state.target, state.believed) == \
        (drone, tuple(responders), target, tuple(believed))
    assert state.position(DRONE) == drone
    assert [state.position(f"responder_{r}") for r in range(len(responders))] == responders


@pytest.mark.parametrize("vector", [[], [1, 2], [1, 2, 3], [1, 2, 3, 4, 5]])
def test_world_state_refuses_a_vector_of_the_wrong_length(vector):
    with pytest.raises(ValueError, match="state vector"):
        WorldState.decode(vector)


def test_world_state_of_a_real_episode():
    env = parallel_env(scenario="building", n_responders=2)
    env.reset(seed=3)
    state = WorldState.decode(env.state())
    tb = env.tables
    assert tb.nodes[state.drone] == env.scenario.drone_start
    assert tb.nodes[state.target] in env.scenario.targets
    with pytest.raises(ValueError, match="no agent 'responder_2'"):
        state.position("responder_2")


CAMERA = airsar_marl.Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2)


@pytest.mark.parametrize(("scenario", "n"), [("building", 2), ("random64", 1)])
def test_pettingzoo_s_api_tests_pass_with_a_camera(scenario, n):
    make = functools.partial(parallel_env, scenario=scenario, n_responders=n, sensor=CAMERA,
                             hazards="default")
    parallel_api_test(make(), num_cycles=200)
    api_test(parallel_to_aec(make()), num_cycles=100)
    parallel_seed_test(make, 100)
    seed_test(functools.partial(airsar_marl.env, scenario=scenario, n_responders=n,
                                sensor=CAMERA), 100)


def test_the_camera_sees_a_responder_across_the_room_and_not_behind_a_wall():
    """With the drone and the responder held in place, a responder in view is seen on about
    nine steps in ten, one behind a wall never; the survivor is confirmed within 2 on about
    nine in ten, and never farther."""
    from airsar_marl.maps import parse_ascii

    graph = parse_ascii("......\n......\n.####.\n......")
    sensor = airsar_marl.Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2)
    trials = 400
    for responder, seen_rate in (((0, 5), 0.9), ((3, 1), 0.0)):
        for seed in (0, 2):  # the survivor 2 cells away, then beyond the wall
            sc = airsar_marl.Scenario(graph, (0, 0), (responder,), ((3, 5), (0, 2)), 1000,
                                      name="room")
            env = parallel_env(scenario=sc, n_responders=1, sensor=sensor, max_cycles=1000)
            obs, _ = env.reset(seed=seed)
            target = sc.tables.nodes[int(env.state()[2])]
            confirm_rate = 0.9 if target == (0, 2) else 0.0  # 2 cells away, or beyond a wall
            seen = confirmed = 0
            for _ in range(trials):
                obs, *_ = env.step({DRONE: 0, "responder_0": 0})
                seen += obs[DRONE]["observation"][1] != UNSEEN
                confirmed += obs[DRONE]["observation"][2] != UNSEEN
            for rate, count in ((seen_rate, seen), (confirm_rate, confirmed)):
                sd = np.sqrt(rate * (1 - rate) / trials)
                assert abs(count / trials - rate) <= 4 * sd + 1e-12


FLEETS = [("small", 2, 1), ("building", 3, 2), ("cross", 4, 3), ("random64", 2, 3)]


@pytest.mark.parametrize(("scenario", "drones", "n"), FLEETS)
@pytest.mark.parametrize("share", ["all", "none"])
def test_pettingzoo_s_api_tests_pass_with_a_fleet(scenario, drones, n, share):
    make = functools.partial(parallel_env, scenario=scenario, n_responders=n, n_drones=drones,
                             share=share, sensor_range=1, detection_prob=0.8)
    parallel_api_test(make(), num_cycles=200)
    api_test(parallel_to_aec(make()), num_cycles=100)
    parallel_seed_test(make, 100)
    state_test(airsar_marl.env(scenario=scenario, n_responders=n, n_drones=drones, share=share),
               make())


def test_a_fleet_s_agents_state_and_end():
    env = parallel_env(scenario="small", n_responders=2, n_drones=3)
    obs, _ = env.reset(seed=1)
    assert env.possible_agents == ["drone_0", "drone_1", "drone_2", "responder_0",
                                   "responder_1"]
    state = WorldState.decode(env.state(), n_drones=3)
    start = env.tables.index[env.scenario.drone_start]
    assert state.drones == (start,) * 3 and state.drone == start and len(state.responders) == 2
    assert state.position("drone_2") == start
    assert obs["drone_1"]["observation"].shape == (3 + 2 + 1,)
    # any drone on the target ends the episode for everyone
    tb = env.tables
    here = start
    for _ in range(tb.distance(start, state.target)):
        action = tb.first_step(here, state.target)
        here = tb.step(here, action)
        _, rewards, terms, _, _ = env.step(
            {"drone_0": 0, "drone_1": action, "drone_2": 0, "responder_0": 0, "responder_1": 0})
    assert here == state.target
    assert all(terms.values()) and all(r == 1.0 for r in rewards.values()) and not env.agents


@pytest.mark.parametrize("share", ["all", "none"])
def test_what_a_fleet_shares(share):
    """Under ``all`` every drone's observation is the fleet's: a responder one drone sees is
    seen by all, and each knows where the others are; under ``none`` each sees for itself."""
    from airsar_marl.maps import parse_ascii

    graph = parse_ascii("......\n.####.\n......")
    sc = airsar_marl.Scenario(graph, (0, 0), ((2, 5),), ((2, 0), (2, 2)), 100, name="ring")
    env = parallel_env(scenario=sc, n_responders=1, n_drones=2, share=share, sensor_range=1)
    env.reset(seed=0)
    tb = env.tables
    east = next(a for a, name in enumerate(tb.action_names) if name == "E")
    south = next(a for a, name in enumerate(tb.action_names) if name == "S")
    # drone_1 flies round to beside the responder; drone_0 stays at the start
    for action in [east] * 5 + [south]:
        obs, *_ = env.step({"drone_0": 0, "drone_1": action, "responder_0": 0})
    responder = tb.index[(2, 5)]
    assert obs["drone_1"]["observation"][2] == responder  # [self, drone_0, responder_0, target]
    if share == "all":
        assert obs["drone_0"]["observation"][2] == responder
        assert obs["drone_0"]["observation"][1] == tb.index[(1, 5)]
    else:
        assert obs["drone_0"]["observation"][2] == UNSEEN
        assert obs["drone_0"]["observation"][1] == UNSEEN  # too far to see itself


def test_bad_fleets_are_refused():
    with pytest.raises(ValueError, match="n_drones must be an integer >= 1"):
        parallel_env(n_drones=0)
    with pytest.raises(ValueError, match="share='some': must be one of all, none"):
        parallel_env(n_drones=2, share="some")
