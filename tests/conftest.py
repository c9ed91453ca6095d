from __future__ import annotations

from pathlib import Path

import pytest

from shared_data import MAPS_DIR, MISSING


@pytest.fixture
def maps_dir() -> Path:
    if not MAPS_DIR.is_dir():
        pytest.skip(MISSING)
    return MAPS_DIR
