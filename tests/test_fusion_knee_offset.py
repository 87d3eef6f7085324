"""Functional knee offset (fusion.knee_offset): a thigh sensor tilted on its segment in a recording
without standing is recovered from the knee's terminal-swing extension; a standing-calibrated
recording is left exactly as it was; the real recordings (Marpino: both calibrations; Dorschky:
the mocap knee) where the shared data exist."""
from __future__ import annotations

import numpy as np
import pytest

from fusion.knee_offset import (POPULATION_EXTENSION_DEG, POPULATION_EXTENSION_SD_DEG, KneeOffsetParams,
                                apply_knee_offset, calibrate_recording_knees, extension_windows,
                                functional_knee_offset)
from fusion.recording import segment_kinematics
from ingest.records import ImuRecording, Recording, SubjectInfo
from ingest.synthetic import CURVES

G = 9.80665
STRIDE_S, SPEED = 1.14, 1.3
L_THIGH, L_SHANK = 0.245 * 1.75, 0.246 * 1.75


def four_imu_walk(thigh_tilt_deg=0.0, shank_tilt_deg=0.0, n_strides=12, standing_s=0.0, rate_hz=100.0, seed=1):
    """Both thighs and shanks walking Winter's hip and knee curves (pelvis level, thigh along the
    hip angle, shank = hip − knee) at 1.3 m/s; each sensor's long axis tilted forward on its
    segment by the given angle (right and left alike). `standing_s` of quiet standing first
    (angles 0), then walking fades in over one stride."""
    rng = np.random.default_rng(seed)
    up = 4
    t_end = standing_s + n_strides * STRIDE_S
    n = int(t_end * rate_hz)
    tf = np.arange(n * up) / (rate_hz * up)
    w = np.clip((tf - standing_s) / STRIDE_S, 0.0, 1.0) if standing_s > 0 else np.ones_like(tf)
    w = 0.5 - 0.5 * np.cos(np.pi * w)
    phi_gait = np.clip(tf - standing_s, 0.0, None) / STRIDE_S
    x_h = np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(tf)))) * SPEED
    y_h = L_THIGH + L_SHANK - 0.025 * w * (0.5 - 0.5 * np.cos(4 * np.pi * phi_gait))
    imus = []
    for side, shift in (("right", 0.0), ("left", 0.5)):
        p = np.mod(phi_gait + shift, 1.0)
        hip = np.deg2rad(w * CURVES["hip"](p))
        knee = np.deg2rad(w * CURVES["knee"](p))
        thigh, shank = hip, hip - knee
        xk, yk = x_h + L_THIGH * np.sin(thigh), y_h - L_THIGH * np.cos(thigh)
        for segment, ang, (x0, y0, d), tilt in (("thigh", thigh, (x_h, y_h, 0.5 * L_THIGH), thigh_tilt_deg),
                                                ("shank", shank, (xk, yk, 0.35 * L_SHANK), shank_tilt_deg)):
            x, y = x0 + d * np.sin(ang), y0 - d * np.cos(ang)
            hf = 1.0 / (rate_hz * up)
            fx = np.gradient(np.gradient(x, hf), hf)
            fy = np.gradient(np.gradient(y, hf), hf) + G
            psi = ang + np.deg2rad(tilt)  # the sensor's long axis
            f_long = fx * -np.sin(psi) + fy * np.cos(psi)
            f_back = fx * -np.cos(psi) + fy * -np.sin(psi)
            omega = np.gradient(ang, hf)
            acc = np.column_stack([f_long, f_back, np.zeros_like(fx)])[::up][:n]
            gyro = np.column_stack([np.zeros_like(fx), np.zeros_like(fx), omega])[::up][:n]
            gyro = gyro + 0.005 * rng.standard_normal(gyro.shape)
            acc = acc + 0.05 * rng.standard_normal(acc.shape)
            imus.append(ImuRecording(topic=f"/imu/{side}_{segment}", side=side, segment=segment,
                                     time_s=np.arange(n) / rate_hz, gyro_rad_s=gyro, acc_m_s2=acc, ml_axis=2,
                                     ml_sign=1.0, long_axis=0, long_sign=1.0, source="test", time_source="synthetic",
                                     axis_source="declared"))
    return Recording(path="synthetic-four-imu", imus=imus,
                     subject=SubjectInfo(subject_id="t", sex="male", stature_m=1.75, mass_kg=70.0))


