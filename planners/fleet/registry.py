"""Fleet policies by name, as experiment files, stored configurations and ``--fleet`` name
them: ``{"name": "coordinated", "drone": "watch"}``; a drone policy's entry flown by a fleet
is independent drones of that policy."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from planners.fleet.coordinated_drones import CoordinatedDrones
from planners.fleet.fleet_policy import FleetPolicy, IndependentDrones
from planners.fleet.partitioned_sweep import PartitionedSweep

#: the fleet policies, by name; each takes ``drone`` (the drone policy every drone flies)
#: but the partitioned sweep, which flies its own
FLEETS: dict[str, type[FleetPolicy]] = {cls.name: cls for cls in
                                        (CoordinatedDrones, IndependentDrones, PartitionedSweep)}
#: the fleet policy a fleet flies when none is named: the coordinated drones
DEFAULT_FLEET = CoordinatedDrones.name
#: each fleet policy's drone policy when its entry names none
DEFAULT_DRONES: dict[str, str] = {CoordinatedDrones.name: "watch",
                                  IndependentDrones.name: "recommended"}


def is_fleet_entry(entry: Any) -> bool:
    """Whether a policy entry names a fleet policy (not a drone policy)."""
    name = entry if isinstance(entry, str) else \
        entry.get("name") if isinstance(entry, Mapping) else None
    return name in FLEETS


def fleet_entry(name: str, drone: Any = None) -> dict[str, Any]:
    """The full entry of fleet policy ``name`` flying ``drone`` (a drone policy entry; its
    default where None)."""
    if name not in FLEETS:
        raise ValueError(f"unknown fleet policy {name!r}; known: {', '.join(FLEETS)}")
    if name not in DEFAULT_DRONES:
        if drone is not None:
            raise ValueError(f"fleet policy {name!r} flies its own drones: it takes no drone "
                             "policy")
        return {"name": name}
    drone = DEFAULT_DRONES[name] if drone is None else drone
    return {"name": name, "drone": {"name": drone} if isinstance(drone, str) else dict(drone)}


def fleet_from_entry(entry: Mapping[str, Any] | str) -> FleetPolicy:
    """The fleet policy an entry names: a fleet policy's (``{"name": "coordinated", "drone":
    {"name": "watch"}}``), or independent drones of a drone policy's entry."""
    if not is_fleet_entry(entry):
        return IndependentDrones(entry)
    params = {"name": entry} if isinstance(entry, str) else dict(entry)
    name = params.pop("name")
    drone = params.pop("drone", None)
    if params:
        raise ValueError(f"fleet policy {name!r} has no parameter {sorted(params)[0]!r}; it "
                         f"takes drone (the drone policy its drones fly)")
    full = fleet_entry(name, drone)
    return FLEETS[name]() if "drone" not in full else FLEETS[name](full["drone"])
