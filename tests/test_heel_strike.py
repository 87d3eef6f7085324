"""Heel strike as a whole-body plastic impact with unilateral ground contacts
(`model.phases.heel_strike`, `kernels.hs_impact_kernel`), checked against momentum balances computed
here independently from the segments' positions and velocities."""
from __future__ import annotations

import math

import numpy as np
import pytest

from model import Subject
from model.phases import foot_points, heel_strike

BODY = Subject("male", 1.70, 88.0).body


def _segments(stance_ankle, stance_knee, th, dth):
    """Point masses (m, position, velocity) and rods (m, I_com, com, v_com, ω) of the whole body
    for single stance + swing angles th = [θ_s, θ_w1, θ_w2] and rates dth (the swing hanging from
    the hip, the stance leg on its ankle)."""
    b = BODY
    ts, tw1, tw2 = th
    ds, dw1, dw2 = dth
    u = lambda a: np.array([math.sin(a), -math.cos(a)])  # noqa: E731  direction down a link
    n = lambda a: np.array([math.cos(a), math.sin(a)])   # noqa: E731  d/dφ of u
    a = np.asarray(stance_ankle, float)
    pr2, pr1 = ts - stance_knee, ts
    knee_r = a - b.L2 * u(pr2)
    hip = knee_r - b.L1 * u(pr1)
    v_hip = -b.L2 * ds * n(pr2) - b.L1 * ds * n(pr1)
    pf1, pf2 = tw1, tw1 - tw2
    knee_f = hip + b.L1 * u(pf1)
    ank_f = knee_f + b.L2 * u(pf2)
    v_knee_f = v_hip + b.L1 * dw1 * n(pf1)
    v_ank_f = v_knee_f + b.L2 * (dw1 - dw2) * n(pf2)
    points = [(b.M4, hip, v_hip), (b.M3, ank_f, v_ank_f), (b.M3, a, np.zeros(2))]
    rods = [(b.M1, (hip + knee_f) / 2, v_hip + b.L1 / 2 * dw1 * n(pf1), dw1, b.L1),
            (b.M2, (knee_f + ank_f) / 2, v_knee_f + b.L2 / 2 * (dw1 - dw2) * n(pf2), dw1 - dw2, b.L2),
            (b.M1, (hip + knee_r) / 2, v_hip + b.L1 / 2 * ds * n(pr1), ds, b.L1),
            (b.M2, (knee_r + a) / 2, v_hip + b.L1 * ds * n(pr1) + b.L2 / 2 * ds * n(pr2), ds, b.L2)]
    return points, rods, hip, ank_f


def _angular_momentum(points, rods, about, which=None):
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]  # noqa: E731
    h = 0.0
    for k, (m, p, v) in enumerate(points):
        if which is None or ("p", k) in which:
            h += m * cross(p - about, v)
    for k, (m, c, v, w, L) in enumerate(rods):
        if which is None or ("r", k) in which:
            h += m * cross(c - about, v) + m * L ** 2 / 12 * w
    return h


def _post_strike_segments(stance_ankle, stance_knee, th, front_knee, out):
    """Segments after heel strike from `heel_strike`'s rates out = [θ̇_f1, θ̇_r1, θ̇_r2, ·]: the front
    leg (old swing) pinned at its ankle, knee locked, rotating at out[0]; the trailing leg (old
    stance) moving from the hip with its thigh at out[1] and its knee flexing at out[2]."""
    b = BODY
    u = lambda a: np.array([math.sin(a), -math.cos(a)])  # noqa: E731
    n = lambda a: np.array([math.cos(a), math.sin(a)])   # noqa: E731
    _, _, hip, ank_f = _segments(stance_ankle, stance_knee, th, (0.0, 0.0, 0.0))
    wf, wr1, wr_knee = out[0], out[1], out[2]
    pf1 = th[1]
    knee_f = hip + b.L1 * u(pf1)
    # rigid front leg about its ankle at rate wf: v(P) = wf × (P − ankle)
    rot = lambda p: wf * np.array([-(p - ank_f)[1], (p - ank_f)[0]])  # noqa: E731
    v_hip = rot(hip)
    pr1, pr2 = th[0], th[0] - stance_knee
    knee_r = hip + b.L1 * u(pr1)
    ank_r = knee_r + b.L2 * u(pr2)
    wr2 = wr1 - wr_knee
    v_knee_r = v_hip + b.L1 * wr1 * n(pr1)
    points = [(b.M4, hip, v_hip), (b.M3, ank_f, np.zeros(2)), (b.M3, ank_r, v_knee_r + b.L2 * wr2 * n(pr2))]
    rods = [(b.M1, (hip + knee_f) / 2, rot((hip + knee_f) / 2), wf, b.L1),
            (b.M2, (knee_f + ank_f) / 2, rot((knee_f + ank_f) / 2), wf, b.L2),
            (b.M1, (hip + knee_r) / 2, v_hip + b.L1 / 2 * wr1 * n(pr1), wr1, b.L1),
            (b.M2, (knee_r + ank_r) / 2, v_knee_r + b.L2 / 2 * wr2 * n(pr2), wr2, b.L2)]
    return points, rods, hip, knee_r


