"""Shank-gyro events and strides: against ingest's synthetic truth, standing/turning rejection, and
the real foot-pressure references of the Marpino walks."""
from __future__ import annotations

import numpy as np
import pytest

from fusion.errors import FusionError
from fusion.events import GyroEventDetector, GyroEventParams
from fusion.pressure import crossings, match_events
from fusion.strides import strides_from_events, summarize
from ingest.records import ImuRecording
from ingest.synthetic import synthesize_walk


@pytest.fixture(scope="module")
def walk():
    return synthesize_walk(n_strides=25, rate_hz=100.0, seed=4)


def truth_times(walk, side, name):
    return np.array([e["t_s"] for e in walk.truth_events if e["side"] == side and e["name"] == name])


@pytest.mark.parametrize("side", ["left", "right"])
def test_synthetic_events_all_found_with_a_stable_offset(walk, side):
    ev = GyroEventDetector().detect(walk.recording.imu(side)).events_
    for name in ("heel_strike", "toe_off"):
        err, missed, _ = match_events(ev.times(name), truth_times(walk, side, name), tolerance_s=0.08)
        assert missed == 0 and err.size >= 23
        # Winter-curve kinematics: the HS gyro minimum sits ≈ +35 ms from the event, the TO rising-flank
        # point (0.91 × the minimum) ≈ −13 ms (the minimum itself −45 ms); the offset is stable stride
        # to stride (it is a property of the curve, not noise)
        assert np.all(np.abs(err - np.median(err)) < 0.012)
        assert abs(np.median(err)) < 0.06


def test_strides_match_synthetic_truth(walk):
    ev = GyroEventDetector().detect(walk.recording.imu("right")).events_
    strides = strides_from_events(ev.events, "right")
    hs = truth_times(walk, "right", "heel_strike")
    true_T = np.diff(hs)
    ok = [s for s in strides if s.valid and hs[0] - 0.1 < s.start_s < hs[-1]]
    assert len(ok) >= len(true_T) - 2
    for s in ok:
        j = int(np.argmin(np.abs(hs - s.start_s)))
        if j < true_T.size:
            assert abs(s.stride_s - true_T[j]) < 0.015
    summ = summarize(strides, "right")
    assert abs(summ.stride_s.mean - true_T.mean()) < 0.01
    assert abs(summ.cadence_steps_min.mean - 120 / true_T.mean()) < 1.5
    # truth 61.5 %; the detector's stance is ≈ 48 ms (4 %) short on Winter-curve kinematics (HS 35 ms late, TO 13 ms early)
    assert 50 < summ.stance_pct.mean < 65 and summ.stride_s.cv_pct < 5


def test_standing_gives_no_events_and_turning_is_flagged():
    t = np.arange(0, 10, 0.01)
    rng = np.random.default_rng(0)
    still = ImuRecording("/imu/r", "right", "shank", t, 0.005 * rng.standard_normal((t.size, 3)),
                         np.tile([9.81, 0, 0], (t.size, 1)))
    assert GyroEventDetector().detect(still).events_.events == []
    w = synthesize_walk(n_strides=12, rate_hz=100.0, seed=5)
    imu = w.recording.imu("right")
    gyro = imu.gyro_rad_s.copy()
    turn = (imu.time_s > w.walking_interval_s[0] + 3) & (imu.time_s < w.walking_interval_s[0] + 6)
    gyro[turn, imu.long_axis] += np.deg2rad(60.0)  # turning at 60 deg/s about the vertical
    turned = ImuRecording(imu.topic, "right", "shank", imu.time_s, gyro, imu.acc_m_s2, ml_axis=imu.ml_axis,
                          ml_sign=imu.ml_sign, long_axis=imu.long_axis, long_sign=imu.long_sign)
    ev = GyroEventDetector().detect(turned).events_
    bad = [e for e in ev.events if not e.valid]
    assert bad and all("turning" in e.reason for e in bad)
    assert all(w.walking_interval_s[0] + 2 < e.t_s < w.walking_interval_s[0] + 7 for e in bad)
    assert sum(e.valid for e in ev.events) >= 10


def test_params_and_errors():
    with pytest.raises(FusionError, match="stride_time_range_s"):
        GyroEventParams(stride_time_range_s=(2.0, 1.0))
    p = GyroEventParams(hs_offset_ms=5.0)
    assert GyroEventParams.from_dict(p.to_dict()) == p
    t = np.arange(100) / 100
    thigh = ImuRecording("/imu/t", "left", "thigh", t, np.zeros((100, 3)), np.zeros((100, 3)))
    with pytest.raises(FusionError, match="/imu/t.*shank"):
        GyroEventDetector().detect(thigh)


