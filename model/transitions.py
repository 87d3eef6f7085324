"""Phase transitions of the PPCLMP cycle, written once for both paths (issue 15 item 1).

The readable path (`model.cycle`, `solve_ivp` events) and the fast engine (`model.engine`) both take
from here every tolerance that decides a transition, the contact rules at phase starts and the
heel-strike contact law; neither defines its own. docs/equations.md §4–5 states each rule.

Tolerances
    KNEE_EPS            a knee (or ankle at its target) this close to its stop is at it (rad, rad/s)
    KNEE_STOP_EPS       the same test inside the heel-strike impact (a straight trailing knee at its stop)
    GROUND_EPS_M        heel-strike / toe-stub events fire 1 nm below the ground, so a point that
                        starts on the ground at a phase start is not missed by rounding
    HEEL_RATE_EPS       a front-hip rate θ̇_f1 above −this after heel strike means the body stopped
    HEEL_DOWN_EPS_RAD   the trailing heel-down event fires at this foot pitch (toe up +)
    PITCH_RATE_EPS      a trailing-foot pitch rate above this at heel strike drives the heel down
    CONTACT_HORIZON_S / CONTACT_TOL_M   the contact rule at phase starts (below)
    ROCKER_MIN_PITCH_RAD a landing foot pitched up by less than this lands flat (no heel rocker)

Heel rocker (`heel_rocker_starts`, docs/equations.md §4)
    With MuscleParams.heel_rocker_ratio κ > 0 the landing foot strikes with its heel pinned and
    rolls flat about it, its pitch ψ = cf + κ·θ_f1 (cf fixed at heel strike) until ψ = 0 (the
    foot-flat event, `kernels.ds_foot_slap_kernel`); then the leg pivots about its ankle, L3 above
    the floor. Both paths decide with the same function whether the rocker starts.

Heel-strike contact law (`heel_strike_keeps_contact`)
    The rigid whole-body impact (`kernels.hs_impact_kernel`) gives the impulse P the ground must
    apply to keep the trailing toe (or flat foot) on the ground; P_y < 0 means it would have to
    pull. A real heel strike lasts a contact time τ (the heel pad's compression, ~10 ms), over
    which the trailing foot keeps carrying its pre-impact load F_y (the whole body's vertical
    ground reaction just before heel strike, `kernels.stance_foot_load_kernel`). The trailing
    contact is kept when the net vertical impulse over the contact is non-negative,

        P_y + F_y·τ ≥ 0,

    and released otherwise. τ = 0 is the rigid law (P_y ≥ 0), `MuscleParams.paper()`'s setting.
    The velocity jump itself is the rigid projection (τ is short against every phase), only the
    unilateral decision counts the finite load.

The landing knee in the impact (`heel_strike_effect`, with the yielding stance knee)
    MuscleParams.landing_knee_impulse_nms = J (kernels.P_HS_KNEE_LIMIT; < 0 in the vector: None,
    the rigid law): the landing knee's muscles transmit at most J N·m·s of impulsive moment; where
    the rigid lock needs more (|Λ_k| > J) the knee leaves the impact moving with ∓J across it, and
    double stance starts with that knee rate (y[9]); a straight knee's stop takes any extending
    impulse. docs/equations.md §4.

Effects (`ss_start`, `ss_effect`, `heel_strike_effect`, `ds_start`, `ds_effect`, `toe_off_effect`)
    What happens when an event fires, and at each phase start: the impacts (kernels), the modes
    that change (knee locked, ankle held/free/locked, the stance knee's mode, foot flat, rocker),
    the pivots that move, and the failure that ends the cycle. Both paths carry the discrete state
    as one float vector, the phase context x (`X_*` slots), and call these functions on it and on
    the continuous state y; they return GO_ON, PHASE_END (the phase ended as a gait goes on) or a
    reason code (`REASON_CODES`, the keys of `REASONS`).
"""
from __future__ import annotations

import math

from ._jit import njit

KNEE_EPS = 1e-12
KNEE_STOP_EPS = 1e-12
GROUND_EPS_M = 1e-9
HEEL_RATE_EPS = 1e-9
HEEL_DOWN_EPS_RAD = 1e-9
PITCH_RATE_EPS = 1e-9
ROCKER_MIN_PITCH_RAD = 1e-9

# Contact at a phase start. The swing toe leaves the ground at toe-off (Eq. 11 at t0; the closed
# chain at t2), the trailing foot is flat when double stance starts: the point starts *on* the ground
# with (nearly) zero velocity, and whether it goes into the ground is decided by its velocity and
# acceleration, not by the sign of a roundoff-size starting height — which a sign-change event would
# read, and which differs between integrators (constraint drift ~1e-8 m). The same rule decides in
# both paths: the point's quadratic motion over CONTACT_HORIZON_S from a height of exactly 0.
CONTACT_HORIZON_S = 2e-3
CONTACT_TOL_M = 1e-6          # a toe this close to the ground at toe-off is on it


