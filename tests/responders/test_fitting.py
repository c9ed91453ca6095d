from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import responders
from airsar_marl import make_scenario
from responders import fit, log_likelihood, trajectory_log_likelihood


def _trajectories(model, sc, n, steps, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        start = sc.responder_starts[int(rng.integers(len(sc.responder_starts)))]
        target = sc.targets[int(rng.integers(len(sc.targets)))]
        out.append((model.sample_path(sc, start, target, steps, rng), target))
    return out


def test_log_likelihood_equals_the_product_of_step_probabilities():
    sc = make_scenario("small")
    model = responders.make("goal_seeker", p_still=0.4)
    path = [(1, 2), (1, 2), (0, 2), (0, 1), (0, 1), (0, 0), (0, 0)]
    by_hand = sum(math.log(model.step_distribution(sc, a, (0, 0))[b])
                  for a, b in itertools.pairwise(path))
    assert trajectory_log_likelihood(model, sc, path, (0, 0)) == pytest.approx(by_hand)
    assert trajectory_log_likelihood(model, sc, [(0, 0), (0, 1)], (0, 0)) == -math.inf


def test_log_likelihood_sums_hidden_modes():
    sc = make_scenario("small")
    model = responders.make("misinformed", p_still=0.0, p_direct=1.0)
    # from (1, 2) toward target (4, 4): decoys (0, 0), (0, 4), (4, 0) each with 1/3
    path = [(1, 2), (0, 2), (0, 3), (0, 4)]
    ll = trajectory_log_likelihood(model, sc, path, (4, 4))
    # only the decoy (0, 4) explains going N then E twice: 1/3 * (1/2 ties at the first step?)
    by_modes = 0.0
    for mode, p_mode in model.initial_modes(sc, (1, 2), (4, 4)).items():
        p = p_mode
        m = mode
        for a, b in itertools.pairwise(path):
            step = model.transition(sc, a, (4, 4), m)
            nxt = [(key, q) for key, q in step.items() if key[0] == b]
            if not nxt:
                p = 0.0
                break
            (_, m), q = nxt[0]
            p *= q
        by_modes += p
    assert ll == pytest.approx(math.log(by_modes))


def test_fit_recovers_p_still():
    sc = make_scenario("building")
    truth = responders.make("goal_seeker", p_still=0.3)
    data = _trajectories(truth, sc, 60, 40, seed=1)
    result = fit(responders.make("goal_seeker", p_still=0.6), sc, data, ["p_still"])
    se = result.stderr["p_still"]
    # a Bernoulli(0.3) stay/move choice on the steps away from the goal: se ~ sqrt(.21 / n)
    assert 0 < se < 0.05
    assert abs(result.params["p_still"] - 0.3) <= 4 * se
    assert result.log_likelihood >= log_likelihood(truth, sc, data) - 1e-6


def test_fit_recovers_beta():
    sc = make_scenario("building")
    truth = responders.make("noisy_rational", beta=1.2)
    data = _trajectories(truth, sc, 40, 40, seed=2)
    result = fit("noisy_rational", sc, data, ["beta"])
    se = result.stderr["beta"]
    assert 0 < se < 0.3
    assert abs(result.params["beta"] - 1.2) <= 4 * se


def test_fit_two_parameters_at_once():
    sc = make_scenario("building")
    truth = responders.make("goal_seeker", p_still=0.25, p_direct=0.8)
    data = _trajectories(truth, sc, 80, 40, seed=3)
    result = fit("goal_seeker", sc, data, ["p_still", "p_direct"])
    for name, value in (("p_still", 0.25), ("p_direct", 0.8)):
        assert abs(result.params[name] - value) <= 4 * result.stderr[name]


def test_fit_rejects_unknown_parameters():
    sc = make_scenario("small")
    with pytest.raises(ValueError, match="no continuous parameter 'beta'"):
        fit("goal_seeker", sc, [([(1, 2)], (0, 0))], ["beta"])
    with pytest.raises(ValueError, match="not a node"):
        trajectory_log_likelihood(responders.make("goal_seeker"), sc, [(9, 9)], (0, 0))
