from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

import responders
from airsar_marl import make_scenario, random_rooms_grid, scenario_from_graph

MODEL_CONFIGS = [
    {"model": "goal_seeker"},
    {"model": "goal_seeker", "p_still": 0.2, "p_direct": 0.7},
    {"model": "lazy"},
    {"model": "hesitant"},
    {"model": "hesitant", "p_back": 0.6, "p_still": 0.1},
    {"model": "noisy_rational"},
    {"model": "noisy_rational", "beta": 0.7, "gamma": 0.15},
    {"model": "random_walk"},
    {"model": "misinformed"},
    {"model": "misinformed", "decoy_prior": (4.0, 1.0, 0.0, 2.0)},
    {"model": "sweeper"},
    {"model": "heedless"},
    {"model": "heedless", "base": {"model": "noisy_rational"}, "p_ignore": 0.6},
    {"model": "lapse", "base": {"model": "sweeper"}},
]


def small_random_scenario():
    graph = random_rooms_grid(20, 24, 3, seed=5, room_size=(3, 6))
    return scenario_from_graph(graph, seed=2, name="random-small")


def marked(scenario, every: int = 5):
    """``scenario`` as responders see it with every ``every``-th free node marked a hazard
    (never a start or a candidate)."""
    taken = {scenario.drone_start, *scenario.responder_starts, *scenario.targets}
    free = [n for n in scenario.tables.nodes if n not in taken]
    return scenario.avoiding(free[::every])


SCENARIOS = {"small": lambda: make_scenario("small"), "random": small_random_scenario,
             "small8": lambda: make_scenario("small", connectivity=8),
             "small-marked": lambda: marked(make_scenario("small"), 3),
             "random-marked": lambda: marked(small_random_scenario())}


def _configs_for(scenario):
    for cfg in MODEL_CONFIGS:
        if "decoy_prior" in cfg and len(cfg["decoy_prior"]) != len(scenario.targets):
            continue
        yield cfg


@pytest.mark.parametrize("scenario_name", list(SCENARIOS))
def test_compiled_tables_equal_the_python_definition_everywhere(scenario_name):
    sc = SCENARIOS[scenario_name]()
    tb = sc.tables
    for cfg in _configs_for(sc):
        model = responders.from_config(cfg)
        compiled = model.compile(sc)
        for k, target in enumerate(sc.targets):
            for m in range(compiled.n_modes):
                for i, node in enumerate(tb.nodes):
                    python = model.transition(sc, node, target, m)
                    table = compiled.successors(k, m, i)
                    as_nodes = {(tb.nodes[j], mm): p for (j, mm), p in table.items()}
                    assert as_nodes.keys() == {key for key, p in python.items() if p > 0}, \
                        (cfg, node, target, m)
                    for key, p in python.items():
                        if p > 0:
                            assert as_nodes[key] == pytest.approx(p, abs=1e-12), (cfg, key)
        for k, target in enumerate(sc.targets):
            for r, start in enumerate(sc.responder_starts):
                initial = model.initial_modes(sc, start, target)
                assert np.allclose(compiled.initial[k, r],
                                   [initial.get(m, 0.0) for m in range(compiled.n_modes)])


@pytest.mark.parametrize("scenario_name", list(SCENARIOS))
def test_distributions_are_proper_and_local(scenario_name):
    sc = SCENARIOS[scenario_name]()
    tb = sc.tables
    for cfg in _configs_for(sc):
        model = responders.from_config(cfg)
        compiled = model.compile(sc)
        assert np.all(compiled.prob >= 0)
        assert np.allclose(compiled.prob.sum(axis=3), 1.0)
        assert np.allclose(compiled.cum[..., -1], 1.0)
        used = compiled.prob > 0
        here = np.broadcast_to(np.arange(tb.n_nodes)[None, None, :, None], used.shape)
        nxt = compiled.next_node
        is_local = (nxt == here) | tb_adjacent(tb, here, nxt)
        assert np.all(is_local[used]), cfg
        assert np.all((compiled.next_mode[used] >= 0)
                      & (compiled.next_mode[used] < compiled.n_modes))
        for node in (sc.drone_start, sc.targets[0]):
            for target in sc.targets:
                dist = model.step_distribution(sc, node, target, 0)
                assert math.isclose(sum(dist.values()), 1.0)


