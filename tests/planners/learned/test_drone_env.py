from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import responders
from airsar_marl import DRONE, make_scenario, parallel_env
from planners.learned import GYM_ID, DroneGymEnv
from responders import ResponderPolicy


@pytest.mark.parametrize("spec", ["goal_seeker", {"model": "noisy_rational", "gamma": 0.1},
                                  "sweeper", "misinformed"])
def test_passes_gymnasium_env_checker(spec):
    check_env(DroneGymEnv("small", spec), skip_render_check=True)
    with_spec = gymnasium.make(GYM_ID, scenario="small", responders=spec,
                               render_mode="rgb_array").unwrapped
    check_env(with_spec)  # with a spec it also renders in every declared mode


def test_gymnasium_make_builds_it():
    env = gymnasium.make(GYM_ID, scenario="small", responders="lazy",
                         render_mode="ansi")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every render mode is declared and checked
        check_env(env.unwrapped)
    env.reset(seed=0)
    assert "step 0" in env.render()


def test_every_model_drives_the_building_scenario():
    for name in responders.MODELS:
        env = DroneGymEnv("building", [name, "goal_seeker"])
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            done = False
            while not done:
                action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
                obs, _reward, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            assert set(info["privileged"]["responders"]) == {"responder_0", "responder_1"}


def test_episodes_repeat_under_a_seed():
    def run(seed):
        env = DroneGymEnv("building", "noisy_rational", n_responders=2)
        env.reset(seed=seed)
        trace = []
        for _ in range(30):
            _obs, *_rest, info = env.step(0)
            trace.append(tuple(sorted(info["privileged"]["responders"].items())))
        return trace
    assert run(4) == run(4)
    assert run(4) != run(5)


def test_the_responder_acts_by_its_compiled_distribution():
    sc = make_scenario("small")
    model = responders.make("goal_seeker", p_still=0.3)
    env = parallel_env(scenario=sc)
    policy = ResponderPolicy(model, sc)
    rng = np.random.default_rng(3)
    n = 6000
    counts: dict = {}
    for _ in range(n):
        obs, _ = env.reset(seed=0, options={"target": (0, 0), "responder_starts": [(1, 2)]})
        policy.reset(obs["responder_0"], rng)
        action = policy.act(obs["responder_0"], rng)
        _, _, _, _, infos = env.step({DRONE: 0, "responder_0": action})
        node = infos["responder_0"]["position"]
        counts[node] = counts.get(node, 0) + 1
    expected = model.step_distribution(sc, (1, 2), (0, 0))
    for node, p in expected.items():
        assert abs(counts.get(node, 0) - n * p) <= 5 * math.sqrt(n * p * (1 - p)) + 1


def test_policy_notices_an_unexpected_move():
    sc = make_scenario("small")
    env = parallel_env(scenario=sc)
    policy = ResponderPolicy(responders.make("goal_seeker"), sc)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0, options={"responder_starts": [(1, 2)]})
    policy.reset(obs["responder_0"], rng)
    moved = dict(obs["responder_0"])
    moved["observation"] = obs["responder_0"]["observation"].copy()
    moved["observation"][0] = sc.tables.index[(4, 4)]
    with pytest.raises(RuntimeError, match="something else moved it"):
        policy.act(moved, rng)


def test_team_size_must_match():
    with pytest.raises(ValueError, match="n_responders=3 but 2 responder models"):
        DroneGymEnv("small", ["goal_seeker", "lazy"], n_responders=3)


def test_an_episode_of_a_seed_is_the_evaluation_s_episode_of_that_seed():
    """One episode core, one seeding: the drone's Gymnasium environment reset with a seed
    plays the world and responders that ``run_episode`` plays with it, move for move, and
    tells the drone policy the same seed."""
    from evaluation.running.episode import run_episode
    from planners import make_policy

    sc = make_scenario("building")
    for seed in (0, 7):
        played = run_episode(sc, make_policy("sweep"), ["noisy_rational", "goal_seeker"],
                             seed=seed)
        env = DroneGymEnv(sc, ["noisy_rational", "goal_seeker"])
        env.reset(seed=seed)
        states = [tuple(int(x) for x in env.env.state())]
        for before, after in zip(played.trajectory, played.trajectory[1:], strict=False):
            drone_before, drone_after = before[0], after[0]
            action = next(a for a in range(sc.tables.n_actions)
                          if sc.tables.step(drone_before, a) == drone_after)
            env.step(action)
            states.append(tuple(int(x) for x in env.env.state()))
        assert states == [tuple(s) for s in played.trajectory]
