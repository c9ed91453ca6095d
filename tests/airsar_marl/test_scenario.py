from __future__ import annotations

import pickle

import networkx as nx
import pytest

from airsar_marl import (
    PRESETS,
    Scenario,
    ScenarioWarning,
    make_scenario,
    scenario_from_graph,
    square_grid,
)


def corners(n):
    return {(0, 0), (0, n - 1), (n - 1, 0), (n - 1, n - 1)}


@pytest.mark.parametrize("connectivity", [4, 8])
def test_small_matches_design_table(connectivity):
    sc = make_scenario("small", connectivity=connectivity)
    assert sc.graph.graph["shape"] == (5, 5) and sc.graph.number_of_nodes() == 25
    assert sc.connectivity == connectivity
    assert sc.drone_start == (2, 2)
    assert set(sc.responder_starts) == {(1, 2), (2, 1)}
    assert sc.responder_start_prior == (0.5, 0.5)
    assert set(sc.targets) == corners(5)
    assert sc.target_prior == (0.25,) * 4
    assert sc.max_steps == 16


def test_large_matches_design_table():
    sc = make_scenario("large")
    assert sc.graph.graph["shape"] == (11, 11) and sc.graph.number_of_nodes() == 121
    assert sc.drone_start == (5, 5)
    assert set(sc.responder_starts) == {(4, 5), (6, 5), (5, 4), (5, 6)}
    squares = {(r, c) for r in (0, 1, 9, 10) for c in (0, 1, 9, 10)}
    assert set(sc.targets) == squares and len(sc.targets) == 16
    assert sc.target_prior == (1 / 16,) * 16
    assert sc.max_steps == 40


def test_cross_matches_design_table():
    sc = make_scenario("cross")
    g = sc.graph
    assert g.graph["shape"] == (11, 11)
    assert all((3 <= r <= 7) or (3 <= c <= 7) for r, c in g.nodes)
    assert g.number_of_nodes() == 121 - 4 * 9
    assert sc.drone_start == (5, 5)
    assert set(sc.responder_starts) == {(4, 5), (6, 5), (5, 4), (5, 6)}
    arm_end_corners = {(0, 3), (0, 7), (10, 3), (10, 7), (3, 0), (7, 0), (3, 10), (7, 10)}
    assert set(sc.targets) == arm_end_corners
    assert sc.max_steps == 40


def test_building_matches_design_table():
    sc = make_scenario("building")
    g = sc.graph
    assert g.graph["shape"] == (15, 15)
    rooms = nx.get_node_attributes(g, "room")
    assert {rooms[t] for t in sc.targets} == {"NW", "NE", "SW", "SE"}
    for room in ("NW", "NE", "SW", "SE"):
        assert sum(rooms[t] == room for t in sc.targets) == 2
    assert rooms[sc.drone_start] == "corridor" and sc.drone_start == (7, 0)
    assert all(nx.shortest_path_length(g, sc.drone_start, s) == 1 for s in sc.responder_starts)
    assert len(sc.responder_starts) == 3
    assert sc.max_steps == 60


@pytest.mark.parametrize("seed", [0, 5])
def test_random64_matches_design_table(seed):
    sc = make_scenario("random64", seed=seed)
    g = sc.graph
    assert g.graph["shape"] == (64, 64)
    rooms = nx.get_node_attributes(g, "room")
    labels = {r for r in rooms.values() if r.startswith("room_")}
    assert len(labels) == 6
    assert rooms[sc.drone_start] == "corridor"
    assert all(nx.shortest_path_length(g, sc.drone_start, s) == 1 for s in sc.responder_starts)
    per_room = {label: sum(rooms[t] == label for t in sc.targets) for label in labels}
    assert set(per_room.values()) <= {1, 2}
    assert sc.max_steps == 200
    again = make_scenario("random64", seed=seed)
    assert again.targets == sc.targets and again.drone_start == sc.drone_start


def test_every_preset_is_registered():
    assert set(PRESETS) == {"small", "large", "cross", "building", "random64"}


