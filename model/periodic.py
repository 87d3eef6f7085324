"""A periodic gait: the fixed point of the stride map, found by Gauss–Newton shooting (§2.5–2.8).

The **stride map** P takes the six free initial conditions at right toe-off t0,
x = (θ11, θ21, θ22, θ̇11, θ̇21, θ̇22) (Eqs. 15–16; θ12 = θ̇12 = 0 and θ13 = −θ11 by Eqs. 12–14,
θ23, θ̇23 by Eq. 11), through one whole cycle (Fig. 1b) to the same six at the next right toe-off
t4. A periodic gait is x* = P(x*); its errors ε_θ, ε_θ̇ (Eqs. 9–10) vanish and with them the
global error E (Eq. 17) that §2.8 minimises by enumeration.

**Residual.** r(u) = [θ_s(t4) − θ_s(t0); f·(θ̇_s(t4) − θ̇_s(t0))] over all twelve components of
Eqs. 9–10 (deg, and deg/s weighted by Eq. 17's f, so that ‖r‖ ≤ E ≤ √2‖r‖), the six free ones
first, then θ12, θ13, θ23 and their rates (zero at a fixed point of the free six whenever the front
knee is straight at t4), then, with a target speed, (v − v*)/(0.01 m/s). The unknowns u are x in
the same units (deg, f·deg/s), and optionally 1–3 lumped parameters (`FREE_PARAMETERS`) in their
own scale, so that the stride map's Jacobian in these units has the same eigenvalues as in deg.

**Solver** (`gauss_newton_shooting`, generic over any batched map): each iteration builds the
Jacobian by central finite differences in *one* batch (1 + 2n lanes of the fast engine,
`model.engine.simulate_lanes`, run at a tight rtol so that differences are not integrator noise).
The phase events make the map piecewise smooth: a column whose forward and backward differences
disagree (the perturbation crossed an event, e.g. a knee lock that happens or not) or whose lanes
are invalid is recomputed with a 16× smaller step and otherwise taken one-sided. The step is a
Levenberg–Marquardt step s(μ) = −V diag(σ/(σ² + μ²)) Uᵀ r from the Jacobian's SVD (μ = 0: the
Gauss–Newton / minimum-norm Newton step), inside a trust radius; a fan of μ values and
Gauss–Newton fractions is simulated in one more batch and the best *valid* trial that lowers ‖r‖
is taken. A trial that is not a valid gait (toe stub, landing behind, …) is never accepted; if none
lowers ‖r‖ the radius shrinks, and after repeated failures the solver stops and says so.

**Stability.** The Floquet multipliers are the eigenvalues of the stride map's Jacobian DP =
I + ∂r_free/∂x at the fixed point (its moduli < 1: the gait is stable). The map's image lies on
the toe-off surface (the event that ends the stride), so one multiplier is ≈ 0.

**Verification.** The answer is re-simulated by the readable path `model.simulate_cycle`
(DOP853, rtol 1e-10); the reported residuals, E and cycle are that run's, not the engine's.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from .anthropometry import Subject
from .cycle import GaitCycle, simulate_cycle
from .errors import ModelInputError
from .params import WALKING_IC_DEG, WALKING_KNEE_IC_DEG, MuscleParams
from .state import IC_NAMES, KNEE_IC_NAMES, RATE_NAMES, STATE_NAMES, InitialConditions

DEFAULT_F = 0.1
SPEED_SCALE_M_S = 0.01  # 1 cm/s of speed error weighs like 1° of posture error
FREE_IDX = (0, 3, 4)  # θ11, θ21, θ22 in the Eq. 7 order
DEP_IDX = (1, 2, 5)  # θ12, θ13, θ23
# With the yielding stance knee (MuscleParams.stance_knee_yield) the front knee θ12, θ̇12 at t0 is an
# unknown too (the knee is flexed at the other foot's toe-off: Eq. 12's θ12 = 0 cannot close the
# stride), so u has eight initial conditions and θ12 joins the free rows.
KNEE_DEP_IDX = (2, 5)
# Residual rows: "all" twelve components of Eqs. 9–10 (least squares where the six free initial
# conditions cannot close the dependent ones), or only the six "free" ones (a square Newton system).
ROWS = ("all", "free")

# name → (MuscleParams field, keys set together (None: a scalar field), scale of one unit of u, bounds, meaning)
FREE_PARAMETERS: dict[str, tuple] = {
    "swing_hip_k": ("stiffness_nm_per_deg", ("113", "213"), 0.1, (0.0, 50.0), "swing hip stiffness k_i13 (Nm/deg), both sides"),
    "swing_hip_rest": ("rest_deg", ("113", "213"), 1.0, (-60.0, 90.0), "swing hip rest angle (deg), both sides"),
    "swing_knee_k": ("stiffness_nm_per_deg", ("123", "223"), 0.01, (0.0, 20.0), "swing knee stiffness k_i23 (Nm/deg), both sides"),
    "swing_knee_rest": ("rest_deg", ("123", "223"), 1.0, (-30.0, 120.0), "swing knee rest angle (deg), both sides"),
    "ds_hip_k": ("stiffness_nm_per_deg", ("112", "212"), 0.1, (0.0, 50.0), "double-stance hip stiffness k_i12 (Nm/deg), both sides"),
    "ds_hip_rest": ("rest_deg", ("112", "212"), 1.0, (-60.0, 90.0), "double-stance hip rest angle (deg), both sides"),
    "ds_knee_k": ("stiffness_nm_per_deg", ("122", "222"), 0.05, (0.0, 50.0), "double-stance knee stiffness k_i22 (Nm/deg), both sides"),
    "ds_knee_rest": ("rest_deg", ("122", "222"), 1.0, (-30.0, 120.0), "double-stance knee rest angle (deg), both sides"),
    "push_off": ("push_off_nm_per_kg", ("1", "2"), 0.05, (0.0, 5.0), "push-off r_i32 (Nm/kg, Eq. 4), both sides"),
    "push_off_knee_fraction": ("push_off_knee_fraction", None, 0.05, (0.0, 1.0), "share of the push-off that flexes the trailing knee"),
    "push_off_end": ("push_off_end_deg", None, 1.0, (-40.0, 10.0), "trailing-ankle angle that ends the push-off (deg)"),
    "swing_ankle_target": ("swing_ankle_target_deg", None, 1.0, (-30.0, 30.0), "swing-ankle target angle (deg, dorsiflexion +)"),
}
# With a target speed and no named parameter, these are freed: the push-off sets the speed; the
# swing-ankle target sets the foot's pitch at heel strike, hence the height at which the front
# ankle stays through the next stance (the foot is set flat about its ankle, docs/equations.md §4),
# and the t4 geometry matches Eq. 11 only when both heel strikes leave it at the same height (one
# condition more than the six initial conditions can meet); the swing hip's rest angle lifts the
# swing foot where the fixed point would otherwise stub its toe (docs/validation.md "Periodic gait").
DEFAULT_SPEED_FREE = ("push_off", "swing_ankle_target", "swing_hip_rest")


# ==============================================================================================
# The generic machinery: Gauss–Newton / Levenberg–Marquardt shooting on a batched map
# ==============================================================================================

@dataclass
class ShootingResult:
    """Outcome of `gauss_newton_shooting` (u, r in the caller's scaled units)."""

    converged: bool
    reason: str
    u: np.ndarray
    r: np.ndarray
    jacobian: np.ndarray | None
    iterations: int
    evaluations: int
    history: list = field(default_factory=list)
    kinked_columns: int = 0


def _lm_steps(J: np.ndarray, r: np.ndarray, radius: float) -> list[tuple[str, np.ndarray]]:
    """Trial steps: the Gauss–Newton (minimum-norm) step, fractions of it, and LM steps, each
    capped at the trust radius."""
    Uj, s, Vt = np.linalg.svd(J, full_matrices=False)
    if not np.isfinite(s).all() or s.size == 0 or s[0] == 0:
        return []
    g = Uj.T @ r
    keep = s > s[0] * 1e-12
    out = []

    def step(mu):
        d = np.zeros_like(s)
        d[keep] = s[keep] / (s[keep] ** 2 + mu ** 2)
        return -(Vt.T @ (d * g))

    def capped(v):
        n = np.linalg.norm(v)
        return v if n <= radius or n == 0 else v * (radius / n)

    gn = step(0.0)
    for frac in (1.0, 0.5, 0.25, 0.1):
        out.append((f"gn*{frac:g}", capped(frac * gn)))
    for m in (1e-4, 1e-3, 1e-2, 0.03, 0.1, 0.3, 1.0):
        out.append((f"lm{m:g}", capped(step(m * s[0]))))
    return out


def gauss_newton_shooting(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], u0, *,
                          h: float | Sequence[float] = 1e-4, tol: float = 1e-6, max_iterations: int = 40,
                          radius: float = 5.0, kink_tol: float = 0.05, max_failures: int = 4,
                          callback: Callable[[dict], None] | None = None) -> ShootingResult:
    """Drive the residual r(u) to zero (max |r| ≤ tol) by damped Gauss–Newton with batched
    finite-difference Jacobians (see the module docstring).

    evaluate(U) with U of shape (k, n) returns (R (k, m), ok (k,)): the residuals and whether each
    row is a valid evaluation (an invalid gait); it is called once per Jacobian and once per step.
    h: the difference step per unknown (scalar or (n,)); radius: the initial trust radius (‖·‖₂ in
    u's units); callback: called once per iteration with a dict of progress numbers.
    """
    u = np.array(u0, dtype=float).ravel()
    n = u.size
    hv = np.broadcast_to(np.asarray(h, dtype=float), (n,)).copy()
    evals = 0
    history: list[dict] = []

    def run(U):
        nonlocal evals
        U = np.atleast_2d(U)
        R, ok = evaluate(U)
        evals += len(U)
        R = np.asarray(R, dtype=float)
        ok = np.asarray(ok, dtype=bool) & np.isfinite(R).all(axis=1)
        return R, ok

    R0, ok0 = run(u[None, :])
    if not ok0[0]:
        return ShootingResult(False, "the start is not a valid gait", u, R0[0], None, 0, evals, history)
    r = R0[0]
    J = None
    kinks_total = 0
    failures = 0
    for it in range(1, max_iterations + 1):
        if np.max(np.abs(r)) <= tol:
            return ShootingResult(True, f"max |r| {np.max(np.abs(r)):.2e} <= {tol:g} after {it - 1} iterations",
                                  u, r, J if J is not None else _jacobian(run, u, r, hv, kink_tol)[0],
                                  it - 1, evals, history, kinks_total)
        J, kinks, missing = _jacobian(run, u, r, hv, kink_tol)
        kinks_total += kinks
        if missing:
            return ShootingResult(False, f"no valid gait within {hv.min():.1e} of the iterate along {missing} "
                                         "unknown(s): the Jacobian is incomplete", u, r, J, it, evals, history, kinks_total)
        accepted = False
        for _ in range(max_failures):
            trials = _lm_steps(J, r, radius)
            if not trials:
                break
            Rt, okt = run(np.array([u + s for _, s in trials]))
            norms = np.where(okt, np.linalg.norm(Rt, axis=1), np.inf)
            k = int(np.argmin(norms))
            if norms[k] < np.linalg.norm(r) * (1 - 1e-6):
                name, s = trials[k]
                pred = np.linalg.norm(r + J @ s)
                actual_ratio = (np.linalg.norm(r) - norms[k]) / max(np.linalg.norm(r) - pred, 1e-300)
                u, r = u + s, Rt[k]
                sn = np.linalg.norm(s)
                radius = max(radius, 2.0 * sn) if (actual_ratio > 0.75 and name.startswith("gn*1")) else \
                    (max(sn, radius * 0.5) if actual_ratio > 0.25 else max(0.5 * sn, 1e-12))
                accepted = True
                info = {"iteration": it, "evaluations": evals, "residual_norm": float(np.linalg.norm(r)),
                        "residual_max": float(np.max(np.abs(r))), "step": name, "step_norm": float(sn),
                        "radius": float(radius), "valid_trials": int(okt.sum()), "trials": len(trials),
                        "kinked_columns": kinks, "condition": _condition(J)}
                history.append(info)
                if callback is not None:
                    callback(info)
                break
            radius *= 0.1
        if not accepted:
            g = J.T @ r
            reason = (f"stalled: no valid trial step lowers the residual (max |r| {np.max(np.abs(r)):.3g}, "
                      f"|J^T r|/(|J| |r|) {np.linalg.norm(g) / max(np.linalg.norm(J, 2) * np.linalg.norm(r), 1e-300):.1e}, "
                      f"trust radius down to {radius:.2e}, Jacobian condition {_condition(J):.3g})")
            return ShootingResult(False, reason, u, r, J, it, evals, history, kinks_total)
    ok = np.max(np.abs(r)) <= tol
    return ShootingResult(bool(ok), f"max |r| {np.max(np.abs(r)):.2e} after {max_iterations} iterations"
                          + ("" if ok else f" (tolerance {tol:g} not reached)"), u, r, J, max_iterations, evals,
                          history, kinks_total)


