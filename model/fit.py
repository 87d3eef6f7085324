"""Fit the model to a recording (§3.3's individualisation): the six initial conditions at right
toe-off and a few subject-specific lumped parameters that make the predicted cycle follow the
measured segment angular velocities, stride times and periodicity.

Inputs are arrays (`FitTarget`): the time-normalised mean and SD over the stride from right toe-off
of the sagittal angular velocity of each measured segment (both shanks: θ̇_i1 − θ̇_i2; thighs when
present: θ̇_i1; forward rotation positive), the stride, stance and swing times, and the fusion
prior N(μ, Σ) on the initial conditions (`fusion.initial_conditions`).

Variables: x = [θ11, θ21, θ22, θ̇11, θ̇21, θ̇22] (deg, deg/s; *not* boxed in by Table 1: the
bounds are `IC_BOUNDS`, physiological limits; with the yielding stance knee also the front knee's
θ12, θ̇12) and the lumped parameters `LUMPED` named in ``parameters`` (default `DEFAULT_PARAMETERS`:
swing hip stiffness and rest angle, push-off magnitude and its knee share, double-stance knee and
hip stiffness and rest angle, and the stance-knee spring and damper where the model has them; both sides alike),
each with bounds and a population prior centred on the walking default set `MuscleParams()`
(docs/equations.md §7), and (``fit_shift``) the toe-off
timing offset δ = ``toe_off_shift_s``: the measured stride's 0 % (the detected right toe-off) is
compared with the model at its time δ, i.e. the model's t0 lies −δ *after* the detected toe-off
(δ < 0: the model leaves the ground later than the detector said; prior N(0, 40 ms), settable in
`FitWeights.toe_off_shift_prior_s` / `_sd_s`; bounds
±150 ms; the shank-gyro toe-off detector runs 25–100 ms early against foot pressure,
docs/validation.md), the model's cycle wrapped round periodically for the comparison.

Objective: ½‖r‖² (scipy.optimize.least_squares, 'trf', bounds) of the residual blocks

* rates (one per signal): (ŵ(p_k) − w̄(p_k)) / max(SD_k, ``rate_sd_floor_deg_s``) / √n at the stride
  percentages p_k, the prediction time-normalised by its own cycle time t4 and averaged over each
  p_k's bin (½ grid step either side), computed as the segment *angle*'s change over the bin / its
  width: the model's rates jump at impacts (heel strike, knee lock), so a point value, or a rate
  integrated from 5 ms samples, jumps whenever an impact passes a sample instant, while the sampled
  angles, and so this bin mean, move continuously with the variables; a block's cost is ½·mean z²; times
  ``weights.rates`` (and ``weights.thigh`` for a thigh: the model's thigh is the hip angle on a
  pelvis that does not move, so it is trusted less than the shanks);
* times: (T̂ − T)/``time_sd_s`` for stride, stance (right) and swing (right), times ``weights.times``;
  the measured swing runs from the *detected* toe-off, which lies δ before the model's t0 would
  (``weights.times_at_shift``, default): the model's swing is compared with T_swing + δ and its stance
  with T_stance − δ (the heel strike is taken as detected). Without it the toe-off detector's bias
  (25–50 ms early, docs/validation.md) made the measured swing look 50–70 ms longer than the model's
  on Dorschky P01 and the times term pulled against the rates;
* periodic: the signed state residuals θ_s(t4) − θ_s(t0) / ``periodic_theta_sd_deg`` and
  θ̇_s(t4) − θ̇_s(t0) / ``periodic_dtheta_sd_deg_s`` (the components of E, Eq. 17; the SD ratio 10 is
  E's f = 0.1), times ``weights.periodic`` (2: 1° and 10 °/s per unit; the scan and the screened
  starts use ``weights.periodic_start`` = 1, a continuation: with the full weight from the start
  the fits end in more different local minima, on the Marpino walks up to 3× the best cost);
* ic_prior: L⁻¹(x̂ − μ) with Σ = LLᵀ (Mahalanobis), times ``weights.ic_prior``, where x̂ is the
  model's state [θ11, θ21, θ22, θ̇11, θ̇21, θ̇22] at the *detected* toe-off, its time δ (wrapped round
  the cycle: with δ < 0 late in its closing double stance; ``weights.ic_prior_at_shift``, default),
  since that is the instant fusion estimated (without it the prior held the fitted t0 state to an
  estimate made up to 100 ms earlier, and was the largest term on Dorschky P01); x itself for an
  invalid lane; the front knee's θ12, θ̇12 where fitted: their population prior (`KNEE_IC_PRIOR_SD`);
* param_prior: (p − p̄)/SD_p (and δ/40 ms), times ``weights.param_prior``;
* invalid: 0 for a valid gait; else a penalty above twice the start's cost that falls with the
  part of the stride simulated before the failure, so an invalid start is climbed out of and a
  valid start never steps into an invalid gait (least_squares only accepts steps that lower the
  cost). The rates of an invalid cycle use its simulated part (its angles held at the last sample
  after it: rate 0 there).

Jacobians by forward differences on the fast engine (`model.engine.simulate_lanes` with its sampled
trajectory): every step of one Jacobian in one batched call (each lane with its own parameter set);
a step that crosses into an invalid gait is taken backwards instead; δ's column is analytic (δ only
moves where the trajectory is read). Between two such Jacobians (``jacobian_refresh``, every fifth
by default) least_squares gets Broyden's rank-one update of the last one from the secants of the
points evaluated since (the accepted step and the rejected trials: no lane more); a fresh one is
taken where more than one trial was rejected since, where a point's verdict (walks or not) differs
from the last Jacobian's, and before a run may stop on a tolerance (a stop judged on a secant
Jacobian is checked on a fresh one); the uncertainty always uses forward differences. Each
Jacobian costs n − 1 lanes, a function evaluation one: a third of the lanes per iteration, so the
same lanes buy twice the iterations (docs/validation.md 'Fit to recordings'). least_squares runs with ``x_scale='jac'`` (the times and
periodicity directions are ~700× steeper than the rest; with unit scaling the trust region crept)
in coordinates centred on each run's start (its first trust radius 1). Starts: the best
valid lanes of a batched scan (the fusion mean, draws from the prior, blends toward the walking
default `WALKING_IC_DEG`, each with the default and a few prior-drawn parameter sets; each walking
lane costed at the toe-off offsets `SCAN_SHIFT_GRID_S` and started at its best), each screened
by a short local fit, the best two continued; then "hops" (the best point kicked and refitted: the
cost has kinks where the model's events change, at which a trust region stalls). The fitted cycle
is re-simulated on the readable path (`simulate_cycle`) and reported from there;
`FitResult.stage_seconds` says where the time went.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from ._jit import njit
from scipy.optimize import least_squares

from .anthropometry import Subject
from .cycle import GaitCycle, simulate_cycle
from .errors import ModelInputError
from . import params as _params_mod
from .params import WALKING_IC_DEG, MuscleParams
from .state import IC_NAMES, InitialConditions

SIGNALS = ("right_shank", "left_shank", "right_thigh", "left_thigh")
"""Measured signals the fit can use; model rate of each: shank θ̇_i1 − θ̇_i2, thigh θ̇_i1 (deg/s)."""
_SIGNAL_COLS = {"right_shank": (3, 4), "left_shank": (0, 1), "right_thigh": (3, None), "left_thigh": (0, None)}

# Physiological bounds on the initial conditions (deg, deg/s) — wider than Table 1's ranges, which
# real toe-off states leave (θ̇11 of −3 to −35 °/s, θ̇22 up to 311 °/s: issue 10).
IC_BOUNDS = (np.array([-10.0, -45.0, 0.0, -400.0, -200.0, -100.0]),
             np.array([45.0, 25.0, 80.0, 250.0, 500.0, 700.0]))
IC_SCALE = np.array([5.0, 5.0, 5.0, 50.0, 50.0, 50.0])  # Table 1's steps: the optimizer's unit per IC
# With the yielding stance knee (`MuscleParams.stance_knee_yield`, where the model has it) the front
# (left) knee's θ12, θ̇12 at right toe-off are fitted too: fusion gives no estimate of them, so their
# prior is a population one, N(`WALKING_KNEE_IC_DEG`, diag(KNEE_IC_PRIOR_SD²)).
KNEE_IC_NAMES = ("theta12", "dtheta12")
KNEE_IC_BOUNDS = (np.array([-5.0, -400.0]), np.array([45.0, 400.0]))
KNEE_IC_SCALE = np.array([5.0, 50.0])
KNEE_IC_PRIOR_SD = np.array([10.0, 100.0])
KNEE_IC_PRIOR_MEAN = np.array(getattr(_params_mod, "WALKING_KNEE_IC_DEG", (0.0, 0.0)), float)
_MODEL_HAS_KNEE_IC = "theta12" in getattr(InitialConditions, "__dataclass_fields__", {})


def fits_knee_ic(params: MuscleParams) -> bool:
    """Whether the fit has the front knee's θ12, θ̇12 among its variables (8 initial conditions)."""
    return _MODEL_HAS_KNEE_IC and bool(getattr(params, "stance_knee_yield", False))


