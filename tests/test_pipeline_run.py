"""`ppclmp run` end to end on the synthetic sample recording (ground truth beside it)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.run import run_recording

pytestmark = pytest.mark.slow  # the whole `ppclmp run` (compiles the engine for the refinement)

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "synthetic_walk_ros2.mcap"


@pytest.fixture(scope="module")
def result():
    return run_recording(str(SAMPLE))


def test_initial_conditions_recovered_within_their_uncertainty(result):
    truth = json.loads(SAMPLE.with_suffix(".truth.json").read_text())
    ics = np.array([row["x"] for row in truth["initial_conditions"]])  # per right toe-off, IC_NAMES order
    mean_truth = ics.mean(axis=0)
    est = result.initial_conditions
    assert est.n_strides >= 8
    z = np.abs(est.mean - mean_truth) / est.sd
    assert np.all(z < 3.0), (est.mean, mean_truth, est.sd)


def test_run_reports_subject_events_and_cycle(result, capsys):
    assert result.subject.stature_m == pytest.approx(1.75) and result.subject.mass_kg == pytest.approx(70.0)
    assert sum(e.valid for e in result.events.events) >= 40
    assert main(["run", str(SAMPLE), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"subject", "initial_conditions", "cycle", "measured_right_stride", "warnings"}
    assert out["measured_right_stride"]["stride_s"] == pytest.approx(1.146, abs=0.05)
    assert out["cycle"]["valid"] == result.cycle.valid
    # the time contract: the event list itself, on MCAP log time, with its origin (as `ppclmp events --json`)
    assert out["time_origin"]["source"] == "mcap_log_time" and out["time_origin"]["start_ns"] == 1_700_000_000 * 10**9
    assert out["events"] == json.loads(json.dumps(result.events.to_dict()["events"]))
    assert out["event_counts"]["n_valid"] == sum(e["valid"] for e in out["events"])
    assert all(1.7e9 < e["t_s"] < 1.7e9 + 30 for e in out["events"])


def test_run_without_subject_metadata_names_the_missing_flags(shared_data, capsys):
    walk = shared_data / "marpino_walking_dataset" / "csv" / "Young_20180518_1.csv"  # no subject metadata
    assert main(["run", str(walk), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--sex" in err[0] and "--stature-m" in err[0] and walk.name in err[0]


def test_run_on_a_real_recording_with_overrides(shared_data, capsys):
    walk = shared_data / "marpino_walking_dataset" / "csv" / "Young_20180518_1.csv"
    assert main(["run", str(walk), "--quiet", "--json", "--sex", "male", "--stature-m", "1.75", "--mass-kg", "70"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["initial_conditions"]["n_strides"] >= 2


def test_the_model_is_fitted_to_the_recording(result):
    """The fit replaces the random refinement: a valid cycle whose right-shank rate follows the
    measured strides better than the one predicted from the measured initial conditions."""
    fit = result.fit
    assert fit is not None and fit.cycle.valid
    assert set(fit.measured) == {"right_shank", "left_shank"}  # no thigh IMUs in this recording
    assert result.fit_comparison is not None and result.fit_comparison.n_strides >= 8
    if result.comparison is not None:
        assert result.fit_comparison.rms_deg_s < result.comparison.rms_deg_s
    assert fit.correlation["right_shank"] > 0.8
    assert fit.E == pytest.approx(fit.cycle.global_error(0.1))


def test_html_report_is_self_contained(tmp_path, capsys, shared_data):
    out = tmp_path / "report.html"
    assert main(["run", str(SAMPLE), "--quiet", "--report", str(out)]) == 0
    text = out.read_text()
    for section in ("Data quality", "Spatio-temporal parameters", "Initial conditions at right toe-off",
                    "Predicted gait cycle (PPCLMP)", "Model fitted to the recording"):
        assert f"<h2>{section}</h2>" in text
    assert text.count("data:image/png;base64,") >= 2  # shank rate and Winter figures embedded
    assert "http" not in text  # nothing fetched from elsewhere
    assert not list(tmp_path.glob("*.part"))


def test_report_with_a_missing_winter_file_is_a_clear_error(tmp_path, capsys):
    rc = main(["run", str(SAMPLE), "--quiet", "--report", str(tmp_path / "r.html"), "--winter", str(tmp_path / "nope.csv")])
    assert rc == 2 and "--winter" in capsys.readouterr().err
    assert not (tmp_path / "r.html").exists()
