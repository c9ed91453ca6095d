from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from airsar_marl import (
    building_grid,
    cross_grid,
    expand_edge_lengths,
    prepare_graph,
    random_rooms_grid,
    square_grid,
)


def test_square_grid_4_and_8_connected():
    g4 = square_grid(5)
    assert g4.number_of_nodes() == 25
    assert g4.number_of_edges() == 2 * 5 * 4
    assert {frozenset(e) for e in g4.edges} == \
        {frozenset(e) for e in nx.grid_2d_graph(5, 5).edges}
    g8 = square_grid(5, connectivity=8)
    assert g8.number_of_edges() == 2 * 5 * 4 + 2 * 4 * 4
    assert g8.has_edge((0, 0), (1, 1)) and g8.has_edge((0, 1), (1, 0))
    assert all(g4.nodes[n]["pos"] == n for n in g4)
    assert g4.graph["kind"] == "grid" and g4.graph["shape"] == (5, 5)
    assert square_grid(3, 7).graph["shape"] == (3, 7)


def test_grid_rejects_bad_arguments():
    with pytest.raises(ValueError, match="connectivity must be 4 or 8"):
        square_grid(5, connectivity=6)
    with pytest.raises(ValueError, match="rows must be a positive integer"):
        square_grid(0)


def test_eight_connected_grid_does_not_cut_corners():
    from airsar_marl import grid_from_mask
    mask = np.array([[1, 0], [1, 1]], dtype=bool)
    g = grid_from_mask(mask, 8)
    assert not g.has_edge((0, 0), (1, 1))  # (0, 1) is a wall
    mask = np.ones((2, 2), dtype=bool)
    assert grid_from_mask(mask, 8).has_edge((0, 1), (1, 0))


def test_cross_grid_is_two_centred_bands():
    g = cross_grid(11, 5)
    assert g.number_of_nodes() == 11 * 11 - 4 * 3 * 3
    for r in range(11):
        for c in range(11):
            assert ((r, c) in g) == (3 <= r <= 7 or 3 <= c <= 7)


def test_building_grid_rooms_doors_corridor():
    g = building_grid()
    rooms = nx.get_node_attributes(g, "room")
    assert {rooms[n] for n in g} == {"NW", "NE", "SW", "SE", "corridor", "door"}
    assert sorted(n for n in g if rooms[n] == "door") == [(5, 3), (5, 11), (9, 3), (9, 11)]
    assert nx.is_connected(g)
    # each room touches the rest of the building through its door only
    for room in ("NW", "NE", "SW", "SE"):
        cells = {n for n in g if rooms[n] == room}
        boundary = {m for n in cells for m in g[n] if m not in cells}
        assert len(boundary) == 1 and rooms[boundary.pop()] == "door"


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_random_rooms_grid_is_connected_seeded_and_labelled(seed):
    g = random_rooms_grid(64, 64, 6, seed=seed)
    assert nx.is_connected(g)
    rooms = {r for _, r in g.nodes(data="room")}
    assert rooms == {f"room_{i}" for i in range(6)} | {"corridor"}
    again = random_rooms_grid(64, 64, 6, seed=seed)
    assert list(again.nodes) == list(g.nodes) and set(again.edges) == set(g.edges)


def test_random_rooms_any_size_and_count():
    g = random_rooms_grid(30, 50, 3, seed=3, room_size=(3, 6))
    assert g.graph["shape"] == (30, 50) and nx.is_connected(g)
    with pytest.raises(ValueError, match="could not place 40 non-touching rooms"):
        random_rooms_grid(20, 20, 40, seed=0)


def test_expand_edge_lengths_makes_unit_chains_with_rooms():
    topo = nx.Graph()
    topo.add_node("hall", room="hall")
    topo.add_node("lab", room="lab")
    topo.add_node("store", room="store")
    topo.add_edge("hall", "lab", length=4)
    topo.add_edge("lab", "store", length=1)
    g = expand_edge_lengths(topo)
    assert nx.shortest_path_length(g, "hall", "lab") == 4
    assert g.number_of_nodes() == 3 + 3
    assert all("room" in g.nodes[n] for n in g)
    chain = nx.shortest_path(g, "hall", "lab")
    assert [g.nodes[n]["room"] for n in chain] == ["hall", "hall", "hall", "lab", "lab"]
    assert prepare_graph(topo).number_of_nodes() == 6


@pytest.mark.parametrize("length", [0, -2, 1.5, "3", True])
def test_expand_edge_lengths_rejects_bad_lengths(length):
    topo = nx.Graph()
    topo.add_edge("a", "b", length=length)
    with pytest.raises(ValueError, match=r"edge \('a', 'b'\) has length"):
        prepare_graph(topo)


def test_prepare_graph_rejects_unusable_graphs():
    with pytest.raises(ValueError, match="undirected"):
        prepare_graph(nx.DiGraph([(1, 2)]))
    with pytest.raises(ValueError, match="multigraph"):
        prepare_graph(nx.MultiGraph([(1, 2)]))
    with pytest.raises(ValueError, match="no nodes"):
        prepare_graph(nx.Graph())
    with pytest.raises(ValueError, match="self-loops"):
        prepare_graph(nx.Graph([(1, 1), (1, 2)]))
    with pytest.raises(TypeError):
        prepare_graph("not a graph")


def test_prepare_graph_recognises_user_grids():
    g = prepare_graph(nx.grid_2d_graph(3, 4))
    assert g.graph["kind"] == "grid" and g.graph["shape"] == (3, 4)
    assert g.graph["connectivity"] == 4
    other = prepare_graph(nx.path_graph(4))
    assert other.graph["kind"] == "graph"