@dataclass(frozen=True)
class LumpedParameter:
    """One fitted lumped parameter: its MuscleParams fields (both sides alike), bounds and prior SD
    (the prior mean is the base parameter set's value)."""

    name: str
    unit: str
    lo: float
    hi: float
    prior_sd: float
    doc: str

    def get(self, p: MuscleParams) -> float:
        kind, key = _FIELDS[self.name]
        if kind == "push":
            return float(p.push_off_nm_per_kg.get("2", 0.0))
        if kind == "frac":
            return float(p.push_off_knee_fraction)
        if kind == "field":
            v = getattr(p, key)
            if v is None:
                raise ModelInputError(f"parameters: {self.name} is off (None) in the base parameter set; fitting it needs "
                                      f"base_params with MuscleParams.{key} set")
            return float(v)
        d = p.stiffness_nm_per_deg if kind == "k" else p.rest_deg
        return float(d.get("2" + key, 0.0))

    def set(self, p: MuscleParams, value: float) -> MuscleParams:
        kind, key = _FIELDS[self.name]
        v = float(value)
        if kind == "push":
            return replace(p, push_off_nm_per_kg={"1": v, "2": v})
        if kind == "frac":
            return replace(p, push_off_knee_fraction=min(1.0, max(0.0, v)))
        if kind == "field":
            return replace(p, **{key: v})
        name = "stiffness_nm_per_deg" if kind == "k" else "rest_deg"
        d = dict(getattr(p, name))
        d["1" + key] = d["2" + key] = v
        return replace(p, **{name: d})


def _with_values(base: MuscleParams, lumped, values) -> MuscleParams:
    """``base`` with each of ``lumped`` (LumpedParameter) set to its value, in one `replace` (the
    same as chaining `LumpedParameter.set`, one validation instead of one per parameter)."""
    upd: dict = {}
    for lp, v in zip(lumped, values):
        kind, key = _FIELDS[lp.name]
        v = float(v)
        if kind == "push":
            upd["push_off_nm_per_kg"] = {"1": v, "2": v}
        elif kind == "frac":
            upd["push_off_knee_fraction"] = min(1.0, max(0.0, v))
        elif kind == "field":
            upd[key] = v
        else:
            name = "stiffness_nm_per_deg" if kind == "k" else "rest_deg"
            d = upd.setdefault(name, dict(getattr(base, name)))
            d["1" + key] = d["2" + key] = v
    return replace(base, **upd) if upd else base


_FIELDS = {"k_hip_swing_nm_per_deg": ("k", "13"), "rest_hip_swing_deg": ("rest", "13"),
           "k_knee_swing_nm_per_deg": ("k", "23"), "rest_knee_swing_deg": ("rest", "23"),
           "push_off_nm_per_kg": ("push", None), "push_off_knee_fraction": ("frac", None),
           "k_knee_ds_nm_per_deg": ("k", "22"), "rest_knee_ds_deg": ("rest", "22"),
           "k_hip_ds_nm_per_deg": ("k", "12"), "rest_hip_ds_deg": ("rest", "12"),
           "heel_rocker_ratio": ("field", "heel_rocker_ratio"),
           "swing_knee_brake_deg": ("field", "swing_knee_brake_deg"),
           "swing_knee_brake_nm_per_deg": ("field", "swing_knee_brake_nm_per_deg"),
           "swing_knee_brake_nms_per_deg": ("field", "swing_knee_brake_nms_per_deg"),
           "heel_off_ankle_deg": ("field", "heel_off_ankle_deg"), "heel_off_ratio": ("field", "heel_off_ratio"),
           "heel_off_ramp_deg": ("field", "heel_off_ramp_deg"),
           "landing_knee_impulse_nms": ("field", "landing_knee_impulse_nms")}

LUMPED = {p.name: p for p in (
    LumpedParameter("k_hip_swing_nm_per_deg", "Nm/deg", 0.2, 10.0, 1.0, "swing hip spring k_i13"),
    LumpedParameter("rest_hip_swing_deg", "deg", -20.0, 50.0, 8.0, "swing hip rest angle θ⁰_i13"),
    LumpedParameter("k_knee_swing_nm_per_deg", "Nm/deg", 0.0, 1.0, 0.05, "swing knee spring k_i23"),
    LumpedParameter("rest_knee_swing_deg", "deg", 0.0, 110.0, 15.0, "swing knee rest angle θ⁰_i23"),
    LumpedParameter("push_off_nm_per_kg", "Nm/kg", 0.0, 3.0, 0.4, "push-off r_i32 (Eq. 4)"),
    LumpedParameter("push_off_knee_fraction", "1", 0.0, 1.0, 0.3, "share of the push-off that flexes the trailing knee"),
    LumpedParameter("k_knee_ds_nm_per_deg", "Nm/deg", 0.0, 5.0, 0.3, "trailing-knee spring in double stance k_i22"),
    LumpedParameter("rest_knee_ds_deg", "deg", 0.0, 90.0, 15.0, "its rest angle θ⁰_i22"),
    LumpedParameter("k_hip_ds_nm_per_deg", "Nm/deg", 0.0, 5.0, 0.6, "hip spring in double stance k_i12"),
    LumpedParameter("rest_hip_ds_deg", "deg", -20.0, 40.0, 8.0, "its rest angle θ⁰_i12"),
    LumpedParameter("heel_rocker_ratio", "1", 0.0, 20.0, 2.0, "heel rocker κ: the foot's pitch per leg angle while it rolls onto the heel"),
    LumpedParameter("swing_knee_brake_deg", "deg", 0.0, 60.0, 20.0, "terminal-swing knee brake: the flexion below which it acts θ_b"),
    LumpedParameter("swing_knee_brake_nm_per_deg", "Nm/deg", 0.0, 3.0, 0.5, "its stiffness k_b"),
    LumpedParameter("swing_knee_brake_nms_per_deg", "Nm·s/deg", 0.0, 0.2, 0.05, "its damping d_b"),
    # heel-off (the forefoot rocker) and the landing knee's impulse: only where the base set has them on
    # (their None, "off", has no value for a prior to centre on)
    LumpedParameter("heel_off_ankle_deg", "deg", -20.0, 40.0, 5.0, "heel-off: the shank inclination at which the heel rises θ_ho"),
    LumpedParameter("heel_off_ratio", "1", 0.0, 10.0, 0.5, "its forefoot-rocker ratio κ_f"),
    LumpedParameter("heel_off_ramp_deg", "deg", 0.1, 45.0, 3.0, "its ramp width w"),
    LumpedParameter("landing_knee_impulse_nms", "N·m·s", 0.0, 100.0, 4.0, "the landing knee's impulse limit J"),
)}
# The yielding stance knee's spring (`MuscleParams.stance_knee_*`, where the model has it): the
# loading response's knee flexion (issue 10 names the stance-knee spring among the lumped parameters).
if "stance_knee_stiffness_nm_per_deg" in getattr(MuscleParams, "__dataclass_fields__", {}):
    _FIELDS["k_knee_stance_nm_per_deg"] = ("field", "stance_knee_stiffness_nm_per_deg")
    _FIELDS["rest_knee_stance_deg"] = ("field", "stance_knee_rest_deg")
    LUMPED["k_knee_stance_nm_per_deg"] = LumpedParameter(
        "k_knee_stance_nm_per_deg", "Nm/deg", 0.5, 30.0, 3.0, "stance-knee spring (the yielding stance knee)")
    LUMPED["rest_knee_stance_deg"] = LumpedParameter(
        "rest_knee_stance_deg", "deg", -10.0, 40.0, 5.0, "its rest angle")
    _FIELDS["d_knee_stance_nms_per_deg"] = ("field", "stance_knee_damping_nms_per_deg")
    LUMPED["d_knee_stance_nms_per_deg"] = LumpedParameter(
        "d_knee_stance_nms_per_deg", "Nm·s/deg", 0.0, 0.3, 0.05, "its damper")
    _STANCE_KNEE = ("k_knee_stance_nm_per_deg", "rest_knee_stance_deg", "d_knee_stance_nms_per_deg")
else:
    _STANCE_KNEE = ()
DEFAULT_PARAMETERS = ("k_hip_swing_nm_per_deg", "rest_hip_swing_deg", "push_off_nm_per_kg", "push_off_knee_fraction",
                      "k_knee_ds_nm_per_deg", "rest_knee_ds_deg", "k_hip_ds_nm_per_deg", "rest_hip_ds_deg") + _STANCE_KNEE
"""What `fit_to_measurement` fits by default (docs/validation.md 'Fit to recordings' compares the sets
tried): the swing hip spring, the push-off and its knee share, and the double-stance knee and hip
springs (which shape pre-swing, where the fixed set's trailing shank turned 60-80 °/s too fast). The
swing knee spring is not among them: its default is k = 0 at its bound and the fits left it there.
The stance knee's damper is (s6): with the spring alone the knee rang after foot-flat; fitting the
damper too took Dorschky P01's right shank from 10.1 to 8.8 % of range (r 0.945 → 0.959) and four of
the five Marpino walks' right shank down 0.7–2.4 points, for one more Jacobian lane (docs/validation.md)."""


SHIFT_SD_S, SHIFT_BOUND_S = 0.04, 0.15  # default prior SD and bound of the toe-off timing offset (s)


@dataclass(frozen=True)
class FitWeights:
    """Weights of the residual blocks and the scales that make them dimensionless (module docstring)."""

    rates: float = 1.0
    thigh: float = 0.5
    times: float = 1.0
    times_at_shift: bool = True  # swing / stance compared from the model's toe-off (δ), module docstring
    ic_prior_at_shift: bool = True  # fusion's IC estimate compared with the model's state at the detected toe-off
    periodic: float = 2.0
    periodic_start: float | None = 1.0
    ic_prior: float = 0.5
    param_prior: float = 0.5
    toe_off_shift_prior_s: float = 0.0  # the toe-off offset δ's prior mean and SD (s), in the param_prior block
    toe_off_shift_prior_sd_s: float = SHIFT_SD_S
    rate_sd_floor_deg_s: float = 15.0
    time_sd_s: float = 0.02
    periodic_theta_sd_deg: float = 2.0
    periodic_dtheta_sd_deg_s: float = 20.0