@pytest.mark.parametrize("state", [
    (-14.0, 17.0, 0.0, -85.0, -84.0, 0.0),    # thigh swinging back at heel strike
    (-16.0, 22.0, 3.0, -110.0, 5.0, -40.0),   # thigh still moving forward, knee extending
    (-20.0, 21.0, 8.0, -150.0, 20.0, -150.0),
])
def test_released_heel_strike_conserves_angular_momentum(state):
    """When the trailing toe is released the only ground impulse acts at the landing ankle, so the
    whole body's angular momentum about that ankle is conserved, and the trailing leg's about the
    hip (and its shank's about its knee, the knee being free)."""
    ts, tw1, tw2, ds, dw1, dw2 = np.radians(state)
    stance_ankle = np.array([0.0, BODY.L3])
    y = np.array([ts, tw1, tw2, 0.0, ds, dw1, dw2, 0.0])
    toe = foot_points(BODY, stance_ankle, 0.0)[1]
    status, out = heel_strike(BODY, stance_ankle, 0.0, y, toe)
    if status != "released":
        pytest.skip(f"this state keeps the trailing toe on the ground ({status})")
    pts0, rods0, hip, ank_f = _segments(stance_ankle, 0.0, (ts, tw1, tw2), (ds, dw1, dw2))
    pts1, rods1, hip1, knee_r = _post_strike_segments(stance_ankle, 0.0, (ts, tw1, tw2), tw2, out)
    assert np.allclose(hip1, hip)
    h0 = _angular_momentum(pts0, rods0, ank_f)
    h1 = _angular_momentum(pts1, rods1, ank_f)
    assert h1 == pytest.approx(h0, rel=1e-9, abs=1e-9)
    trailing = {("p", 2), ("r", 2), ("r", 3)}
    assert _angular_momentum(pts1, rods1, hip, trailing) == pytest.approx(_angular_momentum(pts0, rods0, hip, trailing), rel=1e-9, abs=1e-9)
    shank = {("p", 2), ("r", 3)}
    if out[2] > 0:  # the trailing knee is free (not at its stop)
        assert _angular_momentum(pts1, rods1, knee_r, shank) == pytest.approx(
            _angular_momentum(pts0, rods0, knee_r, shank), rel=1e-9, abs=1e-9)
    assert out[0] < 0  # the body keeps moving forward over the landing foot


def test_heel_strike_keeping_the_trailing_toe_loads_it_along_the_foot():
    """When the trailing toe stays on the ground, its impulse P is the only one besides the landing
    ankle's: the whole body's angular momentum about the landing ankle changes by (toe − ankle) × P
    and the trailing leg's about the hip by (toe − hip) × P. Solving those two for P, it must push
    (P_y > 0) and act along the foot (toe → ankle), the foot having no rotational inertia."""
    ts, tw1, tw2, ds, dw1, dw2 = np.radians((-20.0, 10.0, 10.0, -30.0, 100.0, 0.0))
    stance_ankle = np.array([0.0, BODY.L3])
    y = np.array([ts, tw1, tw2, 0.0, ds, dw1, dw2, 0.0])
    toe = foot_points(BODY, stance_ankle, 0.0)[1]
    status, out = heel_strike(BODY, stance_ankle, 0.0, y, toe)
    assert status == "toe"
    pts0, rods0, hip, ank_f = _segments(stance_ankle, 0.0, (ts, tw1, tw2), (ds, dw1, dw2))
    pts1, rods1, _, _ = _post_strike_segments(stance_ankle, 0.0, (ts, tw1, tw2), tw2, out)
    d_body = _angular_momentum(pts1, rods1, ank_f) - _angular_momentum(pts0, rods0, ank_f)
    trailing = {("p", 2), ("r", 2), ("r", 3)}
    d_leg = _angular_momentum(pts1, rods1, hip, trailing) - _angular_momentum(pts0, rods0, hip, trailing)
    ra, rh = toe - ank_f, toe - hip
    P = np.linalg.solve(np.array([[-ra[1], ra[0]], [-rh[1], rh[0]]]), np.array([d_body, d_leg]))
    assert P[1] > 0
    foot = stance_ankle - toe
    assert abs(P[0] * foot[1] - P[1] * foot[0]) < 1e-6 * np.linalg.norm(P) * np.linalg.norm(foot)
    # the trailing ankle stays at its distance from the toe: its velocity is perpendicular to the foot
    v_ankle = pts1[2][2]
    assert abs(v_ankle @ foot) < 1e-9


def _vertical_momentum(stance_ankle, y):
    pts, rods, _, _ = _segments(stance_ankle, 0.0, y[:3], y[4:7])
    return sum(m * v[1] for m, _, v in pts) + sum(m * v[1] for m, _, v, _, _ in rods)


