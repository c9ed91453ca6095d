from __future__ import annotations

import functools
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import responders
from airsar_marl import (
    DRONE,
    Sensor,
    WorldState,
    make_scenario,
    parallel_env,
    random_rooms_grid,
    responder_name,
    scenario_from_graph,
)
from planners import make_belief
from planners.beliefs.base import FilterModel
from reference_filters import brute_force_posterior, joint_from_belief


def tiny_random_scenario():
    graph = random_rooms_grid(12, 14, 2, seed=4, room_size=(3, 4))
    return scenario_from_graph(graph, targets=3, seed=1, name="tiny-random")


def play(scenario, models, steps, seed, sensor_range=0, detection_prob=1.0, drone_actions=None,
         sensor=None):
    """Drone observations from the environment with responders acting by ``models``; the
    drone moves by ``drone_actions`` (or at random); ``sensor`` instead of the range and
    detection probability."""
    sensor = sensor or Sensor(range=sensor_range, detection_prob=detection_prob)
    env = parallel_env(scenario=scenario, n_responders=len(models), sensor=sensor,
                       max_cycles=10_000)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    policies = [responders.ResponderPolicy(responders.from_config(m), scenario) for m in models]
    for r, policy in enumerate(policies):
        policy.reset(obs[responder_name(r)], rng)
    trace = []
    for t in range(steps):
        if not env.agents:
            break
        if drone_actions is not None:
            action = drone_actions[t]
        else:
            action = int(rng.choice(np.flatnonzero(obs[DRONE]["action_mask"])))
        actions = {DRONE: action}
        for r, policy in enumerate(policies):
            actions[responder_name(r)] = policy.act(obs[responder_name(r)], rng)
        obs, _, term, _, _ = env.step(actions)
        trace.append((action, obs[DRONE]["observation"].copy(), env.state().copy()))
        if term[DRONE]:
            break
    return trace


def assert_joint_equal(belief, reference, tol=1e-9):
    joint = joint_from_belief(belief)
    keys = {k for k, v in reference.items() if v > tol} | {k for k, v in joint.items() if v > tol}
    for key in keys:
        assert joint.get(key, 0.0) == pytest.approx(reference.get(key, 0.0), abs=tol), key


CASES = [
    ("small", ["goal_seeker"], 6, 0, 1.0),
    ("small", ["misinformed"], 6, 0, 1.0),
    ("small", ["noisy_rational"], 5, 1, 0.8),
    ("small", ["goal_seeker", "goal_seeker"], 3, 0, 1.0),
    ("small", ["lazy", "noisy_rational"], 3, 1, 1.0),
    ("tiny", ["goal_seeker"], 6, 0, 1.0),
    ("tiny", ["hesitant"], 5, 1, 0.7),
    ("tiny", ["goal_seeker", "random_walk"], 3, 0, 1.0),
]