@dataclass
class FitTarget:
    """What the fit matches (arrays; deg/s, s). rates: {signal: (mean (n,), SD (n,))} on ``pct``
    (0…100 % of the stride from right toe-off), signals of `SIGNALS`; times NaN where unknown."""

    pct: np.ndarray
    rates: dict
    stride_s: float
    stance_s: float
    swing_s: float
    ic_mean: np.ndarray
    ic_cov: np.ndarray
    n_strides: int = 1

    def check(self) -> None:
        self.pct = np.asarray(self.pct, float)
        if self.pct.ndim != 1 or len(self.pct) < 5 or self.pct[0] < 0 or self.pct[-1] > 100 or np.any(np.diff(self.pct) <= 0):
            raise ModelInputError("target.pct: expected increasing stride percentages within 0..100 (at least 5)")
        if not self.rates or not set(self.rates) <= set(SIGNALS):
            raise ModelInputError(f"target.rates: expected a dict with keys among {SIGNALS}")
        for k, (m, s) in list(self.rates.items()):
            m, s = np.asarray(m, float), np.asarray(s, float)
            if m.shape != self.pct.shape or s.shape != self.pct.shape or not (np.all(np.isfinite(m)) and np.all(s >= 0)):
                raise ModelInputError(f"target.rates[{k!r}]: expected finite mean and SD ≥ 0 on target.pct")
            self.rates[k] = (m, s)
        if not (self.stride_s > 0):
            raise ModelInputError(f"target.stride_s={self.stride_s!r}: expected a positive stride time (s)")
        self.ic_mean = np.asarray(self.ic_mean, float)
        self.ic_cov = np.asarray(self.ic_cov, float)
        if self.ic_mean.shape != (6,) or self.ic_cov.shape != (6, 6) or not np.all(np.isfinite(self.ic_cov)):
            raise ModelInputError("target.ic_mean / ic_cov: expected (6,) and (6, 6) finite (deg, deg/s)")


@dataclass
class FitResult:
    """The fit (`fit_to_measurement`); angles deg, rates deg/s. ``cycle`` is the readable path's
    (`simulate_cycle`) cycle at the fitted point; the metrics below are computed from it."""

    converged: bool
    reason: str
    cost: float
    cost_terms: dict
    rms_deg_s: dict
    correlation: dict
    range_deg_s: dict
    evaluations: int
    seconds: float
    ic: InitialConditions
    ic_sd: np.ndarray
    params: dict
    params_sd: dict
    muscle_params: MuscleParams
    cycle: GaitCycle
    pct: np.ndarray
    predicted: dict
    measured: dict
    E: float
    n_starts: int
    starts: list = field(default_factory=list)
    optimizer_status: int = 0
    engine_valid: bool = False
    toe_off_shift_s: float = 0.0
    toe_off_shift_sd_s: float = 0.0
    stage_seconds: dict = field(default_factory=dict)
    stage_evaluations: dict = field(default_factory=dict)
    jacobians: dict = field(default_factory=dict)  # {'forward_difference': n, 'broyden': n}

    @property
    def ic_values(self) -> np.ndarray:
        """The fitted initial conditions (deg, deg/s): `IC_NAMES`, then θ12, θ̇12 where fitted (len(ic_sd))."""
        v = self.ic.as_array8() if len(self.ic_sd) == 8 else self.ic.as_array()
        return np.asarray(v, float)

    @property
    def rms_shank_deg_s(self) -> dict:
        return {s: self.rms_deg_s.get(f"{s}_shank") for s in ("right", "left") if f"{s}_shank" in self.rms_deg_s}

    @property
    def correlation_shank(self) -> dict:
        return {s: self.correlation.get(f"{s}_shank") for s in ("right", "left") if f"{s}_shank" in self.correlation}

    def summary(self, f: float = 0.1) -> dict:
        def num(x, nd=4):
            return None if x is None or not np.isfinite(x) else round(float(x), nd)
        return {"converged": self.converged, "reason": self.reason, "cost": num(self.cost),
                "cost_terms": {k: num(v) for k, v in self.cost_terms.items()},
                "rms_shank_deg_s": {k: num(v, 2) for k, v in self.rms_shank_deg_s.items()},
                "correlation_shank": {k: num(v) for k, v in self.correlation_shank.items()},
                "rms_deg_s": {k: num(v, 2) for k, v in self.rms_deg_s.items()},
                "rms_pct_of_range": {k: num(100 * v / self.range_deg_s[k], 2) for k, v in self.rms_deg_s.items()},
                "correlation": {k: num(v) for k, v in self.correlation.items()},
                "evaluations": self.evaluations, "seconds": num(self.seconds, 3), "n_starts": self.n_starts,
                "stage_seconds": dict(self.stage_seconds), "stage_evaluations": dict(self.stage_evaluations),
                "jacobians": dict(self.jacobians),
                "ic": {n: num(v) for n, v in zip(IC_NAMES + KNEE_IC_NAMES, self.ic_values)},
                "ic_sd": {n: num(v) for n, v in zip(IC_NAMES + KNEE_IC_NAMES, self.ic_sd)},
                "params": {k: num(v, 6) for k, v in self.params.items()},
                "params_sd": {k: num(v, 6) for k, v in self.params_sd.items()},
                "toe_off_shift_s": num(self.toe_off_shift_s), "toe_off_shift_sd_s": num(self.toe_off_shift_sd_s),
                "E": num(self.E), "cycle": self.cycle.summary(f=f)}


# ==============================================================================================
# Predicted rates and residuals, vectorised over lanes
# ==============================================================================================

SAMPLE_DT_S = 0.005
STALL_GAIN = 5e-3  # a fit whose cost falls by less than this share over a whole (polish) budget has converged
X_SCALE = "jac"  # least_squares x_scale
FD_STEP = 0.02  # forward-difference step of the Jacobian, in the scaled variables (0.1°, 1 °/s, ...)
POLISH_ROUNDS = 6  # polishes of the best fit at most (each a third of the budget), until its cost stops falling
SCAN_SHIFT_GRID_S = tuple(round(-0.14 + 0.02 * k, 2) for k in range(11))
"""The toe-off offsets δ (s, −140…+60 ms) each walking scan lane is costed at, its start taking the best
(s8): started at δ = 0 the local fits could not cross the cost's ridges in δ (where an event passes a
bin) and ended in a δ ≈ 0 basin at 1.5–7× the cost on two Marpino walks (docs/validation.md)."""
HOP_SHIFT_GRID_S = (-0.06, -0.04, -0.02, 0.0, 0.02, 0.04, 0.06)
"""A hop's kicked point is costed at its δ plus these (s), and refitted from the best (one lane; s8)."""
JACOBIAN_REFRESH = 5  # a forward-difference Jacobian at least every this many; Broyden updates between (1: always)


def _signal(dtheta: np.ndarray, name: str) -> np.ndarray:
    a, b = _SIGNAL_COLS[name]
    return dtheta[..., a] if b is None else dtheta[..., a] - dtheta[..., b]


def cycle_rates(cycle: GaitCycle, pct: np.ndarray, names=SIGNALS, bin_mean: bool = False, shift_s: float = 0.0) -> dict:
    """The readable cycle's segment rates (deg/s) at ``pct`` % of its cycle time (of the simulated
    part's end for an invalid cycle) plus ``shift_s`` (the model at time p·t4 + shift_s, wrapped round
    the cycle: the model's t0 lies −shift_s after the measured stride's 0 %); ``bin_mean``: the mean over each point's bin
    instead (what the fit compares, see the module docstring)."""
    if not len(cycle.t):
        return {}
    keep = np.r_[True, np.diff(cycle.t) > 0]
    t = cycle.t[keep]
    T = cycle.cycle_time_s if cycle.valid else t[-1]
    pct = np.asarray(pct, float)
    out = {}
    for n in names:
        if not bin_mean:
            y = _signal(cycle.dtheta[keep], n)
            out[n] = np.interp((pct / 100.0 * T + shift_s) % T if cycle.valid else pct / 100.0 * T, t, y)
            continue
        half = 0.5 * np.gradient(pct) / 100.0
        d = shift_s if cycle.valid else 0.0
        lo, hi = np.clip(pct / 100.0 - half, 0, 1) * T + d, np.clip(pct / 100.0 + half, 0, 1) * T + d
        F = _signal(cycle.theta[keep], n)  # the segment angle: its difference over a bin is the rate's integral
        F = F - F[0]

        def G(x):  # the integral of the periodic extension
            k = np.floor(x / T) if cycle.valid else 0.0
            return np.interp(x - k * T, t, F) + k * F[-1]
        out[n] = (G(hi) - G(lo)) / np.maximum(hi - lo, 1e-9)
    return out


@njit(cache=True, inline="always")
def _finite(v):  # pragma: no cover (compiled)
    if math.isnan(v):
        return 0.0
    if math.isinf(v):
        return 1.7976931348623157e308 if v > 0 else -1.7976931348623157e308
    return v


@njit(cache=True, inline="always")
def _edge_angle(theta, i, a_, b_, e, Ti, vi, nsi, m, last, end_row, a_end, per, dt):  # pragma: no cover (compiled)
    """Lane i's signal angle at time e (periodic extension for a valid lane), the interpolant's
    slope there (0 where clamped) and e itself."""
    wrap = math.floor(e / Ti) if vi else 0.0
    e_in = e - wrap * Ti
    j = int(math.floor(e_in / dt))
    jmax = max(last - 1, 0)
    j = 0 if j < 0 else (jmax if j > jmax else j)
    t_j = j * dt
    t_j1 = (j + 1) * dt if j + 1 <= nsi - 1 else Ti
    span = max(t_j1 - t_j, 1e-12)
    a_raw = (e_in - t_j) / span
    a = 0.0 if a_raw < 0.0 else (1.0 if a_raw > 1.0 else a_raw)
    j1 = min(j + 1, m)
    A0 = theta[i, j, a_] - (theta[i, j, b_] if b_ >= 0 else 0.0)
    if j1 == m or (end_row and j1 == nsi):
        A1 = a_end if end_row else 0.0
    else:
        A1 = theta[i, j1, a_] - (theta[i, j1, b_] if b_ >= 0 else 0.0)
    slope = (A1 - A0) / span if (a_raw >= 0.0 and a_raw < 1.0) else 0.0
    return A0 * (1.0 - a) + A1 * a + wrap * per, slope, e