def _condition(J: np.ndarray) -> float:
    """σ_max/σ_min over the singular values above 1e-10 σ_max (the redundant rows of Eqs. 9–10 and
    an underdetermined set of free parameters make J rank-deficient by construction)."""
    s = np.linalg.svd(J, compute_uv=False)
    if s.size == 0 or not np.isfinite(s).all() or s[0] == 0:
        return math.inf
    s = s[s > 1e-10 * s[0]]
    return float(s[0] / s[-1])


def _jacobian(run, u, r, hv, kink_tol):
    """Central differences in one batch; kinked / invalid columns retried at h/16, else one-sided."""
    n = u.size
    J = np.zeros((r.size, n))
    E = np.eye(n)
    U = np.vstack([u + hv[:, None] * E, u - hv[:, None] * E])
    R, ok = run(U)
    kinks, retry = 0, []
    for j in range(n):
        col = _column(r, R[j], ok[j], R[n + j], ok[n + j], hv[j], kink_tol)
        if col is None:
            retry.append(j)
        else:
            J[:, j] = col
    missing = 0
    if retry:
        hs = hv[retry] / 16.0
        U2 = np.vstack([u + hs[:, None] * E[retry], u - hs[:, None] * E[retry]])
        R2, ok2 = run(U2)
        m = len(retry)
        for k, j in enumerate(retry):
            kinks += 1
            col = _column(r, R2[k], ok2[k], R2[m + k], ok2[m + k], hs[k], kink_tol)
            if col is None:
                # still kinked: the smaller of the one-sided slopes (both valid), else whichever exists
                cands = [(R2[k] - r) / hs[k]] if ok2[k] else []
                cands += [(r - R2[m + k]) / hs[k]] if ok2[m + k] else []
                if not cands:
                    missing += 1
                    continue
                col = min(cands, key=np.linalg.norm)
            J[:, j] = col
    return J, kinks, missing


