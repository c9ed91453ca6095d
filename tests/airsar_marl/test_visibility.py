"""Line of sight on grids: the supercover rule against an exact segment-square check, its
symmetry, walls, and the radius."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airsar_marl import make_scenario
from airsar_marl.graphs import grid_from_mask
from airsar_marl.maps import parse_ascii
from airsar_marl.tables import GraphTables
from airsar_marl.visibility import grid_visibility, line_of_sight, view_offsets
from reference_sight import brute_force_view as brute_force


def computed(mask: np.ndarray, radius: float) -> dict[tuple, set[tuple]]:
    tables = GraphTables(grid_from_mask(mask))
    vis = grid_visibility(tables, mask, radius)
    return {tables.nodes[v]: {tables.nodes[int(u)] for u in vis.of(v)}
            for v in range(tables.n_nodes)}


masks = st.integers(2, 7).flatmap(lambda rows: st.integers(2, 7).flatmap(
    lambda cols: st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols).map(
        lambda cells: np.array(cells, dtype=bool).reshape(rows, cols))))


@settings(max_examples=60, deadline=None)
@given(mask=masks, radius=st.sampled_from([0, 1, 1.5, 2.5, 4, 9]))
def test_visibility_is_the_exact_segment_check(mask, radius):
    if not mask.any():
        mask = mask.copy()
        mask[0, 0] = True
    assert computed(mask, radius) == brute_force(mask, radius)


@settings(max_examples=40, deadline=None)
@given(mask=masks)
def test_visibility_is_symmetric_and_each_cell_sees_itself_first(mask):
    mask = mask.copy()
    mask[0, 0] = True
    tables = GraphTables(grid_from_mask(mask))
    vis = grid_visibility(tables, mask, 5)
    for v in range(tables.n_nodes):
        assert vis.of(v)[0] == v and vis.distance[vis.start[v]] == 0
        for u in vis.of(v):
            assert vis.sees(int(u), v)


def test_a_wall_blocks_the_view_and_a_doorway_opens_it():
    mask = np.ones((5, 5), dtype=bool)
    mask[2, :] = False  # a wall across the middle row
    tables = GraphTables(grid_from_mask(mask))
    vis = grid_visibility(tables, mask, 10)
    top, bottom = tables.index[(0, 2)], tables.index[(4, 2)]
    assert not vis.sees(top, bottom)
    assert len(vis.of(top)) == 10  # the two free rows above the wall
    mask[2, 2] = True  # a doorway in line with both
    tables = GraphTables(grid_from_mask(mask))
    vis = grid_visibility(tables, mask, 10)
    assert vis.sees(tables.index[(0, 2)], tables.index[(4, 2)])
    assert not vis.sees(tables.index[(0, 0)], tables.index[(4, 4)])  # not through the door


def test_a_diagonal_view_needs_both_cells_beside_the_corner():
    mask = np.array([[1, 0], [0, 1]], dtype=bool)
    tables = GraphTables(grid_from_mask(mask, connectivity=8))
    vis = grid_visibility(tables, mask, 2)
    assert not vis.sees(tables.index[(0, 0)], tables.index[(1, 1)])


def test_the_radius_is_euclidean_between_centres():
    dr, dc, dist = view_offsets(2)
    assert set(zip(dr.tolist(), dc.tolist(), strict=True)) == {
        (r, c) for r in range(-2, 3) for c in range(-2, 3) if r * r + c * c <= 4}
    assert np.all(np.diff(dist) >= 0) and dist[0] == 0


@pytest.mark.parametrize("radius", [-1, "3", True, float("nan")])
def test_a_bad_radius_is_refused(radius):
    mask = np.ones((2, 2), dtype=bool)
    with pytest.raises(ValueError, match="radius"):
        grid_visibility(GraphTables(grid_from_mask(mask)), mask, radius)


def test_a_node_off_the_free_cells_is_refused_by_name():
    mask = np.ones((2, 3), dtype=bool)
    tables = GraphTables(grid_from_mask(mask))
    mask[1, 2] = False
    with pytest.raises(ValueError, match=r"node \(1, 2\) is not a free cell of the 2 x 3"):
        grid_visibility(tables, mask, 2)


def test_an_open_cell_no_node_stands_for_is_seen_through():
    mask = np.ones((2, 3), dtype=bool)
    graph = grid_from_mask(mask)
    graph.remove_node((0, 1))  # e.g. left out of the scenario: not a node, still open
    tables = GraphTables(graph)
    vis = grid_visibility(tables, mask, 3)
    assert vis.sees(tables.index[(0, 0)], tables.index[(0, 2)])


def test_a_map_s_line_of_sight_is_its_open_cells_and_is_computed_once():
    graph = parse_ascii("...#.\n.#...\n.....")
    tables = GraphTables(graph)
    free = np.array([[c != "#" for c in row] for row in ("...#.", ".#...", ".....")])
    vis = line_of_sight(tables, 3)
    assert line_of_sight(tables, 3) is vis and line_of_sight(tables, 2) is not vis
    np.testing.assert_array_equal(vis.seen, grid_visibility(tables, free, 3).seen)


def test_line_of_sight_needs_a_grid():
    assert len(line_of_sight(make_scenario("building").tables, 3).of(0)) > 1  # a grid preset
    with pytest.raises(ValueError, match="line of sight needs a grid map"):
        line_of_sight(GraphTables(nx.path_graph(4)), 3)
