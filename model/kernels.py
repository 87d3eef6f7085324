"""Every phase equation of the PPCLMP model, defined once, as compiled scalar kernels.

These numba ``@njit`` functions are the single definition of the model's equations (docs/equations.md):
the chain Lagrangian (mass matrix and bias from the closed-form C, G of `model.mechanics`), the
single-stance / swing right-hand side (derived and printed variants), the double-stance KKT system
with Baumgarte stabilisation, the trailing toe's ground reaction, the free-knee accelerations, the
foot points, the plastic impact projection and Eq. 11 (derived and printed). The readable reference
path (`model.phases`, `model.initial`, `model.cycle` with `solve_ivp`) calls them through thin
wrappers; the fast path (`model.engine`) calls them from a compiled per-lane loop.

Data passed in (all float64 1-D arrays, radians and SI inside):

* ``b`` — the body, `body_vector`: L1..L6, M1..M4, M0, foot link length and angle (index constants
  below).
* ``c`` — the chains' Lagrangian coefficients, `chain_pack`: C (n×n, row-major) and G (n) of the
  stance/front leg (shank, thigh + M4), the swing leg (thigh, shank + M3) and the trailing leg in
  double stance (toe→ankle foot link + M3, shank, thigh), plus the printed Eq. 3 coefficient.
* ``p`` — the lumped parameters, `param_vector` (built from `MuscleParams` by its public API only).
* ``w`` — a scratch buffer of at least `WORK` floats (no allocation inside the kernels).

Kernels return scalars or tuples of scalars, or write into ``out`` arrays; a singular linear system
returns a status flag instead of raising (the wrappers raise ``numpy.linalg.LinAlgError``).
"""
from __future__ import annotations

import math

import numpy as np
from ._jit import njit

from .anthropometry import G_M_S2
# The contact rules at phase starts, the heel-strike contact law and every transition tolerance
# live in `model.transitions` (one definition for both paths); re-exported here for callers.
from .transitions import (CONTACT_HORIZON_S, CONTACT_TOL_M, HEEL_DOWN_EPS_RAD, KNEE_STOP_EPS,  # noqa: F401
                          PITCH_RATE_EPS, SK_FREE, SK_LOCKED, SK_OFF, heel_rocker_starts, stance_knee_mode, heel_strike_keeps_contact, moves_below, swing_ankle_start_mode,
                          toe_stubs_at_toe_off, trailing_heel_comes_down)

HALF_PI = math.pi / 2
G = G_M_S2

# -- body vector ------------------------------------------------------------------------------
B_L1, B_L2, B_L3, B_L4, B_L5, B_L6, B_M1, B_M2, B_M3, B_M4, B_M0, B_FOOT_LINK, B_FOOT_ANGLE, \
    B_HEEL_LINK, B_HEEL_ANGLE = range(15)
NB = 15

# -- chain pack: offsets of C and G of each chain ----------------------------------------------
C_ST, G_ST = 0, 4          # stance / front leg: [shank (L2, M2), thigh (L1, M1, end M4)]
C_SW, G_SW = 6, 10         # swing leg: [thigh (L1, M1), shank (L2, M2, end M3)]
C_RE, G_RE = 12, 21        # trailing leg in DS: [foot link (FL, 0, end M3), shank (L2, M2), thigh (L1, M1)]
C_PAPER_STANCE = 24        # Eq. 3 as printed
C_RK, G_RK = 25, 34        # front leg on its heel rocker: [heel→ankle link (HL, 0, end M3), shank, thigh + M4]
C_TO, G_TO = 37, 46        # stance leg on its toe (heel-off): [toe→ankle link (FL, 0, end M3), shank, thigh + M4]
NC = 49

# -- parameter vector ---------------------------------------------------------------------------
P_K13, P_R13, P_K23, P_R23, P_K12, P_R12, P_K22, P_R22, P_D1, P_D2, P_D3, P_PUSH_PER_KG, \
    P_K13_PAPER_DEG, P_K23_PAPER_DEG = range(14)
NPS = 14                    # per side; side i's block starts at (i - 1) * NPS
P_PUSH_KNEE_FRACTION = 2 * NPS
P_PUSH_END_RAD = 2 * NPS + 1   # NaN: no push-off end (toe-off only when the toe unloads)
P_KNEE_ONE_SIDED = 2 * NPS + 2
P_ANKLE_OMEGA = 2 * NPS + 3
P_ANKLE_ZETA = 2 * NPS + 4
P_TOE_CLEARANCE = 2 * NPS + 5  # swing toe height (m) at which the held ankle starts its return
P_ANKLE_TARGET = 2 * NPS + 6   # the swing ankle's target angle θ*_i3 (rad)
P_HS_CONTACT_S = 2 * NPS + 7   # heel-strike contact time τ (s); 0: the rigid law (model.transitions)
P_ANKLE_EARLY = 2 * NPS + 8    # 1: a swing ankle whose return lifts the toe starts it at toe-off
P_BRAKE_REST = 2 * NPS + 9     # terminal-swing knee brake: active below this knee flexion (rad)
P_BRAKE_K = 2 * NPS + 10       # its stiffness (Nm/rad)
P_BRAKE_D = 2 * NPS + 11       # its damping at full extension (Nm·s/rad), ramping from 0 at the rest angle
P_ROCKER = 2 * NPS + 12        # heel-rocker ratio κ (foot pitch rate / leg rate); 0: the foot set flat at heel strike
P_SK_ON = 2 * NPS + 13         # 1: the yielding stance knee (a degree of freedom in single and double stance)
P_SK_K = 2 * NPS + 14          # its spring (Nm/rad) ...
P_SK_REST = 2 * NPS + 15       # ... rest angle (rad) ...
P_SK_D = 2 * NPS + 16          # ... and damping (Nm·s/rad)
P_HO_ANKLE = 2 * NPS + 17      # heel-off: the flat stance foot's ankle dorsiflexion at which the heel rises (rad); NaN: off
P_HO_K = 2 * NPS + 18          # ... the forefoot rocker's gear ratio κ_f (foot pitch rate / shank rate once engaged)
P_HO_W = 2 * NPS + 19          # ... and the shank rotation over which the gear engages (rad)
P_HS_KNEE_LIMIT = 2 * NPS + 20  # the largest impulsive moment (N·m·s) the landing knee transmits at heel strike; < 0: rigid
P_SIZE_REF_KG = 2 * NPS + 21   # size scaling (`for_body`): the reference subject's mass (kg); 0: the values are absolute
P_SIZE_REF_LEG = 2 * NPS + 22  # ... and its leg length L1 + L2 (m)
NP = 2 * NPS + 23

# The stance knee's modes (`model.transitions`; the state grows by [θ_k, θ̇_k] at y[8:10] unless it
# is SK_OFF): SK_OFF the paper's knee, locked at its heel-strike angle (not a state); SK_LOCKED at its
# extension stop (θ_k = θ̇_k = 0); SK_FREE the spring-damper knee (docs/equations.md §3-4).
NY_KNEE = 10               # the state length with the stance knee as a degree of freedom (8 without)

WORK = 400  # scratch floats a kernel call may use

# Eq. 11 status codes (toe_off_kernel)
EQ11_OK, EQ11_TOO_HIGH, EQ11_HEEL_BELOW, EQ11_SINGULAR = 0, 1, 2, 3


# ==============================================================================================
# Building the vectors (plain Python, once per body / parameter set)
# ==============================================================================================

def body_vector(body) -> np.ndarray:
    v = np.empty(NB)
    v[:11] = [body.L1, body.L2, body.L3, body.L4, body.L5, body.L6, body.M1, body.M2, body.M3, body.M4, body.M0]
    v[B_FOOT_LINK] = body.foot_link_m
    v[B_FOOT_ANGLE] = body.foot_link_angle_rad
    v[B_HEEL_LINK] = math.hypot(body.L6, body.L3)
    v[B_HEEL_ANGLE] = math.atan2(body.L3, body.L6)
    return v


def param_vector(params) -> np.ndarray:
    """The flat float64 parameter vector of the kernels, from `MuscleParams`' public queries."""
    v = np.zeros(NP)
    for side in (1, 2):
        o = (side - 1) * NPS
        v[o + P_K13], v[o + P_R13] = params.k(side, 1, 3), params.rest_rad(side, 1, 3)
        v[o + P_K23], v[o + P_R23] = params.k(side, 2, 3), params.rest_rad(side, 2, 3)
        v[o + P_K12], v[o + P_R12] = params.k(side, 1, 2), params.rest_rad(side, 1, 2)
        v[o + P_K22], v[o + P_R22] = params.k(side, 2, 2), params.rest_rad(side, 2, 2)
        v[o + P_D1], v[o + P_D2], v[o + P_D3] = params.damping(side, 1), params.damping(side, 2), params.damping(side, 3)
        v[o + P_PUSH_PER_KG] = params.push_off_nm(side, 1.0)
        # The printed Eqs. 5-6 use Table 1's k in Nm/deg times the angle in degrees (no device term).
        v[o + P_K13_PAPER_DEG] = float(params.stiffness_nm_per_deg.get(f"{side}13", 0.0))
        v[o + P_K23_PAPER_DEG] = float(params.stiffness_nm_per_deg.get(f"{side}23", 0.0))
    v[P_PUSH_KNEE_FRACTION] = params.push_off_knee_fraction
    v[P_PUSH_END_RAD] = math.nan if params.push_off_end_deg is None else math.radians(params.push_off_end_deg)
    v[P_KNEE_ONE_SIDED] = 1.0 if params.swing_knee_stop == "one_sided" else 0.0
    v[P_ANKLE_OMEGA] = 2 * math.pi * params.swing_ankle_hz
    v[P_ANKLE_ZETA] = params.swing_ankle_damping
    v[P_TOE_CLEARANCE] = float(getattr(params, "toe_clearance_m", 0.0))
    v[P_ANKLE_TARGET] = math.radians(params.swing_ankle_target_deg)
    v[P_HS_CONTACT_S] = float(getattr(params, "heel_strike_contact_s", 0.0))
    v[P_ANKLE_EARLY] = 1.0 if getattr(params, "swing_ankle_early_return", False) else 0.0
    v[P_BRAKE_REST] = math.radians(float(getattr(params, "swing_knee_brake_deg", 0.0)))
    v[P_BRAKE_K] = float(getattr(params, "swing_knee_brake_nm_per_deg", 0.0)) * 180.0 / math.pi
    v[P_BRAKE_D] = float(getattr(params, "swing_knee_brake_nms_per_deg", 0.0)) * 180.0 / math.pi
    v[P_ROCKER] = float(getattr(params, "heel_rocker_ratio", 0.0))
    v[P_SK_ON] = 1.0 if getattr(params, "stance_knee_yield", False) else 0.0
    v[P_SK_K] = float(getattr(params, "stance_knee_stiffness_nm_per_deg", 0.0)) * 180.0 / math.pi
    v[P_SK_REST] = math.radians(float(getattr(params, "stance_knee_rest_deg", 0.0)))
    v[P_SK_D] = float(getattr(params, "stance_knee_damping_nms_per_deg", 0.0)) * 180.0 / math.pi
    ho = getattr(params, "heel_off_ankle_deg", None)
    v[P_HO_ANKLE] = math.nan if ho is None else math.radians(float(ho))
    v[P_HO_K] = float(getattr(params, "heel_off_ratio", 0.0))
    v[P_HO_W] = math.radians(float(getattr(params, "heel_off_ramp_deg", 1.0)))
    lk = getattr(params, "landing_knee_impulse_nms", None)
    v[P_HS_KNEE_LIMIT] = -1.0 if lk is None else float(lk)
    ref = getattr(params, "size_reference", None)
    if ref is not None:
        from .anthropometry import Subject
        rb = Subject(str(ref[0]), float(ref[1]), float(ref[2])).body
        v[P_SIZE_REF_KG], v[P_SIZE_REF_LEG] = rb.M0, rb.L1 + rb.L2
    return v


# The slots `for_body` scales: torque per angle (× s_T), torque × time (× s_T·√(l/l_ref)), push-off per kg
# (× l/l_ref: torque ∝ M·l), and the dimensional settings by their own units (time × √(l/l_ref), length
# × l/l_ref), so that two subjects of one sex are dynamically similar; angles and ratios are unchanged.
_SCALE_T = tuple(o + j for o in (0, NPS) for j in (P_K13, P_K23, P_K12, P_K22, P_K13_PAPER_DEG, P_K23_PAPER_DEG))
_SCALE_D = tuple(o + j for o in (0, NPS) for j in (P_D1, P_D2, P_D3))