def _column(r, Rp, okp, Rm, okm, h, kink_tol):
    if okp and okm:
        dp, dm = (Rp - r) / h, (r - Rm) / h
        scale = max(np.linalg.norm(dp), np.linalg.norm(dm), 1e-9)
        if np.linalg.norm(dp - dm) > kink_tol * scale + 1e-6:
            return None
        return 0.5 * (dp + dm)
    return None


# ==============================================================================================
# The PPCLMP stride map
# ==============================================================================================

def _param_value(params: MuscleParams, name: str) -> float:
    fld, keys, *_ = FREE_PARAMETERS[name]
    v = getattr(params, fld)
    if keys is None:
        if v is None:
            raise ModelInputError(f"free parameter {name!r}: {fld} is None in these parameters (nothing to vary)")
        return float(v)
    vals = [float(v.get(k, 0.0)) for k in keys]
    return float(np.mean(vals))


def with_free_values(params: MuscleParams, names: Sequence[str], values: Sequence[float]) -> MuscleParams:
    """`params` with the named lumped parameters (`FREE_PARAMETERS`) set to `values` (both sides)."""
    changes: dict = {}
    for name, val in zip(names, values):
        fld, keys, _, (lo, hi), _ = FREE_PARAMETERS[name]
        if not (lo <= val <= hi):
            raise ModelInputError(f"free parameter {name}={val:g}: outside {lo:g}..{hi:g}")
        if keys is None:
            changes[fld] = float(val)
        else:
            d = dict(changes.get(fld, getattr(params, fld)))
            for k in keys:
                d[k] = float(val)
            changes[fld] = d
    return replace(params, **changes)


