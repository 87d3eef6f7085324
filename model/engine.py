"""The fast path: many PPCLMP gait cycles at once, one compiled loop per lane.

`simulate_lanes` runs the same phase / event / lock / impact sequence as the reference path
`model.cycle.simulate_cycle` (read that first: it is the readable definition), for n lanes (subject ×
initial conditions) in parallel (numba ``prange`` over blocks of lanes; batches under
`PARALLEL_MIN_LANES` without ``threads`` > 1 in the calling thread, which skips compiling the
parallel form). Every right-hand side,
event function, impact and Eq. 11 comes from `model.kernels`, the same compiled functions the
reference path calls, so the two differ only in the integrator:

* reference: scipy ``solve_ivp`` DOP853, rtol 1e-10, events root-found by brentq on the dense output;
* engine: an adaptive Dormand–Prince 5(4) (scipy's RK45 tableau, step control and dense output),
  rtol ``rtol`` (default 1e-6), events detected exactly as ``solve_ivp`` does (a sign change of the
  event function between accepted steps, in its direction), then located on the step's quartic
  interpolant by the Illinois method to 1e-12 s.

Measured agreement and speed: tests/test_engine_agreement.py, benchmarks/sweep.py, docs/engine.md.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import prange
from ._jit import njit

from . import kernels as K
from .anthropometry import Subject
from .batch import BatchResult
from .transitions import (EV_ANKLE, EV_DS_KNEE, EV_DS_REVERSE, EV_DS_UNLOCK, EV_FK_LOCK, EV_FK_UNLOCK,  # noqa: F401
                          EV_FRONT_FLAT, EV_HEEL, EV_HEEL_DOWN, EV_HEEL_OFF, EV_PUSH_END, EV_SK_LOCK, EV_SK_UNLOCK,
                          EV_SS_KNEE, EV_SS_REVERSE, EV_SS_UNLOCK, EV_TOE, EV_TOE_CLEAR, EV_UNLOAD, GO_ON, GROUND_EPS_M,
                          MAX_EV, NX, PH_DS, PH_SS, R_EQ11, R_NO_HS, R_NO_TO, R_SINGULAR, R_TOE_STUB, REASON_CODES,
                          REASONS, X_ANKLE_MODE, X_AX, X_AY, X_FOOT_FLAT, X_KNEE, X_KNEE_LOCKED, X_PAPER, X_PHASE,
                          X_PUSH, X_PUSH_END, X_ROCKER_C, X_ROCKER_K, X_SIDE, X_SK, X_TOE_CLEAR, X_TX, X_TY,
                          X_HO, X_HO_K, X_HO_S0, X_HO_W, EV_SS_HEEL_OFF,
                          ds_active_events, ds_effect, ds_start, heel_off_armed, heel_strike_effect, ss_active_events,
                          ss_ankle, ss_effect, ss_shank, ss_start, toe_off_effect)
from .transitions import ds_solve as _ds_solve, phase_rhs as _rhs
from .errors import ModelInputError
from .grid import normalize_sex
from .params import MuscleParams

DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-8

# -- the phase context x (`transitions.X_*`, NX floats), the reason codes (`transitions.REASON_CODES`:
# 0 valid, i > 0 a key of REASONS), the events (their codes, which are active in each phase and mode,
# and what each does when it fires) are model.transitions', which model.cycle uses too.
NS = K.NY_KNEE  # the integrator's stage stride: the largest state (10 with the yielding stance knee, else 8 used)

# -- per-lane outputs (columns of the float output matrix) ----------------------------------------
O_T_HS_R, O_T_TO_L, O_T_HS_L, O_T_TO_R, O_STEP1, O_STEP2, O_HIP0, O_HIP_END = range(8)
O_TH0 = 8          # 6 angles at t0 (rad)
O_DTH0 = 14        # 6 rates at t0
O_TH_END = 20      # 6 angles at t4
O_DTH_END = 26     # 6 rates at t4
O_NSTEPS = 32      # accepted steps
O_NRHS = 33        # right-hand-side evaluations
O_NSTEPS_DS = 34   # of which in double stance
O_NRHS_DS = 35
O_SHANK_PEAK = 36  # peak |swing shank rate| over both swings (rad/s), at accepted steps and events
O_THIGH_HS_R = 37  # swing thigh rate just before right heel strike (rad/s)
O_THIGH_HS_L = 38  # ... before left heel strike
O_KNEE_HS_R = 39   # swing knee flexion at right heel strike (rad)
O_KNEE_HS_L = 40   # ... at left heel strike
O_TO_KNEE_L = 41   # trailing (left) knee flexion at left toe-off t2 (rad); the right one is O_TH_END + 4
O_TO_ANKLE_L = 42  # trailing (left) ankle at t2 (rad)
O_TOE_FORCE_MIN = 43  # smallest trailing-toe normal force (N) at accepted double-stance steps (toe pivot)
NO = 44

# Dormand-Prince 5(4), scipy.integrate.RK45's tableau and dense-output matrix
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
FIRST_STEP_MAX_S = 5e-4   # the largest first step of a phase (the previous phase's step is carried, capped)


# ==============================================================================================
# Phase right-hand side and event functions (all from model.kernels)
# ==============================================================================================

@njit(cache=True)
def _events(b, c, p, x, ev, nev, y, g, w, fresh, only):
    """Values of the phase's active event functions (the same expressions as model.cycle), or of
    event slot `only` alone (≥ 0). fresh: the last `_rhs` call was at this y (its double-stance
    q̈, λ in w are reused)."""
    if x[X_PHASE] == PH_SS:
        _ss_events(b, c, p, x, ev, nev, y, g, w, only)
        return True
    return _ds_events(b, c, p, x, ev, nev, y, g, w, fresh, only)


@njit(cache=True)
def _ss_events(b, c, p, x, ev, nev, y, g, w, only):
    """The single-stance + swing event values (`_events`; the stance ankle moving after heel-off)."""
    ax, ay, vax, vay = ss_ankle(b, p, x, y)
    toe = x[X_HO] != 0.0
    heel_y, toe_y = K.swing_heel_toe_y(b, ax, ay, x[X_KNEE], y)
    for k in range(nev):
        if only >= 0 and k != only:
            continue
        e = ev[k]
        if e == EV_HEEL:
            g[k] = heel_y + GROUND_EPS_M
        elif e == EV_TOE:
            g[k] = toe_y + GROUND_EPS_M
        elif e == EV_SS_REVERSE:
            g[k] = K.ss_reverse_value(b, y, vax, toe, x[X_KNEE])
        elif e == EV_SS_KNEE:
            g[k] = y[2]
        elif e == EV_SS_UNLOCK:
            g[k] = K.swing_accel_free_kernel(b, c, p, int(x[X_SIDE]), x[X_PAPER] != 0.0, y[1], y[2], y[5], 0.0, w)[1]
        elif e == EV_TOE_CLEAR:
            g[k] = toe_y - x[X_TOE_CLEAR]
        elif e == EV_SK_LOCK:
            g[k] = y[8]
        elif e == EV_SK_UNLOCK:
            if toe:
                g[k] = K.toe_free_knee_accel(b, c, p, x[X_HO_S0], y, w)
            else:
                g[k] = K.stance_free_accel_kernel(c, p, y[0], y[8], y[4], y[9], w)[1]
        elif e == EV_SS_HEEL_OFF:   # the flat foot's ankle dorsiflexion −s past the heel-off angle
            g[k] = -ss_shank(x, y)[0] - p[K.P_HO_ANKLE]
        else:  # EV_ANKLE
            g[k] = y[3] - p[K.P_ANKLE_TARGET]


@njit(cache=True)
def _ds_events(b, c, p, x, ev, nev, y, g, w, fresh, only):
    """The double-stance event values (`_events`); False if the chain is singular."""
    sk = int(x[X_SK])
    for k in range(nev):
        if only >= 0 and k != only:
            continue
        e = ev[k]
        if e == EV_UNLOAD:
            if not fresh and not _ds_solve(b, c, p, x, x[X_KNEE_LOCKED] != 0.0, x[X_FOOT_FLAT] != 0.0, sk, y, w):
                return False
            g[k] = K.ds_toe_force_kernel(b, y, w)[1]
        elif e == EV_PUSH_END:
            g[k] = y[3] - x[X_PUSH_END]
        elif e == EV_HEEL_DOWN:
            g[k] = y[1] - y[2] + y[3] - K.HEEL_DOWN_EPS_RAD
        elif e == EV_DS_REVERSE:
            g[k] = K.ds_reverse_value(b, x[X_ROCKER_K], x[X_ROCKER_C], y)
        elif e == EV_DS_UNLOCK:
            if not _ds_solve(b, c, p, x, False, x[X_FOOT_FLAT] != 0.0, sk, y, w):
                return False
            g[k] = w[K.W_DDQ + 2]
        elif e == EV_HEEL_OFF:
            if not _ds_solve(b, c, p, x, x[X_KNEE_LOCKED] != 0.0, False, sk, y, w):
                return False
            g[k] = w[K.W_DDQ + 1] - w[K.W_DDQ + 2] + w[K.W_DDQ + 3]
        elif e == EV_FK_LOCK:
            g[k] = y[8]
        elif e == EV_FK_UNLOCK:
            if not _ds_solve(b, c, p, x, x[X_KNEE_LOCKED] != 0.0, x[X_FOOT_FLAT] != 0.0, K.SK_FREE, y, w):
                return False
            g[k] = w[K.W_DDK]
        elif e == EV_FRONT_FLAT:  # the front foot's pitch on its heel rocker
            g[k] = K.rocker_pitch(x[X_ROCKER_K], x[X_ROCKER_C], y)
        else:  # EV_DS_KNEE
            g[k] = y[2]
    return True


# ==============================================================================================
# Dormand-Prince 5(4) with events
# ==============================================================================================

@njit(cache=True, inline='always')
def _dense(yo, Q, h, s, out):
    """y(t_old + s·h) from the step's quartic interpolant (Q = Kᵀ P, n×4 row-major, n = len(out))."""
    s2 = s * s
    for i in range(out.shape[0]):
        out[i] = yo[i] + h * (Q[i * 4] * s + Q[i * 4 + 1] * s2 + Q[i * 4 + 2] * s2 * s + Q[i * 4 + 3] * s2 * s2)


