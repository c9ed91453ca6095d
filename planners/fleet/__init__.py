"""Fleets: several drones that share what they see (or not) and split the search."""

from __future__ import annotations

from planners.fleet.coordinated_tours import CoordinatedTours
from planners.fleet.fleet_policy import FleetPolicy, IndependentDrones, drone_seeds
from planners.fleet.partitioned_sweep import PartitionedSweep, SweepOf, candidate_partition

__all__ = ["CoordinatedTours", "FleetPolicy", "IndependentDrones", "PartitionedSweep", "SweepOf",
           "candidate_partition", "drone_seeds"]
