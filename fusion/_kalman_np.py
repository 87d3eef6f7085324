"""The shank filter's forward pass and RTS smoother in numpy alone, as associative scans.

The same model and the same interface as `fusion._kalman_scan` (numba): F = [[1, dt, 0], [0, 1, 0],
[0, 0, 1]], Q from (q00, q01, q11, q22), per sample a gyro row H = [0, 1, 1] (noise rg) and an
accelerometer-angle row H = [1, 0, 0] (noise r_acc[k]), each skipped where its value is NaN;
sample 0 is an update of (x0, p0) without a prediction; covariances as their six upper entries
[00, 01, 02, 11, 12, 22]. Instead of a per-sample loop (numba's import and first kernel call cost
≈ 155 MB and ≈ 1.5 s, more than a 60-minute log's whole memory goal; a Python loop ≈ 2 µs a sample),
each pass works on blocks of samples with an associative operator, vectorised over the samples:

* forward — the associative filter elements (A, b, C, η, J) of Särkkä & García-Fernández (2021),
  "Temporal parallelization of Bayesian smoothers", IEEE Trans. Automatic Control 66(1): a block
  (`BLOCK` samples, started from the previous block's last posterior, predicted, so blocks chain as
  the sequential pass does) is cut into rows of `ROW` samples; each row's element comes from a pair
  tree whose matrices are computed once per distinct pair (they depend only on which rows were
  measured with which noise: along a walk nearly every sample is the same), the rows' prefixes
  from a scan over the rows, and then every row is filtered sample by sample from its prefix with
  the sequential loop's own operations (`_step`), all rows at once;
* backward — the RTS recursion x̂_k = E_k x̂_{k+1} + (x_k − E_k F x_k), P̂_k = E_k P̂_{k+1} E_kᵀ +
  (P_k − E_k Pp_{k+1} E_kᵀ) with E_k = P_k Fᵀ Pp_{k+1}⁻¹ (the same paper's smoother elements): an
  affine map per sample, composed by a suffix scan, block by block (`RTS_BLOCK`) from the end.

In the scans the two measurement rows are one joint update with a diagonal R (the numba pass's
sequential rows give the same posterior). Agreement with the numba pass, ≤ 2e-12 of each quantity's
scale: tests/test_fusion_kalman_np.py.
"""
from __future__ import annotations

import numpy as np

BLOCK = 65536
"""Samples per block of the forward pass (its arrays ≈ 100 bytes a sample of the block; the
results are written straight into the caller's)."""
RTS_BLOCK = 16384
"""Samples per block of the smoother's scan (≈ 500 bytes a sample of the block)."""

_I3 = np.eye(3)[:, :, None]

# Matrices are (3, 3, m) and vectors (3, m): the sample axis last, so each entry is one contiguous
# run of samples (numpy's stacked matmul on (m, 3, 3) is ≈ 3× slower here; einsum is faster for
# the matrix-vector products, slower for these matrix products on strided and gathered blocks).


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return A[:, 0, None] * B[None, 0] + A[:, 1, None] * B[None, 1] + A[:, 2, None] * B[None, 2]


