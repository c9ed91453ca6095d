"""Fleets of drones: a fleet of one plays the lone drone's episodes, the exact partition of
the candidates, and the partitioned sweep against one drone's."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from airsar_marl import Sensor, make_scenario
from evaluation.running.episode import run_episodes
from evaluation.running.fleet_episode import run_fleet_episodes
from planners import make_policy
from planners.fleet import (
    CoordinatedDrones,
    IndependentDrones,
    PartitionedSweep,
    candidate_partition,
    drone_seeds,
    fleet_entry,
    fleet_from_entry,
    fleet_split,
)


@pytest.mark.parametrize(("scenario", "entry", "fleet"),
                         [("building", "watch", IndependentDrones),
                          ("building", "watch", CoordinatedDrones),
                          ("small", "pomcp", IndependentDrones),
                          ("building", "sweep", IndependentDrones),
                          ("small", "oracle", IndependentDrones)])
def test_a_fleet_of_one_plays_the_lone_drone_s_episodes(scenario, entry, fleet):
    sc = make_scenario(scenario)
    params = {"simulations": 50} if entry == "pomcp" else {}
    alone = run_episodes(sc, make_policy(entry, **params), ["goal_seeker"], 5, seed=4)
    fleet = run_fleet_episodes(sc, fleet({"name": entry, **params}),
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
    with pytest.raises(ValueError, match="2 drone policies for the 3 drones the fleet flies"):
        fleet = IndependentDrones(["sweep", "watch"])
        run_fleet_episodes(make_scenario("small"), fleet, ["goal_seeker"], 1, n_drones=3)


def test_a_fleet_flies_the_drones_it_is_given_and_a_person_the_lead():
    """``flown`` leaves drone_0 to a person: the fleet decides for the others alone, its
    belief reading the person's drone's sightings, and drone_1 keeps its own stream."""
    from evaluation.running.episode import Episode
    from planners.drone_policy import EpisodeSetup

    sc = make_scenario("building")
    setup = EpisodeSetup(sc, ("goal_seeker",), n_drones=3)
    fleet = CoordinatedDrones()
    for flown in (["drone_3"], ["drone_1", "drone_1"], []):
        with pytest.raises(ValueError, match="flies some of"):
            fleet.reset(setup, flown=flown)
    fleet.reset(setup, flown=["drone_2", "drone_1"])
    assert fleet.names == ["drone_1", "drone_2"] and len(fleet.drones) == 2
    episode = Episode(sc, CoordinatedDrones(), ["goal_seeker"], seed=2, n_drones=2,
                      person_drone=True)
    assert episode.humans == ["drone_0"]
    for _ in range(6):
        assert set(episode.drone_actions()) == {"drone_1"}
        episode.step({"drone_0": 0})
    alone = Episode(sc, CoordinatedDrones(), ["goal_seeker"], seed=2, n_drones=2)
    assert episode.fleet.drones[0].setup.seed == alone.fleet.drones[1].setup.seed
    assert episode.fleet.drones[0].setup.n_drones == 2  # (its belief reads both drones)
    with pytest.raises(ValueError, match="person_drone"):
        Episode(sc, make_policy("watch"), ["goal_seeker"], seed=2, person_drone=True)


def _brute_force_split(candidate_dist, drone_dist, w):
    """The least expected cost over every assignment of the candidates to the drones and
    every order each drone visits its own in."""
    n, k = len(w), drone_dist.shape[0]
    best = np.inf
    for owner in itertools.product(range(k), repeat=n):
        total = 0.0
        for d in range(k):
            mine = [c for c in range(n) if owner[c] == d]
            total += min((_tour_cost(order, drone_dist[d], candidate_dist, w)
                          for order in itertools.permutations(mine)), default=0.0)
        best = min(best, total)
    return best


def _tour_cost(order, start_dist, candidate_dist, w):
    t, cost, here = 0.0, 0.0, None
    for c in order:
        t += start_dist[c] if here is None else candidate_dist[here, c]
        cost += w[c] * t
        here = c
    return cost


def test_the_fleet_split_is_the_least_expected_cost_of_every_split_and_tour():
    rng = np.random.default_rng(3)
    for n, k in [(3, 2), (5, 2), (6, 3), (4, 4), (2, 3)]:
        points = rng.integers(0, 12, size=(n + k, 2))
        dist = np.abs(points[:, None, :] - points[None, :, :]).sum(axis=2)
        candidate_dist, drone_dist = dist[:n, :n], dist[n:, :n]
        w = rng.dirichlet(np.ones(n))
        parts = fleet_split(candidate_dist, drone_dist, w)
        assert len(parts) == k and sorted(itertools.chain(*parts)) == list(range(n))
        cost = sum(min(_tour_cost(order, drone_dist[d], candidate_dist, w)
                       for order in itertools.permutations(part)) if part else 0.0
                   for d, part in enumerate(parts))
        assert cost == pytest.approx(_brute_force_split(candidate_dist, drone_dist, w))
    w = np.array([0.5, 0.0, 0.5])  # a candidate of no weight is in no part
    parts = fleet_split(dist[:3, :3], dist[3:5, :3], w)
    assert sorted(itertools.chain(*parts)) == [0, 2]


def test_coordinated_drones_divide_the_candidates_and_read_one_belief():
    """From one start, two coordinated drones take disjoint parts of the candidates and
    part ways (a responder standing still at its start: both may first watch one fork)."""
    from airsar_marl import parallel_env
    from planners.drone_policy import EpisodeSetup

    sc = make_scenario("building")
    fleet = CoordinatedDrones()
    fleet.reset(EpisodeSetup(sc, ("goal_seeker",), n_drones=2))
    env = parallel_env(scenario=sc, n_drones=2)
    obs, _ = env.reset(seed=0)
    apart = []
    for _ in range(20):
        actions = fleet.act({name: obs[name] for name in ("drone_0", "drone_1")})
        assert all(fleet.parts) and not set(fleet.parts[0]) & set(fleet.parts[1])
        obs, *_ = env.step({**actions, "responder_0": 0})
        apart.append(env.state()[0] != env.state()[1])
    assert sum(apart) >= 5  # they parted
    with pytest.raises(ValueError, match="share='all'"):
        CoordinatedDrones().reset(EpisodeSetup(sc, ("goal_seeker",), n_drones=2,
                                               share="none"))


def test_two_coordinated_drones_find_the_survivor_sooner_than_one():
    """On ``building``, 30 paired episodes: two coordinated watch drones take fewer steps
    than one watch drone, beyond three standard errors of the paired difference."""
    sc = make_scenario("building")
    one = run_episodes(sc, make_policy("watch"), ["goal_seeker"], 30, seed=5)
    two = run_fleet_episodes(sc, CoordinatedDrones("watch"), ["goal_seeker"], 30, seed=5,
                             n_drones=2)
    gain = np.array([a.steps - b.steps for a, b in zip(one, two, strict=True)], dtype=float)
    assert gain.mean() > 3 * gain.std(ddof=1) / np.sqrt(len(gain))
    assert np.mean([r.success for r in two]) >= np.mean([r.success for r in one])


def test_the_informed_control_in_a_fleet_is_told_the_cells():
    """An informed fleet of one plays the lone informed control's episodes, and the cells it
    is told reach its belief (its episodes differ from the lookahead's it plays)."""
    sc = make_scenario("small")
    alone = run_episodes(sc, make_policy("informed"), ["goal_seeker"], 6, seed=2)
    fleet = run_fleet_episodes(sc, IndependentDrones("informed"), ["goal_seeker"], 6, seed=2,
                               n_drones=1)
    assert [r.trajectory for r in fleet] == [r.trajectory for r in alone]
    two = run_fleet_episodes(sc, IndependentDrones("informed"), ["goal_seeker"], 6, seed=2,
                             n_drones=2)
    assert all(r.success for r in two)


def test_fleet_policies_by_name():
    assert isinstance(fleet_from_entry({"name": "coordinated"}), CoordinatedDrones)
    assert fleet_entry("coordinated") == {"name": "coordinated", "drone": {"name": "watch"}}
    assert fleet_entry("partitioned_sweep") == {"name": "partitioned_sweep"}
    assert isinstance(fleet_from_entry({"name": "sweep"}), IndependentDrones)
    with pytest.raises(ValueError, match="no parameter 'drones'"):
        fleet_from_entry({"name": "coordinated", "drones": 2})
    with pytest.raises(ValueError, match="flies its own drones"):
        fleet_entry("partitioned_sweep", "watch")


def test_a_fleet_s_drones_keep_one_hazard_map_read_from_every_drone_s_reach():
    """Coordinated scouts sharing their sightings: after each step every drone's hazard map
    is the map fed every drone's node (each reach that missed a hazard lowers it), and the
    scouts fly apart."""
    from airsar_marl.hazards import default_hazards
    from evaluation.running.episode import Episode
    from planners.beliefs.hazard_map import HazardMap

    sc = make_scenario("building")
    hazards = default_hazards(sc.name)
    sensor = Sensor(range=1, detection_prob=0.7)
    fleet = CoordinatedDrones("scout")
    episode = Episode(sc, fleet, ["goal_seeker"], seed=3, hazards=hazards, sensor=sensor,
                      n_drones=2)
    reference = HazardMap(hazards, sc, sensor)
    drone_0_alone = HazardMap(hazards, sc, sensor)
    def absorb():
        state = episode.state()
        seen = fleet.drones[0].setup.parse(episode.obs["drone_0"]).responders
        reference.observe(state.drones, episode.env.marked, seen)
        drone_0_alone.observe(state.drones[:1], episode.env.marked, seen)
        return state.drones[0] != state.drones[1]

    absorb()
    apart = 0
    while True:
        episode.step()  # the drones decide, move, and absorb what they see
        if episode.done:
            break
        apart += absorb()
        for drone in fleet.drones:
            np.testing.assert_allclose(drone.hazard_map.probabilities, reference.probabilities,
                                       atol=1e-12)
    assert apart >= 5
    assert (reference.probabilities < drone_0_alone.probabilities - 1e-9).any()