@njit(cache=True, inline='always')
def _dense_coeffs(Kst, Q, n):
    """The step's interpolant coefficients Q = Kᵀ P (n×4 row-major; stages at stride NS)."""
    for i in range(n):
        for m in range(4):
            acc = 0.0
            for j in range(7):
                acc += Kst[j * NS + i] * _P[j, m]
            Q[i * 4 + m] = acc


@njit(cache=True)
def _sample_store(x, y, row):
    """θ_s, θ̇_s (Eqs. 7–8, rad) of phase state y into row[0:12], as the phases' `joint_angles`:
    y[0] the stance (SS) / front (DS) hip with its knee fixed at x[X_KNEE], y[1:4] the other leg."""
    lead = 3 - int(x[X_SIDE]) if x[X_PHASE] == PH_SS else int(x[X_SIDE])
    a = 0 if lead == 1 else 3
    o = 3 - a
    kn, dkn = x[X_KNEE], 0.0
    if y.shape[0] > 8:     # the yielding stance knee
        kn, dkn = y[8], y[9]
    rk = x[X_ROCKER_K] if x[X_PHASE] == PH_DS else 0.0   # the front foot on its heel rocker: ψ = cf + κ·θ_f1
    psi = K.rocker_pitch(rk, x[X_ROCKER_C], y) if rk > 0.0 else 0.0
    if x[X_PHASE] == PH_SS and x[X_HO] != 0.0:   # the stance foot on its toe: ψ(s), rate ψ'(s)·ṡ
        psi, rk, _ = K.heel_off_gear_kw(x[X_HO_K], x[X_HO_W], x[X_HO_S0], y[0] - kn)
    row[a], row[a + 1], row[a + 2] = y[0], kn, psi - (y[0] - kn)
    row[6 + a], row[6 + a + 1], row[6 + a + 2] = y[4], dkn, (rk - 1.0) * (y[4] - dkn)
    for i in range(3):
        row[o + i] = y[1 + i]
        row[6 + o + i] = y[5 + i]


