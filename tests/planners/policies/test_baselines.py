from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import responders
from airsar_marl import DRONE, Sensor, WorldState, make_scenario, parallel_env
from evaluation.running.episode import run_episode
from evaluation.specification.seeds import episode_seed
from planners import make_belief
from planners.drone_policy import EpisodeSetup
from planners.policies.baselines import Informed
from planners.policies.registry import make_policy
from responders import ResponderPolicy


def results(policy_name, scenario="small", model="goal_seeker", episodes=60, **kwargs):
    sc = make_scenario(scenario, **kwargs)
    policy = make_policy(policy_name)
    return [run_episode(sc, policy, [model], seed=episode_seed(7, i)) for i in range(episodes)]


def test_sweep_takes_the_nearest_first_corner_tour():
    sc = make_scenario("small")
    policy = make_policy("sweep")
    policy.reset(EpisodeSetup(sc, ("goal_seeker",)))
    tour = [sc.targets[k] for k in policy.tour]
    assert tour[0] in sc.targets and len(set(tour)) == 4
    # every leg of a nearest-first tour from the centre on a 4-connected 5x5 grid is 4 steps
    steps = sorted(r.steps for r in results("sweep", episodes=80))
    assert set(steps) <= {4, 8, 12, 16}


@pytest.mark.parametrize(("connectivity", "expected"), [(4, 10.0), (8, 8.0)])
def test_sweep_mean_steps_match_the_exact_expectation(connectivity, expected):
    # targets uniform: the tour finds the target after 4, 8, 12, 16 (4-conn) or 2, 6, 10, 14
    # steps (8-conn) with equal probability: mean 10 or 8, sd sqrt(20) ~ 4.47
    runs = results("sweep", episodes=200, connectivity=connectivity)
    mean = np.mean([r.steps for r in runs])
    assert abs(mean - expected) <= 4 * math.sqrt(20 / 200)
    assert all(r.success for r in runs)


def test_oracle_walks_straight_to_the_target():
    runs = results("oracle", episodes=30)
    assert all(r.success and r.steps == 4 for r in runs)


def test_greedy_skips_what_the_belief_rules_out_and_beats_the_sweep():
    greedy = np.mean([r.steps for r in results("greedy", episodes=200)])
    sweep = np.mean([r.steps for r in results("sweep", episodes=200)])
    assert greedy <= sweep


def test_follow_heads_for_the_responders_most_probable_node():
    sc = make_scenario("building")
    tb = sc.tables
    env = parallel_env(scenario=sc)
    policy = make_policy("follow")
    rng = np.random.default_rng(0)
    mate = ResponderPolicy(responders.make("goal_seeker"), sc)
    checked = 0
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        mate.reset(obs["responder_0"], rng)
        policy.reset(EpisodeSetup(sc, ("goal_seeker",)))
        while env.agents:
            action = policy.act(obs[DRONE])
            here = int(obs[DRONE]["observation"][0])
            seen = int(obs[DRONE]["observation"][1])
            goal = seen if seen >= 0 else int(np.argmax(policy.belief.responder_weights(0)))
            dist = tb.distances_from(goal)
            if goal == here:
                assert action == 0
            else:
                assert dist[tb.step(here, action)] == dist[here] - 1
            checked += 1
            obs, *_ = env.step({DRONE: action, "responder_0": mate.act(obs["responder_0"], rng)})
    assert checked > 50


def test_episodes_repeat_under_a_seed():
    sc = make_scenario("building")
    for name in ("sweep", "greedy", "follow", "oracle"):
        a = run_episode(sc, make_policy(name), ["goal_seeker", "noisy_rational"], seed=5)
        b = run_episode(sc, make_policy(name), ["goal_seeker", "noisy_rational"], seed=5)
        assert a.trajectory == b.trajectory and a.steps == b.steps


def test_assumed_model_may_differ_from_the_true_one():
    sc = make_scenario("small")
    run = run_episode(sc, make_policy("greedy"), ["random_walk"], seed=3,
                      assumed_models=["goal_seeker"])
    assert run.steps >= 1


