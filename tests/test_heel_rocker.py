"""The heel rocker (docs/equations.md §4, `MuscleParams.heel_rocker_ratio`): the landing foot rolls
flat about its heel, so that every stance after the first stands on its sole (ankle L3 above the
floor), as Eq. 11 assumes at t0. Checked against quantities the rocker's equations do not use:
segment kinetic energies by finite differences of joint positions, the heel and ankle positions
rebuilt from the recorded hip path and joint angles, and the energy of a torque-free rocker."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from model import InitialConditions, MuscleParams, Subject, simulate_cycle
from model.params import WALKING_IC, WALKING_IC_DEG
from model.phases import DoubleStance

from test_model_mechanics import _chain_ke

SUBJECT = Subject("male", 1.70, 88.0)
BODY = SUBJECT.body
ROCKER = dataclasses.replace(MuscleParams(), heel_rocker_ratio=8.0, swing_ankle_target_deg=18.0)
FREE = MuscleParams(stiffness_nm_per_deg={f"{i}{j}{p}": 0.0 for i in (1, 2) for j in (1, 2) for p in (2, 3)},
                    rest_deg={}, damping_nms_per_deg={}, push_off_nm_per_kg={"1": 0.0, "2": 0.0},
                    push_off_end_deg=None, heel_rocker_ratio=8.0)
RNG = np.random.default_rng(1509)


def _rocker_chain(params=FREE, kappa=8.0, pitch=0.25, q=(0.30, -0.20, 0.30, 0.15)):
    """A double stance with the front foot on its heel at the origin, pitched up by `pitch`."""
    q = np.asarray(q, dtype=float)
    cf = pitch - kappa * q[0]
    ds0 = DoubleStance(BODY, params, 2, np.zeros(2), np.zeros(2), rocker_ratio=kappa, rocker_c=cf)
    hip = ds0.points(q)["hip"]
    toe = hip - (ds0.rear.joints(ds0.angles(q)[2:])[-1] - ds0.rear.pivot)
    return DoubleStance(BODY, params, 2, np.zeros(2), toe, rocker_ratio=kappa, rocker_c=cf), q


def _front_joints(ds, q):
    """Heel, ankle, knee, hip of the front leg on its rocker (the pitch follows q0 through the gear)."""
    return ds.front.joints(ds._front_angles(q, np.zeros(4))[0])


@pytest.mark.parametrize("trial", range(3))
def test_rocker_mass_matrix_against_segment_kinetic_energy(trial):
    b = BODY
    ds, q = _rocker_chain()
    q = q + RNG.uniform(-0.05, 0.05, 4)
    dq = RNG.uniform(-3, 3, 4)
    M = ds._system(q, dq)[0]
    ke_front = _chain_ke(lambda qq: _front_joints(ds, qq), [(0.0, b.M3), (b.M2, 0.0), (b.M1, b.M4)], q, dq)
    ke_rear = _chain_ke(lambda qq: ds.rear.joints(ds.angles(qq)[2:]), [(0.0, b.M3), (b.M2, 0.0), (b.M1, 0.0)], q, dq)
    assert 0.5 * dq @ M @ dq == pytest.approx(ke_front + ke_rear, rel=1e-7)


def test_torque_free_rocker_conserves_energy_and_keeps_the_heel_and_hip_closed():
    ds, q = _rocker_chain()
    dq = ds.impact(q, np.radians([-80.0, 120.0, 200.0, -100.0]))
    y0 = np.concatenate([q, dq])
    sol = solve_ivp(ds.rhs, (0.0, 0.08), y0, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    e = [ds.energy(sol.sol(t)) for t in np.linspace(0.0, 0.08, 9)]
    assert max(abs(x - e[0]) for x in e) < 1e-6 * abs(e[0])
    for t in np.linspace(0.0, 0.08, 5):
        y = sol.sol(t)
        heel = _front_joints(ds, y[:4])[0]
        assert np.allclose(heel, 0.0, atol=1e-12)  # the pivot by construction
        pts = ds.points(y[:4])
        rear_hip = ds.rear.joints(ds.angles(y[:4])[2:])[-1]
        assert np.linalg.norm(pts["hip"] - rear_hip) < 1e-7


def test_foot_slap_stops_the_foot_and_loses_energy():
    """At foot flat the rocker's gear lets go and the ground stops the foot: afterwards the front
    leg pivots about its ankle (L6 ahead of the heel, L3 up) with the hip still closed, and the
    plastic impact does not create kinetic energy."""
    ds, q = _rocker_chain(pitch=0.0)
    dq = ds.impact(q, np.radians([-90.0, 150.0, 250.0, -150.0]))
    y = np.concatenate([q, dq])
    dq1 = ds.foot_slap(y)
    flat = DoubleStance(BODY, FREE, 2, ds.flat_ankle_xy(), ds.rear_toe_xy)
    assert np.allclose(flat.points(q)["hip"], ds.points(q)["hip"], atol=1e-12)
    assert np.allclose(flat.front_ankle_xy, [BODY.L6, BODY.L3])
    h = 1e-7
    hip_gap = lambda qq: flat.points(qq)["hip"] - flat.rear.joints(flat.angles(qq)[2:])[-1]  # noqa: E731
    assert np.linalg.norm((hip_gap(q + h * dq1) - hip_gap(q - h * dq1)) / (2 * h)) < 1e-6
    ke = lambda s, v: 0.5 * v @ s._system(q, v)[0] @ v  # noqa: E731
    assert ke(flat, dq1) <= ke(ds, dq) + 1e-9
    assert dq1[0] < 0.0  # the body still moves forward


def _stance_ankle_y(cyc, mask, side_col):
    """The stance ankle's height rebuilt from the recorded hip and the stance leg's angles."""
    th = np.radians(cyc.theta[mask])
    t1, t2 = th[:, side_col], th[:, side_col + 1]
    return cyc.hip_xy_m[mask, 1] - BODY.L1 * np.cos(t1) - BODY.L2 * np.cos(t1 - t2)


def _heel_of(cyc, mask, col):
    """The front leg's heel from the hip and its three angles (the foot pitch ψ = θ1 − θ2 + θ3)."""
    th = np.radians(cyc.theta[mask])
    t1, t2, t3 = th[:, col], th[:, col + 1], th[:, col + 2]
    ax = cyc.hip_xy_m[mask, 0] + BODY.L1 * np.sin(t1) + BODY.L2 * np.sin(t1 - t2)
    ay = cyc.hip_xy_m[mask, 1] - BODY.L1 * np.cos(t1) - BODY.L2 * np.cos(t1 - t2)
    psi = t1 - t2 + t3
    return (ax - BODY.L6 * np.cos(psi) + BODY.L3 * np.sin(psi),
            ay - BODY.L6 * np.sin(psi) - BODY.L3 * np.cos(psi))


