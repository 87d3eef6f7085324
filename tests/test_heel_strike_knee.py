"""The landing knee in the heel-strike impact (`MuscleParams.landing_knee_impulse_nms`,
docs/equations.md §4 "The landing knee in the impact"), checked against momentum balances computed
here independently, segment by segment, from positions and velocities before and after the impact:

* the whole body's angular momentum about the landing contact point (ankle, or heel on the rocker)
  is conserved when the trailing foot is released, and changes by (toe − contact) × P_toe when the
  trailing toe is kept (P_toe along the massless foot);
* the landing shank's (with the ankle mass M3) angular momentum about the landing knee changes by the
  ground impulse's moment and the knee's impulsive moment −Λ_k, and |Λ_k| is exactly the law's limit
  J wherever the knee leaves the impact moving (0 for the free hinge), more than J nowhere.

On the heel rocker the tests use κ = 1 (the heel pinned, the ankle locked): with κ ≠ 1 the rocker's
gear (the massless foot's pitch tied to the shank's absolute angle, docs/equations.md §4) acts on the
body like an external moment (κ − 1)·(heel − ankle) × P_heel, so no momentum balance about the heel
holds there, with either knee law (measured: the toe impulse from the balance 12.2 N·s against the
kernel's 0.019 at κ = 7.45, rigid law).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from model import MuscleParams, Subject
from model.phases import foot_points, heel_strike_impulse

BODY = Subject("male", 1.70, 88.0).body
STANCE_ANKLE = np.array([0.0, BODY.L3])
u = lambda a: np.array([math.sin(a), -math.cos(a)])  # noqa: E731  unit vector down a link at angle a
n = lambda a: np.array([math.cos(a), math.sin(a)])   # noqa: E731  its derivative d/da
cross = lambda r, v: r[0] * v[1] - r[1] * v[0]       # noqa: E731


def _bodies(hip, v_hip, phi, dphi):
    """Segments hanging from the hip: phi = [front thigh, front shank, rear thigh, rear shank]
    (absolute, forward +), dphi their rates. Point masses (m, r, v) and rods (m, r_com, v_com, ω, L)."""
    b = BODY
    pts, rods, joints = [(b.M4, hip, v_hip)], [], []
    for leg in (0, 1):
        p1, p2 = phi[2 * leg], phi[2 * leg + 1]
        w1, w2 = dphi[2 * leg], dphi[2 * leg + 1]
        knee = hip + b.L1 * u(p1)
        v_knee = v_hip + b.L1 * w1 * n(p1)
        ankle = knee + b.L2 * u(p2)
        v_ankle = v_knee + b.L2 * w2 * n(p2)
        rods += [(b.M1, hip + b.L1 / 2 * u(p1), v_hip + b.L1 / 2 * w1 * n(p1), w1, b.L1),
                 (b.M2, knee + b.L2 / 2 * u(p2), v_knee + b.L2 / 2 * w2 * n(p2), w2, b.L2)]
        pts.append((b.M3, ankle, v_ankle))
        joints.append((knee, ankle, v_ankle))
    return pts, rods, joints


def _momenta(pts, rods, about, which=None):
    """Linear momentum (2) and angular momentum about `about` of the listed parts (("p", i) / ("r", i))."""
    P, H = np.zeros(2), 0.0
    for k, (m, r, v) in enumerate(pts):
        if which is None or ("p", k) in which:
            P, H = P + m * v, H + m * cross(r - about, v)
    for k, (m, r, v, w, L) in enumerate(rods):
        if which is None or ("r", k) in which:
            P, H = P + m * v, H + m * cross(r - about, v) + m * L ** 2 / 12 * w
    return P, H


def _before(y):
    """The whole body just before heel strike: the stance leg on its ankle (its knee θ_sk moving at
    θ̇_sk), the swing leg from the hip."""
    ts, tw1, tw2 = y[0], y[1], y[2]
    ds, dw1, dw2 = y[4], y[5], y[6]
    sk, dsk = y[8], y[9]
    knee_r = STANCE_ANKLE - BODY.L2 * u(ts - sk)
    hip = knee_r - BODY.L1 * u(ts)
    v_hip = -BODY.L2 * (ds - dsk) * n(ts - sk) - BODY.L1 * ds * n(ts)
    return hip, _bodies(hip, v_hip, [tw1, tw1 - tw2, ts, ts - sk], [dw1, dw1 - dw2, ds, ds - dsk])


def _after(y, dq, kappa):
    """The whole body just after, from the impact's rates dq = [θ̇_f1, θ̇_r1, θ̇_r2, θ̇_r3, θ̇_fk]: the
    landing shank about its pinned ankle (or, on the rocker, the foot about its pinned heel at κ times
    the shank's rate), the thigh from the knee, the trailing leg from the hip. Also the contact point."""
    ts, tw1, tw2, tw3 = y[0], y[1], y[2], y[3]
    sk = y[8]
    hip, (pts0, _, joints0) = _before(y)[0], _before(y)[1]
    ank_f = joints0[0][1]
    wf1, wr1, wr_knee, _, wfk = dq
    wfs = wf1 - wfk                        # the landing shank's rate
    psi = tw1 - tw2 + tw3
    heel = ank_f + np.array([-BODY.L6 * math.cos(psi) + BODY.L3 * math.sin(psi),
                             -BODY.L6 * math.sin(psi) - BODY.L3 * math.cos(psi)])
    contact = heel if kappa > 0 else ank_f
    w_foot = kappa * wfs
    v_ank_f = w_foot * np.array([-(ank_f - heel)[1], (ank_f - heel)[0]]) if kappa > 0 else np.zeros(2)
    knee_f = hip + BODY.L1 * u(tw1)
    v_knee_f = v_ank_f - BODY.L2 * wfs * n(tw1 - tw2)
    v_hip = v_knee_f - BODY.L1 * wf1 * n(tw1)
    assert np.allclose(knee_f + BODY.L2 * u(tw1 - tw2), ank_f)
    return contact, _bodies(hip, v_hip, [tw1, tw1 - tw2, ts, ts - sk], [wf1, wfs, wr1, wr1 - wr_knee])


def _state(deg):
    """y (10) from [θ_s, θ_w1, θ_w2, θ_w3, θ̇_s, θ̇_w1, θ̇_w2, θ̇_w3, θ_sk, θ̇_sk] in deg, deg/s."""
    return np.radians(np.asarray(deg, float))


FRONT_SHANK = {("p", 1), ("r", 1)}   # the landing shank and its ankle's mass M3

# heel-strike states near the default cycle's: landing knee straight (locked) or slightly flexed and
# extending; the stance knee flexed a little, and on its stop
STATES = [
    (-21.0, 28.0, 0.0, 9.0, -75.0, -45.0, 0.0, 0.0, 4.0, -20.0),
    (-19.0, 24.0, 6.0, 12.0, -90.0, -10.0, -150.0, 0.0, 0.0, 0.0),
    (-23.0, 30.0, 2.0, 5.0, -60.0, -70.0, -40.0, 0.0, 8.0, 30.0),
]


def _impulses(y, dq, kappa, toe):
    """From the momentum change: the trailing toe's impulse λ along the foot (toe → ankle), the
    landing contact's impulse P_c, and the knee's impulsive moment Λ_k (on the thigh; −Λ_k on the shank)."""
    hip, (pts0, rods0, _) = _before(y)
    contact, (pts1, rods1, joints1) = _after(y, dq, kappa)
    P0, H0 = _momenta(pts0, rods0, contact)
    P1, H1 = _momenta(pts1, rods1, contact)
    lam, d = 0.0, np.zeros(2)
    if toe is not None:
        d = (STANCE_ANKLE - toe) / np.linalg.norm(STANCE_ANKLE - toe)
        lam = (H1 - H0) / cross(toe - contact, d)
    P_c = (P1 - P0) - lam * d
    knee = joints1[0][0]
    dH_shank = _momenta(pts1, rods1, knee, FRONT_SHANK)[1] - _momenta(pts0, rods0, knee, FRONT_SHANK)[1]
    lam_k = cross(contact - knee, P_c) - dH_shank
    return lam, P_c, lam_k, (H0, H1), pts1


@pytest.mark.parametrize("kappa", [0.0, 1.0])
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("limit", [0.0, 0.5, 2.0])
def test_landing_knee_impulse_is_the_law_limit(state, limit, kappa):
    """Toe kept: the momentum balances give the toe's impulse along the foot (the kernel's P_y), and the knee's
    impulsive moment Λ_k: −J exactly where the knee leaves flexing (the extensors saturated), and the
    trailing ankle stays at its distance from the toe."""
    y = _state(state)
    toe = foot_points(BODY, STANCE_ANKLE, 0.0)[1]
    status, dq, p_y = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 5.0, kappa, landing_knee_impulse_nms=limit)
    assert status == "toe"
    lam, P_c, lam_k, _, pts1 = _impulses(y, dq, kappa, toe)
    assert p_y == pytest.approx(lam * (STANCE_ANKLE - toe)[1] / np.linalg.norm(STANCE_ANKLE - toe), rel=1e-7, abs=1e-9)
    assert p_y + 5.0 >= 0.0                         # kept by the contact law (load impulse 5 N·s)
    assert P_c[1] > 0                               # the ground pushes on the landing foot
    v_ank_r = pts1[2][2]
    assert abs(v_ank_r @ (STANCE_ANKLE - toe)) < 1e-9
    if dq[4] != 0.0:   # the knee slipped: its muscles transmit exactly the limit
        assert lam_k == pytest.approx(-limit if dq[4] > 0 else limit, abs=1e-7 + 1e-7 * abs(limit))
    else:              # it stayed locked: at most the limit, or its stop took an extending impulse
        assert lam_k <= limit + 1e-7 and (lam_k >= -limit - 1e-7 or y[2] <= 1e-12)
    assert dq[4] >= 0.0 or y[2] > 0.0               # a straight knee never hyper-extends


