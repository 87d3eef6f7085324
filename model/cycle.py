"""One PPCLMP gait cycle (Fig. 1b, Fig. 2): right toe-off → right toe-off.

Phase sequence, each integrated with `scipy.integrate.solve_ivp` (DOP853) and ended by root-finding
on event functions (heel strike, toe-off, knee and ankle locks, failures):

    t0 right TO ─ left SS + right SW ─ t1 right HS ─ DS (right in front) ─ t2 left TO
       ─ right SS + left SW ─ t3 left HS ─ DS (right behind) ─ t4 right TO

The state vectors θ_s, θ̇_s (Eqs. 7–8) are carried across phases: angles continuously; at heel
strike the velocities jump to the closed chain's admissible ones (a plastic impact, documented in
docs/equations.md), at a knee lock likewise; at toe-off everything is continuous.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .anthropometry import Subject
from .errors import ModelInputError
from .initial import toe_off_state
from . import kernels as K
from .transitions import (EV_ANKLE, EV_DS_KNEE, EV_DS_REVERSE, EV_DS_UNLOCK, EV_FK_LOCK, EV_FK_UNLOCK,  # noqa: F401
                          EV_FRONT_FLAT, EV_HEEL, EV_HEEL_DOWN, EV_HEEL_OFF, EV_PUSH_END, EV_SK_LOCK, EV_SK_UNLOCK,
                          EV_SS_HEEL_OFF, EV_SS_KNEE, EV_SS_REVERSE, EV_SS_UNLOCK, EV_TOE, EV_TOE_CLEAR, EV_UNLOAD,
                          GO_ON, GROUND_EPS_M,
                          HEEL_DOWN_EPS_RAD, MAX_EV, NX, PHASE_END, R_FRONT_REVERSED, R_LANDED_BEHIND, R_ROCKER,
                          R_SINGULAR, R_TOE_STUB, REASON_CODES, REASONS, SK_FREE, SK_OFF, X_ANKLE_LOCKED, X_ANKLE_MODE,
                          X_AX, X_AY, X_FOOT_FLAT, X_KNEE, X_KNEE_LOCKED, X_PAPER, X_PUSH, X_PUSH_END, X_ROCKER_C,
                          X_HO, X_HO_S0, X_ROCKER_K, X_SIDE, X_SK, X_TX, X_TY, ds_active_events, ds_effect, ds_start,
                          heel_off_armed, heel_strike_effect, ss_active_events, ss_effect, ss_start, toe_off_effect)
from .params import MuscleParams
from .phases import DoubleStance, StanceSwing, _body_arrays, foot_points
from .state import InitialConditions

SIDE_NAME = {1: "left", 2: "right"}
RTOL, ATOL = 1e-10, 1e-12
SWING_MAX_STEP_S = 2e-3  # the reference's largest step in single stance + swing (grazing toe-stubs)
# Every transition tolerance (KNEE_EPS, GROUND_EPS_M, HEEL_RATE_EPS, ...) is in model.transitions.

DEFAULT_F = 0.1  # Eq. 17's weight of the rate error: f < 1 weights posture over speed (§3.1)


def global_error(eps_theta_deg, eps_dtheta_deg_s, f: float = DEFAULT_F):
    """E = ‖ε_θ‖ + f‖ε_θ̇‖ (Eq. 17) from the error vectors of Eqs. 9–10 (deg, deg/s), over the last
    axis: one cycle's (6,) vectors give a float, (n, 6) rows an (n,) array. NaN stays NaN (an invalid
    cycle has no E). The one definition GaitCycle, BatchResult and the optimiser use."""
    e = (np.linalg.norm(np.asarray(eps_theta_deg, dtype=float), axis=-1)
         + f * np.linalg.norm(np.asarray(eps_dtheta_deg_s, dtype=float), axis=-1))
    return float(e) if np.ndim(e) == 0 else e


# REASONS (the machine-readable reasons a cycle is not a valid gait) is model.transitions'.


@dataclass(frozen=True)
class GaitEvent:
    name: str  # heel_strike, toe_off, knee_lock, knee_unlock, ankle_lock, heel_off, foot_flat, stance_knee_lock, stance_knee_unlock
    side: str  # left / right
    t_s: float


@dataclass
class GaitCycle:
    """Result of `simulate_cycle` (angles in deg, rates deg/s, accelerations deg/s², Eq. 7 order)."""

    valid: bool
    reason: str | None
    detail: str | None
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    hip_xy_m: np.ndarray
    phase: np.ndarray
    events: list[GaitEvent]
    theta0_deg: np.ndarray | None  # the toe-off state θ_s(t0) of Eqs. 11–16 (deg), None if it could not be built
    dtheta0_deg_s: np.ndarray | None  # its θ̇_s(t0) (deg/s)
    step_lengths_m: list[float] = field(default_factory=list)
    discontinuities: dict[str, float] = field(default_factory=dict)
    equations: str = "derived"
    toe_force_n: np.ndarray | None = None  # trailing foot's normal ground reaction (N) in double stance, NaN elsewhere

    def _event_time(self, name: str, side: str, nth: int = 0) -> float:
        times = [e.t_s for e in self.events if e.name == name and e.side == side]
        return times[nth] if len(times) > nth else math.nan

    @property
    def error_theta(self) -> np.ndarray:
        """ε_θ = |θ_s(t0) − θ_s(t4)| (Eq. 9), deg; NaN unless the cycle completed."""
        if not self.valid:
            return np.full(6, np.nan)
        return np.abs(self.theta[0] - self.theta[-1])

    @property
    def error_dtheta(self) -> np.ndarray:
        """ε_θ̇ = |θ̇_s(t0) − θ̇_s(t4)| (Eq. 10), deg/s. θ̇_s(t0) is the toe-off state of Eqs. 11–16
        (its θ̇23 rolls the trailing foot over its toe; the recorded swing starts with the ankle at rest)."""
        if not self.valid:
            return np.full(6, np.nan)
        return np.abs(self.dtheta0_deg_s - self.dtheta[-1])

    def global_error(self, f: float = DEFAULT_F) -> float:
        """E = ‖ε_θ‖ + f‖ε_θ̇‖ (Eq. 17, `global_error`); f < 1 weights posture over speed (§3.1)."""
        return global_error(self.error_theta, self.error_dtheta, f)

    @property
    def swing_time_s(self) -> float:
        return self._event_time("heel_strike", "right") - self._event_time("toe_off", "right", 0)

    @property
    def stance_time_s(self) -> float:
        return self._event_time("toe_off", "right", 1) - self._event_time("heel_strike", "right")

    @property
    def cycle_time_s(self) -> float:
        return self._event_time("toe_off", "right", 1) - self._event_time("toe_off", "right", 0)

    @property
    def step_length_m(self) -> float:
        return float(np.mean(self.step_lengths_m)) if len(self.step_lengths_m) == 2 else math.nan

    @property
    def speed_m_s(self) -> float:
        if not self.valid:
            return math.nan
        return float((self.hip_xy_m[-1, 0] - self.hip_xy_m[0, 0]) / self.cycle_time_s)

    def _swing_mask(self, side: str) -> np.ndarray:
        return np.array([p.endswith(f"{side} swing") for p in self.phase], dtype=bool)

    @property
    def swing_shank_peak_deg_s(self) -> float:
        """The fastest swing shank, max |θ̇_i1 − θ̇_i2| over both swings, deg/s (Winter: ≈ 350 °/s)."""
        peaks = []
        for side, col in (("left", 0), ("right", 3)):
            m = self._swing_mask(side)
            if m.any():
                peaks.append(float(np.abs(self.dtheta[m, col] - self.dtheta[m, col + 1]).max()))
        return max(peaks) if peaks else math.nan

    @property
    def swing_knee_peak_deg(self) -> float:
        """The largest swing-knee flexion over both swings, deg (Winter: about 65°)."""
        peaks = [float(self.theta[m, col].max()) for side, col in (("left", 1), ("right", 4))
                 if (m := self._swing_mask(side)).any()]
        return max(peaks) if peaks else math.nan

    def shank_rate_before_hs_deg_s(self, lead_s: float = 0.025) -> np.ndarray:
        """The swing shank's rate θ̇_i1 − θ̇_i2 `lead_s` before (right, left) heel strike, deg/s."""
        out = np.full(2, np.nan)
        for k, (side, col) in enumerate((("right", 3), ("left", 0))):
            t_hs = self._event_time("heel_strike", side)
            m = self._swing_mask(side)
            if np.isfinite(t_hs) and m.any():
                tt, rate = self.t[m], self.dtheta[m, col] - self.dtheta[m, col + 1]
                if tt[0] <= t_hs - lead_s:
                    out[k] = float(np.interp(t_hs - lead_s, tt, rate))
        return out

    @property
    def terminal_swing_shank_ratio(self) -> np.ndarray:
        """|shank rate 25 ms before heel strike| / that swing's peak |shank rate|, (right, left)
        (issue 9: under 1/2; the Dorschky stride: about 1/3)."""
        out = np.full(2, np.nan)
        rates = self.shank_rate_before_hs_deg_s()
        for k, (side, col) in enumerate((("right", 3), ("left", 0))):
            m = self._swing_mask(side)
            if m.any() and np.isfinite(rates[k]):
                out[k] = abs(rates[k]) / float(np.abs(self.dtheta[m, col] - self.dtheta[m, col + 1]).max())
        return out

    @property
    def thigh_rate_at_hs_deg_s(self) -> np.ndarray:
        """The swing thigh's rate θ̇_i1 just before (right, left) heel strike, deg/s; positive: the
        thigh still moving forward (Winter: about 0)."""
        out = np.full(2, np.nan)
        for k, (side, col) in enumerate((("right", 3), ("left", 0))):
            t_hs = self._event_time("heel_strike", side)
            idx = np.flatnonzero(np.isclose(self.t, t_hs, rtol=0, atol=1e-12) & self._swing_mask(side))
            if len(idx):
                out[k] = self.dtheta[idx[0], col]
        return out

    @property
    def double_stance_s(self) -> np.ndarray:
        """Durations (s) of the two double stances: right heel strike → left toe-off, left heel
        strike → right toe-off (NaN where not reached; 0 where the trailing foot was released)."""
        return np.array([self._event_time("toe_off", "left") - self._event_time("heel_strike", "right"),
                         self._event_time("toe_off", "right", 1) - self._event_time("heel_strike", "left")])

    @property
    def double_stance_pct(self) -> np.ndarray:
        """The two double stances as % of the cycle (Winter: about 10–12 % each)."""
        return 100.0 * self.double_stance_s / self.cycle_time_s

    @property
    def contralateral_toe_off_pct(self) -> np.ndarray:
        """The other foot's toe-off after each heel strike (right, left), % of the cycle after that
        heel strike (normal: about 10–12 %). In this model a double stance ends with the other foot's
        toe-off, so these equal `double_stance_pct`; they are listed under the clinical name."""
        return self.double_stance_pct

    @property
    def toe_off_pct(self) -> float:
        """The right toe-off, % of the cycle after the right heel strike (stance / cycle; Winter ~60 %)."""
        return 100.0 * self.stance_time_s / self.cycle_time_s

    def _at_event(self, name: str, side: str, nth: int, col: int) -> float:
        t_e = self._event_time(name, side, nth)
        if not np.isfinite(t_e):
            return math.nan
        idx = np.flatnonzero(np.isclose(self.t, t_e, rtol=0, atol=1e-12))
        return float(self.theta[idx[0], col]) if len(idx) else math.nan

    @property
    def toe_off_knee_deg(self) -> np.ndarray:
        """The trailing knee's flexion θ_i2 at each toe-off in the cycle: (left at t2, right at t4), deg
        (Winter: about 35–40°)."""
        return np.array([self._at_event("toe_off", "left", 0, 1), self._at_event("toe_off", "right", 1, 4)])

    @property
    def toe_off_ankle_deg(self) -> np.ndarray:
        """The trailing ankle θ_i3 at each toe-off: (left at t2, right at t4), deg (dorsiflexion +;
        Winter: about −15°)."""
        return np.array([self._at_event("toe_off", "left", 0, 2), self._at_event("toe_off", "right", 1, 5)])

    @property
    def toe_force_min_n(self) -> np.ndarray:
        """The smallest normal force (N) of the ground on the trailing foot in each double stance
        (right in front, left in front), from the output samples; NaN where that stance did not last."""
        out = np.full(2, np.nan)
        if self.toe_force_n is None:
            return out
        for k, side in enumerate(("right", "left")):
            m = np.array([p == f"double stance, {side} in front" for p in self.phase], dtype=bool) & np.isfinite(self.toe_force_n)
            if m.any():
                out[k] = float(self.toe_force_n[m].min())
        return out

    def summary(self, f: float = DEFAULT_F) -> dict:
        """The JSON-able result of `ppclmp simulate --json`."""
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 6)
        return {
            "valid": self.valid, "reason": self.reason, "detail": self.detail, "equations": self.equations,
            "speed_m_s": num(self.speed_m_s), "step_length_m": num(self.step_length_m),
            "step_lengths_m": [num(s) for s in self.step_lengths_m],
            "swing_time_s": num(self.swing_time_s), "stance_time_s": num(self.stance_time_s),
            "cycle_time_s": num(self.cycle_time_s),
            "error_theta_deg": [num(v) for v in self.error_theta],
            "error_dtheta_deg_s": [num(v) for v in self.error_dtheta],
            "global_error": num(self.global_error(f)), "f": f,
            "swing_shank_peak_deg_s": num(self.swing_shank_peak_deg_s),
            "thigh_rate_at_hs_deg_s": [num(v) for v in self.thigh_rate_at_hs_deg_s],
            "double_stance_s": [num(v) for v in self.double_stance_s],
            "double_stance_pct": [num(v) for v in self.double_stance_pct],
            "contralateral_toe_off_pct": [num(v) for v in self.contralateral_toe_off_pct],
            "toe_off_pct": num(self.toe_off_pct),
            "toe_off_knee_deg": [num(v) for v in self.toe_off_knee_deg],
            "toe_off_ankle_deg": [num(v) for v in self.toe_off_ankle_deg],
            "toe_force_min_n": [num(v) for v in self.toe_force_min_n],
            "swing_knee_peak_deg": num(self.swing_knee_peak_deg),
            "shank_rate_25ms_before_hs_deg_s": [num(v) for v in self.shank_rate_before_hs_deg_s()],
            "terminal_swing_shank_ratio": [num(v) for v in self.terminal_swing_shank_ratio],
            "theta0_deg": None if self.theta0_deg is None else [num(v) for v in self.theta0_deg],
            "dtheta0_deg_s": None if self.dtheta0_deg_s is None else [num(v) for v in self.dtheta0_deg_s],
            "events": [{"name": e.name, "side": e.side, "t_s": num(e.t_s)} for e in self.events],
            "acceleration_jumps_deg_s2": {k: num(v) for k, v in self.discontinuities.items()},
        }


