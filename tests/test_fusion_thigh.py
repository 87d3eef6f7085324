"""Thigh IMUs in the toe-off estimate (issue 11 item 2): with both thighs and the right shank all six
initial conditions are measured; the per-stride estimates follow what the thigh and shank gyros
say directly (slope ≈ 1) on the real Marpino walks; the data share and the prior-dominated flag."""
from __future__ import annotations

import numpy as np
import pytest

from fusion.initial_conditions import Prior, ToeOffEstimator, ToeOffParams
from fusion.shank_kf import ShankKinematics
from model.state import IC_NAMES

STRAIGHT_WALKS = ("Young_20180518_1", "Young_20180713_2", "Elderly_20180417_10", "Elderly_20180605_2")


def kinematics(side, t, angle, rate, angle_sd=0.5, rate_sd=2.0):
    n = t.size
    cov = np.zeros((n, 3, 3))
    cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2] = angle_sd**2, rate_sd**2, 0.01
    return ShankKinematics(side=side, topic=f"/imu/{side}", time_s=t, angle_deg=angle, rate_deg_s=rate,
                           bias_deg_s=np.zeros(n), covariance_deg=cov, static_mask=np.zeros(n, bool),
                           stance_mask=np.zeros(n, bool), gyro_deg_s=rate, mounting_offset_deg=0.0,
                           calibrated_from_standing=True, smoothed=True)


def sine_segments(truth):
    """Four segments whose angle and rate at t = 1 s are a given state (a sinusoid through it)."""
    t = np.linspace(0.0, 2.0, 401)
    w = 2 * np.pi / 1.1

    def seg(side, a, r):  # a + r/w sin(w(t-1)) passes (a, r) at t = 1 (plus curvature elsewhere)
        return kinematics(side, t, a + r / w * np.sin(w * (t - 1)), r * np.cos(w * (t - 1)))

    th11, th21, th22, d11, d21, d22 = truth
    return dict(left_thigh=seg("left_thigh", th11, d11), right_thigh=seg("right_thigh", th21, d21),
                right=seg("right", th21 - th22, d21 - d22), left=seg("left", th11 - 21.11, d11 - 48.3))


def test_thighs_make_every_component_measured_and_recover_the_state():
    truth = np.array([30.0, -15.0, 60.0, 40.0, 10.0, 150.0])  # far from Winter's prior on purpose
    kins = sine_segments(truth)
    est = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=1.0)).estimate([1.0], **kins).per_stride_[0]
    assert est.source == ("measured",) * 6
    # each component within 5 % of its distance from the prior (the prior still pulls, a little)
    prior = np.array(Prior().mean)
    assert np.all(np.abs(est.mean - truth) <= 0.05 * np.abs(truth - prior) + 0.1), est.mean
    assert np.all(est.data_share > 0.9) and not est.prior_dominated.any()
    d = est.to_dict()
    assert d["prior_dominated"] == [] and set(d["data_share"]) == set(IC_NAMES)
    # without thighs: the split between hip and knee is the prior's; θ11's rate is nearly prior
    only = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=1.0)).estimate([1.0], right=kins["right"]).per_stride_[0]
    assert only.source == ("prior", "partial", "partial", "prior", "partial", "partial")
    assert only.data_share[0] == pytest.approx(0.0) and only.data_share[3] == pytest.approx(0.0)
    assert list(only.prior_dominated[[0, 3]]) == [True, True]
    assert "PRIOR-DOMINATED" in only.summary_lines()[0] and "PRIOR-DOMINATED" not in est.summary_lines()[0]


def test_timing_is_a_consider_term():
    # the reported covariance grows with the timing SD, the mean and the data share do not move
    kins = sine_segments(np.array(Prior().mean) + 10.0)
    a = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=1.0)).estimate([1.0], **kins).per_stride_[0]
    b = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=60.0)).estimate([1.0], **kins).per_stride_[0]
    assert np.allclose(a.mean, b.mean) and np.allclose(a.data_share, b.data_share)
    assert np.all(b.sd >= a.sd) and b.sd[5] > 3 * a.sd[5]
    # the former behaviour (timing in the update) is still there and pulls towards the prior
    c = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=60.0, timing_in_update=True)).estimate([1.0], **kins).per_stride_[0]
    pm, psd = np.array(Prior().mean), np.array(Prior().sd)
    assert np.sum(np.abs(c.mean - pm) / psd) < 0.9 * np.sum(np.abs(b.mean - pm) / psd)


