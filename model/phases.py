"""The phase dynamics of the PPCLMP model (§2.2–2.4), each from Lagrange's equations.

Two kinds of phase alternate (Fig. 2):

* `StanceSwing` — one leg in single stance, an inverted pendulum about its ankle with the foot
  flat and the knee locked (Eq. 3), the other leg in swing, a double pendulum from the hip with
  hip and knee springs (Eqs. 5–6) and the ankle returning to neutral. As in the paper the two are
  decoupled: the swing leg hangs from the hip as if it were fixed; the hip's motion is used only to
  place the swing foot above the ground.
* `DoubleStance` — the closed kinematic chain of Fig. 2(b, d): the front leg straight and its foot
  flat, pivoting about its ankle; the trailing leg rolling over its toe tip with a free knee and
  ankle; the two legs pinned together at the hip, where the upper body sits as a point mass.

States are in the paper's joint angles (radians inside, Eq. 7 order per leg), so joint torques
are directly the generalized forces. Every function here is pure: arrays in, arrays out.

Every equation is evaluated by the compiled kernels of `model.kernels` — the one definition that
the fast engine (`model.engine`) shares; these classes are the readable, object-shaped interface
that the reference path (`model.cycle.simulate_cycle`) and the physics tests use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import kernels as K
from .anthropometry import G_M_S2, Body
from .mechanics import Chain, Link
from .params import MuscleParams

HALF_PI = math.pi / 2


def _work() -> np.ndarray:
    return np.empty(K.WORK)


@lru_cache(maxsize=256)
def _body_arrays(body: Body) -> tuple[np.ndarray, np.ndarray]:
    b = K.body_vector(body)
    b.setflags(write=False)
    c = K.chain_pack(b)
    c.setflags(write=False)
    return b, c


def _singular():
    raise np.linalg.LinAlgError("singular double-stance / impact system")


def foot_points(body: Body, ankle_xy: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Heel and toe tip of the rigid foot (Fig. 1d) for an ankle position and foot pitch (toe up +)."""
    b, _ = _body_arrays(body)
    hx, hy, tx, ty = K.foot_points_kernel(b, float(ankle_xy[0]), float(ankle_xy[1]), float(pitch))
    return np.array([hx, hy]), np.array([tx, ty])


# --------------------------------------------------------------------------------------------
# Single stance + swing
# --------------------------------------------------------------------------------------------

def stance_chain(body: Body, ankle_xy) -> Chain:
    """Stance leg standing on its ankle: shank then thigh, the upper body M4 at the hip."""
    return Chain([Link(body.L2, body.M2), Link(body.L1, body.M1, body.M4)], ankle_xy)


def swing_chain(body: Body) -> Chain:
    """Swing leg hanging from the hip: thigh, then shank with the foot M3 as a point mass at the ankle."""
    return Chain([Link(body.L1, body.M1), Link(body.L2, body.M2, body.M3)])


def stance_angles(theta1: float, knee: float) -> np.ndarray:
    """Absolute link directions (shank, thigh) of a stance leg from hip flexion and a locked knee."""
    return np.array([theta1 - knee + HALF_PI, theta1 + HALF_PI])


def swing_angles(theta1: float, theta2: float) -> np.ndarray:
    return np.array([theta1 - HALF_PI, theta1 - theta2 - HALF_PI])


def paper_stance_coefficient(body: Body) -> float:
    """Eq. 3 as printed: θ̈ = c·sin θ with c = 6g(...)/(M2L2² + M1(L1+2L2)² + 12M4(L1+L2)²)."""
    return float(K.paper_stance_coefficient(_body_arrays(body)[0]))


def derived_stance_coefficient(body: Body) -> float:
    """Eq. 3 derived: the denominator is 12·I_ankle, I_ankle including each rod's own inertia:
    6g(...)/(4M2L2² + M1L1² + 3M1(L1+2L2)² + 12M4(L1+L2)²)."""
    return float(K.derived_stance_coefficient(_body_arrays(body)[0]))