@njit(cache=True, inline='always')
def moves_below(v, a, horizon, eps):
    """Does a point at 0 moving with velocity v and acceleration a go below −eps within the horizon?"""
    m = v * horizon + 0.5 * a * horizon * horizon
    if a > 0.0:
        ts = -v / a
        if 0.0 < ts < horizon:
            m = min(m, v * ts + 0.5 * a * ts * ts)
    return m < -eps


@njit(cache=True)
def toe_stubs_at_toe_off(h, v, a, ground_eps):
    """A swing toe that starts on the ground (within CONTACT_TOL_M) and moves into it (below
    −ground_eps within CONTACT_HORIZON_S), or starts below it, has stubbed at once."""
    if h > CONTACT_TOL_M:
        return False
    if h < -CONTACT_TOL_M:
        return True
    return moves_below(v, a, CONTACT_HORIZON_S, ground_eps)


@njit(cache=True)
def trailing_heel_comes_down(pitch_rate, pitch_accel):
    """The trailing foot starts double stance flat (pitch 0): does its heel come down (pitch above
    HEEL_DOWN_EPS_RAD within CONTACT_HORIZON_S)?"""
    return moves_below(-pitch_rate, -pitch_accel, CONTACT_HORIZON_S, HEEL_DOWN_EPS_RAD)


@njit(cache=True, inline='always')
def heel_strike_keeps_contact(impulse_y_ns, load_impulse_ns):
    """The heel-strike contact law: the trailing foot stays on the ground when the rigid impact's
    vertical impulse on it plus its pre-impact load over the contact time (F_y·τ, N·s) is ≥ 0."""
    return impulse_y_ns + load_impulse_ns >= 0.0


ANKLE_HELD, ANKLE_FREE, ANKLE_LOCKED = 0, 1, 2


@njit(cache=True)
def swing_ankle_start_mode(th3, dth3, target, early_return):
    """The swing ankle's mode at toe-off: locked if it is already at its target at rest; free (its
    return starts at once) if ``early_return`` and the return dorsiflexes the foot, which lifts the
    toe; otherwise held at its toe-off angle until the toe has cleared the ground (turning the foot
    toe-down while the toe is on the ground would push it into the floor)."""
    if abs(th3 - target) <= KNEE_EPS and abs(dth3) <= KNEE_EPS:
        return ANKLE_LOCKED
    if early_return and th3 < target:
        return ANKLE_FREE
    return ANKLE_HELD


@njit(cache=True)
def heel_rocker_starts(kappa, pitch):
    """Does the landing foot (pitch ψ at heel strike, toe up +) start a heel rocker? Only with the
    rocker on (κ > 0) and the toe up; a foot that lands flat pivots about its ankle at once."""
    return kappa > 0.0 and pitch > ROCKER_MIN_PITCH_RAD


# The yielding stance knee (MuscleParams.stance_knee_yield, docs/equations.md §3-4): the modes of
# `model.kernels` (SK_OFF: the paper's knee, locked where it landed; SK_LOCKED: at its extension
# stop; SK_FREE: the spring-damper), and its lock / unlock rule, one definition for both paths.
SK_OFF, SK_LOCKED, SK_FREE = 0, 1, 2


@njit(cache=True)
def stance_knee_mode(on, th, dth, free_accel):
    """The stance (or front) knee's mode at a phase start or after its unlock test: SK_OFF unless the
    yielding knee is on; SK_LOCKED at its extension stop (θ ≤ KNEE_EPS, not flexing, and the net
    torque would not flex it: the free knee's θ̈ ≤ 0); SK_FREE otherwise. Events: while free, it
    locks when θ falls to 0 (`kernels.stance_knee_lock_kernel` / `ds_impact_kernel(front_lock=True)`,
    a plastic impact); while locked, it unlocks when the free knee's θ̈ rises through 0."""
    if not on:
        return SK_OFF
    if th <= KNEE_EPS and dth <= 0.0 and free_accel <= 0.0:
        return SK_LOCKED
    return SK_FREE


# ----------------------------------------------------------------------------------------------
# The transition table: which events are active in each phase and mode (both paths call these).
# ----------------------------------------------------------------------------------------------
# Event codes. Single stance + swing: the swing heel / toe reach the ground, the stance leg falls
# back, the swing knee locks / unlocks (one-sided stop), the swing toe clears / the swing ankle
# reaches its target, the stance knee locks / unlocks at its stop. Double stance: the trailing toe
# unloads / the push-off is spent / the trailing heel comes down, the body stops, the trailing knee
# unlocks / locks, heel-off, the front foot lands flat (heel rocker), the front knee locks / unlocks.
EV_HEEL, EV_TOE, EV_SS_REVERSE, EV_SS_KNEE, EV_SS_UNLOCK, EV_TOE_CLEAR, EV_ANKLE, \
    EV_UNLOAD, EV_PUSH_END, EV_HEEL_DOWN, EV_DS_REVERSE, EV_DS_UNLOCK, EV_DS_KNEE, EV_HEEL_OFF, EV_FRONT_FLAT, \
    EV_SK_LOCK, EV_SK_UNLOCK, EV_FK_LOCK, EV_FK_UNLOCK, EV_SS_HEEL_OFF = range(20)
