"""A small synthetic shank-IMU generator for the fusion tests (independent of ingest's generator):
the shank's sagittal angle is Winter's normative hip − knee curve (5 harmonics), strides with a
random period, a standing period at both ends, a constant gyro bias, white noise, a mounting tilt,
and the accelerometer seeing gravity plus the tangential/centripetal acceleration of a sensor 0.2 m
from the rotation centre."""
from __future__ import annotations

import numpy as np

from ingest.records import ImuRecording

# shank inclination (deg) = hip − knee from Winter's normative curve, as rfft harmonics (amp, phase)
_MEAN = -17.788
_HARM = [(24.728, -0.6799), (15.97, 0.6689), (3.535, 1.3427), (1.469, 0.7029), (0.841, 1.3876)]
TOE_OFF_FRACTION = 0.62


def shank_curve(p: np.ndarray) -> np.ndarray:
    """Shank angle (deg) at gait-cycle fraction p (0 = heel strike of that side)."""
    out = np.full_like(p, _MEAN, dtype=float)
    for k, (amp, ph) in enumerate(_HARM, start=1):
        out += amp * np.cos(2 * np.pi * k * p + ph)
    return out


def synth_shank(side="right", n_strides=20, rate_hz=100.0, stride_s=1.1, stride_sd_s=0.03, bias_deg_s=0.8,
                gyro_noise_deg_s=0.5, acc_noise_m_s2=0.05, standing_s=2.0, mount_tilt_deg=3.0, phase=0.0,
                seed=0, t0_s=0.0):
    """(ImuRecording, truth) with truth = dict(time_s, angle_deg, rate_deg_s, hs_t_s, to_t_s)."""
    rng = np.random.default_rng(seed)
    periods = np.clip(stride_s + stride_sd_s * rng.standard_normal(n_strides + 2), 0.6, 2.0)
    # phase p(t) piecewise-linear inside each stride; walking spans [standing_s, standing_s + sum]
    edges = standing_s + np.concatenate([[0.0], np.cumsum(periods)])
    t_end = edges[-1] + standing_s
    over = 10
    tf = np.arange(0.0, t_end, 1.0 / (rate_hz * over))
    k = np.clip(np.searchsorted(edges, tf, side="right") - 1, 0, len(periods) - 1)
    frac = (tf - edges[k]) / periods[k]
    p = k + frac + phase
    ramp_s = 0.6
    w = np.clip((tf - standing_s) / ramp_s, 0, 1) * np.clip((edges[-1] - tf) / ramp_s, 0, 1)
    w = w * w * (3 - 2 * w)  # smoothstep
    phi_f = w * shank_curve(p % 1.0)  # the ramp leaves the standing angle at 0 (neutral)
    rate_f = np.gradient(phi_f, tf)
    acc_f = np.gradient(rate_f, tf)
    t = tf[::over]
    phi, rate, alpha = phi_f[::over], rate_f[::over], acc_f[::over]
    n = t.size
    g, r = 9.81, 0.2
    tilt = np.deg2rad(phi + mount_tilt_deg)
    f_long = g * np.cos(tilt) - r * np.deg2rad(rate) ** 2
    f_ap = g * np.sin(tilt) + r * np.deg2rad(alpha)
    # sensor frame: x = long (up), z = medio-lateral (forward rotation +), anterior = x × z = −y
    acc = np.zeros((n, 3))
    acc[:, 0] = f_long
    acc[:, 1] = -f_ap
    acc += acc_noise_m_s2 * rng.standard_normal((n, 3))
    gyro = np.zeros((n, 3))
    gyro[:, 2] = np.deg2rad(rate + bias_deg_s + gyro_noise_deg_s * rng.standard_normal(n))
    gyro[:, :2] = np.deg2rad(gyro_noise_deg_s * rng.standard_normal((n, 2)))
    # events: heel strike where p crosses an integer, toe-off at integer + TOE_OFF_FRACTION (walking strides only)
    cycles = np.arange(np.ceil(phase), n_strides + 2 + phase)
    def when(target):
        ts = np.interp(target, p, tf)
        ok = (target > p[0]) & (target < p[-1]) & (ts > standing_s + ramp_s) & (ts < edges[-1] - ramp_s)
        return ts[ok]
    hs = when(cycles)
    to = when(cycles + TOE_OFF_FRACTION)
    imu = ImuRecording(topic=f"/synthetic/{side}_shank", side=side, segment="shank", time_s=t + t0_s,
                       gyro_rad_s=gyro, acc_m_s2=acc, ml_axis=2, ml_sign=1.0, long_axis=0, long_sign=1.0)
    truth = {"time_s": t + t0_s, "angle_deg": phi, "rate_deg_s": rate, "hs_t_s": hs + t0_s, "to_t_s": to + t0_s}
    return imu, truth


def test_synthetic_generator_is_consistent():
    imu, truth = synth_shank(n_strides=5, seed=1)
    # the gyro integrates to the angle (bias removed)
    rate = np.rad2deg(imu.sagittal_gyro_rad_s) - 0.8
    integ = np.concatenate([[0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) / 100.0)])
    assert np.max(np.abs(integ - truth["angle_deg"])) < 2.0
    assert len(truth["hs_t_s"]) >= 4 and len(truth["to_t_s"]) >= 4
