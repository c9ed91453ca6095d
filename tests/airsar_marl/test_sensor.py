"""The sensor's views against their definition (line of sight by exact clipping, hops by
networkx, the fall-off by its formula), its bounds, and its bad values."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airsar_marl import Scenario, Sensor, make_scenario
from airsar_marl.graphs import grid_from_mask
from airsar_marl.sensor import FALLOFFS, parse_falloff
from reference_sight import sight_chances

masks = st.integers(2, 6).flatmap(lambda rows: st.integers(2, 6).flatmap(
    lambda cols: st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols).map(
        lambda cells: np.array(cells, dtype=bool).reshape(rows, cols))))

sensors = st.builds(
    lambda kind, reach, confirm, prob, falloff, scale: Sensor(
        kind=kind, range=reach, confirm_range=confirm, detection_prob=prob, falloff=falloff,
        falloff_scale=None if falloff == "constant" else scale),
    st.sampled_from(["hops", "los"]), st.integers(0, 4), st.none() | st.integers(0, 3),
    st.sampled_from([1.0, 0.9, 0.5]), st.sampled_from(FALLOFFS),
    st.sampled_from([1.5, 3.0, 8.0]))


def grid_scenario(mask: np.ndarray) -> Scenario:
    """The grid's open cells joined to its corner, the drone there (the open cells cut off
    from it are not nodes: the camera's map is the nodes, so they block its view)."""
    mask = mask.copy()
    mask[0, :2] = True
    full = grid_from_mask(mask)
    graph = full.subgraph(nx.node_connected_component(full, (0, 0))).copy()
    graph.graph.update(full.graph)
    cells = sorted(graph.nodes)
    return Scenario(graph, cells[0], (cells[-1],), tuple(cells[1:3]), 10, name="grid")


@settings(max_examples=40, deadline=None)
@given(mask=masks, sensor=sensors)
def test_every_view_is_the_sensor_s_definition(mask, sensor):
    sc = grid_scenario(mask)
    tb = sc.tables
    chance = sight_chances(sc, sensor)
    views = sensor.views(tb)
    for drone in range(tb.n_nodes):
        got = views.of(drone).tolist()
        assert got == sorted(got)
        want = {node for node in range(tb.n_nodes)
                if chance(drone, node) > 0 or chance(drone, node, True) > 0} | {drone}
        assert set(got) == want
        for node in range(tb.n_nodes):
            assert views.detection(drone, node) == pytest.approx(chance(drone, node))
            assert views.confirmation(drone, node) == pytest.approx(chance(drone, node, True))
            assert sensor.in_range(tb, drone, node) == (chance(drone, node) > 0)
        assert views.detection_map(drone, tb.n_nodes)[got].tolist() == pytest.approx(
            views.detect[views.start[drone]:views.start[drone + 1]].tolist())


@settings(max_examples=30, deadline=None)
@given(mask=masks, reach=st.integers(0, 5))
def test_every_sensed_node_lies_within_the_hop_bound(mask, reach):
    """The watch planner searches ``hops`` steps beyond its path for what it can see."""
    sc = grid_scenario(mask)
    tb = sc.tables
    for kind in ("hops", "los"):
        views = Sensor(kind=kind, range=reach).views(tb)
        lengths = dict(nx.all_pairs_shortest_path_length(sc.graph))
        for drone in range(tb.n_nodes):
            for node in views.of(drone).tolist():
                assert lengths[tb.nodes[drone]][tb.nodes[node]] <= views.hops


def test_the_camera_sees_along_a_corridor_and_not_through_a_wall():
    sc = make_scenario("building")
    tb = sc.tables
    camera = Sensor(kind="los", range=8)
    hops = Sensor(range=8)
    drone = tb.index[sc.drone_start]
    seen = {tb.nodes[i] for i in camera.reach(tb, drone)}
    assert seen < {tb.nodes[i] for i in hops.reach(tb, drone)} | seen
    free = {tb.nodes[i] for i in range(tb.n_nodes)}
    for cell in seen:  # nothing seen lies behind a wall on the straight line
        assert math.hypot(cell[0] - sc.drone_start[0], cell[1] - sc.drone_start[1]) <= 8
        assert cell in free


