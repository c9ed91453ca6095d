"""One drone-vs-responders episode, run serially, with the metrics the paper reports."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from airsar_marl import DRONE, Scenario, SearchRescueEnv, responder_name
from planners.drone_policy import DronePolicy, EpisodeSetup
from responders import ResponderModel, ResponderPolicy, from_config


@dataclass(frozen=True)
class EpisodeResult:
    """Metrics of one episode.

    Attributes:
        success: the drone reached the target within the step limit.
        steps: steps taken (the step limit when it failed).
        robs: steps on which the drone saw a responder before finding the target (RObs).
        total_reward: the drone's summed reward.
        trajectory: the environment state (node indices) after reset and after every step.
        step_ms: wall-clock time of the policy's ``act`` at every step.
    """

    seed: int
    success: bool
    steps: int
    robs: int
    total_reward: float
    trajectory: tuple[tuple[int, ...], ...]
    step_ms: tuple[float, ...]

    @property
    def plan_ms_per_step(self) -> float:
        """Mean wall-clock time of the policy's ``act``."""
        return sum(self.step_ms) / max(len(self.step_ms), 1)


def episode_seed(master_seed: int, episode: int) -> int:
    """Episode ``episode``'s seed under master seed ``master_seed``: the one derivation of
    ``airsar run``, sweeps and :func:`run_episodes` (from these two numbers only, so results
    do not depend on the order or place episodes run in, nor on the policy)."""
    seq = np.random.SeedSequence(master_seed, spawn_key=(episode,))
    return int(seq.generate_state(1, np.uint32)[0])


def _split(seed: int) -> tuple[int, int, int]:
    """Independent seeds for the environment, the responders and the drone policy."""
    return tuple(int(s.generate_state(1, np.uint32)[0])
                 for s in np.random.SeedSequence(seed).spawn(3))


def run_episode(scenario: Scenario, policy: DronePolicy,
                responder_models: Sequence[ResponderModel | str | dict], *, seed: int,
                assumed_models: Sequence[ResponderModel | str | dict] | None = None,
                sensor_range: int = 0, detection_prob: float = 1.0,
                max_steps: int | None = None,
                on_step: Callable[[SearchRescueEnv, DronePolicy], None] | None = None
                ) -> EpisodeResult:
    """Play one episode: responders act by ``responder_models``; the drone by ``policy``,
    which assumes ``assumed_models`` (default: the true ones). ``on_step(env, policy)`` is
    called after the reset and after every step (replays render frames there)."""
    models = [from_config(m) for m in responder_models]
    assumed = tuple(models if assumed_models is None else
                    [from_config(m) for m in assumed_models])
    if len(assumed) != len(models):
        raise ValueError(f"{len(assumed)} assumed models for {len(models)} responders")
    env = SearchRescueEnv(scenario=scenario, n_responders=len(models), max_cycles=max_steps,
                          sensor_range=sensor_range, detection_prob=detection_prob)
    env_seed, responder_seed, policy_seed = _split(seed)
    obs, _ = env.reset(seed=env_seed)
    true_target = env.tables.nodes[int(env.state()[1 + len(models)])]
    rng = np.random.default_rng(responder_seed)
    teammates = [ResponderPolicy(m, scenario) for m in models]
    for r, mate in enumerate(teammates):
        mate.reset(obs[responder_name(r)], rng)
    policy.reset(EpisodeSetup(scenario, assumed, sensor_range, detection_prob, policy_seed,
                              true_target if policy.needs_true_target else None,
                              max_steps=env.max_cycles))
    trajectory = [tuple(int(x) for x in env.state())]
    robs, reward, success = 0, 0.0, False
    step_ms: list[float] = []
    if on_step is not None:
        on_step(env, policy)
    while env.agents:
        start = time.perf_counter()
        action = policy.act(obs[DRONE])
        step_ms.append((time.perf_counter() - start) * 1000)
        actions = {DRONE: action}
        for r, mate in enumerate(teammates):
            actions[responder_name(r)] = mate.act(obs[responder_name(r)], rng)
        obs, rewards, terms, _, infos = env.step(actions)
        reward += rewards[DRONE]
        success = terms[DRONE]
        trajectory.append(tuple(int(x) for x in env.state()))
        if on_step is not None:
            if env.agents:  # bring the belief up to date with this step's observation
                policy.observe(obs[DRONE])
            on_step(env, policy)
        if not success and any(v is not None for k, v in infos[DRONE]["sightings"].items()
                               if k != "target"):
            robs += 1
    return EpisodeResult(seed, bool(success), env.steps, robs, reward, tuple(trajectory),
                         tuple(step_ms))


def run_episodes(scenario: Scenario, policy: DronePolicy,
                 responder_models: Sequence[ResponderModel | str | dict], episodes: int, *,
                 seed: int = 0, **options: object) -> list[EpisodeResult]:
    """Episodes ``0..episodes-1`` under master seed ``seed``: the episodes ``airsar run
    --seed SEED --episodes N`` (and a sweep's trials) give every policy on the same world.
    ``options`` are :func:`run_episode`'s."""
    return [run_episode(scenario, policy, responder_models, seed=episode_seed(seed, e),
                        **options) for e in range(episodes)]