@pytest.mark.parametrize("scenario_name", ["small-marked", "random-marked"])
def test_every_model_but_the_heedless_one_plans_around_the_marks(scenario_name):
    """On the scenario with marks, no model steps into a marked node (leaving one is allowed),
    but the one that ignores marks with a set probability, which does with that probability
    where its base would; and where a path around remains, the goal seeker's distance to its
    goal is the one that avoids the marks."""
    sc = SCENARIOS[scenario_name]()
    tb = sc.tables
    closed = np.zeros(tb.n_nodes, dtype=bool)
    closed[[tb.index[n] for n in sc.marked]] = True
    for cfg in _configs_for(sc):
        compiled = responders.from_config(cfg).compile(sc)
        here = np.broadcast_to(np.arange(tb.n_nodes)[None, None, :, None], compiled.prob.shape)
        entering = (compiled.prob > 0) & closed[compiled.next_node] & \
            (compiled.next_node != here)
        if cfg["model"] == "heedless":  # off the marks, it steps in as often as it ignores
            ignoring = responders.from_config(cfg).base.compile(sc.unmarked)
            into = (ignoring.prob * closed[ignoring.next_node]).sum(axis=3)
            mass = (compiled.prob * entering).sum(axis=3)
            assert np.allclose(mass[:, :, ~closed], cfg.get("p_ignore", 0.3) *
                               into[:, :, ~closed]), cfg
            assert entering.any(), cfg  # the marks are on its paths: it does step in
        else:
            assert not entering.any(), cfg
    graph_without = sc.unmarked.graph.copy()
    graph_without.remove_nodes_from(sc.marked)
    for k, target in enumerate(sc.targets):
        lengths = nx.single_source_shortest_path_length(graph_without, target)
        for node, steps in lengths.items():
            assert tb.target_dist[k, tb.index[node]] == steps


def tb_adjacent(tb, a, b):
    flat_a, flat_b = a.ravel(), b.ravel()
    adjacent = (tb.open_neighbors[flat_a] == flat_b[:, None]).any(axis=1)
    return adjacent.reshape(a.shape)


def test_goal_seeker_matches_the_paper_and_splits_ties_uniformly():
    sc = make_scenario("small")
    model = responders.make("goal_seeker", p_still=0.5)
    dist = model.step_distribution(sc, (1, 1), (0, 0))
    # two shortest-path successors (N and W), four neighbours in all
    move = 0.5
    assert dist[(0, 1)] == pytest.approx(move * (0.95 / 2 + 0.05 / 4))
    assert dist[(1, 0)] == pytest.approx(move * (0.95 / 2 + 0.05 / 4))
    assert dist[(2, 1)] == pytest.approx(move * 0.05 / 4)
    assert dist[(1, 2)] == pytest.approx(move * 0.05 / 4)
    assert dist[(1, 1)] == pytest.approx(0.5)
    assert model.step_distribution(sc, (0, 0), (0, 0)) == {(0, 0): 1.0}
    # empirically, ties are split evenly: n = 20000 draws, each tie has p = 0.24375
    rng = np.random.default_rng(0)
    tb = sc.tables
    k, i = sc.targets.index((0, 0)), tb.index[(1, 1)]
    counts = {}
    for _ in range(20000):
        action, _ = model.act(sc, i, k, 0, rng)
        node = tb.nodes[tb.step(i, action)]
        counts[node] = counts.get(node, 0) + 1
    n = 20000
    for node, p in dist.items():
        sd = math.sqrt(n * p * (1 - p))
        assert abs(counts.get(node, 0) - n * p) <= 5 * sd, (node, counts)


@pytest.mark.parametrize("cfg", MODEL_CONFIGS[:9] + MODEL_CONFIGS[10:], ids=lambda c: str(c))
def test_empirical_step_frequencies_match_the_distribution(cfg):
    sc = make_scenario("building")
    model = responders.from_config(cfg)
    tb = sc.tables
    rng = np.random.default_rng(1234)
    target = sc.targets[3]
    k = 3
    node = (7, 5)
    mode = next(iter(model.initial_modes(sc, sc.responder_starts[0], target)))
    expected = model.transition(sc, node, target, mode)
    n = 12000
    counts: dict = {}
    compiled = model.compile(sc)
    for _ in range(n):
        _, nxt, nm = compiled.sample(k, mode, tb.index[node], float(rng.random()))
        key = (tb.nodes[nxt], nm)
        counts[key] = counts.get(key, 0) + 1
    assert set(counts) <= set(expected)
    for key, p in expected.items():
        sd = math.sqrt(n * p * (1 - p))
        assert abs(counts.get(key, 0) - n * p) <= 5 * sd + 1, (key, p, counts.get(key))


