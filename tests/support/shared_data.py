"""Where the third-party benchmark maps live: ``../shared/maps`` beside the checkout, or
``$AIRSAR_MAPS``. Tests that need them skip with this reason where they are absent."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MAPS_DIR = Path(os.environ.get("AIRSAR_MAPS", REPO.parent / "shared" / "maps"))
MISSING = f"benchmark maps not found at {MAPS_DIR} (set AIRSAR_MAPS to their folder)"


def shared_maps() -> list[Path]:
    return sorted(MAPS_DIR.rglob("*.map")) if MAPS_DIR.is_dir() else []
