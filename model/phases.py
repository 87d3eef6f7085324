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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .anthropometry import G_M_S2, Body
from .mechanics import Chain, Link
from .params import MuscleParams

HALF_PI = math.pi / 2


def project_velocity(M: np.ndarray, G: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Perfectly plastic impact onto the constraint G·q̇ = 0: the admissible velocity nearest to q̇
    in the kinetic-energy metric, q̇⁺ = q̇ − M⁻¹Gᵀ(GM⁻¹Gᵀ)⁻¹G q̇ (momentum conserved where free)."""
    if G.size == 0:
        return dq
    MiGt = np.linalg.solve(M, G.T)
    return dq - MiGt @ np.linalg.solve(G @ MiGt, G @ dq)


def rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def foot_points(body: Body, ankle_xy: np.ndarray, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Heel and toe tip of the rigid foot (Fig. 1d) for an ankle position and foot pitch (toe up +)."""
    R = rot(pitch)
    heel = ankle_xy + R @ np.array([-body.L6, -body.L3])
    toe = ankle_xy + R @ np.array([body.L4 + body.L5, -body.L3])
    return heel, toe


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
    L1, L2, M1, M2, M4 = body.L1, body.L2, body.M1, body.M2, body.M4
    num = 6 * G_M_S2 * (M1 * L1 + M2 * L2 + 2 * M1 * L2 + 2 * M4 * (L1 + L2))
    return num / (M2 * L2 ** 2 + M1 * (L1 + 2 * L2) ** 2 + 12 * M4 * (L1 + L2) ** 2)


def derived_stance_coefficient(body: Body) -> float:
    """Eq. 3 derived: the denominator is 12·I_ankle, I_ankle including each rod's own inertia:
    6g(...)/(4M2L2² + M1L1² + 3M1(L1+2L2)² + 12M4(L1+L2)²)."""
    L1, L2, M1, M2, M4 = body.L1, body.L2, body.M1, body.M2, body.M4
    num = 6 * G_M_S2 * (M1 * L1 + M2 * L2 + 2 * M1 * L2 + 2 * M4 * (L1 + L2))
    return num / (4 * M2 * L2 ** 2 + M1 * L1 ** 2 + 3 * M1 * (L1 + 2 * L2) ** 2 + 12 * M4 * (L1 + L2) ** 2)


@dataclass
class StanceSwing:
    """Left/right single stance + swing (Fig. 2a, 2c). State y (radians, rad/s):

    [θ_s1, θ_w1, θ_w2, θ_w3, θ̇_s1, θ̇_w1, θ̇_w2, θ̇_w3] — stance hip, swing hip, knee, ankle.
    The stance knee is locked at ``stance_knee`` (0 unless the leg landed with a bent knee); the
    swing knee is free until it locks, the swing ankle free until it reaches neutral.
    """

    body: Body
    params: MuscleParams
    stance_side: int
    stance_ankle_xy: np.ndarray
    stance_knee: float = 0.0
    knee_locked: bool = False
    ankle_locked: bool = False
    equations: str = "derived"

    def __post_init__(self):
        self.stance = stance_chain(self.body, self.stance_ankle_xy)
        self.swing = swing_chain(self.body)
        self.swing_side = 3 - self.stance_side
        self._c_paper = paper_stance_coefficient(self.body)

    # -- dynamics ------------------------------------------------------------------------
    def stance_accel(self, th: float, dth: float) -> float:
        if self.equations == "paper":
            return self._c_paper * math.sin(th)
        a = stance_angles(th, self.stance_knee)
        da = np.array([dth, dth])
        M = self.stance.mass_matrix(a).sum()  # Sᵀ M S with S = [1, 1]ᵀ (knee locked)
        h = self.stance.bias(a, da).sum()
        return float(-h / M)

    def swing_torques(self, th1, th2, dth1, dth2) -> tuple[float, float]:
        p, w = self.params, self.swing_side
        t1 = -p.k(w, 1, 3) * (th1 - p.rest_rad(w, 1, 3)) - p.damping(w, 1) * dth1
        t2 = -p.k(w, 2, 3) * (th2 - p.rest_rad(w, 2, 3)) - p.damping(w, 2) * dth2
        return t1, t2

    def swing_mass_bias(self, th1, th2, dth1, dth2):
        """Mass matrix and bias of the swing leg in (θ_w1, θ_w2) (free knee)."""
        S = np.array([[1.0, 0.0], [1.0, -1.0]])
        a = swing_angles(th1, th2)
        da = S @ np.array([dth1, dth2])
        return S.T @ self.swing.mass_matrix(a) @ S, S.T @ self.swing.bias(a, da)

    def swing_accel_free(self, th1, th2, dth1, dth2) -> tuple[float, float]:
        tau1, tau2 = self.swing_torques(th1, th2, dth1, dth2)
        if self.equations == "paper":
            return self._paper_swing(th1, th2, dth1, dth2)
        M, h = self.swing_mass_bias(th1, th2, dth1, dth2)
        dd = np.linalg.solve(M, np.array([tau1, tau2]) - h)
        return float(dd[0]), float(dd[1])

    def _paper_swing(self, th1, th2, dth1, dth2):
        """Eqs. 5–6 exactly as printed (θ_i2 in their trigonometric terms read as the absolute
        shank angle, the only reading in which they are a double pendulum; k·θ in Nm/deg × deg;
        the knee spring in Eq. 6 only; no foot mass)."""
        b, p, w = self.body, self.params, self.swing_side
        L1, L2, M1, M2 = b.L1, b.L2, b.M1, b.M2
        k13 = p.stiffness_nm_per_deg.get(f"{w}13", 0.0)
        k23 = p.stiffness_nm_per_deg.get(f"{w}23", 0.0)
        phi1, phi2 = th1, th1 - th2
        dphi1, dphi2 = dth1, dth1 - dth2
        c, s = math.cos(phi1 - phi2), math.sin(phi1 - phi2)
        A = np.array([[12 * M1 * L1 ** 2 + 6 * M2 * L1 ** 2, 3 * M2 * L1 * L2 * c],
                      [3 * M2 * L1 * L2 * c, 2 * M2 * L2 ** 2]])
        rhs = np.array([
            -3 * M2 * L1 * L2 * dphi2 ** 2 * s - 3 * M1 * L1 * G_M_S2 * math.sin(phi1)
            - 6 * M2 * L1 * G_M_S2 * math.sin(phi1) - 6 * k13 * math.degrees(th1),
            3 * M2 * L1 * L2 * dphi1 ** 2 * s - 3 * M2 * L2 * G_M_S2 * math.sin(phi2) - 6 * k23 * math.degrees(th2),
        ])
        ddphi1, ddphi2 = np.linalg.solve(A, rhs)
        return float(ddphi1), float(ddphi1 - ddphi2)

    def swing_accel_locked(self, th1, th2, dth1) -> float:
        """Swing leg as one rigid pendulum with the knee locked at th2 (hip spring only)."""
        tau1, _ = self.swing_torques(th1, th2, dth1, 0.0)
        if self.equations == "paper":
            b = self.body
            # Eq. 5 + Eq. 6 with φ1 = φ2 (knee locked straight): the velocity terms cancel.
            I = (12 * b.M1 + 6 * b.M2) * b.L1 ** 2 + 6 * b.M2 * b.L1 * b.L2 + 2 * b.M2 * b.L2 ** 2
            k13 = self.params.stiffness_nm_per_deg.get(f"{self.swing_side}13", 0.0)
            gterm = (3 * b.M1 * b.L1 + 6 * b.M2 * b.L1 + 3 * b.M2 * b.L2) * G_M_S2 * math.sin(th1)
            return -(gterm + 6 * k13 * math.degrees(th1)) / I
        M, h = self.swing_mass_bias(th1, th2, dth1, 0.0)
        return float((tau1 - h[0]) / M[0, 0])  # the θ_w1 row, θ_w2 held

    def ankle_accel(self, th3: float, dth3: float) -> float:
        if self.ankle_locked:
            return 0.0
        w = 2 * math.pi * self.params.swing_ankle_hz
        return -w * w * th3 - 2 * self.params.swing_ankle_damping * w * dth3

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        ths, th1, th2, th3, dths, dth1, dth2, dth3 = y
        dd_s = self.stance_accel(ths, dths)
        if self.knee_locked:
            dd1, dd2 = self.swing_accel_locked(th1, th2, dth1), 0.0
        else:
            dd1, dd2 = self.swing_accel_free(th1, th2, dth1, dth2)
        dd3 = self.ankle_accel(th3, dth3)
        return np.array([dths, dth1, dth2, dth3, dd_s, dd1, dd2, dd3])

    def knee_impact(self, y: np.ndarray) -> np.ndarray:
        """Lock the swing knee: plastic impact, angular momentum about the hip conserved."""
        y = y.copy()
        if self.equations == "paper":
            y[6] = 0.0
            return y
        M, _ = self.swing_mass_bias(y[1], y[2], y[5], y[6])
        dq = project_velocity(M, np.array([[0.0, 1.0]]), y[5:7])
        y[5], y[6] = dq
        return y

    def free_knee_accel(self, y: np.ndarray) -> float:
        """θ̈_w2 the knee would have if it were free (for a one-sided stop: > 0 means it leaves)."""
        return self.swing_accel_free(y[1], y[2], y[5], 0.0)[1]

    # -- geometry ------------------------------------------------------------------------
    def hip_xy(self, ths: float) -> np.ndarray:
        return self.stance.joints(stance_angles(ths, self.stance_knee))[-1]

    def swing_points(self, y: np.ndarray) -> dict[str, np.ndarray]:
        hip = self.hip_xy(y[0])
        pts = self.swing.joints(swing_angles(y[1], y[2])) + hip
        heel, toe = foot_points(self.body, pts[2], y[1] - y[2] + y[3])
        return {"hip": hip, "knee": pts[1], "ankle": pts[2], "heel": heel, "toe": toe}

    def joint_angles(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ_s and θ̇_s (Eqs. 7–8, radians) for this phase's state."""
        ths, th1, th2, th3, dths, dth1, dth2, dth3 = y
        st = [ths, self.stance_knee, -(ths - self.stance_knee)]
        dst = [dths, 0.0, -dths]
        sw, dsw = [th1, th2, th3], [dth1, dth2, dth3]
        if self.stance_side == 1:
            return np.array(st + sw), np.array(dst + dsw)
        return np.array(sw + st), np.array(dsw + dst)

    def energy(self, y: np.ndarray) -> tuple[float, float]:
        """(stance, swing) mechanical energy in J, gravity from the ground and the hip; each is
        conserved separately when the swing springs are the only torques (the paper's decoupling)."""
        ths, th1, th2, _, dths, dth1, dth2, _ = y
        a = stance_angles(ths, self.stance_knee)
        e_st = self.stance.kinetic_energy(a, np.array([dths, dths])) + self.stance.potential_energy(a) \
            + self.stance.total_mass * G_M_S2 * self.stance.pivot[1]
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
    stop). Torques: hip springs k_i12 on both thighs (against the upright trunk), the trailing
    knee spring k_r22, the push-off T_r32 = r·M0 plantar-flexing the trailing ankle (Eq. 4), part of
    it flexing the knee if ``push_off_knee_fraction`` > 0.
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

    def __post_init__(self):
        b = self.body
        self.rear_side = 3 - self.front_side
        self.front = Chain([Link(b.L2, b.M2), Link(b.L1, b.M1, b.M4)], self.front_ankle_xy)
        self.rear = Chain([Link(b.foot_link_m, 0.0, b.M3), Link(b.L2, b.M2), Link(b.L1, b.M1)], self.rear_toe_xy)
        d0 = b.foot_link_angle_rad
        # a = S q + a0 for [front shank, front thigh, rear foot, rear shank, rear thigh].
        self._S = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0, 1, -1, 1], [0, 1, -1, 0], [0, 1, 0, 0]], dtype=float)
        self._a0 = np.array([HALF_PI - self.front_knee, HALF_PI, math.pi - d0, HALF_PI, HALF_PI])
        self._free = [0, 1, 3] if self.knee_locked else [0, 1, 2, 3]

    def angles(self, q: np.ndarray) -> np.ndarray:
        return self._S @ q + self._a0

    def _system(self, q, dq):
        """Mass matrix, bias, constraint Jacobian and constraint bias in the 4 coordinates."""
        a = self.angles(q)
        da = self._S @ dq
        af, ar, daf, dar = a[:2], a[2:], da[:2], da[2:]
        Ma = np.zeros((5, 5))
        Ma[:2, :2] = self.front.mass_matrix(af)
        Ma[2:, 2:] = self.rear.mass_matrix(ar)
        ha = np.concatenate([self.front.bias(af, daf), self.rear.bias(ar, dar)])
        Ga = np.hstack([self.front.end_jacobian(af), -self.rear.end_jacobian(ar)])
        gamma = self.front.end_accel_bias(af, daf) - self.rear.end_accel_bias(ar, dar)
        S = self._S
        gap = self.front.joints(af)[-1] - self.rear.joints(ar)[-1]
        return S.T @ Ma @ S, S.T @ ha, Ga @ S, gamma, gap

    def torques(self, q, dq, push_off: bool | None = None) -> np.ndarray:
        p, f, r = self.params, self.front_side, self.rear_side
        push = self.push_off if push_off is None else push_off
        T = p.push_off_nm(r, self.body.M0) if push else 0.0
        tau = np.zeros(4)
        tau[0] = -p.k(f, 1, 2) * (q[0] - p.rest_rad(f, 1, 2)) - p.damping(f, 1) * dq[0]
        tau[1] = -p.k(r, 1, 2) * (q[1] - p.rest_rad(r, 1, 2)) - p.damping(r, 1) * dq[1]
        tau[2] = -p.k(r, 2, 2) * (q[2] - p.rest_rad(r, 2, 2)) - p.damping(r, 2) * dq[2] + p.push_off_knee_fraction * T
        tau[3] = -T - p.damping(r, 3) * dq[3]
        return tau

    def solve(self, q, dq, knee_locked: bool | None = None):
        """q̈ and the hip constraint force λ (N, acting on the front chain; −λ on the trailing one)."""
        locked = self.knee_locked if knee_locked is None else knee_locked
        free = [0, 1, 3] if locked else [0, 1, 2, 3]
        M, h, G, gamma, gap = self._system(q, dq)
        Q = self.torques(q, dq)
        w = 2 * math.pi * self.baumgarte_hz
        dgap = G @ dq
        M, h, G, Q = M[np.ix_(free, free)], h[free], G[:, free], Q[free]
        n = len(free)
        K = np.zeros((n + 2, n + 2))
        K[:n, :n] = M
        K[:n, n:] = -G.T
        K[n:, :n] = G
        rhs = np.concatenate([Q - h, -gamma - 2 * w * dgap - w * w * gap])
        sol = np.linalg.solve(K, rhs)
        ddq = np.zeros(4)
        ddq[free] = sol[:n]
        return ddq, sol[n:]

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        q, dq = y[:4], y[4:]
        ddq, _ = self.solve(q, dq)
        return np.concatenate([dq, ddq])

    def impact(self, q: np.ndarray, dq: np.ndarray, knee_locked: bool | None = None) -> np.ndarray:
        """Velocities after heel strike (or knee lock): the plastic projection onto the chain."""
        locked = self.knee_locked if knee_locked is None else knee_locked
        M, _, G, _, _ = self._system(q, dq)
        if locked:
            G = np.vstack([G, [0.0, 0.0, 1.0, 0.0]])
        return project_velocity(M, G, dq)

    def toe_force(self, q, dq) -> np.ndarray:
        """Ground reaction (N) on the trailing toe: Newton's law for the trailing chain."""
        ddq, lam = self.solve(q, dq)
        ar = self.angles(q)[2:]
        dar = (self._S @ dq)[2:]
        ddar = (self._S @ ddq)[2:]
        m, acc = self.rear.com_accelerations(ar, dar, ddar)
        total = m @ acc
        return total - np.array([0.0, -G_M_S2 * m.sum()]) + lam

    def free_knee_accel(self, y: np.ndarray) -> float:
        return float(self.solve(y[:4], y[4:], knee_locked=False)[0][2])

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        a = self.angles(q)
        jf = self.front.joints(a[:2])
        jr = self.rear.joints(a[2:])
        b = self.body
        rear_pitch = q[1] - q[2] + q[3]
        heel_r, toe_r = foot_points(b, jr[1], rear_pitch)
        heel_f, toe_f = foot_points(b, jf[0], 0.0)
        return {"hip": jf[2], "front_knee": jf[1], "front_ankle": jf[0], "front_heel": heel_f, "front_toe": toe_f,
                "rear_knee": jr[2], "rear_ankle": jr[1], "rear_heel": heel_r, "rear_toe": toe_r}

    def joint_angles(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, dq = y[:4], y[4:]
        fr = [q[0], self.front_knee, -(q[0] - self.front_knee)]
        dfr = [dq[0], 0.0, -dq[0]]
        rr, drr = list(q[1:]), list(dq[1:])
        if self.front_side == 1:
            return np.array(fr + rr), np.array(dfr + drr)
        return np.array(rr + fr), np.array(drr + dfr)

    def energy(self, y: np.ndarray) -> float:
        """Kinetic + gravity (from the ground) + spring energy (J); conserved without push-off/damping."""
        q, dq = y[:4], y[4:]
        a, da = self.angles(q), self._S @ dq
        p, f, r = self.params, self.front_side, self.rear_side
        e = self.front.kinetic_energy(a[:2], da[:2]) + self.rear.kinetic_energy(a[2:], da[2:])
        e += self.front.potential_energy(a[:2]) + self.front.total_mass * G_M_S2 * self.front.pivot[1]
        e += self.rear.potential_energy(a[2:]) + self.rear.total_mass * G_M_S2 * self.rear.pivot[1]
        e += 0.5 * p.k(f, 1, 2) * (q[0] - p.rest_rad(f, 1, 2)) ** 2
        e += 0.5 * p.k(r, 1, 2) * (q[1] - p.rest_rad(r, 1, 2)) ** 2
        e += 0.5 * p.k(r, 2, 2) * (q[2] - p.rest_rad(r, 2, 2)) ** 2
        return float(e)