def for_body(p, b) -> np.ndarray:
    """The parameter row `p` (`param_vector`) for the body `b` (`body_vector`): where p names a reference
    subject (P_SIZE_REF_KG > 0), every lumped torque law is scaled to b by dynamic similarity (joint
    moments ∝ body weight × leg length, Hof 1996; docs/equations.md §7 "Size scaling"): stiffnesses by
    s_T = (M0 l)/(M_ref l_ref), l = L1 + L2, damping and the landing knee's impulse limit by
    s_T √(l/l_ref), the push-off per kg by l/l_ref; the swing ankle's frequency by √(l_ref/l), the toe
    clearance by l/l_ref, the heel strike's contact time by √(l/l_ref). The returned row has
    P_SIZE_REF_KG = 0 (already scaled; `for_body` of it is the identity). A row without a reference is
    returned as a copy."""
    q = np.array(p, dtype=float)
    if not q[P_SIZE_REF_KG] > 0.0:
        return q
    lr = (b[B_L1] + b[B_L2]) / q[P_SIZE_REF_LEG]
    s_t = b[B_M0] / q[P_SIZE_REF_KG] * lr
    s_d = s_t * math.sqrt(lr)
    for i in _SCALE_T:
        q[i] *= s_t
    for i in _SCALE_D:
        q[i] *= s_d
    for o in (0, NPS):
        q[o + P_PUSH_PER_KG] *= lr
    q[P_BRAKE_K] *= s_t
    q[P_BRAKE_D] *= s_d
    q[P_SK_K] *= s_t
    q[P_SK_D] *= s_d
    if q[P_HS_KNEE_LIMIT] >= 0.0:
        q[P_HS_KNEE_LIMIT] *= s_d
    q[P_ANKLE_OMEGA] /= math.sqrt(lr)
    q[P_TOE_CLEARANCE] *= lr
    q[P_HS_CONTACT_S] *= math.sqrt(lr)
    q[P_SIZE_REF_KG] = 0.0
    return q


# ==============================================================================================
# Generic serial chain (model.mechanics): coefficients, mass matrix, bias
# ==============================================================================================

@njit(cache=True)
def chain_coefficients(l, m, e, C, Gv):
    """C (n×n row-major) and G (n) of a chain of uniform rods m_k with end masses e_k:
    C_jk = l_j l_k (m_k/2 + Σ_{n>k} m_n + Σ_{n≥k} E_n) (j<k), C_kk = l_k² (m_k/3 + …), G_j = g l_j (m_j/2 + …)."""
    n = l.shape[0]
    for k in range(n):
        beyond = 0.0
        for q in range(k + 1, n):
            beyond += m[q]
        for q in range(k, n):
            beyond += e[q]
        Gv[k] = G * l[k] * (m[k] / 2 + beyond)
        for j in range(k + 1):
            # the larger index of the pair (j, k) is k
            f = m[k] / 3 if j == k else m[k] / 2
            C[j * n + k] = l[j] * l[k] * (f + beyond)
            C[k * n + j] = C[j * n + k]


@njit(cache=True, inline='always')
def chain_mass_bias_w(c, oC, oG, n, w, oca, osa, oda, oM, oh):
    """Mass matrix M_jk = C_jk cos(a_j − a_k) and bias h_j = Σ_k C_jk sin(a_j − a_k) ȧ_k² + G_j cos a_j
    of Lagrange's equations M ä + h = Q for a chain with coefficients C = c[oC:oC+n²] (row-major),
    G = c[oG:oG+n], from the cosines w[oca:], sines w[osa:] of the link directions and their rates
    w[oda:] (cos(a_j − a_k) = c_j c_k + s_j s_k, ...); M into w[oM:oM+n²], h into w[oh:oh+n].
    (Offsets, not array views: a view costs two atomic reference-count updates per call.)"""
    for j in range(n):
        w[oM + j * n + j] = c[oC + j * n + j]
        w[oh + j] = c[oG + j] * w[oca + j]
    for j in range(n):
        for k in range(j + 1, n):
            cd = w[oca + j] * w[oca + k] + w[osa + j] * w[osa + k]
            sd = w[osa + j] * w[oca + k] - w[oca + j] * w[osa + k]
            w[oM + j * n + k] = c[oC + j * n + k] * cd
            w[oM + k * n + j] = c[oC + k * n + j] * cd
            w[oh + j] += c[oC + j * n + k] * sd * w[oda + k] * w[oda + k]
            w[oh + k] -= c[oC + k * n + j] * sd * w[oda + j] * w[oda + j]


@njit(cache=True)
def chain_mass_bias(C, Gv, n, a, da, M, h):
    """`chain_mass_bias_w` on arrays: C (n² row-major), G (n), link directions a and rates da;
    M (n², row-major) and h (n) out."""
    c = np.empty(n * n + n)
    w = np.empty(n * n + 4 * n)
    for i in range(n * n):
        c[i] = C[i]
    for j in range(n):
        c[n * n + j] = Gv[j]
        w[j] = math.cos(a[j])
        w[n + j] = math.sin(a[j])
        w[2 * n + j] = da[j]
    chain_mass_bias_w(c, 0, n * n, n, w, 0, n, 2 * n, 3 * n, 3 * n + n * n)
    for i in range(n * n):
        M[i] = w[3 * n + i]
    for j in range(n):
        h[j] = w[3 * n + n * n + j]


@njit(cache=True)
def chain_pack_kernel(b, c):
    l = np.empty(3)
    m = np.empty(3)
    e = np.empty(3)
    # stance / front leg standing on its ankle: shank, thigh with the upper body at the hip
    l[0], l[1] = b[B_L2], b[B_L1]
    m[0], m[1] = b[B_M2], b[B_M1]
    e[0], e[1] = 0.0, b[B_M4]
    chain_coefficients(l[:2], m[:2], e[:2], c[C_ST:C_ST + 4], c[G_ST:G_ST + 2])
    # swing leg hanging from the hip: thigh, shank with the foot mass at the ankle
    l[0], l[1] = b[B_L1], b[B_L2]
    m[0], m[1] = b[B_M1], b[B_M2]
    e[0], e[1] = 0.0, b[B_M3]
    chain_coefficients(l[:2], m[:2], e[:2], c[C_SW:C_SW + 4], c[G_SW:G_SW + 2])
    # trailing leg from its toe tip: foot link (M3 at the ankle), shank, thigh
    l[0], l[1], l[2] = b[B_FOOT_LINK], b[B_L2], b[B_L1]
    m[0], m[1], m[2] = 0.0, b[B_M2], b[B_M1]
    e[0], e[1], e[2] = b[B_M3], 0.0, 0.0
    chain_coefficients(l, m, e, c[C_RE:C_RE + 9], c[G_RE:G_RE + 3])
    c[C_PAPER_STANCE] = paper_stance_coefficient(b)
    # front leg on its heel rocker, from the heel: heel→ankle link (M3 at the ankle), shank, thigh + M4
    l[0], l[1], l[2] = b[B_HEEL_LINK], b[B_L2], b[B_L1]
    m[0], m[1], m[2] = 0.0, b[B_M2], b[B_M1]
    e[0], e[1], e[2] = b[B_M3], 0.0, b[B_M4]
    chain_coefficients(l, m, e, c[C_RK:C_RK + 9], c[G_RK:G_RK + 3])
    # stance leg on its toe tip (heel-off): toe→ankle link (M3 at the ankle), shank, thigh + M4
    l[0], l[1], l[2] = b[B_FOOT_LINK], b[B_L2], b[B_L1]
    m[0], m[1], m[2] = 0.0, b[B_M2], b[B_M1]
    e[0], e[1], e[2] = b[B_M3], 0.0, b[B_M4]
    chain_coefficients(l, m, e, c[C_TO:C_TO + 9], c[G_TO:G_TO + 3])


def chain_pack(b: np.ndarray) -> np.ndarray:
    c = np.zeros(NC)
    chain_pack_kernel(b, c)
    return c


# ==============================================================================================
# Small dense linear algebra
# ==============================================================================================

@njit(cache=True)
def solve_dense(A, x, n):
    """Solve A x = rhs in place (A n×n row-major, x holds rhs on entry), Gaussian elimination with
    partial pivoting. Returns False if A is singular."""
    for k in range(n):
        piv = k
        big = abs(A[k * n + k])
        for r in range(k + 1, n):
            v = abs(A[r * n + k])
            if v > big:
                big, piv = v, r
        if big == 0.0:
            return False
        if piv != k:
            for cc in range(n):
                t = A[k * n + cc]
                A[k * n + cc] = A[piv * n + cc]
                A[piv * n + cc] = t
            t = x[k]
            x[k] = x[piv]
            x[piv] = t
        inv = 1.0 / A[k * n + k]
        for r in range(k + 1, n):
            f = A[r * n + k] * inv
            if f != 0.0:
                for cc in range(k + 1, n):
                    A[r * n + cc] -= f * A[k * n + cc]
                x[r] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for cc in range(k + 1, n):
            s -= A[k * n + cc] * x[cc]
        x[k] = s / A[k * n + k]
    return True


@njit(cache=True)
def project_velocity_kernel(M, n, Gm, m, dq, out, w):
    """Perfectly plastic impact onto G·q̇ = 0 (G m×n row-major): q̇⁺ = q̇ − M⁻¹Gᵀ(GM⁻¹Gᵀ)⁻¹G q̇,
    the admissible velocity nearest to q̇ in the kinetic-energy metric. Returns False if singular."""
    # X = M⁻¹ Gᵀ, column by column
    A = w[0:n * n]
    X = w[n * n:n * n + n * m]           # X[i*m + r]
    col = w[n * n + n * m:n * n + n * m + n]
    for r in range(m):
        for i in range(n * n):
            A[i] = M[i]
        for i in range(n):
            col[i] = Gm[r * n + i]
        if not solve_dense(A, col, n):
            return False
        for i in range(n):
            X[i * m + r] = col[i]
    o = n * n + n * m + n
    S = w[o:o + m * m]
    s = w[o + m * m:o + m * m + m]
    for r in range(m):
        for q in range(m):
            acc = 0.0
            for i in range(n):
                acc += Gm[r * n + i] * X[i * m + q]
            S[r * m + q] = acc
        acc = 0.0
        for i in range(n):
            acc += Gm[r * n + i] * dq[i]
        s[r] = acc
    if not solve_dense(S, s, m):
        return False
    for i in range(n):
        acc = dq[i]
        for r in range(m):
            acc -= X[i * m + r] * s[r]
        out[i] = acc
    return True


# ==============================================================================================
# Geometry
# ==============================================================================================

@njit(cache=True, inline='always')
def foot_points_kernel(b, ax, ay, pitch):
    """Heel and toe tip of the rigid foot (Fig. 1d) for an ankle position and pitch (toe up +):
    (heel_x, heel_y, toe_x, toe_y)."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    hx, hy = -b[B_L6], -b[B_L3]
    tx, ty = b[B_L4] + b[B_L5], -b[B_L3]
    return ax + cp * hx - sp * hy, ay + sp * hx + cp * hy, ax + cp * tx - sp * ty, ay + sp * tx + cp * ty


@njit(cache=True, inline='always')
def stance_hip(b, ax, ay, knee, ths):
    """Hip of a stance leg (shank, thigh; knee locked at `knee`) standing on its ankle."""
    a1 = ths - knee + HALF_PI
    a2 = ths + HALF_PI
    return ax + b[B_L2] * math.cos(a1) + b[B_L1] * math.cos(a2), ay + b[B_L2] * math.sin(a1) + b[B_L1] * math.sin(a2)


@njit(cache=True, inline='always')
def rocker_pitch(kappa, cf, y):
    """The front foot's pitch ψ = cf + κ·φ on its heel rocker (toe up +), φ the front shank's
    inclination: θ_f1 − θ_fk with the yielding knee (y[8]), θ_f1 with the paper's locked knee (whose
    fixed bend the offset cf absorbs). docs/equations.md §4."""
    if y.shape[0] > 8:
        return cf + kappa * (y[0] - y[8])
    return cf + kappa * y[0]


@njit(cache=True, inline='always')
def ss_reverse_value(b, y, vax=0.0, toe=False, knee=0.0):
    """The single-stance reversal event's value (rising through 0: the stance leg stopped and falls
    back): θ̇_s1 with the paper's locked knee; with the yielding knee (y[8:10]) the hip's backward
    velocity −ẋ_hip = L2 cos(θ_s1 − θ_sk)(θ̇_s1 − θ̇_sk) + L1 cos θ_s1 θ̇_s1, over L1 + L2 (the thigh
    may stop while the shank still carries the body forward in the loading response). With the
    knee locked the two cross 0 together. On the toe (heel-off, ``toe``) always the hip's backward
    velocity, the moving ankle's forward velocity vax subtracted (the locked knee at ``knee``)."""
    if y.shape[0] <= 8:
        if not toe:
            return y[4]
        return ((b[B_L2] * math.cos(y[0] - knee) + b[B_L1] * math.cos(y[0])) * y[4] - vax) / (b[B_L1] + b[B_L2])
    return (b[B_L2] * math.cos(y[0] - y[8]) * (y[4] - y[9]) + b[B_L1] * math.cos(y[0]) * y[4] - vax) / (b[B_L1] + b[B_L2])


@njit(cache=True, inline='always')
def ds_reverse_value(b, kappa, cf, y):
    """The double-stance reversal value (rising through 0: the body stopped moving forward): θ̇_f1,
    or with the yielding front knee the front hip's backward velocity −ẋ_hip / (L1 + L2) from the
    front chain (its heel link on the rocker)."""
    if y.shape[0] <= 8:
        return y[4]
    v = b[B_L2] * math.cos(y[0] - y[8]) * (y[4] - y[9]) + b[B_L1] * math.cos(y[0]) * y[4]
    if kappa > 0.0:
        v += b[B_HEEL_LINK] * math.sin(rocker_pitch(kappa, cf, y) + b[B_HEEL_ANGLE]) * kappa * (y[4] - y[9])
    return v / (b[B_L1] + b[B_L2])


