"""The safety planners' ingredients: where the responders are heading (against the chain's own
distribution), the harm a drone path leaves (by hand), and the scout and escort on a corridor
with one hazard on the responder's only short way."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

import responders
from airsar_marl import DRONE, Sensor
from airsar_marl.hazards import Hazards
from airsar_marl.presets import scenario_from_graph
from evaluation.running.episode import Episode
from planners import make_belief, make_policy
from planners.beliefs.hazard_map import HazardMap
from planners.drone_policy import EpisodeSetup
from planners.policies.route_risk import entries_ahead, path_harm, threatened_harm
from responders.team_episode import TeamEpisode


def detour():
    graph = nx.Graph([("S", "a"), ("a", "H"), ("H", "b"), ("b", "T"),
                      ("S", "c"), ("c", "d"), ("d", "e"), ("e", "f"), ("f", "T"), ("D", "S"),
                      ("D", "x"), ("x", "y"), ("y", "U")])
    return scenario_from_graph(graph, drone_start="D", responder_starts=["S"],
                               targets=["T", "U"], max_steps=40, name="detour")


@pytest.mark.parametrize("marked", [(), ("H",)])
@pytest.mark.parametrize("intention", ["belief", "uniform"])
def test_the_entries_ahead_are_the_chain_s_own(marked, intention):
    sc = detour()
    tb = sc.tables
    model = responders.make("goal_seeker", p_still=0.5)
    belief = make_belief("cF", sc, [model])
    belief.adopt_marks(frozenset(tb.index[n] for n in marked))
    got = entries_ahead(belief, 6, intention)
    compiled = model.compile(sc.avoiding(marked))
    weights = belief.w if intention == "belief" else (belief.w > 0) / (belief.w > 0).sum()
    want = np.zeros_like(got)
    for k in range(len(sc.targets)):
        dist = np.zeros(tb.n_nodes)
        dist[tb.index["S"]] = 1.0
        for t in range(6):
            nxt = np.zeros(tb.n_nodes)
            for i in np.flatnonzero(dist):
                for (j, _), p in compiled.successors(k, 0, i).items():
                    nxt[j] += dist[i] * p
                    if j != i:
                        want[k, t, j] += weights[k] * dist[i] * p
            dist = nxt
    np.testing.assert_allclose(got, want, atol=1e-12)
    if marked:
        assert got[:, :, tb.index["H"]].sum() == 0.0


def _views(cells_per_step, chance):
    """Each step's sensed cells, each seen with the same ``chance``."""
    return [(cells, [chance] * len(cells)) for cells in cells_per_step]


def test_the_harm_a_path_leaves():
    threat = np.zeros((1, 4, 3))
    threat[0, 2, 1] = 0.5  # an entry into node 1 at step 3 threatens 0.5
    threat[0, 0, 2] = 0.2  # into node 2 at step 1: too soon for any path
    assert path_harm(threat, _views([[0], [0], [0]], 1.0)) == pytest.approx(0.7)
    assert path_harm(threat, _views([[0], [1], [0]], 1.0)) == pytest.approx(0.2)  # sensed at step 2
    assert path_harm(threat, _views([[0], [0], [1]], 1.0)) == pytest.approx(0.7)  # at step 3: late
    assert path_harm(threat, _views([[1], [1]], 0.5)) == pytest.approx(0.2 + 0.5 * 0.25)


def test_no_harm_comes_after_the_path_finds_the_survivor():
    threat = np.zeros((2, 4, 3))
    threat[:, 2, 1] = 0.25  # under either candidate, an entry into node 1 at step 3
    threat[:, 1, 2] = 0.1  # and into node 2 at step 2
    never = 4
    assert path_harm(threat, _views([[0]] * 3, 1.0), [never, never]) == pytest.approx(0.7)
    # the path reaches candidate 0 on its step 2: the episode ends there under candidate 0
    assert path_harm(threat, _views([[0]] * 3, 1.0), [1, never]) == pytest.approx(0.1 + 0.35)
    # on its step 3: the entry at step 3 still harms (harm comes before the find)
    assert path_harm(threat, _views([[0]] * 3, 1.0), [2, never]) == pytest.approx(0.7)
    assert path_harm(threat, _views([[0]] * 3, 1.0), [0, 0]) == 0.0


def scouting_episode(policy_name, seed, **params):
    sc = detour()
    episode = Episode(sc, make_policy(policy_name, **params),
                      [responders.make("goal_seeker", p_still=0.5, p_direct=1.0)], seed=seed,
                      hazards=Hazards(prior_map=(("H", 0.8), ("b", 0.1))))
    while not episode.done:
        episode.step()
    return episode