def test_scenario_validation_names_the_problem():
    g = square_grid(3)
    with pytest.raises(ValueError, match=r"drone start \(5, 5\) is outside the 3x3 map"):
        Scenario(g, (5, 5), ((0, 0),), ((2, 2),), 5)
    with pytest.raises(ValueError, match="targets is empty"):
        Scenario(g, (1, 1), ((0, 0),), (), 5)
    with pytest.raises(ValueError, match=r"targets lists \(2, 2\) twice"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2), (2, 2)), 5)
    with pytest.raises(ValueError, match="also a candidate target"):
        Scenario(g, (1, 1), ((0, 0),), ((1, 1),), 5)
    with pytest.raises(ValueError, match="max_steps must be a positive integer"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2),), 0)
    with pytest.raises(ValueError, match="target_prior has 2 entries for 1 nodes"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2),), 5, target_prior=(0.5, 0.5))
    with pytest.raises(ValueError, match="probabilities must be finite and non-negative"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2), (0, 2)), 5, target_prior=(1.0, -1.0))
    with pytest.raises(ValueError, match="sums to 0"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2),), 5, target_prior=(0.0,))
    with pytest.raises(ValueError, match="believed_target must be one of"):
        Scenario(g, (1, 1), ((0, 0),), ((2, 2),), 5, believed_target="psychic")


def test_priors_are_normalised():
    sc = Scenario(square_grid(3), (1, 1), ((0, 0), (0, 1)), ((2, 2), (2, 0)), 5,
                  responder_start_prior=(3, 1), target_prior=(1, 1))
    assert sc.responder_start_prior == (0.75, 0.25)
    assert sc.target_prior == (0.5, 0.5)


def test_wall_cell_named_with_file_line(tmp_path):
    path = tmp_path / "walls.txt"
    path.write_text("...\n.#.\n...\n")
    with pytest.raises(ValueError, match=r"target \(1, 1\) is on a wall \(line 2, column 2"):
        make_scenario(path, drone_start=(0, 0), targets=[(1, 1)])


def test_disconnected_map_is_reduced_with_warning(tmp_path):
    path = tmp_path / "two.txt"
    path.write_text("D.T#..\n...#..\n")
    with pytest.warns(ScenarioWarning, match="keeping the 6 of 10 nodes"):
        sc = make_scenario(path)
    assert sc.graph.number_of_nodes() == 6 and nx.is_connected(sc.graph)
    with pytest.raises(ValueError, match=r"target \(0, 5\) is unreachable"):
        make_scenario(path, targets=[(0, 2), (0, 5)])


def test_ascii_markers_become_defaults(tmp_path):
    path = tmp_path / "marked.txt"
    path.write_text("T...T\n..R..\n..D..\n.....\nT...T\n")
    sc = make_scenario(path)
    assert sc.drone_start == (2, 2) and sc.responder_starts == ((1, 2),)
    assert set(sc.targets) == corners(5)
    assert sc.max_steps == 16  # nearest-first corner tour from the centre
    assert sc.name == "marked"


def test_map_file_scenario_defaults_are_seeded(maps_dir):
    path = maps_dir / "room" / "room-32-32-4.map"
    a = make_scenario(path, seed=3)
    b = make_scenario(path, seed=3)
    c = make_scenario(path, seed=4)
    assert (a.drone_start, a.targets) == (b.drone_start, b.targets)
    assert (a.drone_start, a.targets) != (c.drone_start, c.targets)
    assert len(a.targets) == 4
    assert all(nx.shortest_path_length(a.graph, a.drone_start, s) == 1
               for s in a.responder_starts)
    many = make_scenario(path, targets=10, seed=1)
    assert len(set(many.targets)) == 10


def test_targets_per_room_on_a_labelled_graph():
    sc = scenario_from_graph(make_scenario("building").graph, targets="per_room", seed=2)
    rooms = nx.get_node_attributes(sc.graph, "room")
    assert sorted(rooms[t] for t in sc.targets) == ["NE", "NW", "SE", "SW"]


def test_topological_room_graph_scenario():
    topo = nx.Graph()
    for name in ("entrance", "hall", "lab", "store"):
        topo.add_node(name, room=name)
    topo.add_edge("entrance", "hall", length=3)
    topo.add_edge("hall", "lab", length=5)
    topo.add_edge("hall", "store", length=2)
    sc = make_scenario(topo, drone_start="entrance", responder_starts=["entrance"],
                       targets=["lab", "store"])
    assert nx.shortest_path_length(sc.graph, "entrance", "lab") == 8
    assert sc.max_steps == 5 + 7  # store first (5), then lab (2 + 5)
    assert all("room" in d for _, d in sc.graph.nodes(data=True))


def test_unknown_scenario_name():
    with pytest.raises(ValueError, match="unknown scenario 'smal'"):
        make_scenario("smal")
    with pytest.raises(ValueError, match="preset 'small'"):
        make_scenario("small", sed=1)


def test_scenario_pickles_without_tables():
    sc = make_scenario("small")
    _ = sc.tables
    again = pickle.loads(pickle.dumps(sc))
    assert "tables" not in again.__dict__
    assert again.targets == sc.targets and again.tables.n_nodes == 25