@njit(cache=True)
def _sample_step(x, y, Q, h, t, t_hi, samp, sst, tmp):
    """Store the samples k·dt in (t, t_hi] of the step from (t, y) of size h (its dense output)."""
    dt = sst[0]
    while sst[2] < samp.shape[0]:
        ts = sst[1] * dt
        if ts > t_hi:
            break
        if ts > t:
            _dense(y, Q, h, (ts - t) / h, tmp)
            _sample_store(x, tmp, samp[int(sst[2])])
            sst[2] += 1.0
        sst[1] += 1.0


@njit(cache=True)
def _initial_step(b, c, p, x, y, Kst, yn, n, rtol, atol, w):
    """scipy's select_initial_step (order 4) from f0 = Kst[0:n]: (ok, h)."""
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (Kst[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(n):
        yn[i] = y[i] + h0 * Kst[i]
    if not _rhs(b, c, p, x, yn, Kst, NS, w):
        return False, 0.0
    d2 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d2 += ((Kst[NS + i] - Kst[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / 5)
    return True, min(100 * h0, h1)


@njit(cache=True)
def _stages(b, c, p, x, y, Kst, ys, yn, n, h, w):
    """The Dormand–Prince stages 2–7 of a step of size h from y (stage 1 in Kst[0:n]); yn the
    5th-order solution. False if the double-stance system is singular."""
    for s in range(1, 6):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * Kst[j * NS + i]
            ys[i] = y[i] + h * acc
        if not _rhs(b, c, p, x, ys, Kst, s * NS, w):
            return False
    for i in range(n):
        acc = 0.0
        for j in range(6):
            acc += _B[j] * Kst[j * NS + i]
        yn[i] = y[i] + h * acc
    return _rhs(b, c, p, x, yn, Kst, 6 * NS, w)


@njit(cache=True)
def _step(b, c, p, x, y, Kst, ys, yn, n, h, t, t_end, rtol, atol, w, counters, ds):
    """One accepted step from (t, y), trying h and shrinking it by scipy's rule until the error
    norm is < 1: (status, h, h_next); status 0 accepted (yn, Kst hold the new state and stages),
    -1 singular system, -2 step size underflow."""
    rejected = False
    while True:
        if h < 1e-14:
            return -2, h, h
        if t + h > t_end:
            h = t_end - t
        if not _stages(b, c, p, x, y, Kst, ys, yn, n, h, w):
            return -1, h, h
        counters[1] += 6
        if ds:
            counters[3] += 6
        err = 0.0
        for i in range(n):
            acc = 0.0
            for j in range(7):
                acc += _E[j] * Kst[j * NS + i]
            sc = atol + max(abs(y[i]), abs(yn[i])) * rtol
            err += (h * acc / sc) ** 2
        err = math.sqrt(err / n)
        if err < 1.0:
            if err == 0.0:
                fac = MAX_FACTOR
            else:
                fac = min(MAX_FACTOR, SAFETY * err ** -0.2)
            if rejected:
                fac = min(1.0, fac)
            return 0, h, h * fac
        h *= max(MIN_FACTOR, SAFETY * err ** -0.2)
        rejected = True


@njit(cache=True, inline='always')
def _count_step(counters, yn, ds):
    """The work counters after an accepted step: steps (all, double stance), the swing shank's peak rate."""
    counters[0] += 1
    if ds:
        counters[2] += 1
    elif abs(yn[5] - yn[6]) > counters[4]:
        counters[4] = abs(yn[5] - yn[6])


@njit(cache=True, inline='always')
def _toe_force_min(counters, ev, nev, g1):
    """The smallest trailing-toe normal force at accepted double-stance steps (the unload event's value)."""
    for k in range(nev):
        if ev[k] == EV_UNLOAD and g1[k] < counters[5]:
            counters[5] = g1[k]


@njit(cache=True)
def _illinois(b, c, p, x, ev, nev, y, Q, h, k, ga, gb, yr, gr, w):
    """The crossing of event slot k inside the step, on s in [0, 1] of its dense output, by the
    Illinois method (brentq's convention: a zero at an end is the root): (ok, s past the root)."""
    sa, sb = 0.0, 1.0
    side = 0
    if ga == 0.0:
        sb = 0.0
    for _it in range(200):
        if (sb - sa) * h <= 1e-12 or gb == 0.0 or ga == gb:
            break
        sm = sb - gb * (sb - sa) / (gb - ga)
        if not (sa < sm < sb):
            sm = 0.5 * (sa + sb)
        _dense(y, Q, h, sm, yr)
        if not _events(b, c, p, x, ev, nev, yr, gr, w, False, k):
            return False, 0.0
        gm = gr[k]
        if gm == 0.0:
            sa = sb = sm
            break
        if (gm > 0.0) == (gb > 0.0):
            sb, gb = sm, gm
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            sa, ga = sm, gm
            if side == 1:
                gb *= 0.5
            side = 1
    return True, sb  # the end past the crossing, within 1e-12 s of the root


@njit(cache=True)
def _first_crossing(b, c, p, x, ev, evdir, nev, y, Kst, Q, g0, g1, yr, gr, n, h, t, w):
    """The earliest event crossing in the accepted step (solve_ivp's find_active_events: up =
    g ≤ 0 ≤ g_new, down = g ≥ 0 ≥ g_new, in its direction): (ok, slot or −1, its time, whether Q,
    the dense output, was built)."""
    first = -1
    t_first = 0.0
    have_q = False
    for k in range(nev):
        up = g0[k] <= 0.0 and g1[k] >= 0.0
        down = g0[k] >= 0.0 and g1[k] <= 0.0
        if (evdir[k] > 0 and up) or (evdir[k] < 0 and down):
            if not have_q:
                _dense_coeffs(Kst, Q, n)
                have_q = True
            ok, s_root = _illinois(b, c, p, x, ev, nev, y, Q, h, k, g0[k], g1[k], yr, gr, w)
            if not ok:
                return False, -1, 0.0, have_q
            te = t + s_root * h
            if first < 0 or te < t_first:
                first, t_first = k, te
    return True, first, t_first, have_q


@njit(cache=True)
def _integrate(b, c, p, x, ev, evdir, nev, y, t, t_end, hstate, rtol, atol, buf, w, counters, samp, sst):
    """Integrate the phase from (t, y) until the first active event or t_end.

    Returns (status, event slot, t): status 1 event (y holds the state at the event), 0 reached
    t_end without an event, -1 singular system, -2 step size underflow. hstate[0] carries the step
    size between phases. sst = [dt, next sample index, samples written] of the optional sampled
    trajectory (rows of samp; dt ≤ 0: off), filled on each accepted step's dense output."""
    n = y.shape[0]         # 8, or 10 with the yielding stance knee
    Kst, Q = buf[I_KST:I_KST + 7 * NS], buf[I_Q:I_Q + 4 * NS]
    yn, ys, yr = buf[I_YN:I_YN + n], buf[I_YS:I_YS + n], buf[I_YR:I_YR + n]
    g0, g1, gr = buf[I_G0:I_G0 + MAX_EV], buf[I_G1:I_G1 + MAX_EV], buf[I_GR:I_GR + MAX_EV]
    if not _rhs(b, c, p, x, y, Kst, 0, w):
        return -1, -1, t
    ds = x[X_PHASE] == PH_DS
    counters[1] += 1
    if ds:
        counters[3] += 1
    if not _events(b, c, p, x, ev, nev, y, g0, w, True, -1):
        return -1, -1, t
    # The step carried from the previous phase, capped: a phase starts at an event (a toe-off, a
    # lock), where a contact dip shorter than the old phase's step would be stepped over.
    h = min(hstate[0], FIRST_STEP_MAX_S)
    if h <= 0.0:
        ok, h = _initial_step(b, c, p, x, y, Kst, yn, n, rtol, atol, w)
        if not ok:
            return -1, -1, t
    while t < t_end:
        st, h, h_next = _step(b, c, p, x, y, Kst, ys, yn, n, h, t, t_end, rtol, atol, w, counters, ds)
        if st < 0:
            return st, -1, t
        _count_step(counters, yn, ds)
        t_new = t + h
        if not _events(b, c, p, x, ev, nev, yn, g1, w, True, -1):
            return -1, -1, t
        if ds:
            _toe_force_min(counters, ev, nev, g1)
        ok, first, t_first, have_q = _first_crossing(b, c, p, x, ev, evdir, nev, y, Kst, Q, g0, g1, yr, gr, n, h, t, w)
        if not ok:
            return -1, -1, t
        if sst[0] > 0.0:
            if not have_q:
                _dense_coeffs(Kst, Q, n)
            _sample_step(x, y, Q, h, t, t_first if first >= 0 else t_new, samp, sst, yr)
        if first >= 0:   # y at the event, from the step's dense output
            _dense(y, Q, h, (t_first - t) / h if h > 0 else 0.0, yr)
            for i in range(n):
                y[i] = yr[i]
            if not ds and abs(y[5] - y[6]) > counters[4]:
                counters[4] = abs(y[5] - y[6])
            hstate[0] = h_next
            return 1, first, t_first
        for i in range(n):
            y[i] = yn[i]
            Kst[i] = Kst[6 * NS + i]
        for k in range(nev):
            g0[k] = g1[k]
        t = t_new
        h = h_next
        hstate[0] = h_next
    return 0, -1, t


# ==============================================================================================
# One gait cycle (the sequence of model.cycle.simulate_cycle)
# ==============================================================================================

# -- the cycle's work buffer (`_run_lanes` allocates BUF floats per block): one named layout,
# checked for overlaps at import (`_check_layout`). Offsets of float slots:
B_F0, B_YHS, B_HSO, B_TH, B_DTH, B_Y, B_X, B_HSTATE, B_PTS, B_DQF, B_YK, B_EVDIR, B_COUNTERS, B_SST, B_INTEG = (
    170, 180, 190, 200, 206, 212, 222, 244, 246, 258, 264, 400, 410, 420, 500)
B_INTEG_N = 164   # the integrator's part (INTEG_LAYOUT)
BUF_LAYOUT = {  # name: (offset, length)
    "f0": (B_F0, NS), "yhs": (B_YHS, NS), "hso": (B_HSO, 6), "theta0": (B_TH, 6), "dtheta0": (B_DTH, 6),
    "y": (B_Y, NS), "x": (B_X, NX), "hstate": (B_HSTATE, 1), "pts": (B_PTS, 10), "dqf": (B_DQF, 5),
    "yk": (B_YK, NS), "evdir": (B_EVDIR, MAX_EV), "counters": (B_COUNTERS, 6), "sst": (B_SST, 3),
    "integrator": (B_INTEG, B_INTEG_N)}
# ... and the integrator's own part (offsets inside "integrator")
I_KST, I_YN, I_YS, I_Q, I_G0, I_G1, I_YR, I_GR = 0, 70, 80, 90, 130, 138, 146, 156
INTEG_LAYOUT = {"stages": (I_KST, 7 * NS), "yn": (I_YN, NS), "ys": (I_YS, NS), "Q": (I_Q, 4 * NS),
                "g0": (I_G0, MAX_EV), "g1": (I_G1, MAX_EV), "yr": (I_YR, NS), "gr": (I_GR, MAX_EV)}
BUF = 700


def _check_layout(layout: dict, size: int, what: str) -> None:
    """No two slots of a work-buffer layout overlap, and all fit in `size` floats."""
    spans = sorted((o, o + n, name) for name, (o, n) in layout.items())
    for (a0, a1, na), (b0, b1, nb) in zip(spans, spans[1:]):
        if b0 < a1:
            raise AssertionError(f"{what}: {na} [{a0}, {a1}) overlaps {nb} [{b0}, {b1})")
    if spans[0][0] < 0 or spans[-1][1] > size:
        raise AssertionError(f"{what}: slots outside [0, {size})")


_check_layout(BUF_LAYOUT, BUF, "engine work buffer")
_check_layout(INTEG_LAYOUT, BUF_LAYOUT["integrator"][1], "integrator buffer")


@njit(cache=True, inline='always')  # one call site: no LLVM pass of its own over the engine below it
def _single_stance(b, c, p, buf, w, ev, y, t, t_max, rtol, atol, samp):
    """Single stance + swing until the swing heel strikes (model.cycle._run_stance_swing), from the
    context x (its swing side, stance ankle and knee): (code, t), code 0 at a heel strike. The start
    rules and each event's effect are `transitions.ss_start` / `ss_effect`."""
    x, evdir = buf[B_X:B_X + NX], buf[B_EVDIR:B_EVDIR + MAX_EV]
    hstate, counters, sst = buf[B_HSTATE:B_HSTATE + 1], buf[B_COUNTERS:B_COUNTERS + 6], buf[B_SST:B_SST + 3]
    ibuf, yk, pts = buf[B_INTEG:B_INTEG + B_INTEG_N], buf[B_YK:B_YK + NS], buf[B_PTS:B_PTS + 10]
    if ss_start(b, c, p, x, y, buf[B_F0:B_F0 + NS], w) != GO_ON:
        return R_TOE_STUB, t
    one_sided = p[K.P_KNEE_ONE_SIDED] != 0.0
    while True:
        nev = ss_active_events(x[X_KNEE_LOCKED] != 0.0, one_sided, int(x[X_ANKLE_MODE]), y[3] < p[K.P_ANKLE_TARGET],
                               int(x[X_SK]), ev, evdir, heel_off_armed(p, x))
        st, slot, t = _integrate(b, c, p, x, ev, evdir, nev, y, t, t_max, hstate, rtol, atol, ibuf, w, counters, samp, sst)
        if st < 0:
            return (R_SINGULAR if st == -1 else R_NO_HS), t
        if st == 0:
            return R_NO_HS, t
        code = ss_effect(ev[slot], b, c, p, x, y, yk, pts, w)
        if code != GO_ON:
            return code, t


@njit(cache=True, inline='always')  # one call site: no LLVM pass of its own over the engine below it
def _double_stance(b, c, p, buf, w, ev, y, t, t_max, rtol, atol, samp):
    """Double stance until the trailing toe-off (model.cycle._run_double_stance), from the context x
    of `transitions.heel_strike_effect`: (code, t), code 0 at toe-off. The start rules and each
    event's effect are `transitions.ds_start` / `ds_effect`."""
    x, evdir = buf[B_X:B_X + NX], buf[B_EVDIR:B_EVDIR + MAX_EV]
    hstate, counters, sst = buf[B_HSTATE:B_HSTATE + 1], buf[B_COUNTERS:B_COUNTERS + 6], buf[B_SST:B_SST + 3]
    ibuf, dqf = buf[B_INTEG:B_INTEG + B_INTEG_N], buf[B_DQF:B_DQF + 5]
    code = ds_start(b, c, p, x, y, buf[B_F0:B_F0 + NS], w)
    if code != GO_ON:
        return code, t
    push_end_set = not math.isnan(x[X_PUSH_END])
    while True:
        nev = ds_active_events(x[X_ROCKER_K] > 0.0, x[X_FOOT_FLAT] != 0.0, x[X_PUSH] != 0.0, push_end_set,
                               x[X_KNEE_LOCKED] != 0.0, int(x[X_SK]), ev, evdir)
        st, slot, t = _integrate(b, c, p, x, ev, evdir, nev, y, t, t_max, hstate, rtol, atol, ibuf, w, counters, samp, sst)
        if st < 0:
            return (R_SINGULAR if st == -1 else R_NO_TO), t
        if st == 0:
            return R_NO_TO, t
        code = ds_effect(ev[slot], b, c, x, y, dqf, w)
        if code != GO_ON:
            return code, t


@njit(cache=True)
def _record_t4(b, out, y, kn, dkn, fax, fay, front_rate):
    """θ_s, θ̇_s at the cycle's end t4 (double stance, left in front; or the released heel strike's
    state, front_rate its front hip rate) and the hip, into out."""
    out[O_TH_END + 0] = y[0]
    out[O_TH_END + 1] = kn
    out[O_TH_END + 2] = -(y[0] - kn)
    out[O_TH_END + 3] = y[1]
    out[O_TH_END + 4] = y[2]
    out[O_TH_END + 5] = y[3]
    out[O_DTH_END + 0] = front_rate
    out[O_DTH_END + 1] = dkn
    out[O_DTH_END + 2] = -(front_rate - dkn)
    out[O_DTH_END + 3] = y[5]
    out[O_DTH_END + 4] = y[6]
    out[O_DTH_END + 5] = y[7]
    hx, hy = K.ds_hip(b, kn, fax, fay, y[0])
    out[O_HIP_END] = hx


@njit(cache=True)
def _cycle_start(b, p, paper, ic, out, buf, samp, dt_samp, knee_dof):
    """Eq. 11's toe-off state into out and y (the stance knee's with the knee on), the sampled
    trajectory's first row: the Eq. 11 status."""
    th, dth = buf[B_TH:B_TH + 6], buf[B_DTH:B_DTH + 6]
    ny = K.NY_KNEE if knee_dof else 8
    y, x, sst = buf[B_Y:B_Y + ny], buf[B_X:B_X + NX], buf[B_SST:B_SST + 3]
    sst[0], sst[1], sst[2] = dt_samp, 0.0, 0.0
    status = K.toe_off_kernel(b, paper, ic, th, dth)
    if status != K.EQ11_OK:
        return status
    for i in range(6):
        out[O_TH0 + i] = th[i]
        out[O_DTH0 + i] = dth[i]
    y[0], y[1], y[2], y[3] = th[0], th[3], th[4], th[5]
    y[4], y[5], y[6], y[7] = dth[0], dth[3], dth[4], 0.0  # swing ankle starts at rest (see cycle.py)
    if knee_dof:
        y[8], y[9] = th[1], dth[1]    # the stance knee, straight at t0 unless ic has θ12 (Eq. 12)
    if dt_samp > 0.0 and samp.shape[0] > 0:
        x[X_PHASE], x[X_SIDE], x[X_KNEE], x[X_HO] = PH_SS, 2.0, th[1], 0.0
        _sample_store(x, y, samp[0])
        sst[1], sst[2] = 1.0, 1.0
    hx0, hy0 = K.stance_hip(b, 0.0, b[K.B_L3], th[1], th[0])
    out[O_HIP0] = hx0
    return status


@njit(cache=True, inline='always')  # one call site: no LLVM pass of its own over the engine below it
def _cycle(b, c, p, paper, ic, t_max, rtol, atol, out, buf, w, ev, samp, dt_samp):
    """Simulate one cycle (the sequence of model.cycle.simulate_cycle); fills out[0:NO] (and samp's
    rows at t = k·dt_samp when dt_samp > 0) and returns the reason code (0: valid)."""
    for i in range(NO):
        out[i] = math.nan
    for i in range(O_NSTEPS, O_SHANK_PEAK + 1):
        out[i] = 0.0
    counters = buf[B_COUNTERS:B_COUNTERS + 6]
    for i in range(5):
        counters[i] = 0.0
    counters[5] = math.inf
    buf[B_HSTATE] = 0.0
    knee_dof = p[K.P_SK_ON] != 0.0 and not paper     # the yielding stance knee (model.cycle.yielding_knee)
    if _cycle_start(b, p, paper, ic, out, buf, samp, dt_samp, knee_dof) != K.EQ11_OK:
        return R_EQ11
    n = K.NY_KNEE if knee_dof else 8
    y, x, hso = buf[B_Y:B_Y + n], buf[B_X:B_X + NX], buf[B_HSO:B_HSO + 6]
    # the first single stance: the right leg swings, the left ankle at the origin, its knee from Eq. 12
    x[X_PAPER] = 1.0 if paper else 0.0
    x[X_SIDE], x[X_KNEE], x[X_AX], x[X_AY] = 2.0, buf[B_TH + 1], 0.0, b[K.B_L3]
    t, code = 0.0, 0
    for half in range(2):
        code, t = _single_stance(b, c, p, buf, w, ev, y, t, t_max, rtol, atol, samp)
        if code != 0:
            break
        if abs(y[5] - y[6]) > counters[4]:
            counters[4] = abs(y[5] - y[6])
        out[O_T_HS_R if half == 0 else O_T_HS_L] = t
        out[O_THIGH_HS_R if half == 0 else O_THIGH_HS_L] = y[5]
        out[O_KNEE_HS_R if half == 0 else O_KNEE_HS_L] = y[2]
        hs, contact, step_m = heel_strike_effect(b, c, p, x, y, buf[B_YHS:B_YHS + n], buf[B_F0:B_F0 + NS], hso,
                                                 buf[B_PTS:B_PTS + 10], w)
        out[O_STEP1 + half] = step_m
        if hs != GO_ON:
            code = hs
            break
        released = contact == K.HS_RELEASED
        if not released:
            code, t = _double_stance(b, c, p, buf, w, ev, y, t, t_max, rtol, atol, samp)
            if code != 0:
                break
        kn, dkn = (y[8], y[9]) if knee_dof else (x[X_KNEE], 0.0)   # released: the landing knee's rate of the impact
        if half == 0:
            out[O_T_TO_L] = t
            out[O_TO_KNEE_L] = y[2]
            out[O_TO_ANKLE_L] = y[3]
        else:
            out[O_T_TO_R] = t
            _record_t4(b, out, y, kn, dkn, x[X_AX], x[X_AY], hso[0] if released else y[4])
        if not released:
            toe_off_effect(x, y)   # the front leg becomes the stance leg; the swing ankle starts at rest
    out[O_NSTEPS] = counters[0]
    out[O_NRHS] = counters[1]
    out[O_NSTEPS_DS] = counters[2]
    out[O_NRHS_DS] = counters[3]
    out[O_SHANK_PEAK] = counters[4]
    if counters[5] < math.inf:
        out[O_TOE_FORCE_MIN] = counters[5]
    return code


@njit(cache=True)
def _lane_block(B, C, body_index, P, param_index, paper, IC, t_max, rtol, atol, out, codes, lo, hi, S, dt_samp, ns):
    """Lanes lo..hi-1, one after the other, with one set of scratch arrays."""
    buf = np.empty(BUF)
    w = np.empty(K.WORK)
    ev = np.empty(MAX_EV, np.int64)
    for i in range(lo, hi):
        j = body_index[i]
        codes[i] = _cycle(B[j], C[j], P[param_index[i]], paper, IC[i], t_max, rtol, atol, out[i], buf, w, ev, S[i], dt_samp)
        ns[i] = int(buf[B_SST + 2])


@njit(cache=True, parallel=True)
def _run_lanes(B, C, body_index, P, param_index, paper, IC, t_max, rtol, atol, out, codes, block, S, dt_samp, ns):
    """The blocks of `block` lanes on numba's worker threads (`prange`)."""
    n = IC.shape[0]
    nblocks = (n + block - 1) // block
    for kb in prange(nblocks):
        lo = kb * block
        _lane_block(B, C, body_index, P, param_index, paper, IC, t_max, rtol, atol, out, codes, lo, min(n, lo + block),
                    S, dt_samp, ns)


# Batches smaller than this run in the calling thread (`_lane_block` per block) unless the caller asks
# for threads > 1: ≈ 0.5 ms CPU a lane, so a thread pool saves at most ≈ 0.5 s of wall time there
# against ≈ 8 CPU-s to compile the parallel engine once (a cold `ppclmp run`: the fit's batches are
# 1-800 lanes; a sweep's chunks are 2,000).
PARALLEL_MIN_LANES = 1000


# ==============================================================================================
# Public API
# ==============================================================================================

@lru_cache(maxsize=1024)
def _body_rows(male: bool, stature_m: float, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
    """`kernels.body_vector` and `chain_pack` of one subject (cached: callers such as the fit call
    `simulate_lanes` hundreds of times with the same subjects)."""
    b = K.body_vector(Subject("male" if male else "female", stature_m, mass_kg).body)
    b.setflags(write=False)  # as model.phases: chain_pack_kernel compiled once for both paths
    return b, K.chain_pack(b)


def _lane_bodies(male, stature_m, mass_kg):
    keys = np.stack([np.asarray(male, dtype=float), stature_m, mass_kg], axis=1)
    uniq, index = np.unique(keys, axis=0, return_inverse=True)
    B = np.empty((len(uniq), K.NB))
    C = np.empty((len(uniq), K.NC))
    for j, (male, st, ma) in enumerate(uniq):
        B[j], C[j] = _body_rows(bool(male), float(st), float(ma))
    B.setflags(write=False)  # read-only, as the reference path's (model.phases): one compile of each kernel for both
    C.setflags(write=False)
    return B, C, index.ravel().astype(np.int64)


def simulate_lanes(sex, stature_m, mass_kg, ic_deg, params: MuscleParams | None = None,
                   equations: str = "derived", t_max_s: float = 3.0, rtol: float = DEFAULT_RTOL,
                   atol: float = DEFAULT_ATOL, threads: int | None = None,
                   sample_dt_s: float | None = None, params_index=None, param_vectors=None) -> BatchResult:
    """Simulate n gait cycles at once: sex (n,) 'male'/'female' (or M/F, or bool: True = male),
    stature_m (n,), mass_kg (n,) (scalars broadcast), ic_deg (n, 6) = [θ11, θ21, θ22, θ̇11, θ̇21, θ̇22]
    in deg, deg/s (`model.IC_NAMES`), or (n, 8) with the front knee θ12, θ̇12 at t0 appended
    (`model.state.KNEE_IC_NAMES`; the yielding stance knee). Returns a `model.BatchResult`
    (engine "fast"; reasons as int codes inside, GaitCycle's strings on access).

    Same phase sequence, events and verdicts as `model.simulate_cycle` (see the module docstring);
    ``threads`` limits numba's worker threads (default: all). ``sample_dt_s``: also return the
    trajectory sampled every dt from t0 (`BatchResult.sample_theta_deg`); off by default (no cost).
    ``params`` may also be a sequence of MuscleParams with ``params_index`` (n,) naming each lane's.
    ``param_vectors`` (k, `kernels.NP`): the sets as `kernels.param_vector` rows instead of ``params``
    (which is then ignored; for callers that build many sets, e.g. the fit)."""
    P = _param_rows(params, param_vectors)
    if equations not in ("derived", "paper"):
        raise ModelInputError(f"equations={equations!r}: expected 'derived' or 'paper'")
    ic, male, st, ma = _lane_inputs(sex, stature_m, mass_kg, ic_deg)
    n = ic.shape[0]
    if not (t_max_s > 0 and rtol > 0 and atol > 0):
        raise ModelInputError("t_max_s, rtol, atol: expected positive numbers")
    if sample_dt_s is not None and not (math.isfinite(sample_dt_s) and sample_dt_s > 0):
        raise ModelInputError(f"sample_dt_s={sample_dt_s!r}: expected a positive number of seconds or None")
    B, C, index = _lane_bodies(male, st, ma)
    m = int(math.floor(t_max_s / sample_dt_s + 1e-9)) + 1 if sample_dt_s else 0
    S = np.full((n, m, 12), np.nan)
    ns = np.zeros(n, np.int64)
    if params_index is None:
        if len(P) != 1:
            raise ModelInputError("params_index: expected (n,) indices into params when params is a sequence")
        pidx = np.zeros(n, np.int64)
    else:
        pidx = np.asarray(params_index, dtype=np.int64).ravel()
        if pidx.shape != (n,) or (n and (pidx.min() < 0 or pidx.max() >= len(P))):
            raise ModelInputError(f"params_index: expected {n} indices in 0..{len(P) - 1}")
    P, pidx = _rows_for_bodies(P, pidx, B, index)
    out = np.empty((n, NO))
    codes = np.zeros(n, np.int64)
    if n:
        _run((B, C, index, P, pidx, equations == "paper", np.ascontiguousarray(np.radians(ic)), float(t_max_s),
              float(rtol), float(atol), out, codes), threads, S, float(sample_dt_s or 0.0), ns)
    samples = {}
    if sample_dt_s:
        np.degrees(S, out=S)
        samples = dict(sample_dt_s=float(sample_dt_s), sample_t_s=np.arange(m) * float(sample_dt_s),
                       sample_theta_deg=S[:, :, :6], sample_dtheta_deg_s=S[:, :, 6:], n_samples=ns)
    inputs = dict(sex=np.where(male, "male", "female").astype(object), stature_m=np.array(st), mass_kg=np.array(ma),
                  ic_deg=np.array(np.atleast_2d(np.asarray(ic_deg, dtype=float))))
    return _lane_results(out, codes, samples, inputs)


def _run(args, threads, S, dt_samp, ns) -> None:
    """The lanes of `args` (`_lane_block`'s leading arguments) in blocks: in the calling thread for a
    small batch (`PARALLEL_MIN_LANES`) or ``threads=1`` — the blocks of `_run_lanes` in order, the same
    numbers (each lane is independent), and no jitted loop (one more LLVM pass over the whole engine)
    —, else `_run_lanes` on ``threads`` of numba's worker threads (default all)."""
    n = args[6].shape[0]
    if (threads is None and n < PARALLEL_MIN_LANES) or (threads is not None and int(threads) <= 1):
        block = max(1, min(256, n // 4 or 1))
        for lo in range(0, n, block):
            _lane_block(*args, lo, min(n, lo + block), S, dt_samp, ns)
        return
    import numba
    old = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        _run_lanes(*args, max(1, min(256, n // (4 * numba.get_num_threads()) or 1)), S, dt_samp, ns)
    finally:
        numba.set_num_threads(old)


def _param_rows(params, param_vectors) -> np.ndarray:
    """The kernels' parameter rows (k, NP): from `param_vectors`, else from MuscleParams (one or a sequence)."""
    if param_vectors is not None:
        pv = np.ascontiguousarray(np.atleast_2d(np.asarray(param_vectors, dtype=float)))
        # NaN is a value of two slots: no push-off end, heel-off off
        if pv.ndim != 2 or pv.shape[1] != K.NP or not np.isfinite(np.delete(pv, [K.P_PUSH_END_RAD, K.P_HO_ANKLE],
                                                                             axis=1)).all():
            raise ModelInputError(f"param_vectors: expected a finite (k, {K.NP}) array of kernels.param_vector rows")
        return pv
    params = MuscleParams() if params is None else params
    plist = list(params) if isinstance(params, (list, tuple)) else [params]
    for q in plist:
        if not isinstance(q, MuscleParams):
            raise ModelInputError(f"params: expected model.MuscleParams (or a sequence of them), got {type(q).__name__}")
    return np.stack([K.param_vector(q) for q in plist])


def _rows_for_bodies(P, pidx, B, body_index):
    """Rows with a size reference (`kernels.for_body`) scaled once per (row, body) pair the lanes use;
    rows without one are left as they are (every lane's index then unchanged)."""
    scaled = P[:, K.P_SIZE_REF_KG] > 0.0
    if not scaled.any() or not len(pidx):
        return P, pidx
    pairs, inv = np.unique(np.stack([pidx, np.where(scaled[pidx], body_index, -1)], axis=1), axis=0,
                           return_inverse=True)
    rows = np.stack([K.for_body(P[i], B[j]) if j >= 0 else P[i] for i, j in pairs])
    return np.ascontiguousarray(rows), inv.ravel().astype(np.int64)


def _lane_inputs(sex, stature_m, mass_kg, ic_deg):
    """Checked lane inputs: ic (n, 8) in deg (θ12, θ̇12 = 0 appended to six values: Eq. 12) and the
    subjects broadcast to (n,)."""
    ic = np.asarray(ic_deg, dtype=float)
    if ic.ndim == 1:
        ic = ic[None, :]
    if ic.ndim != 2 or ic.shape[1] not in (6, 8):
        raise ModelInputError(f"ic_deg: expected shape (n, 6), or (n, 8) with θ12, θ̇12, got {np.shape(ic_deg)}")
    if ic.shape[1] == 6:
        ic = np.hstack([ic, np.zeros((ic.shape[0], 2))])   # the front knee straight at t0 (Eq. 12)
    n = ic.shape[0]
    if not np.all(np.isfinite(ic)):
        raise ModelInputError("ic_deg: expected finite numbers (deg, deg/s)")
    try:
        male = np.broadcast_to(_is_male(sex), (n,))
        st = np.broadcast_to(np.asarray(stature_m, dtype=float), (n,))
        ma = np.broadcast_to(np.asarray(mass_kg, dtype=float), (n,))
    except ValueError:
        raise ModelInputError(f"sex, stature_m, mass_kg: expected scalars or arrays of length {n}") from None
    return ic, male, st, ma


def _is_male(sex) -> np.ndarray:
    """sex as a male mask: booleans as they are; 'male'/'female' (M/F, any case) checked once per value."""
    arr = np.asarray(sex)
    if arr.dtype == bool:
        return arr
    values, index = np.unique(arr.astype(str), return_inverse=True)
    return (normalize_sex(values) == "male")[index.reshape(arr.shape)]


def _lane_results(out, codes, samples, inputs) -> BatchResult:
    """The lanes' `BatchResult` (deg, deg/s, s) from their output rows, reason codes and inputs."""
    n = len(codes)
    deg = np.degrees
    valid = codes == 0
    th0, dth0 = deg(out[:, O_TH0:O_TH0 + 6]), deg(out[:, O_DTH0:O_DTH0 + 6])
    th1, dth1 = deg(out[:, O_TH_END:O_TH_END + 6]), deg(out[:, O_DTH_END:O_DTH_END + 6])
    nan6 = np.full((n, 6), np.nan)
    err_th = np.where(valid[:, None], np.abs(th0 - th1), nan6)
    err_dth = np.where(valid[:, None], np.abs(dth0 - dth1), nan6)
    t_hs_r, t_to_l, t_hs_l, t_to_r = (out[:, k].copy() for k in (O_T_HS_R, O_T_TO_L, O_T_HS_L, O_T_TO_R))
    steps = np.where(np.isfinite(out[:, O_STEP2]), 0.5 * (out[:, O_STEP1] + out[:, O_STEP2]), np.nan)
    cycle_time = t_to_r.copy()
    speed = np.where(valid, (out[:, O_HIP_END] - out[:, O_HIP0]) / np.where(valid, cycle_time, 1.0), np.nan)
    ds_s = np.stack([t_to_l - t_hs_r, t_to_r - t_hs_l], axis=1)
    ds_pct = 100.0 * ds_s / cycle_time[:, None]
    to_knee = deg(np.stack([out[:, O_TO_KNEE_L], out[:, O_TH_END + 4]], axis=1))
    to_ankle = deg(np.stack([out[:, O_TO_ANKLE_L], out[:, O_TH_END + 5]], axis=1))
    return BatchResult(
        **inputs, **samples, engine="fast",
        double_stance_s=ds_s, double_stance_pct=ds_pct, contralateral_toe_off_pct=ds_pct.copy(),
        toe_off_knee_deg=to_knee, toe_off_ankle_deg=to_ankle, toe_force_min_n=out[:, O_TOE_FORCE_MIN].copy(),
        valid=valid, reason_code=codes, t_hs_right=t_hs_r, t_to_left=t_to_l, t_hs_left=t_hs_l, t_to_right=t_to_r,
        theta0_deg=th0, dtheta0_deg_s=dth0, theta_end_deg=th1, dtheta_end_deg_s=dth1,
        error_theta=err_th, error_dtheta=err_dth, step_length_m=steps, swing_time_s=t_hs_r,
        stance_time_s=t_to_r - t_hs_r, cycle_time_s=cycle_time, speed_m_s=speed,
        swing_shank_peak_deg_s=np.where(codes == R_EQ11, np.nan, deg(out[:, O_SHANK_PEAK])),
        thigh_rate_at_hs_deg_s=deg(out[:, [O_THIGH_HS_R, O_THIGH_HS_L]]),
        knee_at_hs_deg=deg(out[:, [O_KNEE_HS_R, O_KNEE_HS_L]]),
        steps=out[:, O_NSTEPS].astype(np.int64), rhs_evals=out[:, O_NRHS].astype(np.int64),
        steps_ds=out[:, O_NSTEPS_DS].astype(np.int64), rhs_evals_ds=out[:, O_NRHS_DS].astype(np.int64),
    )