MAX_EV = 8   # the most events active at once


@njit(cache=True, inline='always')
def _add(ev, evdir, n, code, direction):
    ev[n], evdir[n] = code, direction
    return n + 1


@njit(cache=True)
def ss_active_events(knee_locked, one_sided, ankle_mode, ankle_below_target, sk, ev, evdir, heel_off_armed=False):
    """The active events of single stance + swing, in order (an earlier one wins a tie), with their
    directions (+1 rising, −1 falling through 0), into ev / evdir; returns how many. ankle_mode:
    ANKLE_HELD, ANKLE_FREE (direction toward the target) or ANKLE_LOCKED; sk: the stance knee's mode;
    heel_off_armed: heel-off is on and the stance foot still flat (EV_SS_HEEL_OFF: its ankle's
    dorsiflexion −(θ_s1 − θ_sk) rises through MuscleParams.heel_off_ankle_deg)."""
    n = _add(ev, evdir, 0, EV_HEEL, -1.0)
    n = _add(ev, evdir, n, EV_TOE, -1.0)
    n = _add(ev, evdir, n, EV_SS_REVERSE, 1.0)
    if not knee_locked:
        n = _add(ev, evdir, n, EV_SS_KNEE, -1.0)
    elif one_sided:
        n = _add(ev, evdir, n, EV_SS_UNLOCK, 1.0)
    if ankle_mode == ANKLE_HELD:
        n = _add(ev, evdir, n, EV_TOE_CLEAR, 1.0)
    elif ankle_mode == ANKLE_FREE:
        n = _add(ev, evdir, n, EV_ANKLE, 1.0 if ankle_below_target else -1.0)
    if sk == SK_FREE:
        n = _add(ev, evdir, n, EV_SK_LOCK, -1.0)
    elif sk == SK_LOCKED:
        n = _add(ev, evdir, n, EV_SK_UNLOCK, 1.0)
    if heel_off_armed:
        n = _add(ev, evdir, n, EV_SS_HEEL_OFF, 1.0)
    return n


@njit(cache=True)
def heel_off_at_start(on, ankle_dorsiflexion, heel_off_ankle):
    """Heel-off at a single-stance start: the flat stance foot's ankle is already dorsiflexed past
    MuscleParams.heel_off_ankle_deg (the gear's origin s0 is then the shank's inclination there)."""
    return on and ankle_dorsiflexion >= heel_off_ankle


@njit(cache=True)
def ds_active_events(on_rocker, foot_flat, push_off, push_end_set, knee_locked, fk, ev, evdir):
    """The active events of double stance, in order, as `ss_active_events`: the front foot's landing
    while on its heel rocker; heel-off while the trailing foot is flat, else the toe unloading, the
    push-off spent (if it has an end and is on) and the heel coming down; the body stopping; the
    trailing knee's unlock (at its stop) or lock; the front knee's lock / unlock (mode fk)."""
    n = 0
    if on_rocker:
        n = _add(ev, evdir, n, EV_FRONT_FLAT, -1.0)
    if foot_flat:
        n = _add(ev, evdir, n, EV_HEEL_OFF, -1.0)
    else:
        n = _add(ev, evdir, n, EV_UNLOAD, -1.0)
        if push_off and push_end_set:
            n = _add(ev, evdir, n, EV_PUSH_END, -1.0)
        n = _add(ev, evdir, n, EV_HEEL_DOWN, 1.0)
    n = _add(ev, evdir, n, EV_DS_REVERSE, 1.0)
    if knee_locked:
        n = _add(ev, evdir, n, EV_DS_UNLOCK, 1.0)
    else:
        n = _add(ev, evdir, n, EV_DS_KNEE, -1.0)
    if fk == SK_FREE:
        n = _add(ev, evdir, n, EV_FK_LOCK, -1.0)
    elif fk == SK_LOCKED:
        n = _add(ev, evdir, n, EV_FK_UNLOCK, 1.0)
    return n