def true_extension():
    """The generator's knee minimum over the extension window (−15 … +5 % around heel strike)."""
    p = np.mod(np.linspace(-0.15, 0.05, 2001), 1.0)
    return float(np.min(CURVES["knee"](p)))


def test_population_constant_is_winters_minimum_in_the_shipped_csv():
    from pathlib import Path
    d = np.genfromtxt(Path(__file__).resolve().parents[1] / "pipeline" / "data" / "winter_normal_cadence_2pct.csv",
                      delimiter=",", names=True)
    pct = d["gait_cycle_pct"]
    win = (pct >= 85) | (pct <= 5)
    i = np.argmin(np.where(win, d["knee_flexion_deg"], np.inf))
    assert d["knee_flexion_deg"][i] == pytest.approx(POPULATION_EXTENSION_DEG, abs=1e-9)
    assert d["knee_angle_r_deg_sd"][i] == pytest.approx(POPULATION_EXTENSION_SD_DEG, abs=1e-9)


@pytest.mark.parametrize("tilt", [-8.0, 0.0, 10.0])
def test_thigh_sensor_tilt_without_standing_is_recovered(tilt):
    rec = four_imu_walk(thigh_tilt_deg=tilt)
    kins = segment_kinematics(rec)
    assert not kins["right_thigh"].calibrated_from_standing  # the premise: no standing period
    # the premise: the stride's gravity fixes the SENSOR's inclination, so the thigh reads + tilt
    t = kins["right_thigh"].time_s
    sel = (t > 2 * STRIDE_S) & (t < t[-1] - 2 * STRIDE_S)
    true_thigh = CURVES["hip"](np.mod(t[sel] / STRIDE_S, 1.0))
    assert np.median(kins["right_thigh"].angle_deg[sel] - true_thigh) == pytest.approx(tilt, abs=1.0)
    # prior made uninformative: the offset is the population measurement alone, and it undoes the tilt
    # up to the generator's own extension (Winter's curve, through 12 harmonics) minus the population value
    loose = KneeOffsetParams(thigh_misalignment_sd_deg=1e3, shank_misalignment_sd_deg=1e3)
    out, offs = calibrate_recording_knees(rec, kins, loose)
    expected = -tilt + (POPULATION_EXTENSION_DEG - true_extension())
    for side in ("right", "left"):
        o = offs[side]
        assert o.source == "functional" and o.n_strides >= 8
        assert o.offset_deg == pytest.approx(expected, abs=1.0), (side, o)
        assert o.sd_deg == pytest.approx(POPULATION_EXTENSION_SD_DEG, abs=0.2)
        knee_after = out[f"{side}_thigh"].angle_deg - out[side].angle_deg
        knee_before = kins[f"{side}_thigh"].angle_deg - kins[side].angle_deg
        assert np.allclose(knee_after - knee_before, o.offset_deg)
    # default prior: shrunk toward 0 by its data share, the split by the prior variances
    _, offs = calibrate_recording_knees(rec, kins)
    o = offs["right"]
    var_c = 4.7 ** 2 + 7.0 ** 2
    share = var_c / (var_c + o.measurement_sd_deg ** 2)
    assert o.data_share == pytest.approx(share) and o.offset_deg == pytest.approx(share * o.measurement_deg)
    assert o.thigh_share == pytest.approx(4.7 ** 2 / var_c)
    assert o.measurement_deg == pytest.approx(expected, abs=1.0)