_IC_COLS = np.array([0, 3, 4, 6, 9, 10])  # θ11, θ21, θ22, θ̇11, θ̇21, θ̇22 in [θ_s, θ̇_s] (Eq. 7-8 order)


@njit(cache=True)
def _state_at_kernel(theta, dtheta, theta_end, dtheta_end, ns, valid, T, e, dt):  # pragma: no cover (compiled)
    """Each lane's state [θ_s, θ̇_s] (12) at its time e (wrapped into [0, T) for a valid lane, the
    cycle's end state appended after its last sample), interpolated linearly between the samples,
    and its slope by e (0 where clamped); NaN where the lane has fewer than two points."""
    n, m = theta.shape[0], theta.shape[1]
    out = np.full((n, 12), np.nan)
    slope = np.zeros((n, 12))
    for i in range(n):
        nsi = ns[i]
        end_row = valid[i] and nsi <= m
        last = nsi - 1 + (1 if end_row else 0)
        if last < 1:
            continue
        ei = e[i] - math.floor(e[i] / T[i]) * T[i] if valid[i] else e[i]
        j = int(math.floor(ei / dt))
        j = 0 if j < 0 else (last - 1 if j > last - 1 else j)
        t_j1 = (j + 1) * dt if j + 1 <= nsi - 1 else T[i]
        span = max(t_j1 - j * dt, 1e-12)
        a_raw = (ei - j * dt) / span
        a = 0.0 if a_raw < 0.0 else (1.0 if a_raw > 1.0 else a_raw)
        inside = a_raw >= 0.0 and a_raw < 1.0
        for c in range(12):
            v0 = theta[i, j, c] if c < 6 else dtheta[i, j, c - 6]
            if j + 1 <= nsi - 1:
                v1 = theta[i, j + 1, c] if c < 6 else dtheta[i, j + 1, c - 6]
            else:
                v1 = theta_end[i, c] if c < 6 else dtheta_end[i, c - 6]
            out[i, c] = v0 * (1.0 - a) + v1 * a
            slope[i, c] = (v1 - v0) / span if inside else 0.0
    return out, slope


@njit(cache=True)
def _bin_means_kernel(theta, theta_end, ns, valid, T, shift, u_lo, u_hi, dt, ia, ib, with_slope):  # pragma: no cover (compiled)
    """The bin means of `_Problem._bin_means` (n lanes, nsig signals, k bins): signal q's angle is
    θ[ia[q]] − θ[ib[q]] (θ[ia[q]] when ib[q] < 0), sampled every dt from t0 (``theta`` (n, m, 6), NaN
    after the ns filled rows); it is interpolated linearly between the samples, the cycle's end state
    at t4 appended for a valid lane (``theta_end``) and extended periodically past it, θ(t + t4) =
    θ(t) + θ(t4) − θ(0); an invalid lane holds its last sample. The bin of point p runs from
    u_lo·T + δ to u_hi·T + δ (T the lane's cycle time, δ = ``shift``). The rates jump at impacts
    (heel strike, knee lock) and a sampled rate changes discontinuously when a jump passes a sample
    instant (which made the residuals and the Jacobian's forward differences jump); the sampled
    angles are continuous in the variables, so these bin means are too. ``with_slope``: also d/dδ
    (the interpolant's slope at each edge, 0 where the edge is clamped). NaN and inf are mapped to
    0 and ±1.8e308 (as numpy.nan_to_num)."""
    n, m = theta.shape[0], theta.shape[1]
    nsig, k = ia.shape[0], u_lo.shape[0]
    pred = np.zeros((n, nsig, k))
    dpred = np.zeros((n, nsig, k))
    for i in range(n):
        nsi = ns[i]
        vi = valid[i]
        end_row = vi and nsi <= m  # the end state appended as row ns
        last = nsi - 1 + (1 if end_row else 0)
        if last < 1:
            continue
        Ti = T[i]
        for q in range(nsig):
            a_, b_ = ia[q], ib[q]
            a0 = theta[i, 0, a_] - (theta[i, 0, b_] if b_ >= 0 else 0.0)
            a_end = theta_end[i, a_] - (theta_end[i, b_] if b_ >= 0 else 0.0)
            per = (a_end - (0.0 if math.isnan(a0) else a0)) if vi else 0.0
            for p in range(k):
                v0, s0, e0 = _edge_angle(theta, i, a_, b_, u_lo[p] * Ti + shift[i], Ti, vi, nsi, m, last, end_row, a_end, per, dt)
                v1, s1, e1 = _edge_angle(theta, i, a_, b_, u_hi[p] * Ti + shift[i], Ti, vi, nsi, m, last, end_row, a_end, per, dt)
                width = max(e1 - e0, 1e-9)
                pred[i, q, p] = _finite((v1 - v0) / width)
                if with_slope:
                    dpred[i, q, p] = _finite((s1 - s0) / width)
    return pred, dpred


def _c(a: np.ndarray) -> np.ndarray:
    """`a` C-contiguous (a copy only where it is not): the engine's sampled trajectories are strided
    views, `_take_lanes`'s are contiguous, and numba compiles its kernels once per array layout, so
    both reach `_bin_means_kernel`/`_state_at_kernel` in the one layout `ppclmp warmup` compiles."""
    return np.ascontiguousarray(a)


def _take_lanes(res, idx):
    """The lanes ``idx`` of a `model.batch.BatchResult` (its per-lane arrays indexed, the rest as is)."""
    import dataclasses
    n = len(res.valid)
    upd = {f.name: getattr(res, f.name)[idx] for f in dataclasses.fields(res)
           if isinstance(getattr(res, f.name), np.ndarray) and getattr(res, f.name).ndim >= 1
           and getattr(res, f.name).shape[0] == n and f.name != "sample_t_s"}
    return dataclasses.replace(res, **upd)