# ----------------------------------------------------------------------------------------------
# Reasons a cycle is not a valid gait (the strings GaitCycle.reason and the batch results carry;
# REASON_CODES[i] is reason code i, 0 = valid).
# ----------------------------------------------------------------------------------------------
REASONS = {
    "eq11_no_solution": "Eq. 11 has no foot-on-ground solution for these initial conditions",
    "toe_stub": "the swing toe hit the ground before heel strike",
    "landed_behind": "the swing foot landed behind the stance foot",
    "stance_reversed": "the stance leg stopped and fell back before heel strike",
    "front_reversed": "the body stopped moving forward during double stance",
    "trailing_heel_down": "the trailing heel came back down instead of toe-off",
    "no_heel_strike": "no heel strike within the time limit",
    "no_toe_off": "no toe-off within the time limit",
    "chain_singular": "the double-stance chain reached a singular configuration",
    "heel_rocker_unfinished": "the front foot was still on its heel rocker when single stance began "
                              "(a single stance on the heel is not modelled)",
}
REASON_CODES: tuple = (None,) + tuple(REASONS)
_CODE = {name: i for i, name in enumerate(REASON_CODES) if name}
R_EQ11, R_TOE_STUB, R_LANDED_BEHIND, R_STANCE_REVERSED = (
    _CODE[k] for k in ("eq11_no_solution", "toe_stub", "landed_behind", "stance_reversed"))
R_FRONT_REVERSED, R_HEEL_DOWN, R_NO_HS, R_NO_TO, R_SINGULAR, R_ROCKER = (_CODE[k] for k in (
    "front_reversed", "trailing_heel_down", "no_heel_strike", "no_toe_off", "chain_singular", "heel_rocker_unfinished"))
GO_ON, PHASE_END = -1, 0   # an effect's outcome besides a reason code: the phase goes on / ended as a gait goes on

# ----------------------------------------------------------------------------------------------
# The phase context x: the discrete state of the phase both paths carry (a float vector of NX).
# ----------------------------------------------------------------------------------------------
# X_SIDE: the swing side (SS) / the front side (DS); X_KNEE: the stance / front knee held where it
# landed (its angle when y does not carry it); X_AX, X_AY: the stance ankle (SS) / the front pivot
# (DS: its ankle, or its heel on the rocker); X_TX, X_TY: the trailing toe (DS); X_KNEE_LOCKED: the
# swing (SS) / trailing (DS) knee at its stop; X_ANKLE_MODE (ANKLE_*) and X_ANKLE_LOCKED (held or
# locked: the right-hand side's view); X_PUSH: push-off on; X_PUSH_END: its end (rad, NaN: none);
# X_FOOT_FLAT: the trailing heel down; X_ROCKER_K, X_ROCKER_C: κ, c_f while on the heel rocker (0
# off); X_SK: the stance (SS) / front (DS) knee's mode (SK_*); X_PAPER: the printed equations.
# Heel-off (docs/equations.md §3, MuscleParams.heel_off_*): X_HO 1 while the single-stance foot is on
# its toe (X_TX, X_TY then hold that toe; the ankle X_AX, X_AY stays the flat foot's), X_HO_S0 the
# shank's inclination at heel-off (the gear's origin), X_HO_K, X_HO_W its ratio and ramp (rad);
# X_HO is still set at heel strike (the trailing foot's heel is up) until `ds_start` clears it.
X_PHASE, X_SIDE, X_KNEE, X_AX, X_AY, X_TX, X_TY, X_KNEE_LOCKED, X_ANKLE_LOCKED, X_PUSH, X_PAPER, \
    X_TOE_CLEAR, X_PUSH_END, X_FOOT_FLAT, X_ROCKER_K, X_ROCKER_C, X_SK, X_ANKLE_MODE, \
    X_HO, X_HO_S0, X_HO_K, X_HO_W = range(22)
NX = 22
PH_SS, PH_DS = 0, 1

# The effects call the kernels, which import this module's rules above: imported here, at the end
# of the rules, so that either module may be imported first.
from . import kernels as K  # noqa: E402


@njit(cache=True, inline='always')
def set_ankle_mode(x, mode):
    """The swing ankle's mode (ANKLE_*) into x, and the right-hand side's view of it (held or locked)."""
    x[X_ANKLE_MODE] = mode
    x[X_ANKLE_LOCKED] = 0.0 if mode == ANKLE_FREE else 1.0


@njit(cache=True, inline='always')
def ds_solve(b, c, p, x, knee_locked, foot_flat, sk, y, w):
    """`kernels.ds_solve_kernel` for the double-stance context x (its stops and knee mode overridable)."""
    return K.ds_solve_kernel(b, c, p, int(x[X_SIDE]), x[X_KNEE], x[X_AX], x[X_AY], x[X_TX], x[X_TY], x[X_ROCKER_K],
                             x[X_ROCKER_C], knee_locked, foot_flat, x[X_PUSH] != 0.0, K.BAUMGARTE_HZ, y, w, sk)


