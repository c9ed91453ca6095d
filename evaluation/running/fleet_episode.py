"""A fleet's episodes: several drones beside the responders, flown by a fleet policy. They
are :func:`evaluation.running.episode.run_episode`'s, the world and the responders meeting
the random numbers a lone drone's episode does, so a fleet of one plays its episode."""

from __future__ import annotations

from collections.abc import Sequence

from evaluation.running.episode import EpisodeResult, run_episode, run_episodes
from planners.fleet import FleetPolicy
from responders import ResponderModel


def run_fleet_episode(scenario, fleet: FleetPolicy,
                      responder_models: Sequence[ResponderModel | str | dict], *, seed: int,
                      n_drones: int = 1, share: str = "all", **options: object
                      ) -> EpisodeResult:
    """One episode of ``n_drones`` drones flown by ``fleet`` (sharing ``share``); the other
    ``options`` are :func:`~evaluation.running.episode.run_episode`'s. ``step_ms`` is the
    fleet's time a step, every drone's belief update and decision; RObs counts the steps on
    which a drone saw a responder."""
    return run_episode(scenario, fleet, responder_models, seed=seed, n_drones=n_drones,
                       share=share, **options)


def run_fleet_episodes(scenario, fleet: FleetPolicy,
                       responder_models: Sequence[ResponderModel | str | dict], episodes: int,
                       *, seed: int = 0, **options: object) -> list[EpisodeResult]:
    """Episodes ``0..episodes-1`` under master seed ``seed``, as
    :func:`evaluation.running.episode.run_episodes` plays a lone drone's;
    ``options`` are :func:`run_fleet_episode`'s."""
    return run_episodes(scenario, fleet, responder_models, episodes, seed=seed, **options)