def test_windowed_kinematics_give_the_same_offset():
    rec = four_imu_walk(thigh_tilt_deg=6.0)
    whole, offs_whole = calibrate_recording_knees(rec, segment_kinematics(rec))
    to = np.array([3.0, 5.3, 7.6])
    win, offs_win = calibrate_recording_knees(rec, segment_kinematics(rec, at_times=to, window_s=0.15))
    for side in ("right", "left"):
        assert offs_win[side].offset_deg == pytest.approx(offs_whole[side].offset_deg, abs=1e-9)
    for key in ("right", "right_thigh"):
        assert win[key].at(5.3)[0][0] == pytest.approx(whole[key].at(5.3)[0][0], abs=1e-9)


def test_standing_calibrated_recording_is_unchanged():
    rec = four_imu_walk(thigh_tilt_deg=8.0, shank_tilt_deg=-4.0, standing_s=3.0)
    kins = segment_kinematics(rec)
    assert all(k.calibrated_from_standing for k in kins.values())
    out, offs = calibrate_recording_knees(rec, kins)
    assert all(out[k] is kins[k] for k in kins)  # the very same objects
    assert {o.source for o in offs.values()} == {"standing"} and all(o.offset_deg == 0.0 for o in offs.values())
    # and the standing calibration itself removed the tilts: the knee's extension is the true one
    hs = np.arange(4, 12) * STRIDE_S + 3.0
    from fusion.knee_offset import terminal_extensions
    ext = terminal_extensions(kins["right_thigh"], kins["right"], hs)
    assert np.median(ext) == pytest.approx(true_extension(), abs=1.0)


def test_only_the_uncalibrated_segment_is_moved():
    rec = four_imu_walk(thigh_tilt_deg=9.0)
    kins = segment_kinematics(rec)
    import dataclasses
    shank = dataclasses.replace(kins["right"], calibrated_from_standing=True)
    hs = [e for e in np.arange(1, 12) * STRIDE_S]
    o = functional_knee_offset("right", kins["right_thigh"], shank, hs)
    assert o.thigh_share == 1.0 and o.prior_sd_deg == pytest.approx(4.7)
    th, sh = apply_knee_offset(kins["right_thigh"], shank, o)
    assert sh.angle_deg is shank.angle_deg or np.array_equal(sh.angle_deg, shank.angle_deg)
    assert np.allclose(th.angle_deg - kins["right_thigh"].angle_deg, o.offset_deg)
    assert np.allclose(th.covariance_deg[:, 0, 0] - kins["right_thigh"].covariance_deg[:, 0, 0], o.sd_deg ** 2)
    assert o.offset_deg < -0.5 * 9.0  # the tilt, shrunk by the 4.7° prior


def test_too_few_strides_and_disabled_leave_it_alone():
    rec = four_imu_walk(thigh_tilt_deg=5.0, n_strides=3)
    kins = segment_kinematics(rec)
    out, offs = calibrate_recording_knees(rec, kins, KneeOffsetParams(min_strides=5))
    assert offs["right"].source == "none" and "usable strides" in offs["right"].reason and out["right"] is kins["right"]
    out, offs = calibrate_recording_knees(rec, kins, KneeOffsetParams(enabled=False))
    assert offs["right"].source == "none" and out["right_thigh"] is kins["right_thigh"]
    assert extension_windows([1.0])[0].shape == (0, 2)


def test_marpino_standing_calibrated_estimates_unchanged(shared_data):
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.events import GyroEventDetector
    from fusion.recording import estimate_initial_conditions
    from ingest.table import read_marpino_csv

    for name in ("Young_20180713_2", "Elderly_20180605_2"):
        rec = read_marpino_csv(shared_data / "marpino_walking_dataset" / "csv" / f"{name}.csv")
        r = estimate_initial_conditions(rec)
        assert {o.source for o in r.knee_offsets.values()} == {"standing"}
        to = GyroEventDetector().detect(rec.imu("right", "shank")).events_.toe_offs
        est = ToeOffEstimator()
        plain = est.estimate(to, **segment_kinematics(rec, at_times=to, window_s=est.reads_within_s())).estimate_
        assert np.array_equal(r.best.mean, plain.mean) and np.array_equal(r.best.covariance, plain.covariance)


