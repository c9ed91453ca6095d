"""A policy's exact value against brute force over the environment's own dynamics (every
target, responder start and move, every sighting and missed detection, kept as a plain joint
distribution, with no belief code involved), and the upper bounds it gives: above the
optimum at every moment, falling as histories are followed."""

from __future__ import annotations

import itertools
from collections import defaultdict

import numpy as np
import pytest

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor, square_grid
from airsar_marl.graphs import grid_from_mask
from planners.drone_policy import EpisodeSetup
from planners.exact.policy_value import PolicyEvaluation
from planners.exact.search.compiled_solver import CompiledSolver
from planners.exact.values.tour_value import tour_value
from planners.policies.lookahead import Lookahead
from planners.policies.registry import make_policy
from reference_sight import sight_chances
from responders import from_config
from solver_cases import grid4


def grid3(limit=5, responders=((1, 0),)):
    return Scenario(square_grid(3, 3), (1, 1), responders, ((0, 0), (0, 2), (2, 2)), limit,
                    name="grid3")


def far_start(limit=5):
    """A 3x4 grid whose responder starts two steps from the drone (a range-1 sensor does not
    see it at the start)."""
    return Scenario(square_grid(3, 4), (1, 1), ((1, 3),), ((0, 0), (2, 0), (0, 3)), limit,
                    name="far-start")


def walled(limit=5):
    """A 4x5 room with two walls, for the camera: the drone at the left, the responder
    behind a wall from it."""
    mask = np.array([[1, 1, 1, 1, 1],
                     [1, 0, 0, 1, 1],
                     [1, 1, 1, 1, 1],
                     [1, 1, 0, 1, 1]], dtype=bool)
    return Scenario(grid_from_mask(mask), (2, 0), ((0, 3),), ((0, 0), (0, 4), (3, 4)), limit,
                    name="walled")


def brute_value(scenario, models, policy, sensor=DEFAULT_SENSOR):
    """The expected steps and success of ``policy`` (charged as the solver charges: the step
    limit when the drone does not stand on the target in time; seen from afar, it walks
    straight there) from the environment's dynamics: a joint distribution over the target
    and every responder's node and mode, moved by the models' own ``transition``, split by
    what the drone sees, the policy forked for each observation."""
    tb = scenario.tables
    limit = scenario.max_steps
    models = [from_config(m) for m in models]
    policy.reset(EpisodeSetup(scenario, tuple(models), sensor))
    chance = sight_chances(scenario, sensor)
    nodes = tb.nodes
    start: dict[tuple, float] = defaultdict(float)
    for g, pg in zip(scenario.targets, scenario.target_prior, strict=True):
        each = [[((tb.index[s], mode), ps * pm)
                 for s, ps in zip(scenario.responder_starts, scenario.responder_start_prior,
                                  strict=True)
                 for mode, pm in model.initial_modes(scenario, s, g).items()]
                for model in models]
        for joint in itertools.product(*each):
            p = pg
            for _, q in joint:
                p *= q
            start[(tb.index[g], tuple(state for state, _ in joint))] += p

    def split(mass, drone, t):
        """The mass of (target, states) ``t`` steps in, with the drone at ``drone``, by what
        it sees: the cost and success of what ends there, and per observation what goes
        on."""
        cost = success = 0.0
        going_on: dict[tuple, dict] = defaultdict(lambda: defaultdict(float))
        for (g, states), p in mass.items():
            if drone == g:  # on the target: found
                cost += p * t
                success += p
                continue
            after = tuple(node for node, _ in states)
            views = []
            for r in range(len(models)):
                p_seen = chance(drone, after[r])
                views.append(((after[r], p_seen), (-1, 1 - p_seen)))
            p_confirmed = chance(drone, g, True)
            target_views = ((g, p_confirmed), (-1, 1 - p_confirmed))
            for (seen_g, pt) in target_views:
                for seen in itertools.product(*views):
                    q = p * pt
                    for _, pr in seen:
                        q *= pr
                    if q == 0:
                        continue
                    if seen_g >= 0:  # seen from afar: walk straight there
                        arrival = t + tb.distance(drone, g)
                        cost += q * min(arrival, limit)
                        success += q * (arrival <= limit)
                    elif t >= limit:
                        cost += q * limit
                    else:
                        key = (drone, *(s for s, _ in seen), -1)
                        going_on[key][(g, states)] += q
        return cost, success, going_on

    def branches(pol, drone, t, split_up):
        cost, success, going_on = split_up
        for key, branch in going_on.items():
            c, s = go(pol.fork(), branch, drone, t, list(key))
            cost, success = cost + c, success + s
        return cost, success

    def go(pol, mass, drone, t, observation):
        action = pol.act(observation)
        drone = tb.step(drone, action)
        moved: dict[tuple, float] = defaultdict(float)
        for (g, states), m in mass.items():
            moves = [models[r].transition(scenario, nodes[node], nodes[g], mode).items()
                     for r, (node, mode) in enumerate(states)]
            for joint in itertools.product(*moves):
                p = m
                for _, q in joint:
                    p *= q
                moved[(g, tuple((tb.index[n], mode) for (n, mode), _ in joint))] += p
        return branches(pol, drone, t + 1, split(moved, drone, t + 1))

    drone = tb.index[scenario.drone_start]
    return branches(policy, drone, 0, split(start, drone, 0))  # what it sees at the start