def marpino_pairs(shared_data, thighs: bool):
    from ingest.table import read_marpino_csv
    from fusion.events import GyroEventDetector
    from fusion.recording import segment_kinematics

    est, ref, sd = [], [], []
    for name in STRAIGHT_WALKS:
        rec = read_marpino_csv(shared_data / "marpino_walking_dataset" / "csv" / f"{name}.csv")
        k = segment_kinematics(rec)
        to = GyroEventDetector().detect(rec.imu("right", "shank")).events_.toe_offs
        use = k if thighs else {s: k[s] for s in ("right", "left")}
        for e in ToeOffEstimator().estimate(to, **use).per_stride_:
            lt, rt, rs = (k[s].at(e.t_s)[0] for s in ("left_thigh", "right_thigh", "right"))
            ref.append([lt[0], rt[0], rt[0] - rs[0], lt[1], rt[1], rt[1] - rs[1]])
            est.append(e.mean)
            sd.append(e.sd)
    return np.array(est), np.array(ref), np.array(sd)


def test_marpino_estimates_follow_the_thigh_and_shank_gyros(shared_data):
    est, ref, sd = marpino_pairs(shared_data, thighs=True)
    assert len(est) >= 15
    slopes = np.array([np.polyfit(ref[:, i], est[:, i], 1)[0] for i in range(6)])
    assert np.all(slopes >= 0.8), dict(zip(IC_NAMES, slopes))
    assert np.all(np.mean(np.abs(est - ref) < 1.96 * sd, axis=0) >= 0.9)
    # the same walks without the thighs: the hip/knee split is the prior's, slopes far below 0.8
    est0, ref0, _ = marpino_pairs(shared_data, thighs=False)
    slopes0 = np.array([np.polyfit(ref0[:, i], est0[:, i], 1)[0] for i in range(6)])
    assert np.all(slopes0[[1, 2, 4]] < 0.6), dict(zip(IC_NAMES, slopes0))


def test_outside_table1_names_the_components():
    from model.grid import PAPER_IC_RANGES

    truth = np.array([20.0, -10.0, 30.0, -20.0, 150.0, 300.0])  # θ̇11 above −100, θ̇22 above 275
    est = ToeOffEstimator(ToeOffParams(toe_off_time_sd_ms=1.0)).estimate([1.0], **sine_segments(truth)).per_stride_[0]
    out = est.outside_table1()
    assert [o["name"] for o in out] == ["dtheta11", "dtheta22"]
    assert out[0]["range"] == [min(PAPER_IC_RANGES["dtheta11"][:2]), max(PAPER_IC_RANGES["dtheta11"][:2])]
    assert out[0]["beyond"] > 0 and out[1]["beyond"] > 0  # above the upper bounds, in SDs
    assert est.to_dict()["outside_table1"] == out
    assert sum("outside Table 1" in line for line in est.summary_lines()) == 2


def test_kalman_update_is_filterpys_and_the_closed_form():
    from fusion.initial_conditions import kalman_update

    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6))
    P = A @ A.T + 6 * np.eye(6)
    H = rng.standard_normal((4, 6))
    B = rng.standard_normal((4, 4))
    R = B @ B.T + np.eye(4)
    m, z = rng.standard_normal(6), rng.standard_normal(4)
    x, Pp, K = kalman_update(m, P, z, R, H, return_gain=True)
    # information form: P⁺ = (P⁻¹ + Hᵀ R⁻¹ H)⁻¹, x⁺ = P⁺ (P⁻¹ m + Hᵀ R⁻¹ z)
    info = np.linalg.inv(P) + H.T @ np.linalg.solve(R, H)
    P_ref = np.linalg.inv(info)
    x_ref = P_ref @ (np.linalg.solve(P, m) + H.T @ np.linalg.solve(R, z))
    assert np.allclose(Pp, P_ref, rtol=1e-9, atol=1e-12) and np.allclose(x, x_ref, rtol=1e-9, atol=1e-12)
    assert np.allclose(K, P @ H.T @ np.linalg.inv(H @ P @ H.T + R))
    from filterpy.kalman import update  # the reference the written-out Joseph form must equal

    xf, Pf, _, Kf, _, _ = update(m, P, z, R, H, return_all=True)
    assert np.allclose(x, xf, rtol=1e-12, atol=1e-12) and np.allclose(Pp, Pf, rtol=1e-12, atol=1e-12)
    assert np.allclose(K, Kf, rtol=1e-12, atol=1e-12)
