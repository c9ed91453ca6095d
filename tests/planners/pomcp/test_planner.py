from __future__ import annotations

import itertools

import numpy as np
import pytest

from airsar_marl import Scenario, Sensor, make_scenario, square_grid
from evaluation.running.episode import run_episode
from evaluation.specification.seeds import episode_seed
from planners.drone_policy import EpisodeSetup
from planners.model.tables import compile_world
from planners.policies.registry import make_policy
from planners.pomcp import POMCPConfig, POMCPPlanner
from planners.pomcp import search_kernel as sk
from planners.pomcp.tree_arrays import SearchSettings

GAMMA = 0.95


def path_scenario(length=5, drone=1, responder=2):
    """A corridor: targets at both ends, the drone and a responder inside."""
    return Scenario(square_grid(1, length), (0, drone), ((0, responder),),
                    ((0, 0), (0, length - 1)), 40, name=f"path{length}")


def decide(scenario, models, observation, **config):
    planner = POMCPPlanner(**config)
    planner.reset(EpisodeSetup(scenario, tuple(models), seed=0))
    action = planner.act(np.array(observation))
    return planner, action


def test_root_value_of_the_best_action_converges_to_the_exact_optimum():
    sc = path_scenario()
    tb = sc.tables
    # W finds the target at once half the time, else walks 4 steps to the other end: 1 or g^4
    exact_west = 0.5 + 0.5 * GAMMA**4
    exact_east = 0.5 * GAMMA**2 + 0.5 * GAMMA**6
    planner, action = decide(sc, ["random_walk"], [tb.index[(0, 1)], -1, -1],
                             simulations=100_000, max_depth=8, discount=GAMMA, ucb_c=1.0)
    assert tb.action_names[action] == "W"
    values = planner.info["root_values"]
    assert values[4] == pytest.approx(exact_west, abs=0.02)
    # the others are averages of an exploring policy: below their optimum, never above
    assert values[2] <= exact_east + 1e-9 and values[0] <= GAMMA * exact_west + 1e-9


def test_rr_es_adds_the_responder_bonus_exactly():
    # a still responder next to the drone, targets out of reach of a one-step search
    sc = path_scenario(length=7, drone=3, responder=4)
    still = {"model": "goal_seeker", "p_still": 1.0}
    obs = [sc.tables.index[(0, 3)], -1, -1]
    rr, _ = decide(sc, [still], obs, simulations=300, max_depth=1, exploration="rrES")
    df, _ = decide(sc, [still], obs, simulations=300, max_depth=1, exploration="dfES")
    assert rr.info["root_values"][2] == pytest.approx(0.1)   # E: onto the responder
    assert rr.info["root_values"][4] == 0.0 and rr.info["root_values"][0] == 0.0
    assert df.info["root_values"] == [0.0] * 5
    deeper, _ = decide(sc, [still], obs, simulations=3000, max_depth=2, exploration="rrES",
                       responder_reward=0.5)
    # E, then the best second step stays on the responder: 0.5 + g * 0.5 at most
    assert deeper.info["root_values"][2] <= 0.5 + GAMMA * 0.5 + 1e-9
    assert deeper.info["root_values"][2] > 0.5


def _picks(policy, here, k, visited, world, leaf, n=1):
    """``n`` successive rollout-target choices, the generator's state carried along."""
    rng, out = np.uint64(12345), []
    weights = np.asarray(leaf, dtype=float)[None, :]
    for _ in range(n):
        goal, rng = sk.pick_rollout_target(policy, here, k, np.uint64(visited), world, rng,
                                           weights, 0)
        out.append(goal)
    return out