class _Problem:
    def __init__(self, subject, target, weights, names, base, rtol, threads, fit_shift=True):
        self.subject, self.target, self.w = subject, target, weights
        self.names = tuple(names)
        self.lumped = [LUMPED[n] for n in self.names]
        self.base = base
        self.rtol = rtol
        self.threads = threads
        self.signals = [s for s in SIGNALS if s in target.rates]
        self.p0 = np.array([p.get(base) for p in self.lumped])
        self.p_sd = np.array([p.prior_sd for p in self.lumped])
        self.np_ = len(self.lumped)
        self.shift = bool(fit_shift)
        sh = [SHIFT_BOUND_S] if self.shift else []
        self.nic = 8 if fits_knee_ic(base) else 6  # the initial conditions: six, or eight with θ12, θ̇12
        kn = self.nic - 6
        self.lo = np.r_[IC_BOUNDS[0], KNEE_IC_BOUNDS[0][:kn], [p.lo for p in self.lumped], [-b for b in sh]]
        self.hi = np.r_[IC_BOUNDS[1], KNEE_IC_BOUNDS[1][:kn], [p.hi for p in self.lumped], sh]
        self.scale = np.r_[IC_SCALE, KNEE_IC_SCALE[:kn], self.p_sd, [SHIFT_SD_S] * len(sh)]
        cov = target.ic_cov + 1e-6 * np.eye(6)
        self.L = np.linalg.cholesky(cov)
        self.n = self.nic + self.np_ + (1 if self.shift else 0)
        n_pct = len(target.pct)
        self.blocks = [(s, n_pct) for s in self.signals] + [("times", 3), ("periodic", 12), ("ic_prior", self.nic),
                                                            ("param_prior", self.n - self.nic), ("invalid", 1)]
        self.m = sum(k for _, k in self.blocks)
        self.evaluations = 0
        self.penalty = 1e4
        sd_floor = weights.rate_sd_floor_deg_s
        self.inv_sd = {s: weights.rates * (weights.thigh if s.endswith("thigh") else 1.0) / np.maximum(target.rates[s][1], sd_floor) / math.sqrt(n_pct) for s in self.signals}
        self.times = np.array([target.stride_s, target.stance_s, target.swing_s], float)
        half = 0.5 * np.gradient(target.pct) / 100.0
        self.bins = (np.clip(target.pct / 100.0 - half, 0.0, 1.0), np.clip(target.pct / 100.0 + half, 0.0, 1.0))
        self._params: dict = {}
        self._pv = None  # (v0, J) of `_param_vectors`, False where not used

    def point(self, ic, values, shift_s: float = 0.0) -> np.ndarray:
        """The variable vector x of initial conditions ``ic`` (6, or 8 with θ12, θ̇12; six mean the
        front knee straight, Eq. 12, where the fit has eight), lumped values and δ."""
        ic = np.asarray(ic, float).ravel()
        if self.nic == 8 and len(ic) == 6:
            ic = np.r_[ic, 0.0, 0.0]
        return np.r_[ic[:self.nic], np.asarray(values, float), [shift_s] if self.shift else []]

    def _param_vectors(self, values: np.ndarray):
        """The engine's parameter rows (`kernels.param_vector`) of the lumped ``values`` (k, n_params),
        as v0 + (p − p0)·J with J probed once from `MuscleParams` (every lumped parameter enters the
        kernels' vector affinely: stiffness ×180/π, angles in radians, the push-off per kg); None
        where the engine takes no ``param_vectors`` or a probe is not affine (then `params_of`)."""
        if self._pv is None:
            self._pv = self._probe_param_vectors()
        if self._pv is False:
            return None
        v0, J = self._pv
        return v0[None, :] + (values - self.p0[None, :]) @ J.T

    def _probe_param_vectors(self):
        import inspect

        from . import kernels as K
        from .engine import simulate_lanes
        if "param_vectors" not in inspect.signature(simulate_lanes).parameters or not self.np_:
            return False
        v0 = K.param_vector(self.base)
        nan0 = np.isnan(v0)
        J = np.zeros((len(v0), self.np_))
        for i, lp in enumerate(self.lumped):
            h = 0.5 * lp.prior_sd if self.p0[i] + lp.prior_sd <= lp.hi else -0.5 * lp.prior_sd
            v1 = K.param_vector(_with_values(self.base, [lp], [self.p0[i] + h]))
            v2 = K.param_vector(_with_values(self.base, [lp], [self.p0[i] + 2 * h]))
            if not (np.array_equal(np.isnan(v1), nan0) and np.array_equal(np.isnan(v2), nan0)):
                return False
            d1 = np.where(nan0, 0.0, v1 - v0) / h
            d2 = np.where(nan0, 0.0, v2 - v0) / (2 * h)
            if not np.allclose(d1, d2, rtol=1e-9, atol=1e-9):
                return False
            J[:, i] = d1
        # all at once (no cross terms)
        q = self.p0 + 0.3 * self.p_sd * np.where(self.p0 + self.p_sd <= self.hi[self.nic:self.nic + self.np_], 1.0, -1.0)
        vq = K.param_vector(_with_values(self.base, self.lumped, q))
        if not np.allclose(np.where(nan0, 0.0, vq - v0), J @ (q - self.p0), rtol=1e-9, atol=1e-9):
            return False
        return v0, J

    def params_of(self, pvec) -> MuscleParams:
        key = tuple(np.round(np.asarray(pvec, float), 12))
        if key not in self._params:
            p = _with_values(self.base, self.lumped, key)
            if len(self._params) > 4096:
                self._params.clear()
            self._params[key] = p
        return self._params[key]

    def simulate(self, X: np.ndarray, threads="fit", with_dshift: bool = False, shift_grid=None):
        """Residuals (n, m) of the rows of X (n, nic + n_params [+ δ]) and whether each walks; with
        ``with_dshift`` (and δ fitted) also dR/dδ (n, m). ``shift_grid`` (s; δ fitted): each row's δ
        replaced by the grid value of least cost (no lane more: δ only moves where the trajectory is
        read); then (R, valid, X with those δ)."""
        from .engine import simulate_lanes
        X = np.atleast_2d(X)
        keys = [tuple(np.round(x[self.nic:self.nic + self.np_], 12)) for x in X]
        uniq = list(dict.fromkeys(keys))
        where = {k: q for q, k in enumerate(uniq)}
        sets = self._param_vectors(np.array(uniq, float).reshape(len(uniq), self.np_))
        kw = {"param_vectors": sets} if sets is not None else {"params": [self.params_of(np.array(k)) for k in uniq]}
        res = simulate_lanes(self.subject.sex == "male", self.subject.stature_m, self.subject.mass_kg, X[:, :self.nic],
                             params_index=[where[k] for k in keys], sample_dt_s=SAMPLE_DT_S,
                             t_max_s=1.6 * self.target.stride_s, rtol=self.rtol,
                             threads=self.threads if threads == "fit" else threads, **kw)
        self.evaluations += len(X)
        if shift_grid is not None and self.shift:
            X = X.copy()
            R = self._residuals(res, X)
            ok = np.flatnonzero(res.valid)  # an invalid lane's cost is its penalty's: δ at its start value
            if len(ok):
                sub = _take_lanes(res, ok)
                Xv = X[ok].copy()
                best_c = np.sum(R[ok] ** 2, axis=1)
                for d in shift_grid:
                    Xv[:, -1] = d
                    Rv = self._residuals(sub, Xv)
                    c = np.sum(Rv * Rv, axis=1)
                    better = c < best_c
                    R[ok[better]], best_c[better], X[ok[better], -1] = Rv[better], c[better], d
            return R, res.valid, X
        if with_dshift and self.shift:
            R, D = self._residuals(res, X, with_dshift=True)
            return R, res.valid, D
        return self._residuals(res, X), res.valid

    def _bin_means(self, res, X, sigs, with_slope: bool = False):
        """(n, signals, k) the predicted rate averaged over each grid point's bin, as the difference
        of the segment *angle* at the bin's ends over its width (`_bin_means_kernel`); with
        ``with_slope`` also its derivative by δ."""
        ia = np.array([_SIGNAL_COLS[s][0] for s in sigs], np.int64)
        ib = np.array([-1 if _SIGNAL_COLS[s][1] is None else _SIGNAL_COLS[s][1] for s in sigs], np.int64)
        T = np.where(res.valid, res.cycle_time_s, self.target.stride_s)
        T = np.where(np.isfinite(T) & (T > 0), T, self.target.stride_s)
        shift = X[:, -1].astype(float) if self.shift else np.zeros(len(X))
        pred, dpred = _bin_means_kernel(_c(res.sample_theta_deg), res.theta_end_deg,
                                        res.n_samples.astype(np.int64), res.valid, T, shift, self.bins[0], self.bins[1],
                                        float(res.sample_dt_s), ia, ib, bool(with_slope))
        return (pred, dpred) if with_slope else pred

    def _residuals(self, res, X, with_dshift: bool = False):
        """The residuals (n, m); with ``with_dshift`` also their derivative by δ (n, m), analytic
        (δ only moves where the model's trajectory is read: no lane to simulate for it)."""
        tg, w = self.target, self.w
        n = len(X)
        out = np.zeros((n, self.m))
        dt = res.sample_dt_s
        T_meas = tg.stride_s
        o = 0
        ns = res.n_samples.astype(np.int64)
        t_fail = np.maximum(0.0, (ns - 1) * dt)
        k = len(tg.pct)
        sigs = self.signals
        want = with_dshift and self.shift
        pred = self._bin_means(res, X, sigs, with_slope=want)
        if want:
            pred, dpred = pred
            D = np.zeros((n, self.m))
        for q, s in enumerate(sigs):
            out[:, o:o + k] = (pred[:, q] - tg.rates[s][0]) * self.inv_sd[s]
            if want:
                D[:, o:o + k] = dpred[:, q] * self.inv_sd[s]
            o += k
        pt = np.stack([res.cycle_time_s, res.stance_time_s, res.swing_time_s], axis=1)
        for j in range(3):  # an event not reached: its time as if it came at the failure
            pt[:, j] = np.where(np.isfinite(pt[:, j]), pt[:, j], t_fail)
        meas = np.broadcast_to(self.times, pt.shape).copy()
        if self.shift and w.times_at_shift:  # measured from the detected toe-off, i.e. δ after the model's t0 (module docstring)
            d = X[:, -1]
            meas[:, 1] = self.times[1] - d  # stance: detected heel strike → the model's next toe-off
            meas[:, 2] = self.times[2] + d  # swing: the model's toe-off → the detected heel strike
        dtime = (pt - meas) / w.time_sd_s * w.times
        out[:, o:o + 3] = np.where(np.isfinite(self.times), dtime, 0.0)
        if want and w.times_at_shift:
            D[:, o + 1:o + 3] = np.where(np.isfinite(self.times[1:]), np.array([1.0, -1.0]) / w.time_sd_s * w.times, 0.0)
        o += 3
        dth = (res.theta_end_deg - res.theta0_deg) / w.periodic_theta_sd_deg
        ddth = (res.dtheta_end_deg_s - res.dtheta0_deg_s) / w.periodic_dtheta_sd_deg_s
        per = np.concatenate([dth, ddth], axis=1) * w.periodic
        out[:, o:o + 12] = np.where(res.valid[:, None] & np.isfinite(per), per, 0.0)
        o += 12
        if self.shift and w.ic_prior_at_shift:
            # fusion estimated the state at the *detected* toe-off, the model's time δ (wrapped round)
            S, dS = _state_at_kernel(_c(res.sample_theta_deg), _c(res.sample_dtheta_deg_s), res.theta_end_deg, res.dtheta_end_deg_s,
                                     res.n_samples.astype(np.int64), res.valid, np.where(res.valid, res.cycle_time_s, 1.0),
                                     X[:, -1].astype(float), float(dt))
            ok = res.valid & np.all(np.isfinite(S[:, _IC_COLS]), axis=1)
            ic_now = np.where(ok[:, None], S[:, _IC_COLS], X[:, :6])
            Li = np.linalg.inv(self.L)
            out[:, o:o + 6] = (ic_now - tg.ic_mean) @ Li.T * w.ic_prior
            if want:
                D[:, o:o + 6] = np.where(ok[:, None], dS[:, _IC_COLS], 0.0) @ Li.T * w.ic_prior
        else:
            out[:, o:o + 6] = np.linalg.solve(self.L, (X[:, :6] - tg.ic_mean).T).T * w.ic_prior
        if self.nic == 8:  # the front knee's population prior
            out[:, o + 6:o + 8] = (X[:, 6:8] - KNEE_IC_PRIOR_MEAN) / KNEE_IC_PRIOR_SD * w.ic_prior
        o += self.nic
        k = self.n - self.nic
        mean = np.r_[self.p0, [w.toe_off_shift_prior_s] * (k - self.np_)]
        sd = np.r_[self.p_sd, [w.toe_off_shift_prior_sd_s] * (k - self.np_)]
        out[:, o:o + k] = (X[:, self.nic:] - mean) / sd * w.param_prior
        o += k
        if want:
            D[:, o - 1] = w.param_prior / w.toe_off_shift_prior_sd_s
        frac = np.clip(t_fail / T_meas, 0.0, 1.0)
        out[:, o] = np.where(res.valid, 0.0, np.sqrt(2.0 * self.penalty * (2.0 - frac)))
        return (out, D) if want else out

    def cost_terms(self, r: np.ndarray) -> dict:
        out, o = {}, 0
        for name, k in self.blocks:
            out[name] = 0.5 * float(np.sum(r[o:o + k] ** 2))
            o += k
        return out


