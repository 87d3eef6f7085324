"""Shared fixtures. Real public data lives in ../shared/data beside the checkout; tests that need it
skip with a clear reason when it is absent (as on a user's clone).

Tiers: tests marked ``slow`` (pyproject.toml) are the full engine comparison and whatever compiles
the engine, subprocess and process-pool runs, fuzzing, the end-to-end `ppclmp run` and the
optimizer (modules marked as a whole, plus `SLOW_TESTS` below); ``pytest -m "not slow"`` skips them
for a quick local run, the plain ``pytest`` (CI) runs everything (docs/architecture.md, "Tests in tiers"). A module marked slow
as a whole (``pytestmark = pytest.mark.slow``) is then not even imported, so its imports (Dask,
hypothesis, OpenCV) cost nothing."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    """A test run started in the background of a non-interactive shell (``cmd &``, nohup) inherits
    SIGINT *ignored*, and so does every subprocess it starts: the Ctrl-C tests (test_cli_trust,
    test_batch) would then test the launching shell, not the code. Restore Python's own handler;
    a handler (unlike SIG_IGN) is reset to the default at exec, so subprocesses get it too."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)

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


# The slow tier, test by test (a module slow as a whole says ``pytestmark = pytest.mark.slow`` itself).
# Listed here rather than decorated in each file, with what makes each slow: warm seconds measured on
# this 2-core machine at load ~5 (`pytest -m "not slow" --durations=80`, main 74fe461 + s6-house);
# "engine": it compiles the many-lane engine (~2 min of CPU on a cold cache; the quick tier must not).
SLOW_TESTS = {
    "test_model_size_scaling.py::test_engine_agrees_with_the_readable_path_on_scaled_subjects": "compiles the many-lane engine (cold: tens of CPU-s)",
    "test_ingest_stream.py::test_a_pass_holds_one_sensor_not_the_recording": "4 s: a 10-minute two-shank log decoded twice under tracemalloc",
    "test_cli_trust.py::test_every_command_starts_without_a_writable_cache": "235 s: every command in a subprocess with no compile cache",
    "test_cli_trust.py::test_run_outputs_all_or_none_on_an_error": "19 s: end-to-end `ppclmp run` (fit, engine)",
    "test_cli_trust.py::test_ctrl_c_at_any_moment_leaves_all_or_none": "15 s: CLI subprocesses interrupted",
    "test_cli_trust.py::test_winter_data_is_inside_the_package": "12 s: a CLI subprocess from a copied package",
    "test_cli_trust.py::test_output_problems_are_one_line_before_any_work": "6 s: CLI subprocesses",
    "test_cli_trust.py::test_compile_notice_speaks_while_numba_compiles_and_only_then": "2 s: a CLI subprocess compiling",
    "test_rerun_live.py::test_spawn_starts_the_viewer_bound_to_127_0_0_1": "7 s: starts the viewer",
    "test_rerun_live.py::test_serve_listens_on_127_0_0_1_only": "6 s: a server subprocess",
    "test_rerun_live.py::test_connect_streams_what_save_writes": "2 s: a viewer connection",
    "test_sweep_cli.py::test_sweep_file": "13 s: a reference-engine sweep (shared fixture)",
    "test_sweep_cli.py::test_sensitivity_cli": "the same sweep fixture",
    "test_sweep_resume.py::test_interrupt_and_resume": "9 s: a sweep run three times",
    "test_fusion_stream.py::test_same_toe_off_initial_conditions_on_a_20_minute_log": "6 s: a 20-minute recording",
    "test_fusion_stream.py::test_fit_windows_equals_fit_at_every_queried_time[777]": "2 s (the 4096-sample block stays quick)",
    "test_fusion_stream.py::test_fit_windows_equals_fit_at_every_queried_time[32768]": "2 s",
    "test_periodic.py::test_cli_bad_free_name_is_one_line_exit_2": "2 s: a CLI subprocess",
    "test_cli_trust.py::test_help_inspect_and_convert_import_no_numba_or_scipy_integrate": "1.3 s: CLI subprocesses",
    "test_stance_knee.py::test_engine_agrees_with_the_readable_path_with_the_knee_on": "engine",
    "test_periodic.py::test_stride_map_residual_is_the_readable_paths_eq9_10": "engine (the stride map's lanes)",
    "test_heel_off.py::test_engine_agrees_with_the_reference_on_heel_off_cycles": "engine: 54 CPU-s of the cold quick tier's 143 CPU-s of compiling (benchmarks/quick_tier.py --cold, load 5-6)",
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark `SLOW_TESTS` slow (before ``-m`` deselects)."""
    for item in items:
        names = {f"{item.path.name}::{item.name}", f"{item.path.name}::{getattr(item, 'originalname', item.name)}"}
        if names & SLOW_TESTS.keys():
            item.add_marker(pytest.mark.slow)


def integrate(rhs, y0, t_end: float = 2.0):
    """One phase integrated tightly for the physics checks (DOP853, rtol = atol = 1e-12, dense output)."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    return sol


def relative_drift(energies) -> float:
    """max |E − E(0)| / |E(0)| of an energy series."""
    import numpy as np

    e = np.asarray(energies)
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"public reference data not found at {SHARED_DATA} (set PPCLMP_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def cycle():
    """The default walking cycle (male, 1.70 m, 88 kg, `WALKING_IC_DEG`) on the reference path,
    simulated once per session for the model, kinematics and walking tests."""
    from model import WALKING_IC, Subject, simulate_cycle

    return simulate_cycle(Subject("male", 1.70, 88.0), WALKING_IC)


@pytest.fixture(scope="module")
def offline_rerun(tmp_path_factory):
    """Rerun's analytics off and its config/data folders private to a test module (rerun 0.41 has no
    variable or `rr.init` option for analytics, only its config file); after the module, no usage
    events may have been recorded."""
    d = tmp_path_factory.mktemp("rerun_home")
    cfg = d / "config" / "rerun"
    cfg.mkdir(parents=True)
    (cfg / "analytics.json").write_text(json.dumps({"analytics_enabled": False, "analytics_id": "ppclmp-tests", "metadata": {},
                                                    "config_file_path": str(cfg / "analytics.json"),
                                                    "data_dir_path": str(d / "data" / "rerun" / "analytics")}))
    keys = ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME")
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update(XDG_CONFIG_HOME=str(d / "config"), XDG_DATA_HOME=str(d / "data"), XDG_CACHE_HOME=str(d / "cache"))
    yield d
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    analytics = d / "data" / "rerun" / "analytics"
    assert not (analytics.exists() and [p for p in analytics.iterdir() if p.stat().st_size > 0])  # no usage events recorded
