"""A fleet's policy: what decides every drone's move each step, and the simplest fleet,
drones that each plan as if alone."""

from __future__ import annotations

import copy
import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from airsar_marl import drone_name
from planners.drone_policy import DronePolicy, EpisodeSetup


def drone_seeds(seed: int, n_drones: int) -> list[int]:
    """Each drone's own seed: the fleet's for ``drone_0`` (so a fleet of one plays the lone
    drone's episode), independent streams for the others."""
    rest = np.random.SeedSequence(seed).spawn(n_drones)[1:]
    return [int(seed), *(int(s.generate_state(1, np.uint32)[0]) for s in rest)]


class FleetPolicy(ABC):
    """Base class: ``reset(setup)`` (its ``n_drones`` and ``share`` say the fleet), then
    ``act(observations) -> actions`` every step, both keyed by drone name. ``reset(setup,
    flown=["drone_1"])`` flies some of the drones, a person flying the others: the fleet's
    beliefs still read every drone's sightings (under ``share=all``)."""

    name: str = "fleet"
    #: the drone policies the fleet flies, in drone order (:attr:`names`; empty for a fleet
    #: that decides jointly)
    drones: list[DronePolicy]

    def __init__(self) -> None:
        self.drones = []
        #: the names of the drones the fleet flies, in the order of :attr:`drones`
        self.names: list[str] = []
        self.setup: EpisodeSetup | None = None
        self._replay: dict[str, Any] | None = None

    def reset(self, setup: EpisodeSetup, flown: Sequence[str] | None = None) -> None:
        """Start an episode: ``setup`` holds the true target for the drones told it (the
        fleet passes it on to those alone); ``flown`` names the drones this fleet flies
        (default: every drone of the setup's fleet)."""
        every = [drone_name(k) for k in range(setup.n_drones)]
        names = every if flown is None else list(flown)
        if not names or len(set(names)) < len(names) or set(names) - set(every):
            raise ValueError(f"a fleet of {setup.n_drones} flies some of {every}, each once; "
                             f"got {names!r}")
        self.names = sorted(names, key=every.index)
        self.setup = setup
        self._start(setup)

    @abstractmethod
    def _start(self, setup: EpisodeSetup) -> None:
        """Build the fleet for the episode of ``setup``."""

    @abstractmethod
    def act(self, observations: Mapping[str, Any]) -> dict[str, int]:
        """Every drone's action, from every drone's observation."""

    def observe(self, observations: Mapping[str, Any]) -> None:
        """Bring every drone's belief up to date with its observation now, before the next
        ``act`` (which then does not update again): replays draw the belief after every
        step."""
        for name, drone in zip(self.names, self.drones, strict=True):
            drone.observe(observations[name])

    @property
    def belief(self) -> Any:
        """The fleet's belief as its lead drone keeps it (None before a reset, or for a
        fleet whose drones keep none)."""
        return self.drones[0].belief if self.drones else None

    def replay_record(self) -> dict[str, Any] | None:
        """What a replay of this episode needs beyond its seed: each drone's own record
        (:meth:`DronePolicy.replay_record`), by drone name, for the drones that keep one
        (POMCP with a time budget); None when the seed alone replays the episode."""
        records = {name: drone.replay_record()
                   for name, drone in zip(self.names, self.drones, strict=True)}
        kept = {name: record for name, record in records.items() if record is not None}
        return kept or None

    def replay_with(self, record: dict[str, Any] | None) -> None:
        """Decide the next episode as the one ``record`` (a :meth:`replay_record`) came from;
        call before ``reset``."""
        if record is not None and (not isinstance(record, dict) or not all(
                isinstance(name, str) and name.startswith("drone_") for name in record)):
            raise ValueError(f"a fleet replays from {{drone name: that drone's record}}, got "
                             f"{record!r}")
        self._replay = record

    @property
    def needs_responder_cells(self) -> bool:
        """Whether a drone of the fleet is told the responders' cells (the informed
        control): the episode then calls :meth:`tell` before every decision."""
        return any(drone.needs_responder_cells for drone in self.drones)

    def tell(self, responder_cells: tuple[int, ...]) -> None:
        """The privileged channel, passed on to each drone that is told the cells."""
        for drone in self.drones:
            if drone.needs_responder_cells:
                drone.tell(responder_cells)


class IndependentDrones(FleetPolicy):
    """Every drone flies its own drone policy, planning as if alone. Under ``share=all`` its
    belief is the fleet's (what any drone sees), under ``none`` its own. ``policies``: one
    entry for every drone, or one per drone."""

    name = "independent"

    def __init__(self, policies: Sequence[DronePolicy | str | dict] | DronePolicy | str | dict
                 = "recommended") -> None:
        super().__init__()
        self._entries = [policies] if isinstance(policies, DronePolicy | str | dict) \
            else list(policies)
        if not self._entries:
            raise ValueError("independent drones need a drone policy (or one per drone)")

    def _policies(self, setup: EpisodeSetup) -> list[DronePolicy]:
        """One fresh drone policy per drone."""
        from planners.policies.registry import policy_from_entry

        n = len(self.names)
        if len(self._entries) not in (1, n):
            raise ValueError(f"{len(self._entries)} drone policies for the {n} drones the "
                             f"fleet flies: give one for every drone, or one per drone")
        entries = self._entries * n if len(self._entries) == 1 else self._entries
        return [copy.deepcopy(entry) if isinstance(entry, DronePolicy) else policy_from_entry(
            {"name": entry} if isinstance(entry, str) else dict(entry)) for entry in entries]

    def _start(self, setup: EpisodeSetup) -> None:
        self.drones = self._policies(setup)
        record, self._replay = self._replay or {}, None  # (for this episode alone)
        if set(record) - set(self.names):
            raise ValueError(f"the replay record names drones "
                             f"{sorted(set(record) - set(self.names))} outside the fleet's "
                             f"{self.names}")
        seeds = dict(zip((drone_name(k) for k in range(setup.n_drones)),
                         drone_seeds(setup.seed, setup.n_drones), strict=True))
        for name, drone in zip(self.names, self.drones, strict=True):
            drone.replay_with(record.get(name))
            drone.reset(dataclasses.replace(  # (the target only to a drone told it)
                setup, seed=seeds[name], true_target=setup.true_target if drone.needs_true_target
                else None))

    def act(self, observations: Mapping[str, Any]) -> dict[str, int]:
        return {name: policy.act(observations[name])
                for name, policy in zip(self.names, self.drones, strict=True)}
