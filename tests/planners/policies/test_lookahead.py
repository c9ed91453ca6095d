"""The lookahead drone and its leaf value, against enumeration by hand."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import responders
from airsar_marl import Scenario, make_scenario, square_grid
from evaluation.running.episode import run_episode
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.exact.values.tour_value import seen_target_value, tour_value
from planners.policies.lookahead import Lookahead
from planners.policies.registry import make_policy


def corridor(length=7, drone=2, responder=3, limit=12) -> Scenario:
    """A corridor with candidates at both ends and one in the middle."""
    return Scenario(square_grid(1, length), (0, drone), ((0, responder),),
                    ((0, 0), (0, length // 2 + 1), (0, length - 1)), limit,
                    name=f"corridor{length}")


def test_tour_value_is_the_best_enumerated_tour_charged_with_the_deadline():
    sc = make_scenario("small")
    tb = sc.tables
    drone = tb.index[(2, 1)]
    weights = np.array([0.1, 0.4, 0.2, 0.3])
    limit, penalty = 12, 5.0

    def charged(order):
        arrival, here, cost, expected_arrival = 3, drone, 0.0, 0.0
        for k in order:
            arrival += int(tb.target_dist[k, here])
            here = tb.target_index[k]
            expected_arrival += weights[k] * arrival
            cost += weights[k] * (arrival if arrival <= limit else limit + penalty)
        return expected_arrival, cost

    best = min(itertools.permutations(range(4)), key=lambda order: charged(order)[0])
    value = tour_value(tb, drone, weights, steps_taken=3, limit=limit, failure_penalty=penalty)
    assert charged(value.tour)[0] == pytest.approx(charged(best)[0])
    assert value.expected_cost == pytest.approx(charged(value.tour)[1])
    arrivals = np.cumsum([tb.target_dist[value.tour[0], drone]] +
                         [tb.target_dist[b, tb.target_index[a]]
                          for a, b in zip(value.tour, value.tour[1:], strict=False)]) + 3
    assert value.success_prob == pytest.approx(sum(weights[k] for k, t in
                                                   zip(value.tour, arrivals, strict=True)
                                                   if t <= limit))
    # candidates without weight are not visited
    assert tour_value(tb, drone, np.array([0.0, 0.5, 0.5, 0.0]), 0, 16, 0).tour[0] in (1, 2)


def _brute_force(sc, model, joint, drone, steps_taken, depth, policy):
    """Expectimax by enumerating (target, responder node) pairs with the model's own
    distribution: the minimum over moves of the expected cost, and each move's cost."""
    tb = sc.tables
    limit, penalty = policy.setup.limit, float(policy.setup.limit)
    costs = {}
    for a in range(tb.n_actions):
        if not tb.action_mask[drone, a]:
            continue
        nxt = tb.step(drone, a)
        branches: dict[tuple[int, int], dict[tuple[int, int], float]] = {}
        for (k, i), p in joint.items():
            target = tb.index[sc.targets[k]]
            for node, q in model.step_distribution(sc, tb.nodes[i], sc.targets[k]).items():
                j = tb.index[node]
                obs = (j if j == nxt else -1, target if target == nxt else -1)
                branches.setdefault(obs, {})
                branches[obs][(k, j)] = branches[obs].get((k, j), 0.0) + p * q
        cost = 0.0
        for (_seen, target_seen), posterior in branches.items():
            mass = sum(posterior.values())
            if target_seen >= 0:
                cost += mass * (steps_taken + 1)
                continue
            posterior = {key: v / mass for key, v in posterior.items()}
            if steps_taken + 1 >= limit:
                value = limit + penalty
            elif depth == 1:
                weights = np.zeros(len(sc.targets))
                for (k, _), v in posterior.items():
                    weights[k] += v
                value = tour_value(tb, nxt, weights, steps_taken + 1, limit,
                                   penalty).expected_cost
            else:
                value = _brute_force(sc, model, posterior, nxt, steps_taken + 1, depth - 1,
                                     policy)[0]
            cost += mass * value
        costs[a] = cost
    return min(costs.values()), costs


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_lookahead_equals_brute_force_expectimax(depth):
    sc = corridor()
    tb = sc.tables
    model = responders.make("goal_seeker")
    policy = Lookahead(depth=depth)
    policy.reset(EpisodeSetup(sc, ("goal_seeker",), seed=0))
    start = tb.index[sc.responder_starts[0]]
    joint = {(k, start): 1 / 3 for k in range(3)}
    _, expected = _brute_force(sc, model, joint, tb.index[sc.drone_start], 0, depth, policy)
    got = policy.action_costs(policy.belief, 0, depth)
    assert got.keys() == expected.keys()
    for a in got:
        assert got[a] == pytest.approx(expected[a], rel=1e-9), a
    for a in got:  # every move's outcomes are a distribution
        assert sum(p for _, p, _ in policy.belief.outcomes(a)) == pytest.approx(1.0)


def test_policies_know_the_step_limit_and_the_steps_left():
    class Recorder(DronePolicy):
        name = "recorder"

        def _make_belief(self, setup):
            self.left = []
            return None

        def _choose(self, obs):
            self.left.append((self.step, self.steps_left))
            return 0

    sc = make_scenario("small")
    policy = Recorder()
    result = run_episode(sc, policy, ["goal_seeker"], seed=1, max_steps=5)
    assert policy.setup.limit == 5 and result.steps == 5
    assert policy.left == [(0, 5), (1, 4), (2, 3), (3, 2), (4, 1)]
    policy.reset(EpisodeSetup(sc, ("goal_seeker",)))
    assert policy.setup.limit == sc.max_steps and policy.steps_left == sc.max_steps


