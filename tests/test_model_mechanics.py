"""Mechanics checks that the energy tests cannot make (issue 9 "What it must show"):

* every mass matrix against the kinetic energy summed segment by segment (a wrong mass matrix can
  still conserve its own energy);
* the trailing toe's ground reaction against two balances that do not use the solver's hip force:
  the massless foot's moment about the ankle and the trailing leg's moments about the hip;
* momentum at the knee-lock impacts (swing: about the hip; double stance: the toe impulse along the
  massless foot);
* a work–energy balance with push-off: E − E0 = the work of the push-off torques.
Segment positions come from the chains' joint positions; velocities and accelerations by finite
differences along q̇ (and q̈), not from the mass matrices or the solver."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from model import MuscleParams, Subject
from model.anthropometry import G_M_S2
from model.phases import DoubleStance, StanceSwing, stance_chain, swing_chain

BODY = Subject("male", 1.70, 88.0).body
RNG = np.random.default_rng(915)
SPRINGS_PUSH = MuscleParams(
    stiffness_nm_per_deg={f"{i}{j}{p}": k for i in (1, 2) for (j, p, k) in ((1, 2, 1.3), (2, 2, 0.45), (1, 3, 2.2), (2, 3, 0.45))},
    rest_deg={f"{i}{j}{p}": r for i in (1, 2) for (j, p, r) in ((1, 2, 11.0), (2, 2, 61.0), (1, 3, 18.0), (2, 3, 61.0))},
    push_off_nm_per_kg={"1": 0.9, "2": 0.9}, push_off_knee_fraction=0.3, push_off_end_deg=None,
)


def _rods_ke(rods):
    """Σ ½ m v_com² + ½ (m L²/12) ω² over rods given as (m, L, end0(t), end1(t)) callables' FD values."""
    return sum(0.5 * m * (vc @ vc) + 0.5 * m * L ** 2 / 12 * w ** 2 for m, L, vc, w in rods)


def _fd(f, q, dq, h=1e-6):
    return (np.asarray(f(q + h * dq)) - np.asarray(f(q - h * dq))) / (2 * h)


def _angle(p0, p1):
    d = np.asarray(p1) - np.asarray(p0)
    return math.atan2(d[1], d[0])


def _chain_ke(joints_of, masses, q, dq):
    """KE of a serial chain from its joint positions: links k (joint k → k+1) carry rods masses[k][0]
    and end masses masses[k][1]."""
    J = joints_of(q)
    dJ = _fd(joints_of, q, dq)
    ke = 0.0
    for k, (rod, end) in enumerate(masses):
        L = np.linalg.norm(J[k + 1] - J[k])
        vc = 0.5 * (dJ[k] + dJ[k + 1])
        w = _fd(lambda qq: np.unwrap([_angle(joints_of(qq)[k], joints_of(qq)[k + 1])])[0], q, dq)
        ke += 0.5 * rod * (vc @ vc) + 0.5 * rod * L ** 2 / 12 * w ** 2 + 0.5 * end * (dJ[k + 1] @ dJ[k + 1])
    return ke


@pytest.mark.parametrize("trial", range(4))
def test_stance_and_swing_mass_matrices_against_segment_kinetic_energy(trial):
    b = BODY
    ths, knee, th1, th2 = RNG.uniform(-0.5, 0.5), RNG.uniform(0, 0.3), RNG.uniform(-0.5, 0.6), RNG.uniform(0, 1.2)
    dths, d1, d2 = RNG.uniform(-3, 3, 3)
    # stance leg on its ankle, knee locked at `knee`: link directions a = (θs − k + π/2, θs + π/2)
    st = stance_chain(b, np.array([0.0, b.L3]))
    a = np.array([ths - knee + math.pi / 2, ths + math.pi / 2])
    ke_M = st.kinetic_energy(a, np.array([dths, dths]))
    joints = lambda q: st.joints(np.array([q[0] - knee + math.pi / 2, q[0] + math.pi / 2]))  # noqa: E731
    ke_seg = _chain_ke(joints, [(b.M2, 0.0), (b.M1, b.M4)], np.array([ths]), np.array([dths]))
    assert ke_M == pytest.approx(ke_seg, rel=1e-7)
    # swing leg from a fixed hip in (θ_w1, θ_w2): thigh θ1 − π/2, shank θ1 − θ2 − π/2
    sys = StanceSwing(b, MuscleParams(), 1, np.array([0.0, b.L3]))
    M, _ = sys.swing_mass_bias(th1, th2, 0.0, 0.0)
    dq = np.array([d1, d2])
    sw = swing_chain(b)
    joints = lambda q: sw.joints(np.array([q[0] - math.pi / 2, q[0] - q[1] - math.pi / 2]))  # noqa: E731
    ke_seg = _chain_ke(joints, [(b.M1, 0.0), (b.M2, b.M3)], np.array([th1, th2]), dq)
    assert 0.5 * dq @ M @ dq == pytest.approx(ke_seg, rel=1e-7)


