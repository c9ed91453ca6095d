"""airsar-marl's world: graphs, maps, scenarios, graph tables and the PettingZoo environment."""

from __future__ import annotations

from airsar_marl.env import (
    DRONE,
    SHARE_MODES,
    UNSEEN,
    SearchRescueEnv,
    WorldState,
    drone_name,
    env,
    parallel_env,
    responder_name,
)
from airsar_marl.graphs import (
    CONNECTIVITIES,
    building_grid,
    cross_grid,
    expand_edge_lengths,
    grid_from_mask,
    prepare_graph,
    random_rooms_grid,
    square_grid,
)
from airsar_marl.maps import MapError, load_map, parse_ascii, parse_movingai
from airsar_marl.presets import (
    PRESETS,
    choose_targets,
    make_scenario,
    resolve_scenario,
    scenario_from_graph,
)
from airsar_marl.scenario import Scenario, ScenarioWarning
from airsar_marl.sensor import DEFAULT_SENSOR, SENSOR_KINDS, Sensor
from airsar_marl.tables import GraphTables, bfs_distances

__version__ = "0.1.0"

__all__ = [
    "CONNECTIVITIES",
    "DEFAULT_SENSOR",
    "DRONE",
    "PRESETS",
    "SENSOR_KINDS",
    "SHARE_MODES",
    "UNSEEN",
    "GraphTables",
    "MapError",
    "Scenario",
    "ScenarioWarning",
    "SearchRescueEnv",
    "Sensor",
    "WorldState",
    "bfs_distances",
    "building_grid",
    "choose_targets",
    "cross_grid",
    "drone_name",
    "env",
    "expand_edge_lengths",
    "grid_from_mask",
    "load_map",
    "make_scenario",
    "parallel_env",
    "parse_ascii",
    "parse_movingai",
    "prepare_graph",
    "random_rooms_grid",
    "resolve_scenario",
    "responder_name",
    "scenario_from_graph",
    "square_grid",
]
