"""The learned drone's eyes: the features equal what the filter says, the wrapper keeps the
filter the policy keeps, and the refusals name what is wrong."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from airsar_marl import Sensor, make_scenario
from planners import make_belief
from planners.exact import tour_value
from planners.learned import BeliefFeatureEnv, BeliefFeatures, episode_signature, mismatch
from responders import DroneGymEnv


def _named(features: BeliefFeatures, vector: np.ndarray) -> dict[str, float]:
    return dict(zip(features.layout.names, vector.tolist(), strict=True))


@pytest.mark.parametrize("scenario_name", ["small", "building"])
def test_wrapper_features_equal_the_filter_along_an_episode(scenario_name):
    env = BeliefFeatureEnv(DroneGymEnv(scenario_name, "goal_seeker"))
    sc = env.scenario
    tb = sc.tables
    limit = sc.max_steps
    # an independent filter fed the same actions and observations
    mirror = make_belief("cF", sc, ["goal_seeker"])
    features, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for t in range(limit):
        f = _named(env.features, features)
        w = mirror.target_weights()
        np.testing.assert_allclose([f[f"w[{k}]"] for k in range(len(tb.targets))], w,
                                   atol=1e-6)
        drone = mirror.drone
        for k in range(len(tb.targets)):
            assert f[f"dist[{k}]"] == pytest.approx(min(tb.target_dist[k, drone] / limit, 1))
            assert f[f"reachable[{k}]"] == float(tb.target_dist[k, drone] <= limit - t)
        where = mirror.responder_weights(0)
        where = where / where.sum()
        assert f["r0.here"] == pytest.approx(where[drone], abs=1e-6)
        for a in range(tb.n_actions):
            moved = tb.action_next[drone, a] if tb.action_mask[drone, a] else None
            assert f[f"r0.next[{a}]"] == pytest.approx(0.0 if moved is None else where[moved],
                                                       abs=1e-6)
        tour = tour_value(tb, drone, w, t, limit, limit)
        assert f["tour_left"] == pytest.approx(min((tour.expected_cost - t) / limit, 1),
                                               abs=1e-6)
        first = tb.first_step(drone, int(tb.target_index[tour.tour[0]]))
        assert [a for a in range(tb.n_actions) if f[f"tour_step[{a}]"] == 1.0] == [first]
        assert f[f"at[{drone}]"] == 1.0 and sum(f[f"at[{i}]"] for i in range(tb.n_nodes)) == 1
        assert env.observation_space.contains(features)
        mask = env.action_masks()
        action = int(rng.choice(np.flatnonzero(mask)))
        features, _, term, trunc, _ = env.step(action)
        mirror.update(action, env.last_observation)
        if term or trunc:
            break


def test_rewards_add_up_to_minus_the_charged_steps_without_shaping():
    env = BeliefFeatureEnv(DroneGymEnv("small", "goal_seeker"), shaping=0.0)
    limit = env.limit
    for seed in range(5):
        env.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        while not done:
            _, reward, term, trunc, _ = env.step(0)  # stay: the search fails
            total, steps, done = total + reward, steps + 1, term or trunc
        assert steps == limit and not term
        assert total == pytest.approx(-(limit + limit) / limit)


def test_shaping_telescopes_with_gamma_one():
    """With gamma 1 the shaping terms of an episode sum to minus the first potential."""
    plain = BeliefFeatureEnv(DroneGymEnv("small", "goal_seeker"), shaping=0.0, gamma=1.0)
    shaped = BeliefFeatureEnv(DroneGymEnv("small", "goal_seeker"), shaping=1.0, gamma=1.0)
    for env in (plain, shaped):
        env.reset(seed=7)
    start = -shaped._potential
    totals = [0.0, 0.0]
    for action in [2, 2, 3, 3, 1, 1, 4, 4, 2, 2, 3, 3, 1, 1, 4, 4]:
        done = False
        for i, env in enumerate((plain, shaped)):
            _, reward, term, trunc, _ = env.step(action)
            totals[i] += reward
            done = term or trunc
        if done:
            break
    assert totals[1] - totals[0] == pytest.approx(start / shaped.limit)


def test_onehot_features():
    sc = make_scenario("small")
    feats = BeliefFeatures(sc, 1, "onehot")
    belief = make_belief("cF", sc, ["goal_seeker"])
    vector = feats(belief, 4)
    n = sc.tables.n_nodes
    assert vector.shape == (n + len(sc.targets) + 1,)
    assert vector[belief.drone] == 1 and vector[:n].sum() == 1
    np.testing.assert_allclose(vector[n:-1], belief.target_weights(), atol=1e-7)
    assert vector[-1] == pytest.approx(4 / sc.max_steps)


def test_refusals():
    sc = make_scenario("small")
    with pytest.raises(ValueError, match="feature set 'pixels'"):
        BeliefFeatures(sc, 1, "pixels")
    env = DroneGymEnv("small", "goal_seeker")
    with pytest.raises(ValueError, match="belief 'particles'"):
        BeliefFeatureEnv(env, belief="particles")
    with pytest.raises(ValueError, match="gamma"):
        BeliefFeatureEnv(env, gamma=0.0)
    with pytest.raises(ValueError, match="2 assumed models for a team of 1"):
        BeliefFeatureEnv(env, assumed=["goal_seeker", "lazy"])
    wrapped = BeliefFeatureEnv(env)
    with pytest.raises(RuntimeError, match="reset"):
        wrapped.step(0)


def test_mismatch_names_what_differs():
    small, large = make_scenario("small"), make_scenario("large")
    base = episode_signature(small, 1, Sensor(), "belief")
    assert mismatch(base, base) is None
    assert "scenario 'small'" in mismatch(base, episode_signature(large, 1, Sensor(), "belief"))
    assert "team of 1, not 2" in mismatch(base, episode_signature(small, 2, Sensor(), "belief"))
    assert "sensor range 0, not 1" in mismatch(base, episode_signature(small, 1, Sensor(range=1),
                                                                       "belief"))
    assert "'belief' features, not 'onehot'" in mismatch(
        base, episode_signature(small, 1, Sensor(), "onehot"))
    eight = episode_signature(make_scenario("small", connectivity=8), 1, Sensor(), "belief")
    assert mismatch(base, eight).endswith(
        "not for this world of the same name: the same nodes joined by other edges (as on a "
        "grid of another connectivity)")
    longer = dataclasses.replace(small, max_steps=20)
    assert mismatch(base, episode_signature(longer, 1, Sensor(), "belief")).endswith(
        "of the same name: 16 steps in training, 20 here")


def test_move_costs_are_the_lookaheads_above_its_best_move():
    from planners import make_policy

    sc = make_scenario("building")
    lookahead = make_policy("lookahead", depth=1)
    lookahead.reset(sc)
    feats = BeliefFeatures(sc, 1)
    f = _named(feats, feats(lookahead.belief, 0))
    costs = lookahead.action_costs(lookahead.belief, 0, 1)
    best = min(costs.values())
    for a in range(sc.tables.n_actions):
        expected = min((costs[a] - best) / sc.max_steps, 1) if a in costs else 1.0
        assert f[f"move_cost[{a}]"] == pytest.approx(expected, abs=1e-6)