def test_rollout_target_choice():
    sc = make_scenario("small")
    tb = sc.tables
    dist = tb.target_dist
    world = compile_world(tb)
    here = tb.index[(1, 1)]
    flat = np.full(4, 0.25)
    # stRS: the sampled state's own target
    assert _picks(sk.R_SAMPLED, here, 3, 0, world, flat) == [3]
    # dnRS: the nearest unvisited candidate; (0, 0) is nearest, then skip it when visited
    k00 = sc.targets.index((0, 0))
    assert _picks(sk.R_NEAREST, here, 0, 0, world, flat) == [k00]
    (nxt,) = _picks(sk.R_NEAREST, here, 0, 1 << k00, world, flat)
    assert nxt != k00 and dist[nxt, here] == min(dist[g, here] for g in range(4) if g != k00)
    # snRS: unvisited candidates with P proportional to 1 / distance
    n = 20000
    counts = np.bincount(_picks(sk.R_STOCH_NEAREST, here, 0, 0, world, flat, n), minlength=4)
    p = 1 / dist[:, here]
    p /= p.sum()
    assert np.all(np.abs(counts - n * p) <= 5 * np.sqrt(n * p * (1 - p)))
    # dpRS: the most probable unvisited candidate under the leaf's belief
    leaf = np.array([0.1, 0.5, 0.3, 0.1])
    assert _picks(sk.R_PROBABLE, here, 0, 0, world, leaf) == [1]
    assert _picks(sk.R_PROBABLE, here, 0, 0b10, world, leaf) == [2]
    # spRS: one drawn with its probability, among the unvisited
    counts = np.bincount(_picks(sk.R_SAMPLE_PROBABLE, here, 0, 0b100, world, leaf, n),
                         minlength=4)
    p = np.array([0.1, 0.5, 0.0, 0.1]) / 0.7
    assert counts[2] == 0
    assert np.all(np.abs(counts - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1)


def test_rollout_actions():
    sc = make_scenario("small")
    tb = sc.tables
    world = compile_world(tb)
    corner = tb.index[(0, 0)]
    # rRS draws uniformly from each node's legal actions, packed first
    assert sorted(world.legal_actions[corner, :world.n_legal[corner]]) == [0, 2, 3]
    assert all(world.n_legal[i] == tb.action_mask[i].sum() for i in range(tb.n_nodes))
    # bRA takes the precomputed best move toward the goal
    here, goal = tb.index[(2, 2)], sc.targets.index((0, 0))
    assert tb.target_dist[goal, tb.step(here, int(tb.next_hop[goal, here]))] == 3
    # sRA: moves weighted by 1 / distance after the move: N, W -> 3; E, S -> 5
    rng, counts, n = np.uint64(99), np.zeros(tb.n_actions), 20000
    for _ in range(n):
        action, rng = sk.stochastic_move(here, goal, world, rng)
        counts[action] += 1
    p = np.array([0, 1 / 3, 1 / 5, 1 / 5, 1 / 3])
    p /= p.sum()
    assert np.all(np.abs(counts - n * p) <= 5 * np.sqrt(n * p * (1 - p)) + 1)
    beside = tb.index[(0, 1)]  # a move that reaches the goal is taken
    assert sk.stochastic_move(beside, goal, world, rng)[0] == 4


def test_subtree_reuse_keeps_the_right_child():
    sc = make_scenario("small")
    tb = sc.tables
    planner = POMCPPlanner(simulations=2000)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=1))
    action = planner.act(np.array([tb.index[(2, 2)], -1, -1]))
    here = tb.step(tb.index[(2, 2)], action)
    code = int(sk.observation_code(np.array([-1]), -1))
    child = planner.tree.child(action, code)
    assert child > 0
    expected = int(planner.tree.h_visits[child])
    planner.act(np.array([here, -1, -1]))
    assert planner.info["reused_visits"] == expected > 0
    assert planner.info["simulations"] == 2000


def test_same_seed_same_decisions():
    sc = make_scenario("building")
    runs = [run_episode(sc, make_policy("pomcp", simulations=200, max_depth=30,
                                        rollout="dnRS"), ["goal_seeker"], seed=4)
            for _ in range(2)]
    assert runs[0].trajectory == runs[1].trajectory


