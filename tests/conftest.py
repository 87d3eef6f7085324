"""Shared fixtures. Real public data lives in ../shared/data beside the checkout; tests that need it
skip with a clear reason when it is absent (as on a user's clone)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("PPCLMP_SHARED_DATA", REPO.parent / "shared" / "data"))
SAMPLE_DATA = REPO / "sample_data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"public reference data not found at {SHARED_DATA} (set PPCLMP_SHARED_DATA)")
    return SHARED_DATA
