"""`ppclmp events`: JSON shape, times on the recording's own clock against the sample MCAP's
truth, text output, and bad input as one stderr line with exit status 2."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def test_events_json_matches_sample_truth(capsys, tmp_path):
    mcap = SAMPLE / "synthetic_walk_ros2.mcap"
    truth = json.loads((SAMPLE / "synthetic_walk_ros2.truth.json").read_text())
    assert main(["events", str(mcap), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"events", "strides", "summary", "time_origin"}
    # times are MCAP log time / 1e9: the truth's walk-start seconds plus the file's start (1.7e9 s)
    start_s = truth["time_origin"]["recording_start_ns"] / 1e9
    assert out["time_origin"]["source"] == "mcap_log_time" and out["time_origin"]["start_ns"] == truth["time_origin"]["recording_start_ns"]
    ev = out["events"]
    assert ev and all(set(e) >= {"side", "name", "t_s", "valid"} for e in ev)
    assert {e["side"] for e in ev} == {"left", "right"} and {e["name"] for e in ev} == {"heel_strike", "toe_off"}
    for side in ("left", "right"):
        for name in ("heel_strike", "toe_off"):
            ref = start_s + np.array([e["t_s"] for e in truth["events"] if e["side"] == side and e["name"] == name])
            det = np.array([e["t_s"] for e in ev if e["side"] == side and e["name"] == name and e["valid"]])
            err = np.array([det[np.argmin(np.abs(det - r))] - r for r in ref])
            assert np.all(np.abs(err) < 0.06)  # same clock: synthetic offsets are +35 / −45 ms
    st = out["strides"]
    assert st and all(set(s) >= {"side", "start_s", "stride_s", "stance_s", "swing_s", "cadence_steps_min", "valid"} for s in st)
    assert 90 < out["summary"]["right"]["cadence_steps_min"]["mean"] < 120
    # -o writes the same thing atomically
    target = tmp_path / "ev.json"
    assert main(["events", str(mcap), "--json", "-o", str(target)]) == 0
    assert json.loads(target.read_text())["events"] == ev


def test_events_text(capsys):
    assert main(["events", str(SAMPLE / "synthetic_walk_imu.csv")]) == 0
    text = capsys.readouterr().out
    assert "heel_strike" in text and "cadence" in text


def test_events_bad_input_is_one_line_exit_2(capsys, tmp_path):
    assert main(["events", str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ppclmp events: error:")