# ==============================================================================================
# The fit
# ==============================================================================================

def _scan_candidates(prob: _Problem, rng, n_ic: int, n_param_sets: int) -> np.ndarray:
    """Initial conditions × parameter sets for the start scan (rows of x)."""
    tg = prob.target
    mu = np.clip(tg.ic_mean, IC_BOUNDS[0], IC_BOUNDS[1])
    walk = np.array(WALKING_IC_DEG, float)
    ics = [mu, walk]
    for a in np.linspace(0.15, 0.85, 6):
        ics.append((1 - a) * mu + a * walk)
    n_rest = max(0, n_ic - len(ics))
    z = rng.standard_normal((n_rest // 2, 6))
    ics += list(mu + z @ prob.L.T)
    mix = rng.random((n_rest - n_rest // 2, 1))
    ics += list((1 - mix) * mu + mix * walk + rng.standard_normal((len(mix), 6)) * IC_SCALE * 0.6)
    ics = np.clip(np.array(ics), IC_BOUNDS[0], IC_BOUNDS[1])
    psets = [prob.p0]
    for _ in range(n_param_sets - 1):
        psets.append(np.clip(prob.p0 + rng.standard_normal(len(prob.p0)) * prob.p_sd, prob.lo[prob.nic:prob.nic + prob.np_],
                             prob.hi[prob.nic:prob.nic + prob.np_]))
    if prob.nic == 8:  # the front knee at its prior mean (random knee states made the scan's best lanes
        # odd walkers whose local fits stalled at 20-50x the cost: the local fits move it)
        ics = np.hstack([ics, np.tile(np.clip(KNEE_IC_PRIOR_MEAN, KNEE_IC_BOUNDS[0], KNEE_IC_BOUNDS[1]), (len(ics), 1))])
    extra = np.zeros((len(ics), prob.n - prob.nic - len(prob.p0)))
    return np.vstack([np.hstack([ics, np.tile(p, (len(ics), 1)), extra]) for p in psets])


class _Stages:
    """Where the fit's time and engine lanes went (`FitResult.stage_seconds`, `stage_evaluations`):
    `enter` books the time and lanes since its last call to the stage then running."""

    def __init__(self, prob: _Problem):
        self.prob, self.seconds, self.evaluations = prob, {}, {}
        self.name, self.t, self.ev = None, time.perf_counter(), 0

    def enter(self, name):
        now = time.perf_counter()
        if self.name:
            k = self.name
            self.seconds[k] = self.seconds.get(k, 0.0) + now - self.t
            self.evaluations[k] = self.evaluations.get(k, 0) + self.prob.evaluations - self.ev
        self.name, self.t, self.ev = name, now, self.prob.evaluations


def _pick_starts(prob: _Problem, rng, n_scan_ic: int, n_scan_param_sets: int, n_starts: int, shift_grid=None) -> list:
    """The start points (rows of x): the scan's candidates in one batched call, first the best
    walking one near the fusion estimate (Mahalanobis ≤ 2.5), then the best walking ones, each at
    least 1 (scaled) from those taken. ``shift_grid`` (s): each walking lane costed at these toe-off
    offsets δ and started at its best (no lane more; `_Problem.simulate`)."""
    target = prob.target
    cand = _scan_candidates(prob, rng, n_scan_ic, n_scan_param_sets)
    # the fit's threads: most lanes stop early, a second thread cost more CPU than it saved
    if prob.shift and shift_grid is not None and len(shift_grid):
        R, valid, cand = prob.simulate(cand, shift_grid=np.asarray(shift_grid, float))
    else:
        R, valid = prob.simulate(cand)
    cost = 0.5 * np.sum(R * R, axis=1)
    order = np.argsort(np.where(valid, cost, np.inf + cost * 0) if valid.any() else cost, kind="stable")
    if valid.any():
        order = order[valid[order]]
    starts_x = []
    d = np.linalg.solve(prob.L, (cand[:, :6] - target.ic_mean).T)
    near = np.flatnonzero(valid & (np.sqrt(np.sum(d * d, axis=0)) <= 2.5))
    if len(near):
        starts_x.append(cand[near[np.argmin(cost[near])]])
    for i in order:
        z = cand[i] / prob.scale
        if all(np.linalg.norm(z - s / prob.scale) > 1.0 for s in starts_x):
            starts_x.append(cand[i])
        if len(starts_x) >= n_starts:
            break
    return starts_x


class _LocalFit:
    """Local least-squares fits of `_Problem` ``prob`` in the scaled variables z = x / scale, the
    residuals memoised per point (``cache``: z → (r, walks, dr/dδ)); a run is a dict (start_x, x, z,
    cost, valid, status, message, penalty[, stalled]). Jacobians: forward differences (`fd_jac`)
    at least every ``refresh``-th call of `jac`, Broyden updates between (module docstring)."""

    def __init__(self, prob: _Problem, refresh: int = JACOBIAN_REFRESH):
        self.prob = prob
        self.cache: dict = {}
        self.zlo, self.zhi = prob.lo / prob.scale, prob.hi / prob.scale
        self.refresh = max(1, int(refresh))
        self.counts = {"forward_difference": 0, "broyden": 0}
        self.jacobians: dict = {}  # z → (J, updates since forward differences) of the points where runs stopped
        self._forget()

    def _forget(self, z=None) -> None:
        """No Jacobian to update from (new weights or penalty), or z's where a run stopped there."""
        hit = None if z is None else self.jacobians.get(z.tobytes())
        self.last = None if hit is None else (z.copy(), hit[0], hit[1])  # (z, J, updates since its forward differences)
        self.trials: list = []  # the points evaluated since the last Jacobian
        self.fresh_next = False

    def fun(self, z):
        key = z.tobytes()
        if key not in self.cache:
            prob = self.prob
            out = prob.simulate(z * prob.scale, with_dshift=True)
            self.cache[key] = (out[0][0], bool(out[1][0]), out[2][0] if prob.shift else None)
            self.trials.append(z.copy())
        return self.cache[key][0]

    def walks(self, z) -> bool:
        self.fun(z)
        return self.cache[z.tobytes()][1]

    def cost(self, z) -> float:
        r = self.fun(z)
        return 0.5 * float(r @ r)

    def set_weights(self, w: FitWeights) -> None:
        """New weights: the memoised residuals are void."""
        self.prob.w = w
        self.cache.clear()
        self.jacobians.clear()
        self._forget()

    def set_penalty(self, penalty: float) -> None:
        if penalty != self.prob.penalty:
            self.prob.penalty = penalty
            self.cache.clear()
            self.jacobians.clear()
            self._forget()

    def jac(self, z):
        """least_squares' Jacobian at z: Broyden's update of the last one from the secants of the
        points evaluated since (rejected trials, then z), or forward differences where it is due
        (every ``refresh``-th), asked for (``fresh_next``), or the update has no footing (no last
        Jacobian, more than one rejected trial, or z's verdict not the last point's)."""
        r = self.fun(z)
        v, d = self.cache[z.tobytes()][1:]
        trials, self.trials = [q for q in self.trials if not np.array_equal(q, z)], []
        last = self.last
        if (last is None or self.fresh_next or last[2] + 1 >= self.refresh or len(trials) > 1
                or last[0].tobytes() not in self.cache or self.cache[last[0].tobytes()][1] != v):
            J = self.fd_jac(z)
            self.last, self.fresh_next = (z.copy(), J, 0), False
            return J
        z0, J0, age = last
        r0 = self.cache[z0.tobytes()][0]
        prob = self.prob
        nf = prob.n - 1 if prob.shift else prob.n  # δ's column stays analytic
        J = J0.copy()
        if prob.shift:
            J[:, -1] = d * prob.scale[-1]
        for q in trials + [z]:
            hit = self.cache.get(q.tobytes())
            if hit is None or hit[1] != v:
                continue
            s = q - z0
            y = hit[0] - r0 - (J[:, -1] * s[-1] if prob.shift else 0.0)
            s = s[:nf]
            ss = float(s @ s)
            if ss > 1e-20:
                J[:, :nf] += np.outer(y - J[:, :nf] @ s, s) / ss
        self.counts["broyden"] += 1
        self.last = (z.copy(), J, age + 1)
        return J

    def fd_jac(self, z, h=FD_STEP):
        """Forward differences on one batch of lanes, one per variable but δ, whose column is
        analytic (`_Problem._residuals`); a step that crosses into or out of a walking gait is
        taken backwards instead (0 where neither side keeps the start's verdict)."""
        prob = self.prob
        self.counts["forward_difference"] += 1
        r0 = self.fun(z)
        v0, d0 = self.cache[z.tobytes()][1:]
        n = prob.n
        nf = n - 1 if prob.shift else n  # the variables that need a lane
        step = np.where(z + h <= self.zhi, h, -h)
        step[nf:] = 0.0
        Z = z[None, :] + np.diag(step)[:nf]
        Rp, vp = prob.simulate(Z * prob.scale)
        Rp = np.vstack([Rp, np.tile(r0, (n - nf, 1))])
        vp = np.r_[vp, [v0] * (n - nf)]
        bad = vp != v0
        if bad.any():  # crossed a validity boundary: take the other side
            idx = np.flatnonzero(bad)
            step[idx] = -step[idx]
            inside = (z[idx] + step[idx] >= self.zlo[idx]) & (z[idx] + step[idx] <= self.zhi[idx])
            step[idx] = np.where(inside, step[idx], 0.0)
            ok = idx[step[idx] != 0]
            if len(ok):
                Zb = z[None, :] + np.diag(step)[ok]
                Rb, vb = prob.simulate(Zb * prob.scale)
                Rp[ok] = np.where(vb[:, None] == v0, Rb, r0)
            Rp[idx[step[idx] == 0]] = r0
        J = ((Rp - r0[None, :]) / np.where(step == 0, 1.0, step)[:, None]).T
        if prob.shift:
            J[:, -1] = d0 * prob.scale[-1]
        return J

    def run(self, x0, budget, penalty=None) -> dict:
        """least_squares from ``x0`` within ``budget`` function evaluations; ``penalty``: the
        invalid-gait wall (None: a new start, the wall from its own cost, module docstring). A
        stalled trust region (a kink of the cost) is restarted from where it stopped, twice at
        most; a stop on a secant Jacobian once more on a fresh one."""
        prob = self.prob
        z0 = np.clip(x0 / prob.scale, self.zlo, self.zhi)
        if penalty is None:
            c0 = self.cost(z0)
            penalty = max(2.0 * c0, 100.0) if self.walks(z0) else 1e4
        self.set_penalty(penalty)
        self._forget(z0)
        zf, status, message, left = z0, -1, "no iteration", budget
        restarts, checked = 0, False
        while True:
            # in coordinates u = z − z_start: least_squares' first trust radius is ‖u0‖ (1 when u0 = 0),
            # not ‖z0‖ in the Jacobian's scaling (hundreds), whose first steps leapt into invalid gaits
            # and spent half a screening budget on rejected steps
            org = zf.copy()
            try:
                sol = least_squares(lambda u: self.fun(org + u), np.zeros_like(org), jac=lambda u: self.jac(org + u),
                                    bounds=(self.zlo - org, self.zhi - org), method="trf",
                                    x_scale=X_SCALE, max_nfev=left, xtol=1e-6, ftol=1e-6, gtol=1e-6)
            except (ValueError, np.linalg.LinAlgError) as exc:  # e.g. a NaN residual: keep the last point
                status, message = -1, f"least_squares stopped: {exc}"
                break
            gain = self.cost(zf) - float(sol.cost)
            zf, status, message, left = org + sol.x, int(sol.status), str(sol.message), left - int(sol.nfev)
            stop = status in (1, 2) or gain < 1e-3 * max(float(sol.cost), 1e-9)
            if left <= 0:
                break
            if self.last is not None and self.last[2] > 0 and not checked and (stop or status > 0):
                checked = True  # judged on a secant Jacobian: once more from here on a fresh one
                self.fresh_next = True
                continue
            restarts += 1
            if stop or restarts >= 3:
                break
        if self.last is not None and np.array_equal(self.last[0], zf):
            self.jacobians[zf.tobytes()] = self.last[1:]  # for a run resumed from here
        return {"start_x": x0, "x": zf * prob.scale, "cost": self.cost(zf), "valid": self.walks(zf),
                "status": status, "message": message, "penalty": prob.penalty, "z": zf}

    def resume(self, run: dict, budget: int) -> dict:
        """Continue a run that stopped on its budget from where it stopped (same penalty); kept
        only where it walks at least as well and costs no more; marked ``stalled`` where the budget
        ran out again with the cost fallen by less than STALL_GAIN (a stationary point: the trust
        region creeps along a kink of the cost, where xtol is reached slowly)."""
        more = self.run(run["x"], budget, penalty=run["penalty"])
        gain = run["cost"] - more["cost"]
        if more["valid"] >= run["valid"] and gain >= -1e-9:
            if more["status"] == 0 and gain <= STALL_GAIN * max(run["cost"], 1e-9):
                more = {**more, "status": 0, "stalled": True, "message": f"the cost changed by {100 * gain / max(run['cost'], 1e-9):.2g} % "
                        f"over the last {budget} evaluations (< {100 * STALL_GAIN:g} %)"}
            return {**more, "start_x": run["start_x"]}
        return run


def _screen_starts(lf: _LocalFit, starts_x, say, max_iterations: int, screen_iterations: int, n_keep: int) -> list:
    """A run from each start with ``screen_iterations`` evaluations, the ``n_keep`` best (walking
    first, then by cost) continued to ``max_iterations`` (every start the whole budget where
    ``n_keep`` is 0 or covers them all)."""
    runs = []
    screen = min(max_iterations, screen_iterations) if 0 < n_keep < len(starts_x) else max_iterations
    for k, x0 in enumerate(starts_x):
        say(f"fitting from start {k + 1} of {len(starts_x)}")
        runs.append(lf.run(x0, screen))
    if screen < max_iterations:
        order = sorted(range(len(runs)), key=lambda q: (not runs[q]["valid"], runs[q]["cost"]))
        for q in order[:n_keep]:
            if runs[q]["status"] == 0:
                say(f"continuing start {q + 1}")
                runs[q] = lf.resume(runs[q], max_iterations - screen)
    return runs


def _recost(lf: _LocalFit, runs: list, w: FitWeights) -> None:
    """The full weights from here on: the runs' end points re-costed in one batch."""
    if lf.prob.w == w:
        return
    lf.set_weights(w)
    R, v = lf.prob.simulate(np.array([r["x"] for r in runs]))
    for r, rr, vv in zip(runs, R, v):
        r["cost"], r["valid"] = 0.5 * float(rr @ rr), bool(vv)


def _best_walking(runs: list):
    """The index of the cheapest walking run (None where none walks)."""
    pool = [k for k, r in enumerate(runs) if r["valid"]]
    return min(pool, key=lambda k: runs[k]["cost"]) if pool else None


def _hop_and_polish(lf: _LocalFit, runs: list, rng, say, stages: _Stages, max_iterations: int, n_hops: int,
                    hop_sd: float, hop_shift_grid_s=HOP_SHIFT_GRID_S) -> None:
    """Hops: the best walking fit so far kicked by N(0, ``hop_sd``) in the scaled variables and
    refitted with half the budget (a fit often stalls against the edge of the valid region; a kick
    can land it on a better side), appended to ``runs``; the kicked point's δ is re-chosen among its
    own plus ``hop_shift_grid_s`` first (one lane: `_Problem.simulate`'s ``shift_grid``). Then the polish: the best fit, where its
    budget (not a tolerance) stopped it, gets a third of the budget more from where it stopped,
    `POLISH_ROUNDS` times at most (6: with Broyden steps the cost falls more slowly per evaluation
    than with forward differences, and with 3 two Marpino walks still fell by > 0.5 % per polish),
    until a tolerance stops it or its cost stops falling (STALL_GAIN)."""
    prob = lf.prob
    for k in range(n_hops):
        kb = _best_walking(runs)
        if kb is None:
            break
        x = np.clip(runs[kb]["x"] + hop_sd * prob.scale * rng.standard_normal(prob.n), prob.lo, prob.hi)
        if hop_shift_grid_s and prob.shift:  # its δ re-chosen on a grid round the kicked one (no lane more)
            x = np.clip(prob.simulate(x[None], shift_grid=x[-1] + np.asarray(hop_shift_grid_s, float))[2][0], prob.lo, prob.hi)
        stages.enter("hops")
        say(f"hop {k + 1} of {n_hops}")
        runs.append(lf.run(x, max_iterations // 2))
    kb = _best_walking(runs)
    if kb is None:
        return
    for _ in range(POLISH_ROUNDS):
        if runs[kb]["status"] != 0 or runs[kb].get("stalled"):
            break
        stages.enter("polish")
        say("polishing the best fit")
        runs[kb] = lf.resume(runs[kb], max(5, max_iterations // 3))


def _readable_best(lf: _LocalFit, runs: list, subject: Subject):
    """(run, cycle): the readable path decides. The optimum often lies on the edge of the valid
    region (the fit presses against it), where the engine's rtol and the reference's can disagree;
    then the point is moved back toward its start until the readable cycle walks too. Where the best
    run's point must be moved back, its (engine) cost rises, often above the next run's: the next
    runs are checked too while their cost is below the best moved point's (8 cycles at most)."""
    prob = lf.prob
    best, cyc, best_cost, checked = None, None, math.inf, 0
    for run in sorted(runs, key=lambda r: (not r["valid"], r["cost"])):
        if best is not None and (not run["valid"] or run["cost"] >= best_cost or checked >= 8):
            break
        z_start = np.clip(run["start_x"] / prob.scale, lf.zlo, lf.zhi)
        for a in (1.0, 0.99, 0.95, 0.85, 0.6, 0.0) if run["valid"] else (1.0,):
            z = z_start + a * (run["z"] - z_start)
            x = z * prob.scale
            c = simulate_cycle(subject, InitialConditions.from_array(x[:prob.nic]), params=prob.params_of(x[prob.nic:prob.nic + prob.np_]))
            checked += 1
            if c.valid or not run["valid"]:
                cost_a = run["cost"] if a == 1.0 else lf.cost(z)
                if best is None or cost_a < best_cost:
                    moved = run if a == 1.0 else {
                        **run, "z": z, "x": x, "cost": cost_a, "message": run["message"] + f" (moved {100 * (1 - a):.0f} % "
                        "back toward its start: the readable path's cycle did not walk at the optimum)"}
                    best, cyc, best_cost = moved, c, cost_a
                break
    return best, cyc


def _verdict(best: dict, cyc: GaitCycle) -> tuple[bool, str]:
    """(converged, reason) of the fitted point, from the optimizer's stop and both paths' verdicts."""
    if cyc.valid:
        if not best["valid"]:
            return False, "the engine judged the fitted point invalid, the readable path valid"
        return best["status"] > 0 or bool(best.get("stalled")), best["message"]
    if best["valid"]:
        return False, f"the readable path disagrees with the engine at the fitted point: {cyc.reason} — {cyc.detail}"
    return False, f"no valid gait near the data: the nearest cycle found ends with {cyc.reason} — {cyc.detail}"


def _fit_result(lf: _LocalFit, best: dict, cyc: GaitCycle, runs: list, stages: _Stages, t_start: float) -> FitResult:
    """The `FitResult` of the fitted point ``best`` (its readable cycle ``cyc``): the uncertainty
    from the Jacobian there (pinv(JᵀJ) in the scaled variables), the metrics from the readable cycle."""
    prob, target = lf.prob, lf.prob.target
    stages.enter("uncertainty")
    lf.set_penalty(best["penalty"])
    lf.cache.clear()
    zb = best["z"]
    r_best = lf.fun(zb)
    best["valid"] = lf.walks(zb)
    J = lf.fd_jac(zb)
    try:
        sd = np.sqrt(np.clip(np.diag(np.linalg.pinv(J.T @ J)), 0.0, None)) * prob.scale
    except np.linalg.LinAlgError:
        sd = np.full(prob.n, np.nan)
    stages.enter(None)
    xb = best["x"]
    shift = float(xb[-1]) if prob.shift else 0.0
    pred = cycle_rates(cyc, target.pct, prob.signals, shift_s=shift)
    rms, corr, rng_ = {}, {}, {}
    for s in prob.signals:
        m = target.rates[s][0]
        rng_[s] = float(np.ptp(m))
        if s in pred:
            rms[s] = float(np.sqrt(np.mean((pred[s] - m) ** 2)))
            corr[s] = float(np.corrcoef(pred[s], m)[0, 1]) if np.std(pred[s]) > 0 else math.nan
    converged, reason = _verdict(best, cyc)
    return FitResult(
        converged=bool(converged), reason=reason, cost=0.5 * float(r_best @ r_best), cost_terms=prob.cost_terms(r_best),
        rms_deg_s=rms, correlation=corr, range_deg_s=rng_, evaluations=prob.evaluations,
        seconds=time.perf_counter() - t_start, ic=InitialConditions.from_array(xb[:prob.nic]), ic_sd=sd[:prob.nic],
        params={n: float(v) for n, v in zip(prob.names, xb[prob.nic:])}, params_sd={n: float(v) for n, v in zip(prob.names, sd[prob.nic:])},
        toe_off_shift_s=shift, toe_off_shift_sd_s=float(sd[-1]) if prob.shift else 0.0,
        muscle_params=prob.params_of(xb[prob.nic:prob.nic + prob.np_]), cycle=cyc, pct=target.pct.copy(), predicted=pred,
        measured={s: target.rates[s] for s in prob.signals}, E=cyc.global_error() if cyc.valid else math.nan,
        n_starts=len(runs), starts=[{k: v for k, v in r.items() if k != "z"} for r in runs],
        optimizer_status=best["status"], engine_valid=best["valid"],
        stage_seconds={k: round(v, 4) for k, v in stages.seconds.items()}, stage_evaluations=stages.evaluations,
        jacobians=dict(lf.counts))


def fit_to_measurement(subject: Subject, target: FitTarget, *, parameters=DEFAULT_PARAMETERS,
                       base_params: MuscleParams | None = None, weights: FitWeights | None = None,
                       n_starts: int = 4, n_scan_ic: int = 400, n_scan_param_sets: int = 2,
                       max_iterations: int = 60, n_hops: int = 3, hop_sd: float = 0.3, rtol: float = 1e-5,
                       screen_iterations: int = 20, n_keep: int = 2, jacobian_refresh: int = JACOBIAN_REFRESH,
                       seed: int = 0, threads: int | None = 1, fit_shift: bool = True,
                       scan_shift_grid_s=SCAN_SHIFT_GRID_S, hop_shift_grid_s=HOP_SHIFT_GRID_S,
                       progress=None) -> FitResult:
    """Fit the initial conditions and the lumped parameters ``parameters`` (names of `LUMPED`) to
    ``target`` (module docstring). ``base_params``: the set the fitted parameters replace values of
    (default `MuscleParams()`, also the prior means); ``n_starts`` local fits from the best valid
    scan lanes, each screened with ``screen_iterations`` least_squares function evaluations, the
    ``n_keep`` best then continued to ``max_iterations`` (``n_keep=0``: every start gets the whole
    budget); ``n_hops`` refits of the best point kicked by N(0, ``hop_sd``) in the scaled variables
    (Table 1 steps, prior SDs), half the budget each; ``jacobian_refresh``: a forward-difference
    Jacobian at least every this many, Broyden updates between (1: forward differences always, as
    before s7, where 30 / 10 evaluations bought about what 60 / 20 do now); ``fit_shift``: also fit
    the toe-off timing offset (module docstring); ``scan_shift_grid_s``: the offsets δ (s) each walking
    scan lane is costed at, its start taking the best (None: δ = 0, as before s8); ``hop_shift_grid_s``:
    likewise for each hop's kicked point, offsets from its δ (None: as before s8). An invalid gait is a result (``converged=False``, ``reason``, the
    nearest cycle found), not an exception. ``threads``: the engine's worker threads for the small
    batches of the local fits (default 1: a second thread costs more than it saves on a busy 2-core
    machine; None: all), the scan's too."""
    t_start = time.perf_counter()
    say = progress or (lambda msg: None)
    if not isinstance(subject, Subject):
        raise ModelInputError(f"subject: expected model.Subject, got {type(subject).__name__}")
    if not isinstance(target, FitTarget):
        raise ModelInputError(f"target: expected model.fit.FitTarget, got {type(target).__name__}")
    target.check()
    unknown = [p for p in parameters if p not in LUMPED]
    if unknown:
        raise ModelInputError(f"parameters: unknown {unknown}; expected names of model.fit.LUMPED ({', '.join(LUMPED)})")
    base = MuscleParams() if base_params is None else base_params
    w = FitWeights() if weights is None else weights
    # continuation: the scan and the starts see a softer periodicity weight (with the full weight the
    # cost has more local minima: the fits end further apart), the hops and the polish the full one
    w_start = w if w.periodic_start is None else replace(w, periodic=min(w.periodic, w.periodic_start))
    prob = _Problem(subject, target, w_start, parameters, base, rtol, threads, fit_shift)
    rng = np.random.default_rng(seed)
    stages = _Stages(prob)
    stages.enter("scan")
    say("scanning start points")
    starts_x = _pick_starts(prob, rng, n_scan_ic, n_scan_param_sets, n_starts, scan_shift_grid_s)
    if not starts_x:  # cannot happen: the scan always has candidates
        raise ModelInputError("fit: no start point")
    lf = _LocalFit(prob, jacobian_refresh)
    stages.enter("starts")
    runs = _screen_starts(lf, starts_x, say, max_iterations, screen_iterations, n_keep)
    _recost(lf, runs, w)
    _hop_and_polish(lf, runs, rng, say, stages, max_iterations, n_hops, hop_sd, hop_shift_grid_s)
    stages.enter("readable_path")
    say("checking the fitted cycle on the readable path")
    best, cyc = _readable_best(lf, runs, subject)
    return _fit_result(lf, best, cyc, runs, stages, t_start)


def synthetic_target(subject: Subject, ic, params: MuscleParams | None = None, *, rng=None, n_strides: int = 10,
                     rate_hz: float = 100.0, gyro_noise_deg_s: float = 0.5, gyro_bias_sd_deg_s: float = 1.0,
                     stride_jitter: float = 0.01, ic_prior_sd=(3.0, 3.0, 4.0, 30.0, 30.0, 50.0),
                     pct=None, signals=SIGNALS) -> tuple[FitTarget, GaitCycle]:
    """A target synthesised from the model itself (the self-consistency check): the readable cycle
    at (ic, params) sampled at ``rate_hz`` per stride with each stride's duration jittered by
    ``stride_jitter`` (relative SD), white gyro noise and a constant bias per sensor (the residual
    after the shank filter's bias state), averaged over ``n_strides`` on the % grid; the IC prior
    centred on the truth plus one draw of N(0, diag(ic_prior_sd²)). Returns (target, true cycle)."""
    rng = np.random.default_rng(0) if rng is None else rng
    ic = ic if isinstance(ic, InitialConditions) else InitialConditions.from_array(ic)
    cyc = simulate_cycle(subject, ic, params=MuscleParams() if params is None else params)
    if not cyc.valid:
        raise ModelInputError(f"synthetic_target: the true cycle is not a valid gait ({cyc.reason})")
    pct = np.linspace(0.0, 100.0, 51) if pct is None else np.asarray(pct, float)
    T = cyc.cycle_time_s
    rates = {}
    bias = {s: rng.normal(0.0, gyro_bias_sd_deg_s) for s in signals}
    curves = {s: [] for s in signals}
    for _ in range(n_strides):
        Ts = T * (1.0 + stride_jitter * rng.standard_normal())
        n = max(2, int(round(Ts * rate_hz)))
        u = np.linspace(0.0, 100.0, n)
        clean = cycle_rates(cyc, u, signals)
        for s in signals:
            meas = clean[s] + bias[s] + gyro_noise_deg_s * rng.standard_normal(n)
            curves[s].append(np.interp(pct, u, meas))
    for s in signals:
        m = np.array(curves[s])
        rates[s] = (m.mean(axis=0), m.std(axis=0))
    sd = np.asarray(ic_prior_sd, float)
    tg = FitTarget(pct=pct, rates=rates, stride_s=T, stance_s=cyc.stance_time_s, swing_s=cyc.swing_time_s,
                   ic_mean=ic.as_array() + sd * rng.standard_normal(6), ic_cov=np.diag(sd ** 2), n_strides=n_strides)
    return tg, cyc
