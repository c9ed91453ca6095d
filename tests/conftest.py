"""Shared fixtures: where the third-party benchmark maps live (``../shared/maps`` beside the
checkout, or ``$AIRSAR_MAPS``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MAPS_DIR = Path(os.environ.get("AIRSAR_MAPS", REPO.parent / "shared" / "maps"))


def shared_maps() -> list[Path]:
    return sorted(MAPS_DIR.rglob("*.map")) if MAPS_DIR.is_dir() else []


@pytest.fixture
def maps_dir() -> Path:
    if not MAPS_DIR.is_dir():
        pytest.skip(f"benchmark maps not found at {MAPS_DIR} (set AIRSAR_MAPS to their folder)")
    return MAPS_DIR
