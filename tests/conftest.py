"""Shared fixtures. Real public data lives in ../shared/data beside the checkout; tests that need it
skip with a clear reason when it is absent (as on a user's clone).

Tiers: tests marked ``slow`` (pyproject.toml) are the full engine comparison, subprocess and
process-pool runs, fuzzing, the end-to-end `ppclmp run` and the optimizer; ``pytest -m "not slow"``
skips them for a quick local run, the plain ``pytest`` (CI) runs everything. A module marked slow
as a whole (``pytestmark = pytest.mark.slow``) is then not even imported, so its imports (Dask,
hypothesis, OpenCV) cost nothing."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("PPCLMP_SHARED_DATA", REPO.parent / "shared" / "data"))
SAMPLE_DATA = REPO / "sample_data"
_WHOLE_MODULE_SLOW = "\npytestmark = pytest.mark.slow"


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    """Under ``-m "not slow"``, skip importing test modules that are slow as a whole."""
    if collection_path.suffix != ".py" or " ".join(config.getoption("markexpr", "").split()) != "not slow":
        return None
    try:
        return _WHOLE_MODULE_SLOW in collection_path.read_text(encoding="utf-8") or None
    except OSError:
        return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"public reference data not found at {SHARED_DATA} (set PPCLMP_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def cycle():
    """The default walking cycle (male, 1.70 m, 88 kg, `WALKING_IC_DEG`) on the reference path,
    simulated once per session for the model, kinematics and walking tests."""
    from model import WALKING_IC_DEG, InitialConditions, Subject, simulate_cycle

    return simulate_cycle(Subject("male", 1.70, 88.0), InitialConditions(*WALKING_IC_DEG))
