"""One episode of a fleet of drones beside the responders: the fleet's policy decides every
drone's move; the world and the responders meet the random numbers a lone drone's episode
does, so a fleet of one plays its episode."""

from __future__ import annotations

import time
from collections.abc import Sequence

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor, WorldState, drone_name
from airsar_marl.hazards import Hazards
from evaluation.running.episode import EpisodeResult
from evaluation.specification.seeds import episode_seed
from planners.drone_policy import EpisodeSetup
from planners.fleet import FleetPolicy
from responders import ResponderModel, TeamEpisode, from_config


def run_fleet_episode(scenario: Scenario, fleet: FleetPolicy,
                      responder_models: Sequence[ResponderModel | str | dict], *, seed: int,
                      n_drones: int = 1, share: str = "all",
                      assumed_models: Sequence[ResponderModel | str | dict] | None = None,
                      sensor: Sensor = DEFAULT_SENSOR, max_steps: int | None = None,
                      hazards: Hazards | None = None) -> EpisodeResult:
    """Play one episode of ``n_drones`` drones flown by ``fleet`` (sharing ``share``), the
    responders acting by ``responder_models``; the drones assume ``assumed_models`` (default:
    the true ones). ``step_ms`` is the fleet's time a step, every drone's decision; RObs
    counts the steps on which a drone saw a responder."""
    models = [from_config(m) for m in responder_models]
    assumed = tuple(models if assumed_models is None else
                    [from_config(m) for m in assumed_models])
    core = TeamEpisode(scenario, models, sensor=sensor, max_cycles=max_steps, hazards=hazards,
                       n_drones=n_drones, share=share)
    core.reset(seed)
    env = core.env
    true_target = env.tables.nodes[WorldState.decode(env.state(), n_drones).target]
    fleet.reset(EpisodeSetup(scenario, assumed, sensor, core.drone_seed, true_target,
                             max_steps=env.max_cycles, hazards=env.hazards, n_drones=n_drones,
                             share=share))
    names = [drone_name(k) for k in range(n_drones)]
    trajectory = [tuple(int(x) for x in env.state())]
    step_ms: list[float] = []
    robs, reward, success = 0, 0.0, False
    while not core.done:
        if fleet.needs_responder_cells:  # the informed control's privileged channel
            fleet.tell(WorldState.decode(env.state(), n_drones).responders)
        start = time.perf_counter()
        actions = fleet.act({name: core.obs[name] for name in names})
        step_ms.append((time.perf_counter() - start) * 1000)
        rewards, terms, _, infos = core.step(actions)
        reward += rewards[names[0]]
        success = bool(terms[names[0]])
        trajectory.append(tuple(int(x) for x in env.state()))
        if not success and any(v is not None for name in names
                               for k, v in infos[name]["sightings"].items()
                               if k != "target" and not k.startswith("drone_")):
            robs += 1
    return EpisodeResult(seed, success, env.steps, robs, reward, tuple(trajectory),
                         tuple(step_ms), harms=len(env.harms),
                         harm_steps=tuple(s for s, _, _ in env.harms))


def run_fleet_episodes(scenario: Scenario, fleet: FleetPolicy,
                       responder_models: Sequence[ResponderModel | str | dict], episodes: int,
                       *, seed: int = 0, **options: object) -> list[EpisodeResult]:
    """Episodes ``0..episodes-1`` under master seed ``seed``, as
    :func:`evaluation.running.episode.run_episodes` plays a lone drone's;
    ``options`` are :func:`run_fleet_episode`'s."""
    return [run_fleet_episode(scenario, fleet, responder_models, seed=episode_seed(seed, e),
                              **options) for e in range(episodes)]