def test_misinformed_reaches_the_true_target_after_its_decoy():
    sc = make_scenario("building")
    model = responders.make("misinformed", p_still=0.3)
    rng = np.random.default_rng(7)
    target = sc.targets[0]
    decoys_seen = set()
    for _ in range(30):
        path = model.sample_path(sc, sc.responder_starts[1], target, 400, rng)
        assert path[-1] == target
        first_truth = path.index(target)
        visited = [t for t in sc.targets if t != target and t in path[:first_truth]]
        assert visited, "it went to the truth without visiting a decoy first"
        decoys_seen.add(visited[0])
    assert len(decoys_seen) >= 3  # decoys are drawn from the (uniform) prior


def test_sweeper_tours_nearest_first_and_stops_at_the_target():
    sc = make_scenario("small")
    model = responders.make("sweeper", p_still=0.0, p_direct=1.0)
    start = (1, 2)
    tour = model.tour(sc, start)
    assert [sc.targets[j] for j in tour][:2] == [(0, 0), (0, 4)]
    path = model.sample_path(sc, start, (4, 4), 40, np.random.default_rng(0))
    assert path[-1] == (4, 4)
    order = [t for t in path if t in sc.targets]
    assert order[0] == (0, 0) and (0, 4) in order


def test_random_walk_ignores_the_target():
    sc = make_scenario("small")
    model = responders.make("random_walk")
    a = model.step_distribution(sc, (2, 2), (0, 0))
    b = model.step_distribution(sc, (2, 2), (4, 4))
    assert a == b and all(p == pytest.approx(0.2) for p in a.values())


def test_noisy_rational_is_boltzmann_over_cost_to_go():
    sc = make_scenario("small")
    model = responders.make("noisy_rational", beta=1.5)
    dist = model.step_distribution(sc, (2, 2), (0, 0))
    weights = {w: math.exp(-1.5 * (abs(w[0]) + abs(w[1])))
               for w in [(2, 2), (1, 2), (2, 1), (3, 2), (2, 3)]}
    total = sum(weights.values())
    for w, x in weights.items():
        assert dist[w] == pytest.approx(x / total)


def test_sampling_is_deterministic_under_a_seed():
    sc = make_scenario("building")
    for cfg in MODEL_CONFIGS:
        if "decoy_prior" in cfg:
            continue
        model = responders.from_config(cfg)
        a = model.sample_path(sc, sc.responder_starts[0], sc.targets[5], 60,
                              np.random.default_rng(99))
        b = model.sample_path(sc, sc.responder_starts[0], sc.targets[5], 60,
                              np.random.default_rng(99))
        assert a == b


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: responders.make("goalseeker"), "unknown responder model 'goalseeker'"),
    (lambda: responders.make("goal_seeker", beta=2), "has no parameter 'beta'"),
    (lambda: responders.make("goal_seeker", p_still=1.5), "p_still must be a probability"),
    (lambda: responders.make("goal_seeker", p_still=-0.1), "p_still must be a probability"),
    (lambda: responders.make("noisy_rational", beta=-1), "beta must be a finite number >= 0"),
    (lambda: responders.make("noisy_rational", gamma=2), "gamma must be a probability"),
    (lambda: responders.make("misinformed", decoy_prior=(-1, 1)), "decoy_prior"),
    (lambda: responders.from_config({"beta": 2}), "with a 'model' key"),
])
def test_clear_errors(call, fragment):
    with pytest.raises(ValueError, match=fragment):
        call()


def test_registry_and_configs_round_trip():
    assert set(responders.MODELS) == {"goal_seeker", "noisy_rational", "random_walk",
                                      "misinformed", "sweeper", "lazy", "hesitant"}
    for name in responders.MODELS:
        model = responders.make(name)
        assert responders.from_config(model.config()) == model
    assert responders.parameters("goal_seeker") == {"p_still": 0.5, "p_direct": 0.95,
                                                    "p_back": 0.0}
    assert responders.make("lazy").p_still == 0.8
    assert responders.make("hesitant").p_back == 0.2


def test_compiled_tables_are_cached_per_scenario():
    sc = make_scenario("small")
    model = responders.make("goal_seeker")
    assert model.compile(sc) is model.compile(sc)
    assert model.compile(make_scenario("small")) is not model.compile(sc)


def test_sweeper_needs_a_scenario_start():
    sc = make_scenario("small")
    with pytest.raises(ValueError, match="tours start at the scenario's responder starts"):
        responders.make("sweeper").initial_modes(sc, (0, 1), sc.targets[0])


def test_misinformed_decoy_prior_must_fit_the_scenario():
    sc = make_scenario("building")
    with pytest.raises(ValueError, match="decoy_prior has 4 weights for the 8 targets"):
        responders.make("misinformed", decoy_prior=(1, 1, 1, 1)).compile(sc)