@pytest.mark.parametrize("state", STATES)
def test_free_landing_knee_flexes_and_a_strong_one_is_the_rigid_law(state):
    """J = 0 (a free hinge): Λ_k = 0 and the straight landing knee flexes in the impact (the heel
    ahead of the knee's line); a limit above the rigid lock's |Λ_k| gives the rigid law's rates."""
    y = _state(state)
    toe = foot_points(BODY, STANCE_ANKLE, 0.0)[1]
    _, dq_free, _ = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 5.0, 1.0, landing_knee_impulse_nms=0.0)
    assert _impulses(y, dq_free, 1.0, toe)[2] == pytest.approx(0.0, abs=1e-8)
    assert dq_free[4] > 0.0
    _, dq_rigid, _ = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 5.0, 1.0)
    _, dq_strong, _ = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 5.0, 1.0, landing_knee_impulse_nms=100.0)
    assert dq_strong[4] == 0.0
    assert np.array_equal(dq_strong[:4], dq_rigid)
    # the rigid lock's own moment, from the momenta: what a limit must exceed to keep the knee rigid
    lam_rigid = _impulses(y, np.append(dq_rigid, 0.0), 1.0, toe)[2]
    assert lam_rigid < 0  # the lock resists flexion
    _, dq_at, _ = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 5.0, 1.0, landing_knee_impulse_nms=-lam_rigid * 0.98)
    assert 0.0 < dq_at[4] < 0.1 * dq_free[4]   # just below it the knee slips, slowly