@njit(cache=True)
def swing_points_kernel(b, ax, ay, knee, y, out):
    """Hip, knee, ankle, heel, toe (x, y pairs into out[0:10]) in single stance + swing (the stance
    knee y[8] when the state carries it, else `knee`)."""
    if y.shape[0] > 8:
        knee = y[8]
    hx, hy = stance_hip(b, ax, ay, knee, y[0])
    a1 = y[1] - HALF_PI
    a2 = y[1] - y[2] - HALF_PI
    kx, ky = hx + b[B_L1] * math.cos(a1), hy + b[B_L1] * math.sin(a1)
    anx, any_ = kx + b[B_L2] * math.cos(a2), ky + b[B_L2] * math.sin(a2)
    heel_x, heel_y, toe_x, toe_y = foot_points_kernel(b, anx, any_, y[1] - y[2] + y[3])
    out[0], out[1], out[2], out[3], out[4], out[5] = hx, hy, kx, ky, anx, any_
    out[6], out[7], out[8], out[9] = heel_x, heel_y, toe_x, toe_y


@njit(cache=True, inline='always')
def swing_heel_toe_y(b, ax, ay, knee, y):
    """Heights of the swing heel and toe (the heel-strike and toe-stub event functions)."""
    if y.shape[0] > 8:
        knee = y[8]
    hx, hy = stance_hip(b, ax, ay, knee, y[0])
    any_ = hy + b[B_L1] * math.sin(y[1] - HALF_PI) + b[B_L2] * math.sin(y[1] - y[2] - HALF_PI)
    pitch = y[1] - y[2] + y[3]
    cp, sp = math.cos(pitch), math.sin(pitch)
    return any_ + sp * (-b[B_L6]) + cp * (-b[B_L3]), any_ + sp * (b[B_L4] + b[B_L5]) + cp * (-b[B_L3])


@njit(cache=True)
def swing_toe_motion(b, ax, ay, knee, y, f):
    """Height (m), vertical velocity and acceleration of the swing toe for state y and ẏ = f:
    toe_y = a_y + L2 cos(θs − k) + L1 cos θs − L1 cos θ1 − L2 cos(θ1 − θ2) + (L4+L5) sin ψ − L3 cos ψ,
    ψ = θ1 − θ2 + θ3, and its first two time derivatives (the stance knee k = y[8] moving with
    y[9], f[9] when the state carries it, else fixed at `knee`)."""
    L1, L2, L3, LF = b[B_L1], b[B_L2], b[B_L3], b[B_L4] + b[B_L5]
    s, k = y[0], knee
    dk, ddk = 0.0, 0.0
    if y.shape[0] > 8:
        k, dk, ddk = y[8], f[8], f[9]
    p1, ph, ps = y[1], y[1] - y[2], y[1] - y[2] + y[3]
    ds, d1, dph, dps = f[0], f[1], f[1] - f[2], f[1] - f[2] + f[3]
    dds, dd1, ddph, ddps = f[4], f[5], f[5] - f[6], f[5] - f[6] + f[7]
    dsk, ddsk = ds - dk, dds - ddk
    csk, ssk, cs, ss_ = math.cos(s - k), math.sin(s - k), math.cos(s), math.sin(s)
    c1, s1, cph, sph, cp, sp = math.cos(p1), math.sin(p1), math.cos(ph), math.sin(ph), math.cos(ps), math.sin(ps)
    h = ay + L2 * csk + L1 * cs - L1 * c1 - L2 * cph + LF * sp - L3 * cp
    v = (-L2 * ssk * dsk - L1 * ss_ * ds + L1 * s1 * d1 + L2 * sph * dph + (LF * cp + L3 * sp) * dps)
    a = (-L2 * (csk * dsk * dsk + ssk * ddsk) - L1 * (cs * ds * ds + ss_ * dds) + L1 * (c1 * d1 * d1 + s1 * dd1)
         + L2 * (cph * dph * dph + sph * ddph) + (-LF * sp + L3 * cp) * dps * dps + (LF * cp + L3 * sp) * ddps)
    return h, v, a


# ==============================================================================================
# Single stance (Eq. 3) + swing (Eqs. 5-6)
# ==============================================================================================

@njit(cache=True)
def paper_stance_coefficient(b):
    """Eq. 3 as printed: θ̈ = c·sin θ, c = 6g(...)/(M2L2² + M1(L1+2L2)² + 12M4(L1+L2)²)."""
    L1, L2, M1, M2, M4 = b[B_L1], b[B_L2], b[B_M1], b[B_M2], b[B_M4]
    num = 6 * G * (M1 * L1 + M2 * L2 + 2 * M1 * L2 + 2 * M4 * (L1 + L2))
    return num / (M2 * L2 ** 2 + M1 * (L1 + 2 * L2) ** 2 + 12 * M4 * (L1 + L2) ** 2)


@njit(cache=True)
def derived_stance_coefficient(b):
    """Eq. 3 derived (denominator 12·I_ankle including each rod's own inertia)."""
    L1, L2, M1, M2, M4 = b[B_L1], b[B_L2], b[B_M1], b[B_M2], b[B_M4]
    num = 6 * G * (M1 * L1 + M2 * L2 + 2 * M1 * L2 + 2 * M4 * (L1 + L2))
    return num / (4 * M2 * L2 ** 2 + M1 * L1 ** 2 + 3 * M1 * (L1 + 2 * L2) ** 2 + 12 * M4 * (L1 + L2) ** 2)


@njit(cache=True, inline='always')
def stance_accel_kernel(c, knee, th, dth, paper, w):
    """θ̈ of the stance hip: the stance chain with the knee locked (S = [1, 1]ᵀ), or Eq. 3 printed."""
    if paper:
        return c[C_PAPER_STANCE] * math.sin(th)
    a0, a1 = th - knee + HALF_PI, th + HALF_PI
    w[0], w[1], w[2], w[3] = math.cos(a0), math.cos(a1), math.sin(a0), math.sin(a1)
    w[4] = dth
    w[5] = dth
    chain_mass_bias_w(c, C_ST, G_ST, 2, w, 0, 2, 4, 6, 10)
    return -(w[10] + w[11]) / (w[6] + w[7] + w[8] + w[9])


@njit(cache=True, inline='always')
def stance_knee_mass_bias(c, th, knee, dth, dknee, w):
    """Mass matrix (m00, m01, m11) and bias (h0, h1) of the stance leg with a free knee, in
    q = [θ_s1, θ_sk] (hip, knee flexion): the chain [shank, thigh + M4] on the ankle with
    a = [θ_s1 − θ_sk + π/2, θ_s1 + π/2] = S q + a0, S = [[1, −1], [1, 0]]: Sᵀ M S, Sᵀ h."""
    a0, a1 = th - knee + HALF_PI, th + HALF_PI
    w[0], w[1], w[2], w[3] = math.cos(a0), math.cos(a1), math.sin(a0), math.sin(a1)
    w[4] = dth - dknee
    w[5] = dth
    chain_mass_bias_w(c, C_ST, G_ST, 2, w, 0, 2, 4, 6, 10)
    M00, M01, M10, M11 = w[6], w[7], w[8], w[9]
    return M00 + M01 + M10 + M11, -(M00 + M10), M00, w[10] + w[11], -w[10]


@njit(cache=True, inline='always')
def stance_knee_torque(p, knee, dknee):
    """The yielding stance knee's spring-damper −k(θ_k − θ_rest) − d·θ̇_k (Nm, flexion +)."""
    return -p[P_SK_K] * (knee - p[P_SK_REST]) - p[P_SK_D] * dknee