def _mv(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("ijm,jm->im", A, v)


def _tr(A: np.ndarray) -> np.ndarray:
    return A.transpose(1, 0, 2)


def _sym(A: np.ndarray) -> np.ndarray:
    return 0.5 * (A + _tr(A))


def _inv3(M: np.ndarray) -> np.ndarray:
    """Inverse of each 3×3 matrix of M (3, 3, m) by cofactors."""
    a, b, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, f = M[1, 0], M[1, 1], M[1, 2]
    g, h, i = M[2, 0], M[2, 1], M[2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    r = 1.0 / (a * A + b * B + c * C)
    out = np.empty_like(M)
    out[0, 0], out[1, 0], out[2, 0] = A * r, B * r, C * r
    out[0, 1], out[1, 1], out[2, 1] = (c * h - b * i) * r, (a * i - c * g) * r, (b * g - a * h) * r
    out[0, 2], out[1, 2], out[2, 2] = (b * f - c * e) * r, (c * d - a * f) * r, (a * e - b * d) * r
    return out


def _smooth_op(later, earlier):
    """(E, g, L) of the earlier sample's map applied after the later one's (a suffix scan)."""
    E2, g2, L2 = later
    E1, g1, L1 = earlier
    return (_mm(E1, E2), _mv(E1, g2) + g1, _sym(_mm(_mm(E1, L2), _tr(E1))) + L1)


def _smooth_mean_op(later, earlier):
    """`_smooth_op` without the covariance: (E, g)."""
    E2, g2 = later
    E1, g1 = earlier
    return (_mm(E1, E2), _mv(E1, g2) + g1)


def _scan(elems: tuple, op) -> tuple:
    """Inclusive prefix scan over the last axis of the elements (a tuple of arrays) under
    `op(earlier, later)`: pairs are combined, their prefix found recursively, the rest filled in."""
    n = elems[0].shape[-1]
    if n == 1:
        return elems
    m = n // 2
    sp = _scan(op(tuple(e[..., 0:2 * m:2] for e in elems), tuple(e[..., 1:2 * m:2] for e in elems)), op)
    out = tuple(np.empty_like(e) for e in elems)
    for o, e, s in zip(out, elems, sp):
        o[..., 0] = e[..., 0]
        o[..., 1:2 * m:2] = s
    cnt = (n - 1) // 2
    if cnt:
        for o, r in zip(out, op(tuple(s[..., :cnt] for s in sp), tuple(e[..., 2::2] for e in elems))):
            o[..., 2::2] = r
    return out


def _pair_ids(k1: np.ndarray, k2: np.ndarray, n2: int, n1: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct pairs (k1[i], k2[i]) as (codes k1·n2 + k2 sorted, index of each pair's code);
    by a dense table where the code range is small (np.unique sorts: ~10× slower)."""
    key = k1.astype(np.int64) * n2 + k2
    if n1 * n2 <= 8 * key.size + 64:
        present = np.zeros(n1 * n2, dtype=bool)
        present[key] = True
        uk = np.flatnonzero(present)
        return uk, (np.cumsum(present) - 1)[key]
    uk, inv = np.unique(key, return_inverse=True)
    return uk, inv


class _Shared:
    """Filter elements whose matrices are shared: element i has the vectors b[:, i], η[:, i] and
    the matrices A, C, J [..., ids[i]] (the matrices depend only on which rows were measured with
    which noise, not on the values: along a walk nearly every sample has the same ones)."""

    __slots__ = ("ids", "A", "C", "J", "b", "eta")

    def __init__(self, ids, A, C, J, b, eta):
        self.ids, self.A, self.C, self.J, self.b, self.eta = ids, A, C, J, b, eta

    def part(self, sl: slice) -> "_Shared":
        return _Shared(self.ids[sl], self.A, self.C, self.J, self.b[:, sl], self.eta[:, sl])


def _pair_op(e1: _Shared, e2: _Shared) -> _Shared:
    """`_filter_op` of e1[i] (earlier) with e2[i] (later), the matrices once per distinct pair."""
    n2 = e2.A.shape[-1]
    uk, inv = _pair_ids(e1.ids, e2.ids, n2, e1.A.shape[-1])
    li, ri = uk // n2, uk % n2
    A1, C1, J1 = e1.A[..., li], e1.C[..., li], e1.J[..., li]
    A2, C2, J2 = e2.A[..., ri], e2.C[..., ri], e2.J[..., ri]
    W = _inv3(_I3 + _mm(C1, J2))
    M = _mm(A2, W)
    N = _tr(_mm(W, A1))
    A = _mm(M, A1)
    C = _sym(_mm(_mm(M, C1), _tr(A2))) + C2
    J = _sym(_mm(_mm(N, J2), A1)) + J1
    C1s, J2s = e1.C[..., li], e2.J[..., ri]
    # the vectors: with the matrices of the most common pair broadcast over all elements (along a
    # walk nearly all), then the others with their own (gathered)
    dom = int(np.argmax(np.bincount(inv, minlength=uk.size)))
    bc = lambda X: X[..., dom:dom + 1]  # noqa: E731
    b = _mv_b(bc(M), e1.b + _mv_b(bc(C1s), e2.eta)) + e2.b
    eta = _mv_b(bc(N), e2.eta - _mv_b(bc(J2s), e1.b)) + e1.eta
    other = np.flatnonzero(inv != dom)
    if other.size:
        k = inv[other]
        b1, n2 = e1.b[:, other], e2.eta[:, other]
        b[:, other] = _mv(M[..., k], b1 + _mv(C1s[..., k], n2)) + e2.b[:, other]
        eta[:, other] = _mv(N[..., k], n2 - _mv(J2s[..., k], b1)) + e1.eta[:, other]
    return _Shared(inv, A, C, J, b, eta)


def _mv_b(A1: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A (3, 3, 1) times every vector of v (3, m)."""
    return A1[:, 0] * v[0] + A1[:, 1] * v[1] + A1[:, 2] * v[2]


def _prefix_op(b1: np.ndarray, C1: np.ndarray, e2: _Shared) -> tuple[np.ndarray, np.ndarray]:
    """`_filter_op` of prefixes from the block's first sample (A = 0, η = 0, J = 0: a filtered mean
    b1 and covariance C1) with the later elements e2: (b, C)."""
    A2, C2, J2 = e2.A[..., e2.ids], e2.C[..., e2.ids], e2.J[..., e2.ids]
    M = _mm(A2, _inv3(_I3 + _mm(C1, J2)))
    return _mv(M, b1 + _mv(C1, e2.eta)) + e2.b, _sym(_mm(_mm(M, C1), _tr(A2))) + C2


def _step(x: list, p: list, g0, fg, z0, fa, ra, rg: float, dt: float, q: tuple) -> list:
    """One predict + update of the filtered states of several rows at once, in place, as the
    sequential loop does it (`fusion._kalman_scan.forward_scan`, the same operations in the same
    order): x = [φ, ω, b] and p = the covariance's upper entries [00, 01, 02, 11, 12, 22], each an
    array over the rows; g0, z0 the gyro and angle (0 where missing), fg, fa 1.0 where measured,
    else 0.0 (that update adds nothing). Returns the prior's upper entries."""
    q00, q01, q11, q22 = q
    x[0] = x[0] + dt * x[1]
    p[0] = p[0] + (2.0 * dt * p[1] + dt * dt * p[3] + q00)
    p[1] = p[1] + (dt * p[3] + q01)
    p[2] = p[2] + dt * p[4]
    p[3] = p[3] + q11
    p[5] = p[5] + q22
    prior = [v.copy() for v in p]
    for row in (0, 1):
        if row == 0:   # gyro row H = [0, 1, 1]
            h = (p[1] + p[2], p[3] + p[4], p[4] + p[5])
            s = h[1] + h[2] + rg
            y = (g0 - x[1] - x[2]) / s * fg
            f = fg / s
        else:          # angle row H = [1, 0, 0]
            h = (p[0], p[1], p[2])
            s = p[0] + ra
            y = (z0 - x[0]) / s * fa
            f = fa / s
        x[0] = x[0] + h[0] * y
        x[1] = x[1] + h[1] * y
        x[2] = x[2] + h[2] * y
        p[0] = p[0] - h[0] * h[0] * f
        p[1] = p[1] - h[0] * h[1] * f
        p[2] = p[2] - h[0] * h[2] * f
        p[3] = p[3] - h[1] * h[1] * f
        p[4] = p[4] - h[1] * h[2] * f
        p[5] = p[5] - h[2] * h[2] * f
    return prior


def _prefix_scan(e: _Shared) -> tuple[np.ndarray, np.ndarray]:
    """Filtered mean (3, n) and covariance (3, 3, n) at every element: the prefixes of `e`, whose
    first element is an update of its own prior (A = 0, η = 0, J = 0)."""
    n = e.ids.size
    if n == 1:
        return e.b.copy(), e.C[..., e.ids]
    m = n // 2
    pb, pC = _prefix_scan(_pair_op(e.part(slice(0, 2 * m, 2)), e.part(slice(1, 2 * m, 2))))
    b, C = np.empty((3, n)), np.empty((3, 3, n))
    b[:, 0], C[..., 0] = e.b[:, 0], e.C[..., e.ids[0]]
    b[:, 1:2 * m:2], C[..., 1:2 * m:2] = pb, pC
    cnt = (n - 1) // 2
    if cnt:
        b[:, 2::2], C[..., 2::2] = _prefix_op(pb[:, :cnt], pC[..., :cnt], e.part(slice(2, None, 2)))
    return b, C


ROW = 32
"""Samples per row of `_rows_forward` (a power of 2)."""


def _rows_forward(e: _Shared, raw, xs, ps, pp, a: int, P0: np.ndarray):
    """Filter a block whose elements are `e` (one per sample, the first an update of its own prior
    P0) into xs, ps, pp [a:a + n] and return the last posterior (x, P). The block is cut into rows
    of `ROW` samples: each row's element is aggregated by the pair tree (`_pair_op`, matrices
    shared), the rows' prefixes are found by `_prefix_scan` (the posterior before each row), then
    every row is filtered sample by sample with `_step`, all rows at once — from each row's start
    the sequential loop's own operations, ROW steps over arrays of the row count."""
    g, z, ra, rg, dt, q = raw
    n = e.ids.size
    L = ROW
    R = max(1, n // L)
    x0, C0 = e.b[:, 0].copy(), e.C[..., e.ids[0]].copy()
    xs[a], ps[a], pp[a] = x0, _upper(C0[:, :, None])[0], _upper(P0[:, :, None])[0]
    fg, fa = np.isfinite(g).astype(float), np.isfinite(z).astype(float)
    g0, z0 = np.where(fg > 0, g, 0.0), np.where(fa > 0, z, 0.0)
    if R >= 2:
        agg = e.part(slice(0, R * L))
        while agg.ids.size > R:
            agg = _pair_op(agg.part(slice(0, None, 2)), agg.part(slice(1, None, 2)))
        pb, pC = _prefix_scan(agg)                       # posterior at each row's last sample
        # the state before each row's first step: row 0 after its first sample, row r after row r - 1
        xr = [np.concatenate([[x0[i]], pb[i, :R - 1]]) for i in range(3)]
        up = _upper(np.concatenate([C0[:, :, None], pC[..., :R - 1]], axis=2))
        pr = [np.ascontiguousarray(up[:, i]) for i in range(6)]
        del agg, pb, pC, up
        out = np.empty((R, L, 15))                         # per sample: x (3), posterior (6), prior (6)
        for j in range(L):
            r0 = 0 if j else 1                            # row 0's sample 0 is the block's first: done
            idx = slice(j + r0 * L, R * L, L)
            xj, pj = [v[r0:] for v in xr], [v[r0:] for v in pr]
            prior = _step(xj, pj, g0[idx], fg[idx], z0[idx], fa[idx], ra[idx], rg, dt, q)
            for i in range(6):
                out[r0:, j, 9 + i] = prior[i]
            for i in range(3):
                xr[i][r0:] = out[r0:, j, i] = xj[i]
            for i in range(6):
                pr[i][r0:] = out[r0:, j, 3 + i] = pj[i]
        out = out.reshape(R * L, 15)
        xs[a + 1:a + R * L], ps[a + 1:a + R * L], pp[a + 1:a + R * L] = out[1:, :3], out[1:, 3:9], out[1:, 9:]
        del out
        x, p, k0 = [v[-1:].copy() for v in xr], [v[-1:].copy() for v in pr], R * L
    else:
        x, p, k0 = [x0[i:i + 1].copy() for i in range(3)], [v.copy() for v in _upper(C0[:, :, None]).T], 1
    for k in range(k0, n):                                # the rest, one sample at a time
        sl = slice(k, k + 1)
        prior = _step(x, p, g0[sl], fg[sl], z0[sl], fa[sl], ra[sl], rg, dt, q)
        xs[a + k], ps[a + k], pp[a + k] = [v[0] for v in x], [v[0] for v in p], [v[0] for v in prior]
    P = np.array([[p[0][0], p[1][0], p[2][0]], [p[1][0], p[3][0], p[4][0]], [p[2][0], p[4][0], p[5][0]]])
    return np.array([v[0] for v in x]), P


_IDX6 = ([0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2])


def _full(p6: np.ndarray) -> np.ndarray:
    """(m, 6) upper entries → (3, 3, m)."""
    return p6.T[[[0, 1, 2], [1, 3, 4], [2, 4, 5]]]


def _upper(P: np.ndarray) -> np.ndarray:
    """(3, 3, m) → (m, 6) upper entries."""
    return P[_IDX6[0], _IDX6[1]].T


def _elements(P: np.ndarray, g: np.ndarray, z: np.ndarray, rg: float, ra: np.ndarray, F: np.ndarray):
    """The filter elements (A, b, C, η, J) of samples whose prediction has covariance P (3, 3, m)
    and zero mean, with measurements g (gyro) and z (angle; NaN = none): the joint update
    K = P Hᵀ S⁻¹ over the rows present, A = (I − K H) F, b = K y, C = (I − K H) P,
    η = Fᵀ Hᵀ S⁻¹ y, J = Fᵀ Hᵀ S⁻¹ H F (H = [0 1 1; 1 0 0]). Also returns K (3, 2, m) and the
    rows' values y (2, m) with 0 where missing."""
    mg, ma = np.isfinite(g), np.isfinite(z)
    Pg = P[:, 1] + P[:, 2]                                   # P h_gyroᵀ (3, m)
    Pa = P[:, 0]                                             # P h_accᵀ
    s11, s12, s22 = Pg[1] + Pg[2] + rg, Pg[0], Pa[0] + ra
    both = mg & ma
    det = np.where(both, s11 * s22 - s12 * s12, 1.0)
    w11 = np.where(both, s22 / det, np.where(mg, 1.0 / s11, 0.0))
    w22 = np.where(both, s11 / det, np.where(ma, 1.0 / np.where(ma, s22, 1.0), 0.0))
    w12 = np.where(both, -s12 / det, 0.0)
    y1, y2 = np.where(mg, g, 0.0), np.where(ma, z, 0.0)
    Kg, Ka = Pg * w11 + Pa * w12, Pg * w12 + Pa * w22        # the gain's columns (3, m)
    # I − K H: K H = Kg h_gyro + Ka h_acc
    IKH = np.broadcast_to(_I3, P.shape).copy()
    IKH[:, 0] -= Ka
    IKH[:, 1] -= Kg
    IKH[:, 2] -= Kg
    A = IKH.copy()
    A[:, 1] += F[0, 1] * IKH[:, 0]                           # (I − K H) F: column 1 gains dt × column 0
    C = _sym(_mm(IKH, P))
    u1, u2 = w11 * y1 + w12 * y2, w12 * y1 + w22 * y2        # S⁻¹ y
    HWy = np.stack([u2, u1, u1])                             # Hᵀ S⁻¹ y
    eta = HWy.copy()
    eta[1] += F[0, 1] * HWy[0]                               # Fᵀ v: row 1 gains dt × row 0
    HWH = np.empty_like(P)                                   # Hᵀ S⁻¹ H
    HWH[0, 0] = w22
    HWH[0, 1] = HWH[0, 2] = HWH[1, 0] = HWH[2, 0] = w12
    HWH[1, 1] = HWH[1, 2] = HWH[2, 1] = HWH[2, 2] = w11
    J = HWH.copy()                                           # Fᵀ (Hᵀ S⁻¹ H) F
    J[1] += F[0, 1] * HWH[0]
    J[:, 1] += F[0, 1] * J[:, 0]
    return A, Kg * y1 + Ka * y2, C, eta, J, (Kg, Ka), (y1, y2)


def _weights_y(P, mg, ma, rg, ra):
    """S⁻¹ (2, 2, u) of the joint update per kind (rows gyro, angle; 0 where a row is missing)."""
    Pg, Pa = P[:, 1] + P[:, 2], P[:, 0]
    s11, s12, s22 = Pg[1] + Pg[2] + rg, Pg[0], Pa[0] + ra
    both = mg & ma
    det = np.where(both, s11 * s22 - s12 * s12, 1.0)
    w11 = np.where(both, s22 / det, np.where(mg, 1.0 / s11, 0.0))
    w22 = np.where(both, s11 / det, np.where(ma, 1.0 / s22, 0.0))
    w12 = np.where(both, -s12 / det, 0.0)
    return np.array([[w11, w12], [w12, w22]])


def forward_scan(gyro, z_acc, r_acc, dt, q00, q01, q11, q22, rg, x0, p0, xs, ps, pp):
    """Forward pass into xs (n, 3), ps (n, 6) posterior, pp (n, 6) prior (`fusion._kalman_scan.forward_scan`)."""
    n = gyro.shape[0]
    F = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    Q = np.array([[q00, q01, 0.0], [q01, q11, 0.0], [0.0, 0.0, q22]])
    x_prev = P_prev = None
    for a in range(0, n, BLOCK):
        b = min(n, a + BLOCK)
        m = b - a
        if a == 0:
            m0, P0 = np.asarray(x0, dtype=float), _full(np.asarray(p0, dtype=float)[None])[:, :, 0]
        else:
            m0, P0 = F @ x_prev, F @ P_prev @ F.T + Q
        g, z, ra = gyro[a:b], z_acc[a:b], r_acc[a:b]
        # which rows each sample measures, and with which accelerometer noise: one matrix set each
        mg, ma = np.isfinite(g), np.isfinite(z)
        rv, rinv = np.unique(np.where(ma[1:], ra[1:], -1.0), return_inverse=True)  # the angle row's noise, -1: none
        kinds, ids = _pair_ids(np.asarray(rinv).ravel(), mg[1:].astype(np.int64), 2, rv.size)
        u = kinds.size
        Pk = np.empty((3, 3, u + 1))
        Pk[...] = Q[:, :, None]
        Pk[..., u] = P0                                     # the block's first sample: its own prior
        rep = np.concatenate([1 + np.array([int(np.flatnonzero(ids == i)[0]) for i in range(u)], dtype=int), [0]])
        A, _, C, _, J, (Kg, Ka), _ = _elements(Pk, np.where(mg[rep], 0.0, np.nan), np.where(ma[rep], 0.0, np.nan), rg,
                                             np.where(ma[rep], ra[rep], 1.0), F)
        all_ids = np.concatenate([[u], ids])
        y1, y2 = np.where(mg, g, 0.0), np.where(ma, z, 0.0)
        Kg_s, Ka_s = Kg[:, all_ids], Ka[:, all_ids]
        bv = Kg_s * y1 + Ka_s * y2
        # η = Fᵀ Hᵀ S⁻¹ y with S⁻¹ per kind
        Wy = _weights_y(Pk, mg[rep], ma[rep], rg, np.where(ma[rep], ra[rep], 1.0))
        u1 = Wy[0, 0][all_ids] * y1 + Wy[0, 1][all_ids] * y2
        u2 = Wy[1, 0][all_ids] * y1 + Wy[1, 1][all_ids] * y2
        eta = np.stack([u2, u1 + F[0, 1] * u2, u1])
        # the first sample: the update of its own prior (A = 0, η = J = 0)
        bv[:, 0] = m0 + Kg_s[:, 0] * (y1[0] - m0[1] - m0[2]) + Ka_s[:, 0] * (y2[0] - m0[0])
        eta[:, 0] = 0.0
        A[..., u] = 0.0
        J[..., u] = 0.0
        del Kg_s, Ka_s, y1, y2, u1, u2, Kg, Ka, Wy, mg, ma  # not needed by the rows (≈ 80 bytes a sample)
        x_prev, P_prev = _rows_forward(_Shared(all_ids, A, C, J, bv, eta), (g, z, ra, rg, dt, (q00, q01, q11, q22)), xs, ps, pp, a, P0)


def rts_scan(xs, ps, pp, dt, covariance: bool = True):
    """RTS smoother in place over (xs, ps) with the priors pp (`fusion._kalman_scan.rts_scan`).
    ``covariance=False``: only the smoothed mean (ps is left as the filtered covariance)."""
    n = xs.shape[0]
    nxt = None  # (smoothed x (3,), smoothed P (3, 3)) of the first sample after the block
    end = n
    while end > 0:
        a = max(0, end - RTS_BLOCK)
        last = end - 1 if nxt is None else end   # samples [a, last) have a successor with a prior
        P = _full(ps[a:end])
        x = np.ascontiguousarray(xs[a:end].T)
        m, k1 = end - a, last - a
        tail = 0 if nxt is None else 1
        E, g, L = np.zeros((3, 3, m + tail)), np.empty((3, m + tail)), np.empty((3, 3, m + tail))
        g[:, :m], L[:, :, :m] = x, P
        if k1 > 0:
            Pp = _full(pp[a + 1:last + 1])
            PF = P[:, :, :k1].copy()
            PF[:, 0] += dt * P[:, 1, :k1]                          # P Fᵀ: column 0 gains dt × column 1
            Ek = _mm(PF, _inv3(Pp))
            E[:, :, :k1] = Ek
            Fx = x[:, :k1].copy()
            Fx[0] += dt * x[1, :k1]
            g[:, :k1] = x[:, :k1] - _mv(Ek, Fx)
            if covariance:
                L[:, :, :k1] = _sym(P[:, :, :k1] - _mm(_mm(Ek, Pp), _tr(Ek)))
        if nxt is not None:  # the sample after the block, already smoothed: the scan's end
            g[:, m], L[:, :, m] = nxt
        del P, x  # the scan's inputs are (E, g, L) alone (≈ 200 bytes a sample fewer while it runs)
        if k1 > 0:
            del Pp, PF, Ek, Fx
        if covariance:
            _, gs, Ls = _scan((E[..., ::-1], g[..., ::-1], L[..., ::-1]), _smooth_op)
            gs, Ls = gs[..., ::-1][..., :m], Ls[..., ::-1][..., :m]
            ps[a:end] = _upper(Ls)
            nxt = (gs[:, 0].copy(), Ls[:, :, 0].copy())
        else:
            _, gs = _scan((E[..., ::-1], g[..., ::-1]), _smooth_mean_op)
            gs = gs[..., ::-1][..., :m]
            nxt = (gs[:, 0].copy(), L[:, :, 0].copy())
        xs[a:end] = gs.T
        end = a