@njit(cache=True, inline='always')
def ss_rhs(b, c, p, x, y, out, oo, w):
    """ẏ of single stance + swing with context x into out[oo:oo+len(y)] (on the toe after heel-off)."""
    sk = int(x[X_SK])
    if x[X_HO] != 0.0:   # the stance foot on its toe (heel-off)
        K.ss_toe_rhs_kernel(b, c, p, int(x[X_SIDE]), x[X_KNEE], x[X_KNEE_LOCKED] != 0.0, x[X_ANKLE_LOCKED] != 0.0,
                            x[X_PAPER] != 0.0, x[X_HO_S0], y, out, oo, w, sk)
        return
    K.ss_rhs_kernel(b, c, p, int(x[X_SIDE]), x[X_KNEE], x[X_KNEE_LOCKED] != 0.0, x[X_ANKLE_LOCKED] != 0.0,
                    x[X_PAPER] != 0.0, y, out, oo, w, sk)


@njit(cache=True, inline='always')
def ds_rhs(b, c, p, x, y, out, oo, w):
    """ẏ of double stance with context x into out[oo:oo+len(y)]; False if the system is singular."""
    sk = int(x[X_SK])
    ok = ds_solve(b, c, p, x, x[X_KNEE_LOCKED] != 0.0, x[X_FOOT_FLAT] != 0.0, sk, y, w)
    for i in range(4):
        out[oo + i] = y[4 + i]
        out[oo + 4 + i] = w[K.W_DDQ + i]
    if sk != SK_OFF:
        out[oo + 8], out[oo + 9] = y[9], w[K.W_DDK]
    return ok


@njit(cache=True, inline='always')
def ss_shank(x, y):
    """The single-stance shank's inclination s = θ_s1 − θ_sk and its rate."""
    if y.shape[0] > 8:
        return y[0] - y[8], y[4] - y[9]
    return y[0] - x[X_KNEE], y[4]


@njit(cache=True, inline='always')
def ss_ankle(b, p, x, y):
    """The single-stance ankle (x, y) and its velocity: at X_AX, X_AY while the foot is flat, moving
    about the toe X_TX, X_TY after heel-off (`kernels.toe_ankle_kernel`)."""
    if x[X_HO] == 0.0:
        return x[X_AX], x[X_AY], 0.0, 0.0
    s, ds = ss_shank(x, y)
    ax, ay, vx, vy, _, _ = K.toe_ankle_kernel(b, p, x[X_HO_S0], x[X_TX], x[X_TY], s, ds, 0.0)
    return ax, ay, vx, vy


@njit(cache=True, inline='always')
def heel_off_armed(p, x):
    """Is the heel-off event active: heel-off on (not with the printed equations) and the foot still flat?"""
    return (not math.isnan(p[K.P_HO_ANKLE])) and x[X_PAPER] == 0.0 and x[X_HO] == 0.0


@njit(cache=True)
def phase_rhs(b, c, p, x, y, out, oo, w):
    """ẏ of the phase with context x into out[oo:oo+len(y)]; False if the double-stance system is singular."""
    if x[X_PHASE] == PH_SS:
        ss_rhs(b, c, p, x, y, out, oo, w)
        return True
    return ds_rhs(b, c, p, x, y, out, oo, w)


@njit(cache=True)
def ss_start(b, c, p, x, y, f0, w):
    """The start of single stance + swing (x: X_SIDE the swing side, X_KNEE, X_AX, X_AY, X_PAPER set):
    the swing knee at its stop (y[2], y[6] set to 0), the swing ankle's start mode, the stance
    knee's (`stance_knee_mode`; at its stop y[8:10] = 0), and the toe-off contact rule: R_TOE_STUB
    if the swing toe moves into the ground at once, else GO_ON. f0: scratch for ẏ (len(y))."""
    knee_locked = y[2] <= KNEE_EPS and y[6] <= 0.0
    set_ankle_mode(x, swing_ankle_start_mode(y[3], y[7], p[K.P_ANKLE_TARGET], p[K.P_ANKLE_EARLY] != 0.0))
    if knee_locked:
        y[2] = 0.0
        y[6] = 0.0
    sk = SK_OFF
    if y.shape[0] > 8:   # the yielding stance knee
        sk = stance_knee_mode(True, y[8], y[9], K.stance_free_accel_kernel(c, p, y[0], y[8], y[4], y[9], w)[1])
        if sk == SK_LOCKED:
            y[8], y[9] = 0.0, 0.0
    x[X_PHASE] = PH_SS
    x[X_SK] = sk
    x[X_KNEE_LOCKED] = 1.0 if knee_locked else 0.0
    x[X_TOE_CLEAR] = p[K.P_TOE_CLEARANCE]
    x[X_ROCKER_K], x[X_ROCKER_C] = 0.0, 0.0
    # heel-off: the foot starts flat, or on its toe if its ankle is already past the heel-off angle
    x[X_HO], x[X_HO_K], x[X_HO_W] = 0.0, p[K.P_HO_K], p[K.P_HO_W]
    shank0 = ss_shank(x, y)[0]
    x[X_HO_S0] = shank0
    _, _, x[X_TX], x[X_TY] = K.foot_points_kernel(b, x[X_AX], x[X_AY], 0.0)
    if heel_off_armed(p, x) and heel_off_at_start(True, -shank0, p[K.P_HO_ANKLE]):
        x[X_HO] = 1.0
    ss_rhs(b, c, p, x, y, f0, 0, w)
    cax, cay, _, _ = ss_ankle(b, p, x, y)
    th_, tv_, ta_ = K.swing_toe_motion(b, cax, cay, x[X_KNEE], y, f0)
    return R_TOE_STUB if toe_stubs_at_toe_off(th_, tv_, ta_, GROUND_EPS_M) else GO_ON


