"""The partitioned sweep: the candidates split among the drones by graph distance, each drone
sweeping its own part first. A fleet's baseline that reads nothing from the responders."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.fleet.fleet_policy import IndependentDrones
from planners.policies.baselines import Sweep

#: the most medoid choices the exact partition enumerates (16 candidates into 4 parts: 1820)
MAX_MEDOID_CHOICES = 20_000


def candidate_partition(candidate_dist: np.ndarray, n_parts: int) -> list[list[int]]:
    """The candidates (``candidate_dist[k, k']``, their graph distances) in ``n_parts`` parts
    around medoids: the medoids that make the summed distance of every candidate to its
    nearest medoid least (exactly, by enumeration; ties to the first in index order), each
    candidate in its nearest medoid's part. Parts come in medoid order; with more parts than
    candidates the rest are empty."""
    n = candidate_dist.shape[0]
    k = min(n_parts, n)
    choices = [c for c in itertools.combinations(range(n), k)]
    if len(choices) > MAX_MEDOID_CHOICES:
        raise ValueError(f"{n} candidates in {k} parts: {len(choices):,} medoid choices, more "
                         f"than the exact partition enumerates ({MAX_MEDOID_CHOICES:,})")
    costs = [candidate_dist[:, list(c)].min(axis=1).sum() for c in choices]
    medoids = list(choices[int(np.argmin(costs))])
    owner = np.argmin(candidate_dist[:, medoids], axis=1)
    parts = [[int(c) for c in np.flatnonzero(owner == p)] for p in range(k)]
    return parts + [[] for _ in range(n_parts - k)]


class SweepOf(Sweep):
    """One drone's part of the partitioned sweep: the nearest-first tour of its own
    candidates, then of the rest; to the survivor once confirmed."""

    name = "sweep-of"

    def __init__(self, candidates: Sequence[int] = ()) -> None:
        super().__init__()
        self.candidates = [int(c) for c in candidates]

    def _start(self, setup: EpisodeSetup) -> None:
        tb = setup.scenario.tables
        start = tb.index[setup.scenario.drone_start]
        mine = tb.nearest_first_tour(start, tb.target_index[self.candidates]) \
            if self.candidates else []
        mine = [self.candidates[i] for i in mine]
        here = int(tb.target_index[mine[-1]]) if mine else start
        rest = [k for k in range(len(tb.target_index)) if k not in self.candidates]
        order = tb.nearest_first_tour(here, tb.target_index[rest]) if rest else []
        self.tour = mine + [rest[i] for i in order]
        self._leg = 0


class PartitionedSweep(IndependentDrones):
    """The fleet's sweep: the candidates split by :func:`candidate_partition`, drone ``k``
    sweeping part ``k`` (the parts in order of their nearest candidate's distance from the
    start), then the rest."""

    name = "partitioned_sweep"

    def __init__(self) -> None:
        super().__init__("sweep")

    def _policies(self, setup: EpisodeSetup) -> list[DronePolicy]:
        tb = setup.scenario.tables
        parts = candidate_partition(tb.candidate_dist, len(self.names))
        start = tb.index[setup.scenario.drone_start]
        near = [min((int(tb.target_dist[k, start]) for k in part), default=10 ** 9)
                for part in parts]
        return [SweepOf(parts[p]) for p in np.argsort(near, kind="stable")]