def check_free_names(free) -> tuple[str, ...]:
    free = tuple(free or ())
    for name in free:
        if name not in FREE_PARAMETERS:
            raise ModelInputError(f"free parameter {name!r}: expected one of {', '.join(FREE_PARAMETERS)}")
    if len(set(free)) != len(free):
        raise ModelInputError(f"free parameters {free}: a name is repeated")
    if len(free) > 3:
        raise ModelInputError(f"free parameters {free}: at most 3")
    return free


class StrideMap:
    """The residual of the stride map for one subject (see the module docstring), batched on the
    fast engine. u = [θ11, θ21, θ22 (deg), f·θ̇11, f·θ̇21, f·θ̇22 (deg/s), free parameters / scale]."""

    def __init__(self, subject: Subject, params: MuscleParams, free: tuple[str, ...] = (),
                 target_speed_m_s: float | None = None, f: float = DEFAULT_F, equations: str = "derived",
                 rtol: float = 1e-10, atol: float = 1e-12, rows: str = "all"):
        from . import engine
        if rows not in ROWS:
            raise ModelInputError(f"rows={rows!r}: expected one of {ROWS}")
        self._engine = engine
        self.rows = rows
        self.subject, self.params, self.free = subject, params, free
        self.target, self.f, self.equations = target_speed_m_s, f, equations
        self.rtol, self.atol = rtol, atol
        self.pscale = np.array([FREE_PARAMETERS[n][2] for n in free], dtype=float)
        self.knee = bool(params.stance_knee_yield) and equations != "paper"
        self.n_ic = 8 if self.knee else 6
        self._params_cache: dict[tuple, MuscleParams | None] = {}

    @property
    def n_unknowns(self) -> int:
        return self.n_ic + len(self.free)

    def to_u(self, ic_deg, pvals=()) -> np.ndarray:
        """u from 6 (or, with the knee, 8: θ12, θ̇12 appended; 6 pads them with 0) initial conditions."""
        ic = np.asarray(ic_deg, float)
        knee = ([ic[6], self.f * ic[7]] if len(ic) > 6 else [0.0, 0.0]) if self.knee else []
        return np.concatenate([ic[:3], self.f * ic[3:6], knee, np.asarray(pvals, float) / self.pscale if self.free else []])

    def from_u(self, u):
        u = np.asarray(u, float)
        ic = np.concatenate([u[:3], u[3:6] / self.f] + ([[u[6], u[7] / self.f]] if self.knee else []))
        return ic, u[self.n_ic:] * self.pscale

    def params_for(self, pvals) -> MuscleParams | None:
        key = tuple(np.round(np.asarray(pvals, float), 12))
        if key not in self._params_cache:
            try:
                self._params_cache[key] = with_free_values(self.params, self.free, key) if self.free else self.params
            except ModelInputError:
                self._params_cache[key] = None
        return self._params_cache[key]

    def lanes(self, ic_deg, params):
        s = self.subject
        n = len(ic_deg)
        return self._engine.simulate_lanes(np.full(n, s.sex == "male"), s.stature_m, s.mass_kg, ic_deg, params,
                                           equations=self.equations, rtol=self.rtol, atol=self.atol)

    @property
    def n_rows(self) -> int:
        return (12 if self.rows == "all" else self.n_ic) + (self.target is not None)

    def rows_of(self, d_th, d_dth, speed) -> np.ndarray:
        """Residual rows (k, n_rows) from signed θ_s(t4) − θ_s(t0) (k, 6), θ̇_s(t4) − θ̇_s(t0) (k, 6), speed (k,)."""
        f = self.f
        fi, di = list(FREE_IDX), list(KNEE_DEP_IDX if self.knee else DEP_IDX)
        cols = [d_th[:, fi], f * d_dth[:, fi]]
        if self.knee:   # θ12, f·θ̇12 after the six, in u's order (so that DP = I + ∂r_free/∂u)
            cols += [d_th[:, [1]], f * d_dth[:, [1]]]
        if self.rows == "all":
            cols += [d_th[:, di], f * d_dth[:, di]]
        if self.target is not None:
            cols.append(((np.asarray(speed, float) - self.target) / SPEED_SCALE_M_S).reshape(-1, 1))
        return np.hstack(cols)

    def residual_rows(self, lanes) -> np.ndarray:
        return self.rows_of(lanes.theta_end_deg - lanes.theta0_deg, lanes.dtheta_end_deg_s - lanes.dtheta0_deg_s,
                            lanes.speed_m_s)

    def __call__(self, U):
        U = np.atleast_2d(np.asarray(U, float))
        k = len(U)
        m = self.n_rows
        R = np.full((k, m), np.nan)
        ok = np.zeros(k, bool)
        groups: dict[tuple, list[int]] = {}
        for i in range(k):
            groups.setdefault(tuple(np.round(U[i, self.n_ic:] * self.pscale, 12)) if self.free else (), []).append(i)
        for key, rows in groups.items():
            params = self.params_for(key) if self.free else self.params
            if params is None:
                continue
            ic = np.array([self.from_u(U[i])[0] for i in rows])
            if not np.isfinite(ic).all():
                continue
            lanes = self.lanes(ic, params)
            R[rows] = self.residual_rows(lanes)
            ok[rows] = lanes.valid
        return R, ok


