"""Bounded-memory filter (issue 12): `ShankKalman.fit_windows` — checkpointed forward passes and
the RTS smoother block by block — gives the numbers of the whole-array `ShankKalman.fit`, and so the
same per-stride toe-off initial conditions, on the samples and on a synthetic 20-minute log."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fusion.shank_kf as skf
from fusion.events import GyroEventDetector
from fusion.initial_conditions import _GH_NODES, ToeOffEstimator
from fusion.knee_offset import calibrate_recording_knees
from fusion.recording import estimate_initial_conditions, segment_kinematics
from fusion.shank_kf import ShankKalman, ShankKalmanParams
from ingest import open_recording
from ingest.records import Recording
from ingest.synthetic import synthesize_walk, tiled_walk_recording

SAMPLES = Path(__file__).resolve().parents[1] / "sample_data"


def _long_recording(minutes: float, rate_hz: float = 200.0) -> Recording:
    """The synthetic 20-stride walk with standing, tiled to `minutes` (benchmarks/ingest_read.py's log)."""
    return tiled_walk_recording(minutes, rate_hz)


def _query_times(imu) -> np.ndarray:
    """Toe-offs and the Gauss–Hermite points around them that `ToeOffEstimator.measure` reads."""
    to = GyroEventDetector().detect(imu).events_.toe_offs
    sd = ToeOffEstimator().params.toe_off_time_sd_ms / 1000.0
    return np.concatenate([to] + [to + sd * x for x in _GH_NODES])


@pytest.mark.parametrize("stance_updates", [False, True])
def test_prepare_in_blocks_is_the_whole_array_computation(monkeypatch, stance_updates):
    imu = synthesize_walk(n_strides=8, rate_hz=200, seed=2, standing_s=1.5).recording.imu("right", "shank")
    kal = ShankKalman(ShankKalmanParams(stance_updates=stance_updates))
    whole = kal.prepare(imu)
    monkeypatch.setattr(skf, "_PREP_BLOCK", 333)
    blocks = kal.prepare(imu)
    assert whole.keys() == blocks.keys()
    for k, v in whole.items():
        np.testing.assert_array_equal(np.asarray(blocks[k]), np.asarray(v), err_msg=k)
    assert whole["static"].sum() > 100  # the standing periods pass the quasi-static gate


@pytest.mark.parametrize("chunk", [777, 4096, skf.CHUNK_SAMPLES])
def test_fit_windows_equals_fit_at_every_queried_time(chunk):
    rec = synthesize_walk(n_strides=30, rate_hz=200, seed=1, standing_s=1.0).recording
    for imu in rec.imus:
        ref = ShankKalman().fit(imu, keep_filtered=False).result_
        ts = _query_times(imu)
        win = ShankKalman().fit_windows(imu, ts, chunk=chunk)
        assert win.n_stride_updates > 20  # the stride-gravity pass ran (the part with a global sum)
        for t in ts:
            m_ref, c_ref = ref.at(t)
            m, c = win.at(t)
            np.testing.assert_allclose(m, m_ref, rtol=0, atol=1e-9)
            np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-9)
        with pytest.raises(Exception, match="outside the windows"):
            win.at(float(imu.time_s[0] + 0.5 * (ts.min() - imu.time_s[0])) if ts.min() - imu.time_s[0] > 1 else -1.0)


def _per_stride(rec, windows: bool):
    right = rec.imu("right", "shank")
    to = GyroEventDetector().detect(right).events_.toe_offs
    kins = segment_kinematics(rec, at_times=to if windows else None)
    kins, _ = calibrate_recording_knees(rec, kins)  # as estimate_initial_conditions: a no-standing side's knee offset
    est = ToeOffEstimator().estimate(to, **kins)
    return np.array([e.mean for e in est.per_stride_]), np.array([e.covariance for e in est.per_stride_]), est.estimate_.mean


def test_same_toe_off_initial_conditions_on_a_20_minute_log():
    rec = _long_recording(20.0)
    m_ref, c_ref, e_ref = _per_stride(rec, windows=False)
    m, c, e = _per_stride(rec, windows=True)
    assert m_ref.shape[0] > 900  # ~1 toe-off a second over 20 minutes (standing every 20 strides)
    np.testing.assert_allclose(m, m_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["synthetic_walk_ros2.mcap", "dorschky_p01_walk.mcap"])
def test_same_toe_off_initial_conditions_on_the_samples(name):
    path = SAMPLES / name
    if not path.exists():
        pytest.skip(f"{path} is not in this checkout")
    rec = open_recording(path)
    if rec.imu("right", "shank") is None:
        pytest.skip(f"{name} has no right shank IMU")
    m_ref, c_ref, e_ref = _per_stride(rec, windows=False)
    m, c, e = _per_stride(rec, windows=True)
    assert m_ref.shape[0] >= 1
    np.testing.assert_allclose(m, m_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c, c_ref, rtol=0, atol=1e-9)
    best = estimate_initial_conditions(rec).best
    np.testing.assert_allclose(best.mean, e_ref, rtol=0, atol=1e-9)  # the recording path uses the windows


@pytest.mark.parametrize("kernels", ["numpy", "numba"])
def test_fit_windows_with_a_gyro_gap_and_odd_blocks(monkeypatch, kernels):
    """Blocks of 2 samples, one sample short of the log and a last block of one sample; a gyro gap
    (non-finite samples skip their update) inside a block boundary: still the whole pass's numbers —
    bit for bit with the sequential numba loops, to round-off (1e-12 of each quantity's scale) with
    the numpy scans, whose blocks of `fusion._kalman_np.BLOCK` then start at other samples."""
    monkeypatch.setattr(skf, "KERNELS", kernels)
    imu = synthesize_walk(n_strides=6, rate_hz=200, seed=4, standing_s=1.0).recording.imu("left", "shank")
    imu.gyro_rad_s[500:520] = np.nan
    ref = ShankKalman().fit(imu, keep_filtered=False).result_
    to = GyroEventDetector().detect(imu).events_.toe_offs
    assert len(to) >= 5  # the windows compared below are there (6 strides: 7 toe-offs, the gap at 2.5 s among them)
    n = imu.n_samples
    tol = 0.0 if kernels == "numba" else 1e-12
    for chunk in (2, 3, n - 1, (n - 1) // 2, 510):
        win = ShankKalman().fit_windows(imu, to, chunk=chunk)
        for t in to:
            for got, want in zip(win.at(t), ref.at(t)):
                np.testing.assert_allclose(got, want, rtol=0, atol=tol * np.abs(want).max())
