"""Smoothing of keypoint tracks: a constant-acceleration Kalman filter + RTS smoother per
coordinate, tolerant of masked samples.

Each coordinate (x, y of every keypoint) has state [p, v, a] (m, m/s, m/s²), process noise from a
white jerk of density ``jerk_density_m_s3_rthz`` (filterpy's ``Q_continuous_white_noise``
form), and a position measurement with SD ``position_noise_m / sqrt(confidence)``. Masked or NaN
samples are predict-only steps (filterpy's ``batch_filter`` cannot take NaN, so the pass is written
here; a test checks it against a per-sample filterpy loop). Inside a gap longer than
``max_gap_s`` the estimate is set to NaN: it is extrapolation, not smoothing.

All coordinates are filtered at once (the loop runs over frames, vectorised over coordinates).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ingest.records import KeypointTrack

from ._params import ParamsMixin
from .errors import FusionError


@dataclass(frozen=True)
class KeypointSmootherParams(ParamsMixin):
    """Defaults for triangulated/2-D pose keypoints at 30–120 fps in metres: 1.5 cm measurement
    noise and a jerk density of 300 m/s³/√Hz (a foot's acceleration changes by ~100 m/s² within
    ~0.1 s at heel strike)."""

    position_noise_m: float = 0.015
    jerk_density_m_s3_rthz: float = 300.0
    min_confidence: float = 0.05
    max_gap_s: float = 0.5
    initial_velocity_sd_m_s: float = 5.0
    initial_accel_sd_m_s2: float = 50.0

    def __post_init__(self) -> None:
        for name in ("position_noise_m", "jerk_density_m_s3_rthz", "min_confidence", "max_gap_s",
                     "initial_velocity_sd_m_s", "initial_accel_sd_m_s2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FusionError(f"KeypointSmootherParams.{name}={v!r}: expected a positive finite number")


@dataclass
class SmoothedKeypoints:
    """Smoothed positions/velocities/accelerations (n_frames, n_points, 2) and their SDs;
    ``filled`` marks samples that were masked in the input but estimated here."""

    time_s: np.ndarray
    names: list[str]
    xy_m: np.ndarray
    velocity_m_s: np.ndarray
    accel_m_s2: np.ndarray
    xy_sd_m: np.ndarray
    velocity_sd_m_s: np.ndarray
    filled: np.ndarray
    walking_direction: str = "+x"
    params: KeypointSmootherParams = field(default_factory=KeypointSmootherParams)

    def point(self, name: str) -> np.ndarray:
        return self.xy_m[:, self._index(name)]

    def velocity(self, name: str) -> np.ndarray:
        return self.velocity_m_s[:, self._index(name)]

    def sd(self, name: str) -> np.ndarray:
        return self.xy_sd_m[:, self._index(name)]

    def velocity_sd(self, name: str) -> np.ndarray:
        return self.velocity_sd_m_s[:, self._index(name)]

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise FusionError(f"keypoint {name!r} not in the smoothed track (has {', '.join(self.names)})") from None


def ca_matrices(dt: float, jerk_density: float) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the constant-acceleration model (continuous white jerk of PSD q = density²)."""
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    q = jerk_density**2
    Q = q * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2], [dt**3 / 6, dt**2 / 2, dt]])
    return F, Q


def kalman_ca_batch(z: np.ndarray, r: np.ndarray, F: np.ndarray, Q: np.ndarray, P0_diag) -> tuple:
    """Forward CA filter over frames for m independent series at once.

    z (n, m) positions (NaN = no measurement), r (n, m) measurement variances. Returns posterior
    x (n, m, 3), P (n, m, 3, 3) and prior P (n, m, 3, 3). Sample 0: update of x0 = [z0, 0, 0]
    (the first finite value), later samples: predict + update."""
    n, m = z.shape
    first = np.array([z[np.flatnonzero(np.isfinite(z[:, j]))[0], j] if np.isfinite(z[:, j]).any() else 0.0 for j in range(m)])
    x = np.zeros((m, 3))
    x[:, 0] = first
    P = np.tile(np.diag(P0_diag), (m, 1, 1))
    xs = np.empty((n, m, 3))
    Ps = np.empty((n, m, 3, 3))
    Pp = np.empty((n, m, 3, 3))
    Ft = F.T
    for k in range(n):
        if k:
            x = x @ Ft
            P = F @ P @ Ft + Q
        Pp[k] = P
        zk = z[k]
        ok = np.isfinite(zk)
        if ok.any():
            s = P[ok, 0, 0] + r[k, ok]
            K = P[ok, :, 0] / s[:, None]
            y = zk[ok] - x[ok, 0]
            x[ok] += K * y[:, None]
            # Joseph form with H = [1, 0, 0]: P − K Hᵀ P − P H Kᵀ + K S Kᵀ = P − K P[0,:] (symmetric)
            P[ok] = P[ok] - K[:, :, None] * P[ok, 0, None, :] - P[ok, :, 0, None] * K[:, None, :] + \
                (s[:, None, None] * K[:, :, None] * K[:, None, :])
        xs[k] = x
        Ps[k] = P
    return xs, Ps, Pp


