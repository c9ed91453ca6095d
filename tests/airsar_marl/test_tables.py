from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from airsar_marl import GraphTables, make_scenario, random_rooms_grid, square_grid
from airsar_marl.graphs import GRID_MOVES


@pytest.mark.parametrize("name", ["small", "cross", "building", "random64"])
def test_target_distances_equal_networkx(name):
    sc = make_scenario(name)
    tb = sc.tables
    for k, target in enumerate(sc.targets):
        exact = nx.single_source_shortest_path_length(sc.graph, target)
        assert all(tb.target_dist[k, tb.index[n]] == d for n, d in exact.items())


@pytest.mark.parametrize("connectivity", [4, 8])
def test_grid_actions_follow_the_compass(connectivity):
    sc = make_scenario("cross", connectivity=connectivity)
    tb = sc.tables
    assert tb.n_actions == 1 + connectivity
    assert tb.action_names[:5] == ("stay", "N", "E", "S", "W")
    for i, (r, c) in enumerate(tb.nodes):
        assert tb.step(i, 0) == i
        for a, (dr, dc) in enumerate(GRID_MOVES[:connectivity], start=1):
            dest = (r + dr, c + dc)
            if sc.graph.has_edge((r, c), dest):
                assert tb.nodes[tb.step(i, a)] == dest and tb.action_mask[i, a] == 1
            else:  # a wall (or a cut corner) is a stay
                assert tb.step(i, a) == i and tb.action_mask[i, a] == 0


def test_slot_actions_on_a_general_graph():
    g = nx.Graph([("a", "b"), ("a", "c"), ("c", "d")])
    tb = GraphTables(g)
    assert tb.n_actions == 3  # stay + max degree 2
    a, b, c = tb.index["a"], tb.index["b"], tb.index["c"]
    assert tb.step(a, 1) == b and tb.step(a, 2) == c
    assert tb.step(b, 1) == a and tb.step(b, 2) == b and tb.action_mask[b, 2] == 0


def test_next_hop_is_a_shortest_path_step():
    sc = make_scenario("random64", seed=2)
    tb = sc.tables
    for k in range(len(sc.targets)):
        d = tb.target_dist[k]
        moved = tb.action_next[np.arange(tb.n_nodes), tb.next_hop[k]]
        at_target = d == 0
        assert np.all(d[moved][~at_target] == d[~at_target] - 1)
        assert np.all(tb.next_hop[k][at_target] == 0)


def test_cost_on_demand_matches_networkx():
    g = random_rooms_grid(40, 40, 4, seed=1, room_size=(4, 8))
    tb = GraphTables(g)
    rng = np.random.default_rng(0)
    nodes = list(g.nodes)
    for _ in range(30):
        u, v = (nodes[int(i)] for i in rng.integers(len(nodes), size=2))
        assert tb.cost(u, v) == nx.shortest_path_length(g, u, v)


def test_ball_and_within():
    tb = GraphTables(square_grid(7))
    centre = tb.index[(3, 3)]
    ball = {tb.nodes[i] for i in tb.ball(centre, 2)}
    assert ball == {(r, c) for r in range(7) for c in range(7) if abs(r - 3) + abs(c - 3) <= 2}
    assert tb.within(centre, centre, 0) and not tb.within(centre, tb.index[(3, 4)], 0)
    assert tb.within(centre, tb.index[(3, 5)], 2) and not tb.within(centre, tb.index[(3, 6)], 2)


def test_tables_are_read_only_and_shared():
    sc = make_scenario("small")
    assert sc.tables is sc.tables
    with pytest.raises(ValueError):
        sc.tables.target_dist[0, 0] = 5


def test_large_map_tables_are_o_targets_times_nodes(maps_dir):
    sc = make_scenario(maps_dir / "den" / "den520d.map", targets=12, seed=0)
    tb = sc.tables
    assert tb.n_nodes == 28178
    assert tb.target_dist.shape == (12, tb.n_nodes)
    assert tb.nbytes() < 64 * 2**20  # all-pairs would need 28178**2 * 4 bytes = 3 GiB


@pytest.mark.parametrize("name", ["small", "building"])
def test_candidate_of_names_each_candidate_and_nothing_else(name):
    tb = make_scenario(name).tables
    for i in range(tb.n_nodes):
        where = [k for k, t in enumerate(tb.target_index) if t == i]
        assert tb.candidate_of(i) == (where[0] if where else -1)


@pytest.mark.parametrize("name", ["small", "building"])
def test_first_step_is_the_first_action_that_gets_closer(name):
    sc = make_scenario(name)
    tb = sc.tables
    goals = [int(tb.target_index[0]), tb.index[sc.drone_start], tb.n_nodes // 2]
    for goal in goals:  # a candidate (tabled next hops) and two other nodes (BFS)
        dist = nx.single_source_shortest_path_length(sc.graph, tb.nodes[goal])
        for here in range(tb.n_nodes):
            a = tb.first_step(here, goal)
            d = dist[tb.nodes[here]]
            closer = [b for b in range(1, tb.n_actions) if tb.action_mask[here, b]
                      and dist[tb.nodes[tb.action_next[here, b]]] == d - 1]
            assert a == (closer[0] if d > 0 else 0)