class _Failure(Exception):
    def __init__(self, code: str, detail: str | None = None):
        super().__init__(code)
        self.code, self.detail = code, detail or REASONS[code]


def _event(fun, direction: float, terminal: bool = True):
    fun.direction, fun.terminal = direction, terminal
    return fun


class _Recorder:
    """Collects samples of θ, θ̇, θ̈ and the hip across phases on a common output grid."""

    def __init__(self, dt: float):
        self.dt = dt
        self.t, self.th, self.dth, self.ddth, self.hip, self.phase = [], [], [], [], [], []
        self.toe_force = []

    def add(self, sol, t_end, system, phase_name, hip_of):
        t0 = sol.t[0]
        grid = np.arange(math.ceil(t0 / self.dt - 1e-9) * self.dt, t_end, self.dt)
        ts = np.unique(np.concatenate([[t0], grid[grid > t0], [t_end]]))
        for t in ts:
            y = sol.sol(t) if sol.sol is not None else sol.y[:, -1]
            self.append(t, y, system, phase_name, hip_of)

    def append(self, t, y, system, phase_name, hip_of):
        th, dth = system.joint_angles(y)
        f = system.rhs(t, y)
        n = len(y) // 2
        _, ddth = system.joint_angles(np.concatenate([f[:n], f[n:]]))
        self.t.append(t)
        self.th.append(th)
        self.dth.append(dth)
        self.ddth.append(ddth)
        self.hip.append(hip_of(y))
        self.phase.append(phase_name)
        self.toe_force.append(system.toe_force_y(y) if isinstance(system, DoubleStance) else math.nan)


