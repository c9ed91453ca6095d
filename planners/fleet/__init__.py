"""Fleets: several drones that share what they see (or not) and split the search."""

from __future__ import annotations

from planners.fleet.coordinated_drones import CoordinatedDrones
from planners.fleet.fleet_policy import FleetPolicy, IndependentDrones, drone_seeds
from planners.fleet.fleet_tours import fleet_split
from planners.fleet.partitioned_sweep import PartitionedSweep, SweepOf, candidate_partition
from planners.fleet.registry import (
    DEFAULT_FLEET,
    FLEETS,
    fleet_entry,
    fleet_from_entry,
    is_fleet_entry,
)

__all__ = ["DEFAULT_FLEET", "FLEETS", "CoordinatedDrones", "FleetPolicy", "IndependentDrones",
           "PartitionedSweep", "SweepOf", "candidate_partition", "drone_seeds", "fleet_entry",
           "fleet_from_entry", "fleet_split", "is_fleet_entry"]
