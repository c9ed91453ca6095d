from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from shared_data import MAPS_DIR, MISSING

# CI draws the same hypothesis cases on every run (a failure there is one anyone can re-run);
# HYPOTHESIS_PROFILE=explore draws new ones each run, as the default does
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI")
                                     else "default"))


@pytest.fixture
def maps_dir() -> Path:
    if not MAPS_DIR.is_dir():
        pytest.skip(MISSING)
    return MAPS_DIR