@pytest.mark.parametrize("rollout", ["rRS", "stRS", "dnRS", "snRS"])
@pytest.mark.parametrize("belief", ["cF", "aF", "particles"])
def test_no_crash_when_the_responder_is_not_as_assumed(rollout, belief):
    sc = make_scenario("building")
    run = run_episode(sc, make_policy("pomcp", simulations=100, max_depth=30, rollout=rollout,
                                      rollout_action="sRA", belief=belief,
                                      exploration="rrES"),
                      ["random_walk", "sweeper"], seed=episode_seed(2, 0),
                      assumed_models=["goal_seeker", "goal_seeker"], sensor=Sensor(range=1))
    tb = sc.tables
    drone = [state[0] for state in run.trajectory]
    assert len(drone) == run.steps + 1 and drone[0] == tb.index[sc.drone_start]
    assert all(b == a or sc.graph.has_edge(tb.nodes[a], tb.nodes[b])  # moves along edges
               for a, b in itertools.pairwise(drone))
    target = run.trajectory[0][3]
    assert run.success == (drone[-1] == target) and (target in drone) == run.success
    assert len(set(drone)) > 1  # it flies


def test_time_budget_mode():
    """Simulations run in batches of 32 until the budget has passed. The first decision of a
    process may compile the kernels, so it is made on a count first; a loaded machine slows
    a batch, but one batch of ``small`` taking 200 ms would be a thousand times its cost."""
    sc = make_scenario("small")
    start = np.array([sc.tables.index[(2, 2)], -1, -1])
    warm = POMCPPlanner(simulations=32)
    warm.reset(EpisodeSetup(sc, ("goal_seeker",), seed=0))
    warm.act(start)
    planner = POMCPPlanner(time_budget_ms=200.0)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=0))
    planner.act(start)
    done = planner.info["simulations"]
    assert planner.info["ms"] >= 200.0 and done % 32 == 0 and done > 32


def _paired_steps(sc, planner, n: int, master: int) -> np.ndarray:
    """``planner``'s steps minus the sweep's on the same ``n`` episodes."""
    steps = [[run_episode(sc, policy, ["goal_seeker"], seed=episode_seed(master, i)).steps
              for i in range(n)] for policy in (planner, make_policy("sweep"))]
    return np.subtract(*steps).astype(float)


def _not_worse_beyond_noise(diff: np.ndarray) -> bool:
    """The mean paired difference is under 3 of its standard errors: a planner no worse than
    the sweep passes with probability above 0.99; one that hovers (every episode at the step
    limit, 6 steps behind on small) fails."""
    return diff.mean() <= 3 * diff.std(ddof=1) / np.sqrt(len(diff)) + 1e-9


def test_pomcp_plays_small_no_worse_than_the_sweep():
    diff = _paired_steps(make_scenario("small"), make_policy(
        "pomcp", simulations=300, rollout="snRS", rollout_action="sRA"), 40, 5)
    assert _not_worse_beyond_noise(diff), diff.mean()


def test_a_search_that_finds_no_target_moves_along_the_belief_s_tour_and_says_so_once():
    """The paper's Table 1 configuration on building: 14 steps deep with random rollouts,
    no simulation reaches a candidate from the entrance, every root value is 0, and the
    drone used to hover there all episode. It now follows its belief's candidate tour where
    the values tie, warns once, and plays no worse than the sweep."""
    from planners.exact.values.tour_value import tour_value
    from planners.pomcp import BlindSearchWarning

    sc = make_scenario("building")
    planner = POMCPPlanner(simulations=100)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=0))
    start = np.array([sc.tables.index[sc.drone_start], -1, -1])
    with pytest.warns(BlindSearchWarning, match="none of the 100 simulations of step 1"):
        action = planner.act(start)
    assert planner.info["found_target"] == 0 and planner.info["tied"]
    tour = tour_value(sc.tables, int(start[0]), planner.belief.target_weights(), 0,
                      sc.max_steps, 0.0).tour
    assert action == planner.step_toward(int(start[0]), int(sc.tables.target_index[tour[0]]))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", BlindSearchWarning)  # said once: not again
        diff = _paired_steps(sc, planner, 30, 7)
    assert _not_worse_beyond_noise(diff), diff.mean()


@pytest.mark.parametrize(("params", "fragment"), [
    ({"simulations": 0}, "simulations=0"),
    ({"exploration": "xxES"}, "must be one of dfES"),
    ({"exploration": "chES", "belief": "particles"}, "needs a filter"),
    ({"rollout": "dpRS", "belief": "particles"}, "needs a filter"),
    ({"rollout": "zzRS"}, "must be one of rRS"),
    ({"rollout_action": "xRA"}, "one of bRA, sRA"),
    ({"belief": "xF"}, "must be one of cF"),
    ({"discount": 1.5}, "discount"),
    ({"sims": 10}, "has no parameter 'sims'"),
])
def test_bad_configs(params, fragment):
    with pytest.raises(ValueError, match=fragment):
        POMCPPlanner(**params)


