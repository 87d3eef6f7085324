"""ShankKalman: the batch pass is filterpy's KalmanFilter + rts_smoother to round-off, and it recovers
the synthetic shank angle, rate and gyro bias within its reported uncertainty."""
from __future__ import annotations

import json

import numpy as np
import pytest
from filterpy.kalman import rts_smoother

from fusion.errors import FusionError
from fusion.shank_kf import ShankKalman, ShankKalmanParams
from ingest.records import ImuRecording
from test_fusion_helpers import synth_shank


def filterpy_loop(kal: ShankKalman, prep: dict):
    """Per-sample filterpy reference: predict (from sample 1 on) + one update with the rows of H
    that have a finite measurement."""
    kf = kal.filterpy_filter(prep["dt"], prep["x0"], prep["P0"])
    H_full, R_full = kf.H.copy(), kf.R.copy()
    xs, Ps = [], []
    for k, (g, a) in enumerate(zip(prep["gyro"], prep["z_acc"])):
        if k:
            kf.predict()
        rows = [i for i, v in enumerate((g, a)) if np.isfinite(v)]
        if rows:
            z = np.array([[(g, a)[i]] for i in rows])
            R = R_full.copy()
            if np.isfinite(a):
                R[1, 1] = prep["r_acc"][k]  # quasi-static or (looser) mid-stance noise
            kf.update(z, R=R[np.ix_(rows, rows)], H=H_full[rows])
        xs.append(kf.x.ravel().copy())
        Ps.append(kf.P.copy())
    return np.array(xs), np.array(Ps), kf