@njit(cache=True)
def ss_effect(e, b, c, p, x, y, yk, pts, w):
    """What single-stance event e does when it fires: the heel strike (PHASE_END, or R_LANDED_BEHIND
    if the swing heel (pts[6], from `kernels.swing_points_kernel` into pts) is not ahead of the stance
    heel), the toe stub and the stance leg falling back (their reasons), the swing knee's lock (a
    plastic impact) / unlock, the stance knee's lock (impact) / unlock, the swing toe cleared (the
    ankle's return starts), the swing ankle at its target (locked there). y, x change in place; yk
    is scratch (len(y)). Returns GO_ON, PHASE_END or a reason code."""
    if e == EV_HEEL:
        cax, cay, _, _ = ss_ankle(b, p, x, y)
        K.swing_points_kernel(b, cax, cay, x[X_KNEE], y, pts)
        shx, shy, stx, sty = K.foot_points_kernel(b, x[X_AX], x[X_AY], 0.0)
        return R_LANDED_BEHIND if pts[6] <= shx else PHASE_END
    if e == EV_TOE:
        return R_TOE_STUB
    if e == EV_SS_REVERSE:
        return R_STANCE_REVERSED
    if e == EV_SS_KNEE:
        if not K.swing_knee_impact_kernel(c, x[X_PAPER] != 0.0, y, yk, w):
            return R_SINGULAR
        for i in range(8):
            y[i] = yk[i]
        y[2] = 0.0
        x[X_KNEE_LOCKED] = 1.0
    elif e == EV_SS_UNLOCK:
        x[X_KNEE_LOCKED] = 0.0
    elif e == EV_SK_LOCK:   # the stance knee at its extension stop (plastic impact; on the toe chain after heel-off)
        if x[X_HO] != 0.0:
            K.toe_knee_lock_kernel(b, c, p, x[X_HO_S0], y, yk, w)
        else:
            K.stance_knee_lock_kernel(c, y, yk, w)
        for i in range(y.shape[0]):
            y[i] = yk[i]
        x[X_SK] = SK_LOCKED
    elif e == EV_SS_HEEL_OFF:   # the heel rises: the foot turns about its toe from here (no impact: ψ' = 0 here)
        x[X_HO] = 1.0
        x[X_HO_S0] = ss_shank(x, y)[0]
    elif e == EV_SK_UNLOCK:
        x[X_SK] = SK_FREE
    elif e == EV_TOE_CLEAR:
        set_ankle_mode(x, ANKLE_FREE)
    else:  # EV_ANKLE: the swing ankle reaches its target and locks
        y[3] = p[K.P_ANKLE_TARGET]
        y[7] = 0.0
        set_ankle_mode(x, ANKLE_LOCKED)
    return GO_ON