def _integrate(system, y0, t0, t_limit, events, max_step=np.inf):
    try:
        return solve_ivp(system.rhs, (t0, t_limit), y0, method="DOP853", rtol=RTOL, atol=ATOL,
                         events=events, dense_output=True, max_step=max_step)
    except np.linalg.LinAlgError:
        raise _Failure("chain_singular") from None


def _first_event(sol, codes):
    """(event code, t, y) of the earliest terminal event, or None; y a fresh copy."""
    best = None
    for code, te, ye in zip(codes, sol.t_events, sol.y_events):
        if len(te) and (best is None or te[0] < best[1]):
            best = (code, float(te[0]), np.array(ye[0], dtype=float))
    return best


def yielding_knee(params: MuscleParams, equations: str) -> bool:
    """Is the stance knee a degree of freedom (the yielding knee; never with the printed equations)?"""
    return bool(params.stance_knee_yield) and equations != "paper"


class _Arrays:
    """The kernels' arrays of one simulation (body, chain, parameters, work) that the transition
    effects (`model.transitions`) take, as the engine passes them."""

    def __init__(self, body, params):
        self.b, self.c = _body_arrays(body)  # read-only, as the engine's: each kernel compiled once for both paths
        self.p = K.for_body(K.param_vector(params), self.b)
        self.w = np.empty(K.WORK)


