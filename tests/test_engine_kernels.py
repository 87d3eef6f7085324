"""The shared kernels (model/kernels.py) against independent numpy formulations: the chain
Lagrangian, the double-stance KKT solve by blocks, the toe's vertical motion, the contact rules."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from model import InitialConditions, MuscleParams, Subject
from model import kernels as K
from model.initial import toe_off_state
from model.mechanics import Chain, Link
from model.phases import DoubleStance, StanceSwing

BODY = Subject("male", 1.70, 88.0).body


def test_chain_mass_matrix_and_bias_match_the_textbook_formula():
    chain = Chain([Link(0.3, 1.0, 0.5), Link(0.4, 2.0), Link(0.2, 0.7, 3.0)])
    rng = np.random.default_rng(1)
    a, da = rng.normal(size=3), rng.normal(size=3)
    M, h = chain.mass_bias(a, da)
    d = a[:, None] - a[None, :]
    assert np.allclose(M, chain.C * np.cos(d), rtol=1e-14, atol=1e-14)
    assert np.allclose(h, (chain.C * np.sin(d)) @ (da * da) + chain.G * np.cos(a), rtol=1e-13, atol=1e-13)
    # C, G of the closed form: a single rod pendulum has I = m l²/3 and G = g m l / 2
    one = Chain([Link(0.5, 2.0)])
    assert one.C[0, 0] == pytest.approx(2.0 * 0.25 / 3) and one.G[0] == pytest.approx(9.81 * 2.0 * 0.5 / 2)


@pytest.mark.parametrize("locked", [False, True])
def test_double_stance_block_solve_equals_the_dense_kkt_system(locked):
    ds = DoubleStance(BODY, MuscleParams(), 1, np.array([0.3, BODY.L3]), np.array([-0.4, 0.0]), 0.05, knee_locked=locked)
    q, dq = np.radians([20.0, -10.0, 35.0, 10.0]), np.radians([-150.0, 125.0, 175.0, -200.0])
    ddq, lam = ds.solve(q, dq)
    M, h, G, gam, gap = ds._system(q, dq)
    Q, w = ds.torques(q, dq), 2 * math.pi * ds.baumgarte_hz
    free = [0, 1, 3] if locked else [0, 1, 2, 3]
    n = len(free)
    kkt = np.zeros((n + 2, n + 2))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = M[np.ix_(free, free)], -G[:, free].T, G[:, free]
    sol = np.linalg.solve(kkt, np.concatenate([(Q - h)[free], -gam - 2 * w * (G @ dq) - w * w * gap]))
    ref = np.zeros(4)
    ref[free] = sol[:n]
    assert np.allclose(ddq, ref, rtol=1e-10, atol=1e-9) and np.allclose(lam, sol[n:], rtol=1e-10, atol=1e-8)


def test_toe_motion_is_the_time_derivative_of_the_toe_height():
    st = toe_off_state(BODY, InitialConditions(15.9, -17.7, 21.5, -104.3, 50.9, 231.7))
    y0 = np.r_[st.theta[[0, 3, 4, 5]], st.dtheta[[0, 3, 4, 5]]]
    ss = StanceSwing(BODY, MuscleParams(), 1, np.array([0.0, BODY.L3]), ankle_locked=True)
    sol = solve_ivp(ss.rhs, (0, 0.02), y0, method="DOP853", rtol=1e-12, atol=1e-13, dense_output=True)
    t, dt = 0.01, 1e-4
    height = lambda s: ss.heel_toe_heights(sol.sol(s))[1]  # noqa: E731
    h, v, a = ss.toe_motion(sol.sol(t))
    assert h == pytest.approx(height(t), abs=1e-15)
    e = 1e-5
    assert v == pytest.approx((height(t + e) - height(t - e)) / (2 * e), rel=1e-6)
    assert a == pytest.approx((height(t + dt) - 2 * height(t) + height(t - dt)) / dt ** 2, rel=1e-3)
    # Eq. 11 keeps the trailing toe at rest on the ground at t0
    h0, v0, _ = ss.toe_motion(y0)
    assert abs(h0) < 1e-12 and abs(v0) < 1e-12


def test_contact_rules():
    eps = 1e-9
    assert not K.toe_stubs_at_toe_off(0.0, 0.0, 2.0, eps)      # lifts off
    assert K.toe_stubs_at_toe_off(0.0, 0.0, -2.0, eps)         # accelerates into the ground
    assert K.toe_stubs_at_toe_off(1e-8, -0.01, 5.0, eps)       # moves into it before the lift wins
    assert not K.toe_stubs_at_toe_off(0.01, -1.0, -1.0, eps)   # in the air: the events decide
    assert K.toe_stubs_at_toe_off(-1e-3, 0.0, 1.0, eps)        # below the ground
    assert not K.toe_stubs_at_toe_off(-1e-8, 1e-7, 3.0, eps)   # drift-size start, lifting
    assert K.trailing_heel_comes_down(0.0, 1.0) and not K.trailing_heel_comes_down(0.0, -1.0)
    assert not K.trailing_heel_comes_down(-0.5, 10.0)          # rises before the acceleration turns it