def _ds_chain(params=SPRINGS_PUSH, knee_deg=25.0, foot_flat=False):
    front_ankle = np.array([0.0, BODY.L3])
    q = np.radians([18.0, -12.0, knee_deg, 10.0])
    if foot_flat:
        q[3] = q[2] - q[1]
    ds0 = DoubleStance(BODY, params, 1, front_ankle, np.zeros(2))
    hip = ds0.points(q)["hip"]
    toe = hip - (ds0.rear.joints(ds0.angles(q)[2:])[-1] - ds0.rear.pivot)
    return DoubleStance(BODY, params, 1, front_ankle, toe, foot_flat=foot_flat), q


def _ds_joints(ds, q):
    a = ds.angles(q)
    return ds.front.joints(a[:2]), ds.rear.joints(a[2:])


@pytest.mark.parametrize("trial", range(3))
def test_double_stance_mass_matrix_against_segment_kinetic_energy(trial):
    b = BODY
    ds, q = _ds_chain()
    q = q + RNG.uniform(-0.1, 0.1, 4)
    dq = RNG.uniform(-3, 3, 4)  # any rates: the mass matrix is the two open chains' (before the hip closure)
    M = ds._system(q, dq)[0]
    ke_front = _chain_ke(lambda qq: _ds_joints(ds, qq)[0], [(b.M2, 0.0), (b.M1, b.M4)], q, dq)
    ke_rear = _chain_ke(lambda qq: _ds_joints(ds, qq)[1], [(0.0, b.M3), (b.M2, 0.0), (b.M1, 0.0)], q, dq)
    assert 0.5 * dq @ M @ dq == pytest.approx(ke_front + ke_rear, rel=1e-7)


def _rear_points(ds, q):
    """Trailing chain: ankle (M3), shank centre, thigh centre, and the shank and thigh directions."""
    J = _ds_joints(ds, q)[1]  # toe, ankle, knee, hip end
    return np.concatenate([J[1], (J[1] + J[2]) / 2, (J[2] + J[3]) / 2,
                           [_angle(J[1], J[2]), _angle(J[2], J[3])]])


@pytest.mark.parametrize("knee_deg", [10.0, 35.0])
def test_toe_force_against_independent_balances(knee_deg):
    """The toe force of the solver (`DoubleStance.toe_force`) satisfies (1) the massless foot's
    moment balance about the ankle, (toe − ankle) × F = −τ_ankle, and (2) the trailing leg's
    moment balance about the hip, Σ (r − hip) × m(a + g) + Σ I α = (toe − hip) × F + τ_hip, with the
    segments' accelerations by finite differences of the motion (q ± h q̇ + h²q̈/2); the hip force λ
    enters neither."""
    b = BODY
    ds, q = _ds_chain(knee_deg=knee_deg)
    dq = ds.impact(q, np.radians([-100.0, 150.0, 250.0, -150.0]))
    ddq, _ = ds.solve(q, dq)
    F = ds.toe_force(q, dq)
    tau = ds.torques(q, dq)
    toe, ankle, _, hip = _ds_joints(ds, q)[1]
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]  # noqa: E731
    assert cross(toe - ankle, F) == pytest.approx(-tau[3], rel=1e-9, abs=1e-9)
    h = 1e-4
    p0, pp, pm = (_rear_points(ds, q + s * h * dq + 0.5 * abs(s) * h * h * ddq) for s in (0.0, 1.0, -1.0))
    acc = (pp - 2 * p0 + pm) / h ** 2
    masses = [(b.M3, 0, None), (b.M2, 2, (6, b.L2)), (b.M1, 4, (7, b.L1))]
    lhs = 0.0
    for m, k, rod in masses:
        r = p0[k:k + 2] - hip
        lhs += m * cross(r, acc[k:k + 2] + np.array([0.0, G_M_S2]))
        if rod:
            lhs += m * rod[1] ** 2 / 12 * acc[rod[0]]
    assert lhs == pytest.approx(cross(toe - hip, F) + tau[1], rel=1e-5, abs=1e-3)
    assert F[1] > 0