# ==============================================================================================
# Public API
# ==============================================================================================

@dataclass
class PeriodicGait:
    """Result of `find_periodic_gait`. Angles deg, rates deg/s; residuals, E and `cycle` from the
    readable path (`simulate_cycle`) at the answer."""

    converged: bool
    reason: str
    ic: InitialConditions | None
    params: MuscleParams
    free: dict
    target_speed_m_s: float | None
    residual_theta_deg: float
    residual_dtheta_deg_s: float
    E: float
    floquet_multipliers: np.ndarray  # complex eigenvalues of DP at the answer
    jacobian_condition: float  # cond(DP − I) of the stride map at the answer
    evaluations: int
    iterations: int
    seconds: float
    cycle: GaitCycle | None
    f: float = DEFAULT_F
    seed_ic: InitialConditions | None = None
    search_residual_max: float = math.nan  # max |r| as the engine computed it at the answer
    rows: str = "all"
    blocked_by: str | None = None  # if not converged: the verdicts along the Gauss–Newton step (see _probe_newton_step)
    history: list = field(default_factory=list)
    starts: list = field(default_factory=list)

    @property
    def residual_components(self) -> dict:
        """Signed θ_s(t4) − θ_s(t0) (deg) and θ̇_s(t4) − θ̇_s(t0) (deg/s) by name, readable path."""
        if self.cycle is None or not self.cycle.valid:
            return {}
        d_th = self.cycle.theta[-1] - self.cycle.theta[0]
        d_dth = self.cycle.dtheta[-1] - self.cycle.dtheta0_deg_s
        return {**{n: float(v) for n, v in zip(STATE_NAMES, d_th)}, **{n: float(v) for n, v in zip(RATE_NAMES, d_dth)}}

    def free_residuals(self) -> tuple[float, float]:
        """max |ε| over the six free components only (θ11, θ21, θ22 deg; their rates deg/s)."""
        rc = self.residual_components
        if not rc:
            return math.nan, math.nan
        return (max(abs(rc[n]) for n in ("theta11", "theta21", "theta22")),
                max(abs(rc[n]) for n in ("dtheta11", "dtheta21", "dtheta22")))

    def stalled_components(self, tol_theta_deg: float = 0.01, tol_dtheta_deg_s: float = 0.1) -> list[str]:
        """Names of the Eq. 9–10 components above the tolerances (largest first, in units of the tolerance)."""
        rc = self.residual_components
        over = [(abs(v) / (tol_dtheta_deg_s if k.startswith("d") else tol_theta_deg), k) for k, v in rc.items()]
        return [k for q, k in sorted(over, reverse=True) if q > 1.0]

    @property
    def stable(self) -> bool:
        return bool(np.all(np.abs(self.floquet_multipliers) < 1.0)) if self.floquet_multipliers.size else False

    def summary(self) -> dict:
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 6)
        fm = self.floquet_multipliers
        order = np.argsort(-np.abs(fm)) if fm.size else []
        return {
            "converged": self.converged, "reason": self.reason,
            "ic": None if self.ic is None else {n: num(v) for n, v in zip(
                IC_NAMES + (KNEE_IC_NAMES if self.params.stance_knee_yield else ()), self.ic.as_array8())},
            "residual_theta_deg": num(self.residual_theta_deg), "residual_dtheta_deg_s": num(self.residual_dtheta_deg_s),
            "E": num(self.E), "f": self.f,
            "floquet_multipliers": [num(abs(fm[i])) for i in order],
            "floquet_multipliers_complex": [[num(fm[i].real), num(fm[i].imag)] for i in order],
            "stable": self.stable, "jacobian_condition": num(self.jacobian_condition),
            "free": {k: num(v) for k, v in self.free.items()},
            "target_speed_m_s": num(self.target_speed_m_s) if self.target_speed_m_s is not None else None,
            "speed_m_s": None if self.cycle is None else num(self.cycle.speed_m_s),
            "evaluations": self.evaluations, "iterations": self.iterations, "seconds": round(self.seconds, 3),
            "seed_ic": None if self.seed_ic is None else {n: num(v) for n, v in zip(IC_NAMES, self.seed_ic.as_array())},
            "search_residual_max": num(self.search_residual_max),
            "residual_components": {k: num(v) for k, v in self.residual_components.items()},
            "residual_free_theta_deg": num(self.free_residuals()[0]),
            "residual_free_dtheta_deg_s": num(self.free_residuals()[1]),
            "stalled_components": self.stalled_components(), "rows": self.rows, "blocked_by": self.blocked_by,
            "starts": self.starts,
            "cycle": None if self.cycle is None else self.cycle.summary(f=self.f),
        }