CASES = [
    (grid3(limit=5), ["goal_seeker"], {"name": "lookahead", "depth": 1}, {}),
    (grid3(limit=5), ["goal_seeker"], {"name": "sweep"}, {}),
    (grid3(limit=5), ["random_walk"], {"name": "follow"}, {}),
    (grid3(limit=4), ["goal_seeker", "random_walk"], {"name": "lookahead", "depth": 1}, {}),
    (grid4(limit=6), ["goal_seeker"], {"name": "watch"}, {}),
    (grid4(limit=5), ["noisy_rational"], {"name": "greedy"},
     {"sensor": Sensor(detection_prob=0.7)}),
    (grid3(limit=5), ["sweeper"], {"name": "lookahead", "depth": 1}, {}),
    (far_start(limit=5), ["goal_seeker"], {"name": "lookahead", "depth": 1},
     {"sensor": Sensor(range=1, detection_prob=0.8)}),
    # seen before the first move: the responder (one start or two), the candidates too
    (grid3(limit=5), ["goal_seeker"], {"name": "lookahead", "depth": 1},
     {"sensor": Sensor(range=1)}),
    (grid3(limit=5, responders=((1, 0), (0, 1))), ["goal_seeker"],
     {"name": "lookahead", "depth": 1}, {"sensor": Sensor(range=1, detection_prob=0.8)}),
    (grid3(limit=4, responders=((1, 0), (2, 1))), ["goal_seeker"], {"name": "optimal"},
     {"sensor": Sensor(range=2, detection_prob=0.7)}),
    # a camera: line of sight, a chance that falls with distance, the survivor confirmed nearer
    (walled(limit=5), ["goal_seeker"], {"name": "lookahead", "depth": 1},
     {"sensor": Sensor(kind="los", range=3, detection_prob=0.8, confirm_range=1)}),
    (walled(limit=6), ["goal_seeker"], {"name": "watch"},
     {"sensor": Sensor(kind="los", range=3, detection_prob=0.9, falloff="linear",
                       falloff_scale=4.0, confirm_range=1)}),
    (walled(limit=5), ["noisy_rational"], {"name": "greedy"},
     {"sensor": Sensor(kind="los", range=2, falloff="exponential", falloff_scale=3.0)}),
    (walled(limit=4), ["goal_seeker"], {"name": "optimal"},
     {"sensor": Sensor(kind="los", range=2, detection_prob=0.7, confirm_range=1,
                       confirm_prob=0.9)}),
]


@pytest.mark.parametrize(("scenario", "models", "entry", "sensor"), CASES,
                         ids=lambda v: v.get("name") if isinstance(v, dict) else None)