def test_batch_pass_equals_filterpy_per_sample_loop():
    imu, _ = synth_shank(n_strides=4, seed=3, standing_s=1.5)
    kal = ShankKalman(ShankKalmanParams(stance_updates=True))  # both accelerometer gates, two noise levels
    prep = kal.prepare(imu)
    prep["gyro"][100] = np.nan  # a dropped gyro sample: predict-only there
    xs_ref, Ps_ref, kf = filterpy_loop(kal, prep)
    xs, Ps, Pp = kal.forward(prep["gyro"], prep["z_acc"], prep["dt"], prep["x0"], prep["P0"], prep["r_acc"])
    assert prep["static"].sum() > 100 and prep["stance"].sum() > 20  # both accelerometer updates are exercised
    np.testing.assert_allclose(xs, xs_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Ps, Ps_ref, rtol=1e-7, atol=1e-15)
    xsm_ref, Psm_ref, _, _ = rts_smoother(xs_ref.reshape(-1, 3, 1), Ps_ref, [kf.F] * len(xs_ref), [kf.Q] * len(xs_ref))
    xsm, Psm = kal.smooth(xs, Ps, Pp, prep["dt"])
    np.testing.assert_allclose(xsm, xsm_ref[:, :, 0], rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(Psm, Psm_ref, rtol=1e-6, atol=1e-14)


@pytest.mark.parametrize("seed", [0, 1])
def test_recovers_synthetic_angle_rate_and_bias_within_reported_sd(seed):
    imu, truth = synth_shank(n_strides=25, seed=seed, bias_deg_s=0.8, mount_tilt_deg=3.0)
    kin = ShankKalman().fit(imu).result_
    err = kin.angle_deg - truth["angle_deg"]
    rate_err = kin.rate_deg_s - truth["rate_deg_s"]
    assert kin.calibrated_from_standing and abs(kin.mounting_offset_deg - 3.0) < 1.0
    assert np.sqrt(np.mean(err**2)) < 2.0
    assert np.sqrt(np.mean(rate_err**2)) < 1.0
    assert abs(kin.bias_deg_s[-1] - 0.8) < 0.1
    # coverage: the ±2 SD band holds the truth at ≥ 90 % of the samples (angle) / ≥ 93 % (rate)
    assert np.mean(np.abs(err) < 2 * kin.angle_sd_deg) > 0.90
    assert np.mean(np.abs(rate_err) < 2 * kin.rate_sd_deg_s) > 0.93
    # the reported SD is not vacuous
    assert np.median(kin.angle_sd_deg) < 5.0


def test_params_are_data():
    p = ShankKalmanParams(acc_angle_noise_deg=3.0)
    assert ShankKalmanParams.from_dict(json.loads(p.to_json())) == p
    assert "acc_angle_noise_deg=3.0" in repr(p)
    with pytest.raises(FusionError, match="acc_angle_noise_deg"):
        ShankKalmanParams(acc_angle_noise_deg=-1)
    with pytest.raises(FusionError, match="unknown parameter"):
        ShankKalmanParams.from_dict({"nope": 1})


def test_bad_input_names_the_sensor():
    t = np.arange(50) / 100.0
    imu = ImuRecording("/imu/left", "left", "shank", t, np.zeros((50, 3)), np.zeros((49, 3)))
    with pytest.raises(FusionError, match="/imu/left.*acc"):
        ShankKalman().fit(imu)
    t2 = t.copy()
    t2[10:] += 0.05
    imu = ImuRecording("/imu/left", "left", "shank", t2, np.zeros((50, 3)), np.zeros((50, 3)))
    with pytest.raises(FusionError, match="not uniform"):
        ShankKalman().fit(imu)


def test_gaps_in_real_shaped_input_keep_covariance_positive():
    imu, truth = synth_shank(n_strides=6, seed=7)
    gyro = imu.gyro_rad_s.copy()
    acc = imu.acc_m_s2.copy()
    gyro[500:520] = np.nan   # a 0.2 s gyro dropout
    acc[300:900:7] = np.nan  # scattered accelerometer dropouts
    holed = ImuRecording(imu.topic, imu.side, "shank", imu.time_s, gyro, acc)
    kin = ShankKalman().fit(holed).result_
    assert np.isfinite(kin.angle_deg).all() and np.isfinite(kin.covariance_deg).all()
    assert np.all(np.linalg.eigvalsh(kin.covariance_deg) > -1e-9)
    # inside the gyro dropout the angle is uncertain but still close to the truth
    assert np.max(np.abs(kin.angle_deg[500:520] - truth["angle_deg"][500:520])) < 4 * np.max(kin.angle_sd_deg[500:520])


@pytest.mark.parametrize("rate_hz", [100.0, 200.0])
def test_ingest_synthetic_walk_angle_and_calibration(rate_hz):
    """Against ingest's independent generator (accelerometer from the sensor point's trajectory,
    mounting misalignment, mirrored left sensor): standing calibration found at both rates, angle
    within ~1° RMS, reported SD about right (≥ 90 % inside ±1.96 SD — measured 93–100 %: at 200 Hz
    a ≈ 1.4° error from the walk's fade-in stride is slightly beyond the ≈ 0.7° SD — and not ≫ the
    error)."""
    from ingest.synthetic import synthesize_walk

    w = synthesize_walk(n_strides=20, rate_hz=rate_hz, seed=21)
    for side in ("left", "right"):
        kin = ShankKalman().fit(w.recording.imu(side)).result_
        assert kin.calibrated_from_standing
        assert abs(kin.mounting_offset_deg - w.truth_misalignment_deg[side]) < 0.5
        m = (w.truth_time_s > w.walking_interval_s[0]) & (w.truth_time_s < w.walking_interval_s[1])
        err = (kin.angle_deg - w.truth_shank_angle_deg[side])[m]
        assert np.sqrt(np.mean(err ** 2)) < 1.5
        assert np.mean(np.abs(err) < 1.96 * kin.angle_sd_deg[m]) >= 0.90
        assert np.median(kin.angle_sd_deg[m]) < 4.0


@pytest.mark.parametrize("seed", [21, 22])
def test_stride_gravity_calibrates_a_walk_without_standing(seed):
    """No standing in the log (ingest's generator, its standing cut away): the angle's offset comes
    from the steady strides' mean specific force (`stride_gravity_updates`). The filter's zero is
    then the sensor's own vertical, so its angle is the truth plus the mounting misalignment; without
    the stride updates that constant is unknown (the first sample's inclination, in mid-walk)."""
    from ingest.records import ImuRecording
    from ingest.synthetic import synthesize_walk

    w = synthesize_walk(n_strides=20, rate_hz=100.0, seed=seed)
    a, b = w.walking_interval_s
    m = (w.truth_time_s > a + 0.5) & (w.truth_time_s < b - 0.5)
    for side in ("left", "right"):
        imu = w.recording.imu(side)
        cut = ImuRecording(imu.topic, imu.side, imu.segment, imu.time_s[m], imu.gyro_rad_s[m], imu.acc_m_s2[m],
                           ml_axis=imu.ml_axis, ml_sign=imu.ml_sign, long_axis=imu.long_axis, long_sign=imu.long_sign)
        truth = w.truth_shank_angle_deg[side][m] + w.truth_misalignment_deg[side]
        on = ShankKalman().fit(cut)
        off = ShankKalman(ShankKalmanParams(stride_gravity_updates=False)).fit(cut).result_
        kin = on.result_
        assert not kin.calibrated_from_standing and len(on.steady_strides(on.prepare(cut))) >= 12
        err = kin.angle_deg - truth
        assert np.sqrt(np.mean(err ** 2)) < 1.5 and abs(np.mean(err)) < 1.0
        assert np.mean(np.abs(err) < 1.96 * kin.angle_sd_deg) >= 0.9
        assert np.median(kin.angle_sd_deg) < 2.0 < np.median(off.angle_sd_deg)  # the data, not the initial SD, decide
