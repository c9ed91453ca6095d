"""Start ``airsar play`` as a real server on a free port, for the protocol and browser tests;
they skip with the reason where the web extra (or a browser) is missing."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

AIRSAR = [sys.executable, "-c", "from evaluation.cli import main; main()"]


def need_web_extra() -> None:
    for module in ("starlette", "uvicorn", "websockets"):
        pytest.importorskip(module, reason=f"the play extra is not installed ({module} "
                                           "missing): pip install -e '.[play]'")


@contextlib.contextmanager
def play_server(store: Path, *args: str, timeout_s: float = 240.0) -> Iterator[str]:
    """``airsar play --port 0 --no-browser --out STORE ARGS``; yields its address and stops
    it with Ctrl-C (SIGINT) at the end, as a person would. The server checks its drone before
    it serves, so on a clean checkout it first compiles the planner's kernels: measured 58 s
    on 2 cores for POMCP on building (4 s once they are cached), hence the generous wait."""
    need_web_extra()
    log = store.with_suffix(".log")
    with open(log, "w") as out:
        proc = subprocess.Popen([*AIRSAR, "play", "--port", "0", "--no-browser", "--out",
                                 str(store), *args], stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        url = None
        deadline = time.monotonic() + timeout_s
        while url is None:
            text = log.read_text()
            found = re.search(r"serving (http://\S+/)", text)
            if found:
                url = found.group(1)
            elif proc.poll() is not None:
                raise AssertionError(f"airsar play exited ({proc.returncode}):\n{text}")
            elif time.monotonic() > deadline:
                raise AssertionError(f"airsar play printed no address:\n{text}")
            else:
                time.sleep(0.05)
        yield url
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert "Traceback" not in text, text


def socket_url(url: str) -> str:
    return url.replace("http://", "ws://") + "ws"


def recv(ws, kind: str | None = None, timeout: float = 30.0) -> dict:
    """The next message (of ``kind``, skipping others when given)."""
    while True:
        message = json.loads(ws.recv(timeout=timeout))
        if kind is None or message["type"] == kind:
            return message


def chromium() -> tuple[str, str]:
    """Paths of Chromium and its driver, or skip (in CI, where .ci/run installs them: fail)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if browser is None or driver is None:
        missing = ("no headless browser: install Debian's chromium and chromium-driver "
                   "(.ci/run does)")
        if os.environ.get("CI"):
            pytest.fail(missing)
        pytest.skip(missing)
    pytest.importorskip("selenium", reason="selenium is not installed: pip install -e "
                                           "'.[dev]'")
    return browser, driver