def test_config_defaults_are_the_papers():
    cfg = POMCPConfig()
    assert (cfg.simulations, cfg.max_depth, cfg.responder_reward, cfg.entropy_weight) == \
        (1000, 14, 0.1, 0.2)


LN2 = float(np.log(2))
STILL = {"model": "goal_seeker", "p_still": 1.0}


def _east_value(exploration, simulations):
    sc = path_scenario(length=5, drone=1, responder=2)
    planner, _ = decide(sc, [STILL], [sc.tables.index[(0, 1)], -1, -1],
                        simulations=simulations, max_depth=2, exploration=exploration,
                        discount=GAMMA, rollout="rRS")
    return planner.info["root_values"][2]


@pytest.mark.parametrize(("exploration", "expected"), [
    ("dfES", 0.0),
    ("thES", -0.2 * LN2),                # tree steps only: the rollout step adds nothing
    ("chES", -0.2 * LN2 * (1 + GAMMA)),  # the rollout step too
    ("ehES", -0.2 * LN2),                # the last tree step (into the new leaf)
    ("fhES", -0.2 * LN2),                # the first tree step
])
def test_entropy_bonus_on_a_first_visit(exploration, expected):
    """After one visit of each root action (E moves to (0, 2): the target stays unknown, gH =
    ln 2, whatever comes next), E's value is the bonus of the steps the strategy rewards."""
    assert _east_value(exploration, 4) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("exploration", "per_visit", "first_visit"), [
    ("dfES", 0.0, 0.0),
    ("thES", 1 + GAMMA, 1.0),     # both tree steps; the first visit's rollout step: none
    ("chES", 1 + GAMMA, 1 + GAMMA),  # no rollout step is left below depth 2, but the first
    ("ehES", GAMMA, 1.0),         # only the last tree step: the second, the first at first
    ("fhES", 1.0, 1.0),           # only the first
])
def test_entropy_bonus_once_the_tree_is_grown(exploration, per_visit, first_visit):
    """E's visits after the first reach depth 2 in the tree; the first one ended in a rollout
    from depth 1. Its value is the visit-weighted mean of the two, in units of -0.2 ln 2."""
    sc = path_scenario(length=5, drone=1, responder=2)
    planner, _ = decide(sc, [STILL], [sc.tables.index[(0, 1)], -1, -1], simulations=6000,
                        max_depth=2, exploration=exploration, discount=GAMMA)
    n = planner.info["root_visits"][2]
    expected = -0.2 * LN2 * ((n - 1) * per_visit + first_visit) / n
    assert n > 1
    assert planner.info["root_values"][2] == pytest.approx(expected, abs=1e-12)


def _root_children(planner, tb, root):
    """Each child of the tree's root: the move, where it takes the drone, what was seen of
    the one responder there (-1: nothing) and of the target, and the child's node."""
    sensor = planner.setup.sensor
    for action in range(tb.n_actions):
        drone = tb.step(root, action)
        view = sorted(sensor.reach(tb, drone))
        for seen in (-1, *view):
            for target in (-1, *(int(t) for t in tb.target_index if t in view)):
                child = planner.tree.child(
                    action, int(sk.observation_code(np.array([seen]), target)))
                if child >= 0:
                    yield action, drone, seen, target, child


def _check_children(planner, tb, root):
    tree = planner.tree
    checked = 0
    for action, drone, seen, target, child in _root_children(planner, tb, root):
        reference = planner.belief.copy().update(action, np.array([drone, seen, target]))
        if reference.rebuilds > planner.belief.rebuilds:
            continue  # the real filter rebuilt (aF); the tree falls back to prediction
        assert np.allclose(tree.node_w[child], reference.target_weights())
        assert tree.node_h[child, 1] == pytest.approx(reference.entropy("bH"))
        assert tree.node_h[child, 0] == pytest.approx(reference.entropy("gH"))
        checked += 1
    return checked