def _cross(r, v):
    return r[0] * v[1] - r[1] * v[0]


def _swing_momentum_about_hip(th1, th2, d1, d2):
    """Angular momentum of the swing leg (hip fixed) about the hip, from the segments."""
    b = BODY
    u = lambda a: np.array([math.sin(a), -math.cos(a)])  # noqa: E731
    n = lambda a: np.array([math.cos(a), math.sin(a)])   # noqa: E731
    p1, p2, w1, w2 = th1, th1 - th2, d1, d1 - d2
    knee = b.L1 * u(p1)
    vk = b.L1 * w1 * n(p1)
    ank = knee + b.L2 * u(p2)
    va = vk + b.L2 * w2 * n(p2)
    h = b.M1 * _cross(b.L1 / 2 * u(p1), b.L1 / 2 * w1 * n(p1)) + b.M1 * b.L1 ** 2 / 12 * w1
    h += b.M2 * _cross((knee + ank) / 2, vk + b.L2 / 2 * w2 * n(p2)) + b.M2 * b.L2 ** 2 / 12 * w2
    return h + b.M3 * _cross(ank, va)


@pytest.mark.parametrize("state", [(20.0, 2.0, 120.0, -300.0), (15.0, 0.5, -40.0, -150.0)])
def test_swing_knee_lock_conserves_angular_momentum_about_the_hip(state):
    th1, th2, d1, d2 = np.radians(state)
    sys = StanceSwing(BODY, MuscleParams(), 1, np.array([0.0, BODY.L3]))
    y = np.array([0.1, th1, th2, 0.0, -1.5, d1, d2, 0.0])
    y1 = sys.knee_impact(y)
    assert y1[6] == 0.0
    assert _swing_momentum_about_hip(th1, th2, y1[5], 0.0) == pytest.approx(_swing_momentum_about_hip(th1, th2, d1, d2), rel=1e-10)


def _whole_ds_momentum(ds, q, dq, about, which):
    """Angular momentum about `about` of the front chain ("f") and/or the trailing chain ("r")."""
    b = BODY
    h = 0.0
    for name, k, masses in (("f", 0, [(b.M2, 0.0), (b.M1, b.M4)]), ("r", 1, [(0.0, b.M3), (b.M2, 0.0), (b.M1, 0.0)])):
        if name not in which:
            continue
        J = _ds_joints(ds, q)[k]
        dJ = _fd(lambda qq: _ds_joints(ds, qq)[k], q, dq)
        for i, (rod, end) in enumerate(masses):
            c, vc = (J[i] + J[i + 1]) / 2, (dJ[i] + dJ[i + 1]) / 2
            L = np.linalg.norm(J[i + 1] - J[i])
            w = _cross(J[i + 1] - J[i], dJ[i + 1] - dJ[i]) / L ** 2
            h += rod * _cross(c - about, vc) + rod * L ** 2 / 12 * w + end * _cross(J[i + 1] - about, dJ[i + 1])
    return h


def test_double_stance_knee_lock_impulse_acts_along_the_massless_foot():
    """Trailing knee lock in double stance (plastic): the ground's impulse P at the toe is the only
    external one besides the front ankle's, so the whole body's angular momentum about the front
    ankle changes by (toe − ankle_f) × P and the trailing leg's about the hip by (toe − hip) × P.
    Solved for P, it must act along the massless foot (no impulsive ankle torque) and push."""
    ds, q = _ds_chain(knee_deg=0.0)
    q[2] = 0.0
    dq0 = ds.impact(q, np.radians([-100.0, 150.0, 0.0, -150.0]))  # admissible rates...
    dq0 = dq0 + np.array([0.0, 0.0, -1.5, 0.0])                   # ...with the knee hyper-extending
    dq0 = ds.impact(q, dq0)                                        # closed chain, knee free
    assert dq0[2] < 0
    dq1 = ds.impact(q, dq0, knee_locked=True)
    assert dq1[2] == 0.0
    fa, (toe, ankle, _, hip) = _ds_joints(ds, q)[0][0], _ds_joints(ds, q)[1]
    d_body = _whole_ds_momentum(ds, q, dq1, fa, "fr") - _whole_ds_momentum(ds, q, dq0, fa, "fr")
    d_leg = _whole_ds_momentum(ds, q, dq1, hip, "r") - _whole_ds_momentum(ds, q, dq0, hip, "r")
    ra, rh = toe - fa, toe - hip
    P = np.linalg.solve(np.array([[-ra[1], ra[0]], [-rh[1], rh[0]]]), np.array([d_body, d_leg]))
    foot = ankle - toe
    assert abs(_cross(P, foot)) < 1e-5 * np.linalg.norm(P) * np.linalg.norm(foot)
    assert np.linalg.norm(P) > 1e-3


