"""Models with lapses: the compiled tables equal the definition, configs round-trip, a fit
recovers the lapse rate, and a stray step no longer rules a model out."""

from __future__ import annotations

import math

import numpy as np
import pytest

import responders
from airsar_marl import make_scenario
from responders import Lapse, fit, trajectory_log_likelihood


@pytest.mark.parametrize("base", [responders.make("goal_seeker", p_still=0.3),
                                  responders.make("noisy_rational", beta=1.5, gamma=0.1),
                                  responders.make("misinformed")], ids=lambda m: m.name)
def test_the_tables_are_the_definition(base):
    sc = make_scenario("building")
    model = Lapse(base, epsilon=0.2)
    compiled = model.compile(sc)
    tb = sc.tables
    for k, target in enumerate(sc.targets):
        for m in range(model.n_modes(sc)):
            for i, node in enumerate(tb.nodes):
                defined = {(tb.index[n], mode): p for (n, mode), p in
                           model.transition(sc, node, target, m).items()}
                tabled = compiled.successors(k, m, i)
                assert tabled.keys() == defined.keys(), (k, m, node)
                for key, p in defined.items():
                    assert tabled[key] == pytest.approx(p, abs=1e-12)
    here = tb.index[(7, 3)]
    base_steps = base.step_distribution(sc, (7, 3), sc.targets[0])
    uniform = 0.2 / (1 + len(list(sc.graph.neighbors((7, 3)))))
    marginal: dict[int, float] = {}
    for (j, _), p in compiled.successors(0, 0, here).items():
        marginal[j] = marginal.get(j, 0.0) + p
    for j, p in marginal.items():
        assert p == pytest.approx(0.8 * base_steps.get(tb.nodes[j], 0.0) + uniform)


def test_configs_round_trip_and_bad_ones_are_refused():
    model = responders.from_config({"model": "lapse", "base": {"model": "lazy"},
                                    "epsilon": 0.1})
    assert isinstance(model.base, responders.Lazy) and model.epsilon == 0.1
    assert responders.from_config(model.config()) == model
    assert responders.model_label(model.config()) == "lapse(lazy)"
    assert model.fit_params == ("epsilon", "base.p_direct")
    # by name, with the documented defaults: the paper's goal seeker, epsilon 0.05
    assert responders.from_config("lapse") == Lapse(responders.make("goal_seeker"), 0.05)
    assert responders.from_config({"model": "lapse", "epsilon": 0.1}) == \
        Lapse(responders.make("goal_seeker"), 0.1)
    with pytest.raises(ValueError, match="not \\['beta'\\]"):
        responders.from_config({"model": "lapse", "base": "lazy", "beta": 1})
    with pytest.raises(ValueError, match="epsilon"):
        Lapse(responders.make("lazy"), epsilon=1.5)
    with pytest.raises(ValueError, match="not another lapse model"):
        Lapse(Lapse())


def test_a_fit_recovers_the_lapse_rate_and_the_base_parameter():
    sc = make_scenario("building")
    truth = Lapse(responders.make("goal_seeker", p_still=0.3), epsilon=0.15)
    rng = np.random.default_rng(5)
    data = []
    for _ in range(60):
        start = sc.responder_starts[int(rng.integers(len(sc.responder_starts)))]
        target = sc.targets[int(rng.integers(len(sc.targets)))]
        data.append((truth.sample_path(sc, start, target, 40, rng), target))
    result = fit(Lapse(responders.make("goal_seeker")), sc, data, truth.fit_params)
    for name, value in (("epsilon", 0.15), ("base.p_still", 0.3)):
        se = result.stderr[name]
        assert 0 < se < 0.05, (name, se)
        assert abs(result.params[name] - value) <= 4 * se, (name, result.params[name])
    assert result.model.base.p_still == pytest.approx(result.params["base.p_still"])


def test_one_stray_step_no_longer_rules_a_model_out():
    sc = make_scenario("small")
    path = [(1, 2), (0, 2), (0, 1), (0, 0), (0, 1)]  # reaches its goal, then steps off it
    seeker = responders.make("goal_seeker")
    assert trajectory_log_likelihood(seeker, sc, path, (0, 0)) == -math.inf
    lapsing = trajectory_log_likelihood(Lapse(seeker, epsilon=0.05), sc, path, (0, 0))
    assert math.isfinite(lapsing)