@pytest.mark.parametrize("belief", ["cF", "aF"])
def test_tree_node_beliefs_equal_the_filters(belief):
    sc = make_scenario("small")
    tb = sc.tables
    planner = POMCPPlanner(simulations=400, exploration="thES", entropy="bH", belief=belief,
                           belief_params={"n_states": 6} if belief == "aF" else {},
                           node_belief_tolerance=0.0)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=2))
    root = tb.index[(2, 2)]
    action = planner.act(np.array([root, -1, -1]))
    assert _check_children(planner, tb, root) >= 5
    # after the real step, in the reused subtree too
    here = tb.step(root, action)
    planner.act(np.array([here, -1, -1]))
    assert planner.info["reused_visits"] > 0
    assert _check_children(planner, tb, here) >= 3


def test_tree_node_beliefs_equal_the_filters_under_a_camera():
    """Responders seen across a room with a chance that falls with distance, the survivor
    confirmed nearer: every child the search grew holds the filter's update."""
    sc = make_scenario("building")
    tb = sc.tables
    camera = Sensor(kind="los", range=4, detection_prob=0.8, falloff="exponential",
                    falloff_scale=6.0, confirm_range=2, confirm_prob=0.9)
    planner = POMCPPlanner(simulations=1500, exploration="thES", entropy="bH",
                           node_belief_tolerance=0.0)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), sensor=camera, seed=2))
    root = tb.index[sc.drone_start]
    planner.act(np.array([root, -1, -1]))
    assert _check_children(planner, tb, root) >= 10


@pytest.mark.parametrize("scenario", ["small", "large"])
def test_node_beliefs_drop_the_improbable_predicted_states(scenario):
    """With a tolerance, a tree node's belief is its parent's exact prediction without the
    states under the tolerance of their target's mass (renormalised), then weighted by the
    observation: computed here from the filter's own prediction kernel."""
    from planners.beliefs import kernels

    tolerance = 0.02
    sc = make_scenario(scenario)
    tb = sc.tables
    planner = POMCPPlanner(simulations=300, exploration="thES", node_belief_tolerance=tolerance)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=2))
    root = tb.index[sc.drone_start]
    planner.act(np.array([root, -1, -1]))
    belief, tree = planner.belief, planner.tree
    fm, factor = belief.fm, belief.factors[0]
    off, codes, probs, _ = kernels.predict_observe(
        factor.offsets, factor.codes, factor.probs, belief.w > 0, fm.model.steps, 0, -1,
        np.zeros(fm.n_nodes), fm.scratch[0])
    kept = np.zeros(len(codes), dtype=bool)
    for k in range(len(sc.targets)):
        segment = slice(off[k], off[k + 1])
        kept[segment] = probs[segment] >= tolerance
    dropped = 0
    checked = 0
    for _, drone, seen, _, child in _root_children(planner, tb, root):
        weights = np.zeros(len(sc.targets))
        states = []
        for k in range(len(sc.targets)):
            segment = np.arange(off[k], off[k + 1])
            segment = segment[kept[segment]]
            p = probs[segment] / probs[segment].sum() if len(segment) else probs[segment]
            at = codes[segment] % fm.n_nodes == drone
            like = np.where(at, 1.0, 0.0) if seen >= 0 else np.where(at, 0.0, 1.0)
            mass = p * like
            target_here = tb.target_index[k] == drone
            weights[k] = belief.w[k] * mass.sum() * (0.0 if target_here else 1.0)
            if mass.sum() > 0:
                states.append((codes[segment][mass > 0], mass[mass > 0] / mass.sum()))
            dropped += int(np.count_nonzero(~kept[off[k]:off[k + 1]]))
        np.testing.assert_allclose(tree.node_w[child], weights / weights.sum(), atol=1e-12)
        start, koff = int(tree.node_start[child, 0]), tree.node_koff[child, 0]
        got = [(tree.pool_codes[start + koff[k]:start + koff[k + 1]],
                tree.pool_probs[start + koff[k]:start + koff[k + 1]])
               for k in range(len(sc.targets)) if koff[k + 1] > koff[k]]
        assert len(got) == len(states)
        for (got_codes, got_probs), (want_codes, want_probs) in zip(got, states,
                                                                    strict=True):
            assert np.array_equal(got_codes, want_codes)
            np.testing.assert_allclose(got_probs, want_probs, atol=1e-12)
        checked += 1
    assert checked >= 3 and dropped > 0