def test_stance_foot_load_is_the_whole_body_force_balance():
    """The pre-impact load of the contact law (`StanceSwing.foot_load`) is the whole body's vertical
    ground reaction: F_y = dP_y/dt + m g, with P_y summed here segment by segment and differentiated
    along the integrated motion (central difference, solve_ivp at rtol 1e-12)."""
    from scipy.integrate import solve_ivp

    from model import MuscleParams
    from model.phases import StanceSwing
    stance_ankle = np.array([0.0, BODY.L3])
    sys = StanceSwing(BODY, MuscleParams(), 1, stance_ankle)
    y0 = np.array([*np.radians((-12.0, 15.0, 20.0, 5.0)), *np.radians((-95.0, 60.0, -250.0, 0.0))])
    h = 1e-4
    ys = [solve_ivp(sys.rhs, (0.0, dt), y0, rtol=1e-12, atol=1e-14).y[:, -1] if dt else y0 for dt in (0.0, h)]
    yb = solve_ivp(lambda t, y: -sys.rhs(-t, y), (0.0, h), y0, rtol=1e-12, atol=1e-14).y[:, -1]
    dp = (_vertical_momentum(stance_ankle, ys[1]) - _vertical_momentum(stance_ankle, yb)) / (2 * h)
    mass = BODY.M4 + 2 * (BODY.M1 + BODY.M2 + BODY.M3)
    from model.anthropometry import G_M_S2
    assert sys.foot_load(y0) == pytest.approx(dp + mass * G_M_S2, rel=1e-5)
    assert 200.0 < sys.foot_load(y0) < 1500.0


def test_contact_time_keeps_the_toe_that_the_rigid_law_releases():
    """The contact law: the trailing toe is released by the rigid law (P_y < 0, a small pull), kept
    when its pre-impact load over the contact time outweighs the pull (P_y + F_y·τ ≥ 0), and the
    kept branch's rates are the rigid impact's with the toe pinned."""
    from model import MuscleParams
    from model.phases import StanceSwing, heel_strike_impulse
    stance_ankle = np.array([0.0, BODY.L3])
    toe = foot_points(BODY, stance_ankle, 0.0)[1]
    released = 0
    for state in [(-14.0, 17.0, 0.0, -85.0, -84.0, 0.0), (-16.0, 22.0, 3.0, -110.0, 5.0, -40.0),
                  (-20.0, 21.0, 8.0, -150.0, 20.0, -150.0), (-15.0, 18.0, 0.0, -98.0, 26.0, 0.0)]:
        ts, tw1, tw2, ds, dw1, dw2 = np.radians(state)
        y = np.array([ts, tw1, tw2, 0.0, ds, dw1, dw2, 0.0])
        status, _, p_y = heel_strike_impulse(BODY, stance_ankle, 0.0, y, toe)
        if status != "released":
            continue
        released += 1
        assert p_y < 0
        load = StanceSwing(BODY, MuscleParams(), 1, stance_ankle, knee_locked=True, ankle_locked=True).foot_load(y)
        assert load > 300.0
        tau = 0.01  # the default set's contact time (10 ms)
        kept, dq, p_kept = heel_strike_impulse(BODY, stance_ankle, 0.0, y, toe, load * tau)
        assert -p_y < 0.05 * load * tau  # the pull is tiny against the load carried over τ
        assert kept in ("toe", "flat")
        assert p_kept + load * tau >= 0
        # exactly at the threshold the law flips
        assert heel_strike_impulse(BODY, stance_ankle, 0.0, y, toe, 0.999 * -p_y)[0] == "released"
    assert released >= 2
    assert MuscleParams.paper().heel_strike_contact_s == 0.0


@pytest.mark.parametrize("state", [
    (-14.0, 17.0, 0.0, -85.0, -84.0, 0.0),
    (-16.0, 22.0, 3.0, -110.0, 5.0, -40.0),
    (-20.0, 21.0, 8.0, -150.0, 20.0, -150.0),
])
def test_a_released_foot_moves_upward(state):
    """A trailing foot the contact law releases leaves the ground: after the impact its ankle (and
    with it the flat foot) moves up, computed from the segments."""
    ts, tw1, tw2, ds, dw1, dw2 = np.radians(state)
    stance_ankle = np.array([0.0, BODY.L3])
    y = np.array([ts, tw1, tw2, 0.0, ds, dw1, dw2, 0.0])
    toe = foot_points(BODY, stance_ankle, 0.0)[1]
    status, out = heel_strike(BODY, stance_ankle, 0.0, y, toe)
    if status != "released":
        pytest.skip(f"this state keeps the trailing toe on the ground ({status})")
    pts1, _, _, _ = _post_strike_segments(stance_ankle, 0.0, (ts, tw1, tw2), tw2, out)
    assert pts1[2][2][1] > 0.0