def _stance_swing(body, params, equations, x) -> StanceSwing:
    """The single stance + swing system of the phase context x (`model.transitions.X_*`)."""
    return StanceSwing(body, params, 3 - int(x[X_SIDE]), np.array([x[X_AX], x[X_AY]]), float(x[X_KNEE]),
                       bool(x[X_KNEE_LOCKED]), bool(x[X_ANKLE_LOCKED]), equations, int(x[X_SK]),
                       heel_off_s0=float(x[X_HO_S0]) if x[X_HO] else None)


def _double_stance(body, params, x) -> DoubleStance:
    """The double-stance chain of the phase context x."""
    return DoubleStance(body, params, int(x[X_SIDE]), np.array([x[X_AX], x[X_AY]]), np.array([x[X_TX], x[X_TY]]),
                        float(x[X_KNEE]), bool(x[X_KNEE_LOCKED]), bool(x[X_PUSH]), foot_flat=bool(x[X_FOOT_FLAT]),
                        rocker_ratio=float(x[X_ROCKER_K]), rocker_c=float(x[X_ROCKER_C]), front_knee_mode=int(x[X_SK]))


# The gait events each non-terminal effect records: (name, the leg: "swing"/"stance" in single
# stance, "front"/"rear" in double stance).
_SS_RECORDS = {EV_SS_KNEE: ("knee_lock", "swing"), EV_SS_UNLOCK: ("knee_unlock", "swing"),
               EV_SK_LOCK: ("stance_knee_lock", "stance"), EV_SK_UNLOCK: ("stance_knee_unlock", "stance"),
               EV_ANKLE: ("ankle_lock", "swing"), EV_SS_HEEL_OFF: ("heel_off", "stance")}