@njit(cache=True, inline='always')
def stance_free_accel_kernel(c, p, th, knee, dth, dknee, w):
    """(θ̈_s1, θ̈_sk) of the stance leg with its knee free (Lagrange's equations of the 2-link chain
    on the ankle, the knee spring-damper the only generalized force, on θ_sk)."""
    m00, m01, m11, h0, h1 = stance_knee_mass_bias(c, th, knee, dth, dknee, w)
    r0, r1 = -h0, stance_knee_torque(p, knee, dknee) - h1
    det = m00 * m11 - m01 * m01
    return (r0 * m11 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det


@njit(cache=True)
def stance_knee_lock_kernel(c, y, out, w):
    """Lock the stance knee at its extension stop: a plastic impact conserving the stance leg's
    angular momentum about its ankle, p = m00 θ̇_s1 + m01 θ̇_sk (θ_s1 rotates the whole chain about
    the ankle), so θ̇_s1⁺ = θ̇_s1 + (m01/m00) θ̇_sk, θ̇_sk⁺ = 0; the swing leg is unaffected (the
    paper's decoupling). y⁺ into out (10)."""
    for i in range(NY_KNEE):
        out[i] = y[i]
    m00, m01, m11, h0, h1 = stance_knee_mass_bias(c, y[0], y[8], y[4], y[9], w)
    out[4] = y[4] + m01 / m00 * y[9]
    out[8], out[9] = 0.0, 0.0
    return True


# ----------------------------------------------------------------------------------------------
# Heel-off: the stance foot on its toe tip, the forefoot rocker (docs/equations.md §3)
# ----------------------------------------------------------------------------------------------

@njit(cache=True, inline='always')
def heel_off_gear(p, s0, s):
    """(ψ, dψ/ds, d²ψ/ds²) of the forefoot rocker: the stance foot's pitch (toe up +) as a function of
    the stance shank's inclination s, ψ = −κ_f g(s₀ − s), g(u) = u²/(2w) for 0 ≤ u < w, u − w/2 for
    u ≥ w, 0 for u < 0 (the heel on the ground). C¹ in s: at heel-off (s = s₀) ψ = dψ/ds = 0, so the
    switch from the ankle pivot to the toe pivot moves no mass (no impact)."""
    return heel_off_gear_kw(p[P_HO_K], p[P_HO_W], s0, s)


@njit(cache=True, inline='always')
def heel_off_gear_kw(kap, wr, s0, s):
    """`heel_off_gear` with the ratio κ_f and ramp w given directly."""
    u = s0 - s
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u < wr:
        return -kap * u * u / (2.0 * wr), kap * u / wr, -kap / wr
    return -kap * (u - 0.5 * wr), kap, 0.0


@njit(cache=True, inline='always')
def toe_ankle_kernel(b, p, s0, tx, ty, s, ds, dds):
    """The stance ankle on its toe pivot (tx, ty): position, velocity and acceleration
    (ax, ay, vx, vy, accx, accy) for the shank inclination s, ṡ, s̈ (the toe→ankle link at
    a_F = π − α_F + ψ(s), α_F the foot link's angle)."""
    psi, d1, d2 = heel_off_gear(p, s0, s)
    aF = math.pi - b[B_FOOT_ANGLE] + psi
    lf = b[B_FOOT_LINK]
    ca, sa = math.cos(aF), math.sin(aF)
    da = d1 * ds
    dda = d2 * ds * ds + d1 * dds
    return (tx + lf * ca, ty + lf * sa, -lf * sa * da, lf * ca * da,
            -lf * (sa * dda + ca * da * da), lf * (ca * dda - sa * da * da))


@njit(cache=True, inline='always')
def ss_toe_mass_bias(b, c, p, s0, th, knee, dth, dknee, w):
    """Mass matrix (m00, m01, m11) and bias (h0, h1) of the stance leg on its toe tip in q = [θ_s1, θ_sk]:
    the chain [toe→ankle link (M3 at the ankle), shank, thigh + M4] with a = A(q) = [π − α_F + ψ(s),
    s + π/2, θ_s1 + π/2], s = θ_s1 − θ_sk, Jacobian J = [[ψ', −ψ'], [1, −1], [1, 0]], ä = J q̈ +
    [ψ'' ṡ², 0, 0]: Jᵀ M J and Jᵀ(h + M[:, 0] ψ'' ṡ²)."""
    s = th - knee
    dsh = dth - dknee
    psi, d1, d2 = heel_off_gear(p, s0, s)
    aF = math.pi - b[B_FOOT_ANGLE] + psi
    a1, a2 = s + HALF_PI, th + HALF_PI
    w[0], w[1], w[2] = math.cos(aF), math.cos(a1), math.cos(a2)
    w[3], w[4], w[5] = math.sin(aF), math.sin(a1), math.sin(a2)
    w[6], w[7], w[8] = d1 * dsh, dsh, dth
    chain_mass_bias_w(c, C_TO, G_TO, 3, w, 0, 3, 6, 9, 18)
    g2 = d2 * dsh * dsh
    h0 = w[18] + w[9] * g2
    h1 = w[19] + w[12] * g2
    h2 = w[20] + w[15] * g2
    # J columns: jt = [d1, 1, 1] (θ_s1), jk = [−d1, −1, 0] (θ_sk)
    Mjt0 = w[9] * d1 + w[10] + w[11]
    Mjt1 = w[12] * d1 + w[13] + w[14]
    Mjt2 = w[15] * d1 + w[16] + w[17]
    Mjk0 = -(w[9] * d1 + w[10])
    Mjk1 = -(w[12] * d1 + w[13])
    Mjk2 = -(w[15] * d1 + w[16])
    m00 = d1 * Mjt0 + Mjt1 + Mjt2
    m01 = d1 * Mjk0 + Mjk1 + Mjk2
    m11 = -(d1 * Mjk0 + Mjk1)
    return m00, m01, m11, d1 * h0 + h1 + h2, -(d1 * h0 + h1)


@njit(cache=True, inline='always')
def ss_toe_accel_kernel(b, c, p, s0, th, knee, dth, dknee, free, w):
    """(θ̈_s1, θ̈_sk) of the stance leg on its toe: the knee free (its spring-damper the only
    generalized force) or locked at `knee` (θ̈_sk = 0). The gear is workless (a holonomic constraint)."""
    m00, m01, m11, h0, h1 = ss_toe_mass_bias(b, c, p, s0, th, knee, dth, dknee, w)
    if not free:
        return -h0 / m00, 0.0
    r0, r1 = -h0, stance_knee_torque(p, knee, dknee) - h1
    det = m00 * m11 - m01 * m01
    return (r0 * m11 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det


@njit(cache=True, inline='always')
def ss_swing_rhs(b, c, p, swing_side, knee_locked, ankle_locked, paper, y, dds, out, oo, w):
    """The swing leg's part of single stance's ẏ (into out[oo:oo+8], with the stance θ̈_s1 = dds):
    its hip and knee (one rigid pendulum with the knee locked), its ankle's return (Eqs. 5-6)."""
    if knee_locked:
        dd1 = swing_accel_locked_kernel(b, c, p, swing_side, paper, y[1], y[2], y[5], w)
        dd2 = 0.0
    else:
        dd1, dd2 = swing_accel_free_kernel(b, c, p, swing_side, paper, y[1], y[2], y[5], y[6], w)
    dd3 = ankle_accel_kernel(p, ankle_locked, y[3], y[7])
    out[oo], out[oo + 1], out[oo + 2], out[oo + 3] = y[4], y[5], y[6], y[7]
    out[oo + 4], out[oo + 5], out[oo + 6], out[oo + 7] = dds, dd1, dd2, dd3


@njit(cache=True)
def ss_toe_rhs_kernel(b, c, p, swing_side, knee, knee_locked, ankle_locked, paper, s0, y, out, oo, w, sk=SK_OFF):
    """ẏ of single stance + swing with the stance foot on its toe (heel-off; `ss_rhs_kernel`'s layout
    and modes): the stance leg by `ss_toe_accel_kernel`, the swing leg as in `ss_rhs_kernel`."""
    # one inlined call with the mode's arguments (numba types and lowers an inlined body per call site)
    if sk == SK_FREE:
        kn, dkn, free = y[8], y[9], True
    elif sk == SK_LOCKED:
        kn, dkn, free = y[8], 0.0, False
    else:
        kn, dkn, free = knee, 0.0, False
    dds, ddk = ss_toe_accel_kernel(b, c, p, s0, y[0], kn, y[4], dkn, free, w)
    if sk == SK_FREE:
        out[oo + 8], out[oo + 9] = y[9], ddk
    elif sk == SK_LOCKED:
        out[oo + 8], out[oo + 9] = 0.0, 0.0
    ss_swing_rhs(b, c, p, swing_side, knee_locked, ankle_locked, paper, y, dds, out, oo, w)


@njit(cache=True)
def toe_knee_lock_kernel(b, c, p, s0, y, out, w):
    """`stance_knee_lock_kernel` on the toe: the plastic lock at the extension stop conserves the
    generalized momentum of θ_s1 (the whole chain turning about the toe), m00 θ̇_s1 + m01 θ̇_sk."""
    for i in range(NY_KNEE):
        out[i] = y[i]
    m00, m01, m11, h0, h1 = ss_toe_mass_bias(b, c, p, s0, y[0], y[8], y[4], y[9], w)
    out[4] = y[4] + m01 / m00 * y[9]
    out[8], out[9] = 0.0, 0.0
    return True


@njit(cache=True, inline='always')
def toe_free_knee_accel(b, c, p, s0, y, w):
    """θ̈_sk a stance knee on the toe would have if free, at its current rate (the unlock test)."""
    return ss_toe_accel_kernel(b, c, p, s0, y[0], y[8], y[4], y[9], True, w)[1]


@njit(cache=True, inline='always')
def swing_torques_kernel(p, side, th1, th2, dth1, dth2):
    """Hip and knee torques of the swing leg: −k(θ − θ⁰) − d θ̇ (k_i13, k_i23)."""
    o = (side - 1) * NPS
    t1 = -p[o + P_K13] * (th1 - p[o + P_R13]) - p[o + P_D1] * dth1
    t2 = -p[o + P_K23] * (th2 - p[o + P_R23]) - p[o + P_D2] * dth2 + knee_brake_kernel(p, th2, dth2)
    return t1, t2


@njit(cache=True, inline='always')
def knee_brake_kernel(p, th2, dth2):
    """Terminal-swing knee brake (hamstrings): below the knee flexion θ_b a one-sided flexing
    torque τ = max(0, k_b·δ − d_b·(δ/θ_b)·θ̇_2), δ = θ_b − θ_2 > 0; its damping ramps from 0 at θ_b to
    d_b at full extension, so the torque is continuous in θ_2 (0 when k_b = d_b = 0, `paper()`)."""
    rest = p[P_BRAKE_REST]
    d = rest - th2
    if d <= 0.0 or rest <= 0.0:
        return 0.0
    t = p[P_BRAKE_K] * d - p[P_BRAKE_D] * (d / rest) * dth2
    return t if t > 0.0 else 0.0


@njit(cache=True, inline='always')
def swing_mass_bias_kernel(c, th1, th2, dth1, dth2, w):
    """Mass matrix (m00, m01, m10, m11) and bias (h0, h1) of the swing leg in (θ_w1, θ_w2):
    Sᵀ M S and Sᵀ h with a = [θ1 − π/2, θ1 − θ2 − π/2] = S θ + a0, S = [[1, 0], [1, −1]]."""
    a0, a1 = th1 - HALF_PI, th1 - th2 - HALF_PI
    w[0], w[1], w[2], w[3] = math.cos(a0), math.cos(a1), math.sin(a0), math.sin(a1)
    w[4] = dth1
    w[5] = dth1 - dth2
    chain_mass_bias_w(c, C_SW, G_SW, 2, w, 0, 2, 4, 6, 10)
    M0, M1, M2, M3 = w[6], w[7], w[8], w[9]
    m00 = M0 + M2 + M1 + M3
    m01 = -(M1 + M3)
    m10 = -(M2 + M3)
    m11 = M3
    return m00, m01, m10, m11, w[10] + w[11], -w[11]


@njit(cache=True, inline='always')
def paper_swing_kernel(b, p, side, th1, th2, dth1, dth2):
    """Eqs. 5-6 exactly as printed (θ_i2 in their trigonometric terms read as the absolute shank
    angle; k·θ in Nm/deg × deg; the knee spring in Eq. 6 only; no foot mass): (θ̈_w1, θ̈_w2)."""
    L1, L2, M1, M2 = b[B_L1], b[B_L2], b[B_M1], b[B_M2]
    o = (side - 1) * NPS
    k13, k23 = p[o + P_K13_PAPER_DEG], p[o + P_K23_PAPER_DEG]
    phi1, phi2 = th1, th1 - th2
    dphi1, dphi2 = dth1, dth1 - dth2
    cc, s = math.cos(phi1 - phi2), math.sin(phi1 - phi2)
    a00 = 12 * M1 * L1 ** 2 + 6 * M2 * L1 ** 2
    a01 = 3 * M2 * L1 * L2 * cc
    a11 = 2 * M2 * L2 ** 2
    r0 = (-3 * M2 * L1 * L2 * dphi2 ** 2 * s - 3 * M1 * L1 * G * math.sin(phi1)
          - 6 * M2 * L1 * G * math.sin(phi1) - 6 * k13 * math.degrees(th1))
    r1 = 3 * M2 * L1 * L2 * dphi1 ** 2 * s - 3 * M2 * L2 * G * math.sin(phi2) - 6 * k23 * math.degrees(th2)
    det = a00 * a11 - a01 * a01
    dd1 = (r0 * a11 - a01 * r1) / det
    dd2 = (a00 * r1 - a01 * r0) / det
    return dd1, dd1 - dd2


@njit(cache=True, inline='always')
def swing_accel_free_kernel(b, c, p, side, paper, th1, th2, dth1, dth2, w):
    """(θ̈_w1, θ̈_w2) of the free-knee swing leg."""
    if paper:
        return paper_swing_kernel(b, p, side, th1, th2, dth1, dth2)
    t1, t2 = swing_torques_kernel(p, side, th1, th2, dth1, dth2)
    m00, m01, m10, m11, h0, h1 = swing_mass_bias_kernel(c, th1, th2, dth1, dth2, w)
    r0, r1 = t1 - h0, t2 - h1
    det = m00 * m11 - m01 * m10
    return (r0 * m11 - m01 * r1) / det, (m00 * r1 - m10 * r0) / det


@njit(cache=True, inline='always')
def swing_accel_locked_kernel(b, c, p, side, paper, th1, th2, dth1, w):
    """θ̈_w1 of the swing leg as one rigid pendulum, knee locked at θ_w2 (hip spring only)."""
    t1, _ = swing_torques_kernel(p, side, th1, th2, dth1, 0.0)
    if paper:
        # Eq. 5 + Eq. 6 with φ1 = φ2 (knee locked straight): the velocity terms cancel.
        L1, L2, M1, M2 = b[B_L1], b[B_L2], b[B_M1], b[B_M2]
        I = (12 * M1 + 6 * M2) * L1 ** 2 + 6 * M2 * L1 * L2 + 2 * M2 * L2 ** 2
        k13 = p[(side - 1) * NPS + P_K13_PAPER_DEG]
        gterm = (3 * M1 * L1 + 6 * M2 * L1 + 3 * M2 * L2) * G * math.sin(th1)
        return -(gterm + 6 * k13 * math.degrees(th1)) / I
    m00, m01, m10, m11, h0, h1 = swing_mass_bias_kernel(c, th1, th2, dth1, 0.0, w)
    return (t1 - h0) / m00  # the θ_w1 row, θ_w2 held


@njit(cache=True, inline='always')
def ankle_accel_kernel(p, locked, th3, dth3):
    """The swing ankle's return to its target θ*: θ̈ = −ω²(θ − θ*) − 2ζωθ̇ (0 once locked)."""
    if locked:
        return 0.0
    om = p[P_ANKLE_OMEGA]
    return -om * om * (th3 - p[P_ANKLE_TARGET]) - 2 * p[P_ANKLE_ZETA] * om * dth3


@njit(cache=True)
def ss_rhs_kernel(b, c, p, swing_side, knee, knee_locked, ankle_locked, paper, y, out, oo, w, sk=SK_OFF):
    """ẏ (into out[oo:oo+8]) of single stance + swing, y = [θ_s1, θ_w1, θ_w2, θ_w3, θ̇_s1, θ̇_w1, θ̇_w2, θ̇_w3];
    with the stance knee as a state (sk = SK_LOCKED / SK_FREE) y[8:10] = [θ_sk, θ̇_sk] and
    out[oo+8:oo+10] its rates (`knee` is then ignored)."""
    if sk == SK_FREE:
        dds, ddk = stance_free_accel_kernel(c, p, y[0], y[8], y[4], y[9], w)
        out[oo + 8], out[oo + 9] = y[9], ddk
    else:  # one inlined call with the mode's arguments (numba types and lowers an inlined body per call site)
        locked = sk == SK_LOCKED
        dds = stance_accel_kernel(c, y[8] if locked else knee, y[0], y[4], False if locked else paper, w)
        if locked:
            out[oo + 8], out[oo + 9] = 0.0, 0.0
    ss_swing_rhs(b, c, p, swing_side, knee_locked, ankle_locked, paper, y, dds, out, oo, w)


@njit(cache=True)
def swing_knee_impact_kernel(c, paper, y, out, w):
    """Lock the swing knee (θ_w2 → 0 rate): a plastic impact conserving the leg's angular momentum
    about the hip (the projection of q̇ onto θ̇_w2 = 0 in the swing mass metric); writes y⁺ to out."""
    for i in range(8):
        out[i] = y[i]
    if paper:
        out[6] = 0.0
        return True
    m00, m01, m10, m11, h0, h1 = swing_mass_bias_kernel(c, y[1], y[2], y[5], y[6], w)
    M, Gm, dq, res = w[16:20], w[20:22], w[22:24], w[24:26]  # rare (impacts): views are fine
    M[0], M[1], M[2], M[3] = m00, m01, m10, m11
    Gm[0], Gm[1] = 0.0, 1.0
    dq[0], dq[1] = y[5], y[6]
    if not project_velocity_kernel(M, 2, Gm, 1, dq, res, w[32:]):
        return False
    out[5], out[6] = res[0], 0.0  # θ̇_w2 = 0 exactly (its roundoff would read as flexing)
    return True


# ==============================================================================================
# Double stance (§2.3, Appendix A derived)
# ==============================================================================================
# q = [θ_f1, θ_r1, θ_r2, θ_r3]; link directions a = S q + a0 for
# [front shank, front thigh, rear foot link, rear shank, rear thigh]:
#   S = [[1,0,0,0], [1,0,0,0], [0,1,-1,1], [0,1,-1,0], [0,1,0,0]],
#   a0 = [π/2 − front_knee, π/2, π − δ0, π/2, π/2].

@njit(cache=True, inline='always')
def ds_angles(b, front_knee, q, a):
    a[0] = q[0] + HALF_PI - front_knee
    a[1] = q[0] + HALF_PI
    a[2] = q[1] - q[2] + q[3] + math.pi - b[B_FOOT_ANGLE]
    a[3] = q[1] - q[2] + HALF_PI
    a[4] = q[1] + HALF_PI


# Work layout of the double-stance kernels (offsets into w): a 0:5, ȧ 5:10, front M 10:14, h 14:16,
# trailing M 16:25, h 25:28, u 28:37, Mq 40:56, hq 56:60, Gq 60:68, γ 68:70, τ 70:74,
# LDLᵀ solve 116:137, cos a 140:145, sin a 145:150, q̈ 150:154, λ 154:156.
W_MQ, W_HQ, W_GQ, W_GAM, W_TAU, W_DDQ, W_LAM = 40, 56, 60, 68, 70, 150, 154
# With the front knee free (sk = SK_FREE, the fifth coordinate θ_fk = y[8]): its mass-matrix entries
# (θ_f1, θ_fk), (θ_fk, θ_fk) 182:184, bias 184, hip-closure Jacobian column 186:188, torque 188,
# acceleration θ̈_fk 156.
W_MFK, W_HK, W_GK, W_TK, W_DDK = 182, 184, 186, 188, 156


@njit(cache=True, inline='always')
def ds_front_rocker(b, c, kappa, cf, q0, dq0, w, dk=0.0):
    """The front leg on its heel rocker (docs/equations.md §4): one chain from the heel,
    [heel→ankle link (M3 at the ankle), shank, thigh + M4], directions a = [cf + κq0 + α_h,
    q0 − k + π/2, q0 + π/2] (the shank's offset is applied by the caller), driven by q0 with
    S = [κ, 1, 1] (and by a free knee θ_fk, rate dk, with the column [−κ, −1, 0]: the foot's pitch is
    geared to the shank). Writes cos a, sin a, ȧ at w[160:169], M (3×3) at w[169:178], h at w[178:181]."""
    w[166], w[167], w[168] = kappa * (dq0 - dk), dq0 - dk, dq0
    chain_mass_bias_w(c, C_RK, G_RK, 3, w, 160, 163, 166, 169, 178)


@njit(cache=True, inline='always')
def ds_system_kernel(b, c, front_knee, fax, fay, rtx, rty, kappa, cf, y, w, sk=SK_OFF):
    """Mass matrix Mq (4×4), bias hq (4), hip-closure Jacobian Gq (2×4) and its velocity bias γ (2)
    of the double-stance chain (into w at W_MQ, W_HQ, W_GQ, W_GAM) for y = [q, q̇]; returns the hip
    gap (front hip − trailing hip) as (gx, gy). kappa > 0: the front leg is on its heel rocker,
    pivoting about its heel at (fax, fay) with its foot pitch ψ = cf + κ·θ_f1 (`ds_front_rocker`);
    kappa = 0: it pivots about its ankle at (fax, fay), foot flat. sk != SK_OFF: the front knee is
    y[8] (`front_knee` ignored); SK_FREE: it is the fifth coordinate (rate y[9]), its mass-matrix
    entries, bias and Jacobian column into w at W_MFK, W_HK, W_GK (the front and trailing blocks of
    the mass matrix stay uncoupled)."""
    dk = 0.0
    if sk != SK_OFF:
        front_knee = y[8]
    if sk == SK_FREE:
        dk = y[9]
    a0 = y[0] + HALF_PI - front_knee
    a1 = y[0] + HALF_PI
    a2 = y[1] - y[2] + y[3] + math.pi - b[B_FOOT_ANGLE]
    a3 = y[1] - y[2] + HALF_PI
    a4 = y[1] + HALF_PI
    c0, c1, c2, c3, c4 = math.cos(a0), math.cos(a1), math.cos(a2), math.cos(a3), math.cos(a4)
    s0, s1, s2, s3, s4 = math.sin(a0), math.sin(a1), math.sin(a2), math.sin(a3), math.sin(a4)
    w[140], w[141], w[142], w[143], w[144] = c0, c1, c2, c3, c4
    w[145], w[146], w[147], w[148], w[149] = s0, s1, s2, s3, s4
    da0 = y[4] - dk
    da1 = y[4]
    da2 = y[5] - y[6] + y[7]
    da3 = y[5] - y[6]
    da4 = y[5]
    w[5], w[6], w[7], w[8], w[9] = da0, da1, da2, da3, da4
    chain_mass_bias_w(c, C_RE, G_RE, 3, w, 142, 147, 7, 16, 25)
    for i in range(16):
        w[W_MQ + i] = 0.0
    lf0, lf1 = b[B_L2], b[B_L1]
    # front block (one coordinate q0) and its hip end
    if kappa > 0.0:
        aF = (cf + kappa * y[0] if sk == SK_OFF else cf + kappa * (y[0] - y[8])) + b[B_HEEL_ANGLE]
        cF, sF = math.cos(aF), math.sin(aF)
        lh = b[B_HEEL_LINK]
        w[160], w[161], w[162], w[163], w[164], w[165] = cF, c0, c1, sF, s0, s1
        ds_front_rocker(b, c, kappa, cf, y[0], y[4], w, dk)
        mf, hf = 0.0, 0.0
        for j in range(3):
            sj = kappa if j == 0 else 1.0
            hf += sj * w[178 + j]
            for k in range(3):
                mf += sj * (kappa if k == 0 else 1.0) * w[169 + j * 3 + k]
        w[W_MQ] = mf
        w[W_HQ] = hf
        if sk == SK_FREE:   # the knee column [−κ, −1, 0] of S (the foot geared to the shank)
            w[W_MFK] = -kappa * (kappa * w[169] + w[172] + w[175]) - (kappa * w[170] + w[173] + w[176])
            w[W_MFK + 1] = kappa * kappa * w[169] + kappa * (w[170] + w[172]) + w[173]
            w[W_HK] = -kappa * w[178] - w[179]
        gxf, gyf = -kappa * lh * sF - lf0 * s0 - lf1 * s1, kappa * lh * cF + lf0 * c0 + lf1 * c1
        dsh = y[4] - dk
        wfF = lh * kappa * kappa * dsh * dsh
        bfx, bfy = -wfF * cF, -wfF * sF
        fx, fy = fax + lh * cF + lf0 * c0 + lf1 * c1, fay + lh * sF + lf0 * s0 + lf1 * s1
    else:
        chain_mass_bias_w(c, C_ST, G_ST, 2, w, 140, 145, 5, 10, 14)
        w[W_MQ] = w[10] + w[11] + w[12] + w[13]
        w[W_HQ] = w[14] + w[15]
        if sk == SK_FREE:   # the knee column [−1, 0] of S
            w[W_MFK], w[W_MFK + 1], w[W_HK] = -(w[10] + w[12]), w[10], -w[14]
        gxf, gyf = -lf0 * s0 - lf1 * s1, lf0 * c0 + lf1 * c1
        bfx, bfy = 0.0, 0.0
        fx, fy = fax + lf0 * c0 + lf1 * c1, fay + lf0 * s0 + lf1 * s1
    # Sᵀ M S, rear block with T = [[1,-1,1],[1,-1,0],[1,0,0]]
    for r in range(3):  # u = Mr T
        m0, m1, m2 = w[16 + r * 3], w[16 + r * 3 + 1], w[16 + r * 3 + 2]
        w[28 + r * 3] = m0 + m1 + m2
        w[28 + r * 3 + 1] = -(m0 + m1)
        w[28 + r * 3 + 2] = m0
    for j in range(3):
        u0, u1, u2 = w[28 + j], w[31 + j], w[34 + j]
        w[W_MQ + 4 + 1 + j] = u0 + u1 + u2
        w[W_MQ + 8 + 1 + j] = -(u0 + u1)
        w[W_MQ + 12 + 1 + j] = u0
    w[W_HQ + 1] = w[25] + w[26] + w[27]
    w[W_HQ + 2] = -(w[25] + w[26])
    w[W_HQ + 3] = w[25]
    # hip closure: front end − rear end; Jacobians of the ends [−l sin a; l cos a]
    lr0, lr1, lr2 = b[B_FOOT_LINK], b[B_L2], b[B_L1]
    gx2, gy2 = lr0 * s2, -lr0 * c2
    gx3, gy3 = lr1 * s3, -lr1 * c3
    gx4, gy4 = lr2 * s4, -lr2 * c4
    w[W_GQ], w[W_GQ + 4] = gxf, gyf
    w[W_GK], w[W_GK + 1] = lf0 * s0, -lf0 * c0     # ∂(front hip)/∂θ_fk (the shank turns by −θ_fk)
    if kappa > 0.0:                                # ... and the heel link by −κ θ_fk
        w[W_GK] += kappa * b[B_HEEL_LINK] * w[163]
        w[W_GK + 1] -= kappa * b[B_HEEL_LINK] * w[160]
    w[W_GQ + 1], w[W_GQ + 5] = gx2 + gx3 + gx4, gy2 + gy3 + gy4
    w[W_GQ + 2], w[W_GQ + 6] = -(gx2 + gx3), -(gy2 + gy3)
    w[W_GQ + 3], w[W_GQ + 7] = gx2, gy2
    # γ = front end-acceleration bias − rear one, bias = −Σ l ȧ² (cos a, sin a)
    wf0, wf1 = lf0 * da0 * da0, lf1 * da1 * da1
    wr0, wr1, wr2 = lr0 * da2 * da2, lr1 * da3 * da3, lr2 * da4 * da4
    w[W_GAM] = bfx - (wf0 * c0 + wf1 * c1) + (wr0 * c2 + wr1 * c3 + wr2 * c4)
    w[W_GAM + 1] = bfy - (wf0 * s0 + wf1 * s1) + (wr0 * s2 + wr1 * s3 + wr2 * s4)
    rx, ry = rtx + lr0 * c2 + lr1 * c3 + lr2 * c4, rty + lr0 * s2 + lr1 * s3 + lr2 * s4
    return fx - rx, fy - ry


@njit(cache=True, inline='always')
def ds_torques_kernel(b, p, front_side, push, y, w):
    """Hip springs k_i12 on both thighs, the trailing knee spring k_r22, the push-off
    T_r32 = r·M0 (Eq. 4) plantar-flexing the trailing ankle (a share flexing the knee): τ into w[W_TAU:]."""
    f = (front_side - 1) * NPS
    r = (2 - front_side) * NPS
    T = p[r + P_PUSH_PER_KG] * b[B_M0] if push else 0.0
    w[W_TAU] = -p[f + P_K12] * (y[0] - p[f + P_R12]) - p[f + P_D1] * y[4]
    w[W_TAU + 1] = -p[r + P_K12] * (y[1] - p[r + P_R12]) - p[r + P_D1] * y[5]
    w[W_TAU + 2] = -p[r + P_K22] * (y[2] - p[r + P_R22]) - p[r + P_D2] * y[6] + p[P_PUSH_KNEE_FRACTION] * T
    w[W_TAU + 3] = -T - p[r + P_D3] * y[7]


@njit(cache=True, inline='always')
def _ds_reduction(w, T, knee_locked, foot_flat):
    """T (3×n into w[T:T+9], row stride 3): the trailing leg's q_r = T·u for its active stops (knee
    locked: θ_r2 = 0; foot flat: θ_r3 = θ_r2 − θ_r1); returns n, the number of free coordinates u."""
    for i in range(9):
        w[T + i] = 0.0
    if knee_locked and foot_flat:      # u = [θ_r1]: θ_r2 = 0, θ_r3 = −θ_r1
        n = 1
        w[T], w[T + 6] = 1.0, -1.0
    elif knee_locked:                  # u = [θ_r1, θ_r3]
        n = 2
        w[T], w[T + 7] = 1.0, 1.0
    elif foot_flat:                    # u = [θ_r1, θ_r2]: θ_r3 = θ_r2 − θ_r1
        n = 2
        w[T], w[T + 4], w[T + 6], w[T + 7] = 1.0, 1.0, -1.0, 1.0
    else:
        n = 3
        w[T], w[T + 4], w[T + 8] = 1.0, 1.0, 1.0
    return n


@njit(cache=True, inline='always')
def _ds_trailing_solve(w, n, T, X, L, GR, G):
    """The trailing block of `ds_solve_kernel`: M_u = TᵀM_rT by LDLᵀ into L, and M_u⁻¹ applied to the
    reduced force r and hip-closure columns g_x, g_y into X (n×3), G_r T into GR. False if M_u is not
    positive definite."""
    for i in range(n):
        r_, gxr, gyr = 0.0, 0.0, 0.0
        for a in range(3):
            t = w[T + a * 3 + i]
            if t != 0.0:
                r_ += t * (w[W_TAU + 1 + a] - w[W_HQ + 1 + a])
                gxr += t * w[G + 1 + a]
                gyr += t * w[G + 5 + a]
        w[X + i * 3], w[X + i * 3 + 1], w[X + i * 3 + 2] = r_, gxr, gyr
        w[GR + i], w[GR + 3 + i] = gxr, gyr
        for j in range(n):
            acc = 0.0
            for a in range(3):
                ta = w[T + a * 3 + i]
                if ta == 0.0:
                    continue
                for bb in range(3):
                    tb = w[T + bb * 3 + j]
                    if tb != 0.0:
                        acc += ta * w[W_MQ + (1 + a) * 4 + 1 + bb] * tb
            w[L + i * 3 + j] = acc
    for j in range(n):
        d = w[L + j * 3 + j]
        for k in range(j):
            d -= w[L + j * 3 + k] * w[L + j * 3 + k] * w[L + k * 3 + k]
        if not d > 0.0:
            return False
        w[L + j * 3 + j] = d
        for i in range(j + 1, n):
            v = w[L + i * 3 + j]
            for k in range(j):
                v -= w[L + i * 3 + k] * w[L + j * 3 + k] * w[L + k * 3 + k]
            w[L + i * 3 + j] = v / d
    for col in range(3):
        for i in range(n):
            v = w[X + i * 3 + col]
            for k in range(i):
                v -= w[L + i * 3 + k] * w[X + k * 3 + col]
            w[X + i * 3 + col] = v
        for i in range(n):
            w[X + i * 3 + col] /= w[L + i * 3 + i]
        for i in range(n - 1, -1, -1):
            v = w[X + i * 3 + col]
            for k in range(i + 1, n):
                v -= w[L + k * 3 + i] * w[X + k * 3 + col]
            w[X + i * 3 + col] = v
    return True


BAUMGARTE_HZ = 20.0


@njit(cache=True)
def ds_solve_kernel(b, c, p, front_side, front_knee, fax, fay, rtx, rty, kappa, cf, knee_locked, foot_flat, push,
                    baumgarte_hz, y, w, sk=SK_OFF):
    """q̈ (into w[W_DDQ:W_DDQ+4]) and the hip force λ (w[W_LAM:W_LAM+2], on the front chain) from
    the KKT system [M −Gᵀ; G 0][q̈; λ] = [Q − h; −γ − 2ω Ġap − ω² gap] (Baumgarte ω = 2π·f),
    y = [q, q̇]. The trailing leg's coordinates q_r = [θ_r1, θ_r2, θ_r3] = T·u are reduced by its
    active stops: knee locked (θ_r2 = 0) and/or foot flat (pitch θ_r1 − θ_r2 + θ_r3 = 0, the foot
    pivoting about its ankle instead of its toe). sk = SK_FREE: the front knee θ_fk = y[8] is a fifth
    coordinate with the stance-knee spring-damper, the front block of M is 2×2, θ̈_fk into w[W_DDK].
    Returns False if singular."""
    gx, gy = ds_system_kernel(b, c, front_knee, fax, fay, rtx, rty, kappa, cf, y, w, sk)
    ds_torques_kernel(b, p, front_side, push, y, w)
    om = 2 * math.pi * baumgarte_hz
    G = W_GQ
    dgx = w[G] * y[4] + w[G + 1] * y[5] + w[G + 2] * y[6] + w[G + 3] * y[7]
    dgy = w[G + 4] * y[4] + w[G + 5] * y[5] + w[G + 6] * y[6] + w[G + 7] * y[7]
    if sk == SK_FREE:
        dgx += w[W_GK] * y[9]
        dgy += w[W_GK + 1] * y[9]
        w[W_TK] = stance_knee_torque(p, y[8], y[9])
    cx = -w[W_GAM] - 2 * om * dgx - om * om * gx
    cy = -w[W_GAM + 1] - 2 * om * dgy - om * om * gy
    # T (3×n, row stride 3) maps the free trailing coordinates u onto q_r.
    T = 90
    n = _ds_reduction(w, T, knee_locked, foot_flat)
    # The KKT system by its block structure: M is block diagonal (front leg: q0; trailing leg: u),
    # so q̈ = M⁻¹(r + Gᵀλ) with (G M⁻¹ Gᵀ) λ = c − G M⁻¹ r.
    X, L, GR = 119, 128, 100  # X: n×3 (M_u⁻¹ r, M_u⁻¹ g_x, M_u⁻¹ g_y); L: LDLᵀ of M_u = TᵀM_rT; GR: G_r T
    if not _ds_trailing_solve(w, n, T, X, L, GR, G):
        return False
    mf = w[W_MQ]
    if not mf > 0.0:
        return False
    if sk == SK_FREE:   # the front block [θ_f1, θ_fk] (2×2)
        f_r, f_x, f_y, k_r, k_x, k_y = ds_front_knee_block(w)
        if math.isnan(f_r):
            return False
        sxx = w[G] * f_x + w[W_GK] * k_x
        sxy = w[G] * f_y + w[W_GK] * k_y
        syy = w[G + 4] * f_y + w[W_GK + 1] * k_y
        ux = w[G] * f_r + w[W_GK] * k_r
        uy = w[G + 4] * f_r + w[W_GK + 1] * k_r
    else:
        f_r, f_x, f_y = (w[W_TAU] - w[W_HQ]) / mf, w[G] / mf, w[G + 4] / mf
        k_r, k_x, k_y = 0.0, 0.0, 0.0
        sxx = w[G] * f_x
        sxy = w[G] * f_y
        syy = w[G + 4] * f_y
        ux = w[G] * f_r
        uy = w[G + 4] * f_r
    for i in range(n):
        gxi, gyi = w[GR + i], w[GR + 3 + i]
        sxx += gxi * w[X + i * 3 + 1]
        sxy += gxi * w[X + i * 3 + 2]
        syy += gyi * w[X + i * 3 + 2]
        ux += gxi * w[X + i * 3]
        uy += gyi * w[X + i * 3]
    det = sxx * syy - sxy * sxy
    if det == 0.0:
        return False
    bx, by = cx - ux, cy - uy
    lx = (bx * syy - sxy * by) / det
    ly = (sxx * by - sxy * bx) / det
    w[W_DDQ] = f_r + f_x * lx + f_y * ly
    w[W_DDK] = k_r + k_x * lx + k_y * ly
    for a in range(3):
        acc = 0.0
        for i in range(n):
            acc += w[T + a * 3 + i] * (w[X + i * 3] + w[X + i * 3 + 1] * lx + w[X + i * 3 + 2] * ly)
        w[W_DDQ + 1 + a] = acc
    w[W_LAM], w[W_LAM + 1] = lx, ly
    return True


@njit(cache=True, inline='always')
def ds_front_knee_block(w):
    """M_f⁻¹ applied to the front block's generalized force r = [τ_f1 − h_f1, τ_fk − h_fk] and to
    the hip-closure columns g_x, g_y, M_f = [[m00, m0k], [m0k, mkk]] (free front knee):
    (r0, gx0, gy0, rk, gxk, gyk); NaN if M_f is not positive definite."""
    m00, m0k, mkk = w[W_MQ], w[W_MFK], w[W_MFK + 1]
    det = m00 * mkk - m0k * m0k
    if not det > 0.0:
        return math.nan, 0.0, 0.0, 0.0, 0.0, 0.0
    a0, ak = w[W_TAU] - w[W_HQ], w[W_TK] - w[W_HK]
    x0, xk = w[W_GQ], w[W_GK]
    y0, yk = w[W_GQ + 4], w[W_GK + 1]
    return ((a0 * mkk - m0k * ak) / det, (x0 * mkk - m0k * xk) / det, (y0 * mkk - m0k * yk) / det,
            (m00 * ak - m0k * a0) / det, (m00 * xk - m0k * x0) / det, (m00 * yk - m0k * y0) / det)


@njit(cache=True, inline='always')
def ds_toe_force_kernel(b, y, w):
    """Ground reaction (N) on the trailing toe from Newton's law for the trailing chain:
    Σ m·a_com + (0, g Σm) + λ, with q̈, λ in w from `ds_solve_kernel` at this y. Returns (Fx, Fy)."""
    a2 = y[1] - y[2] + y[3] + math.pi - b[B_FOOT_ANGLE]
    a3 = y[1] - y[2] + HALF_PI
    a4 = y[1] + HALF_PI
    d2, d3, d4 = y[5] - y[6] + y[7], y[5] - y[6], y[5]
    dd = W_DDQ
    e2, e3, e4 = w[dd + 1] - w[dd + 2] + w[dd + 3], w[dd + 1] - w[dd + 2], w[dd + 1]
    L0, L1_, L2_ = b[B_FOOT_LINK], b[B_L2], b[B_L1]
    # link steps l (ä e_n − ȧ² e)
    c2, s2, c3, s3, c4, s4 = math.cos(a2), math.sin(a2), math.cos(a3), math.sin(a3), math.cos(a4), math.sin(a4)
    st2x, st2y = L0 * (-e2 * s2 - d2 * d2 * c2), L0 * (e2 * c2 - d2 * d2 * s2)
    st3x, st3y = L1_ * (-e3 * s3 - d3 * d3 * c3), L1_ * (e3 * c3 - d3 * d3 * s3)
    st4x, st4y = L2_ * (-e4 * s4 - d4 * d4 * c4), L2_ * (e4 * c4 - d4 * d4 * s4)
    M3, M2, M1 = b[B_M3], b[B_M2], b[B_M1]
    # foot link: no rod, end mass M3 at the ankle; shank rod M2; thigh rod M1
    ax, ay = st2x, st2y
    fx = M3 * ax
    fy = M3 * ay
    fx += M2 * (ax + st3x / 2)
    fy += M2 * (ay + st3y / 2)
    ax, ay = ax + st3x, ay + st3y
    fx += M1 * (ax + st4x / 2)
    fy += M1 * (ay + st4y / 2)
    m = M3 + M2 + M1
    return fx + w[W_LAM], fy + G * m + w[W_LAM + 1]


@njit(cache=True)
def ds_impact_kernel(b, c, front_knee, fax, fay, rtx, rty, kappa, cf, knee_locked, foot_flat, y, out, w,
                     sk=SK_OFF, front_lock=False):
    """Velocities after heel strike (or a trailing knee lock, or the trailing heel landing), into
    out (4): the plastic projection of q̇ = y[4:8] onto the closed chain (and θ̇_r2 = 0 if the knee
    is locked, θ̇_r1 − θ̇_r2 + θ̇_r3 = 0 if the trailing foot is flat). sk = SK_FREE: in the five
    coordinates with the free front knee (`ds_impact_knee_kernel`, out (5)); SK_LOCKED: the front
    knee is y[8] (at its stop)."""
    if sk == SK_FREE:
        return ds_impact_knee_kernel(b, c, fax, fay, rtx, rty, kappa, cf, knee_locked, foot_flat, front_lock, y, out, w)
    if sk != SK_OFF:
        front_knee = y[8]
    ds_system_kernel(b, c, front_knee, fax, fay, rtx, rty, kappa, cf, y, w)
    Gm = w[74:90]
    for i in range(8):
        Gm[i] = w[W_GQ + i]
    m = 2
    if knee_locked:
        for i in range(4):
            Gm[m * 4 + i] = 0.0
        Gm[m * 4 + 2] = 1.0
        m += 1
    if foot_flat:
        Gm[m * 4], Gm[m * 4 + 1], Gm[m * 4 + 2], Gm[m * 4 + 3] = 0.0, 1.0, -1.0, 1.0
        m += 1
    if not project_velocity_kernel(w[W_MQ:W_MQ + 16], 4, Gm, m, y[4:8], out, w[90:]):
        return False
    # the constraints exactly, not their roundoff: the lock tests read these signs
    if knee_locked:
        out[2] = 0.0
    if foot_flat:
        out[3] = out[2] - out[1]
    return True


@njit(cache=True, inline='always')
def ds_knee_rows(Gm, n, m, ir2, ir3, knee_locked, foot_flat):
    """Append the trailing stops' rows to the constraint matrix Gm (m rows of n so far, zeroed; the
    trailing knee θ_r2 in column ir2, θ_r1 and θ_r3 beside it): knee locked θ̇_r2 = 0, foot flat
    θ̇_r1 − θ̇_r2 + θ̇_r3 = 0. Returns the new row count."""
    if knee_locked:
        Gm[m * n + ir2] = 1.0
        m += 1
    if foot_flat:
        Gm[m * n + ir2 - 1], Gm[m * n + ir2], Gm[m * n + ir3] = 1.0, -1.0, 1.0
        m += 1
    return m


@njit(cache=True)
def ds_impact_knee_kernel(b, c, fax, fay, rtx, rty, kappa, cf, knee_locked, foot_flat, front_lock, y, out, w):
    """`ds_impact_kernel` with the front knee free: the plastic projection of [q̇, θ̇_fk] (y[4:8],
    y[9]) in u = [θ_f1, θ_r1, θ_r2, θ_r3, θ_fk] onto the closed chain and the active stops (the
    trailing knee, the trailing foot flat, the front knee at its extension stop if front_lock);
    [q̇⁺, θ̇_fk⁺] into out (5). False if singular."""
    ds_system_kernel(b, c, 0.0, fax, fay, rtx, rty, kappa, cf, y, w, SK_FREE)
    n = 5
    M5, Gm, u0 = w[200:225], w[225:250], w[250:255]
    for i in range(25):
        M5[i] = 0.0
        Gm[i] = 0.0
    for i in range(4):
        for j in range(4):
            M5[i * n + j] = w[W_MQ + i * 4 + j]
    M5[4], M5[20], M5[24] = w[W_MFK], w[W_MFK], w[W_MFK + 1]
    for j in range(4):
        Gm[j], Gm[n + j] = w[W_GQ + j], w[W_GQ + 4 + j]
    Gm[4], Gm[n + 4] = w[W_GK], w[W_GK + 1]
    m = ds_knee_rows(Gm, n, 2, 2, 3, knee_locked, foot_flat)
    if front_lock:
        Gm[m * n + 4] = 1.0
        m += 1
    u0[0], u0[1], u0[2], u0[3], u0[4] = y[4], y[5], y[6], y[7], y[9]
    if not project_velocity_kernel(M5, n, Gm, m, u0, out, w[260:]):
        return False
    if knee_locked:
        out[2] = 0.0
    if foot_flat:
        out[3] = out[2] - out[1]
    if front_lock:
        out[4] = 0.0
    return True


@njit(cache=True)
def ds_foot_slap_knee_kernel(b, c, hx, hy, rtx, rty, kappa, cf, knee_locked, foot_flat, y, out, w):
    """`ds_foot_slap_kernel` with the front knee free: the plastic impact in the six coordinates
    u = [a_F, θ_f1, θ_fk, θ_r1, θ_r2, θ_r3], the rocker chain's links [a_F, shank, thigh] = S u with
    S = [[1, 0, 0], [0, 1, −1], [0, 1, 0]] (its mass matrix SᵀMS); before ȧ_F = κ (θ̇_f1 − θ̇_fk) (the
    foot geared to the shank), after ȧ_F = 0 with the hip closed (and the trailing stops held).
    [q̇⁺, θ̇_fk⁺] into out (5)."""
    ds_system_kernel(b, c, 0.0, hx, hy, rtx, rty, kappa, cf, y, w, SK_FREE)
    n = 6
    M6, Gm, u0, u1 = w[200:236], w[236:272], w[272:278], w[278:284]
    for i in range(36):
        M6[i] = 0.0
        Gm[i] = 0.0
    R = 169  # the rocker chain's M (3×3, links [a_F, shank, thigh])
    m00, m01, m02 = w[R], w[R + 1], w[R + 2]
    m11, m12, m22 = w[R + 4], w[R + 5], w[R + 8]
    M6[0], M6[1], M6[2] = m00, m01 + m02, -m01
    M6[n + 1], M6[n + 2], M6[2 * n + 2] = m11 + 2 * m12 + m22, -(m11 + m12), m11
    M6[n], M6[2 * n], M6[2 * n + 1] = M6[1], M6[2], M6[n + 2]
    for i in range(3):
        for j in range(3):
            M6[(3 + i) * n + 3 + j] = w[W_MQ + (1 + i) * 4 + 1 + j]
    lh, lf0, lf1 = b[B_HEEL_LINK], b[B_L2], b[B_L1]
    Gm[0], Gm[1], Gm[2] = -lh * w[163], -lf0 * w[164] - lf1 * w[165], lf0 * w[164]
    Gm[n], Gm[n + 1], Gm[n + 2] = lh * w[160], lf0 * w[161] + lf1 * w[162], -lf0 * w[161]
    for j in range(3):
        Gm[3 + j] = w[W_GQ + 1 + j]
        Gm[n + 3 + j] = w[W_GQ + 5 + j]
    Gm[2 * n] = 1.0                                    # the foot stops
    m = ds_knee_rows(Gm, n, 3, 4, 5, knee_locked, foot_flat)
    u0[0], u0[1], u0[2], u0[3], u0[4], u0[5] = kappa * (y[4] - y[9]), y[4], y[9], y[5], y[6], y[7]
    if not project_velocity_kernel(M6, n, Gm, m, u0, u1, w[290:]):
        return False
    out[0], out[1], out[2], out[3], out[4] = u1[1], u1[3], u1[4], u1[5], u1[2]
    if knee_locked:
        out[2] = 0.0
    if foot_flat:
        out[3] = out[2] - out[1]
    return True


@njit(cache=True)
def ds_foot_slap_kernel(b, c, front_knee, hx, hy, rtx, rty, kappa, cf, knee_locked, foot_flat, y, out, w, sk=SK_OFF):
    """Foot flat at the end of the heel rocker (docs/equations.md §4): the front toe lands, the
    rocker's ankle constraint lets go and the ground stops the foot. A perfectly plastic impact in
    the five coordinates u = [a_F (heel→ankle link), θ_f1, θ_r1, θ_r2, θ_r3] with the rocker chain's
    mass matrix: before, ȧ_F = κ θ̇_f1; after, ȧ_F = 0 with the hip closed (and the trailing knee /
    foot stops held). The front leg then pivots about its ankle. q̇⁺ (4) into out; False if singular.
    sk = SK_FREE: with the front knee free (`ds_foot_slap_knee_kernel`, out (5)); SK_LOCKED: the
    front knee is y[8] (at its stop)."""
    if sk == SK_FREE:
        return ds_foot_slap_knee_kernel(b, c, hx, hy, rtx, rty, kappa, cf, knee_locked, foot_flat, y, out, w)
    if sk != SK_OFF:
        front_knee = y[8]
    ds_system_kernel(b, c, front_knee, hx, hy, rtx, rty, kappa, cf, y, w)
    n = 5
    M5, Gm, u0, u1 = w[200:225], w[225:250], w[250:255], w[255:260]
    for i in range(25):
        M5[i] = 0.0
        Gm[i] = 0.0
    M5[0] = w[169]
    M5[1] = w[170] + w[171]
    M5[5] = w[172] + w[175]
    M5[6] = w[173] + w[174] + w[176] + w[177]
    for i in range(3):
        for j in range(3):
            M5[(2 + i) * n + 2 + j] = w[W_MQ + (1 + i) * 4 + 1 + j]
    lh, lf0, lf1 = b[B_HEEL_LINK], b[B_L2], b[B_L1]
    Gm[0], Gm[1] = -lh * w[163], -lf0 * w[164] - lf1 * w[165]
    Gm[5], Gm[6] = lh * w[160], lf0 * w[161] + lf1 * w[162]
    for j in range(3):
        Gm[2 + j] = w[W_GQ + 1 + j]
        Gm[n + 2 + j] = w[W_GQ + 5 + j]
    Gm[2 * n] = 1.0                                    # the foot stops
    m = 3
    if knee_locked:
        Gm[m * n + 3] = 1.0
        m += 1
    if foot_flat:
        Gm[m * n + 2], Gm[m * n + 3], Gm[m * n + 4] = 1.0, -1.0, 1.0
        m += 1
    u0[0], u0[1], u0[2], u0[3], u0[4] = kappa * y[4], y[4], y[5], y[6], y[7]
    if not project_velocity_kernel(M5, n, Gm, m, u0, u1, w[260:]):
        return False
    out[0], out[1], out[2], out[3] = u1[1], u1[2], u1[3], u1[4]
    if knee_locked:
        out[2] = 0.0
    if foot_flat:
        out[3] = out[2] - out[1]
    return True


@njit(cache=True)
def stance_foot_load_kernel(b, ax, ay, knee, y, f, aay=0.0):
    """Vertical ground reaction (N) on the stance foot in single stance + swing, by Newton's law for
    the whole body: F_y = Σ m (ÿ + g) over the stance shank, thigh and foot, the upper body M4 at
    the hip, and the swing thigh, shank and foot (their accelerations as the model moves them; the
    stance foot is at rest). y = [θ_s, θ_w1, θ_w2, θ_w3, rates], f = ẏ; stance knee locked at `knee`,
    or y[8] moving at y[9], f[9] when the state carries it."""
    L1, L2 = b[B_L1], b[B_L2]
    M1, M2, M3, M4 = b[B_M1], b[B_M2], b[B_M3], b[B_M4]
    ds, dds = y[4], f[4]
    dsh, ddsh = ds, dds                                   # the stance shank's rate and acceleration
    if y.shape[0] > 8:
        knee = y[8]
        dsh, ddsh = ds - y[9], dds - f[9]
    a1, a2 = y[0] - knee + HALF_PI, y[0] + HALF_PI        # stance shank, thigh (pointing up)
    ys1 = L2 * (ddsh * math.cos(a1) - dsh * dsh * math.sin(a1))
    ys2 = L1 * (dds * math.cos(a2) - ds * ds * math.sin(a2))
    hip = ys1 + ys2
    b1, b2 = y[1] - HALF_PI, y[1] - y[2] - HALF_PI         # swing thigh, shank (pointing down)
    d1, d2 = y[5], y[5] - y[6]
    e1, e2 = f[5], f[5] - f[6]
    yw1 = L1 * (e1 * math.cos(b1) - d1 * d1 * math.sin(b1))
    yw2 = L2 * (e2 * math.cos(b2) - d2 * d2 * math.sin(b2))
    acc = M2 * ys1 / 2 + M1 * (ys1 + ys2 / 2) + M4 * hip
    acc += M1 * (hip + yw1 / 2) + M2 * (hip + yw1 + yw2 / 2) + M3 * (hip + yw1 + yw2)
    # on the toe (heel-off) the stance ankle accelerates (aay), and everything with it
    acc += aay * (M4 + 2 * (M1 + M2 + M3))
    return acc + G * (M4 + 2 * (M1 + M2 + M3))


# Heel strike in the whole body (floating hip), z = [ẋ_hip, ẏ_hip, φ̇_f1, φ̇_f2, φ̇_r1, φ̇_r2]: the
# front (landing) leg's thigh and shank, the trailing (stance) leg's thigh and shank, absolute
# angles from the vertical (forward +); M4 at the hip, M3 at each ankle (the feet carry no rotational
# inertia). Before the strike the hip moves with the stance leg and the swing leg with its own rates.
HS_TOE, HS_FLAT, HS_RELEASED = 0, 1, 2
HS_NZ = 6


@njit(cache=True)
def _hs_point_jacobian(b, leg, depth, phi1, phi2, frac, J, row):
    """Rows (x into J[row], y into J[row+1], 6 columns) of the velocity of a point on a leg: depth 1
    on the thigh at `frac` of its length, depth 2 on the shank at `frac`; leg 0 front, 1 rear."""
    for i in range(2 * HS_NZ):
        J[row * HS_NZ + i] = 0.0
    J[row * HS_NZ + 0] = 1.0
    J[(row + 1) * HS_NZ + 1] = 1.0
    c1 = 2 + 2 * leg
    l1 = b[B_L1] * (frac if depth == 1 else 1.0)
    J[row * HS_NZ + c1] = l1 * math.cos(phi1)
    J[(row + 1) * HS_NZ + c1] = l1 * math.sin(phi1)
    if depth == 2:
        l2 = b[B_L2] * frac
        J[row * HS_NZ + c1 + 1] = l2 * math.cos(phi2)
        J[(row + 1) * HS_NZ + c1 + 1] = l2 * math.sin(phi2)


@njit(cache=True, inline='always')
def _hs_mass_matrix(b, pf1, pf2, pr1, pr2, M, J):
    """The floating-hip mass matrix of the heel-strike impact (6×6 into M): M4 at the hip; each thigh
    and shank a rod (its COM's velocity and I about its COM); M3 at both ankles."""
    n = HS_NZ
    for i in range(36):
        M[i] = 0.0
    M[0] += b[B_M4]
    M[7] += b[B_M4]
    for leg in range(2):
        p1 = pf1 if leg == 0 else pr1
        p2 = pf2 if leg == 0 else pr2
        for depth, frac, mass in ((1, 0.5, b[B_M1]), (2, 0.5, b[B_M2]), (2, 1.0, b[B_M3])):
            _hs_point_jacobian(b, leg, depth, p1, p2, frac, J, 0)
            for i in range(n):
                for k in range(n):
                    M[i * n + k] += mass * (J[i] * J[k] + J[n + i] * J[n + k])
        c1 = 2 + 2 * leg
        M[c1 * n + c1] += b[B_M1] * b[B_L1] ** 2 / 12.0
        M[(c1 + 1) * n + c1 + 1] += b[B_M2] * b[B_L2] ** 2 / 12.0


@njit(cache=True, inline='always')
def _hs_rear_ankle_velocity(b, pr1, pr2, z, J):
    """The trailing ankle's velocity (vx, vy) at the floating-hip rates z (J: scratch, 2 rows)."""
    _hs_point_jacobian(b, 1, 2, pr1, pr2, 1.0, J, 0)
    vx = J[0] * z[0] + J[1] * z[1] + J[2] * z[2] + J[3] * z[3] + J[4] * z[4] + J[5] * z[5]
    vy = J[6] * z[0] + J[7] * z[1] + J[8] * z[2] + J[9] * z[3] + J[10] * z[4] + J[11] * z[5]
    return vx, vy


@njit(cache=True, inline='always')
def _hs_zero_row(Gm, m):
    for i in range(HS_NZ):
        Gm[m * HS_NZ + i] = 0.0


@njit(cache=True, inline='always')
def _hs_constraints(b, Gm, J, pf1, pf2, pr1, pr2, kappa, rhx, rhy, dx, dy, front_locked, flat, toe, knee_stop):
    """The impact's constraint rows Gm (m × 6): the landing ankle (or, on the rocker, its heel)
    pinned; the landing knee locked (the rigid law, or the free law at its extension stop); the
    trailing ankle pinned (flat) or its distance to the toe fixed (toe); the trailing knee at its
    stop. Returns (m, the toe row, the trailing ankle's first row; −1 where absent)."""
    n = HS_NZ
    _hs_point_jacobian(b, 0, 2, pf1, pf2, 1.0, Gm, 0)          # front ankle pinned (2 rows)
    if kappa > 0.0:                                            # ... or its heel, on the rocker
        Gm[3] += -kappa * rhy
        Gm[n + 3] += kappa * rhx
    m = 2
    if front_locked:
        _hs_zero_row(Gm, m)
        Gm[m * n + 2], Gm[m * n + 3] = 1.0, -1.0               # front knee locked
        m += 1
    i_toe = -1
    i_ank = -1
    if flat:
        _hs_point_jacobian(b, 1, 2, pr1, pr2, 1.0, Gm, m)      # trailing ankle pinned
        i_ank = m
        m += 2
    elif toe:
        _hs_point_jacobian(b, 1, 2, pr1, pr2, 1.0, J, 0)
        for i in range(n):
            Gm[m * n + i] = dx * J[i] + dy * J[n + i]          # |ankle − toe| fixed
        i_toe = m
        m += 1
    if knee_stop:
        _hs_zero_row(Gm, m)
        Gm[m * n + 4], Gm[m * n + 5] = 1.0, -1.0               # trailing knee at its stop
        m += 1
    return m, i_toe, i_ank


@njit(cache=True, inline='always')
def _hs_pre_rates(b, y, pr1, pr2, dk, vax, vay, z0):
    """The floating-hip rates z0 just before heel strike (the hip moving with the stance leg about its
    ankle, which moves at vax, vay), and the landing heel relative to its ankle, R(ψ)(−L6, −L3)."""
    ds_ = y[4]
    z0[0] = vax - b[B_L2] * (ds_ - dk) * math.cos(pr2) - b[B_L1] * ds_ * math.cos(pr1)
    z0[1] = vay - b[B_L2] * (ds_ - dk) * math.sin(pr2) - b[B_L1] * ds_ * math.sin(pr1)
    z0[2] = y[5]
    z0[3] = y[5] - y[6]
    z0[4] = ds_
    z0[5] = ds_ - dk
    psi = y[1] - y[2] + y[3]   # the landing foot's pitch
    rhx = -b[B_L6] * math.cos(psi) + b[B_L3] * math.sin(psi)
    rhy = -b[B_L6] * math.sin(psi) - b[B_L3] * math.cos(psi)
    return rhx, rhy


@njit(cache=True, inline='always')
def _hs_knee_impulse_rates(M, z0, jk, zs, w):
    """zs = z0 + M⁻¹·g·jk, g = e_φf1 − e_φf2: the rates the landing knee's impulsive moment jk (N·m·s,
    flexing +) alone would give (zs = z0 exactly for jk = 0)."""
    for i in range(HS_NZ):
        zs[i] = z0[i]
    if jk == 0.0:
        return
    A = w[240:276]
    x = w[280:286]
    for i in range(36):
        A[i] = M[i]
    for i in range(HS_NZ):
        x[i] = 0.0
    x[2], x[3] = jk, -jk
    solve_dense(A, x, HS_NZ)
    for i in range(HS_NZ):
        zs[i] += x[i]


@njit(cache=True)
def hs_impact_kernel(b, sax, say, stance_knee, y, rtx, rty, load_impulse, kappa, out, w, vax=0.0, vay=0.0,
                     heel_up=False, knee_limit=-1.0):
    """Heel strike as a perfectly plastic impact of the whole body (docs/equations.md §4): the landing
    foot pinned (its ankle, or with kappa > 0 its heel, the heel rocker: the foot pitching at κ times
    the shank's rate); the trailing toe pinned, or the trailing foot flat if the toe pivot would drive
    its heel into the ground; the trailing knee stopped if it would hyper-extend. The trailing toe (or
    flat foot) is released (a double stance of zero duration) only if its vertical impulse P_y plus
    load_impulse = F_y·τ (its pre-impact load over the contact time, N·s) is negative
    (`model.transitions.heel_strike_keeps_contact`).
    The landing knee (docs/equations.md §4, "The landing knee in the impact"): knee_limit < 0, it is
    rigid during the impact (locked where it is); knee_limit = J ≥ 0 (with the yielding stance knee),
    its muscles transmit an impulsive moment of at most J (N·m·s; 0: a free hinge): where the rigid
    lock would need more, the knee moves with exactly ∓J across it; at its extension stop
    (θ_f2 ≤ KNEE_STOP_EPS) the stop takes any extending impulse.
    y: the single-stance + swing state [θ_s, θ_w1, θ_w2, θ_w3, rates] at heel strike, stance ankle
    (sax, say) with its knee locked at stance_knee, the trailing toe at (rtx, rty); with the yielding
    stance knee y[8:10] = [θ_sk, θ̇_sk] (stance_knee ignored): its shank then turns at θ̇_s − θ̇_sk.
    Returns HS_TOE / HS_FLAT with the double-stance q̇ = [θ̇_f1, θ̇_r1, θ̇_r2, θ̇_r3] in out[0:4],
    HS_RELEASED with the next single stance + swing rates [θ̇_s, θ̇_w1, θ̇_w2, 0] in out[0:4],
    or −1 if singular. out[4]: the rigid impact's vertical impulse P_y (N·s) on the trailing foot
    in the last contact configuration tested (the kept one, or the one released); out[5]: the
    landing knee's flexion rate after the impact (0 while it stays locked).
    heel_up (heel-off): the trailing foot is on its toe with its heel raised, its ankle (sax, say)
    moving at (vax, vay) about the toe; its heel is off the ground, so the flat-foot alternative
    does not arise."""
    n = HS_NZ
    M = w[0:36]
    J = w[36:60]      # 4 rows × 6 (scratch point Jacobians)
    Gm = w[60:96]     # up to 6 constraint rows
    z0 = w[96:102]
    z1 = w[102:108]
    pw = w[110:]
    # angles
    pf1 = y[1]
    pf2 = y[1] - y[2]
    dk = 0.0
    if y.shape[0] > 8:
        stance_knee, dk = y[8], y[9]
    pr1 = y[0]
    pr2 = y[0] - stance_knee
    _hs_mass_matrix(b, pf1, pf2, pr1, pr2, M, J)
    rhx, rhy = _hs_pre_rates(b, y, pr1, pr2, dk, vax, vay, z0)
    dx, dy = sax - rtx, say - rty   # the toe → trailing ankle direction d (the trailing ankle is the stance ankle)
    knee_stop, flat, toe, front_slips, jk = False, False, True, False, 0.0
    status = HS_TOE
    out[4] = math.nan
    zs = w[290:296]   # the pre-impact rates plus M⁻¹·(the landing knee's impulse jk on φ_f1, −jk on φ_f2)
    for _it in range(8):  # at most: front knee slip, trailing knee stop, foot flat, release, knee stop again
        _hs_knee_impulse_rates(M, z0, jk, zs, w)
        m, i_toe, i_ank = _hs_constraints(b, Gm, J, pf1, pf2, pr1, pr2, kappa, rhx, rhy, dx, dy,
                                          not front_slips, flat, toe, knee_stop)
        if not project_velocity_kernel(M, n, Gm, m, zs, z1, pw):
            return -1
        # multipliers: M(z1 − z0) = Gᵀ Λ, Λ = −s (project_velocity_kernel's s)
        so = n * n + n * m + n + m * m
        if knee_limit >= 0.0 and not front_slips:   # the lock's impulsive moment Λ_k beyond what the knee transmits
            lam_k = -pw[so + 2]
            if lam_k < -knee_limit or (lam_k > knee_limit and y[2] > KNEE_STOP_EPS):
                front_slips, jk = True, (-knee_limit if lam_k < 0.0 else knee_limit)
                continue
        if not knee_stop and stance_knee <= KNEE_STOP_EPS and z1[4] - z1[5] < 0.0:
            knee_stop = True
            continue
        if toe and not flat:
            vx, vy = _hs_rear_ankle_velocity(b, pr1, pr2, z1, J)
            pitch_rate = (dx * vy - dy * vx) / (dx * dx + dy * dy)
            if pitch_rate > PITCH_RATE_EPS and not heel_up:
                flat = True
                continue
            out[4] = -pw[so + i_toe] * dy
            if not heel_strike_keeps_contact(out[4], load_impulse):   # the ground would pull the toe down
                toe = False
                continue
            status = HS_TOE
        elif flat:
            out[4] = -pw[so + i_ank + 1]
            if not heel_strike_keeps_contact(out[4], load_impulse):   # ... the flat foot down
                flat = False
                toe = False
                continue
            status = HS_FLAT
        else:
            status = HS_RELEASED
        break
    out[5] = z1[2] - z1[3] if front_slips else 0.0
    out[0] = z1[2]
    if status == HS_RELEASED:
        out[1], out[2], out[3] = z1[4], z1[4] - z1[5], 0.0
        return status
    out[1] = z1[4]
    out[2] = z1[4] - z1[5]
    if status == HS_FLAT:
        out[3] = out[2] - out[1]
    else:
        vx, vy = _hs_rear_ankle_velocity(b, pr1, pr2, z1, J)
        out[3] = (dx * vy - dy * vx) / (dx * dx + dy * dy) - (out[1] - out[2])
    return status


@njit(cache=True)
def ds_hip(b, front_knee, fax, fay, q0):
    return stance_hip(b, fax, fay, front_knee, q0)


# ==============================================================================================
# Eq. 11 (initial conditions at right toe-off)
# ==============================================================================================

@njit(cache=True)
def toe_off_kernel(b, paper, ic_rad, theta, dtheta):
    """θ_s(t0), θ̇_s(t0) (into theta, dtheta) from [θ11, θ21, θ22, θ̇11, θ̇21, θ̇22] (rad) by Eq. 11:
    derived (L1 + L2) cos θ11 + L3 = L3 cos β + (L4 + L5) sin β + L2 cos(θ22 − θ21) + L1 cos θ21,
    printed (L1 + L2) cos θ11 + L4 = L4 cos β + L3 sin β + L2 cos(θ22 − θ21) − L1 cos θ21, solved for the
    heel-rise β in [0, atan2(b, a)]. Returns an EQ11_* status. ic_rad may carry the front knee
    [θ12, θ̇12] as ic_rad[6:8] (the yielding stance knee; derived form only): the front hip is then
    L2 cos(θ11 − θ12) + L1 cos θ11 above the front ankle instead of (L1 + L2) cos θ11."""
    t11, t21, t22, d11, d21, d22 = ic_rad[0], ic_rad[1], ic_rad[2], ic_rad[3], ic_rad[4], ic_rad[5]
    t12, d12 = 0.0, 0.0
    if ic_rad.shape[0] > 6 and not paper:
        t12, d12 = ic_rad[6], ic_rad[7]
    L1, L2, L3 = b[B_L1], b[B_L2], b[B_L3]
    knee_rel = t22 - t21
    if paper:
        a, bb = b[B_L4], b[B_L3]
        cc = (L1 + L2) * math.cos(t11) + b[B_L4] - L2 * math.cos(knee_rel) + L1 * math.cos(t21)
        l1_sign = -1.0
    else:
        a, bb = L3, b[B_L4] + b[B_L5]
        front = (L1 + L2) * math.cos(t11) if t12 == 0.0 else L2 * math.cos(t11 - t12) + L1 * math.cos(t11)
        cc = front + L3 - L2 * math.cos(knee_rel) - L1 * math.cos(t21)
        l1_sign = 1.0
    r = math.hypot(a, bb)
    if not (a - 1e-15 <= cc <= r):
        return EQ11_TOO_HIGH if cc > r else EQ11_HEEL_BELOW
    beta = math.atan2(bb, a) - math.acos(min(1.0, cc / r))
    slope = bb * math.cos(beta) - a * math.sin(beta)
    if abs(slope) < 1e-12:
        return EQ11_SINGULAR
    dfront = (-(L1 + L2) * math.sin(t11) * d11 if t12 == 0.0 and d12 == 0.0
              else -L2 * math.sin(t11 - t12) * (d11 - d12) - L1 * math.sin(t11) * d11)
    dbeta = (dfront + L2 * math.sin(knee_rel) * (d22 - d21) + l1_sign * L1 * math.sin(t21) * d21) / slope
    theta[0], theta[1], theta[2] = t11, t12, -(t11 - t12)
    theta[3], theta[4], theta[5] = t21, t22, t22 - t21 - beta
    dtheta[0], dtheta[1], dtheta[2] = d11, d12, -(d11 - d12)
    dtheta[3], dtheta[4], dtheta[5] = d21, d22, d22 - d21 - dbeta
    return EQ11_OK
