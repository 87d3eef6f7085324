"""Shank sagittal angle and angular velocity from one shank IMU: a linear Kalman filter with a
gyro-bias state, corrected by the accelerometer's inclination when the shank is quasi-static, and
the Rauch–Tung–Striebel smoother for offline logs.

State ``x = [φ, ω, b]`` (rad, rad/s, rad/s): φ the shank's absolute sagittal inclination (forward
rotation positive, i.e. the distal end ahead of the knee: θ_i1 − θ_i2 in the paper's notation,
zero in the standing neutral posture), ω its rate, b the gyro's bias about the medio-lateral axis.

* process: φ ← φ + Δt·ω; ω a random walk driven by white angular acceleration (continuous-time
  density ``angular_accel_density``), b a random walk (``bias_walk``);
* every sample: the sagittal gyro measures ω + b (``gyro_noise_density``);
* quasi-static samples (|‖a‖ − g|, ‖ω_gyro‖ and |dω/dt| small): the accelerometer's inclination
  atan2(a·e_ap, a·e_long) minus the standing mounting offset measures φ (``acc_angle_noise``);
  optionally (``stance_updates``, off by default: see there) mid-stance samples passing a looser
  gate do too, with a larger noise.

The model is a filterpy `KalmanFilter` (`ShankKalman.filterpy_filter` builds it from `matrices`: Q is
filterpy's ``Q_continuous_white_noise`` for [φ, ω] beside the bias walk); the batch pass evaluates
filterpy's predict/update and ``rts_smoother`` recursions compiled (`fusion._kalman_scan`: filterpy's
own per-sample loop runs at ≈ 50 µs a sample, 40× real time on a 200 Hz two-shank log), and a test
checks both passes against the per-sample filterpy loop and ``rts_smoother``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ingest.records import ImuRecording

from ._params import ParamsMixin
from ._units import DEG_PER_RAD, RAD_PER_DEG
from .errors import FusionError



@dataclass(frozen=True)
class ShankKalmanParams(ParamsMixin):
    """Noise and gating parameters, in physical units.

    Defaults suit a MEMS IMU strapped to the shank in walking (100–200 Hz): gyro white noise
    0.05 deg/s/√Hz (0.5 deg/s RMS at 100 Hz), angular-acceleration density 300 deg/s²/√Hz (the
    rate may change by 30 deg/s between 100 Hz samples, ≫ the gyro noise, so the rate follows the
    gyro; a larger value would also say the angle wanders between samples: 3000 deg/s²/√Hz makes
    the reported angle SD grow to ~20° over 20 strides while the actual error stays ~1.5°), bias random walk 0.02 deg/s/√s, accelerometer inclination noise 2 deg (it
    also absorbs the residual linear acceleration of a "quasi-static" shank), quasi-static gate
    |‖a‖ − g| < 0.5 m/s² and ‖ω‖ < 30 deg/s.
    """

    gyro_noise_density_deg_s_rthz: float = 0.05
    angular_accel_density_deg_s2_rthz: float = 300.0
    bias_walk_deg_s_rtsec: float = 0.02
    acc_angle_noise_deg: float = 2.0
    static_acc_tol_m_s2: float = 0.5
    static_gyro_deg_s: float = 30.0
    static_angular_accel_deg_s2: float = 150.0
    """Quasi-static also needs a small sagittal angular acceleration: a sensor 0.2 m from the
    rotation centre sees r·α of tangential acceleration, which the ‖a‖ gate cannot see."""
    gravity_m_s2: float = 9.81
    initial_angle_sd_deg: float = 10.0
    initial_rate_sd_deg_s: float = 50.0
    initial_bias_sd_deg_s: float = 1.0
    stance_updates: bool = False
    """Also correct in mid-stance, with a looser gate and a larger noise. Walking never passes the
    quasi-static gate (Marpino: 0 % of walking samples), so without this the angle is gyro
    integration between standing periods and its SD grows with the bias random walk. Off by
    default: on the synthetic walks it cuts the angle error from ≈ 2° to ≈ 0.6° over 150 strides,
    but on the real Marpino walks it moves the angle by up to 14° from the gyro integral, and with
    no angle reference there we cannot tell which is right."""
    stance_acc_tol_m_s2: float = 1.5
    stance_gyro_deg_s: float = 90.0
    stance_angular_accel_deg_s2: float = 300.0
    stance_acc_angle_noise_deg: float = 4.0
    neutral_from_standing: bool = True
    """Take the accelerometer inclination of the first standing period as the neutral posture
    (shank angle 0): it removes the sensor's mounting tilt. Off: the sensor's own vertical is 0."""
    standing_min_s: float = 1.0
    """Shortest quasi-static run accepted as the standing calibration."""
    stride_gravity_updates: bool = True
    """Calibrate the angle from walking itself (docs/fusion.md, "Segment angles from the stride's
    gravity"): over one steady stride the segment's velocity returns to its start value, so the
    stride-mean specific force in the world frame is gravity alone. Rotating the accelerometer by
    the gyro-integrated angle and averaging over a stride gives that angle's offset error e
    (the mean points e away from vertical); the filter is run again with φ̂ − e as a measurement
    of the angle at each steady stride's midpoint (noise ``stride_gravity_noise_deg``). Steady:
    the interval between two mid-swing peaks of the segment's own gyro whose neighbouring intervals
    on both sides are within ``stride_similarity`` of it (gait initiation/termination accelerate
    and are excluded), with no standing sample inside and no turn. On the four straight Marpino
    walks, after the standing calibration, the offsets it finds are −3.1 … +3.4° (SD 1.8°): the two
    calibrations agree to about the noise assumed here."""
    stride_gravity_noise_deg: float = 2.0
    stride_similarity: float = 0.15
    stride_turn_rate_deg_s: float = 25.0
    """A stride whose mean rotation about the segment's long axis exceeds this is a turn: not used."""
    standing_max_tilt_deg: float = 30.0
    """A quasi-static run is *standing* only if the segment's long axis is within this of vertical
    (sitting holds a thigh horizontal: that is no neutral posture). A run beyond it is used for the
    bias and the accelerometer updates, never as the neutral posture."""

    def __post_init__(self) -> None:
        for name in ("gyro_noise_density_deg_s_rthz", "angular_accel_density_deg_s2_rthz", "bias_walk_deg_s_rtsec",
                     "acc_angle_noise_deg", "static_acc_tol_m_s2", "static_gyro_deg_s", "static_angular_accel_deg_s2", "gravity_m_s2",
                     "stance_acc_tol_m_s2", "stance_gyro_deg_s", "stance_angular_accel_deg_s2", "stance_acc_angle_noise_deg",
                     "initial_angle_sd_deg", "initial_rate_sd_deg_s", "initial_bias_sd_deg_s", "standing_min_s",
                     "standing_max_tilt_deg", "stride_gravity_noise_deg", "stride_similarity", "stride_turn_rate_deg_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise FusionError(f"ShankKalmanParams.{name}={value!r}: expected a positive finite number")


@dataclass
class ShankKinematics:
    """Shank sagittal kinematics over time, in degrees (angle, rate, bias) with their covariance.

    ``covariance_deg`` is (n, 3, 3) over [angle deg, rate deg/s, bias deg/s]; ``static_mask`` marks
    the samples whose accelerometer inclination corrected the filter.
    """

    side: str
    topic: str
    time_s: np.ndarray
    angle_deg: np.ndarray
    rate_deg_s: np.ndarray
    bias_deg_s: np.ndarray
    covariance_deg: np.ndarray
    static_mask: np.ndarray
    stance_mask: np.ndarray
    """Samples corrected by the looser mid-stance gate (``stance_updates``)."""
    gyro_deg_s: np.ndarray
    """The bias-uncorrected sagittal gyro (forward rotation positive), for event detection."""
    mounting_offset_deg: float
    calibrated_from_standing: bool
    smoothed: bool
    params: ShankKalmanParams = field(default_factory=ShankKalmanParams)

    @property
    def angle_sd_deg(self) -> np.ndarray:
        return np.sqrt(self.covariance_deg[:, 0, 0])

    @property
    def rate_sd_deg_s(self) -> np.ndarray:
        return np.sqrt(self.covariance_deg[:, 1, 1])

    @property
    def rate_hz(self) -> float:
        return float((self.time_s.size - 1) / (self.time_s[-1] - self.time_s[0]))

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """[angle, rate] (deg, deg/s) and their 2×2 covariance, linearly interpolated at `t_s`."""
        if not (self.time_s[0] <= t_s <= self.time_s[-1]):
            raise FusionError(f"shank {self.side} ({self.topic}): t={t_s:.3f} s outside the recording "
                              f"[{self.time_s[0]:.3f}, {self.time_s[-1]:.3f}] s")
        k = int(np.clip(np.searchsorted(self.time_s, t_s) - 1, 0, self.time_s.size - 2))
        w = (t_s - self.time_s[k]) / (self.time_s[k + 1] - self.time_s[k])
        mean = np.array([(1 - w) * self.angle_deg[k] + w * self.angle_deg[k + 1],
                         (1 - w) * self.rate_deg_s[k] + w * self.rate_deg_s[k + 1]])
        cov = (1 - w) * self.covariance_deg[k, :2, :2] + w * self.covariance_deg[k + 1, :2, :2]
        return mean, cov


KERNELS = "numpy"
"""Which implementation runs the forward pass and the RTS smoother: ``"numpy"`` (`fusion._kalman_np`,
associative scans over blocks: no numba, whose import and first kernel call alone take ≈ 155 MB and
≈ 1.5 s) or ``"numba"`` (`fusion._kalman_scan`, the compiled per-sample loops). The same recursions
to round-off (≈ 1e-13 relative; tests/test_fusion_shank_kf.py)."""


def _kernels():
    """The module with ``forward_scan`` and ``rts_scan`` that `KERNELS` names."""
    if KERNELS == "numba":
        from . import _kalman_scan

        return _kalman_scan
    if KERNELS == "numpy":
        from . import _kalman_np

        return _kalman_np
    raise FusionError(f"fusion.shank_kf.KERNELS={KERNELS!r}: expected 'numpy' or 'numba'")


def _rts_mean_only(xs, ps, pp, dt: float) -> None:
    """The RTS smoother's mean in place (xs); ps is then not the smoothed covariance (the numpy
    kernels skip it, the numba ones compute it anyway)."""
    k = _kernels()
    if KERNELS == "numpy":
        k.rts_scan(xs, ps, pp, dt, covariance=False)
    else:
        k.rts_scan(xs, ps, pp, dt)


def _cumsum_at(part, n: int, at: np.ndarray, block: int = 65536) -> np.ndarray:
    """``np.concatenate([[0.0], np.cumsum(x)])[at]`` for x = part(slice) over [0, n), computed in
    blocks with the running sum carried (the same sequential sums, so the same values bit for bit)
    without a whole-length array; `at` sorted, in [0, n]."""
    out = np.empty(at.size)
    carry, j = 0.0, 0
    for s0 in range(0, n, block):
        s1 = min(n, s0 + block)
        cs = np.cumsum(np.concatenate([[carry], part(slice(s0, s1))]))  # cs[k] = the sum over [0, s0 + k)
        while j < at.size and at[j] <= s1:
            out[j] = cs[at[j] - s0]
            j += 1
        carry = cs[-1]
    while j < at.size:  # at = 0 on an empty range
        out[j] = carry
        j += 1
    return out


_PREP_BLOCK = 65536
"""Samples per block of `ShankKalman.prepare`'s per-sample gates."""


def sensor_axes(imu: ImuRecording) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (sensor frame) of the shank's long axis (pointing up) and anterior axis."""
    if imu.ml_axis == imu.long_axis or imu.ml_axis not in (0, 1, 2) or imu.long_axis not in (0, 1, 2):
        raise FusionError(f"IMU {imu.topic!r}: ml_axis={imu.ml_axis} and long_axis={imu.long_axis} must be two different axes in 0, 1, 2")
    m = np.zeros(3)
    m[imu.ml_axis] = np.sign(imu.ml_sign) or 1.0
    u = np.zeros(3)
    u[imu.long_axis] = np.sign(imu.long_sign) or 1.0
    # forward rotation about m moves the (upward) long axis backwards: du/dt = ω m×u = −ω e_ap
    return u, np.cross(u, m)


def _angular_accel(w: np.ndarray, dt: float, window_s: float = 0.05) -> np.ndarray:
    """dω/dt by a Savitzky–Golay derivative over ≈ 50 ms (a plain difference of a noisy 200 Hz gyro
    is ±100 deg/s² of noise, which would break every standing period into pieces)."""
    from ._signal import savgol_derivative

    n = int(round(window_s / dt)) | 1
    n = max(5, n)
    if w.size < n or not np.all(np.isfinite(w)):
        return np.gradient(w, dt)
    return savgol_derivative(w, n, 2, dt)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))