@njit(cache=True)
def heel_strike_effect(b, c, p, x, y, yhs, f0, hso, pts, w):
    """Heel strike (x: the single-stance context at the event): the landing leg's pivot (its heel
    if the heel rocker starts, `heel_rocker_starts`, else its ankle), the trailing foot's pre-impact
    load (the contact law), the whole body's plastic impact (`kernels.hs_impact_kernel`), and the
    state mapped into double stance, y = [q, q̇] (with the landing knee's [θ, θ̇] when y carries a
    knee: θ̇ = 0 with the rigid law, the impact's rate where it slips, P_HS_KNEE_LIMIT), or, if
    the trailing foot is released, into the next single stance.
    x becomes the double-stance context (X_SIDE the front side, X_KNEE the landing knee, X_AX, X_AY
    the front pivot, X_TX, X_TY the trailing toe, the rocker's κ, c_f); released, X_AX, X_AY, X_KNEE
    are the next stance's (X_SIDE its swing side). yhs, f0 scratch (len(y)), hso (6): the impact's
    rates. Returns (GO_ON, or R_SINGULAR, or R_ROCKER: released with the landing foot on its heel;
    the contact, kernels.HS_*; the step length, m)."""
    knee_dof = y.shape[0] > 8
    ax, ay, stance_knee = x[X_AX], x[X_AY], x[X_KNEE]
    heel_up = x[X_HO] != 0.0   # after heel-off the trailing foot is on its toe, its ankle moving
    cax, cay, cvx, cvy = ss_ankle(b, p, x, y)
    K.swing_points_kernel(b, cax, cay, stance_knee, y, pts)
    pitch_hs = y[1] - y[2] + y[3]
    rocker = heel_rocker_starts(p[K.P_ROCKER], pitch_hs)
    kappa = p[K.P_ROCKER] if rocker else 0.0
    cf = (pitch_hs - kappa * (y[1] - y[2] if knee_dof else y[1])) if rocker else 0.0   # ψ geared to the shank
    fax, fay = (pts[6], pts[7]) if rocker else (pts[4], pts[5])
    step_m = (fax + b[K.B_L6] if rocker else fax) - ax
    hx_, hy_, rtx, rty = K.foot_points_kernel(b, ax, ay, 0.0)
    front_knee = y[2]
    kn_hs = y[8] if knee_dof else stance_knee
    psi_r = K.heel_off_gear(p, x[X_HO_S0], y[0] - kn_hs)[0] if heel_up else 0.0   # θ_r3 = ψ − s
    q0, q1, q2, q3 = y[1], y[0], kn_hs, psi_r - (y[0] - kn_hs)
    for i in range(y.shape[0]):
        yhs[i] = y[i]
    ss_rhs(b, c, p, x, yhs, f0, 0, w)   # the trailing foot's pre-impact load (the contact law)
    aay = 0.0
    if heel_up:   # the ankle's vertical acceleration on the toe
        s_, ds_ = ss_shank(x, yhs)
        dds_ = f0[4] - (f0[9] if knee_dof else 0.0)
        aay = K.toe_ankle_kernel(b, p, x[X_HO_S0], x[X_TX], x[X_TY], s_, ds_, dds_)[5]
    load_impulse = K.stance_foot_load_kernel(b, cax, cay, stance_knee, yhs, f0, aay) * p[K.P_HS_CONTACT_S]
    knee_limit = p[K.P_HS_KNEE_LIMIT] if knee_dof else -1.0   # the landing knee's impact law (docs/equations.md §4)
    contact = K.hs_impact_kernel(b, cax, cay, stance_knee, yhs, rtx, rty, load_impulse, kappa, hso, w, cvx, cvy, heel_up,
                                 knee_limit)
    if contact < 0:
        return R_SINGULAR, contact, step_m
    if contact == K.HS_RELEASED and rocker:
        return R_ROCKER, contact, step_m
    y[0], y[1], y[2], y[3] = q0, q1, q2, q3
    if knee_dof:   # the landing knee: at rest after a rigid impact, flexing at hso[5] after a free one
        y[8], y[9] = front_knee, hso[5]
    if contact == K.HS_RELEASED:   # the trailing leg leaves the ground at heel strike
        y[4], y[5], y[6], y[7] = hso[0], hso[1], hso[2], -(hso[1] - hso[2])
    else:
        for i in range(4):
            y[4 + i] = hso[i]
    x[X_KNEE] = front_knee
    x[X_AX], x[X_AY], x[X_TX], x[X_TY] = fax, fay, rtx, rty
    if contact == K.HS_RELEASED:   # the landing leg is the next stance leg, the trailing one swings
        x[X_PHASE] = PH_SS
        x[X_SIDE] = 3 - x[X_SIDE]
    else:
        x[X_PHASE] = PH_DS
        x[X_PUSH_END] = p[K.P_PUSH_END_RAD]
        x[X_ROCKER_K], x[X_ROCKER_C] = kappa, cf
    return GO_ON, contact, step_m


@njit(cache=True)
def ds_start(b, c, p, x, y, f0, w):
    """The start of double stance (x from `heel_strike_effect`): the body stopped by the heel strike
    (R_FRONT_REVERSED), the trailing knee at its stop (the free knee would not flex), the push-off
    on (not yet spent), the front knee's mode (`stance_knee_mode`; at its stop y[8:10] = 0), the
    trailing heel staying down (`trailing_heel_comes_down`; its pitch rate then exactly 0). GO_ON,
    or R_FRONT_REVERSED, R_SINGULAR. f0: scratch for ẏ."""
    if K.ds_reverse_value(b, x[X_ROCKER_K], x[X_ROCKER_C], y) > -HEEL_RATE_EPS:
        return R_FRONT_REVERSED
    knee_dof = y.shape[0] > 8
    push_end = x[X_PUSH_END]
    knee_locked = False
    x[X_PUSH] = 1.0
    x[X_SK] = SK_OFF if not knee_dof else (SK_FREE if y[8] > KNEE_EPS or y[9] > 0.0 else SK_LOCKED)
    if y[2] <= KNEE_EPS and y[6] <= 0.0:
        if not ds_solve(b, c, p, x, False, False, int(x[X_SK]), y, w):
            return R_SINGULAR
        knee_locked = w[K.W_DDQ + 2] <= 0.0
    x[X_PUSH] = 1.0 if math.isnan(push_end) or y[3] > push_end else 0.0
    fk = SK_OFF
    if knee_dof:
        if not ds_solve(b, c, p, x, knee_locked, False, SK_FREE, y, w):
            return R_SINGULAR
        fk = stance_knee_mode(True, y[8], y[9], w[K.W_DDK])
        if fk == SK_LOCKED:
            y[8], y[9] = 0.0, 0.0
    x[X_SK] = fk
    x[X_KNEE_LOCKED] = 1.0 if knee_locked else 0.0
    x[X_FOOT_FLAT] = 0.0
    if not ds_rhs(b, c, p, x, y, f0, 0, w):
        return R_SINGULAR
    # (after heel-off in single stance, X_HO, the trailing heel is already up: no such test)
    if x[X_HO] == 0.0 and trailing_heel_comes_down(f0[1] - f0[2] + f0[3], f0[5] - f0[6] + f0[7]):
        x[X_FOOT_FLAT] = 1.0
        y[7] = y[6] - y[5]   # pitch rate exactly 0 (the heel-strike impact leaves it at roundoff)
    x[X_HO] = 0.0
    return GO_ON