def cycle_residuals(cycle: GaitCycle) -> tuple[float, float]:
    """max |ε_θ| (deg) and max |ε_θ̇| (deg/s) of Eqs. 9–10 for a cycle (NaN if invalid)."""
    if not cycle.valid:
        return math.nan, math.nan
    return float(np.max(cycle.error_theta)), float(np.max(cycle.error_dtheta))


def free_ic_at_end(cycle: GaitCycle, knee: bool = False) -> np.ndarray:
    """The six free initial conditions (IC_NAMES order) at the cycle's last right toe-off t4, and
    with ``knee`` the front knee θ12, θ̇12 there (`KNEE_IC_NAMES`)."""
    th, dth = cycle.theta[-1], cycle.dtheta[-1]
    x = [th[0], th[3], th[4], dth[0], dth[3], dth[4]]
    return np.array(x + [th[1], dth[1]] if knee else x)


def repeat_strides(subject: Subject, ic: InitialConditions, params: MuscleParams | None = None, n: int = 5,
                   equations: str = "derived") -> tuple[list[GaitCycle], np.ndarray]:
    """n consecutive strides by the readable path, each starting at the previous one's t4 (its six
    free values; Eq. 11 closes the trailing foot); returns the cycles and the largest angle
    deviation |θ_s(t4) − θ_s*(t0)| (deg) of each stride from the first one's θ_s(t0)."""
    cycles, dev = [], []
    params = MuscleParams() if params is None else params
    knee = bool(params.stance_knee_yield) and equations != "paper"
    x = ic.as_array8() if knee else ic.as_array()
    ref = None
    for _ in range(n):
        cyc = simulate_cycle(subject, InitialConditions.from_array(x), params=params, equations=equations)
        cycles.append(cyc)
        if not cyc.valid:
            dev.append(math.inf)
            break
        if ref is None:
            ref = cyc.theta[0].copy()
        dev.append(float(np.max(np.abs(cyc.theta[-1] - ref))))
        x = free_ic_at_end(cyc, knee)
    return cycles, np.array(dev)


def _seeds(smap: StrideMap, params: MuscleParams, k: int, f: float) -> list[np.ndarray]:
    """The k valid initial conditions of Table 1's grid with the smallest E, and the walking default."""
    from .grid import paper_ic_grid
    grid = paper_ic_grid()
    lanes = smap._engine.simulate_lanes(np.full(len(grid), smap.subject.sex == "male"), smap.subject.stature_m,
                                        smap.subject.mass_kg, grid, params, equations=smap.equations)
    E = lanes.global_error(f)
    ok = lanes.valid & np.isfinite(E)
    order = np.flatnonzero(ok)[np.argsort(E[ok], kind="stable")]
    seeds = [grid[i] for i in order[:k]]
    if smap.knee:   # the walking default (the male fixed point, its own front knee) first, then the grid's
        # lanes, which ran with the front knee straight (Eq. 12)
        return [np.concatenate([WALKING_IC_DEG, WALKING_KNEE_IC_DEG])] + [np.concatenate([s, [0.0, 0.0]]) for s in seeds]
    return seeds + [np.array(WALKING_IC_DEG, float)]


def _reference_rows(smap: StrideMap, u) -> tuple[np.ndarray | None, GaitCycle]:
    """The residual rows of `StrideMap` computed by the readable path `simulate_cycle`."""
    ic_deg, pvals = smap.from_u(u)
    params = smap.params_for(pvals) if smap.free else smap.params
    if params is None:
        raise ModelInputError("free parameters outside their bounds")
    cyc = simulate_cycle(smap.subject, InitialConditions.from_array(ic_deg), params=params, equations=smap.equations)
    if not cyc.valid:
        return None, cyc
    d_th = cyc.theta[-1] - cyc.theta[0]
    d_dth = cyc.dtheta[-1] - cyc.dtheta0_deg_s
    return smap.rows_of(d_th[None, :], d_dth[None, :], [cyc.speed_m_s])[0], cyc


def _polish(smap: StrideMap, u, J, steps: int):
    """Newton steps on the readable path's residual with the engine's Jacobian J (kept while each
    step lowers ‖r‖). Returns (u, its simulate_cycle GaitCycle, cycles simulated)."""
    r, cyc = _reference_rows(smap, u)
    n = 1
    for _ in range(steps):
        if r is None or J is None:
            break
        s = -np.linalg.lstsq(J, r, rcond=None)[0]
        r2, cyc2 = _reference_rows(smap, u + s)
        n += 1
        if r2 is None or np.linalg.norm(r2) >= np.linalg.norm(r):
            break
        u, r, cyc = u + s, r2, cyc2
    return u, cyc, n


def _check_periodic_inputs(subject, params, free, target_speed_m_s, equations):
    """`find_periodic_gait`'s argument checks: (params, free names), DEFAULT_SPEED_FREE with a target speed."""
    if not isinstance(subject, Subject):
        raise ModelInputError(f"subject: expected model.Subject, got {type(subject).__name__}")
    params = MuscleParams() if params is None else params
    if not isinstance(params, MuscleParams):
        raise ModelInputError(f"params: expected model.MuscleParams, got {type(params).__name__}")
    free = check_free_names(free)
    if target_speed_m_s is not None:
        if not (math.isfinite(target_speed_m_s) and 0.1 <= target_speed_m_s <= 3.0):
            raise ModelInputError(f"target_speed_m_s={target_speed_m_s}: expected 0.1..3 m/s")
        if not free:
            free = DEFAULT_SPEED_FREE
    if equations not in ("derived", "paper"):
        raise ModelInputError(f"equations={equations!r}: expected 'derived' or 'paper'")
    return params, free