class _Gates:
    """`ShankKalman.prepare_blocks`' source of per-sample values: for block k ([k, k + 1) ×
    `_PREP_BLOCK`, always the whole block, so every value comes from the same expression on the
    same rows whatever slice is asked for) the accelerometer inclination, the specific force in
    the sagittal plane (long + i·anterior), the axial rate and, after `finish`, the angle
    measurement and its variance; the last block is kept."""

    def __init__(self, p: ShankKalmanParams, gyro: np.ndarray, acc: np.ndarray, u: np.ndarray, a: np.ndarray, sagittal):
        self.p, self.gyro, self.acc, self.u, self.a = p, gyro, acc, u, a
        self.sagittal = sagittal  # (ml_sign, ml_axis): `ImuRecording.sagittal_gyro_rad_s` = ml_sign · gyro[:, ml_axis]
        self.n = acc.shape[0]
        self._k, self._cols = -1, {}
        self.overrides: dict[str, dict[int, float]] = {"z_acc": {}, "r_acc": {}}  # sample → value, set after prepare
        self._ov: dict[str, tuple] = {}  # the overrides as sorted arrays (built when a slice is read)

    def gates(self, s0: int, al: np.ndarray):
        """(inclination, static, stance) of the block starting at s0, |dω/dt| `al`; keeps its columns."""
        p = self.p
        sl = slice(s0, min(self.n, s0 + _PREP_BLOCK))
        ac, gy = self.acc[sl], self.gyro[sl]
        fa, fu = ac @ self.a, ac @ self.u
        incl = np.arctan2(fa, fu)
        acc_dev = np.abs(np.linalg.norm(ac, axis=1) - p.gravity_m_s2)
        gyro_norm = np.linalg.norm(gy, axis=1)
        ok = np.isfinite(incl)
        static = ok & (acc_dev < p.static_acc_tol_m_s2) & (gyro_norm < p.static_gyro_deg_s * RAD_PER_DEG) & \
            (al < p.static_angular_accel_deg_s2 * RAD_PER_DEG)
        stance = None
        if p.stance_updates:
            stance = ok & ~static & (acc_dev < p.stance_acc_tol_m_s2) & (gyro_norm < p.stance_gyro_deg_s * RAD_PER_DEG) & \
                (al < p.stance_angular_accel_deg_s2 * RAD_PER_DEG)
        self._k, self._cols = s0 // _PREP_BLOCK, {"incl": incl, "force": fu + 1j * fa, "axial": gy @ self.u}
        return incl, static, stance

    def finish(self, offset: float, static: np.ndarray, stance: np.ndarray, r: np.ndarray) -> None:
        """The angle measurement's offset, masks and variances (quasi-static, mid-stance)."""
        self.offset, self.static, self.stance, (self.r_static, self.r_stance) = offset, static, stance, r
        self._k = -1

    def _block(self, k: int, name: str) -> np.ndarray:
        """Column `name` of block k (each column computed when first asked for; the block's kept)."""
        if k != self._k:
            self._k, self._cols = k, {}
        cols = self._cols
        if name not in cols:
            s0 = k * _PREP_BLOCK
            sl = slice(s0, min(self.n, s0 + _PREP_BLOCK))
            if name == "gyro":
                sign, axis = self.sagittal
                cols[name] = sign * self.gyro[sl, axis]
            elif name == "axial":
                cols[name] = self.gyro[sl] @ self.u
            elif name in ("incl", "force"):
                ac = self.acc[sl]
                fa, fu = ac @ self.a, ac @ self.u
                cols["incl"], cols["force"] = np.arctan2(fa, fu), fu + 1j * fa
            elif name == "z_acc":
                z = self._block(k, "incl") - self.offset
                z[~(self.static[sl] | self.stance[sl])] = np.nan
                cols[name] = z
            elif name == "r_acc":
                r = np.full(sl.stop - s0, np.nan)
                r[self.stance[sl]] = self.r_stance
                r[self.static[sl]] = self.r_static
                cols[name] = r
            else:
                raise KeyError(name)
        return cols[name]

    def column(self, name: str, s0: int, s1: int) -> np.ndarray:
        """Values [s0, s1) of column `name` (a new array)."""
        s0, s1 = max(0, s0), min(self.n, s1)
        parts = []
        for k in range(s0 // _PREP_BLOCK, (s1 - 1) // _PREP_BLOCK + 1 if s1 > s0 else s0 // _PREP_BLOCK):
            b0 = k * _PREP_BLOCK
            parts.append(self._block(k, name)[max(s0, b0) - b0:min(s1, b0 + _PREP_BLOCK) - b0])
        dtype = complex if name == "force" else float
        out = np.concatenate(parts) if len(parts) > 1 else (parts[0].copy() if parts else np.zeros(0, dtype=dtype))
        ov = self.overrides.get(name)
        if ov:
            if s1 - s0 == 1:
                if s0 in ov:
                    out[0] = ov[s0]
                return out
            if name not in self._ov:
                idx = np.array(sorted(ov), dtype=np.int64)
                self._ov[name] = (idx, np.array([ov[i] for i in idx.tolist()], dtype=float))
            idx, vals = self._ov[name]
            lo, hi = np.searchsorted(idx, [s0, s1])
            out[idx[lo:hi] - s0] = vals[lo:hi]
        return out


class _Column:
    """One of `_Gates`' columns as a read-only sequence of n values: ``col[a:b]`` (a step-1
    slice) computes them; ``col[i]`` one value; ``z_acc[i] = v`` / ``r_acc[i] = v`` (a stride
    update) is kept as an override of that sample."""

    def __init__(self, src: _Gates, name: str, n: int):
        self.src, self.name, self.size, self.shape = src, name, n, (n,)

    def __len__(self) -> int:
        return self.size

    def __array__(self, dtype=None, copy=None):
        """The whole column (e.g. for ``np.nan_to_num(col)``)."""
        out = self[0:self.size]
        return out if dtype is None else out.astype(dtype)

    def __getitem__(self, key):
        if isinstance(key, slice):
            s0, s1, step = key.indices(self.size)
            if step != 1:
                raise IndexError("_Column: only step-1 slices")
            return self.src.column(self.name, s0, s1)
        i = int(key) + (self.size if int(key) < 0 else 0)
        return self.src.column(self.name, i, i + 1)[0]

    def __setitem__(self, i, value) -> None:
        if self.name not in ("z_acc", "r_acc"):
            raise TypeError(f"_Column {self.name!r} is read-only")
        self.src.overrides[self.name][int(i)] = float(value)
        self.src._ov.pop(self.name, None)


class ShankKalman:
    """Kalman filter + RTS smoother for one shank IMU.

    >>> kin = ShankKalman().fit(imu).result_      # smoothed (offline)
    >>> kin = ShankKalman().fit(imu, smooth=False).result_   # causal forward pass only

    After `fit`: ``result_`` (`ShankKinematics`), ``filtered_`` (forward pass), ``static_mask_``.
    """

    def __init__(self, params: ShankKalmanParams | None = None):
        self.params = params or ShankKalmanParams()

    # ---------------------------------------------------------------- model matrices
    def matrices(self, dt: float) -> dict[str, np.ndarray]:
        """F, Q, H_gyro, H_acc, R_gyro, R_acc in SI units (rad, rad/s) for sample interval `dt`."""
        p = self.params
        q_a = (p.angular_accel_density_deg_s2_rthz * RAD_PER_DEG) ** 2
        q_b = (p.bias_walk_deg_s_rtsec * RAD_PER_DEG) ** 2
        F = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        Q = np.array([[q_a * dt**3 / 3, q_a * dt**2 / 2, 0.0], [q_a * dt**2 / 2, q_a * dt, 0.0], [0.0, 0.0, q_b * dt]])
        return {
            "F": F, "Q": Q,
            "H_gyro": np.array([[0.0, 1.0, 1.0]]), "H_acc": np.array([[1.0, 0.0, 0.0]]),
            "R_gyro": np.array([[(p.gyro_noise_density_deg_s_rthz * RAD_PER_DEG) ** 2 / dt]]),
            "R_acc": np.array([[(p.acc_angle_noise_deg * RAD_PER_DEG) ** 2]]),
        }

    def prepare(self, imu: ImuRecording) -> dict:
        """Validated inputs: dt, sagittal gyro (rad/s), accelerometer angle (rad, NaN where not
        quasi-static), initial state and covariance, mounting offset — whole-length arrays (the
        values of `prepare_blocks`' lazy columns, materialised)."""
        prep = self.prepare_blocks(imu)
        n = prep["gyro"].size
        for k in ("gyro", "z_acc", "r_acc", "force", "axial"):
            prep[k] = prep[k][0:n]
        return prep

    def prepare_blocks(self, imu: ImuRecording) -> dict:
        """`prepare`'s inputs with the per-sample columns ``z_acc``, ``r_acc``, ``force`` and
        ``axial`` as `_Column` objects: computed block by block (`_PREP_BLOCK`, from the IMU's own
        arrays) when a slice is read, so a long log holds only the gyro and the masks (10 bytes a
        sample instead of 51). The same numbers as whole arrays (the same expressions on the same
        blocks)."""
        p = self.params
        name = f"IMU {imu.topic!r} ({imu.side} {imu.segment})"
        t = np.asarray(imu.time_s, dtype=float)
        gyro = np.asarray(imu.gyro_rad_s, dtype=float)
        acc = np.asarray(imu.acc_m_s2, dtype=float)
        if t.ndim != 1 or t.size < 10:
            raise FusionError(f"{name}: expected at least 10 samples, got {t.size}")
        if gyro.shape != (t.size, 3) or acc.shape != (t.size, 3):
            raise FusionError(f"{name}: gyro {gyro.shape} and acc {acc.shape} must both be ({t.size}, 3)")
        if not np.all(np.isfinite(t)):
            raise FusionError(f"{name}: time_s has non-finite values; expected a uniform time grid")
        dts = np.diff(t)
        dt = float(np.median(dts))
        if not dt > 0 or np.max(np.abs(dts - dt)) > 0.01 * dt:
            raise FusionError(f"{name}: time_s is not uniform (step {dts.min():.6g}…{dts.max():.6g} s); "
                              "expected ingest's resampled uniform grid")
        del dts
        w_sag = imu.sagittal_gyro_rad_s.astype(float)
        src = _Gates(p, gyro, acc, *sensor_axes(imu), (imu.ml_sign, imu.ml_axis))
        alpha = _angular_accel(w_sag, dt)
        n = t.size
        # the per-sample gates, block by block (elementwise: the same numbers as whole-array
        # expressions, without their (n, 3) temporaries on a long log)
        static, stance = np.empty(n, dtype=bool), np.zeros(n, dtype=bool)
        first = -1  # the first sample with a finite inclination
        for s0 in range(0, n, _PREP_BLOCK):
            sl = slice(s0, min(n, s0 + _PREP_BLOCK))
            incl, st, sn = src.gates(s0, np.abs(alpha[sl]))
            static[sl] = st
            if p.stance_updates:
                stance[sl] = sn
            if first < 0:
                fin = np.flatnonzero(np.isfinite(incl))
                first = s0 + int(fin[0]) if fin.size else -1
        del alpha
        offset, bias0, bias0_sd, calibrated = 0.0, 0.0, p.initial_bias_sd_deg_s * RAD_PER_DEG, False
        if p.neutral_from_standing:
            min_len = int(round(p.standing_min_s / dt))
            tilt_max = p.standing_max_tilt_deg * RAD_PER_DEG
            for start, stop in _runs(static):
                if stop - start < min_len:
                    continue
                mean_incl = float(np.mean(src.column("incl", start, stop)))
                if abs(mean_incl) <= tilt_max:
                    offset = mean_incl
                    bias0 = float(np.nanmean(w_sag[start:stop]))
                    calibrated = True
                    break
        angle0 = float(src.column("incl", first, first + 1)[0] - offset) if first >= 0 else 0.0
        src.finish(offset, static, stance, (np.array([p.acc_angle_noise_deg, p.stance_acc_angle_noise_deg]) * RAD_PER_DEG) ** 2)
        rate0 = float(w_sag[0] - bias0) if np.isfinite(w_sag[0]) else 0.0
        del w_sag  # the passes read it block by block (`_Gates`)
        x0 = np.array([angle0, rate0, bias0])
        P0 = np.diag([(p.initial_angle_sd_deg * RAD_PER_DEG) ** 2, (p.initial_rate_sd_deg_s * RAD_PER_DEG) ** 2, bias0_sd**2])
        return {"dt": dt, "time_s": t, "gyro": _Column(src, "gyro", n), "z_acc": _Column(src, "z_acc", n), "r_acc": _Column(src, "r_acc", n),
                "static": static, "stance": stance,
                "force": _Column(src, "force", n), "stride_updates": np.zeros(t.size, dtype=bool),
                "axial": _Column(src, "axial", n),
                "x0": x0, "P0": P0,
                "offset": offset, "calibrated": calibrated}

    def filterpy_filter(self, dt: float, x0: np.ndarray, P0: np.ndarray):
        """The same filter as a filterpy `KalmanFilter` (dim_z=2: gyro, accelerometer angle)."""
        from filterpy.kalman import KalmanFilter

        m = self.matrices(dt)
        kf = KalmanFilter(dim_x=3, dim_z=2)
        kf.F, kf.Q = m["F"], m["Q"]
        kf.H = np.vstack([m["H_gyro"], m["H_acc"]])
        kf.R = np.diag([m["R_gyro"][0, 0], m["R_acc"][0, 0]])
        kf.x, kf.P = x0.reshape(3, 1).copy(), P0.copy()
        return kf

    # ---------------------------------------------------------------- batch passes
    def forward(self, gyro: np.ndarray, z_acc: np.ndarray, dt: float, x0: np.ndarray, P0: np.ndarray,
                r_acc: np.ndarray | None = None):
        """Forward pass. Returns (xs (n,3), Ps (n,3,3) posterior, Pp (n,3,3) prior); sample 0 is
        an update of (x0, P0) without a prediction, every later sample a predict + update (a
        non-finite gyro or accelerometer value skips that update). `r_acc`: per-sample variance of
        the accelerometer angle (rad²; default the params' quasi-static value)."""
        xs, ps, pp = self._forward6(gyro, z_acc, dt, x0, P0, r_acc)
        return xs, _sym(ps), _sym(pp)

    def _forward6(self, gyro, z_acc, dt, x0, P0, r_acc):
        """The compiled forward pass (`fusion._kalman_scan.forward_scan`): covariances as (n, 6)
        upper entries [00, 01, 02, 11, 12, 22]."""
        forward_scan = _kernels().forward_scan

        m = self.matrices(dt)
        Q = m["Q"]
        ra = float(m["R_acc"][0, 0])
        n = gyro.size
        r = np.full(n, ra) if r_acc is None else np.where(np.isfinite(r_acc), r_acc, ra)
        P0 = np.asarray(P0, dtype=float)
        p0 = np.array([P0[0, 0], P0[0, 1], P0[0, 2], P0[1, 1], P0[1, 2], P0[2, 2]])
        xs, ps, pp = np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 6))
        forward_scan(np.ascontiguousarray(gyro, dtype=float), np.ascontiguousarray(z_acc, dtype=float), r, float(dt),
                     float(Q[0, 0]), float(Q[0, 1]), float(Q[1, 1]), float(Q[2, 2]), float(m["R_gyro"][0, 0]),
                     np.asarray(x0, dtype=float).copy(), p0, xs, ps, pp)
        return xs, ps, pp

    def smooth(self, xs: np.ndarray, Ps: np.ndarray, Pp: np.ndarray, dt: float):
        """RTS smoother over a forward pass: filterpy's `rts_smoother` recursion, compiled
        (`fusion._kalman_scan.rts_scan`; a test checks it against filterpy to round-off)."""
        rts_scan = _kernels().rts_scan

        iu = ([0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2])
        xsm = np.array(xs, dtype=float, copy=True)
        ps = np.ascontiguousarray(np.asarray(Ps)[:, iu[0], iu[1]])
        rts_scan(xsm, ps, np.ascontiguousarray(np.asarray(Pp)[:, iu[0], iu[1]]), float(dt))
        return xsm, _sym(ps)

    # ---------------------------------------------------------------- the verb
    def fit(self, imu: ImuRecording, smooth: bool = True, keep_filtered: bool = True) -> "ShankKalman":
        """Filter (and smooth) `imu`. ``keep_filtered=False`` does not keep the forward pass as
        ``filtered_`` (its arrays are smoothed in place: half the memory on a long log)."""
        rts_scan = _kernels().rts_scan

        prep = self.prepare(imu)
        dt = prep["dt"]
        xs, ps, pp = self._forward6(prep["gyro"], prep["z_acc"], dt, prep["x0"], prep["P0"], prep["r_acc"])
        strides = self.steady_strides(prep) if self.params.stride_gravity_updates else []
        if strides:
            self._add_stride_gravity(prep, xs, ps, pp, strides)  # smooths this first pass in place
            del xs, ps, pp  # before the second pass allocates its own (a long log: ~120 bytes a sample)
            xs, ps, pp = self._forward6(prep["gyro"], prep["z_acc"], dt, prep["x0"], prep["P0"], prep["r_acc"])
        self.filtered_ = self._result(imu, prep, xs, ps, smoothed=False) if keep_filtered or not smooth else None
        if smooth:
            rts_scan(xs, ps, pp, float(dt))  # in place: xs, ps are now the smoothed state
            del pp
            for k in ("force", "axial", "z_acc", "r_acc"):  # inputs of the passes, not of the result
                prep.pop(k, None)
            self.result_ = self._result(imu, prep, xs, ps, smoothed=True, inplace=True)
        else:
            self.result_ = self.filtered_
        self.static_mask_ = prep["static"]
        return self

    def fit_windows(self, imu: ImuRecording, times_s, window_s: float | None = None, chunk: int | None = None) -> "WindowedKinematics":
        """`fit(imu).result_` (smoothed, stride-gravity pass included) kept only within ±`window_s`
        (default `WINDOW_S`) of each of `times_s`, computed in blocks of `chunk` samples (default
        `CHUNK_SAMPLES`; `_ChunkedPass`): the pass arrays of a long log (≈ 120 bytes a sample) shrink
        to one block, the result to the windows. The same recursions in the same order as `fit`, so
        the same numbers (tests/test_fusion_stream.py)."""
        return _fit_windows(self, imu, times_s, WINDOW_S if window_s is None else window_s,
                            CHUNK_SAMPLES if chunk is None else chunk)

    def steady_strides(self, prep: dict) -> list[tuple[int, int]]:
        """[start, stop) sample ranges of the steady strides (see ``stride_gravity_updates``)."""
        from ._signal import find_peaks
        from .events import STRIDE_TIME_RANGE_S, lowpass

        p = self.params
        g = np.nan_to_num(prep["gyro"]) * DEG_PER_RAD
        fs = 1.0 / prep["dt"]
        if g.size < 3 * fs:
            return []
        slow = lowpass(g, fs, 3.0)
        top = float(np.percentile(slow, 99))
        peaks = find_peaks(slow, height=max(50.0, 0.5 * top), distance=int(0.5 * fs))
        d = np.diff(peaks) / fs
        if d.size < 3:
            return []
        lo, hi = STRIDE_TIME_RANGE_S
        j = np.arange(1, d.size - 1)
        ok = (d[j] >= lo) & (d[j] <= hi) & (np.abs(d[j - 1] - d[j]) <= p.stride_similarity * d[j]) & \
            (np.abs(d[j + 1] - d[j]) <= p.stride_similarity * d[j])
        a, b = peaks[j], peaks[j + 1]
        del g, slow
        # per stride, by cumulative sums read at the stride ends only: any quasi-static sample, any
        # non-finite force, mean axial rate
        at, n_all = np.unique(np.concatenate([a, b])), prep["static"].size
        n_static = _cumsum_at(lambda sl: prep["static"][sl], n_all, at)
        n_bad = _cumsum_at(lambda sl: ~np.isfinite(prep["force"][sl]), n_all, at)
        ax = _cumsum_at(lambda sl: np.nan_to_num(prep["axial"][sl]), n_all, at)
        ia, ib = np.searchsorted(at, a), np.searchsorted(at, b)
        ok &= (n_static[ib] - n_static[ia] == 0) & (n_bad[ib] - n_bad[ia] == 0)
        ok &= np.abs((ax[ib] - ax[ia]) / (b - a)) <= p.stride_turn_rate_deg_s * RAD_PER_DEG  # a turn is not planar
        return list(zip(a[ok].tolist(), b[ok].tolist()))

    def _add_stride_gravity(self, prep: dict, xs, ps, pp, strides=None) -> int:
        """Second pass input: the gyro-integrated angle's offset from each steady stride's mean
        specific force, as an angle measurement at the stride's midpoint. Returns how many.
        Smooths the forward pass's mean (xs) in place: the caller runs the filter again after it."""
        strides = self.steady_strides(prep) if strides is None else strides
        if not strides:
            return 0
        xsm = xs
        _rts_mean_only(xsm, ps, pp, float(prep["dt"]))  # in place: the smoothed angle, the best trajectory to rotate by
        theta = xsm[:, 0] + prep["offset"]          # the sensor's own inclination estimate
        var = (self.params.stride_gravity_noise_deg * RAD_PER_DEG) ** 2
        rot = np.concatenate([[0.0], np.cumsum(np.nan_to_num(prep["force"] * np.exp(-1j * theta)))])  # strides: all finite
        for a, b in strides:
            e = -float(np.angle(rot[b] - rot[a]))  # the stride's mean specific force is e from vertical: θ̂ = true + e
            mid = (a + b) // 2
            if np.isfinite(prep["z_acc"][mid]):
                continue
            prep["z_acc"][mid] = xsm[mid, 0] - e
            prep["r_acc"][mid] = var
            prep["stride_updates"][mid] = True
        return int(prep["stride_updates"].sum())

    def _result(self, imu, prep, xs, ps, smoothed: bool, inplace: bool = False) -> ShankKinematics:
        """Kinematics in degrees from the state (n, 3) and covariance upper entries (n, 6) in radians
        (`inplace`: ps is scaled in place, no copy)."""
        if inplace:
            ps *= DEG_PER_RAD**2
        cov = _sym(ps if inplace else ps * DEG_PER_RAD**2)
        return ShankKinematics(
            side=imu.side, topic=imu.topic, time_s=prep["time_s"],
            angle_deg=xs[:, 0] * DEG_PER_RAD, rate_deg_s=xs[:, 1] * DEG_PER_RAD, bias_deg_s=xs[:, 2] * DEG_PER_RAD,
            covariance_deg=cov,
            static_mask=prep["static"], stance_mask=prep["stance"], gyro_deg_s=prep["gyro"] * DEG_PER_RAD,
            mounting_offset_deg=prep["offset"] * DEG_PER_RAD, calibrated_from_standing=prep["calibrated"],
            smoothed=smoothed, params=self.params)


