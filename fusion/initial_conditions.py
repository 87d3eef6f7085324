"""The model's six free initial conditions at right toe-off (Eqs. 15–16), with covariance.

``x = [θ11, θ21, θ22, θ̇11, θ̇21, θ̇22]`` (deg, deg/s; `model.state.IC_NAMES` order). Right toe-off
starts the model's cycle: the right leg trails (its toe leaves the ground), the left leg is in
front, just after its heel strike.

What the shank IMUs observe (shank inclination = θ_i1 − θ_i2, forward positive):

* right shank → θ21 − θ22 and θ̇21 − θ̇22: only the *difference* of hip and knee; the split
  between them comes from the prior (source ``"partial"``);
* left shank → θ11 − θ12 and θ̇11 − θ̇12. The model assumes a straight front knee (Eq. 12,
  θ12 = 0), but real gait has the front knee flexed ≈ 21° (Winter) at contralateral toe-off.
  θ12, θ̇12 are treated as nuisance measurements with the `Prior`'s front-knee mean and SD, so
  θ11 is measured up to that uncertainty (source ``"measured"``). Set the front-knee prior to
  mean 0 to impose Eq. 12 instead.
* right thigh → θ21 and θ̇21, left thigh → θ11 and θ̇11 (thigh inclination = hip angle: the model
  has no pelvis). With both thighs and the right shank every component is measured: θ22 =
  θ21 − (θ21 − θ22) from thigh − shank (source ``"measured"``).
* components no sensor touches come from the prior (source ``"prior"``).

How much the data moved each component from the prior is ``ToeOffEstimate.data_share``
(1 − posterior variance / prior variance: 0 = the prior alone, 1 = the data alone);
components below ``PRIOR_DOMINATED_SHARE`` (0.5: the prior carries more weight than the data)
are flagged in ``prior_dominated``.

The prior is Winter's normative gait at right toe-off (61.5 % of the stride from right heel
strike, Winter's vertical GRF < 0.05 BW; the left side shifted by half a stride): θ11 = 15.5°,
θ21 = −4.9°, θ22 = 44.0°, θ̇11 = −58, θ̇21 = 125, θ̇22 = 298 deg/s (rates for Winter's 1.14 s
stride), with SDs of 6°, 6°, 8° and 60, 60, 100 deg/s: about Winter's between-subject SD for the
angles, and for the rates the change over ±3 % of the cycle in toe-off timing.

Measurement noise at each toe-off: the smoother's covariance of [angle, rate] at t0, plus the
event timing uncertainty ``toe_off_time_sd_ms`` propagated by Gauss–Hermite quadrature through the
smoothed curves (a shared, correlated error on all measured numbers, since both shanks are read at
the same t0; quadrature rather than a first-order term because toe-off sits at a gyro minimum,
where the rate's slope vanishes but its timing error does not).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from model.state import IC_NAMES, InitialConditions

from ._params import ParamsMixin
from .errors import FusionError
from .shank_kf import ShankKinematics


PRIOR_DOMINATED_SHARE = 0.5
"""A component whose data share 1 − var_post/var_prior is below this is *prior-dominated*."""

SENSOR_KEYS = ("right", "left", "right_thigh", "left_thigh")
"""Sensor names of `ToeOffEstimator.estimate`: the shanks (``right``, ``left``) and the thighs."""


@dataclass(frozen=True)
class Prior(ParamsMixin):
    """Gaussian prior on the six initial conditions (Winter normative, see module docstring)."""

    mean: tuple[float, ...] = (15.51, -4.93, 44.03, -58.3, 125.2, 297.9)
    sd: tuple[float, ...] = (6.0, 6.0, 8.0, 60.0, 60.0, 100.0)
    front_knee_deg: float = 21.11
    front_knee_sd_deg: float = 6.0
    front_knee_rate_deg_s: float = 48.3
    front_knee_rate_sd_deg_s: float = 80.0

    def __post_init__(self) -> None:
        if len(self.mean) != 6 or len(self.sd) != 6 or min(self.sd) <= 0:
            raise FusionError(f"Prior: mean and sd need 6 values each ({', '.join(IC_NAMES)}), sd > 0")
        object.__setattr__(self, "mean", tuple(map(float, self.mean)))
        object.__setattr__(self, "sd", tuple(map(float, self.sd)))

    @property
    def covariance(self) -> np.ndarray:
        return np.diag(np.square(self.sd))


@dataclass(frozen=True)
class ToeOffParams(ParamsMixin):
    toe_off_time_sd_ms: float = 40.0
    """1-SD uncertainty of the detected toe-off time (the shank-gyro detector against foot
    pressure on Marpino is 25–100 ms early depending on the pressure threshold: docs/validation.md)."""
    timing_in_update: bool = False
    """How the toe-off timing uncertainty enters. False (default): as a *consider* term: the update
    weighs prior and data by the sensors' own noise (and the stride-to-stride scatter), and the
    timing covariance, mapped through the gain, is added to the reported covariance afterwards. A
    timing error moves every measured number along the trajectory; the Winter prior (another
    population: real toe-off rates fall outside it, docs/validation.md) cannot correct that, so
    letting it pull the estimate back to Winter only hides the data (on the four straight Marpino
    walks the per-stride slopes on the thigh/shank readings drop to 0.2–0.7 with True).
    True: as measurement noise in the update (the behaviour before issue 11 item 2)."""
    outlier_mad: float = 3.0
    """Strides further than this many (scaled) MADs from the median are left out of the recording
    mean (the MAD floored at the strides' own measurement SD, sensor + timing)."""


@dataclass
class ToeOffEstimate:
    """One estimate of the initial conditions: ``mean`` (6,) in IC_NAMES order (deg, deg/s),
    ``covariance`` (6, 6), ``source`` per component ("measured" | "partial" | "prior"),
    ``t_s`` the toe-off time (None for a recording mean), ``n_strides`` behind it."""

    mean: np.ndarray
    covariance: np.ndarray
    source: tuple[str, ...]
    t_s: float | None = None
    n_strides: int = 1
    sensors: tuple[str, ...] = ()
    uses_prior: bool = True
    prior: Prior = field(default_factory=Prior)
    update_covariance: np.ndarray | None = None
    """Posterior covariance of the prior-vs-data update alone (without the timing consider term
    that ``covariance`` includes); `data_share` is computed from it when set."""

    @property
    def sd(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    @property
    def measured(self) -> np.ndarray:
        """True where the component is measured (directly, or as part of a measured combination)."""
        return np.array([s != "prior" for s in self.source])

    @property
    def data_share(self) -> np.ndarray:
        """Per component, how much the data moved it from the prior: 1 − posterior variance /
        prior variance (0 = prior only, 1 = data only). All ones for an estimate without a prior."""
        if not self.uses_prior:
            return np.ones(6)
        prior_var = np.square(np.asarray(self.prior.sd, dtype=float))
        cov = self.covariance if self.update_covariance is None else self.update_covariance
        return np.clip(1.0 - np.diag(cov) / prior_var, 0.0, 1.0)

    @property
    def prior_dominated(self) -> np.ndarray:
        """True where the prior outweighs the data (`data_share` < `PRIOR_DOMINATED_SHARE`)."""
        return self.data_share < PRIOR_DOMINATED_SHARE

    def as_initial_conditions(self) -> InitialConditions:
        return InitialConditions.from_array(self.mean)

    def outside_table1(self) -> list[dict]:
        """Components whose mean lies outside the paper's Table 1 range (`model.grid.PAPER_IC_RANGES`,
        the grid the model was studied on), one dict each: ``name``, ``value``, ``sd``, ``range``
        [lo, hi] and ``beyond`` (signed distance past the nearer bound, in SDs of the estimate)."""
        from model.grid import PAPER_IC_RANGES

        out = []
        for name, m, sd in zip(IC_NAMES, self.mean, self.sd):
            a, b = PAPER_IC_RANGES[name][:2]
            lo, hi = min(a, b), max(a, b)
            if not lo <= m <= hi:
                edge = lo if m < lo else hi
                out.append({"name": name, "value": float(m), "sd": float(sd), "range": [lo, hi],
                            "beyond": float((m - edge) / sd) if sd > 0 else float("inf")})
        return out

    def summary_lines(self) -> list[str]:
        """Text form: one line per component, mean ± SD, its source and data share, and a
        ``PRIOR-DOMINATED`` flag where the prior outweighs the data."""
        units = ("deg",) * 3 + ("deg/s",) * 3
        out = []
        for name, m, sd, src, share, flag, u in zip(IC_NAMES, self.mean, self.sd, self.source, self.data_share,
                                                     self.prior_dominated, units):
            out.append(f"{name:>9} = {m:8.1f} ± {sd:5.1f} {u:<5}  {src:<8} data share {share:4.2f}"
                       + ("  PRIOR-DOMINATED" if flag else ""))
        for o in self.outside_table1():
            out.append(f"{o['name']:>9} = {o['value']:.1f} is outside Table 1's range {o['range'][0]:g}…{o['range'][1]:g} "
                       f"({o['beyond']:+.1f} SD past it)")
        return out

    def to_dict(self) -> dict:
        return {"t_s": self.t_s, "n_strides": self.n_strides, "sensors": list(self.sensors),
                "mean": dict(zip(IC_NAMES, map(float, self.mean))), "sd": dict(zip(IC_NAMES, map(float, self.sd))),
                "source": dict(zip(IC_NAMES, self.source)),
                "data_share": dict(zip(IC_NAMES, map(float, self.data_share))),
                "prior_dominated": [n for n, f in zip(IC_NAMES, self.prior_dominated) if f],
                "outside_table1": self.outside_table1(),
                "covariance": self.covariance.tolist()}


def kalman_update(mean, cov, z, R, H, return_gain: bool = False):
    """Posterior of N(mean, cov) after z = H x + v, v ~ N(0, R), in the Joseph form of
    `filterpy.kalman.update` (tests/test_fusion_thigh.py checks it equal to filterpy's); with
    `return_gain` also the gain K.

    Written out (four lines) rather than imported: `import filterpy.kalman` pulls in scipy.stats
    through filterpy.stats, 1.3–2 s of every `ppclmp run` (`python -X importtime`), for one update."""
    x, P = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
    z, R, H = np.asarray(z, dtype=float), np.asarray(R, dtype=float), np.asarray(H, dtype=float)
    S = H @ P @ H.T + R
    K = np.linalg.solve(S.T, H @ P.T).T  # K = P Hᵀ S⁻¹
    x = x + K @ (z - H @ x)
    IKH = np.eye(P.shape[0]) - K @ H
    P = IKH @ P @ IKH.T + K @ R @ K.T
    return (x, P, K) if return_gain else (x, P)


def fuse(a: ToeOffEstimate, b: ToeOffEstimate) -> ToeOffEstimate:
    """Kalman update of estimate `a` by estimate `b` (b read as a direct measurement of all six
    components). If both used the same prior, b's prior information is taken out first (else the
    prior would count twice)."""
    Pb = b.covariance
    mb = b.mean
    if a.uses_prior and b.uses_prior:
        Ib = np.linalg.inv(Pb) - np.linalg.inv(b.prior.covariance)
        hb = np.linalg.solve(Pb, mb) - np.linalg.solve(b.prior.covariance, np.array(b.prior.mean))
        w, V = np.linalg.eigh(Ib)
        w = np.maximum(w, 1e-12)  # prior-only directions: (almost) no information
        Pb = (V / w) @ V.T
        mb = Pb @ hb
    mean, cov = kalman_update(a.mean, a.covariance, mb, Pb, np.eye(6))
    source = tuple("measured" if "measured" in (sa, sb) else ("partial" if "partial" in (sa, sb) else "prior")
                   for sa, sb in zip(a.source, b.source))
    return ToeOffEstimate(mean=mean, covariance=0.5 * (cov + cov.T), source=source, t_s=a.t_s if a.t_s is not None else b.t_s,
                          n_strides=max(a.n_strides, b.n_strides), sensors=tuple(dict.fromkeys(a.sensors + b.sensors)),
                          uses_prior=a.uses_prior or b.uses_prior, prior=a.prior)


_GH_NODES, _GH_WEIGHTS = np.polynomial.hermite_e.hermegauss(7)
_GH_WEIGHTS = _GH_WEIGHTS / _GH_WEIGHTS.sum()


def timing_covariance(f, t0: float, sd_t: float) -> np.ndarray:
    """Second moment about f(t0) of f(t0 + δ), δ ~ N(0, sd_t²), by 7-point Gauss–Hermite: the
    effect of the event-time uncertainty, curvature included (at a gyro minimum the rate's
    first derivative is zero but its error is not)."""
    f0 = np.asarray(f(t0), dtype=float)
    d = np.array([np.asarray(f(t0 + sd_t * x), dtype=float) - f0 for x in _GH_NODES])
    return (d * _GH_WEIGHTS[:, None]).T @ d


class ToeOffEstimator:
    """Initial conditions at each right toe-off from smoothed shank kinematics (one or both sides).

    ``estimate(toe_off_times, right=kin_r, left=kin_l)`` sets ``per_stride_`` (one ToeOffEstimate
    per toe-off), ``estimate_`` (the recording's estimate from the robust mean over those toe-offs,
    a ToeOffEstimate) and ``measurements_`` (the per-toe-off measurement vectors).
    """

    def __init__(self, params: ToeOffParams | None = None, prior: Prior | None = None):
        self.params = params or ToeOffParams()
        self.prior = prior or Prior()

    def _model(self, sides: tuple[str, ...]):
        """Observation rows and per-row offsets/variances for the given shanks."""
        pr = self.prior
        H, offset, extra = [], [], []
        for side in sides:
            if side == "left":
                H += [[1, 0, 0, 0, 0, 0], [0, 0, 0, 1, 0, 0]]
                offset += [-pr.front_knee_deg, -pr.front_knee_rate_deg_s]  # z = θ11 − θ12
                extra += [pr.front_knee_sd_deg**2, pr.front_knee_rate_sd_deg_s**2]
            elif side == "right":
                H += [[0, 1, -1, 0, 0, 0], [0, 0, 0, 0, 1, -1]]  # z = θ21 − θ22
                offset += [0.0, 0.0]
                extra += [0.0, 0.0]
            else:  # thighs: z = θ_i1 (the thigh's inclination is the model's hip angle)
                j = 0 if side == "left_thigh" else 1
                H += [[float(c == j) for c in range(6)], [float(c == j + 3) for c in range(6)]]
                offset += [0.0, 0.0]
                extra += [0.0, 0.0]
        H = np.array(H, dtype=float)
        source = []
        for j in range(6):
            col = H[:, j] != 0
            e = np.eye(6)[j]
            if not col.any():
                source.append("prior")
            elif np.linalg.matrix_rank(np.vstack([H, e])) == np.linalg.matrix_rank(H):
                source.append("measured")  # e_j is a combination of the measured rows
            else:
                source.append("partial")
        return H, np.array(offset), np.diag(extra), tuple(source)

    def reads_within_s(self) -> float:
        """How far (s) from a toe-off `measure` reads the kinematics: the outermost Gauss–Hermite
        node × the timing SD, plus 20 ms (`ShankKalman.fit_windows` need keep no more)."""
        return float(np.max(np.abs(_GH_NODES))) * self.params.toe_off_time_sd_ms / 1000.0 + 0.02

    def measure(self, t0: float, kins: dict[str, ShankKinematics]):
        """Measurement vector z (sensor order), the sensors' covariance R and the toe-off timing's
        covariance R_t (Gauss–Hermite through the smoothed curves)."""
        sd_t = self.params.toe_off_time_sd_ms / 1000.0
        lo = max(k.time_s[0] for k in kins.values())
        hi = min(k.time_s[-1] for k in kins.values())

        def f(t):
            t = min(max(t, lo), hi)
            return np.concatenate([kins[side].at(t)[0] for side in kins])

        z = f(t0)
        R = np.zeros((z.size, z.size))
        for i, side in enumerate(kins):
            R[2 * i:2 * i + 2, 2 * i:2 * i + 2] = kins[side].at(t0)[1]
        return z, R, timing_covariance(f, t0, sd_t)

    def _update(self, z, R, R_t, H):
        """Prior → posterior by z = H x + v (see `ToeOffParams.timing_in_update`): mean, reported
        covariance, update covariance."""
        pm, pc = np.array(self.prior.mean), self.prior.covariance
        if self.params.timing_in_update:
            mean, cov = kalman_update(pm, pc, z, R + R_t, H)
            return mean, cov, cov
        mean, cov_u, K = kalman_update(pm, pc, z, R, H, return_gain=True)
        cov = cov_u + K @ R_t @ K.T
        return mean, 0.5 * (cov + cov.T), 0.5 * (cov_u + cov_u.T)

    def estimate(self, toe_off_times, right: ShankKinematics | None = None, left: ShankKinematics | None = None,
                 right_thigh: ShankKinematics | None = None, left_thigh: ShankKinematics | None = None) -> "ToeOffEstimator":
        """`right`/`left`: shank kinematics; `right_thigh`/`left_thigh`: thigh kinematics (the same
        `ShankKalman` filter run on a thigh IMU: its angle is the thigh's inclination)."""
        kins = {k: v for k, v in (("right", right), ("left", left), ("right_thigh", right_thigh), ("left_thigh", left_thigh))
                if v is not None}
        if not kins:
            raise FusionError("initial conditions: no shank or thigh kinematics given (expected right=, left=, "
                              "right_thigh= and/or left_thigh=)")
        H, offset, extra, source = self._model(tuple(kins))
        pm, pc = np.array(self.prior.mean), self.prior.covariance
        self.per_stride_: list[ToeOffEstimate] = []
        zs, Rs = [], []
        for t0 in np.asarray(toe_off_times, dtype=float):
            if not all(k.time_s[0] <= t0 <= k.time_s[-1] for k in kins.values()):
                continue
            z, R, R_t = self.measure(float(t0), kins)
            zs.append(z)
            Rs.append((R, R_t))
            mean, cov, cov_u = self._update(z - offset, R + extra, R_t, H)
            self.per_stride_.append(ToeOffEstimate(mean, cov, source, t_s=float(t0), sensors=tuple(kins),
                                                   prior=self.prior, update_covariance=cov_u))
        self.measurements_ = np.array(zs)
        self.estimate_ = self._pooled(np.array(zs), Rs, H, offset, extra, source, tuple(kins))
        return self

    def _pooled(self, zs, Rs, H, offset, extra, source, sensors) -> ToeOffEstimate:
        """The recording's estimate: the prior updated with the robust (MAD-gated) mean of the
        per-toe-off measurements, its scatter and the mean per-toe-off covariance."""
        pm, pc = np.array(self.prior.mean), self.prior.covariance
        if len(zs) == 0:
            return ToeOffEstimate(pm.copy(), pc.copy(), ("prior",) * 6, n_strides=0, sensors=sensors, prior=self.prior)
        med = np.median(zs, axis=0)
        mad = 1.4826 * np.median(np.abs(zs - med), axis=0)
        # floor: a stride's own uncertainty (sensor + timing), so that a few very consistent strides
        # do not make every other one an outlier
        floor = np.sqrt(np.diag(np.mean([R + Rt for R, Rt in Rs], axis=0)))
        keep = np.all(np.abs(zs - med) <= self.params.outlier_mad * np.maximum(mad, floor), axis=1)
        z = zs[keep]
        n = len(z)
        zbar = z.mean(axis=0)
        scatter = np.cov(z.T, ddof=1).reshape(zbar.size, zbar.size) / n if n > 1 else np.diag(np.diag(Rs[int(np.flatnonzero(keep)[0])][0]))
        # systematic parts (calibration, timing bias) do not average out: keep the mean per-stride R
        Rbar = np.mean([R for (R, _), k in zip(Rs, keep) if k], axis=0)
        Rtbar = np.mean([Rt for (_, Rt), k in zip(Rs, keep) if k], axis=0)
        mean, cov, cov_u = self._update(zbar - offset, scatter + Rbar + extra, Rtbar, H)
        return ToeOffEstimate(mean, cov, source, t_s=None, n_strides=n, sensors=sensors, prior=self.prior,
                              update_covariance=cov_u)


def estimate_from_angles(t0: float, time_s: np.ndarray, angles: dict[str, np.ndarray], sds: dict[str, np.ndarray],
                         rates: dict[str, np.ndarray], rate_sds: dict[str, np.ndarray], toe_off_time_sd_ms: float = 20.0) -> ToeOffEstimate:
    """All six from joint angles (e.g. keypoints): `angles` keyed "left_hip", "right_hip",
    "right_knee" (deg) with their SDs, rates (deg/s) and rate SDs, sampled on `time_s`; no prior."""
    keys = ("left_hip", "right_hip", "right_knee")
    mean = np.array([np.interp(t0, time_s, angles[k]) for k in keys] + [np.interp(t0, time_s, rates[k]) for k in keys])
    var = np.array([np.interp(t0, time_s, sds[k]) ** 2 for k in keys] + [np.interp(t0, time_s, rate_sds[k]) ** 2 for k in keys])

    def f(t):
        return np.array([np.interp(t, time_s, angles[k]) for k in keys] + [np.interp(t, time_s, rates[k]) for k in keys])

    cov = np.diag(var) + timing_covariance(f, t0, toe_off_time_sd_ms / 1000.0)
    return ToeOffEstimate(mean, cov, ("measured",) * 6, t_s=float(t0), sensors=("keypoints",), uses_prior=False)
