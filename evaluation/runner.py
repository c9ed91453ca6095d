"""Running an experiment's episodes: serially or on local processes, each finished episode
written to the store at once, failures recorded and retried once.

Each episode's seed comes from its key, so the results are the same whatever the backend and
the number of workers. Only the driver (this process) writes to the store.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import airsar_marl
from airsar_marl import SearchRescueEnv
from evaluation.episode import (
    HUMAN_POLICY,
    EpisodeResult,
    human_agents,
    recorded_actions,
    run_episode,
)
from evaluation.experiment import EpisodeTask, Experiment, load_scenario
from evaluation.store import ResultsStore
from evaluation.warmup import warm_up
from planners.drone_policy import DronePolicy
from planners.policies.registry import make_policy
from planners.pomcp.config import POMCPConfig

BACKENDS = ("serial", "local", "ray")


def config_policy(config: Mapping[str, Any]) -> DronePolicy | None:
    """The drone policy a configuration names (None where a person flies the drone)."""
    entry = config["policy"]
    if entry == HUMAN_POLICY:
        return None
    return make_policy(entry["name"], **{k: v for k, v in entry.items() if k != "name"})


def episode_options(config: Mapping[str, Any]) -> dict[str, Any]:
    """A configuration's options of :class:`evaluation.episode.Episode` and
    :func:`evaluation.episode.run_episode`, besides the scenario, policy and responders."""
    return {"assumed_models": config["assumed"], "sensor_range": config["sensor_range"],
            "detection_prob": config["detection_prob"], "max_steps": config["max_steps"]}


def simulation_count(entry: Mapping[str, Any]) -> int | None:
    """The simulations per step a policy entry runs: POMCP's count (its default where the
    entry is silent); None for a time budget or another policy."""
    if entry["name"] != "pomcp" or entry.get("time_budget_ms") is not None:
        return None
    return int(entry.get("simulations", POMCPConfig().simulations))


def play_task(task: EpisodeTask,
              on_step: Callable[[SearchRescueEnv, DronePolicy | None], None] | None = None,
              recorded: Sequence[Sequence[int]] | None = None) -> EpisodeResult:
    """Play the episode a task names, as its configuration says (``on_step`` as in
    :func:`evaluation.episode.run_episode`). An episode a person played needs its stored
    trajectory (``recorded``): the person's moves are read off it."""
    config = task.config
    scenario = load_scenario(config["scenario"])
    policy = config_policy(config)
    humans = human_agents(config["responders"], policy)
    human_actions = None
    if humans:
        if recorded is None:
            raise ValueError(f"episode {task.experiment}:{task.config_hash}:{task.trial} was "
                             "played by a person: give its stored trajectory")
        human_actions = recorded_actions(scenario, recorded, humans)
    return run_episode(scenario, policy, config["responders"], seed=task.seed,
                       on_step=on_step, human_actions=human_actions, **episode_options(config))


def run_task(task: EpisodeTask) -> dict[str, Any]:
    """Play one episode; never raises: a failure becomes an error row with the traceback.
    The kernels are compiled before the first episode a process plays (:func:`warm_up`), so
    no episode's planning time includes compiling them."""
    row: dict[str, Any] = {"experiment": task.experiment, "config_hash": task.config_hash,
                           "trial": task.trial, "config": task.config, "seed": task.seed,
                           "version": airsar_marl.__version__}
    try:
        warm_up()
        result = play_task(task)
        sims = simulation_count(result.played or task.config["policy"])
        row.update(status="ok", success=result.success, steps=result.steps, robs=result.robs,
                   total_reward=result.total_reward, plan_ms_per_step=result.plan_ms_per_step,
                   sims_per_s=(sims / result.plan_ms_per_step * 1000
                               if sims and result.plan_ms_per_step > 0 else None),
                   trajectory=[list(s) for s in result.trajectory], played=result.played)
    except Exception:
        row.update(status="error", error=traceback.format_exc())
    return row


