"""The documentation site (``pip install -e '.[docs]'``, which ``[dev]`` includes) builds
strictly: every page in the navigation, every link between pages, every API page rendered from
the docstrings, and the command-line reference generated from the commands themselves."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from shared_data import REPO


@pytest.mark.slow
def test_the_docs_build_strictly(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d",
                           str(site)], cwd=REPO, capture_output=True, text=True,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stdout + done.stderr
    cli = (site / "cli" / "index.html").read_text()
    assert "airsar run" in cli and "--sims" in cli  # generated from the commands
    api = (site / "reference" / "planners" / "index.html").read_text()
    assert "POMCPConfig" in api and "DelegatingPolicy" in api
