"""Ctrl-C and SIGTERM end a sweep (on local processes, or serially) or a run promptly, say
what they kept, and leave a store the same command resumes. The hang this guards against was
a race (workers taking the interrupt while reading their task queue, the driver waiting for
them at exit) seen on a busy machine and, every time, in workers compiling their kernels (an
empty numba cache): each case runs beside a process that keeps a core busy, and the cases
interrupt at different points, two of them while the workers compile."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from evaluation import INTERRUPTED_STATUS
from evaluation.results.store import ResultsStore

TRIALS = 80
#: seconds an interrupted sweep may take to exit (its workers are killed, not waited for)
EXIT_S = 20.0
SPEC = {"name": "stopme", "seed": 3, "trials": TRIALS, "scenarios": ["building"],
        "responders": ["goal_seeker"], "policies": [{"name": "pomcp", "simulations": 150}]}


def _rows(path: Path) -> int:
    if not path.exists():  # (connecting would make it)
        return 0
    try:
        with sqlite3.connect(path) as db:
            return db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


@pytest.fixture
def busy_core():
    """A process spinning on one core for the test's length: the hang needed a loaded
    machine."""
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    yield
    spinner.kill()
    spinner.wait()


def _command(kind: str, tmp_path: Path, store: Path) -> tuple[list[str], str]:
    """The command line of ``kind`` and the experiment name it stores its episodes under."""
    if kind == "run":  # airsar run's own options, two workers
        return [sys.executable, "-m", "evaluation", "run", "--scenario", "building",
                "--policy", '{"name": "pomcp", "simulations": 150}', "--episodes",
                str(TRIALS), "--seed", "3", "--workers", "2", "--out", str(store)], "run"
    exp_file = tmp_path / "stopme.yaml"
    exp_file.write_text(yaml.safe_dump(SPEC))
    backend = ["--backend", "serial"] if kind == "serial" else ["--backend", "local",
                                                                 "--workers", "2"]
    return [sys.executable, "-m", "evaluation", "sweep", str(exp_file), "--out", str(store),
            *backend], "stopme"


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "signum", "after_rows", "cold"), [
    ("local", signal.SIGINT, 0, True), ("local", signal.SIGTERM, 0, True),
    ("local", signal.SIGINT, 0, False), ("local", signal.SIGINT, 1, False),
    ("local", signal.SIGINT, 3, False), ("local", signal.SIGINT, 10, False),
    ("local", signal.SIGINT, 25, False), ("local", signal.SIGTERM, 8, False),
    ("serial", signal.SIGINT, 3, False), ("run", signal.SIGINT, 3, False)])
def test_an_interrupted_run_exits_promptly_and_resumes(tmp_path, busy_core, kind, signum,
                                                       after_rows, cold):
    store = tmp_path / "stopme.sqlite"
    command, name = _command(kind, tmp_path, store)
    # a session of its own: the signal goes to the whole group, as a terminal's Ctrl-C does
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")} if cold else None
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, env=env)
    deadline = time.time() + 120
    while (_rows(store) < after_rows or (after_rows == 0 and not store.exists())) and \
            time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    if after_rows == 0:  # the store is open: interrupt the workers' warm-up (or compiling)
        time.sleep(1.0)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signum)
    sent = time.time()
    try:
        _, err = proc.communicate(timeout=EXIT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the sweep did not exit within {EXIT_S:g} s of {signum.name}")
    assert time.time() - sent < EXIT_S
    kept = _rows(store)
    if proc.returncode == 0:  # (it may just have finished)
        assert kept == TRIALS
    else:
        assert proc.returncode == INTERRUPTED_STATUS, err
        assert f"interrupted: {kept} of {TRIALS} episodes of {name} finished" in err, err
        assert "the same command resumes" in err
        assert "Traceback" not in err
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    if 0 < kept < TRIALS:
        assert f"{kept} of {TRIALS} episodes already in" in done.stderr
    with ResultsStore(store) as resumed:
        frame = resumed.frame(include_errors=True)
    assert len(frame) == TRIALS and frame["trial"].is_unique
    assert (frame["status"] == "ok").all()