def test_followed_to_the_end_a_policys_value_is_its_expected_steps(scenario, models, entry,
                                                                  sensor):
    params = {k: v for k, v in entry.items() if k != "name"}
    evaluation = PolicyEvaluation(scenario, models, make_policy(entry["name"], **params),
                                  tour_switch=False, **sensor)
    bound = evaluation.run()
    cost, success = brute_value(scenario, models, make_policy(entry["name"], **params),
                                **sensor)
    assert bound.open_prob == 0
    assert bound.upper == pytest.approx(cost, abs=1e-9)
    assert bound.success_prob == pytest.approx(success, abs=1e-9)


@pytest.mark.parametrize(("scenario", "models", "entry", "sensor"), CASES[:5:2],
                         ids=lambda v: v.get("name") if isinstance(v, dict) else None)
def test_the_bound_is_above_the_optimum_at_every_moment_and_only_falls(scenario, models,
                                                                      entry, sensor):
    """Starting from the tour, one history at a time, the bound stays above the optimum
    (the compiled solver's), never rises, and ends at or below the policy's own value."""
    params = {k: v for k, v in entry.items() if k != "name"}
    optimum = CompiledSolver(scenario, models, **sensor).solve().value
    evaluation = PolicyEvaluation(scenario, models, make_policy(entry["name"], **params),
                                  **sensor)
    drone = scenario.tables.index[scenario.drone_start]
    tour = tour_value(scenario.tables, drone, np.asarray(scenario.target_prior), 0,
                      scenario.max_steps, 0.0)
    bound = evaluation.run(max_histories=0)
    assert bound.upper == pytest.approx(tour.expected_cost) and bound.open_prob == 1.0
    previous = bound.upper
    while bound.open_prob > 0:
        bound = evaluation.run(max_histories=1)
        assert optimum - 1e-9 <= bound.upper <= previous + 1e-12
        previous = bound.upper
    own = PolicyEvaluation(scenario, models, make_policy(entry["name"], **params),
                           tour_switch=False, **sensor).run()
    assert bound.upper <= own.upper + 1e-12


def test_the_optimal_policys_value_is_the_optimum_with_a_start_worth_seeing():
    """Two responder starts the drone tells apart before its first move: the optimal drone,
    followed down every history, is worth the solver's optimum, which is the mean of the
    optima of the two scenarios with one start each."""
    both = grid3(limit=5, responders=((1, 0), (0, 1)))
    optimum = CompiledSolver(both, ["goal_seeker"], sensor=Sensor(range=1)).solve().value
    each = [CompiledSolver(grid3(limit=5, responders=(start,)), ["goal_seeker"],
                           sensor=Sensor(range=1)).solve().value for start in ((1, 0), (0, 1))]
    played = PolicyEvaluation(both, ["goal_seeker"], make_policy("optimal"), sensor=Sensor(range=1),
                              tour_switch=False).run()
    assert optimum == pytest.approx(sum(each) / 2, abs=1e-9)
    assert played.upper == pytest.approx(optimum, abs=1e-9) and played.open_prob == 0


class FailingLookahead(Lookahead):
    """The lookahead, failing from its third decision on."""

    def _choose(self, obs):
        if self.step >= 2:
            raise RuntimeError("out of memory")
        return super()._choose(obs)


def test_a_policy_that_fails_on_a_history_stops_the_evaluation_with_its_bound_kept():
    scenario = grid3(limit=5)
    optimum = CompiledSolver(scenario, ["goal_seeker"]).solve().value
    evaluation = PolicyEvaluation(scenario, ["goal_seeker"], FailingLookahead(depth=1),
                                  label="failing")
    bound = evaluation.run()
    assert bound.stopped == "failing failed 2 steps into a history: RuntimeError: out of memory"
    assert bound.histories == 2 and 0 < bound.open_prob < 1
    assert optimum - 1e-9 <= bound.upper
    again = evaluation.run()  # stopped for good
    assert (again.upper, again.histories, again.stopped) == \
        (bound.upper, bound.histories, bound.stopped)