@pytest.mark.parametrize("scenario", ["small", "building"])
def test_looking_ahead_never_costs_more_than_touring_now(scenario):
    # the first moves of the best tour are among the moves expectimax weighs, and its leaves
    # are best tours again: the expected cost can only fall with depth
    sc = make_scenario(scenario)
    tb = sc.tables
    policy = Lookahead(depth=1)
    policy.reset(EpisodeSetup(sc, ("goal_seeker",), seed=0))
    drone = tb.index[sc.drone_start]
    now = tour_value(tb, drone, policy.belief.target_weights(), 0, sc.max_steps,
                     float(sc.max_steps)).expected_cost
    one = min(policy.action_costs(policy.belief, 0, 1).values())
    two = min(policy.action_costs(policy.belief, 0, 2).values())
    assert two <= one + 1e-9 and one <= now + 1e-9


def test_lookahead_parameters():
    assert make_policy("lookahead", depth=3, failure_penalty=0).depth == 3
    with pytest.raises(ValueError, match="depth=4"):
        make_policy("lookahead", depth=4)
    with pytest.raises(ValueError, match="failure_penalty=-1"):
        make_policy("lookahead", failure_penalty=-1)
    with pytest.raises(ValueError, match="has no parameter 'simulations'"):
        make_policy("lookahead", simulations=3)


@pytest.mark.parametrize(("steps_taken", "limit", "penalty"), [(0, 16, 16.0), (12, 16, 16.0),
                                                               (12, 16, 0.0)])
def test_walking_to_a_seen_target_is_a_tour_of_that_one_candidate(steps_taken, limit, penalty):
    tb = make_scenario("small").tables
    for k, target in enumerate(tb.target_index):
        for drone in range(tb.n_nodes):
            walk = seen_target_value(tb, drone, int(target), steps_taken, limit, penalty)
            alone = tour_value(tb, drone, np.eye(len(tb.target_index))[k], steps_taken, limit,
                               penalty)
            assert (walk.tour, walk.expected_cost, walk.success_prob) == \
                (alone.tour, alone.expected_cost, alone.success_prob)


def _camera_belief(scenario: str, n_responders: int, sensor, steps: int = 2):
    """The exact filter a few unseeing steps into an episode under ``sensor``."""
    from planners.beliefs import make_belief

    sc = make_scenario(scenario)
    tb = sc.tables
    belief = make_belief("cF", sc, ["goal_seeker"] * n_responders, sensor=sensor)
    for _ in range(steps):
        action = int(np.flatnonzero(tb.action_mask[belief.drone])[-1])
        drone = tb.step(belief.drone, action)
        belief.update(action, np.array([drone] + [-1] * n_responders + [-1]))
    return sc, belief


def test_a_last_move_under_a_camera_is_valued_from_its_outcomes_weights_exactly(monkeypatch):
    """Under a camera, the leaves valued from the outcomes' target weights alone are the
    values of every outcome's belief."""
    from airsar_marl import Sensor
    from planners.exact.values import expectimax

    camera = Sensor(kind="los", range=6, detection_prob=0.9, falloff="linear",
                    falloff_scale=8.0, confirm_range=2)
    sc, belief = _camera_belief("building", 1, camera)
    tb = sc.tables
    monkeypatch.setattr(expectimax, "LEAF_WEIGHTS_FROM", 0)  # the target weights alone
    fast = expectimax.move_costs(tb, belief, 2, sc.max_steps, 0.0, 1)
    assert all(expectimax._values_leaves_by_weights(belief, a) for a in fast)
    monkeypatch.setattr(expectimax, "LEAF_WEIGHTS_FROM", 10 ** 9)  # every outcome's belief
    slow = expectimax.move_costs(tb, belief, 2, sc.max_steps, 0.0, 1)
    assert fast.keys() == slow.keys()
    for action, cost in slow.items():
        assert fast[action] == pytest.approx(cost, rel=1e-9)


@pytest.mark.parametrize("scenario", ["building", "cross"])
def test_a_team_seen_at_once_valued_as_one_outcome_bounds_the_move_from_above(scenario):
    """Two responders under a camera: valuing the sightings of both at once as one outcome
    costs no less than valuing each, and no more than their probability times the failure
    cost."""
    from airsar_marl import Sensor
    from planners.exact.values.expectimax import _leaf_move_cost

    sc, belief = _camera_belief(scenario, 2, Sensor(kind="los", range=3, detection_prob=0.9))
    tb = sc.tables
    limit, penalty = sc.max_steps, 10.0
    gaps = 0.0
    for action in np.flatnonzero(tb.action_mask[belief.drone]).tolist():
        exact, none = _leaf_move_cost(tb, belief, action, 2, limit, penalty, 10 ** 9)
        bound, merged = _leaf_move_cost(tb, belief, action, 2, limit, penalty, 1)
        assert none == 0.0 and merged > 0
        assert exact - 1e-9 <= bound <= exact + merged * (limit + penalty) + 1e-9
        gaps += bound - exact
    assert gaps > 0
