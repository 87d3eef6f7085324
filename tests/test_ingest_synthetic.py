"""Synthetic walks: the ground truth is consistent with the sensor signals it claims to produce."""
from __future__ import annotations

import numpy as np
import pytest

from ingest.synthetic import CURVES, TOE_OFF_PHASE, synthesize_walk


@pytest.fixture(scope="module")
def walk():
    return synthesize_walk(n_strides=8, rate_hz=200.0, seed=0)


def test_shapes_and_determinism(walk):
    rec = walk.recording
    assert [i.side for i in rec.imus] == ["left", "right"]
    n = walk.truth_time_s.size
    assert walk.truth_theta_deg.shape == (n, 6) and rec.imus[0].gyro_rad_s.shape == (n, 3)
    assert abs(rec.imus[0].rate_hz - 200.0) < 1e-6
    again = synthesize_walk(n_strides=8, rate_hz=200.0, seed=0)
    np.testing.assert_array_equal(again.recording.imus[1].gyro_rad_s, rec.imus[1].gyro_rad_s)
    other = synthesize_walk(n_strides=8, rate_hz=200.0, seed=1)
    assert not np.array_equal(other.recording.imus[1].gyro_rad_s[:100], rec.imus[1].gyro_rad_s[:100])


def test_gyro_is_shank_rate_plus_bias_and_noise(walk):
    for imu in walk.recording.imus:
        truth = np.deg2rad(walk.truth_shank_rate_deg_s[imu.side])
        resid = imu.sagittal_gyro_rad_s - truth
        bias_ml = imu.ml_sign * walk.truth_gyro_bias_rad_s[imu.side][2]
        # tilt about the long axis scales the ML reading by cos(tilt) >= cos(2 deg)
        assert abs(np.median(resid) - bias_ml) < 0.01
        assert 0.008 < np.std(resid - np.median(resid)) < 0.03
    left = walk.recording.imu("left")
    assert left.ml_sign == -1.0 and left.gyro_rad_s[:, 2].min() < -5.0  # mirrored: raw z negative in swing


def test_shank_angle_is_hip_minus_knee_and_rate_is_its_derivative(walk):
    th = walk.truth_theta_deg
    np.testing.assert_allclose(walk.truth_shank_angle_deg["left"], th[:, 0] - th[:, 1], atol=1e-12)
    np.testing.assert_allclose(walk.truth_shank_angle_deg["right"], th[:, 3] - th[:, 4], atol=1e-12)
    d = np.gradient(walk.truth_shank_angle_deg["right"], walk.truth_time_s)
    assert np.max(np.abs(d - walk.truth_shank_rate_deg_s["right"])[5:-5]) < 2.0  # deg/s, finite-difference error only


def test_standing_then_walking(walk):
    imu = walk.recording.imu("right")
    still = walk.truth_time_s < 2.5
    assert np.allclose(walk.truth_theta_deg[still], 0.0)
    acc = imu.acc_m_s2[still]
    assert abs(np.linalg.norm(acc.mean(axis=0)) - 9.80665) < 0.02  # gravity only
    assert acc.mean(axis=0)[0] > 9.7  # long axis x up (misalignment <= 5 deg)
    g = np.rad2deg(imu.sagittal_gyro_rad_s)
    steady = (walk.truth_time_s > walk.walking_interval_s[0]) & (walk.truth_time_s < walk.walking_interval_s[1])
    assert 250 < g[steady].max() < 450 and g[steady].min() > -300


def test_events_alternate_and_follow_winter(walk):
    ev = walk.truth_events
    assert {e["name"] for e in ev} == {"heel_strike", "toe_off"}
    right = [e for e in ev if e["side"] == "right"]
    names = [e["name"] for e in right]
    assert all(a != b for a, b in zip(names, names[1:]))  # HS, TO, HS, TO ...
    hs = [e["t_s"] for e in right if e["name"] == "heel_strike"]
    to = [e["t_s"] for e in right if e["name"] == "toe_off"]
    stride = np.diff(hs)
    assert np.all((stride > 0.9) & (stride < 1.4))
    frac = [(t - h) / s for h, t, s in zip(hs, to, stride)]
    assert np.allclose(frac, TOE_OFF_PHASE, atol=0.02)
    # left heel strike about half a stride after right heel strike
    lhs = [e["t_s"] for e in ev if e["side"] == "left" and e["name"] == "heel_strike"]
    assert any(abs((lh - hs[0]) / stride[0] - 0.5) < 0.03 for lh in lhs)


def test_initial_conditions_at_right_toe_off(walk):
    ics = walk.truth_initial_conditions_array
    assert ics.shape[1] == 6 and ics.shape[0] >= 6
    t = np.array([ic["t_s"] for ic in walk.truth_initial_conditions])
    for col, ref in ((0, 0), (1, 3), (2, 4)):
        np.testing.assert_allclose(ics[:, col], np.interp(t, walk.truth_time_s, walk.truth_theta_deg[:, ref]), atol=0.05)
    # at right toe-off: right hip near neutral/extended, right knee flexed ~35-50 deg, left hip flexed
    assert np.all((ics[:, 2] > 30) & (ics[:, 2] < 55)) and np.all(ics[:, 0] > 5) and np.all(np.abs(ics[:, 1]) < 12)
    assert np.all(ics[:, 5] > 100)  # right knee flexing fast


def test_fourier_curves_reproduce_winter():
    import csv
    from pathlib import Path

    f = Path(__file__).resolve().parents[2] / "shared/data/winter_normative/winter_normal_cadence_2pct.csv"
    if not f.is_file():
        pytest.skip("winter_normative data absent")
    rows = list(csv.DictReader(f.open()))
    phase = np.array([float(r["gait_cycle_pct"]) for r in rows]) / 100
    for key, col in (("hip", "hip_flexion_deg"), ("knee", "knee_flexion_deg"), ("ankle", "ankle_dorsiflexion_deg")):
        ref = np.array([float(r[col]) for r in rows])
        assert np.max(np.abs(CURVES[key](phase) - ref)) < 0.5