def test_marpino_functional_offset_agrees_with_the_standing_one(shared_data):
    """The assumption tested where both calibrations exist: the knee offset the population value
    asks for (uncalibrated run) against the one the standing posture gives, per side."""
    from fusion.events import GyroEventDetector
    from fusion.knee_offset import terminal_extensions
    from fusion.shank_kf import ShankKalman, ShankKalmanParams
    from ingest.table import read_marpino_csv

    raw = ShankKalmanParams(neutral_from_standing=False)
    diffs = []
    for name in ("Young_20180518_1", "Young_20180713_2", "Elderly_20180417_10", "Elderly_20180605_2"):
        rec = read_marpino_csv(shared_data / "marpino_walking_dataset" / "csv" / f"{name}.csv")
        for side in ("right", "left"):
            si, ti = rec.imu(side, "shank"), rec.imu(side, "thigh")
            hs = GyroEventDetector().detect(si).events_.heel_strikes
            rt, rs = ShankKalman(raw).fit(ti).result_, ShankKalman(raw).fit(si).result_
            ct, cs = ShankKalman().fit(ti).result_, ShankKalman().fit(si).result_
            c_stand = float(np.median(terminal_extensions(ct, cs, hs)) - np.median(terminal_extensions(rt, rs, hs)))
            diffs.append(functional_knee_offset(side, rt, rs, hs).measurement_deg - c_stand)
    d = np.array(diffs)
    assert abs(d.mean()) < 2.0  # unbiased …
    assert np.sqrt(np.mean(d ** 2)) < 1.5 * POPULATION_EXTENSION_SD_DEG  # … and within about the stated SD


@pytest.mark.slow
def test_run_reports_the_knee_offsets(capsys):
    """`ppclmp run --json` carries each side's offset in initial_conditions; the text one line a side."""
    import json
    from pathlib import Path

    from pipeline.cli import main
    sample = Path(__file__).resolve().parents[1] / "sample_data" / "dorschky_p01_walk.mcap"
    if not sample.is_file():
        pytest.skip(f"{sample} is not in this checkout")
    assert main(["run", str(sample), "--quiet", "--json"]) == 0
    ko = json.loads(capsys.readouterr().out)["initial_conditions"]["knee_offsets"]
    assert set(ko) == {"right", "left"}
    for side, o in ko.items():  # Dorschky: no standing; the IMU knee is ≈ 10° short of Winter's extension
        assert o["source"] == "functional" and o["n_strides"] >= 8
        assert 6.0 < o["knee_offset_deg"] < 14.0 and 2.0 < o["sd_deg"] < 4.0
        assert o["population"]["extension_deg"] == POPULATION_EXTENSION_DEG
    assert main(["run", str(sample), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert sum("knee offset" in line and "functional" in line for line in text.splitlines()) == 2


def test_keypoint_kinematics_are_never_moved_and_the_report_is_plain_json():
    import dataclasses
    import json

    rec = four_imu_walk(thigh_tilt_deg=7.0)
    kins = segment_kinematics(rec)
    as_keypoints = {k: dataclasses.replace(v, topic=f"keypoints {k}") for k, v in kins.items()}
    out, offs = calibrate_recording_knees(rec, as_keypoints)
    assert offs == {} and all(out[k] is as_keypoints[k] for k in kins)
    no_imus = Recording(path="keypoints-only", imus=[], subject=rec.subject)
    assert calibrate_recording_knees(no_imus, kins)[1] == {}
    _, offs = calibrate_recording_knees(rec, kins)
    d = json.loads(json.dumps({s: o.to_dict() for s, o in offs.items()}, allow_nan=False))
    assert d["right"]["source"] == "functional" and d["right"]["knee_offset_deg"] == pytest.approx(offs["right"].offset_deg, abs=1e-4)
    assert "functional" in offs["right"].summary_line() and f"{offs['right'].offset_deg:+.1f}" in offs["right"].summary_line()
    none = calibrate_recording_knees(rec, kins, KneeOffsetParams(enabled=False))[1]["right"]
    json.dumps(none.to_dict(), allow_nan=False)  # NaN SDs of an unapplied offset are null, not NaN
    assert none.to_dict()["sd_deg"] is None and "not applied" in none.summary_line()