def _sym(flat6: np.ndarray) -> np.ndarray:
    """(n, 6) upper-triangle entries [00, 01, 02, 11, 12, 22] → (n, 3, 3)."""
    idx = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])
    return flat6[:, idx]


# ---------------------------------------------------------------- chunked (bounded-memory) smoother
CHUNK_SAMPLES = 32768
"""Samples per block of `ShankKalman.fit_windows` (≈ 4 MB of pass arrays, whatever the log's length)."""

WINDOW_S = 0.25
"""Half-width (s) of the smoothed kinematics `fit_windows` keeps around each requested time: the
toe-off estimator reads them at t0 and at t0 ± 2.65 × 40 ms (7-point Gauss–Hermite)."""


@dataclass
class WindowedKinematics:
    """The smoothed kinematics of `ShankKinematics`, kept only on the samples ``rows`` (windows
    around the requested times) of the full grid ``time_s``; `at` is `ShankKinematics.at` on them
    (the same numbers) and raises outside the windows."""

    side: str
    topic: str
    time_s: np.ndarray
    rows: np.ndarray
    angle_deg: np.ndarray
    rate_deg_s: np.ndarray
    bias_deg_s: np.ndarray
    covariance_deg: np.ndarray
    mounting_offset_deg: float
    calibrated_from_standing: bool
    n_stride_updates: int
    smoothed: bool = True
    params: ShankKalmanParams = field(default_factory=ShankKalmanParams)

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """[angle, rate] (deg, deg/s) and their 2×2 covariance, linearly interpolated at `t_s`."""
        if not (self.time_s[0] <= t_s <= self.time_s[-1]):
            raise FusionError(f"shank {self.side} ({self.topic}): t={t_s:.3f} s outside the recording "
                              f"[{self.time_s[0]:.3f}, {self.time_s[-1]:.3f}] s")
        k = int(np.clip(np.searchsorted(self.time_s, t_s) - 1, 0, self.time_s.size - 2))
        j = int(np.searchsorted(self.rows, k))
        if j + 1 >= self.rows.size or self.rows[j] != k or self.rows[j + 1] != k + 1:
            raise FusionError(f"shank {self.side} ({self.topic}): t={t_s:.3f} s is outside the windows kept by fit_windows")
        w = (t_s - self.time_s[k]) / (self.time_s[k + 1] - self.time_s[k])
        mean = np.array([(1 - w) * self.angle_deg[j] + w * self.angle_deg[j + 1],
                         (1 - w) * self.rate_deg_s[j] + w * self.rate_deg_s[j + 1]])
        cov = (1 - w) * self.covariance_deg[j, :2, :2] + w * self.covariance_deg[j + 1, :2, :2]
        return mean, cov