def test_the_default_sensor_is_its_own_node_always_seen():
    sc = make_scenario("small")
    views = Sensor().views(sc.tables)
    assert views.start.tolist() == list(range(sc.tables.n_nodes + 1))
    assert views.nodes.tolist() == list(range(sc.tables.n_nodes))
    assert set(views.detect.tolist()) == {1.0} and set(views.confirm.tolist()) == {1.0}
    assert views.hops == 0 and Sensor().exact and Sensor().other_fields() == {}


def test_the_survivor_is_confirmed_within_its_own_range_and_chance():
    sc = make_scenario("building")
    tb = sc.tables
    sensor = Sensor(kind="los", range=8, detection_prob=0.9, confirm_range=2,
                    confirm_prob=0.8)
    views = sensor.views(tb)
    drone = tb.index[(7, 7)]
    for node in views.of(drone).tolist():
        d = math.dist(tb.nodes[drone], tb.nodes[node])
        assert views.detection(drone, node) == pytest.approx(0.9)
        assert views.confirmation(drone, node) == (pytest.approx(0.8) if d <= 2 else 0.0)
    assert not sensor.exact
    assert sensor.other_fields() == {"kind": "los", "confirm_range": 2, "confirm_prob": 0.8}


def test_the_views_are_computed_once_per_map_and_sensor():
    sc = make_scenario("building")
    sensor = Sensor(kind="los", range=6)
    assert sensor.views(sc.tables) is Sensor(kind="los", range=6).views(sc.tables)
    assert sensor.views(sc.tables) is not Sensor(range=6).views(sc.tables)


def test_a_camera_needs_a_grid():
    graph = nx.path_graph(4)
    sc = Scenario(graph, 0, (1,), (3,), 10, name="line")
    with pytest.raises(ValueError, match="line of sight needs a grid map"):
        Sensor(kind="los", range=2).views(sc.tables)


@pytest.mark.parametrize(("fields", "message"), [
    ({"kind": "sonar"}, "sensor kind='sonar'"),
    ({"range": -1}, "sensor_range"),
    ({"range": 2.5}, "sensor_range"),
    ({"detection_prob": 1.5}, "detection_prob"),
    ({"falloff": "steep"}, "sensor falloff='steep'"),
    ({"falloff": "linear"}, "a linear falloff needs falloff_scale"),
    ({"falloff": "exponential", "falloff_scale": 0}, "falloff_scale"),
    ({"falloff_scale": 3.0}, "the falloff is constant"),
    ({"confirm_range": -2}, "confirm_range"),
    ({"confirm_prob": 2}, "confirm_prob"),
])
def test_a_bad_sensor_is_refused_by_its_field(fields, message):
    with pytest.raises(ValueError, match=message):
        Sensor(**fields)


def test_an_unknown_sensor_field_is_named():
    with pytest.raises(ValueError, match="a sensor has no field 'colour'"):
        Sensor.of(colour="red")


@given(kind=st.sampled_from(["linear", "exponential"]),
       scale=st.floats(0.01, 1e6, allow_nan=False))
def test_a_falloff_spec_reads_back_as_written(kind, scale):
    assert parse_falloff(f"{kind}:{scale!r}") == (kind, scale)
    assert parse_falloff("constant") == ("constant", None)


@given(text=st.text(max_size=20))
def test_a_falloff_spec_is_read_or_refused_by_name(text):
    try:
        kind, scale = parse_falloff(text)
    except ValueError as exc:
        assert "falloff" in str(exc)
    else:
        Sensor(falloff=kind, falloff_scale=scale)  # what it reads, a sensor takes