def run_experiment(experiment: Experiment, store: ResultsStore, backend: str = "local",
                   workers: int | None = None, address: str | None = None,
                   on_result: Callable[[dict[str, Any]], None] | None = None) -> dict[str, int]:
    """Run every episode not yet in ``store``; returns counts of what this call ran.

    ``backend``: ``serial``, ``local`` (processes, ``workers`` of them; default one per core)
    or ``ray`` (an existing cluster at ``address``, or a local Ray with ``workers`` CPUs).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    done = store.finished(experiment.spec.name)
    todo = [t for t in experiment.tasks() if (t.config_hash, t.trial) not in done]
    counts = {"ok": 0, "error": 0, "skipped": len(experiment.tasks()) - len(todo)}

    def record(row: dict[str, Any]) -> None:
        store.write(row)
        counts[row["status"]] += 1
        if on_result is not None:
            on_result(row)

    if backend == "serial" or not todo:
        for task in todo:
            row = run_task(task)
            if row["status"] == "error":  # retried once
                row = {**run_task(task), "attempts": 2}
            record(row)
        return counts
    if backend == "ray":
        _run_ray(todo, workers, address, record)
    else:
        _run_local(todo, workers or multiprocessing.cpu_count(), record)
    return counts


def _error_row(task: EpisodeTask, message: str) -> dict[str, Any]:
    return {"experiment": task.experiment, "config_hash": task.config_hash,
            "trial": task.trial, "config": task.config, "seed": task.seed,
            "version": airsar_marl.__version__, "status": "error", "error": message}


def _run_ray(tasks: list[EpisodeTask], workers: int | None, address: str | None,
             record: Callable[[dict[str, Any]], None]) -> None:
    """Run ``tasks`` as Ray tasks; the driver still writes every row."""
    try:
        import ray
    except ImportError:
        raise ValueError("the ray backend needs Ray: pip install 'airsar-marl[ray]'") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else workers,
                 include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
        attempts = {(t.config_hash, t.trial): 1 for t in tasks}
        refs = {remote.remote(t): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                task = refs.pop(ref)
                key = (task.config_hash, task.trial)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as exc:  # the worker died
                    row = _error_row(task, f"the Ray worker failed: {exc}")
                if row["status"] == "error" and attempts[key] < 2:
                    attempts[key] += 1
                    refs[remote.remote(task)] = task
                    continue
                record({**row, "attempts": attempts[key]})
    finally:
        if started:
            ray.shutdown()


def _run_local(tasks: list[EpisodeTask], workers: int,
               record: Callable[[dict[str, Any]], None]) -> None:
    """Run ``tasks`` on a process pool; an episode that raises, or whose worker dies, is
    retried once and then recorded as an error."""
    attempts = {(t.config_hash, t.trial): 0 for t in tasks}
    pending = list(tasks)
    # fork (where there is one) starts workers with the compiled kernels already loaded; the
    # workers never touch the store's connection, which only the driver uses
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    while pending:
        with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                 initializer=_exit_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures: dict[Future, EpisodeTask] = {}
            queue = list(pending)
            pending = []
            broken = False
            while queue or futures:
                while queue and len(futures) < 2 * workers and not broken:
                    task = queue.pop(0)
                    attempts[(task.config_hash, task.trial)] += 1
                    futures[pool.submit(run_task, task)] = task
                if not futures:
                    break
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in finished:
                    task = futures.pop(future)
                    key = (task.config_hash, task.trial)
                    try:
                        row = future.result()
                    except BrokenProcessPool:
                        broken = True
                        row = _error_row(task, "the worker process died (BrokenProcessPool)")
                    if row["status"] == "error" and attempts[key] < 2:
                        (pending if broken else queue).append(task)
                        continue
                    record({**row, "attempts": attempts[key]})
                if broken:
                    pending += queue
                    queue = []


_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _exit_with_parent(parent: int) -> None:
    """Worker initialiser: the worker exits when the driver does, even a driver killed by
    SIGKILL, which gives it no chance to shut its pool down (the workers would otherwise wait
    on their task queue forever). Linux delivers SIGKILL to the worker the moment its parent
    dies; elsewhere, and as a fallback, a daemon thread watches the parent process id."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watcher below still works
            pass
    if os.getppid() != parent:  # the driver died before the line above took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="airsar-parent-watch",
                     daemon=True).start()


def _watch_parent(parent: int, period_s: float = 0.5) -> None:
    while os.getppid() == parent:
        time.sleep(period_s)
    os._exit(1)