@pytest.mark.parametrize("state", [(-14.0, 17.0, 0.0, 0.0, -85.0, -84.0, 0.0, 0.0, 3.0, -10.0),
                                   (-16.0, 22.0, 3.0, 0.0, -110.0, 5.0, -40.0, 0.0, 0.0, 0.0),
                                   (-20.0, 21.0, 8.0, 0.0, -150.0, 20.0, -150.0, 0.0, 6.0, 40.0)])
@pytest.mark.parametrize("limit", [0.0, 1.0])
def test_released_heel_strike_conserves_angular_momentum_about_the_landing_ankle(state, limit):
    """With the trailing foot released (rigid contact law, τ = 0) the only external impulse acts at the
    landing ankle: the whole body's angular momentum about it is conserved, with the landing knee
    free or limited; the shank's balance about the knee gives Λ_k = −J where it slips."""
    y = _state(state)
    toe = foot_points(BODY, STANCE_ANKLE, 0.0)[1]
    status, dq, _ = heel_strike_impulse(BODY, STANCE_ANKLE, 0.0, y, toe, 0.0, 0.0, landing_knee_impulse_nms=limit)
    if status != "released":
        pytest.skip(f"this state keeps the trailing toe on the ground ({status})")
    dq = np.array([dq[0], dq[1], dq[2], 0.0, dq[4]])
    _, P_c, lam_k, (H0, H1), pts1 = _impulses(y, dq, 0.0, None)
    assert H1 == pytest.approx(H0, rel=1e-9, abs=1e-9)
    if dq[4] != 0.0:
        assert lam_k == pytest.approx(-limit if dq[4] > 0 else limit, abs=1e-7)
    assert pts1[0][2][0] > 0   # the hip keeps moving forward over the landing foot


def test_paper_and_default_keep_the_rigid_landing_knee_selectable():
    assert MuscleParams.paper().landing_knee_impulse_nms is None
    from model.kernels import P_HS_KNEE_LIMIT, param_vector
    assert param_vector(MuscleParams.paper())[P_HS_KNEE_LIMIT] == -1.0
    with pytest.raises(Exception):
        MuscleParams(landing_knee_impulse_nms=-1.0)
