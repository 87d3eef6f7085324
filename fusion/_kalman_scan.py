"""Compiled forward pass and RTS smoother of the shank filter (`fusion.shank_kf`).

The model (F, Q, H, R) is the one of `ShankKalman.filterpy_filter` (a filterpy `KalmanFilter`);
these loops evaluate filterpy's ``predict`` / ``update`` (per measurement row: the gyro row
H = [0, 1, 1], then the accelerometer-angle row H = [1, 0, 0], each skipped when its value is
NaN) and ``rts_smoother`` recursions on the symmetric 3×3 covariance stored as its six upper
entries [00, 01, 02, 11, 12, 22]. Why compiled: filterpy's per-sample loop runs at ≈ 50 µs a
sample (40× real time on a 200 Hz two-shank log; issue 12 asks for ≥ 300× including decode), a
Python scalar loop at ≈ 2 µs, this at ≈ 0.05 µs (benchmarks/fusion_pipeline_speed.py,
benchmarks/fusion_speed.py); tests/test_fusion_shank_kf.py checks both passes against filterpy's
per-sample loop and ``rts_smoother`` to round-off.

numba's cache folder is the one `model._numba_cache` chooses (a read-only install falls back to
a temporary folder or to compiling in memory).
"""
from __future__ import annotations

from model import _numba_cache

_numba_cache.configure()

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402


@njit(cache=True)
def _update(x, p, h0, h1, h2, s, y):
    """x += K y, P -= K S Kᵀ with K = P Hᵀ / s for one scalar row (P Hᵀ = (h0, h1, h2))."""
    x[0] += h0 * y
    x[1] += h1 * y
    x[2] += h2 * y
    p[0] -= h0 * h0 / s
    p[1] -= h0 * h1 / s
    p[2] -= h0 * h2 / s
    p[3] -= h1 * h1 / s
    p[4] -= h1 * h2 / s
    p[5] -= h2 * h2 / s


@njit(cache=True)
def forward_scan(gyro, z_acc, r_acc, dt, q00, q01, q11, q22, rg, x0, p0, xs, ps, pp):
    """Forward pass into xs (n, 3), ps (n, 6) posterior, pp (n, 6) prior. Sample 0 is an update
    of (x0, p0) without a prediction; F = [[1, dt, 0], [0, 1, 0], [0, 0, 1]]."""
    n = gyro.shape[0]
    x = x0.copy()
    p = p0.copy()
    for k in range(n):
        if k:
            x[0] += dt * x[1]
            p[0] += 2.0 * dt * p[1] + dt * dt * p[3] + q00
            p[1] += dt * p[3] + q01
            p[2] += dt * p[4]
            p[3] += q11
            p[5] += q22
        for i in range(6):
            pp[k, i] = p[i]
        g = gyro[k]
        if g == g:  # gyro row H = [0, 1, 1]
            h0, h1, h2 = p[1] + p[2], p[3] + p[4], p[4] + p[5]
            s = h1 + h2 + rg
            _update(x, p, h0, h1, h2, s, (g - x[1] - x[2]) / s)
        z = z_acc[k]
        if z == z:  # accelerometer angle row H = [1, 0, 0]
            s = p[0] + r_acc[k]
            _update(x, p, p[0], p[1], p[2], s, (z - x[0]) / s)
        for i in range(3):
            xs[k, i] = x[i]
        for i in range(6):
            ps[k, i] = p[i]


@njit(cache=True)
def _sym(p, M):
    M[0, 0], M[0, 1], M[0, 2] = p[0], p[1], p[2]
    M[1, 0], M[1, 1], M[1, 2] = p[1], p[3], p[4]
    M[2, 0], M[2, 1], M[2, 2] = p[2], p[4], p[5]


@njit(cache=True)
def _inv_sym(p, M):
    """Inverse of the symmetric 3×3 matrix with upper entries p, by cofactors (no LAPACK)."""
    a, b, c, d, e, f = p[0], p[1], p[2], p[3], p[4], p[5]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    M[0, 0], M[0, 1], M[0, 2] = c00 / det, c01 / det, c02 / det
    M[1, 0], M[1, 1], M[1, 2] = c01 / det, c11 / det, c12 / det
    M[2, 0], M[2, 1], M[2, 2] = c02 / det, c12 / det, c22 / det


@njit(cache=True)
def _mm(A, B, out):
    """out = A B (3×3, plain loops: numba's @ would call BLAS through scipy)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True)
def rts_scan(xs, ps, pp, dt):
    """filterpy's ``rts_smoother`` recursion, in place: xs, ps become the smoothed state and
    covariance. K_k = P_k Fᵀ Pp_{k+1}⁻¹, x̂_k = x_k + K_k (x̂_{k+1} − F x_k),
    P̂_k = P_k + K_k (P̂_{k+1} − Pp_{k+1}) K_kᵀ."""
    n = xs.shape[0]
    P = np.empty((3, 3))
    PFt = np.empty((3, 3))
    Pinv = np.empty((3, 3))
    K = np.empty((3, 3))
    D = np.empty((3, 3))
    KD = np.empty((3, 3))
    Ps_next = np.empty(6)
    for i in range(6):
        Ps_next[i] = ps[n - 1, i]
    for k in range(n - 2, -1, -1):
        _sym(ps[k], P)
        # P Fᵀ: column 0 gains dt × column 1
        for i in range(3):
            PFt[i, 0] = P[i, 0] + dt * P[i, 1]
            PFt[i, 1] = P[i, 1]
            PFt[i, 2] = P[i, 2]
        _inv_sym(pp[k + 1], Pinv)
        _mm(PFt, Pinv, K)
        r0 = xs[k + 1, 0] - (xs[k, 0] + dt * xs[k, 1])
        r1 = xs[k + 1, 1] - xs[k, 1]
        r2 = xs[k + 1, 2] - xs[k, 2]
        for i in range(3):
            xs[k, i] += K[i, 0] * r0 + K[i, 1] * r1 + K[i, 2] * r2
        for i in range(6):
            Ps_next[i] -= pp[k + 1, i]
        _sym(Ps_next, D)
        _mm(K, D, KD)
        # P̂ = P + (K D) Kᵀ, upper entries
        ps[k, 0] = P[0, 0] + KD[0, 0] * K[0, 0] + KD[0, 1] * K[0, 1] + KD[0, 2] * K[0, 2]
        ps[k, 1] = P[0, 1] + KD[0, 0] * K[1, 0] + KD[0, 1] * K[1, 1] + KD[0, 2] * K[1, 2]
        ps[k, 2] = P[0, 2] + KD[0, 0] * K[2, 0] + KD[0, 1] * K[2, 1] + KD[0, 2] * K[2, 2]
        ps[k, 3] = P[1, 1] + KD[1, 0] * K[1, 0] + KD[1, 1] * K[1, 1] + KD[1, 2] * K[1, 2]
        ps[k, 4] = P[1, 2] + KD[1, 0] * K[2, 0] + KD[1, 1] * K[2, 1] + KD[1, 2] * K[2, 2]
        ps[k, 5] = P[2, 2] + KD[2, 0] * K[2, 0] + KD[2, 1] * K[2, 1] + KD[2, 2] * K[2, 2]
        for i in range(6):
            Ps_next[i] = ps[k, i]