def test_reset_from_a_scenario_and_planner_assumed_models():
    sc = make_scenario("small")
    planner = POMCPPlanner(simulations=50, assumed_models=("random_walk",))
    planner.reset(sc, seed=3)
    assert planner.setup.assumed_models == ("random_walk",)
    assert planner.belief.fm.models[0].name == "random_walk"
    planner.act(np.array([sc.tables.index[(2, 2)], -1, -1]))
    default = POMCPPlanner(simulations=50)
    default.reset(sc, seed=3, n_responders=2)
    assert [m.name for m in default.belief.fm.models] == ["goal_seeker", "goal_seeker"]
    with pytest.raises(ValueError, match="assumes 1 responder models, the episode has 2"):
        planner.reset(sc, seed=0, n_responders=2)


@pytest.mark.parametrize("scenario", ["small", "large"])
def test_lazy_node_weights_equal_the_full_update(scenario):
    """With cF, a range-0 sensor and a configuration that reads only target weights at new
    nodes (dpRS here), a new node gets its weights alone and its whole belief once it has a
    child: the weights are the full update's up to rounding, and every node with a child has
    its whole belief (exact node beliefs: no state dropped)."""
    from planners.pomcp import tree_beliefs as tbf

    sc = make_scenario(scenario)
    tb = sc.tables
    planner = POMCPPlanner(simulations=300, max_depth=20, rollout="dpRS",
                           node_belief_tolerance=0.0)
    planner.reset(EpisodeSetup(sc, ("goal_seeker",), seed=4))
    here = tb.index[sc.drone_start]
    for _ in range(3):  # grow and reuse the tree a few times
        action = planner.act(np.array([here, -1, -1]))
        here = tb.step(here, action)
    tree, model = planner.tree, planner.belief.fm.model
    n_targets, n_resp = len(sc.targets), 1
    out_w, out_koff = np.zeros(n_targets), np.zeros((n_resp, n_targets + 1), dtype=np.int64)
    out_start, used = np.zeros(n_resp, dtype=np.int64), np.zeros(1, dtype=np.int64)
    out_codes = np.zeros(planner._reserve, dtype=np.int64)
    out_probs = np.zeros(planner._reserve)
    lazy = compared = 0
    for h in range(1, int(tree.counters[0])):
        first = tree.h_first_q[h]
        has_child = first >= 0 and (tree.q_child[first:first + tb.n_actions] >= 0).any()
        assert tree.node_full[h] or not has_child, h
        parent = int(tree.node_step[h, 0])
        if not tree.node_full[parent]:
            continue
        used[0] = 0
        tbf.update_into(tree.node_w[parent], tree.node_koff[parent], tree.node_start[parent],
                        tree.pool_codes, tree.pool_probs, int(tree.node_step[h, 1]),
                        tree.node_step[h, 3:].copy(), int(tree.node_step[h, 2]), model, 0, 0.0,
                        False, type(planner._work)(*(a.copy() for a in planner._work)),
                        out_w, out_koff[0:1], out_start, out_codes, out_probs, used)
        np.testing.assert_allclose(tree.node_w[h], out_w, rtol=1e-12, atol=1e-15)
        if tree.node_full[h]:  # made from its parent's shared prediction: the same states
            start = int(tree.node_start[h, 0])
            n = int(tree.node_koff[h, 0, -1])
            assert np.array_equal(tree.node_koff[h, 0], out_koff[0])
            assert np.array_equal(tree.pool_codes[start:start + n], out_codes[:n])
            np.testing.assert_allclose(tree.pool_probs[start:start + n], out_probs[:n],
                                       rtol=1e-12, atol=1e-15)
        else:
            lazy += 1
            assert tree.node_h[h, 0] == pytest.approx(-np.sum(out_w[out_w > 0] *
                                                              np.log(out_w[out_w > 0])))
        compared += 1
    assert lazy > 50 and compared > 2 * lazy / 3, (lazy, compared)