def _seed_of(smap: StrideMap, seed_ic) -> np.ndarray:
    """A user's seed (InitialConditions or 6 / 8 values) as the stride map's initial-condition vector."""
    seed = ((seed_ic.as_array8() if smap.knee else seed_ic.as_array()) if isinstance(seed_ic, InitialConditions)
            else np.asarray(seed_ic, float).ravel())
    if seed.shape == (6,) and smap.knee:
        seed = np.concatenate([seed, WALKING_KNEE_IC_DEG])
    if seed.shape != (smap.n_ic,) or not np.isfinite(seed).all():
        raise ModelInputError(f"seed_ic: expected 6 finite values {IC_NAMES}" + (f" (or 8 with {KNEE_IC_NAMES})" if smap.knee else ""))
    return seed


def _shoot_from_starts(smap: StrideMap, seeds, p0, h, search_tol, max_iterations, say):
    """Gauss–Newton shooting from each seed in turn until one converges: (the best result by |r|, its
    seed, the cycles simulated, one log entry per start)."""
    evaluations = 0
    best: tuple | None = None
    start_log = []
    for k, seed in enumerate(seeds):
        say(f"start {k + 1}/{len(seeds)} from " + ", ".join(f"{n} {v:g}" for n, v in zip(IC_NAMES, seed)))

        def cb(info, k=k):
            say(f"  iteration {info['iteration']}: max |r| {info['residual_max']:.3e} (|r| {info['residual_norm']:.3e}), "
                f"step {info['step']} |s| {info['step_norm']:.2e}, {info['valid_trials']}/{info['trials']} trials valid, "
                f"cond(J) {info['condition']:.2e}, {info['kinked_columns']} kinked columns, {info['evaluations']} cycles")
        res = gauss_newton_shooting(smap, smap.to_u(seed, p0), h=h, tol=search_tol, max_iterations=max_iterations,
                                    callback=cb)
        evaluations += res.evaluations
        say(f"  -> {'converged' if res.converged else 'not converged'}: {res.reason}")
        start_log.append({"seed_ic": list(map(float, seed)), "converged": res.converged, "reason": res.reason,
                          "residual_max": float(np.max(np.abs(res.r))), "evaluations": res.evaluations})
        norm = np.linalg.norm(res.r) if np.all(np.isfinite(res.r)) else np.inf  # an invalid start's r is NaN
        if best is None or norm < best[2]:
            best = (res, seed, norm)
        if res.converged:
            break
    res, seed, _ = best
    return res, seed, evaluations, start_log


def _periodic_reason(converged, res, cycle, rt, rd, speed_ok, tol_theta_deg, tol_dtheta_deg_s, search_tol,
                     target_speed_m_s) -> str:
    """The `PeriodicGait.reason` line: the shooting's verdict and the readable path's check."""
    if converged and res.converged:
        return f"periodic: {res.reason}; verified by simulate_cycle"
    if converged:
        return (f"periodic within tolerance on simulate_cycle (max |eps_theta| {rt:.2g} <= {tol_theta_deg:g} deg, "
                f"max |eps_dtheta| {rd:.2g} <= {tol_dtheta_deg_s:g} deg/s), though the shooting did not reach "
                f"{search_tol:g}: {res.reason}")
    if not cycle.valid:
        return f"{res.reason}; the answer is not a valid cycle on the readable path ({cycle.reason})"
    return (f"{res.reason}; readable path: max |eps_theta| {rt:.3g} deg, max |eps_dtheta| {rd:.3g} deg/s"
            + ("" if speed_ok else f", speed {cycle.speed_m_s:.4f} vs target {target_speed_m_s:.4f} m/s"))