def rts_ca_batch(xs, Ps, Pp, F):
    """RTS smoother for `kalman_ca_batch` output (filterpy's `rts_smoother` recursion)."""
    n = xs.shape[0]
    xsm, Psm = xs.copy(), Ps.copy()
    for k in range(n - 2, -1, -1):
        K = np.swapaxes(np.linalg.solve(Pp[k + 1], F @ Ps[k]), -1, -2)  # P Fᵀ Pp⁻¹
        xsm[k] = xs[k] + np.einsum("mij,mj->mi", K, xsm[k + 1] - xs[k] @ F.T)
        Psm[k] = Ps[k] + K @ (Psm[k + 1] - Pp[k + 1]) @ np.swapaxes(K, -1, -2)
    return xsm, Psm


class KeypointSmoother:
    """``fit(track)`` sets ``result_`` (SmoothedKeypoints)."""

    def __init__(self, params: KeypointSmootherParams | None = None):
        self.params = params or KeypointSmootherParams()

    def fit(self, track: KeypointTrack) -> "KeypointSmoother":
        p = self.params
        t = np.asarray(track.time_s, dtype=float)
        xy = np.asarray(track.xy_m, dtype=float)
        n = t.size
        if n < 4 or xy.shape[:1] != (n,) or xy.ndim != 3 or xy.shape[2] != 2:
            raise FusionError(f"keypoint track {track.source or ''!r}: xy_m {xy.shape} must be (n_frames ≥ 4, n_points, 2) "
                              f"matching time_s ({n})")
        dt = float((t[-1] - t[0]) / (n - 1))
        # uniform up to the rounding of written time stamps (e.g. 1/150 s printed as 0.006/0.007)
        if not dt > 0 or np.max(np.abs(t - (t[0] + dt * np.arange(n)))) > 0.25 * dt:
            dts = np.diff(t)
            raise FusionError(f"keypoint track {track.source or ''!r}: frame times are not uniform "
                              f"({dts.min():.4g}…{dts.max():.4g} s); expected a constant frame rate")
        mask = np.asarray(track.mask, dtype=bool) | ~np.all(np.isfinite(xy), axis=2)
        conf = np.clip(np.nan_to_num(np.asarray(track.confidence, dtype=float), nan=0.0), 0.0, 1.0)
        mask |= conf < p.min_confidence
        if track.walking_direction == "-x":
            xy = xy * np.array([-1.0, 1.0])
        n_pts = xy.shape[1]
        z = np.where(mask[:, :, None], np.nan, xy).reshape(n, n_pts * 2)
        r = (p.position_noise_m**2 / np.maximum(np.repeat(conf, 2, axis=1), p.min_confidence))
        F, Q = ca_matrices(dt, p.jerk_density_m_s3_rthz)
        P0 = [p.position_noise_m**2 * 100, p.initial_velocity_sd_m_s**2, p.initial_accel_sd_m_s2**2]
        xs, Ps, Pp = kalman_ca_batch(z, r, F, Q, P0)
        xsm, Psm = rts_ca_batch(xs, Ps, Pp, F)
        # long gaps (and before the first / after the last sample of a point): NaN
        gap = np.zeros_like(mask)
        max_len = int(round(p.max_gap_s / dt))
        for j in range(n_pts):
            m = mask[:, j]
            padded = np.concatenate([[False], m, [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(padded))
            for a, b in zip(edges[::2], edges[1::2]):
                if b - a > max_len or a == 0 or b == n:
                    gap[a:b, j] = True
        est = xsm.reshape(n, n_pts, 2, 3)
        var = np.diagonal(Psm, axis1=-2, axis2=-1).reshape(n, n_pts, 2, 3)
        nan = gap[:, :, None]
        pos = np.where(nan, np.nan, est[..., 0])
        vel = np.where(nan, np.nan, est[..., 1])
        acc = np.where(nan, np.nan, est[..., 2])
        if track.walking_direction == "-x":
            pos, vel, acc = (a * np.array([-1.0, 1.0]) for a in (pos, vel, acc))
        self.result_ = SmoothedKeypoints(
            time_s=t, names=list(track.names), xy_m=pos, velocity_m_s=vel, accel_m_s2=acc,
            xy_sd_m=np.where(nan, np.nan, np.sqrt(var[..., 0])), velocity_sd_m_s=np.where(nan, np.nan, np.sqrt(var[..., 1])),
            filled=mask & ~gap, walking_direction=track.walking_direction, params=p)
        return self