def test_the_deadline_objective_goes_for_the_candidate_it_can_still_reach():
    """A corridor: the near candidate (2 steps west, P 0.3) and the far one (6 steps east,
    P 0.7); 7 steps allow one of them. Discounted reward heads west (the near one first, the
    far one after the limit still counts); the deadline objective heads east (0.7 success
    instead of 0.3), as does the lookahead. (Its values are scaled by limit plus penalty, 14:
    a spread of 0.15 between the moves, so UCB's constant is 0.1, not the paper's 1.)"""
    sc = Scenario(square_grid(1, 9), (0, 2), ((0, 4),), ((0, 0), (0, 8)), 7,
                  target_prior=(0.3, 0.7), name="deadline")
    tb = sc.tables
    observation = np.array([tb.index[(0, 2)], -1, -1])

    def first_move(**config):
        planner = POMCPPlanner(simulations=20000, **config)
        planner.reset(EpisodeSetup(sc, ("random_walk",), seed=0))
        return tb.action_names[planner.act(observation)], planner

    assert first_move(max_depth=14)[0] == "W"
    for leaf in ("tour", "rollout"):
        move, planner = first_move(objective="deadline", max_depth=None, ucb_c=0.1, leaf=leaf,
                                   rollout="stRS")
        assert move == "E", leaf
    move, planner = first_move(objective="deadline", max_depth=None, ucb_c=0.1, leaf="tour")
    exact_east = -(0.7 * 6 + 0.3 * (7 + 7)) / 14  # found on step 6, or failed: limit + penalty
    assert planner.info["root_values"][2] == pytest.approx(exact_east, abs=0.04)
    lookahead = make_policy("lookahead", depth=2)
    lookahead.reset(EpisodeSetup(sc, ("random_walk",), seed=0))
    assert tb.action_names[lookahead.act(observation)] == "E"
    with pytest.raises(ValueError, match="objective='soon'"):
        POMCPPlanner(objective="soon")
    with pytest.raises(ValueError, match="leaf='oracle'"):
        POMCPPlanner(leaf="oracle")


def test_a_tour_leaf_is_the_return_of_the_most_weight_per_step_tour():
    import itertools

    from planners.exact.values.tour_value import tour_value

    sc = make_scenario("small")
    tb = sc.tables
    drone = tb.index[(2, 1)]
    weights = np.array([0.55, 0.25, 0.15, 0.05])
    node_w = weights[None, :]
    world = compile_world(tb)

    def settings(discount, step_reward, find_reward, fail_reward):
        return SearchSettings(14, discount, 1.0, 0, 0, 0.0, step_reward, find_reward,
                              fail_reward, True, 0, 0, 0.0, 0, 0.0, 0)

    for left, penalty in ((16, 16.0), (9, 5.0), (5, 3.0)):
        got = sk.greedy_tour_return(node_w, 0, drone, np.uint64(0), world, left,
                                    settings(1.0, -1.0, 0.0, -penalty))

        def charged(order, left=left, penalty=penalty):
            arrival, here, cost = 0, drone, 0.0
            for k in order:
                arrival += int(tb.target_dist[k, here])
                here = tb.target_index[k]
                cost += weights[k] * (arrival if arrival <= left else left + penalty)
            return cost

        greedy, here, rest = [], drone, set(range(4))
        while rest:  # the most weight per step of travel first
            k = max(rest, key=lambda g: weights[g] / max(tb.target_dist[g, here], 1))
            greedy.append(k)
            rest.remove(k)
            here = tb.target_index[k]
        assert got == pytest.approx(-charged(greedy))
        best = min(charged(order) for order in itertools.permutations(range(4)))
        assert -got >= best - 1e-9  # never better than the best tour
        assert tour_value(tb, drone, weights, 0, left, penalty).expected_cost >= best - 1e-9
    # a discounted objective: each candidate's share earns discount ** (arrival - 1)
    value = sk.greedy_tour_return(node_w, 0, drone, np.uint64(0b1110), world, 14,
                                  settings(0.95, 0.0, 1.0, 0.0))
    assert value == pytest.approx(0.95 ** (tb.target_dist[0, drone] - 1))