def find_periodic_gait(subject: Subject, params: MuscleParams | None = None, seed_ic=None, free: Sequence[str] = (),
                       target_speed_m_s: float | None = None, *, f: float = DEFAULT_F, equations: str = "derived",
                       tol_theta_deg: float = 0.01, tol_dtheta_deg_s: float = 0.1, search_tol: float = 1e-6,
                       max_iterations: int = 40, starts: int = 3, h: float = 1e-4, polish_steps: int = 3,
                       rows: str = "all", progress: Callable[[str], None] | None = None) -> PeriodicGait:
    """The initial conditions at right toe-off (and optionally 1–3 lumped parameters, `free`, names
    of `FREE_PARAMETERS`) of a periodic PPCLMP gait: θ_s(t4) = θ_s(t0), θ̇_s(t4) = θ̇_s(t0)
    (Eqs. 9–10), optionally at `target_speed_m_s` (which frees `DEFAULT_SPEED_FREE` if `free` is
    empty). See the module docstring for the method.

    seed_ic: the start (InitialConditions or 6 values, deg, deg/s); default: the `starts` valid
    points of Table 1's grid with the smallest E (Eq. 17), then `WALKING_IC_DEG`, tried in turn
    until one converges. search_tol: max |r| the shooting must reach on the engine; the answer is
    `converged` when the readable path's max |ε_θ| ≤ tol_theta_deg and max |ε_θ̇| ≤
    tol_dtheta_deg_s (and the speed within 0.005 m/s of a target). polish_steps: after the engine
    has converged, up to this many Newton steps on the readable path's own residual (with the
    engine's Jacobian), so that the answer is a fixed point of `simulate_cycle` to its tolerance,
    not only of the engine (matters where a multiplier is large: the error grows by |λ| a stride).
    rows: "all" (default) drives all twelve components of Eqs. 9–10 to zero (least squares when
    θ23, θ̇23 cannot follow the free six), "free" only the six free ones (a square Newton system;
    the reported residuals are still all twelve).
    progress: called with one line
    per iteration (the CLI prints them on stderr).
    """
    t_start = time.perf_counter()
    params, free = _check_periodic_inputs(subject, params, free, target_speed_m_s, equations)
    p0 = [_param_value(params, n) for n in free]
    smap = StrideMap(subject, params, free, target_speed_m_s, f, equations, rows=rows)
    seeds = _seeds(smap, params, starts, f) if seed_ic is None else [_seed_of(smap, seed_ic)]
    say = progress or (lambda line: None)
    res, seed, evaluations, start_log = _shoot_from_starts(smap, seeds, p0, h, search_tol, max_iterations, say)
    evaluations += 0 if seed_ic is not None else 19440
    u, cycle, n_polish = _polish(smap, res.u, res.jacobian, polish_steps if res.converged else 0)
    evaluations += n_polish
    if n_polish > 1:
        say(f"  polished on the readable path: {n_polish - 1} Newton step(s) with the engine's Jacobian")
    ic_deg, pvals = smap.from_u(u)
    final_params = with_free_values(params, free, pvals) if free else params
    ic = InitialConditions.from_array(ic_deg)
    # Floquet multipliers: DP = I + ∂r_free/∂x (same units in and out), at the answer.
    fm = np.array([], complex)
    cond = math.nan
    if res.jacobian is not None:
        J = res.jacobian
        n = smap.n_ic
        fm = np.linalg.eigvals(np.eye(n) + J[:n, :n])
        cond = float(np.linalg.cond(J[:n, :n]))  # cond(DP − I): how well the six ICs determine the fixed point
    rt, rd = cycle_residuals(cycle)
    E = cycle.global_error(f) if cycle.valid else math.nan
    speed_ok = target_speed_m_s is None or (cycle.valid and abs(cycle.speed_m_s - target_speed_m_s) <= 0.005)
    converged = bool(cycle.valid and rt <= tol_theta_deg and rd <= tol_dtheta_deg_s and speed_ok)
    reason = _periodic_reason(converged, res, cycle, rt, rd, speed_ok, tol_theta_deg, tol_dtheta_deg_s, search_tol,
                              target_speed_m_s)
    out = PeriodicGait(
        converged=converged, reason=reason, ic=ic, params=final_params,
        free={n: float(v) for n, v in zip(free, pvals)}, target_speed_m_s=target_speed_m_s,
        residual_theta_deg=rt, residual_dtheta_deg_s=rd, E=E, floquet_multipliers=fm, jacobian_condition=cond,
        evaluations=evaluations, iterations=sum(1 for _ in res.history), seconds=time.perf_counter() - t_start,
        cycle=cycle, f=f, seed_ic=InitialConditions.from_array(seed), search_residual_max=float(np.max(np.abs(res.r))),
        rows=rows,
        history=res.history, starts=start_log)
    stalled = out.stalled_components(tol_theta_deg, tol_dtheta_deg_s)
    if stalled:
        out.reason += "; above tolerance: " + ", ".join(stalled)
    if not res.converged and res.jacobian is not None:
        out.blocked_by = _probe_newton_step(smap, res.u, res.r, res.jacobian)
        evaluations += 4
        out.evaluations = evaluations
        if out.blocked_by:
            out.reason += f"; the Gauss-Newton step toward the fixed point is {out.blocked_by}"
    return out


def _probe_newton_step(smap: StrideMap, u, r, J) -> str | None:
    """Why the solver could not go on: the verdicts of the engine along the full Gauss–Newton step
    from u (fractions 1e-5, 1e-3, 0.1, 1), e.g. "toe_stub at every fraction" when the fixed point
    the linear model points to is not a valid gait; None if every point is valid."""
    s = -np.linalg.lstsq(J, r, rcond=None)[0]
    fr = (1e-5, 1e-3, 0.1, 1.0)
    reasons = []
    for t in fr:
        ic, pv = smap.from_u(u + t * s)
        params = smap.params_for(pv) if smap.free else smap.params
        if params is None:
            reasons.append("outside the parameter bounds")
            continue
        lane = smap.lanes(ic[None, :], params)
        reasons.append(lane.reason_names()[0] or "valid")
    if all(x == "valid" for x in reasons):
        return None
    if len(set(reasons)) == 1:
        return f"{reasons[0]} at every fraction {fr} of it"
    return "; ".join(f"{t:g}: {x}" for t, x in zip(fr, reasons))


__all__ = ["find_periodic_gait", "PeriodicGait", "gauss_newton_shooting", "ShootingResult", "StrideMap",
           "FREE_PARAMETERS", "DEFAULT_SPEED_FREE", "repeat_strides", "cycle_residuals", "free_ic_at_end",
           "with_free_values", "check_free_names"]