_DS_RECORDS = {EV_FRONT_FLAT: ("foot_flat", "front"), EV_HEEL_OFF: ("heel_off", "rear"),
               EV_DS_KNEE: ("knee_lock", "rear"), EV_DS_UNLOCK: ("knee_unlock", "rear"),
               EV_FK_LOCK: ("stance_knee_lock", "front"), EV_FK_UNLOCK: ("stance_knee_unlock", "front")}


def _run_stance_swing(body, params, equations, arr, x, y, t, t_limit, rec, events_out):
    """Single stance + swing from the context x (its swing side, stance ankle and knee) until the
    swing heel strikes: (y, t) at the heel strike. The start rules and each event's effect are
    `model.transitions.ss_start` / `ss_effect`, as in the engine; this loop integrates (solve_ivp)
    and records. With the yielding stance knee y carries [θ_sk, θ̇_sk] (y[8:10])."""
    swing_side = int(x[X_SIDE])
    stance_side = 3 - swing_side
    leg = {"swing": SIDE_NAME[swing_side], "stance": SIDE_NAME[stance_side]}
    label = f"{SIDE_NAME[stance_side]} single stance / {SIDE_NAME[swing_side]} swing"
    ankle_target = float(arr.p[K.P_ANKLE_TARGET])
    y = np.array(y, dtype=float)
    if ss_start(arr.b, arr.c, arr.p, x, y, np.empty(len(y)), arr.w) == R_TOE_STUB:
        sys = _stance_swing(body, params, equations, x)
        rec.append(t, y, sys, label, sys.hip_of)
        raise _Failure("toe_stub", f"the {SIDE_NAME[swing_side]} toe moved into the ground at toe-off")
    if x[X_HO]:   # heel-off at the start: the stance ankle is already past the heel-off angle
        events_out.append(GaitEvent("heel_off", SIDE_NAME[stance_side], t))
    while True:
        sys = _stance_swing(body, params, equations, x)
        values = {  # each active event's value (the table says which are active, as in the engine)
            EV_HEEL: lambda t, y: sys.heel_toe_heights(y)[0] + GROUND_EPS_M,
            EV_TOE: lambda t, y: sys.heel_toe_heights(y)[1] + GROUND_EPS_M,
            EV_SS_REVERSE: lambda t, y: sys.reverse_value(y),
            EV_SS_KNEE: lambda t, y: y[2],
            EV_SS_UNLOCK: lambda t, y: sys.free_knee_accel(y),
            EV_TOE_CLEAR: lambda t, y: sys.heel_toe_heights(y)[1] - params.toe_clearance_m,
            EV_ANKLE: lambda t, y: y[3] - ankle_target,
            EV_SK_LOCK: lambda t, y: y[8],
            EV_SK_UNLOCK: lambda t, y: sys.free_stance_knee_accel(y),
            EV_SS_HEEL_OFF: lambda t, y: sys.heel_off_value(y),
        }
        ev, evdir = _table()
        n = ss_active_events(bool(x[X_KNEE_LOCKED]), params.swing_knee_stop == "one_sided", int(x[X_ANKLE_MODE]),
                             bool(y[3] < ankle_target), int(x[X_SK]), ev, evdir, bool(heel_off_armed(arr.p, x)))
        codes, evs = _active(values, n, ev, evdir)
        # DOP853 at rtol 1e-10 takes steps of tens of ms in swing; a toe that grazes the ground for a
        # few ms between two steps would pass unseen (a sign-change event), so swing steps are capped.
        sol = _integrate(sys, y, t, t_limit, evs, max_step=SWING_MAX_STEP_S)
        hit = _first_event(sol, codes)
        rec.add(sol, hit[1] if hit else float(sol.t[-1]), sys, label, sys.hip_of)
        if hit is None:
            raise _Failure("no_heel_strike")
        code, t, y = hit
        pts = np.empty(10)
        out = ss_effect(code, arr.b, arr.c, arr.p, x, y, np.empty(len(y)), pts, arr.w)
        if out == PHASE_END:
            events_out.append(GaitEvent("heel_strike", SIDE_NAME[swing_side], t))
            return y, t
        if out == GO_ON:
            if code in _SS_RECORDS:
                name, which = _SS_RECORDS[code]
                events_out.append(GaitEvent(name, leg[which], t))
            continue
        raise _Failure(REASON_CODES[out], _ss_detail(body, out, x, pts, t, events_out, leg))