@pytest.mark.parametrize(("where", "models", "steps", "sensor_range", "p_det"), CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cf_equals_brute_force_enumeration(where, models, steps, sensor_range, p_det, seed):
    sc = make_scenario("small") if where == "small" else tiny_random_scenario()
    trace = play(sc, models, steps, seed, sensor_range, p_det)
    belief = make_belief("cF", sc, models, sensor=Sensor(range=sensor_range, detection_prob=p_det))
    for action, obs, _ in trace:
        belief.update(action, obs)
    model_objs = [responders.from_config(m) for m in models]
    reference = brute_force_posterior(sc, model_objs, [o for _, o, _ in trace], sensor_range,
                                      p_det)
    assert belief.rebuilds == 0
    assert_joint_equal(belief, reference)
    marginal = {}
    for (k, _), p in reference.items():
        marginal[k] = marginal.get(k, 0.0) + p
    assert np.allclose(belief.target_weights(),
                       [marginal.get(k, 0) for k in range(len(sc.targets))])
    joint = np.array(list(reference.values()))
    assert belief.entropy("bH") == pytest.approx(-(joint * np.log(joint)).sum())
    m = np.array([p for p in marginal.values() if p > 0])
    assert belief.entropy("gH") == pytest.approx(-(m * np.log(m)).sum())


def start_observation(scenario, n_responders, seed, sensor_range, detection_prob):
    """What the drone sees before its first move in the episode :func:`play` plays."""
    env = parallel_env(scenario=scenario, n_responders=n_responders, sensor_range=sensor_range,
                       detection_prob=detection_prob, max_cycles=10_000)
    obs, _ = env.reset(seed=seed)
    return obs[DRONE]["observation"].copy()


@pytest.mark.parametrize(("where", "models", "steps", "sensor_range", "p_det"),
                         [c for c in CASES if c[3] > 0] +
                         [("small", ["goal_seeker", "noisy_rational"], 3, 1, 0.6)])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", ["cF", "aF"])
def test_the_start_observation_is_absorbed_as_brute_force_does(where, models, steps,
                                                               sensor_range, p_det, seed, name):
    """What the drone sees before its first move (responders beside its start, in range),
    then each step's: the posterior of enumerating every history, for cF and for aF with
    room for every state."""
    sc = make_scenario("small") if where == "small" else tiny_random_scenario()
    start = start_observation(sc, len(models), seed, sensor_range, p_det)
    trace = play(sc, models, steps, seed, sensor_range, p_det)
    params = {"n_states": 10_000} if name == "aF" else {}
    belief = make_belief(name, sc, models, sensor=Sensor(range=sensor_range, detection_prob=p_det),
                         **params).observe_start(start)
    assert 0 < belief.observation_probability <= 1
    for action, obs, _ in trace:
        belief.update(action, obs)
    reference = brute_force_posterior(sc, [responders.from_config(m) for m in models],
                                      [o for _, o, _ in trace], sensor_range, p_det,
                                      start=start)
    assert belief.rebuilds == 0
    assert_joint_equal(belief, reference)


def test_the_start_observations_probabilities_are_the_priors():
    """Two starts beside the drone, a range-1 sensor missing with probability 0.4: unseen
    0.4, seen at either 0.3, and seen, the responder is where it was seen."""
    sc = make_scenario("small")
    outcomes = make_belief("cF", sc, ["goal_seeker"],
                           sensor=Sensor(range=1, detection_prob=0.6)).start_outcomes()
    tb = sc.tables
    by_seen = {obs.responders: p for obs, p, _ in outcomes}
    assert by_seen == pytest.approx({(-1,): 0.4, (tb.index[(1, 2)],): 0.3,
                                     (tb.index[(2, 1)],): 0.3})
    for obs, _, after in outcomes:
        weights = after.responder_weights(0)
        if obs.responders[0] >= 0:
            assert weights[obs.responders[0]] == pytest.approx(1.0)
        else:  # unseen: the two starts as likely as before
            assert weights[tb.index[(1, 2)]] == pytest.approx(0.5)


@pytest.mark.parametrize("name", ["cF", "aF", "particles"])
def test_a_start_observation_that_shows_nothing_changes_nothing(name):
    """With a range-0 sensor nothing is in sight at the start: the belief (a particle set
    too, and its generator) is left as it was."""
    sc = make_scenario("small")
    belief = make_belief(name, sc, ["goal_seeker"])
    before = belief.copy()
    state = belief.rng.bit_generator.state if name == "particles" else None
    drone = sc.tables.index[sc.drone_start]
    assert belief.observe_start([drone, -1, -1]) is belief
    assert belief.observation_probability == 1.0
    if name == "particles":
        assert belief.rng.bit_generator.state == state
        assert (belief.targets is before.targets) and (belief.codes is before.codes)
    else:
        assert belief.fingerprint() == before.fingerprint() and belief.w is before.w


def test_particles_absorb_the_start_observation():
    sc = make_scenario("small")
    belief = make_belief("particles", sc, ["goal_seeker"], sensor=Sensor(range=1), seed=3)
    seen = sc.tables.index[(2, 1)]
    belief.observe_start([sc.tables.index[sc.drone_start], seen, -1])
    assert belief.responder_weights(0)[seen] == 1.0
    assert belief.observation_probability == pytest.approx(0.5, abs=0.05)


def test_the_start_observation_comes_once_before_any_move():
    sc = make_scenario("small")
    drone = sc.tables.index[sc.drone_start]
    belief = make_belief("cF", sc, ["goal_seeker"], sensor=Sensor(range=1))
    with pytest.raises(ValueError, match="puts the drone at node index 0, but it starts at"):
        belief.observe_start([0, -1, -1])
    belief.update(0, [drone, -1, -1])
    with pytest.raises(ValueError, match="comes before the first move, but this belief has "
                                         "absorbed 1 moves"):
        belief.observe_start([drone, -1, -1])


def dense_joint_filter(sc, models, trace, sensor_range=0, p_det=1.0):
    """A joint (not factored) filter over (k, states...) using the Python definitions."""
    tb = sc.tables

    from reference_filters import _obs_likelihood, hop_chances

    chance = hop_chances(tb, sensor_range, p_det)

    @functools.cache
    def moves_of(r, n, k, m):
        return [((tb.index[n2], m2), p) for (n2, m2), p in
                models[r].transition(sc, tb.nodes[n], sc.targets[k], m).items()]

    belief = {}
    for k, target in enumerate(sc.targets):
        per_r = []
        for m in models:
            options = {}
            for s, ps in zip(sc.responder_starts, sc.responder_start_prior, strict=True):
                for mode, pm in m.initial_modes(sc, s, target).items():
                    options[(tb.index[s], mode)] = options.get((tb.index[s], mode), 0) + ps * pm
            per_r.append(options)
        import itertools
        for combo in itertools.product(*(o.items() for o in per_r)):
            key = (k, tuple(s for s, _ in combo))
            belief[key] = sc.target_prior[k] * float(np.prod([p for _, p in combo]))
    import itertools
    for _, obs, _ in trace:
        drone, seen, seen_target = obs[0], obs[1:-1], obs[-1]
        nxt = {}
        for (k, states), w in belief.items():
            moves = [moves_of(r, n, k, m) for r, (n, m) in enumerate(states)]
            for combo in itertools.product(*moves):
                like = _obs_likelihood(drone, tb.target_index[k], seen_target, chance,
                                       survivor=True)
                for r, ((n2, _), _) in enumerate(combo):
                    like *= _obs_likelihood(drone, n2, seen[r], chance)
                p = w * like * float(np.prod([q for _, q in combo]))
                if p > 0:
                    key = (k, tuple(s for s, _ in combo))
                    nxt[key] = nxt.get(key, 0.0) + p
        total = sum(nxt.values())
        belief = {key: v / total for key, v in nxt.items()}
    return belief


@pytest.mark.parametrize("models", [["goal_seeker", "goal_seeker"],
                                    ["misinformed", {"model": "noisy_rational", "gamma": 0.2}]])
def test_factored_form_equals_the_joint_filter(models):
    sc = make_scenario("small")
    trace = play(sc, models, 6, seed=5)
    belief = make_belief("cF", sc, models)
    for action, obs, _ in trace:
        belief.update(action, obs)
    reference = dense_joint_filter(sc, [responders.from_config(m) for m in models], trace)
    assert_joint_equal(belief, reference)


@pytest.mark.parametrize("models", [["goal_seeker"], ["misinformed", "goal_seeker"]])
def test_af_with_many_states_equals_cf(models):
    sc = make_scenario("building")
    trace = play(sc, models, 25, seed=3, sensor_range=1)
    exact = make_belief("cF", sc, models, sensor=Sensor(range=1))
    approx = make_belief("aF", sc, models, sensor=Sensor(range=1), n_states=10**6)
    for action, obs, _ in trace:
        exact.update(action, obs)
        approx.update(action, obs)
        assert np.allclose(exact.target_weights(), approx.target_weights())
        assert exact.entropy("bH") == pytest.approx(approx.entropy("bH"))
    for r in range(len(models)):
        assert np.allclose(exact.responder_weights(r), approx.responder_weights(r))


def test_af_truncates_to_n_states_and_reports_entropy_before():
    sc = make_scenario("large")
    trace = play(sc, ["goal_seeker"], 6, seed=0)
    exact = make_belief("cF", sc, ["goal_seeker"])
    approx = make_belief("aF", sc, ["goal_seeker"], n_states=20)
    for action, obs, _ in trace[:1]:
        exact.update(action, obs)
        approx.update(action, obs)
    assert len(approx.factors[0].codes) <= 20
    assert len(exact.factors[0].codes) > 20
    # entropy before truncation: the same as the exact filter's after one step from the prior
    # (the initial truncation kept all 64 states? no: the prior has 64 > 20 states)
    assert approx.entropy("gH") <= exact.entropy("gH") + 1e-12


def hand_ratio(g, previous, seen, dist):
    return dist[previous][g] / (dist[previous][seen] + dist[seen][g])


def test_af_reconstruction_case_ii_gives_the_paper_weights():
    """Responder seen where no state puts it: p(x_g) ~ p_g(t_o) c(l_old, g) / (c(l_old, l*) +
    c(l*, g)), with l_old the (uniform) start distribution since it was never seen."""
    sc = make_scenario("small")
    belief = make_belief("aF", sc, ["goal_seeker"], n_states=4)
    tb = sc.tables
    drone_at = tb.index[(3, 2)]
    obs = np.array([drone_at, drone_at, -1])  # seen at (3, 2) after one step: impossible
    belief.update(3, obs)  # S
    assert belief.rebuilds == 1
    dist = dict(nx.all_pairs_shortest_path_length(sc.graph))
    weights = [0.25 * 0.5 * sum(hand_ratio(g, s, (3, 2), dist) for s in sc.responder_starts)
               for g in sc.targets]
    # by hand: 3/7, 4/7, 4/5, 1 for (0,0), (0,4), (4,0), (4,4)
    assert np.allclose(np.array(weights) / 0.25, [3 / 7, 4 / 7, 4 / 5, 1])
    assert np.allclose(belief.target_weights(), np.array(weights) / sum(weights))
    assert belief.responder_marginal(0) == {(3, 2): 1.0}


def test_af_reconstruction_case_i_regenerates_from_the_prior():
    """All mass on one target, found empty: each unvisited target gets p_g(t_o) (here the
    prior, the responder never seen) and the responder is re-simulated toward it."""
    sc = make_scenario("small")
    belief = make_belief("aF", sc, ["goal_seeker"], n_states=1)
    assert np.allclose(belief.target_weights(), [1, 0, 0, 0])  # kept: target (0, 0)
    tb = sc.tables
    reference = make_belief("cF", sc, ["goal_seeker"])
    for action, node in ((1, (1, 2)), (4, (1, 1)), (1, (0, 1)), (4, (0, 0))):
        obs = np.array([tb.index[node], -1, -1])
        belief.update(action, obs)
        reference.update(action, obs)
    assert belief.rebuilds == 1
    assert belief.entropy("gH") == pytest.approx(math.log(3))  # 1/3 each, before truncation
    # the re-simulated responder for target g is the exact filter's, given g
    g = 3
    assert reference.target_weights()[g] > 0
    seg_exact = dict(zip(*reference.factors[0].segment(g), strict=True))
    assert belief.target_weights()[0] == 0.0
    resim = belief._resimulate(0, belief._previous_positions(0), np.array([0, 1, 1, 1], bool))
    seg_rebuilt = dict(zip(*resim.segment(g), strict=True))
    assert seg_rebuilt.keys() == seg_exact.keys()
    for c, p in seg_exact.items():
        assert seg_rebuilt[c] == pytest.approx(p)


def test_a_fleet_s_rebuild_re_simulates_with_every_drone_s_sightings():
    """Case I in a fleet: the responder re-simulated since its last sighting is the exact
    team filter's, given the target: what the other drone saw empty counts too."""
    sc = make_scenario("small")
    tb = sc.tables
    belief = make_belief("aF", sc, ["goal_seeker"], n_states=1, n_drones=2, share="all")
    reference = make_belief("cF", sc, ["goal_seeker"], n_drones=2, share="all")
    drone_0 = ((1, (1, 2)), (4, (1, 1)), (1, (0, 1)), (4, (0, 0)))  # to the kept target
    drone_1 = ((2, 3), (1, 3), (1, 4), (0, 4))  # over the responder's way to (0, 4)
    for (action, node), other in zip(drone_0, drone_1, strict=True):
        obs = np.array([tb.index[node], tb.index[other], -1, -1])
        belief.update(action, obs)
        reference.update(action, obs)
    assert belief.rebuilds == 1
    resim = belief._resimulate(0, belief._previous_positions(0), np.array([0, 1, 1, 1], bool))
    possible = np.flatnonzero(reference.target_weights() > 0)
    assert len(possible) == 2
    for g in possible:
        exact = dict(zip(*reference.factors[0].segment(g), strict=True))
        rebuilt = dict(zip(*resim.segment(g), strict=True))
        assert rebuilt.keys() == exact.keys()
        for c, p in exact.items():
            assert rebuilt[c] == pytest.approx(p)


@pytest.mark.parametrize("name", ["cF", "aF", "particles"])
@pytest.mark.parametrize("true_model", ["random_walk", "sweeper"])
def test_beliefs_survive_a_model_that_calls_observations_impossible(name, true_model):
    sc = make_scenario("building")
    trace = play(sc, [true_model, "goal_seeker"], 60, seed=2, sensor_range=1)
    assumed = [{"model": "goal_seeker", "p_direct": 1.0, "p_still": 0.0}] * 2
    belief = make_belief(name, sc, assumed, sensor=Sensor(range=1))
    for action, obs, _ in trace:
        belief.update(action, obs)
        w = belief.target_weights()
        assert np.all(np.isfinite(w)) and w.sum() == pytest.approx(1.0) and np.all(w >= 0)
        for r in range(2):
            assert belief.responder_weights(r).sum() == pytest.approx(1.0)
        assert np.isfinite(belief.entropy("bH"))
    repaired = belief.reinvigorations if name == "particles" else belief.rebuilds
    assert repaired > 0


@given(st.integers(0, 10_000), st.sampled_from(["goal_seeker", "misinformed", "sweeper",
                                                 "noisy_rational"]),
       st.integers(1, 2), st.integers(0, 1))
@settings(max_examples=40, deadline=None)
def test_every_belief_stays_a_distribution_containing_the_truth(seed, model, n, sensor_range):
    sc = make_scenario("small")
    models = [model] * n
    trace = play(sc, models, 14, seed, sensor_range)
    beliefs = {name: make_belief(name, sc, models, sensor=Sensor(range=sensor_range))
               for name in ("cF", "aF", "particles")}
    for action, obs, state in trace:
        for name, belief in beliefs.items():
            belief.update(action, obs)
            w = belief.target_weights()
            assert np.all(w >= 0) and w.sum() == pytest.approx(1.0), name
            for r in range(n):
                rw = belief.responder_weights(r)
                assert np.all(rw >= 0) and rw.sum() == pytest.approx(1.0), name
            assert belief.entropy("gH") >= 0 and belief.entropy("bH") >= belief.entropy("gH") - 1e-9
        exact = beliefs["cF"]
        world = WorldState.decode(state)
        assert exact.target_weights()[sc.tables.candidate_of(world.target)] > 0
        for r in range(n):
            assert exact.responder_weights(r)[world.responders[r]] > 0


def test_sample_follows_the_belief():
    sc = make_scenario("small")
    belief = make_belief("cF", sc, ["goal_seeker"])
    trace = play(sc, ["goal_seeker"], 3, seed=1)
    for action, obs, _ in trace:
        belief.update(action, obs)
    rng = np.random.default_rng(0)
    n = 8000
    counts = np.zeros(len(sc.targets))
    for _ in range(n):
        counts[belief.sample(rng).target] += 1
    w = belief.target_weights()
    sd = np.sqrt(n * w * (1 - w))
    assert np.all(np.abs(counts - n * w) <= 5 * sd + 1)


def test_copies_are_independent():
    sc = make_scenario("small")
    belief = make_belief("cF", sc, ["goal_seeker"])
    trace = play(sc, ["goal_seeker"], 4, seed=3)
    clone = belief.copy()
    for action, obs, _ in trace:
        belief.update(action, obs)
    assert np.allclose(clone.target_weights(), 0.25)
    assert clone.steps == 0 and belief.steps == len(trace)


def test_bad_arguments():
    sc = make_scenario("small")
    with pytest.raises(ValueError, match="unknown belief 'xF'"):
        make_belief("xF", sc, ["goal_seeker"])
    with pytest.raises(ValueError, match="has no parameter 'n_states'"):
        make_belief("cF", sc, ["goal_seeker"], n_states=3)
    with pytest.raises(ValueError, match="one responder model per responder"):
        make_belief("cF", sc, "goal_seeker")
    with pytest.raises(ValueError, match="n_states must be a positive integer"):
        make_belief("aF", sc, ["goal_seeker"], n_states=0)
    belief = make_belief("cF", sc, ["goal_seeker"])
    with pytest.raises(ValueError, match="expected the drone's observation"):
        belief.update(0, np.array([12, -1]))
    with pytest.raises(ValueError, match="leads to"):
        belief.update(1, np.array([12, -1, -1]))
    with pytest.raises(ValueError, match="entropy kind"):
        belief.entropy("xH")


def test_goal_recognizer_ranks_the_true_goal_first():
    sc = make_scenario("building")
    recognizer = planners.CostGoalRecognizer(sc, beta=1.0)
    walker = responders.make("goal_seeker", p_still=0.0, p_direct=1.0)
    rng = np.random.default_rng(11)
    for goal in sc.targets:
        for start in sc.responder_starts:
            path = walker.sample_path(sc, start, goal, 80, rng)
            arrive = path.index(goal)
            observed = path[: max(2, int(0.75 * arrive))]
            posterior = recognizer.posterior(observed)
            best = max(posterior, key=posterior.get)
            tied = [g for g, p in posterior.items() if p == pytest.approx(posterior[best])]
            assert goal in tied and len(tied) <= 2, (goal, observed, posterior)


def test_goal_recognizer_is_cost_difference_sigmoid():
    sc = make_scenario("small")
    recognizer = planners.CostGoalRecognizer(sc, beta=2.0)
    post = recognizer.posterior([(1, 2), (0, 2)])
    # cost differences: (0,0): 1+2-3 = 0, (0,4): 0, (4,0): 1+6-5 = 2, (4,4): 2
    like = [1 / (1 + math.exp(2 * d)) for d in (0, 0, 2, 2)]
    assert list(post.values()) == pytest.approx([x / sum(like) for x in like])


@pytest.mark.parametrize(("belief_name", "team", "sensor_range"), [
    ("cF", 1, 0), ("cF", 3, 0), ("aF", 2, 0), ("cF", 2, 1)])
def test_outcomes_of_a_factored_filter_equal_updating_by_each(belief_name, team, sensor_range):
    """The exact filters combine each responder's factor, updated once per view, into the
    team's outcomes: the same observations, probabilities and beliefs as the generic way,
    which updates a copy by every observation a move can bring."""
    from planners.beliefs.base import Belief

    sc = make_scenario("small")
    params = {"n_states": 8} if belief_name == "aF" else {}
    belief = make_belief(belief_name, sc, ["goal_seeker"] * team, sensor=Sensor(range=sensor_range),
                         **params)
    tb = sc.tables
    here = belief.drone
    for action in range(tb.n_actions):
        if not tb.action_mask[here, action]:
            continue
        fast = belief.outcomes(action)
        slow = Belief.outcomes(belief, action)
        assert [o for o, _, _ in fast] == [o for o, _, _ in slow]
        assert [p for _, p, _ in fast] == pytest.approx([p for _, p, _ in slow], abs=1e-12)
        assert sum(p for _, p, _ in fast) == pytest.approx(1.0)
        for (_, _, a), (_, _, b) in zip(fast, slow, strict=True):
            assert np.array_equal(a.target_weights(), b.target_weights())
            for r in range(team):
                assert np.array_equal(a.responder_weights(r), b.responder_weights(r))
            assert a.drone_path == b.drone_path and a.sightings == b.sightings


def test_the_fingerprint_tells_beliefs_apart_and_equal_ones_alike():
    """Equal beliefs share a fingerprint, whatever rounding their sums carry; a different
    drone node, weight or factor changes it."""
    sc = make_scenario("small")
    tb = sc.tables
    start = make_belief("cF", sc, ["goal_seeker"])
    east = tb.step(start.drone, 2)
    after = start.copy().update(2, np.array([east, -1, -1]))
    again = start.copy().update(2, np.array([east, -1, -1]))
    assert after.fingerprint() == again.fingerprint() == after.copy().fingerprint()
    assert after.fingerprint() != start.fingerprint()
    rounded = after.copy()
    rounded.w = after.w * (1 + 1e-15)  # the same belief summed in another order
    assert rounded.fingerprint() == after.fingerprint()
    moved = after.copy()
    moved.w = np.array([0.7, 0.1, 0.1, 0.1])
    assert moved.fingerprint() != after.fingerprint()
    elsewhere = after.copy()
    elsewhere.drone = start.drone
    assert elsewhere.fingerprint() != after.fingerprint()


def test_the_step_table_is_the_models_tables_with_the_steps_that_happen_first():
    """Each responder's steps by state code hold its model's table entries (probability,
    running sum, next state, its node), the nonzero ones first in their order, for models
    with different mode counts side by side."""
    sc = make_scenario("small")
    fm = FilterModel(sc, ["misinformed", "goal_seeker", "noisy_rational"])
    steps = fm.model.steps
    assert list(steps.n_modes) == [c.n_modes for c in fm.compiled]
    for r, compiled in enumerate(fm.compiled):
        modes = compiled.n_modes
        for code in range(fm.n_targets * modes * fm.n_nodes):
            b, m, i = fm.decode(r, code)
            live = np.flatnonzero(compiled.prob[b, m, i] > 0)
            n = len(live)
            assert np.array_equal(steps.prob[r, code, :n], compiled.prob[b, m, i, live])
            assert np.array_equal(steps.cum[r, code, :n], compiled.cum[b, m, i, live])
            assert not steps.prob[r, code, n:].any()
            nodes = compiled.next_node[b, m, i, live]
            assert np.array_equal(steps.node[r, code, :n], nodes)
            assert np.array_equal(steps.code[r, code, :n], [
                fm.code(r, b, int(mode), int(j))
                for mode, j in zip(compiled.next_mode[b, m, i, live], nodes, strict=True)])


@pytest.mark.parametrize(("name", "models", "sensor_range", "p_det"), [
    ("cF", ["goal_seeker"], 1, 0.6), ("cF", ["goal_seeker", "noisy_rational"], 1, 0.7),
    ("aF", ["goal_seeker"], 1, 0.6), ("cF", ["hesitant"], 2, 0.5),
    ("cF", ["goal_seeker"], 0, 0.6)])
@pytest.mark.parametrize("seed", [0, 3])
def test_outcome_probabilities_sum_to_one_and_equal_enumeration_with_detection_below_one(
        name, models, sensor_range, p_det, seed):
    """Every observation a move can bring, with its probability, as enumerating every joint
    history, move and sensor reading gives it; a sensor that misses (detection below 1)
    weighs each reading by its probability, so a filter that forgets it sums past 1."""
    from reference_filters import brute_force_outcomes

    sc = make_scenario("small")
    trace = play(sc, models, 2, seed, sensor_range, p_det)
    params = {"n_states": 10_000} if name == "aF" else {}
    belief = make_belief(name, sc, models, sensor=Sensor(range=sensor_range, detection_prob=p_det),
                         **params)
    for action, obs, _ in trace:
        belief.update(action, obs)
    model_objs = [responders.from_config(m) for m in models]
    tb = sc.tables
    for action in np.flatnonzero(tb.action_mask[belief.drone]):
        outcomes = belief.outcomes(int(action))
        assert sum(p for _, p, _ in outcomes) == pytest.approx(1.0, abs=1e-12)
        got = {(*obs.responders, obs.target): p for obs, p, _ in outcomes}
        expected = brute_force_outcomes(sc, model_objs, [o for _, o, _ in trace],
                                        int(tb.step(belief.drone, int(action))),
                                        sensor_range, p_det)
        assert got == pytest.approx(expected, abs=1e-12)


CAMERAS = [
    Sensor(kind="los", range=4, detection_prob=0.8, confirm_range=2),
    Sensor(kind="los", range=3, detection_prob=0.9, falloff="linear", falloff_scale=5.0,
           confirm_range=1, confirm_prob=0.7),
    Sensor(kind="los", range=3, falloff="exponential", falloff_scale=4.0),
]


@pytest.mark.parametrize("sensor", CAMERAS, ids=["camera", "linear", "exponential"])
@pytest.mark.parametrize(("name", "models"), [("cF", ["goal_seeker"]),
                                              ("cF", ["noisy_rational", "goal_seeker"]),
                                              ("aF", ["hesitant"])])
@pytest.mark.parametrize("seed", [0, 1])
def test_under_a_camera_the_filters_are_brute_force_enumeration(sensor, name, models, seed):
    """Line of sight across the rooms, a chance that falls with distance, the survivor
    confirmed nearer: the start observation and every step's, as enumerating every history
    with the sensor's own definition (line of sight by exact clipping) gives them."""
    from reference_sight import sight_chances

    sc = tiny_random_scenario()
    env = parallel_env(scenario=sc, n_responders=len(models), sensor=sensor, max_cycles=10_000)
    start = env.reset(seed=seed)[0][DRONE]["observation"].copy()
    trace = play(sc, models, 5 if len(models) == 1 else 3, seed, sensor=sensor)
    params = {"n_states": 100_000} if name == "aF" else {}
    belief = make_belief(name, sc, models, sensor=sensor, **params).observe_start(start)
    for action, obs, _ in trace:
        belief.update(action, obs)
    chance = sight_chances(sc, sensor)
    reference = brute_force_posterior(sc, [responders.from_config(m) for m in models],
                                      [o for _, o, _ in trace], start=start, chance=chance)
    assert belief.rebuilds == 0
    assert_joint_equal(belief, reference)


@pytest.mark.parametrize("sensor", CAMERAS[:2], ids=["camera", "linear"])
@pytest.mark.parametrize("seed", [0, 2])
def test_under_a_camera_the_outcomes_sum_to_one_and_equal_enumeration(sensor, seed):
    from reference_filters import brute_force_outcomes
    from reference_sight import sight_chances

    sc = tiny_random_scenario()
    models = ["goal_seeker"]
    trace = play(sc, models, 3, seed, sensor=sensor)
    belief = make_belief("cF", sc, models, sensor=sensor)
    for action, obs, _ in trace:
        belief.update(action, obs)
    chance = sight_chances(sc, sensor)
    tb = sc.tables
    for action in np.flatnonzero(tb.action_mask[belief.drone]):
        outcomes = belief.outcomes(int(action))
        assert sum(p for _, p, _ in outcomes) == pytest.approx(1.0, abs=1e-12)
        got = {(*obs.responders, obs.target): p for obs, p, _ in outcomes}
        expected = brute_force_outcomes(sc, [responders.from_config(m) for m in models],
                                        [o for _, o, _ in trace],
                                        int(tb.step(belief.drone, int(action))), chance=chance)
        assert got == pytest.approx(expected, abs=1e-12)


def play_fleet(scenario, models, n_drones, steps, seed, sensor, share="all"):
    """A fleet's episode, every drone and responder moving at random (the responders by
    their models): drone_0's moves and observations."""
    env = parallel_env(scenario=scenario, n_responders=len(models), sensor=sensor,
                       n_drones=n_drones, share=share, max_cycles=10_000)
    obs, _ = env.reset(seed=seed)
    start = obs[DRONE]["observation"].copy()
    rng = np.random.default_rng(seed)
    policies = [responders.ResponderPolicy(responders.from_config(m), scenario) for m in models]
    for r, policy in enumerate(policies):
        policy.reset(obs[responder_name(r)], rng)
    trace = []
    for _ in range(steps):
        actions = {f"drone_{k}": int(rng.choice(np.flatnonzero(obs[f"drone_{k}"]["action_mask"])))
                   for k in range(n_drones)}
        for r, policy in enumerate(policies):
            actions[responder_name(r)] = policy.act(obs[responder_name(r)], rng)
        obs, _, term, _, _ = env.step(actions)
        trace.append((actions[DRONE], obs[DRONE]["observation"].copy()))
        if term[DRONE]:
            break
    return start, trace


@pytest.mark.parametrize("sensor", [Sensor(range=1, detection_prob=0.7), CAMERAS[0]],
                         ids=["hops", "camera"])
@pytest.mark.parametrize(("name", "models", "n_drones"), [("cF", ["goal_seeker"], 2),
                                                          ("cF", ["noisy_rational"], 3),
                                                          ("aF", ["goal_seeker"], 2)])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_fleet_s_team_belief_is_enumeration_with_every_drone_s_sightings(
        sensor, name, models, n_drones, seed):
    """Sightings shared: one belief, updated with every drone's at once, is the posterior of
    enumerating every history under the pooled reading (seen when any drone sees, the
    survivor found when any drone stands on it)."""
    from reference_sight import sight_chances

    sc = tiny_random_scenario()
    start, trace = play_fleet(sc, models, n_drones, 5, seed, sensor)
    params = {"n_states": 100_000} if name == "aF" else {}
    belief = make_belief(name, sc, models, sensor=sensor, n_drones=n_drones, share="all",
                         **params).observe_start(start)
    for action, obs in trace:
        belief.update(action, obs)
    reference = brute_force_posterior(sc, [responders.from_config(m) for m in models],
                                      [o for _, o in trace], start=start,
                                      chance=sight_chances(sc, sensor), n_drones=n_drones)
    assert belief.rebuilds == 0
    assert_joint_equal(belief, reference)
    assert any((o[1:n_drones] != o[0]).any() for _, o in trace)  # the drones parted


def test_without_sharing_each_drone_s_belief_reads_its_own_sightings():
    """Under ``none`` a drone's belief leaves the other drones' slots aside: it equals the
    one-drone filter fed the same sightings."""
    sc = tiny_random_scenario()
    sensor = Sensor(range=1, detection_prob=0.8)
    start, trace = play_fleet(sc, ["goal_seeker"], 2, 6, 3, sensor, share="none")
    mine = make_belief("cF", sc, ["goal_seeker"], sensor=sensor, n_drones=2, share="none")
    alone = make_belief("cF", sc, ["goal_seeker"], sensor=sensor)
    mine.observe_start(start)
    alone.observe_start(np.delete(start, 1))
    for action, obs in trace:
        mine.update(action, obs)
        alone.update(action, np.delete(obs, 1))
    np.testing.assert_allclose(mine.target_weights(), alone.target_weights(), atol=1e-15)
    with pytest.raises(ValueError, match="share='some'"):
        make_belief("cF", sc, ["goal_seeker"], n_drones=2, share="some")
