"""`ppclmp run` on fusion's segment kinematics (issue 11 items 2, 3, 6, 8): a keypoint-only
recording, one with thigh IMUs, one with no walking person, and a damaged (truncated) MCAP."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
OPENCAP = SAMPLE / "opencap_walk_legs.trc"  # keypoints only, no subject metadata
DORSCHKY = SAMPLE / "dorschky_p01_walk.mcap"  # shank + thigh IMUs, subject metadata
SUBJECT = ["--sex", "male", "--stature-m", "1.75", "--mass-kg", "70"]
THETAS = ("theta11", "theta21", "theta22")


def _trc_standing_still(tmp_path: Path) -> Path:
    """The OpenCap track with every frame replaced by its first: a person who never moves."""
    lines = OPENCAP.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.split("\t")[0] == "1")
    pose = lines[first].split("\t")[2:]
    rows = [line if len(line.split("\t")) < 3 else "\t".join(line.split("\t")[:2] + pose) for line in lines[first:]]
    p = tmp_path / "standing.trc"
    p.write_text("\n".join(lines[:first] + rows) + "\n")
    return p


def test_a_recording_with_no_walking_person_says_so(tmp_path, capsys):
    """Fails before the model is touched: one line naming the file, exit 2."""
    p = _trc_standing_still(tmp_path)
    assert main(["run", str(p), "--quiet", *SUBJECT]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    err = err.strip().splitlines()
    assert len(err) == 1 and "no walking person found" in err[0] and p.name in err[0]


def test_a_keypoint_only_recording_without_subject_names_the_flags(capsys):
    assert main(["run", str(OPENCAP), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--sex" in err[0] and OPENCAP.name in err[0]


@pytest.mark.slow
def test_keypoint_only_recording_runs_end_to_end(capsys):
    """OpenCap keypoints: all six initial conditions measured from keypoint segment inclinations
    (shanks and thighs), a cycle predicted from them, the model fitted to the four segments."""
    assert main(["run", str(OPENCAP), "--quiet", "--json", *SUBJECT]) == 0
    out = json.loads(capsys.readouterr().out)
    ic = out["initial_conditions"]
    assert ic["n_strides"] >= 2
    assert set(ic["sensors"]) == {"right", "left", "right_thigh", "left_thigh"}
    assert all(ic["source"][n] == "measured" for n in ic["source"])
    assert all(np.isfinite(ic["mean"][n]) and 0 < ic["sd"][n] for n in ic["mean"])
    assert min(ic["data_share"].values()) > 0.5 and ic["prior_dominated"] == []
    # the OpenCap walk's right toe-off angles are those of a normal gait (thigh 0-25 deg, knee 20-60 deg flexed)
    assert 0 < ic["mean"]["theta21"] + 30 < 30 and 20 < ic["mean"]["theta22"] < 60
    assert {"valid", "speed_m_s"} <= set(out["cycle"])
    assert out["fit"] is not None and set(out["fit"]["signals"]) == {"right_shank", "left_shank", "right_thigh", "left_thigh"}
    assert out["damage"] == [] and "time_origin" in out and out["events"] and out["strides"]
    # the text form: the estimate's summary lines (data share; PRIOR-DOMINATED / outside Table 1 when they apply)
    assert main(["run", str(OPENCAP), "--quiet", *SUBJECT]) == 0
    text = capsys.readouterr().out
    assert text.count("data share") >= 6 and "model fitted to right shank" in text


def _truncated_mcap(tmp_path: Path) -> Path:
    data = (SAMPLE / "synthetic_walk_ros2.mcap").read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(0.6 * len(data))])  # the metadata (in the summary section at the end) go too
    return p


def test_a_truncated_mcap_that_lost_its_metadata_says_both(tmp_path, capsys):
    p = _truncated_mcap(tmp_path)
    assert main(["run", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--sex" in err[0] and "damaged" in err[0] and p.name in err[0]


@pytest.mark.slow
def test_a_truncated_mcap_runs_on_what_precedes_the_cut(tmp_path, capsys):
    p = _truncated_mcap(tmp_path)
    assert main(["run", str(p), "--quiet", "--json", *SUBJECT]) == 1
    out, err = capsys.readouterr()
    res = json.loads(out)  # the results, from the recovered data
    assert res["initial_conditions"]["n_strides"] >= 3 and res["cycle"] and res["fit"] is not None
    assert res["damage"] and "truncated" in res["damage"][0]
    assert err.startswith("ppclmp run: warning: damaged input:") and "truncated" in err and "exit status 1" in err


@pytest.fixture(scope="module")
def dorschky():
    from pipeline.run import run_recording

    return run_recording(str(DORSCHKY))


@pytest.mark.slow
def test_dorschky_thigh_imus_reach_the_estimate_and_the_fit(dorschky, capsys):
    """Thigh IMUs make θ11, θ21, θ22 measured (a thigh's inclination is θ_i1; knee θ22 = θ21 − σ2):
    the data move them more than the shanks alone do, and the fit uses the thigh rates."""
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.recording import measured_toe_offs

    est = dorschky.initial_conditions
    assert {"right_thigh", "left_thigh"} <= set(est.sensors)
    assert all(s == "measured" for s in est.source)
    shanks = ToeOffEstimator().estimate(measured_toe_offs(dorschky.recording, dorschky.events, dorschky.kinematics),
                                        **dorschky.kinematics).estimate_
    share, share_shanks = est.to_dict()["data_share"], shanks.to_dict()["data_share"]
    assert share["theta11"] > share_shanks["theta11"] + 0.05 and share["theta21"] > share_shanks["theta21"] + 0.05
    assert min(est.data_share[3:]) > 0.5  # the rates: measured outright
    assert dorschky.fit is not None and {"right_thigh", "left_thigh"} <= set(dorschky.fit.measured)
    assert main(["run", str(DORSCHKY), "--quiet", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"time_origin", "events", "strides", "event_counts", "initial_conditions", "cycle", "fit", "warnings",
                        "measured_right_stride", "right_shank_rate_vs_measured", "subject", "recording", "damage"}
    assert out["initial_conditions"]["data_share"] == pytest.approx(share, abs=1e-9)


@pytest.mark.slow
def test_dorschky_thigh_angles_are_data_dominated(dorschky):
    """No standing phase in the sample: the segment angles are calibrated from the steady strides'
    gravity (`ShankKalmanParams.stride_gravity_updates`), so θ11/θ21/θ22 follow the data (before:
    data share ≈ 0.25, their SD at toe-off ~10° against the prior's 6°)."""
    share = dorschky.initial_conditions.to_dict()["data_share"]
    assert not dorschky.initial_conditions.to_dict()["prior_dominated"]
    kin = dorschky.kinematics["right"]
    assert all(share[n] > 0.8 for n in THETAS), share
    # the filter's own angle SD (the functional knee offset's share of sd², fusion.knee_offset, added on top)
    off = dorschky.knee_offsets["right"]
    assert off.source == "functional"
    own_var = kin.covariance_deg[:, 0, 0] - (1.0 - off.thigh_share) * off.sd_deg ** 2
    assert np.median(np.sqrt(own_var)) < 2.5