def _ss_detail(body, out, x, pts, t, events, leg) -> str | None:
    """The failure's sentence for a single-stance outcome (None: the reason's own)."""
    if out == R_LANDED_BEHIND:
        stance_heel, _ = foot_points(body, np.array([x[X_AX], x[X_AY]]), 0.0)
        return f"the {leg['swing']} heel struck {stance_heel[0] - pts[6]:.3f} m behind the {leg['stance']} heel"
    if out == R_TOE_STUB:
        return f"the {leg['swing']} toe hit the ground {t - _last_toe_off_s(events):.3f} s after toe-off"
    return None


def _table():
    """Buffers for the transition table's answer (event codes, directions)."""
    return np.zeros(MAX_EV, np.int64), np.zeros(MAX_EV)


def _active(values, n, ev, evdir):
    """(codes, solve_ivp events) of the transition table's n active events (codes ev, directions
    evdir), each event's value function taken from ``values``."""
    codes, evs = [], []
    for code, direction in zip(ev[:n], evdir[:n]):
        codes.append(int(code))
        evs.append(_event(values[int(code)], float(direction)))
    return codes, evs


def _last_toe_off_s(events) -> float:
    """Time of the latest toe-off so far (the start of the swing in progress)."""
    return max(e.t_s for e in events if e.name == "toe_off")


def _run_double_stance(body, params, arr, x, y, t, t_limit, rec, events_out):
    """Double stance from the context x of `transitions.heel_strike_effect` until the trailing leg's
    toe-off: its toe unloads (normal force reaches 0) or the push-off is spent (the trailing ankle
    reaches ``push_off_end_deg``), whichever is first: (y, t) there.

    The trailing foot starts flat. If the chain pivoting on its toe would not lift the heel, the
    heel stays down (``foot_flat``: the trailing leg pivots about its ankle) until it would:
    heel-off. A heel that comes back down after heel-off ends the gait (``trailing_heel_down``).
    On the heel rocker (x[X_ROCKER_K] = κ > 0) the front foot pivots about its heel with pitch
    c_f + κ·θ_f1 until it lands flat (``foot_flat`` event, the foot-slap impact); the front ankle is
    then L6 ahead of the heel and L3 above it. The start rules and each event's effect are
    `transitions.ds_start` / `ds_effect`, as in the engine; this loop integrates and records."""
    front_side = int(x[X_SIDE])
    leg = {"front": SIDE_NAME[front_side], "rear": SIDE_NAME[3 - front_side]}
    label = f"double stance, {SIDE_NAME[front_side]} in front"
    y = np.array(y, dtype=float)
    out = ds_start(arr.b, arr.c, arr.p, x, y, np.empty(len(y)), arr.w)
    if out != GO_ON:
        # e.g. a flat trailing foot with a straight knee: a toggle position of the chain that no
        # forward motion of the front leg can leave
        raise _Failure(REASON_CODES[out], "the heel strike stopped the body's forward motion"
                       if out == R_FRONT_REVERSED else None)
    push_end = float(x[X_PUSH_END])
    while True:
        sys = _double_stance(body, params, x)
        values = {
            EV_FRONT_FLAT: lambda t, y: sys.pitch_of(y),
            EV_HEEL_OFF: lambda t, y: sys.free_pitch_accel(y),
            EV_UNLOAD: lambda t, y: sys.toe_force_y(y),
            EV_PUSH_END: lambda t, y: y[3] - push_end,
            EV_HEEL_DOWN: lambda t, y: y[1] - y[2] + y[3] - HEEL_DOWN_EPS_RAD,
            EV_DS_REVERSE: lambda t, y: sys.reverse_value(y),
            EV_DS_UNLOCK: lambda t, y: sys.free_knee_accel(y),
            EV_DS_KNEE: lambda t, y: y[2],
            EV_FK_LOCK: lambda t, y: y[8],
            EV_FK_UNLOCK: lambda t, y: sys.free_front_knee_accel(y),
        }
        ev, evdir = _table()
        n = ds_active_events(bool(x[X_ROCKER_K] > 0.0), bool(x[X_FOOT_FLAT]), bool(x[X_PUSH]), not math.isnan(push_end),
                             bool(x[X_KNEE_LOCKED]), int(x[X_SK]), ev, evdir)
        codes, evs = _active(values, n, ev, evdir)
        sol = _integrate(sys, y, t, t_limit, evs)
        hit = _first_event(sol, codes)
        rec.add(sol, hit[1] if hit else float(sol.t[-1]), sys, label, lambda yy: sys.points(sys.split(yy)[0])["hip"])
        if hit is None:
            raise _Failure("no_toe_off")
        code, t, y = hit
        pitch_deg = math.degrees(sys.pitch_of(y))
        out = ds_effect(code, arr.b, arr.c, x, y, np.empty(5), arr.w)
        if out == PHASE_END:
            events_out.append(GaitEvent("toe_off", leg["rear"], t))
            return y, t
        if code in _DS_RECORDS and (out == GO_ON or code == EV_FRONT_FLAT):
            name, which = _DS_RECORDS[code]
            events_out.append(GaitEvent(name, leg[which], t))
        if out == GO_ON:
            continue
        if out == R_ROCKER:
            raise _Failure("heel_rocker_unfinished", f"the {leg['front']} foot was still on its heel "
                                                     f"(pitch {pitch_deg:.1f} deg) at toe-off")
        raise _Failure(REASON_CODES[out], "the foot-flat impact stopped the body's forward motion"
                       if code == EV_FRONT_FLAT and out == R_FRONT_REVERSED else None)


