"""Toe-off initial conditions: coverage of the synthetic truth over many strides, which components
are measured, and the Kalman fusion of two estimates."""
from __future__ import annotations

import numpy as np
import pytest

from fusion.events import GyroEventDetector
from fusion.initial_conditions import Prior, ToeOffEstimate, ToeOffEstimator, fuse
from fusion.shank_kf import ShankKalman
from ingest.synthetic import synthesize_walk
from model.state import IC_NAMES


@pytest.fixture(scope="module")
def walks():
    out = []
    for seed in (11, 12, 13):
        w = synthesize_walk(n_strides=25, rate_hz=100.0, seed=seed)
        kins = {s: ShankKalman().fit(w.recording.imu(s)).result_ for s in ("left", "right")}
        to = GyroEventDetector().detect(w.recording.imu("right")).events_.toe_offs
        out.append((w, kins, to))
    return out


def paired(est, w):
    tt = np.array([ic["t_s"] for ic in w.truth_initial_conditions])
    X = w.truth_initial_conditions_array
    for e in est.per_stride_:
        j = int(np.argmin(np.abs(tt - e.t_s)))
        if abs(tt[j] - e.t_s) < 0.15:
            yield e, X[j]


@pytest.mark.parametrize("shift_sd", [0.0, 1.0])
def test_per_stride_coverage_over_many_strides(walks, shift_sd):
    # a prior pulled 1 SD off Winter's means must not break coverage: the measured parts correct it
    p0 = Prior()
    prior = Prior(mean=tuple(np.array(p0.mean) + shift_sd * np.array(p0.sd)), sd=p0.sd)
    z, zc = [], []
    for w, kins, to in walks:
        est = ToeOffEstimator(prior=prior).estimate(to, right=kins["right"], left=kins["left"])
        for e, x in paired(est, w):
            z.append((e.mean - x) / e.sd)
            # the measured combination (right shank angle θ21 − θ22) on its own
            h = np.array([0, 1, -1, 0, 0, 0.0])
            zc.append(h @ (e.mean - x) / np.sqrt(h @ e.covariance @ h))
    z, zc = np.array(z), np.array(zc)
    assert len(z) >= 60
    coverage = np.mean(np.abs(z) < 1.96, axis=0)
    assert np.all(coverage >= 0.85), dict(zip(IC_NAMES, coverage))
    assert np.mean(np.abs(zc) < 1.96) >= 0.9
    # not vacuous: the measured shank angle is known to better than the prior (hip 6°, knee 8° ⇒ 10°)
    assert np.median([np.sqrt(np.array([0, 1, -1, 0, 0, 0.0]) @ e.covariance @ np.array([0, 1, -1, 0, 0, 0.0]))
                      for e in est.per_stride_]) < 10.0  # ≈ 9°: mostly the 40 ms toe-off timing SD × 173 deg/s


def test_sources_and_recording_mean(walks):
    w, kins, to = walks[0]
    both = ToeOffEstimator().estimate(to, right=kins["right"], left=kins["left"])
    assert both.estimate_.source == ("measured", "partial", "partial", "measured", "partial", "partial")
    right_only = ToeOffEstimator().estimate(to, right=kins["right"])
    assert right_only.estimate_.source == ("prior", "partial", "partial", "prior", "partial", "partial")
    assert list(right_only.estimate_.measured) == [False, True, True, False, True, True]
    # prior-only components keep the prior's SD; measured ones shrink below it
    assert np.isclose(right_only.estimate_.sd[0], Prior().sd[0])
    assert both.estimate_.sd[0] < Prior().sd[0]
    # the recording mean covers the mean of the truth
    rec = both.estimate_
    truth = w.truth_initial_conditions_array.mean(axis=0)
    assert np.all(np.abs(rec.mean - truth) < 2 * rec.sd)
    assert rec.n_strides >= 20
    ic = rec.as_initial_conditions()
    assert np.allclose(ic.as_array(), rec.mean)
    assert set(rec.to_dict()["source"]) == set(IC_NAMES)


def test_fuse_is_a_kalman_update():
    a = ToeOffEstimate(np.zeros(6), np.diag([4.0] * 6), ("measured",) * 6, uses_prior=False)
    b = ToeOffEstimate(np.full(6, 2.0), np.diag([4.0] * 6), ("measured",) * 6, uses_prior=False)
    f = fuse(a, b)
    assert np.allclose(f.mean, 1.0) and np.allclose(np.diag(f.covariance), 2.0)
    # both carrying the same prior: the prior is not counted twice
    pr = Prior()
    pa = ToeOffEstimate(np.array(pr.mean), pr.covariance, ("prior",) * 6, prior=pr)
    pb = ToeOffEstimate(np.array(pr.mean), pr.covariance, ("prior",) * 6, prior=pr)
    f = fuse(pa, pb)
    assert np.allclose(f.covariance, pr.covariance, rtol=1e-6)
    assert f.source == ("prior",) * 6


def test_recording_level_initial_conditions_from_the_sample_mcap():
    import json
    from pathlib import Path

    from fusion.recording import initial_conditions
    from ingest.open import open_recording

    sample = Path(__file__).resolve().parents[1] / "sample_data"
    rec = open_recording(sample / "synthetic_walk_ros2.mcap")
    res = initial_conditions(rec)
    truth = np.array([ic["x"] for ic in json.loads((sample / "synthetic_walk_ros2.truth.json").read_text())["initial_conditions"]])
    assert res.imu is not None and res.keypoints == []
    assert np.all(np.abs(res.best.mean - truth.mean(axis=0)) < 2 * res.best.sd)
    assert res.best.n_strides >= 8


def test_recording_without_shank_or_keypoints_is_a_fusion_error():
    from fusion.errors import FusionError
    from fusion.recording import detect_events, initial_conditions
    from ingest.records import ImuRecording, Recording

    t = np.arange(200) / 100
    rec = Recording(path="thigh_only.csv", imus=[ImuRecording("/imu/thigh", "left", "thigh", t, np.zeros((200, 3)), np.zeros((200, 3)))])
    with pytest.raises(FusionError, match="thigh_only.csv.*no shank IMU"):
        detect_events(rec)
    with pytest.raises(FusionError, match="thigh_only.csv"):
        initial_conditions(rec)
