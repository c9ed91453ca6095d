"""Playing the episode a stored configuration names: its drone policy, its options, and the
one-off costs paid before any of its episodes is timed.

The numba kernels are compiled on first call (about 20 s on a fresh install, about 1 s from
numba's cache), and some policies build per-process caches on their first decision (the
optimal drone solves its world). Without a warm-up the first episode a process plays carries
that cost in its planning time, whichever configuration it is, and tables comparing
configurations compare compile times. :func:`warm_up` plays a configuration for a couple of
steps, untimed and discarded, once per process; the runner calls it before a configuration's
first timed episode in each process (each local worker and Ray worker included).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from airsar_marl import SearchRescueEnv
from airsar_marl.hazards import parse_hazards
from evaluation.running.episode import (
    HUMAN_POLICY,
    EpisodeResult,
    human_agents,
    recorded_actions,
    run_episode,
)
from evaluation.specification.experiment import EpisodeTask, config_hash, config_sensor
from evaluation.specification.scenarios import load_scenario
from planners.drone_policy import DronePolicy
from planners.fleet import FleetPolicy, fleet_from_entry, is_fleet_entry
from planners.policies.registry import policy_config, policy_from_entry


def config_policy(config: Mapping[str, Any]) -> DronePolicy | FleetPolicy | None:
    """The drone policy a configuration names, or the fleet policy of a fleet's (None where
    a person flies the drone)."""
    entry = config["policy"]
    if entry == HUMAN_POLICY:
        return None
    return fleet_from_entry(entry) if is_fleet_config(config) else policy_from_entry(entry)


def episode_options(config: Mapping[str, Any]) -> dict[str, Any]:
    """A configuration's options of :class:`evaluation.running.episode.Episode` and
    :func:`evaluation.running.episode.run_episode`, besides the scenario, policy and responders."""
    fleet = {"n_drones": config["drones"], "share": config["share"]} \
        if is_fleet_config(config) else {}
    if fleet and config.get("play", {}).get("role") == "drone":
        fleet["person_drone"] = True  # a person flew drone_0 beside the fleet
    return {"assumed_models": config["assumed"],
            "sensor": config_sensor(config),
            "max_steps": config["max_steps"],
            "hazards": parse_hazards(config.get("hazards")), **fleet}


def simulation_count(entry: Mapping[str, Any]) -> int | None:
    """The simulations per step a policy entry runs, as its parameters say (its policy's
    default where the entry is silent); None for a policy that runs none, or a clock, and
    for a fleet."""
    if is_fleet_entry(entry):
        return None
    return policy_config(entry).simulations_per_step()


def is_fleet_config(config: Mapping[str, Any]) -> bool:
    """Whether a configuration is flown by a fleet (``drones`` and ``share`` say it)."""
    return "drones" in config


def play_task(task: EpisodeTask,
              on_step: Callable[[SearchRescueEnv, DronePolicy | None], None] | None = None,
              recorded: Sequence[Sequence[int]] | None = None) -> EpisodeResult:
    """Play the episode a task names, as its configuration says (``on_step`` as in
    :func:`evaluation.running.episode.run_episode`). An episode a person played needs its stored
    trajectory (``recorded``): the person's moves are read off it."""
    config = task.config
    options = episode_options(config)
    scenario = load_scenario(config["scenario"])
    policy = config_policy(config)
    if policy is not None:
        policy.replay_with(task.replay)
    humans = human_agents(config["responders"], policy, options.get("person_drone", False))
    human_actions = None
    if humans:
        if recorded is None:
            raise ValueError(f"episode {task.experiment}:{task.config_hash}:{task.trial} was "
                             "played by a person: give its stored trajectory")
        human_actions = recorded_actions(scenario, recorded, humans,
                                         options.get("n_drones", 1))
    return run_episode(scenario, policy, config["responders"], seed=task.seed,
                       on_step=on_step, human_actions=human_actions, **options)


#: steps of the discarded episode: the first decision compiles what the search needs, the
#: second the belief update and a reused tree
WARM_UP_STEPS = 2
#: the configurations warmed up in this process, with the seconds each took
_WARMED: dict[str, float] = {}


def warm_up(config: Mapping[str, Any]) -> float:
    """Play ``config`` (a stored episode configuration) for :data:`WARM_UP_STEPS` steps in
    this process, once; returns the seconds it took (0 when it was already warm here)."""
    key = config_hash(config)
    if key in _WARMED:
        return 0.0
    start = time.perf_counter()
    options = {**episode_options(config), "max_steps": WARM_UP_STEPS}
    run_episode(load_scenario(config["scenario"]), config_policy(config),
                config["responders"], seed=0, **options)
    _WARMED[key] = time.perf_counter() - start
    return _WARMED[key]
