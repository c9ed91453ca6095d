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
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import airsar_marl
from evaluation.results.store import ResultsStore
from evaluation.running.tasks import play_task, simulation_count, warm_up
from evaluation.specification.experiment import EpisodeTask, Experiment

BACKENDS = ("serial", "local", "ray")


def run_task(task: EpisodeTask) -> dict[str, Any]:
    """Play one episode; never raises: a failure becomes an error row with the traceback.
    A configuration is warmed up before its first episode in a process (:func:`warm_up`), so
    no episode's planning time includes compiling the kernels."""
    row: dict[str, Any] = {"experiment": task.experiment, "config_hash": task.config_hash,
                           "trial": task.trial, "config": task.config, "seed": task.seed,
                           "version": airsar_marl.__version__}
    try:
        warm_up(task.config)
        result = play_task(task)
        sims = simulation_count(result.played or task.config["policy"])
        row.update(status="ok", success=result.success, steps=result.steps, robs=result.robs,
                   harms=result.harms if "hazards" in task.config else None,
                   total_reward=result.total_reward, plan_ms_per_step=result.plan_ms_per_step,
                   sims_per_s=(sims / result.plan_ms_per_step * 1000
                               if sims and result.plan_ms_per_step > 0 else None),
                   trajectory=[list(s) for s in result.trajectory], played=result.played,
                   replay=result.replay)
    except Exception:
        row.update(status="error", error=traceback.format_exc())
    return row


def run_experiment(experiment: Experiment, store: ResultsStore, backend: str = "local",
                   workers: int | None = None, address: str | None = None,
                   on_result: Callable[[dict[str, Any]], None] | None = None) -> dict[str, int]:
    """Run every episode of ``experiment`` not yet in ``store``; returns counts of what this
    call ran (:func:`run_tasks` of its tasks)."""
    return run_tasks(experiment.tasks(), store, backend, workers, address, on_result)


def run_tasks(tasks: Sequence[EpisodeTask], store: ResultsStore, backend: str = "local",
              workers: int | None = None, address: str | None = None,
              on_result: Callable[[dict[str, Any]], None] | None = None) -> dict[str, int]:
    """Run every one of ``tasks`` not yet in ``store``; returns counts of what this call ran.

    ``backend``: ``serial``, ``local`` (processes, ``workers`` of them; default one per core)
    or ``ray`` (an existing cluster at ``address``, or a local Ray with ``workers`` CPUs).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    done = {id(t) for t in finished_tasks(tasks, store)}
    todo = [t for t in tasks if id(t) not in done]
    counts = {"ok": 0, "error": 0, "skipped": len(tasks) - len(todo)}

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


def finished_tasks(tasks: Sequence[EpisodeTask], store: ResultsStore) -> list[EpisodeTask]:
    """Those of ``tasks`` whose episode ``store`` holds, finished without error."""
    done = {(name, *key) for name in {t.experiment for t in tasks}
            for key in store.finished(name)}
    return [t for t in tasks if (t.experiment, t.config_hash, t.trial) in done]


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
    refs: dict[Any, EpisodeTask] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
        attempts = {(t.config_hash, t.trial): 1 for t in tasks}
        refs.update({remote.remote(t): t for t in tasks})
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
    except BaseException:  # an interrupt: what is still running on the cluster is cancelled
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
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
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                   initializer=_worker_start, initargs=(os.getpid(),))
        try:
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
        except BaseException:  # an interrupt (Ctrl-C, SIGTERM) or a failing store
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End ``pool`` at once: its workers killed, its queued episodes dropped. Waiting for a
    pool whose workers are mid-episode (or that were interrupted while taking a task) can
    hang the interpreter's exit for good; the finished episodes are in the store already."""
    # (the pool's processes and manager thread have no public handle: CPython's attributes)
    processes = list((pool._processes or {}).values())
    manager = pool._executor_manager_thread
    for process in processes:
        process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=5)
    if manager is not None:  # it sees the workers gone and closes the pool's pipes: let it
        manager.join(timeout=5)  # finish, or the interpreter's exit may write to one it closes


_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _worker_start(parent: int) -> None:
    """Worker initialiser: interrupts are the driver's to handle (a Ctrl-C reaches the whole
    process group; a worker that takes it while reading its task queue can leave the queue's
    lock held), and the worker exits with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _exit_with_parent(parent)


def _exit_with_parent(parent: int) -> None:
    """The worker exits when the driver does, even a driver killed by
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