def test_stance_sole_on_the_floor_after_foot_flat():
    cyc = simulate_cycle(SUBJECT, WALKING_IC, ROCKER)
    assert cyc.valid, cyc.detail
    names = [(e.name, e.side) for e in cyc.events]
    assert ("foot_flat", "right") in names and ("foot_flat", "left") in names
    left_ss = np.array([p == "left single stance / right swing" for p in cyc.phase])
    right_ss = np.array([p == "right single stance / left swing" for p in cyc.phase])
    assert np.abs(_stance_ankle_y(cyc, left_ss, 0) - BODY.L3).max() < 1e-4
    assert np.abs(_stance_ankle_y(cyc, right_ss, 3) - BODY.L3).max() < 1e-4
    # during the rocker the front heel stays where it struck, on the ground
    t_hs = [e.t_s for e in cyc.events if e.name == "heel_strike" and e.side == "right"][0]
    t_ff = [e.t_s for e in cyc.events if e.name == "foot_flat" and e.side == "right"][0]
    rocker = np.array([p == "double stance, right in front" for p in cyc.phase]) & (cyc.t > t_hs) & (cyc.t < t_ff)
    assert rocker.sum() > 20
    hx, hy = _heel_of(cyc, rocker, 3)
    assert np.abs(hy + 1e-9).max() < 1e-6 and np.ptp(hx) < 1e-6
    # the ankle plantar-flexes while the foot rolls down (loading response)
    th23 = cyc.theta[rocker, 5]
    assert th23[-1] < th23[0] - 5.0


def test_without_the_rocker_the_later_stance_foot_floats():
    """The earlier law (the foot set flat about its ankle at heel contact), kept for `paper()` and
    heel_rocker_ratio = 0: the right stance stands on an ankle above L3 (the toe-up landing)."""
    p = dataclasses.replace(MuscleParams(), heel_rocker_ratio=0.0)
    cyc = simulate_cycle(SUBJECT, WALKING_IC, p)
    assert cyc.valid
    right_ss = np.array([p_ == "right single stance / left swing" for p_ in cyc.phase])
    assert _stance_ankle_y(cyc, right_ss, 3).min() > BODY.L3 + 0.005
    assert MuscleParams.paper().heel_rocker_ratio == 0.0


@pytest.mark.slow
def test_engine_agrees_with_the_readable_path_on_the_rocker():
    from model.engine import simulate_lanes
    sets = [ROCKER, dataclasses.replace(MuscleParams(), heel_rocker_ratio=4.0, swing_ankle_target_deg=14.0)]
    ics = np.array([WALKING_IC.as_array8(), (14.0, -10.0, 30.0, -90.0, 100.0, 160.0, 0.0, 0.0),
                    (18.0, -6.0, 22.0, -110.0, 80.0, 130.0, 0.0, 0.0)])
    for params in sets:
        lanes = simulate_lanes(True, 1.70, 88.0, ics, params)
        for k, ic in enumerate(ics):
            cyc = simulate_cycle(SUBJECT, InitialConditions(*ic), params)
            assert lanes.reason_names()[k] == cyc.reason
            if cyc.valid:
                assert np.abs(lanes.error_theta[k] - cyc.error_theta).max() < 2e-3
                assert abs(lanes.step_length_m[k] - cyc.step_length_m) < 1e-5