def test_the_scout_checks_the_responder_s_route_before_it_gets_there():
    """The survivor is at T or U; the responder heads for it on the short way through H
    (P 0.8 of a hazard). The survivor-only drone never passes H; the scout goes to check
    it first, and the responder is harmed far less often."""
    harm = {name: 0 for name in ("watch", "scout", "escort")}
    for seed in range(40):
        for name in harm:
            harm[name] += scouting_episode(name, seed).env.harm_counts[0]
    assert harm["scout"] <= 0.5 * harm["watch"], harm
    assert harm["escort"] < harm["watch"], harm  # the escort checks too, but less well


def test_the_threat_counts_only_unmarked_hazard_probability():
    sc = detour()
    tb = sc.tables
    belief = make_belief("cF", sc, ["goal_seeker"])
    layer = Hazards(prior_map=(("H", 0.8), ("a", 0.5)))
    hazard_map = HazardMap(layer, sc, Sensor())
    threat = threatened_harm(belief, hazard_map, 8)
    assert threat[..., tb.index["H"]].sum() > 0 and threat[..., tb.index["c"]].sum() == 0
    hazard_map.observe([tb.index["D"]], {tb.index["H"]})
    belief.adopt_marks(frozenset({tb.index["H"]}))
    after = threatened_harm(belief, hazard_map, 8)
    assert after[..., tb.index["H"]].sum() == 0.0


def test_without_hazards_the_scout_is_the_watch_planner():
    sc = detour()
    moves = []
    for name in ("scout", "watch"):
        episode = Episode(sc, make_policy(name), ["goal_seeker"], seed=5)
        path = []
        while not episode.done:
            episode.step()
            path.append(int(episode.env.state()[0]))
        moves.append(path)
    assert moves[0] == moves[1]


def test_pomcp_planning_with_the_harm_cost_keeps_the_responder_out_of_the_hazard():
    """POMCP for the deadline with belief-valued leaves, with and without the harm cost on
    the same 40 episodes: its simulations charge a simulated responder's step into a cell the
    simulated drone has not sensed, so it goes to check H first."""
    deadline = {"simulations": 300, "objective": "deadline", "ucb_c": 0.1, "leaf": "tour",
                "max_depth": None}
    harm = {}
    for cost in (0.0, 50.0):
        harm[cost] = sum(scouting_episode("pomcp", seed, harm_cost=cost, **deadline)
                         .env.harm_counts[0] for seed in range(40))
    assert harm[50.0] <= 0.6 * harm[0.0], harm


def test_without_hazards_the_harm_cost_changes_nothing():
    sc = detour()
    paths = []
    for cost in (0.0, 50.0):
        episode = Episode(sc, make_policy("pomcp", simulations=200, harm_cost=cost),
                          ["goal_seeker"], seed=2)
        while not episode.done:
            episode.step()
        paths.append(episode.trajectory)
    assert paths[0] == paths[1]


def test_a_harm_report_tells_the_drone_where_the_responder_is():
    """The responder walks S, a, H and is harmed at H on step 2, where the drone cannot be
    (3 moves away). The drone's model lets the responder stand still half the time, so only
    the report tells it where the responder is: from then on its belief has it at H, heading
    for T."""
    sc = detour()
    tb = sc.tables
    team = TeamEpisode(sc, [responders.make("goal_seeker", p_still=0.0, p_direct=1.0)],
                       hazards=Hazards(density=0.0))
    team.reset(3, options={"hazards": ["H"], "target": "T"})
    policy = make_policy("watch")
    assumed = responders.make("goal_seeker", p_still=0.5, p_direct=1.0)
    policy.reset(EpisodeSetup(sc, (assumed,), Sensor(), 3, max_steps=sc.max_steps,
                              hazards=team.env.hazards))
    for _ in range(2):
        team.step({DRONE: policy.act(team.obs[DRONE])})
    assert team.env.harms == [(2, 0, tb.index["H"])]
    policy.observe(team.obs[DRONE])
    k = sc.targets.index("T")
    codes, _ = policy.belief.factors[0].segment(k)
    assert set((codes % tb.n_nodes).tolist()) == {tb.index["H"]}
    assert policy.belief.target_weights()[k] == pytest.approx(1.0)


def test_pomcp_searches_afresh_after_a_new_mark():
    """The subtree POMCP keeps from its last search was grown with the responders' old routes:
    after a step that adds a mark it starts a new tree; otherwise it reuses the subtree."""
    deadline = {"simulations": 200, "objective": "deadline", "leaf": "tour",
                "max_depth": None}
    fresh, reused = [], []
    for seed in range(12):
        policy = make_policy("pomcp", harm_cost=50.0, **deadline)
        sc = detour()
        episode = Episode(sc, policy, [responders.make("goal_seeker", p_still=0.5)],
                          seed=seed, hazards=Hazards(prior_map=(("H", 0.8), ("b", 0.5))))
        marks = episode.env.marked
        while not episode.done:
            episode.drone_action()
            (fresh if episode.env.marked != marks else reused).append(
                policy.info["reused_visits"])
            marks = episode.env.marked
            episode.step()
    assert fresh and all(v == 0 for v in fresh)
    assert any(v > 0 for v in reused)
