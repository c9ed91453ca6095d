from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

from shared_data import MAPS_DIR, MISSING

# every run draws the same hypothesis cases (a failure is one anyone can re-run, and a run
# takes the time CI measured); HYPOTHESIS_PROFILE=explore draws new ones each run
settings.register_profile("fixed", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))


@pytest.fixture
def maps_dir() -> Path:
    if not MAPS_DIR.is_dir():
        pytest.skip(MISSING)
    return MAPS_DIR