def _window_rows(time_s: np.ndarray, times_s, half_s: float) -> np.ndarray:
    """Sorted sample indices within ±`half_s` of any of `times_s` (plus one on each side)."""
    n = time_s.size
    t = np.asarray(times_s, dtype=float).ravel()
    t = t[np.isfinite(t)]
    if t.size == 0:
        return np.zeros(0, dtype=np.int64)
    lo = np.clip(np.searchsorted(time_s, t - half_s) - 1, 0, n - 1)
    hi = np.clip(np.searchsorted(time_s, t + half_s) + 1, 0, n - 1)
    mark = np.zeros(n + 1, dtype=np.int32)
    np.add.at(mark, lo, 1)
    np.add.at(mark, hi + 1, -1)
    return np.flatnonzero(np.cumsum(mark[:n]) > 0)


class _ChunkedPass:
    """One forward pass + RTS smoother of `ShankKalman` over blocks of `chunk` samples, in bounded
    memory and with the same numbers as the whole-array passes (`fusion._kalman_scan`):

    * forward: each block is `forward_scan` started from the previous block's last posterior,
      given as a leading sample with no measurement (so the kernel predicts from it exactly as
      the whole-array pass does); only each block's last posterior is kept (a checkpoint);
    * backward: from the last block to the first, the block's forward pass is recomputed from its
      checkpoint and `rts_scan` runs over it with the next block's first smoothed state (and its
      prior covariance) appended as the last row — the recursion the whole-array smoother runs.

    `visit(a, xs, ps)` receives each smoothed block [a, a + len) (blocks arrive last first)."""

    def __init__(self, kal: "ShankKalman", prep: dict, chunk: int):
        self.kal, self.prep, self.chunk = kal, prep, max(2, int(chunk))
        m = kal.matrices(prep["dt"])
        self.q = (float(m["Q"][0, 0]), float(m["Q"][0, 1]), float(m["Q"][1, 1]), float(m["Q"][2, 2]))
        self.rg, self.ra = float(m["R_gyro"][0, 0]), float(m["R_acc"][0, 0])
        P0 = np.asarray(prep["P0"], dtype=float)
        self.p0 = np.array([P0[0, 0], P0[0, 1], P0[0, 2], P0[1, 1], P0[1, 2], P0[2, 2]])
        self.x0 = np.asarray(prep["x0"], dtype=float)

    def _block(self, a: int, b: int, x_prev, p_prev, extra: int = 0):
        """Forward pass over [a, b); from (x0, P0) at a = 0, else from the posterior at a - 1
        (`extra` rows more at the end of each array, left for the caller)."""
        forward_scan = _kernels().forward_scan

        prep, lead = self.prep, 0 if a == 0 else 1
        g = np.empty(b - a + lead)
        z = np.empty(b - a + lead)
        r_in = prep["r_acc"][a:b]
        r = np.empty(b - a + lead)
        g[lead:], z[lead:] = prep["gyro"][a:b], prep["z_acc"][a:b]
        r[lead:] = np.where(np.isfinite(r_in), r_in, self.ra)
        if lead:
            g[0] = z[0] = np.nan
            r[0] = self.ra
        x0, p0 = (self.x0, self.p0) if a == 0 else (x_prev, p_prev)
        n = g.size
        xs, ps, pp = np.empty((n + extra, 3)), np.empty((n + extra, 6)), np.empty((n + extra, 6))
        forward_scan(g, z, r, float(self.prep["dt"]), *self.q, self.rg, np.array(x0, dtype=float), np.array(p0, dtype=float),
                     xs[:n], ps[:n], pp[:n])
        return xs[lead:], ps[lead:], pp[lead:]

    def run(self, visit, covariance: bool = True) -> None:
        """``covariance=False``: the visits get the smoothed mean only (ps is not smoothed)."""
        rts_scan = _kernels().rts_scan if covariance else _rts_mean_only

        n, c, dt = self.prep["gyro"].size, self.chunk, float(self.prep["dt"])
        edges = list(range(0, n, c)) + [n]
        ckpt = [None]  # posterior (x, p6) at the last sample of each block
        for a, b in zip(edges[:-2], edges[1:-1]):
            xs, ps, _ = self._block(a, b, *(ckpt[-1] or (None, None)))
            ckpt.append((xs[-1].copy(), ps[-1].copy()))
        nxt = None  # (smoothed x, smoothed p6, prior p6) at the first sample of the block after
        for i in range(len(edges) - 2, -1, -1):
            a, b = edges[i], edges[i + 1]
            xs, ps, pp = self._block(a, b, *(ckpt[i] or (None, None)), extra=0 if nxt is None else 1)
            if nxt is not None:  # the next block's first smoothed state and prior as the last row
                xs[-1], ps[-1], pp[-1] = nxt
            rts_scan(xs, ps, pp, dt)
            m = b - a
            nxt = (xs[0].copy(), ps[0].copy(), pp[0].copy())
            visit(a, xs[:m], ps[:m])