@dataclass
class StanceSwing:
    """Left/right single stance + swing (Fig. 2a, 2c). State y (radians, rad/s):

    [θ_s1, θ_w1, θ_w2, θ_w3, θ̇_s1, θ̇_w1, θ̇_w2, θ̇_w3] — stance hip, swing hip, knee, ankle.
    ``knee_mode`` SK_OFF (the paper): the stance knee is locked at ``stance_knee`` (0 unless the leg
    landed with a bent knee). SK_LOCKED / SK_FREE (the yielding stance knee): y grows by
    [θ_sk, θ̇_sk], the knee at its extension stop or free with its spring-damper (the stance leg a
    2-link chain on its ankle). The swing knee is free until it locks, the swing ankle free until it
    reaches its target.
    """

    body: Body
    params: MuscleParams
    stance_side: int
    stance_ankle_xy: np.ndarray
    stance_knee: float = 0.0
    knee_locked: bool = False
    ankle_locked: bool = False
    equations: str = "derived"
    knee_mode: int = K.SK_OFF
    heel_off_s0: float | None = None

    def __post_init__(self):
        self.n = 8 if self.knee_mode == K.SK_OFF else K.NY_KNEE
        # heel-off (the forefoot rocker, docs/equations.md §3): the stance foot on its toe tip, the toe
        # where the flat foot's is (stance_ankle_xy stays the flat foot's ankle), pitch ψ(s; s0)
        self.toe = self.heel_off_s0 is not None
        self._s0 = float(self.heel_off_s0) if self.toe else 0.0
        self.stance = stance_chain(self.body, self.stance_ankle_xy)
        self.swing = swing_chain(self.body)
        self.swing_side = 3 - self.stance_side
        self._b, self._c = _body_arrays(self.body)
        self._p = K.for_body(K.param_vector(self.params), self._b)
        self._paper = self.equations == "paper"
        self._w = _work()
        self._ax, self._ay = float(self.stance_ankle_xy[0]), float(self.stance_ankle_xy[1])
        _, _, self._tx, self._ty = K.foot_points_kernel(self._b, self._ax, self._ay, 0.0)
        if self.toe:
            self.stance_toe = Chain([Link(self.body.foot_link_m, 0.0, self.body.M3), Link(self.body.L2, self.body.M2),
                                     Link(self.body.L1, self.body.M1, self.body.M4)], np.array([self._tx, self._ty]))

    # -- the stance ankle (fixed with the foot flat; moving about the toe after heel-off) --------
    def shank_of(self, y) -> tuple[float, float]:
        """The stance shank's inclination s = θ_s1 − θ_sk and its rate."""
        kn, dkn = self.knee_value(y)
        return float(y[0] - kn), float(y[4] - dkn)

    def ankle_motion(self, y, f=None) -> tuple[float, float, float, float, float, float]:
        """Stance ankle (x, y), velocity and acceleration (`kernels.toe_ankle_kernel`; at rest while flat)."""
        if not self.toe:
            return self._ax, self._ay, 0.0, 0.0, 0.0, 0.0
        s, ds = self.shank_of(y)
        dds = 0.0
        if f is not None:
            dds = float(f[4] - (f[9] if self.knee_mode != K.SK_OFF else 0.0))
        return K.toe_ankle_kernel(self._b, self._p, self._s0, self._tx, self._ty, s, ds, dds)

    def stance_pitch(self, y) -> float:
        """The stance foot's pitch ψ (toe up +): 0 while flat, ψ(s; s0) on the toe."""
        if not self.toe:
            return 0.0
        return float(K.heel_off_gear(self._p, self._s0, self.shank_of(y)[0])[0])

    def heel_off_value(self, y) -> float:
        """The heel-off event's value (rising through 0): the flat foot's ankle dorsiflexion −s past
        MuscleParams.heel_off_ankle_deg."""
        return float(-self.shank_of(y)[0] - self._p[K.P_HO_ANKLE])

    # -- dynamics (kernels.ss_*) -----------------------------------------------------------
    def stance_accel(self, th: float, dth: float) -> float:
        return float(K.stance_accel_kernel(self._c, float(self.stance_knee), float(th), float(dth), self._paper, self._w))

    def swing_mass_bias(self, th1, th2, dth1, dth2):
        """Mass matrix and bias of the swing leg in (θ_w1, θ_w2) (free knee)."""
        m00, m01, m10, m11, h0, h1 = K.swing_mass_bias_kernel(self._c, float(th1), float(th2), float(dth1), float(dth2), self._w)
        return np.array([[m00, m01], [m10, m11]]), np.array([h0, h1])

    def swing_accel_free(self, th1, th2, dth1, dth2) -> tuple[float, float]:
        return K.swing_accel_free_kernel(self._b, self._c, self._p, self.swing_side, self._paper,
                                         float(th1), float(th2), float(dth1), float(dth2), self._w)

    def swing_accel_locked(self, th1, th2, dth1) -> float:
        """Swing leg as one rigid pendulum with the knee locked at th2 (hip spring only)."""
        return float(K.swing_accel_locked_kernel(self._b, self._c, self._p, self.swing_side, self._paper,
                                                 float(th1), float(th2), float(dth1), self._w))

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(self.n)
        if self.toe:
            K.ss_toe_rhs_kernel(self._b, self._c, self._p, self.swing_side, float(self.stance_knee), self.knee_locked,
                                self.ankle_locked, self._paper, self._s0, np.ascontiguousarray(y, dtype=float), out, 0,
                                self._w, self.knee_mode)
            return out
        K.ss_rhs_kernel(self._b, self._c, self._p, self.swing_side, float(self.stance_knee), self.knee_locked,
                        self.ankle_locked, self._paper, np.ascontiguousarray(y, dtype=float), out, 0, self._w,
                        self.knee_mode)
        return out

    def knee_impact(self, y: np.ndarray) -> np.ndarray:
        """Lock the swing knee: plastic impact, angular momentum about the hip conserved."""
        out = np.array(y, dtype=float)
        if not K.swing_knee_impact_kernel(self._c, self._paper, np.ascontiguousarray(y, dtype=float), out, self._w):
            _singular()
        return out

    def reverse_value(self, y) -> float:
        """The stance-reversal event's value (`kernels.ss_reverse_value`)."""
        vax = self.ankle_motion(y)[2]
        return float(K.ss_reverse_value(self._b, np.ascontiguousarray(y, dtype=float), vax, self.toe,
                                        float(self.stance_knee)))

    def knee_value(self, y) -> tuple[float, float]:
        """The stance knee's flexion and rate (rad, rad/s): the state's, or the locked ``stance_knee``."""
        return (float(y[8]), float(y[9])) if self.knee_mode != K.SK_OFF else (float(self.stance_knee), 0.0)

    def stance_knee_lock(self, y: np.ndarray) -> np.ndarray:
        """Lock the yielding stance knee at its extension stop: plastic impact, the stance leg's
        angular momentum about its ankle conserved (`kernels.stance_knee_lock_kernel`)."""
        out = np.empty(K.NY_KNEE)
        if self.toe:
            K.toe_knee_lock_kernel(self._b, self._c, self._p, self._s0, np.ascontiguousarray(y, dtype=float), out, self._w)
            return out
        K.stance_knee_lock_kernel(self._c, np.ascontiguousarray(y, dtype=float), out, self._w)
        return out

    def free_stance_knee_accel(self, y: np.ndarray) -> float:
        """θ̈_sk the stance knee would have if it were free, at its current rate (the unlock test)."""
        if self.toe:
            return float(K.toe_free_knee_accel(self._b, self._c, self._p, self._s0, np.ascontiguousarray(y, dtype=float),
                                               self._w))
        return float(K.stance_free_accel_kernel(self._c, self._p, float(y[0]), float(y[8]), float(y[4]),
                                                float(y[9]), self._w)[1])

    def stance_mass_matrix(self, y: np.ndarray) -> np.ndarray:
        """The stance leg's mass matrix in [θ_s1, θ_sk] (free knee; on the toe after heel-off)."""
        if self.toe:
            m00, m01, m11, _, _ = K.ss_toe_mass_bias(self._b, self._c, self._p, self._s0, float(y[0]), float(y[8]),
                                                     0.0, 0.0, self._w)
            return np.array([[m00, m01], [m01, m11]])
        m00, m01, m11, _, _ = K.stance_knee_mass_bias(self._c, float(y[0]), float(y[8]), 0.0, 0.0, self._w)
        return np.array([[m00, m01], [m01, m11]])

    def free_knee_accel(self, y: np.ndarray) -> float:
        """θ̈_w2 the knee would have if it were free (for a one-sided stop: > 0 means it leaves)."""
        return self.swing_accel_free(y[1], y[2], y[5], 0.0)[1]

    def toe_motion(self, y: np.ndarray) -> tuple[float, float, float]:
        """Height (m), vertical velocity (m/s) and acceleration (m/s²) of the swing toe."""
        y = np.ascontiguousarray(y, dtype=float)
        ax, ay = self.ankle_motion(y)[:2]
        return K.swing_toe_motion(self._b, ax, ay, float(self.stance_knee), y, self.rhs(0.0, y))

    def foot_load(self, y: np.ndarray) -> float:
        """Vertical ground reaction (N) on the stance foot: Newton's law for the whole body
        (`kernels.stance_foot_load_kernel`), the pre-impact load of the heel-strike contact law."""
        y = np.ascontiguousarray(y, dtype=float)
        f = self.rhs(0.0, y)
        ax, ay, _, _, _, aay = self.ankle_motion(y, f)
        return float(K.stance_foot_load_kernel(self._b, ax, ay, float(self.stance_knee), y, f, aay))

    def heel_toe_heights(self, y: np.ndarray) -> tuple[float, float]:
        """Heights (m) of the swing heel and toe: the heel-strike and toe-stub event functions."""
        ax, ay = self.ankle_motion(y)[:2]
        return K.swing_heel_toe_y(self._b, ax, ay, float(self.stance_knee), np.ascontiguousarray(y, dtype=float))

    # -- geometry ------------------------------------------------------------------------
    def hip_of(self, y) -> np.ndarray:
        """The hip for the phase state y."""
        ax, ay = self.ankle_motion(y)[:2]
        return np.array(K.stance_hip(self._b, ax, ay, float(self.knee_value(y)[0]), float(y[0])))

    def swing_points(self, y: np.ndarray) -> dict[str, np.ndarray]:
        o = np.empty(10)
        ax, ay = self.ankle_motion(y)[:2]
        K.swing_points_kernel(self._b, ax, ay, float(self.stance_knee), np.ascontiguousarray(y, dtype=float), o)
        return {"hip": o[0:2], "knee": o[2:4], "ankle": o[4:6], "heel": o[6:8], "toe": o[8:10]}

    def joint_angles(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ_s and θ̇_s (Eqs. 7–8, radians) for this phase's state."""
        ths, th1, th2, th3, dths, dth1, dth2, dth3 = y[:8]
        kn, dkn = self.knee_value(y)
        st = [ths, kn, -(ths - kn)]
        dst = [dths, dkn, -(dths - dkn)]
        if self.toe:   # θ_s3 = ψ(s) − s on the toe
            psi, d1, _ = K.heel_off_gear(self._p, self._s0, float(ths - kn))
            st[2] = psi - (ths - kn)
            dst[2] = (d1 - 1.0) * (dths - dkn)
        sw, dsw = [th1, th2, th3], [dth1, dth2, dth3]
        if self.stance_side == 1:
            return np.array(st + sw), np.array(dst + dsw)
        return np.array(sw + st), np.array(dsw + dst)

    def energy(self, y: np.ndarray) -> tuple[float, float]:
        """(stance, swing) mechanical energy in J, gravity from the ground and the hip; each is
        conserved separately when the swing springs are the only torques (the paper's decoupling)."""
        ths, th1, th2, _, dths, dth1, dth2, _ = y[:8]
        kn, dkn = self.knee_value(y)
        a = stance_angles(ths, kn)
        if self.toe:   # the chain from the toe: the foot link (M3 at the ankle) geared to the shank
            psi, d1, _ = K.heel_off_gear(self._p, self._s0, float(ths - kn))
            at = np.array([math.pi - self.body.foot_link_angle_rad + psi, a[0], a[1]])
            dat = np.array([d1 * (dths - dkn), dths - dkn, dths])
            e_st = self.stance_toe.kinetic_energy(at, dat) + self.stance_toe.potential_energy(at) \
                + self.stance_toe.total_mass * G_M_S2 * self.stance_toe.pivot[1]
        else:
            e_st = self.stance.kinetic_energy(a, np.array([dths - dkn, dths])) + self.stance.potential_energy(a) \
                + self.stance.total_mass * G_M_S2 * self.stance.pivot[1]
        if self.knee_mode != K.SK_OFF:
            e_st += 0.5 * self._p[K.P_SK_K] * (kn - self._p[K.P_SK_REST]) ** 2
        aw = swing_angles(th1, th2)
        daw = np.array([dth1, dth1 - dth2])
        p, w = self.params, self.swing_side
        springs = 0.5 * p.k(w, 1, 3) * (th1 - p.rest_rad(w, 1, 3)) ** 2 + 0.5 * p.k(w, 2, 3) * (th2 - p.rest_rad(w, 2, 3)) ** 2
        e_sw = self.swing.kinetic_energy(aw, daw) + self.swing.potential_energy(aw) + springs
        return e_st, e_sw


# --------------------------------------------------------------------------------------------
# Double stance
# --------------------------------------------------------------------------------------------

@dataclass
class DoubleStance:
    """The closed kinematic chain of double stance (Fig. 2b, 2d; the paper's Appendix A, derived).

    Coordinates q = [θ_f1, θ_r1, θ_r2, θ_r3] (front hip; trailing hip, knee, ankle), state
    y = [q, q̇]. Bodies: the front leg, straight (knee locked at ``front_knee``) with its foot flat,
    pivoting about its ankle, carrying the upper body M4 at the hip; the trailing foot (M3 at the
    ankle), shank and thigh, a chain from the trailing toe tip. Constraint: both chains end at the
    same hip (2 equations), so 2 degrees of freedom remain (1 while the trailing knee is at its
    stop). While ``foot_flat`` the trailing heel is down too (pitch θ_r1 − θ_r2 + θ_r3 = 0): the
    trailing leg then pivots about its ankle, 1 degree of freedom (0 with the knee at its stop),
    until the free chain would lift the heel (heel-off). Torques: hip springs k_i12 on both thighs
    (against the upright trunk), the trailing
    knee spring k_r22, the push-off T_r32 = r·M0 plantar-flexing the trailing ankle (Eq. 4), part of
    it flexing the knee if ``push_off_knee_fraction`` > 0.

    ``front_knee_mode`` SK_LOCKED / SK_FREE (the yielding stance knee): the front knee is a state,
    y = [q, q̇, θ_fk, θ̇_fk] — at its extension stop, or free with the stance-knee spring-damper (a
    fifth coordinate; the front block of the KKT system is 2×2). The (q, q̇) methods then take
    q = [θ_f1, θ_r1, θ_r2, θ_r3, θ_fk] and q̇ alike.
    """

    body: Body
    params: MuscleParams
    front_side: int
    front_ankle_xy: np.ndarray
    rear_toe_xy: np.ndarray
    front_knee: float = 0.0
    knee_locked: bool = False
    push_off: bool = True
    baumgarte_hz: float = 20.0
    foot_flat: bool = False
    rocker_ratio: float = 0.0
    rocker_c: float = 0.0
    front_knee_mode: int = K.SK_OFF

    def __post_init__(self):
        b = self.body
        self.n = 8 if self.front_knee_mode == K.SK_OFF else K.NY_KNEE
        self.rear_side = 3 - self.front_side
        self.rocker = self.rocker_ratio > 0.0
        if self.rocker:  # on the heel rocker: front_ankle_xy is the heel contact point
            self.front = Chain([Link(math.hypot(b.L6, b.L3), 0.0, b.M3), Link(b.L2, b.M2), Link(b.L1, b.M1, b.M4)],
                               self.front_ankle_xy)
        else:
            self.front = Chain([Link(b.L2, b.M2), Link(b.L1, b.M1, b.M4)], self.front_ankle_xy)
        self.rear = Chain([Link(b.foot_link_m, 0.0, b.M3), Link(b.L2, b.M2), Link(b.L1, b.M1)], self.rear_toe_xy)
        # ȧ = S q̇ for the link angles a of [front shank, front thigh, rear foot, rear shank, rear thigh].
        self._S = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0, 1, -1, 1], [0, 1, -1, 0], [0, 1, 0, 0]], dtype=float)
        self._b, self._c = _body_arrays(b)
        self._p = K.for_body(K.param_vector(self.params), self._b)
        self._w = _work()

    def _knee(self, q) -> float:
        return float(q[4]) if len(q) > 4 else float(self.front_knee)

    def angles(self, q: np.ndarray) -> np.ndarray:
        a = np.empty(5)
        K.ds_angles(self._b, self._knee(q), np.ascontiguousarray(q[:4], dtype=float), a)
        return a

    def front_pitch(self, q0: float, knee: float | None = None) -> float:
        """The front foot's pitch ψ (toe up +): cf + κ·θ_f1 on the heel rocker (cf + κ·(θ_f1 − θ_fk), the
        shank's inclination, with the yielding knee: pass ``knee``), 0 once flat (`kernels.rocker_pitch`)."""
        if not self.rocker:
            return 0.0
        return float(self.rocker_c + self.rocker_ratio * (q0 if knee is None else q0 - knee))

    def pitch_of(self, y) -> float:
        """The front foot's pitch for the phase state y (the foot-flat event's value)."""
        return self.front_pitch(y[0], y[8] if len(y) > 8 else None)

    def _front_angles(self, q, dq):
        """Directions and rates of the front chain's links (heel→ankle link first on the rocker)."""
        a = self.angles(q)[:2]
        dk = float(dq[4]) if len(dq) > 4 else 0.0
        if not self.rocker:
            return a, np.array([dq[0] - dk, dq[0]])
        aF = self.front_pitch(q[0], q[4] if len(q) > 4 else None) + math.atan2(self.body.L3, self.body.L6)
        return np.array([aF, a[0], a[1]]), np.array([self.rocker_ratio * (dq[0] - dk), dq[0] - dk, dq[0]])

    def _args(self):
        return (self._b, self._c, float(self.front_knee), float(self.front_ankle_xy[0]), float(self.front_ankle_xy[1]),
                float(self.rear_toe_xy[0]), float(self.rear_toe_xy[1]), float(self.rocker_ratio), float(self.rocker_c))

    def _y(self, q, dq) -> np.ndarray:
        """The kernels' state [q, q̇] (8), or [q, q̇, θ_fk, θ̇_fk] (10) from 5-coordinate q, q̇."""
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        if len(q) > 4:
            return np.concatenate([q[:4], dq[:4], [q[4], dq[4]]])
        return np.concatenate([q, dq])

    @staticmethod
    def split(y):
        """(q, q̇) of the state y, 5 coordinates with the front knee when y carries it."""
        y = np.asarray(y, dtype=float)
        if len(y) > 8:
            return np.append(y[:4], y[8]), np.append(y[4:8], y[9])
        return y[:4], y[4:]

    def _system(self, q, dq):
        """Mass matrix, bias, constraint Jacobian and constraint bias in the 4 coordinates, and the hip gap."""
        w = self._w
        y = self._y(q, dq)
        gx, gy = K.ds_system_kernel(*self._args(), y, w, int(self.front_knee_mode) if len(y) > 8 else K.SK_OFF)
        return (w[K.W_MQ:K.W_MQ + 16].reshape(4, 4).copy(), w[K.W_HQ:K.W_HQ + 4].copy(),
                w[K.W_GQ:K.W_GQ + 8].reshape(2, 4).copy(), w[K.W_GAM:K.W_GAM + 2].copy(), np.array([gx, gy]))

    def mass_matrix(self, y: np.ndarray) -> np.ndarray:
        """The chain's mass matrix in q (4×4), or in [θ_f1, θ_r1, θ_r2, θ_r3, θ_fk] (5×5) with the free
        front knee (the front and trailing blocks uncoupled: the legs meet only through the hip closure)."""
        y = np.ascontiguousarray(y, dtype=float)
        w = self._w
        K.ds_system_kernel(*self._args(), y, w, int(self.front_knee_mode))
        m = w[K.W_MQ:K.W_MQ + 16].reshape(4, 4).copy()
        if self.front_knee_mode != K.SK_FREE:
            return m
        m5 = np.zeros((5, 5))
        m5[:4, :4] = m
        m5[0, 4] = m5[4, 0] = w[K.W_MFK]
        m5[4, 4] = w[K.W_MFK + 1]
        return m5

    def torques(self, q, dq, push_off: bool | None = None) -> np.ndarray:
        push = self.push_off if push_off is None else push_off
        K.ds_torques_kernel(self._b, self._p, self.front_side, bool(push), self._y(q, dq), self._w)
        return self._w[K.W_TAU:K.W_TAU + 4].copy()

    def _solve(self, y, locked, flat=None, sk=None):
        flat = self.foot_flat if flat is None else flat
        sk = self.front_knee_mode if sk is None else sk
        if not K.ds_solve_kernel(self._b, self._c, self._p, self.front_side, float(self.front_knee),
                                 float(self.front_ankle_xy[0]), float(self.front_ankle_xy[1]),
                                 float(self.rear_toe_xy[0]), float(self.rear_toe_xy[1]), float(self.rocker_ratio),
                                 float(self.rocker_c), bool(locked), bool(flat),
                                 self.push_off, float(self.baumgarte_hz), y, self._w, int(sk)):
            _singular()

    def solve(self, q, dq, knee_locked: bool | None = None, foot_flat: bool | None = None):
        """q̈ and the hip constraint force λ (N, acting on the front chain; −λ on the trailing one);
        q̈ has θ̈_fk appended when q has the front knee."""
        locked = self.knee_locked if knee_locked is None else knee_locked
        self._solve(self._y(q, dq), locked, foot_flat)
        w = self._w
        ddq = w[K.W_DDQ:K.W_DDQ + 4].copy()
        if len(q) > 4:
            ddq = np.append(ddq, w[K.W_DDK])
        return ddq, w[K.W_LAM:K.W_LAM + 2].copy()

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        q, dq = self.split(y)
        ddq, _ = self.solve(q, dq)
        if len(y) > 8:
            return np.concatenate([dq[:4], ddq[:4], [dq[4], ddq[4]]])
        return np.concatenate([dq, ddq])

    def impact(self, q: np.ndarray, dq: np.ndarray, knee_locked: bool | None = None,
               foot_flat: bool | None = None, front_lock: bool = False) -> np.ndarray:
        """Velocities after heel strike (or a knee lock; ``front_lock``: the free front knee locking
        at its extension stop): the plastic projection onto the chain (5 with the free front knee)."""
        locked = self.knee_locked if knee_locked is None else knee_locked
        flat = self.foot_flat if foot_flat is None else foot_flat
        y = self._y(q, dq)
        out = np.empty(5)
        if not K.ds_impact_kernel(*self._args(), bool(locked), bool(flat), y, out, self._w,
                                  int(self.front_knee_mode), bool(front_lock)):
            _singular()
        return out if self.front_knee_mode == K.SK_FREE else out[:4]

    def foot_slap(self, y: np.ndarray) -> np.ndarray:
        """Velocities after the front foot lands flat at the end of its heel rocker (`ds_foot_slap_kernel`),
        [q̇⁺] or [q̇⁺, θ̇_fk⁺] with the free front knee."""
        out = np.empty(5)
        if not K.ds_foot_slap_kernel(*self._args()[:7], float(self.rocker_ratio), float(self.rocker_c),
                                     bool(self.knee_locked), bool(self.foot_flat), np.ascontiguousarray(y, dtype=float),
                                     out, self._w, int(self.front_knee_mode)):
            _singular()
        return out if self.front_knee_mode == K.SK_FREE else out[:4]

    def reverse_value(self, y) -> float:
        """The body-stopped event's value (`kernels.ds_reverse_value`; the rocker's state as now)."""
        return float(K.ds_reverse_value(self._b, float(self.rocker_ratio) if self.rocker else 0.0, float(self.rocker_c),
                                        np.ascontiguousarray(y, dtype=float)))

    def knee_value(self, y) -> tuple[float, float]:
        """The front knee's flexion and rate (rad, rad/s)."""
        return (float(y[8]), float(y[9])) if len(y) > 8 else (float(self.front_knee), 0.0)

    def free_front_knee_accel(self, y: np.ndarray) -> float:
        """θ̈_fk the front knee would have if it were free (the unlock test at its stop)."""
        self._solve(np.ascontiguousarray(y, dtype=float), self.knee_locked, sk=K.SK_FREE)
        return float(self._w[K.W_DDK])

    def toe_force_y(self, y: np.ndarray) -> float:
        """The trailing toe's normal force (N) for the phase state y."""
        y = np.ascontiguousarray(y, dtype=float)
        self._solve(y, self.knee_locked)
        return float(K.ds_toe_force_kernel(self._b, y, self._w)[1])

    def flat_ankle_xy(self) -> np.ndarray:
        """Where the front ankle is once the foot is flat: L6 ahead of the heel, L3 above it."""
        return np.asarray(self.front_ankle_xy, dtype=float) + np.array([self.body.L6, self.body.L3])

    def toe_force(self, q, dq) -> np.ndarray:
        """Ground reaction (N) on the trailing toe: Newton's law for the trailing chain."""
        y = self._y(q, dq)
        self._solve(y, self.knee_locked)
        return np.array(K.ds_toe_force_kernel(self._b, y, self._w))

    def free_knee_accel(self, y: np.ndarray) -> float:
        return float(self.solve(*self.split(y), knee_locked=False)[0][2])

    def free_pitch_accel(self, y: np.ndarray) -> float:
        """The trailing foot's pitch acceleration (toe up +) if its heel were free: < 0, the heel lifts."""
        ddq = self.solve(*self.split(y), foot_flat=False)[0]
        return float(ddq[1] - ddq[2] + ddq[3])

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        a = self.angles(q)
        jf = self.front.joints(self._front_angles(q, np.zeros(4))[0])
        if self.rocker:
            jf = jf[1:]  # from the ankle up, the heel being the pivot
        jr = self.rear.joints(a[2:])
        b = self.body
        rear_pitch = q[1] - q[2] + q[3]
        heel_r, toe_r = foot_points(b, jr[1], rear_pitch)
        heel_f, toe_f = foot_points(b, jf[0], self.front_pitch(q[0], q[4] if len(q) > 4 else None))
        return {"hip": jf[2], "front_knee": jf[1], "front_ankle": jf[0], "front_heel": heel_f, "front_toe": toe_f,
                "rear_knee": jr[2], "rear_ankle": jr[1], "rear_heel": heel_r, "rear_toe": toe_r}

    def joint_angles(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, dq = y[:4], y[4:8]
        kn, dkn = self.knee_value(y)
        # the front ankle: θ_f3 = ψ − (θ_f1 − θ_f2), ψ = 0 once flat, cf + κ·θ_f1 on the rocker
        kappa = self.rocker_ratio if self.rocker else 0.0
        if len(y) > 8:   # the foot geared to the shank θ_f1 − θ_fk
            fr = [q[0], kn, self.front_pitch(q[0], kn) - (q[0] - kn)]
            dfr = [dq[0], dkn, (kappa - 1.0) * (dq[0] - dkn)]
        else:
            fr = [q[0], kn, self.front_pitch(q[0]) - (q[0] - kn)]
            dfr = [dq[0], dkn, kappa * dq[0] - dq[0] + dkn]
        rr, drr = list(q[1:]), list(dq[1:])
        if self.front_side == 1:
            return np.array(fr + rr), np.array(dfr + drr)
        return np.array(rr + fr), np.array(drr + dfr)

    def energy(self, y: np.ndarray) -> float:
        """Kinetic + gravity (from the ground) + spring energy (J); conserved without push-off/damping."""
        q, dq = self.split(y)
        a, da = self.angles(q), self._S @ dq[:4]
        af, daf = self._front_angles(q, dq)
        p, f, r = self.params, self.front_side, self.rear_side
        e = self.front.kinetic_energy(af, daf) + self.rear.kinetic_energy(a[2:], da[2:])
        e += self.front.potential_energy(af) + self.front.total_mass * G_M_S2 * self.front.pivot[1]
        e += self.rear.potential_energy(a[2:]) + self.rear.total_mass * G_M_S2 * self.rear.pivot[1]
        e += 0.5 * p.k(f, 1, 2) * (q[0] - p.rest_rad(f, 1, 2)) ** 2
        e += 0.5 * p.k(r, 1, 2) * (q[1] - p.rest_rad(r, 1, 2)) ** 2
        e += 0.5 * p.k(r, 2, 2) * (q[2] - p.rest_rad(r, 2, 2)) ** 2
        if len(q) > 4:   # the yielding front knee's spring
            e += 0.5 * self._p[K.P_SK_K] * (q[4] - self._p[K.P_SK_REST]) ** 2
        return float(e)


def heel_strike(body: Body, stance_ankle_xy, stance_knee: float, y: np.ndarray, rear_toe_xy,
                load_impulse_ns: float = 0.0, rocker_ratio: float = 0.0, ankle_velocity=(0.0, 0.0),
                heel_up: bool = False, landing_knee_impulse_nms: float | None = None) -> tuple[str, np.ndarray]:
    """Heel strike as a plastic impact of the whole body with unilateral ground contacts
    (`kernels.hs_impact_kernel`): ("toe" | "flat", double-stance q̇) while the trailing foot stays on
    the ground on its toe or flat, ("released", single-stance + swing rates) when the contact law
    (`model.transitions.heel_strike_keeps_contact`, with load_impulse_ns = F_y·τ) releases it, so
    that the trailing leg leaves the ground at heel strike. rocker_ratio κ > 0: the landing heel is
    pinned (the foot starts its heel rocker), else the landing ankle. After heel-off (``heel_up``) the
    trailing foot is on its toe: stance_ankle_xy is its moving ankle, ``ankle_velocity`` that ankle's.
    landing_knee_impulse_nms (y with the stance knee, 10 values): the most impulsive moment the landing
    knee transmits (`MuscleParams.landing_knee_impulse_nms`; None: rigid); dq then has a fifth
    value, its flexion rate after the impact."""
    status, dq, _ = heel_strike_impulse(body, stance_ankle_xy, stance_knee, y, rear_toe_xy, load_impulse_ns, rocker_ratio,
                                        ankle_velocity, heel_up, landing_knee_impulse_nms)
    return status, dq


def heel_strike_impulse(body: Body, stance_ankle_xy, stance_knee: float, y: np.ndarray, rear_toe_xy,
                        load_impulse_ns: float = 0.0, rocker_ratio: float = 0.0, ankle_velocity=(0.0, 0.0),
                        heel_up: bool = False, landing_knee_impulse_nms: float | None = None) -> tuple[str, np.ndarray, float]:
    """`heel_strike` and the rigid impact's vertical impulse P_y (N·s) on the trailing foot in the
    last contact configuration tested (negative: the ground would have to pull it)."""
    b, _ = _body_arrays(body)
    out = np.empty(6)
    status = K.hs_impact_kernel(b, float(stance_ankle_xy[0]), float(stance_ankle_xy[1]), float(stance_knee),
                                np.ascontiguousarray(y, dtype=float), float(rear_toe_xy[0]), float(rear_toe_xy[1]),
                                float(load_impulse_ns), float(rocker_ratio), out, _work(), float(ankle_velocity[0]),
                                float(ankle_velocity[1]), bool(heel_up),
                                -1.0 if landing_knee_impulse_nms is None else float(landing_knee_impulse_nms))
    if status < 0:
        _singular()
    dq = out[:4].copy() if landing_knee_impulse_nms is None else np.append(out[:4], out[5])
    return {K.HS_TOE: "toe", K.HS_FLAT: "flat", K.HS_RELEASED: "released"}[int(status)], dq, float(out[4])