def _check_inputs(subject, ic, params, equations):
    if not isinstance(subject, Subject):
        raise ModelInputError(f"subject: expected model.Subject, got {type(subject).__name__}")
    if not isinstance(ic, InitialConditions):
        raise ModelInputError(f"ic: expected model.InitialConditions, got {type(ic).__name__}")
    if not isinstance(params, MuscleParams):
        raise ModelInputError(f"params: expected model.MuscleParams, got {type(params).__name__}")
    if equations not in ("derived", "paper"):
        raise ModelInputError(f"equations={equations!r}: expected 'derived' or 'paper'")


def simulate_cycle(subject: Subject, ic: InitialConditions, params: MuscleParams | None = None,
                   equations: str = "derived", t_max_s: float = 3.0, dt_out_s: float = 0.001) -> GaitCycle:
    """Predict one gait cycle from the six free initial conditions at right toe-off.

    Returns a `GaitCycle`; an invalid gait (``valid=False``, ``reason``) is a result, not an error.
    """
    params = MuscleParams() if params is None else params
    _check_inputs(subject, ic, params, equations)
    if not (t_max_s > 0 and dt_out_s > 0):
        raise ModelInputError("t_max_s and dt_out_s: expected positive seconds")
    body = subject.body
    rec = _Recorder(dt_out_s)
    events: list[GaitEvent] = []
    steps: list[float] = []
    init = toe_off_state(body, ic, equations)
    if init.theta is None:
        return _result(False, "eq11_no_solution", init.reason, rec, events, steps, None, None, equations)
    th, dth = init.theta, init.dtheta
    events.append(GaitEvent("toe_off", "right", 0.0))
    arr = _Arrays(body, params)
    # The phase context (model.transitions.X_*): the right leg swings, the left ankle at the origin
    # (foot flat, the right toe on the ground behind), its knee from Eq. 12 (0 unless ic.theta12).
    x = np.zeros(NX)
    x[X_PAPER] = 1.0 if equations == "paper" else 0.0
    x[X_SIDE], x[X_KNEE], x[X_AX], x[X_AY] = 2.0, th[1], 0.0, body.L3
    # As at every toe-off, the swing ankle starts at rest (θ̇23 of Eq. 11 rolls the foot over a toe
    # that is now leaving the ground; docs/equations.md §5); θ̇_s(t0) keeps it for Eqs. 9-10.
    y = np.array([th[0], th[3], th[4], th[5], dth[0], dth[3], dth[4], 0.0])
    if yielding_knee(params, equations):  # the stance knee's state, straight at t0 (Eq. 12: θ12 = θ̇12 = 0)
        y = np.append(y, [th[1], dth[1]])
    t = 0.0
    try:
        for _ in range(2):  # right swing + left stance, then left swing + right stance
            stance_side = 3 - int(x[X_SIDE])
            y, t = _run_stance_swing(body, params, equations, arr, x, y, t, t_max_s, rec, events)
            # Heel strike (model.transitions.heel_strike_effect): the swing leg becomes the front leg,
            # on its heel rocker or flat, or, the trailing foot released, the next stance leg.
            hs, contact, step_m = heel_strike_effect(arr.b, arr.c, arr.p, x, y, np.empty(len(y)), np.empty(len(y)),
                                                     np.empty(6), np.empty(10), arr.w)
            steps.append(float(step_m))
            if hs == R_SINGULAR:
                raise _Failure("chain_singular", "the heel-strike impact system is singular")
            if hs == R_ROCKER:
                raise _Failure("heel_rocker_unfinished", f"the {SIDE_NAME[stance_side]} foot left the ground at heel "
                                                         f"strike, the {SIDE_NAME[3 - stance_side]} foot on its heel")
            if contact == K.HS_RELEASED:
                # The ground would have to pull the trailing toe down: it leaves at heel strike (a
                # double stance of zero duration); its foot leaves flat, translating with the ankle.
                events.append(GaitEvent("toe_off", SIDE_NAME[stance_side], t))
                if len(steps) == 2:  # the cycle ends at this right toe-off: record θ_s, θ̇_s there
                    side = int(x[X_SIDE])   # the next swing side
                    nxt = StanceSwing(body, params, 3 - side, np.array([x[X_AX], x[X_AY]]), float(x[X_KNEE]),
                                      ankle_locked=True, equations=equations, knee_mode=SK_FREE if len(y) > 8 else SK_OFF)
                    rec.append(t, y, nxt, f"{SIDE_NAME[3 - side]} single stance / {SIDE_NAME[side]} swing", nxt.hip_of)
                continue
            y, t = _run_double_stance(body, params, arr, x, y, t, t_max_s, rec, events)
            # Toe-off of the trailing leg (model.transitions.toe_off_effect): the front leg becomes
            # the stance leg, the trailing one swings with its ankle at rest (docs/equations.md).
            toe_off_effect(x, y)
    except _Failure as failure:
        return _result(False, failure.code, failure.detail, rec, events, steps, th, dth, equations)
    return _result(True, None, None, rec, events, steps, th, dth, equations)


