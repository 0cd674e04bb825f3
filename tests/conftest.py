"""Shared fixtures: where the real ALFRED copy is (tests that need it skip where it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ALFRED = Path(os.environ.get("MTRACK_ALFRED", REPO.parent / "shared" / "alfred"))

os.environ.setdefault("MTRACK_PROGRESS", "0")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("NLTK_DATA", str(REPO / ".nltk_data"))


@pytest.fixture(scope="session")
def alfred_root() -> Path:
    """The real ALFRED json_2.1.0 copy (../shared/alfred), or skip with the reason."""
    if not (ALFRED / "json_2.1.0").is_dir():
        pytest.skip(f"real ALFRED data not found at {ALFRED} (set MTRACK_ALFRED to point at a copy)")
    return ALFRED