def test_work_energy_balance_with_push_off():
    """Double stance with springs and the constant push-off T = r·M0 (part of it flexing the knee):
    E(t) − E(0) equals the push-off's work, which for a constant torque is −T·Δθ_r3 + f·T·Δθ_r2."""
    ds, q = _ds_chain(knee_deg=20.0)
    dq = ds.impact(q, np.radians([-100.0, 60.0, 80.0, -50.0]))
    y0 = np.concatenate([q, dq])
    T = SPRINGS_PUSH.push_off_nm(2, BODY.M0)
    sol = solve_ivp(ds.rhs, (0.0, 0.12), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    for t in np.linspace(0.02, 0.12, 6):
        y = sol.sol(t)
        work = -T * (y[3] - y0[3]) + SPRINGS_PUSH.push_off_knee_fraction * T * (y[2] - y0[2])
        assert ds.energy(y) - ds.energy(y0) == pytest.approx(work, rel=1e-6, abs=1e-6)
    assert abs(work) > 1.0  # the push-off did real work


def test_heel_strike_whole_body_mass_matrix_against_segment_kinetic_energy():
    """The floating-hip mass matrix of the heel-strike impact (`kernels.hs_impact_kernel`, left in
    its work buffer w[0:36]) in z = [ẋ_hip, ẏ_hip, φ̇ of front thigh, shank, rear thigh, shank]
    against ½ Σ m v² + ½ I ω² of the segments (M4 at the hip, rods, M3 at both ankles), for random z."""
    from model import kernels as K
    from model.phases import _body_arrays, foot_points
    b = BODY
    bv, _ = _body_arrays(b)
    stance_ankle = np.array([0.0, b.L3])
    toe = foot_points(b, stance_ankle, 0.0)[1]
    y = np.array([*np.radians((-14.0, 18.0, 6.0, 0.0)), *np.radians((-95.0, 30.0, -40.0, 0.0))])
    w = np.zeros(K.WORK)
    K.hs_impact_kernel(bv, 0.0, b.L3, 0.0, y, toe[0], toe[1], 0.0, 0.0, np.empty(6), w)
    M = w[:36].reshape(6, 6)
    phis = (y[1], y[1] - y[2], y[0], y[0])  # front thigh, shank; trailing thigh, shank (absolute, forward +)
    n = lambda a: np.array([math.cos(a), math.sin(a)])   # noqa: E731  d/dφ of a link's direction
    for _ in range(3):
        z = RNG.uniform(-2, 2, 6)
        v_hip = z[:2]
        ke = 0.5 * b.M4 * v_hip @ v_hip
        for leg in (0, 1):
            p1, p2 = phis[2 * leg], phis[2 * leg + 1]
            w1, w2 = z[2 + 2 * leg], z[3 + 2 * leg]
            v_knee = v_hip + b.L1 * w1 * n(p1)
            v_thigh = v_hip + b.L1 / 2 * w1 * n(p1)
            v_shank = v_knee + b.L2 / 2 * w2 * n(p2)
            v_ankle = v_knee + b.L2 * w2 * n(p2)
            ke += 0.5 * b.M1 * v_thigh @ v_thigh + 0.5 * b.M1 * b.L1 ** 2 / 12 * w1 ** 2
            ke += 0.5 * b.M2 * v_shank @ v_shank + 0.5 * b.M2 * b.L2 ** 2 / 12 * w2 ** 2
            ke += 0.5 * b.M3 * v_ankle @ v_ankle
        assert 0.5 * z @ M @ z == pytest.approx(ke, rel=1e-12)