def _result(valid, reason, detail, rec, events, steps, th0, dth0, equations) -> GaitCycle:
    deg = np.degrees
    n = len(rec.t)
    cyc = GaitCycle(
        valid=valid, reason=reason, detail=detail,
        t=np.array(rec.t), theta=deg(np.array(rec.th).reshape(n, 6)), dtheta=deg(np.array(rec.dth).reshape(n, 6)),
        ddtheta=deg(np.array(rec.ddth).reshape(n, 6)), hip_xy_m=np.array(rec.hip).reshape(n, 2),
        phase=np.array(rec.phase, dtype=object), events=events,
        theta0_deg=None if th0 is None else deg(np.asarray(th0, dtype=float)),
        dtheta0_deg_s=None if dth0 is None else deg(np.asarray(dth0, dtype=float)),
        step_lengths_m=steps, equations=equations, toe_force_n=np.array(rec.toe_force),
    )
    cyc.discontinuities = acceleration_jumps(cyc)
    return cyc


def acceleration_jumps(cyc: GaitCycle) -> dict[str, float]:
    """|Δθ̈| (deg/s²) of the right leg at the instants of Fig. 3: H1 hip at DS→SW (right toe-off,
    cyclic: end vs start), H2 hip at SW→DS (right heel strike), K1 knee and A1 ankle at SS→DS (left
    heel strike), K2 knee at the swing knee lock, A2 ankle at the swing ankle lock, A3 ankle at SW→DS."""
    out: dict[str, float] = {}
    if len(cyc.t) < 2:
        return out

    def jump(t_s, col):
        idx = np.flatnonzero(np.isclose(cyc.t, t_s, rtol=0, atol=1e-12))
        if len(idx) < 2:
            return math.nan
        return float(abs(cyc.ddtheta[idx[-1], col] - cyc.ddtheta[idx[0], col]))

    ev = {(e.name, e.side): e.t_s for e in cyc.events}
    hs_r, hs_l = ev.get(("heel_strike", "right")), ev.get(("heel_strike", "left"))
    if cyc.valid:
        out["H1"] = float(abs(cyc.ddtheta[0, 3] - cyc.ddtheta[-1, 3]))
    if hs_r is not None:
        out["H2"] = jump(hs_r, 3)
        out["A3"] = jump(hs_r, 5)
    if hs_l is not None:
        out["K1"] = jump(hs_l, 4)
        out["A1"] = jump(hs_l, 5)
    for e in cyc.events:
        if e.side == "right" and e.name == "knee_lock" and hs_r is not None and e.t_s < hs_r:
            out["K2"] = jump(e.t_s, 4)
        if e.side == "right" and e.name == "ankle_lock" and hs_r is not None and e.t_s < hs_r:
            out["A2"] = jump(e.t_s, 5)
    return out