def test_bad_policy_inputs():
    with pytest.raises(ValueError, match="unknown drone policy 'pomcpx'"):
        make_policy("pomcpx")
    with pytest.raises(ValueError, match="takes no parameters"):
        make_policy("sweep", sims=3)
    with pytest.raises(ValueError, match=r"needs EpisodeSetup\.true_target"):
        make_policy("oracle").reset(EpisodeSetup(make_scenario("small"), ("goal_seeker",)))
    with pytest.raises(RuntimeError, match="reset"):
        make_policy("sweep").act(np.array([12, -1, -1]))


def test_observe_updates_the_belief_once():
    sc = make_scenario("small")
    policy = make_policy("greedy")
    policy.reset(sc, seed=0)
    here = sc.tables.index[(2, 2)]
    action = policy.act(np.array([here, -1, -1]))
    there = sc.tables.step(here, action)
    policy.observe(np.array([there, -1, -1]))
    after_one = policy.belief.target_weights()
    policy.observe(np.array([there, -1, -1]))  # a second call changes nothing
    assert np.array_equal(policy.belief.target_weights(), after_one)
    assert policy.belief.steps == 1
    policy.act(np.array([there, -1, -1]))  # nor does the act that follows
    assert policy.belief.steps == 1


@pytest.mark.parametrize("name", ["greedy", "lookahead", "pomcp", "recommended"])
def test_a_policy_absorbs_what_it_sees_before_its_first_move(name):
    """With a range-1 sensor the drone sees which of its two starts the responder took: its
    belief says so before it decides (``recommended`` through the policy it delegates to)."""
    sc = make_scenario("small")
    tb = sc.tables
    policy = make_policy(name)
    policy.reset(sc, seed=0, sensor=Sensor(range=1))
    seen = tb.index[(2, 1)]
    policy.observe(np.array([tb.index[(2, 2)], seen, -1]))
    assert policy.belief.responder_weights(0)[seen] == pytest.approx(1.0)
    assert policy.belief.steps == 0
    policy.act(np.array([tb.index[(2, 2)], seen, -1]))  # absorbed once: nothing changes
    assert policy.belief.responder_weights(0)[seen] == pytest.approx(1.0)


class _Recording(Informed):
    """The informed control, keeping what it was told."""

    def _start(self, setup):
        super()._start(setup)
        self.told = []

    def tell(self, responder_cells):
        self.told.append(tuple(responder_cells))
        super().tell(responder_cells)


def test_the_informed_control_is_told_the_true_cells_and_nothing_else():
    sc = make_scenario("building")
    policy = _Recording()
    result = run_episode(sc, policy, ["goal_seeker", "lazy"], seed=episode_seed(3, 0))
    states = [WorldState.decode(s) for s in result.trajectory]
    assert policy.told == [s.responders for s in states[:result.steps]]  # each step, true
    # its belief is the exact filter fed the sensor's view with every responder seen
    belief = make_belief("cF", sc, ["goal_seeker", "lazy"])
    for before, after in itertools.pairwise(states[:-1]):  # the last state has no act
        action = next(a for a in range(sc.tables.n_actions)
                      if sc.tables.step(before.drone, a) == after.drone)
        target = after.target if after.drone == after.target else -1
        belief.update(action, np.array([after.drone, *after.responders, target]))
    assert np.allclose(belief.target_weights(), policy.belief.target_weights())


@pytest.mark.parametrize("name", ["recommended", "pomcp", "lookahead", "sweep", "greedy",
                                  "follow", "oracle"])
def test_no_other_policy_is_told_the_cells(name):
    """Every other policy keeps the base class's channel, which refuses to be told."""
    policy = make_policy(name, **({"simulations": 20} if name == "pomcp" else {}))
    assert not policy.needs_responder_cells
    with pytest.raises(RuntimeError, match="is not told"):
        policy.tell((0,))
    run_episode(make_scenario("small"), policy, ["goal_seeker"], seed=1)  # never told


def test_the_informed_control_finds_the_survivor_sooner_than_the_default_drone():
    sc = make_scenario("building")
    seeds = [episode_seed(11, e) for e in range(30)]
    informed = np.array([run_episode(sc, make_policy("informed"), ["goal_seeker"],
                                     seed=s).steps for s in seeds], dtype=float)
    default = np.array([run_episode(sc, make_policy("recommended"), ["goal_seeker"],
                                    seed=s).steps for s in seeds], dtype=float)
    diff = default - informed
    assert diff.mean() > 3 * diff.std(ddof=1) / np.sqrt(len(diff))  # paired, 3 SE