def test_toe_off_on_the_rising_flank_of_the_minimum():
    """Toe-off where the pre-swing minimum has come back to to_rise_frac × its value: on a known
    curve (a cosine trough) the time is the closed-form crossing; frac = 1 is the minimum itself."""
    t = np.arange(0, 12, 0.01)
    # period 1.2 s: a -200 deg/s trough at 0.5 s (mod 1.2) and a +300 deg/s swing peak at 0.8 s
    ph = (t % 1.2)
    g = np.where(ph < 0.65, -200 * np.cos(np.pi * (ph - 0.5) / 0.3), 300 * np.sin(np.pi * (ph - 0.65) / 0.3))
    g = np.where(ph < 0.35, -200 * np.cos(np.pi * (0.35 - 0.5) / 0.3) * (ph / 0.35), g)
    for frac in (1.0, 0.91, 0.5):
        ev = GyroEventDetector(GyroEventParams(lowpass_hz=45.0, to_rise_frac=frac)).detect_arrays(t, g).events
        to = np.array([e.t_s for e in ev if e.name == "toe_off" and 2 < e.t_s < 10])
        expect = 0.5 + 0.3 / np.pi * np.arccos(frac)  # -200 cos(pi (t - 0.5) / 0.3) = -200 frac
        assert to.size >= 6 and np.allclose(to % 1.2, expect, atol=0.002), (frac, to % 1.2, expect)
    with pytest.raises(FusionError, match="to_rise_frac"):
        GyroEventParams(to_rise_frac=1.5)


def test_to_rise_frac_is_the_dorschky_force_plate_calibration(shared_data):
    """TO_RISE_FRAC comes from an independent data set, not from the Marpino walks it is scored on:
    on the Dorschky P01 stride mean (real tibia gyro, force plate) the GRF falls below 20 N there.
    Winter's ensemble (shank rate from hip − knee) puts it lower, 0.74–0.80."""
    from fusion.events import TO_RISE_FRAC
    from fusion.validation import rise_frac_at_grf_toe_off

    d = np.genfromtxt(shared_data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    frac, lag_ms = rise_frac_at_grf_toe_off(d["stride_pct"], np.rad2deg(d["tibia_r_gyro_z_mean"]), d["GRF_GRF_y_r_mean"],
                                            20.0 / (73.0 * 9.81), 1.214)
    assert abs(frac - TO_RISE_FRAC) < 0.005 and 15 < lag_ms < 30
    w = np.genfromtxt(shared_data / "winter_normative" / "winter_normal_cadence_2pct.csv", delimiter=",", names=True)
    shank = w["hip_flexion_deg"] - w["knee_flexion_deg"]
    rate = np.gradient(np.concatenate([shank[-1:], shank, shank[:1]]), 0.02 * 1.1396)[1:-1]
    frac_w, _ = rise_frac_at_grf_toe_off(w["gait_cycle_pct"], rate, w["grf_y_r_bw_mean"], 0.028, 1.1396)
    assert 0.70 < frac_w < 0.82


def test_pressure_crossings_debounce():
    t = np.arange(0, 3, 0.01)
    x = np.where((t > 0.5) & (t < 1.5), 1000.0, 0.0)
    x[120] = 0.0  # one-sample dropout inside contact must not make a new rising edge
    up = crossings(t, x, 100.0, rising=True, min_dwell_s=0.15)
    down = crossings(t, x, 100.0, rising=False, min_dwell_s=0.15)
    assert up.size == 1 and abs(up[0] - 0.5) < 0.011
    assert down.size == 1 and abs(down[0] - 1.5) < 0.011


def test_marpino_events_against_foot_pressure(shared_data):
    """Regression of the docs/validation.md numbers (real pressure references)."""
    from fusion.validation import marpino_event_errors
    from ingest.table import read_marpino_csv

    files = sorted((shared_data / "marpino_walking_dataset" / "csv").glob("*.csv"))
    recs = {f.stem: read_marpino_csv(f) for f in files}
    res = marpino_event_errors(recs)
    hs = np.abs(res.errors_ms("heel_strike"))
    to = np.abs(res.errors_ms("toe_off"))
    assert hs.size >= 35 and to.size >= 40
    # measured at the 20 % pressure threshold: HS ≈ 14 ms, TO ≈ 22 ms median |error| (validation.md;
    # 41 ms with the toe-off at the gyro minimum itself)
    assert np.median(hs) < 20.0
    assert np.median(to) < 30.0
    # misses: reference events during turns / weak first-last steps, which the detector flags invalid
    assert res.n_missed("heel_strike") + res.n_missed("toe_off") <= 16


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(50.0, 600.0), st.floats(0.5, 2.0), st.floats(0.0, 80.0))
def test_detector_never_crashes_and_events_are_ordered(seed, amplitude, period, noise):
    """Any walking-like or noisy signal: no exception, events sorted inside the recording, each
    heel strike within the 400 ms window after a mid-swing peak, each toe-off within 600 ms before one."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 12, 0.01)
    g = amplitude * np.maximum(np.sin(2 * np.pi * t / period), -0.4) + noise * rng.standard_normal(t.size)
    ev = GyroEventDetector().detect_arrays(t, g, rng.standard_normal(t.size), side="left")
    ts = [e.t_s for e in ev.events]
    assert ts == sorted(ts)
    assert all(t[0] - 0.01 <= x <= t[-1] + 0.01 for x in ts)
    ms = ev.midswing_t_s
    for e in ev.events:
        d = e.t_s - ms
        if e.name == "heel_strike":
            assert np.any((d > 0) & (d <= 0.41))
        else:
            assert np.any((d < 0) & (d >= -0.61))