def _fit_windows(kal: "ShankKalman", imu: ImuRecording, times_s, window_s: float, chunk: int) -> WindowedKinematics:
    """`ShankKalman.fit_windows` (see there)."""
    prep = kal.prepare_blocks(imu)
    n = prep["gyro"].size
    strides = kal.steady_strides(prep) if kal.params.stride_gravity_updates else []
    n_upd = 0
    if strides:
        # first pass: the smoothed angle (8 bytes a sample), then the stride sums of
        # `_add_stride_gravity` from the same running sum, block by block in sample order
        ang = np.empty(n)

        def keep_angle(a, xs, ps):
            ang[a:a + xs.shape[0]] = xs[:, 0]

        _ChunkedPass(kal, prep, chunk).run(keep_angle, covariance=False)
        need = np.unique(np.array([i for s in strides for i in s], dtype=np.int64))
        rot = np.empty(need.size, dtype=complex)
        carry, j = 0.0 + 0.0j, 0
        force, offset = prep["force"], prep["offset"]
        for a in range(0, n, chunk):  # rot[i] = Σ_{k<i} (as concatenate([[0], cumsum(...)]))
            b = min(n, a + chunk)
            f_ab = force[a:b]  # held by a name: a bare temporary would be multiplied in place (numpy's elision), rounding otherwise
            part = np.nan_to_num(f_ab * np.exp(-1j * (ang[a:b] + offset)))
            del f_ab
            cs = np.cumsum(np.concatenate([[carry], part]))  # cs[k] = rot[a + k]
            while j < need.size and need[j] <= b:
                if need[j] >= a:
                    rot[j] = cs[need[j] - a]
                j += 1
            carry = cs[-1]
        at = {int(i): rot[k] for k, i in enumerate(need.tolist())}
        var = (kal.params.stride_gravity_noise_deg * RAD_PER_DEG) ** 2
        for a, b in strides:
            e = -float(np.angle(at[b] - at[a]))
            mid = (a + b) // 2
            if np.isfinite(prep["z_acc"][mid]):
                continue
            prep["z_acc"][mid] = ang[mid] - e
            prep["r_acc"][mid] = var
            prep["stride_updates"][mid] = True
        n_upd = int(prep["stride_updates"].sum())
        del ang
    rows = _window_rows(prep["time_s"], times_s, window_s)
    out_x, out_6 = np.empty((rows.size, 3)), np.empty((rows.size, 6))

    def keep_rows(a, xs, ps):
        lo, hi = np.searchsorted(rows, [a, a + xs.shape[0]])
        out_x[lo:hi] = xs[rows[lo:hi] - a]
        out_6[lo:hi] = ps[rows[lo:hi] - a]  # the upper entries: (n, 3, 3) after the pass, when its blocks are gone

    _ChunkedPass(kal, prep, chunk).run(keep_rows)
    out_c = np.empty((rows.size, 3, 3))
    for i in range(0, rows.size, CHUNK_SAMPLES):  # in pieces: no whole-size temporary beside out_6 and out_c
        out_c[i:i + CHUNK_SAMPLES] = _sym(out_6[i:i + CHUNK_SAMPLES]) * DEG_PER_RAD**2
    del out_6
    return WindowedKinematics(side=imu.side, topic=imu.topic, time_s=prep["time_s"], rows=rows, angle_deg=out_x[:, 0] * DEG_PER_RAD,
                              rate_deg_s=out_x[:, 1] * DEG_PER_RAD, bias_deg_s=out_x[:, 2] * DEG_PER_RAD, covariance_deg=out_c,
                              mounting_offset_deg=prep["offset"] * DEG_PER_RAD, calibrated_from_standing=prep["calibrated"],
                              n_stride_updates=n_upd, params=kal.params)
