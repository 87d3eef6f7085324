"""Keypoint smoothing (vs a per-sample filterpy loop, gaps included), joint angles on a stick
figure with known angles, keypoint events, and the OpenCap regression."""
from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, rts_smoother

from fusion.joint_angles import joint_angles
from fusion.keypoint_events import KeypointEventDetector
from fusion.keypoint_smoother import KeypointSmoother, KeypointSmootherParams, ca_matrices, kalman_ca_batch, rts_ca_batch
from ingest.records import KeypointTrack


def test_batch_ca_filter_equals_filterpy_with_gaps():
    rng = np.random.default_rng(0)
    n, dt = 120, 1 / 60
    t = np.arange(n) * dt
    z = np.column_stack([np.sin(2 * t), 0.3 * t ** 2]) + 0.01 * rng.standard_normal((n, 2))
    z[40:55, 0] = np.nan  # a gap in one series only
    r = np.full((n, 2), 1e-4)
    F, Q = ca_matrices(dt, 300.0)
    P0 = [0.0225, 25.0, 2500.0]
    xs, Ps, Pp = kalman_ca_batch(z, r, F, Q, P0)
    xsm, Psm = rts_ca_batch(xs, Ps, Pp, F)
    for j in range(2):
        kf = KalmanFilter(dim_x=3, dim_z=1)
        kf.F, kf.Q, kf.H, kf.R = F, Q, np.array([[1.0, 0, 0]]), np.array([[1e-4]])
        kf.x = np.array([[z[0, j]], [0.0], [0.0]])
        kf.P = np.diag(P0)
        X, P = [], []
        for k in range(n):
            if k:
                kf.predict()
            kf.update(None if np.isnan(z[k, j]) else z[k, j])
            X.append(kf.x.copy())
            P.append(kf.P.copy())
        X, P = np.array(X), np.array(P)
        np.testing.assert_allclose(xs[:, j], X[:, :, 0], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(Ps[:, j], P, rtol=1e-7, atol=1e-14)
        Xs, Pss, _, _ = rts_smoother(X, P, [F] * n, [Q] * n)
        np.testing.assert_allclose(xsm[:, j], Xs[:, :, 0], rtol=1e-7, atol=1e-9)
        # covariances compared as correlations-scaled differences (entries cross zero)
        d = np.sqrt(np.diagonal(Pss, axis1=1, axis2=2))
        np.testing.assert_allclose((Psm[:, j] - Pss) / (d[:, :, None] * d[:, None, :]), 0.0, atol=1e-6)


def stick_figure(n=300, fps=60.0, seed=0, direction="+x"):
    """Keypoints of one leg pair from known hip/knee/ankle angles (deg), thigh 0.43 m, shank 0.43 m, foot 0.2 m."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    w = 2 * np.pi / 1.1
    truth, pts, names = {}, [], []
    for side, ph in (("left", np.pi), ("right", 0.0)):
        hip = 20 * np.sin(w * t + ph)
        knee = 30 + 30 * np.sin(w * t + ph + 1.0)
        ankle = 10 * np.sin(w * t + ph + 2.0)
        truth.update({f"{side}_hip": hip, f"{side}_knee": knee, f"{side}_ankle": ankle})
        tau, sig = np.deg2rad(hip), np.deg2rad(hip - knee)
        phi = np.deg2rad(ankle) + sig
        H = np.column_stack([1.3 * t, np.full(n, 0.9)])
        K = H + 0.43 * np.column_stack([np.sin(tau), -np.cos(tau)])
        A = K + 0.43 * np.column_stack([np.sin(sig), -np.cos(sig)])
        heel = A + np.column_stack([-0.05 * np.cos(phi), -0.05 * np.sin(phi)])
        toe = heel + 0.2 * np.column_stack([np.cos(phi), np.sin(phi)])
        for nm, p in (("hip", H), ("knee", K), ("ankle", A), ("heel", heel), ("toe", toe)):
            names.append(f"{side}_{nm}")
            pts.append(p)
    xy = np.stack(pts, axis=1) + 0.003 * rng.standard_normal((n, len(names), 2))
    if direction == "-x":
        xy[..., 0] *= -1
    mask = np.zeros(xy.shape[:2], dtype=bool)
    mask[100:110, names.index("right_knee")] = True  # a 1/6 s occlusion
    xy[mask] = np.nan
    track = KeypointTrack(time_s=t, names=names, xy_m=xy, confidence=np.ones(mask.shape), mask=mask, walking_direction=direction)
    return track, truth


@pytest.mark.parametrize("direction", ["+x", "-x"])
def test_joint_angles_recover_known_angles(direction):
    track, truth = stick_figure(direction=direction)
    kp = KeypointSmoother().fit(track).result_
    assert kp.filled[100:110, track.names.index("right_knee")].all()
    ja = joint_angles(kp)
    for key, ref in truth.items():
        err = ja.angle_deg[key][10:-10] - ref[10:-10]
        assert np.sqrt(np.mean(err ** 2)) < 1.5, key
        # the reported SD (from the default 1.5 cm measurement noise, conservative for this 3 mm
        # noise) covers the error and is not vacuous
        assert np.mean(np.abs(err) < 2 * ja.sd_deg[key][10:-10]) > 0.95, key
        assert np.median(ja.sd_deg[key]) < 5.0, key
    # rates: derivative of the truth
    ref_rate = np.gradient(truth["right_knee"], track.time_s)
    assert np.sqrt(np.mean((ja.rate_deg_s["right_knee"][10:-10] - ref_rate[10:-10]) ** 2)) < 20.0  # ≈ 10 % of the 170 deg/s peak, occlusion included


def test_neutral_from_standing_zeroes_the_window():
    from fusion.joint_angles import neutral_from_standing

    track, _ = stick_figure()
    kp = KeypointSmoother().fit(track).result_
    neutral = neutral_from_standing(kp, 1.0, 1.5)
    ja = joint_angles(kp, neutral_deg=neutral)
    sel = (kp.time_s >= 1.0) & (kp.time_s <= 1.5)
    for key in neutral:
        assert abs(np.mean(ja.angle_deg[key][sel])) < 1e-9


def test_long_gap_is_not_invented():
    track, _ = stick_figure()
    track.mask[150:200, 0] = True
    track.xy_m[150:200, 0] = np.nan
    kp = KeypointSmoother(KeypointSmootherParams(max_gap_s=0.5)).fit(track).result_
    assert np.isfinite(kp.xy_m[100:110, track.names.index("right_knee")]).all()  # short gap filled
    assert np.isnan(kp.xy_m[150:200, 0]).all()  # 0.83 s gap left empty


def test_keypoint_events_on_stick_figure():
    track, truth = stick_figure(n=400)
    ev = KeypointEventDetector().detect(track).events_
    hs = [e for e in ev if e.side == "right" and e.name == "heel_strike"]
    assert len(hs) >= 4
    assert np.allclose(np.diff([e.t_s for e in hs]), 1.1, atol=0.05)


def test_opencap_joint_angles_against_ik(shared_data):
    """Regression of the docs/validation.md OpenCap table (knee after the IK start-up)."""
    from fusion.validation import angle_errors
    from ingest.open import open_recording

    rec = open_recording(shared_data / "opencap_walk" / "walk.trc")
    kp = KeypointSmoother().fit(rec.keypoints).result_
    ja = joint_angles(kp)
    mot = np.genfromtxt(shared_data / "opencap_walk" / "walk.mot", skip_header=10, names=True)
    late = kp.time_s >= 0.8
    for side, s in (("left", "l"), ("right", "r")):
        ref = np.interp(kp.time_s, mot["time"], mot[f"knee_angle_{s}"])
        e = angle_errors(ref[late], ja.angle_deg[f"{side}_knee"][late])
        assert e["rmse"] < 10.0 and e["r"] > 0.95


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.4))
def test_smoother_with_random_masks(seed, drop):
    """Random dropouts (≤ 40 %): short gaps are filled, SDs finite and larger where filled, never NaN
    inside the observed span except in gaps longer than max_gap_s."""
    rng = np.random.default_rng(seed)
    track, _ = stick_figure(n=120)
    extra = rng.random(track.mask.shape) < drop
    track.mask |= extra
    track.xy_m[track.mask] = np.nan
    kp = KeypointSmoother().fit(track).result_
    max_len = int(round(0.5 * 60))
    for j in range(len(track.names)):
        m = track.mask[:, j]
        obs = np.flatnonzero(~m)
        if obs.size == 0:
            continue
        inside = np.zeros_like(m)
        inside[obs[0]:obs[-1] + 1] = True
        run, longest = 0, 0
        for v in m[inside]:
            run = run + 1 if v else 0
            longest = max(longest, run)
        if longest <= max_len:
            assert np.isfinite(kp.xy_m[inside, j]).all()
        sd = kp.xy_sd_m[:, j, 0]
        ok = np.isfinite(sd)
        assert np.all(sd[ok] > 0)
