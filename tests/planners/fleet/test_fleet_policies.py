"""Fleets of drones: a fleet of one plays the lone drone's episodes, the exact partition of
the candidates, and the partitioned sweep against one drone's."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from airsar_marl import make_scenario
from evaluation.running.episode import run_episodes
from evaluation.running.fleet_episode import run_fleet_episodes
from planners import make_policy
from planners.fleet import (
    CoordinatedTours,
    IndependentDrones,
    PartitionedSweep,
    candidate_partition,
    drone_seeds,
)


@pytest.mark.parametrize(("scenario", "entry"), [("building", "watch"), ("small", "pomcp"),
                                                 ("building", "sweep"), ("small", "oracle")])
def test_a_fleet_of_one_plays_the_lone_drone_s_episodes(scenario, entry):
    sc = make_scenario(scenario)
    params = {"simulations": 50} if entry == "pomcp" else {}
    alone = run_episodes(sc, make_policy(entry, **params), ["goal_seeker"], 5, seed=4)
    fleet = run_fleet_episodes(sc, IndependentDrones({"name": entry, **params}),
                               ["goal_seeker"], 5, seed=4, n_drones=1)
    assert [(r.steps, r.success, r.trajectory) for r in fleet] == \
        [(r.steps, r.success, r.trajectory) for r in alone]


def test_the_partition_is_the_least_summed_distance_to_the_medoids():
    rng = np.random.default_rng(0)
    for n, k in [(4, 2), (6, 3), (8, 2), (5, 5), (3, 4)]:
        points = rng.integers(0, 20, size=(n, 2))
        dist = np.abs(points[:, None, :] - points[None, :, :]).sum(axis=2)
        parts = candidate_partition(dist, k)
        assert len(parts) == k and sorted(itertools.chain(*parts)) == list(range(n))
        best = min(dist[:, list(m)].min(axis=1).sum()
                   for m in itertools.combinations(range(n), min(k, n)))
        cost = sum(min(dist[c, m] for m in _medoids(dist, parts)) for c in range(n))
        assert cost == best


def _medoids(dist, parts):
    """Each part's best centre (the medoid the partition chose is one of them)."""
    return [min(part, key=lambda m, part=part: dist[part, m].sum()) for part in parts if part]


def test_two_drones_sweeping_their_own_parts_find_the_survivor_sooner():
    """On ``building``, 200 paired episodes: two drones on the partitioned sweep take fewer
    steps than one sweeping drone, beyond four standard errors of the paired difference."""
    sc = make_scenario("building")
    one = run_episodes(sc, make_policy("sweep"), ["goal_seeker"], 200, seed=11)
    two = run_fleet_episodes(sc, PartitionedSweep(), ["goal_seeker"], 200, seed=11,
                             n_drones=2)
    gain = np.array([a.steps - b.steps for a, b in zip(one, two, strict=True)], dtype=float)
    assert gain.mean() > 4 * gain.std(ddof=1) / np.sqrt(len(gain))
    assert np.mean([r.success for r in two]) >= np.mean([r.success for r in one])


def test_each_drone_has_its_own_stream_and_a_fleet_its_parts():
    assert drone_seeds(7, 1) == [7]
    seeds = drone_seeds(7, 3)
    assert seeds[0] == 7 and len(set(seeds)) == 3 and drone_seeds(7, 3) == seeds
    with pytest.raises(ValueError, match="2 drone policies for a fleet of 3"):
        fleet = IndependentDrones(["sweep", "watch"])
        run_fleet_episodes(make_scenario("small"), fleet, ["goal_seeker"], 1, n_drones=3)


def test_coordinated_tours_send_the_drones_to_different_candidates():
    """From one start, the two drones head for different candidates (the second one's best
    tour over what the first left), and the fleet plans on its shared belief alone."""
    from airsar_marl import parallel_env
    from planners.drone_policy import EpisodeSetup

    sc = make_scenario("building")
    fleet = CoordinatedTours()
    fleet.reset(EpisodeSetup(sc, ("goal_seeker",), n_drones=2))
    env = parallel_env(scenario=sc, n_drones=2)
    obs, _ = env.reset(seed=0)
    goals = []
    for _ in range(6):
        actions = fleet.act({name: obs[name] for name in ("drone_0", "drone_1")})
        obs, *_ = env.step({**actions, "responder_0": 0})
        goals.append(env.state()[:2].tolist())
    assert goals[-1][0] != goals[-1][1]  # they parted
    with pytest.raises(ValueError, match="share='all'"):
        CoordinatedTours().reset(EpisodeSetup(sc, ("goal_seeker",), n_drones=2, share="none"))
