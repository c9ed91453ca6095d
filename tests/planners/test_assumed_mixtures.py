"""A drone that does not know its teammates' type: the mixture model, its exact posterior over
types (against brute force), and planners that plan with it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import responders
from airsar_marl import make_scenario
from evaluation.running.episode import run_episode
from planners import Lookahead, POMCPPlanner, make_belief
from planners.policies.baselines import GreedyNearest


class Recorder(GreedyNearest):
    """The greedy drone, keeping every (action, observation) it met."""

    def _start(self, setup) -> None:
        self.log: list[tuple[int, np.ndarray]] = []

    def act(self, observation):
        if self._last_action is not None:
            vector = observation["observation"] if isinstance(observation, dict) else \
                observation
            self.log.append((self._last_action, np.array(vector)))
        return super().act(observation)


def _played(scenario, true_models, seed):
    drone = Recorder()
    run_episode(scenario, drone, true_models, seed=seed, max_steps=14)
    return drone.log


def _likelihood(scenario, models, log) -> float:
    """P(every observation | the team's types), by a filter of those single models."""
    belief = make_belief("cF", scenario, models)
    total = 1.0
    for action, observation in log:
        belief.update(action, observation)
        total *= belief.observation_probability
    return total


@pytest.mark.parametrize(("true_models", "seed"), [
    (["goal_seeker"], 1), (["random_walk"], 2), (["lazy", "goal_seeker"], 3)])
def test_the_posterior_over_types_equals_brute_force(true_models, seed):
    """For every assignment of types to the team, the likelihood of what the drone saw under
    a filter of those models alone; the mixture filter's posterior is the weighted, normalised
    sum over the other responders' types."""
    sc = make_scenario("small")
    kinds = ["goal_seeker", "random_walk", "lazy"]
    weights = [0.5, 0.2, 0.3]
    mixture = responders.from_config({"mixture": kinds, "weights": weights})
    log = _played(sc, true_models, seed)
    team = len(true_models)
    belief = make_belief("cF", sc, [mixture] * team)
    for action, observation in log:
        belief.update(action, observation)
    joint = {types: np.prod([weights[t] for t in types]) *
             _likelihood(sc, [kinds[t] for t in types], log)
             for types in itertools.product(range(3), repeat=team)}
    z = sum(joint.values())
    assert z > 0
    for r in range(team):
        expected = {kinds[t]: sum(p for types, p in joint.items() if types[r] == t) / z
                    for t in range(3)}
        got = belief.model_posterior(r)
        assert got.keys() == expected.keys()
        assert [got[k] for k in kinds] == pytest.approx([expected[k] for k in kinds],
                                                        abs=1e-9)
    # and the target weights are those of the joint filter, mixed the same way
    mixed = sum(p * make_belief_after(sc, [kinds[t] for t in types], log).target_weights()
                for types, p in joint.items()) / z
    assert belief.target_weights() == pytest.approx(mixed, abs=1e-9)


def make_belief_after(scenario, models, log):
    belief = make_belief("cF", scenario, models)
    for action, observation in log:
        belief.update(action, observation)
    return belief


def test_the_type_is_drawn_once_and_kept():
    sc = make_scenario("small")
    mixture = responders.from_config("goal_seeker|random_walk")
    compiled = mixture.compile(sc)
    assert compiled.n_modes == 2
    for k in range(len(sc.targets)):
        for m in range(2):
            for i in range(sc.tables.n_nodes):
                assert {mode for _, mode in compiled.successors(k, m, i)} == {m}
    start = sc.responder_starts[0]
    assert mixture.initial_modes(sc, start, sc.targets[0]) == {0: 0.5, 1: 0.5}
    with pytest.raises(ValueError, match="needs at least two models"):
        responders.from_config({"mixture": ["lazy"]})
    with pytest.raises(ValueError, match="2 models has 3 weights"):
        responders.from_config({"mixture": ["lazy", "goal_seeker"], "weights": [1, 2, 3]})
    with pytest.raises(ValueError, match="unknown responder model 'lazzy'"):
        responders.from_config("goal_seeker|lazzy")
    assert responders.from_config(mixture.config()) == mixture


@pytest.mark.parametrize("policy", [Lookahead(depth=1),
                                    POMCPPlanner(simulations=200, objective="deadline",
                                                 leaf="tour", ucb_c=0.1, max_depth=None)])
def test_planners_plan_with_a_mixture(policy):
    sc = make_scenario("small")
    result = run_episode(sc, policy, ["random_walk"], seed=0,
                         assumed_models=["goal_seeker|random_walk"])
    assert result.steps <= sc.max_steps
    posterior = policy.belief.model_posterior(0)
    assert set(posterior) == {"goal_seeker", "random_walk"}
    assert sum(posterior.values()) == pytest.approx(1.0)