@njit(cache=True, inline='always')
def _set_ds_rates(y, dq, fk):
    """An impact's double-stance rates into y: q̇ (4), and θ̇_fk with the free front knee."""
    for i in range(4):
        y[4 + i] = dq[i]
    if fk == SK_FREE:
        y[9] = dq[4]


@njit(cache=True)
def ds_effect(e, b, c, x, y, dqf, w):
    """What double-stance event e does when it fires: toe-off (PHASE_END; R_ROCKER while the front
    foot is still on its heel rocker), the trailing heel down and the body stopping (their reasons),
    the front foot landing flat (the foot-slap impact, the front pivot moved to its flat ankle, L6
    ahead of the heel and L3 above it, the rocker off; R_FRONT_REVERSED if the impact stopped the
    body), heel-off, the trailing knee's lock (impact) / unlock, the front knee's lock (impact) /
    unlock. y, x change in place; dqf scratch (5). GO_ON, PHASE_END or a reason code."""
    if e == EV_UNLOAD or e == EV_PUSH_END:
        return R_ROCKER if x[X_ROCKER_K] > 0.0 else PHASE_END
    if e == EV_HEEL_DOWN:
        return R_HEEL_DOWN
    if e == EV_DS_REVERSE:
        return R_FRONT_REVERSED
    fk = int(x[X_SK])
    if e == EV_FRONT_FLAT:   # the foot-slap impact; the front leg then pivots about its ankle
        if not K.ds_foot_slap_kernel(b, c, x[X_KNEE], x[X_AX], x[X_AY], x[X_TX], x[X_TY], x[X_ROCKER_K], x[X_ROCKER_C],
                                     x[X_KNEE_LOCKED] != 0.0, x[X_FOOT_FLAT] != 0.0, y, dqf, w, fk):
            return R_SINGULAR
        _set_ds_rates(y, dqf, fk)
        x[X_AX], x[X_AY] = x[X_AX] + b[K.B_L6], x[X_AY] + b[K.B_L3]
        x[X_ROCKER_K], x[X_ROCKER_C] = 0.0, 0.0
        return R_FRONT_REVERSED if K.ds_reverse_value(b, 0.0, 0.0, y) > -HEEL_RATE_EPS else GO_ON
    if e == EV_HEEL_OFF:
        x[X_FOOT_FLAT] = 0.0
    elif e == EV_DS_KNEE or e == EV_FK_LOCK:   # the trailing knee / the front knee at its stop
        if e == EV_DS_KNEE:
            y[2] = 0.0
            x[X_KNEE_LOCKED] = 1.0
        else:
            y[8] = 0.0
        if not K.ds_impact_kernel(b, c, x[X_KNEE], x[X_AX], x[X_AY], x[X_TX], x[X_TY], x[X_ROCKER_K], x[X_ROCKER_C],
                                  x[X_KNEE_LOCKED] != 0.0, x[X_FOOT_FLAT] != 0.0, y, dqf, w, fk, e == EV_FK_LOCK):
            return R_SINGULAR
        _set_ds_rates(y, dqf, fk)
        if e == EV_FK_LOCK:
            x[X_SK] = SK_LOCKED
    elif e == EV_FK_UNLOCK:
        x[X_SK] = SK_FREE
    else:   # EV_DS_UNLOCK
        x[X_KNEE_LOCKED] = 0.0
    return GO_ON


@njit(cache=True, inline='always')
def toe_off_effect(x, y):
    """The trailing leg's toe-off: the front leg becomes the stance leg (x's X_AX, X_AY, X_KNEE, from
    double stance, are its ankle and knee), the trailing leg swings (X_SIDE), its ankle at rest (the
    foot's mass sits at the ankle: nothing carries its rotation once the toe is off)."""
    x[X_SIDE] = 3 - x[X_SIDE]
    x[X_PHASE] = PH_SS
    y[7] = 0.0
