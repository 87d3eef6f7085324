"""The fast engine (`model.engine.simulate_lanes`) agrees with the reference path (`simulate_cycle`)
lane by lane: the same verdict and reason, event times within 1 ms, θ_s within 0.05° and θ̇_s within
0.5°/s at t4.

Lanes (seeded, ~280, simulate_cycle run once per lane in a module fixture):
* 200 uniform random draws inside Table 1's ranges, random sex / stature / mass of Table 1's grid;
* 24 valid lanes and one lane per failure reason taken from Table 1's grid (so every reason and
  enough valid cycles are compared; the engine only picks them, the reference decides);
* 24 random lanes with Table 1's printed parameters (toe stubs, landings behind), 24 with the
  one-sided knee stop (knee unlock events), 6 with the printed equations (Eq. 11 has no solution),
  24 with the landing knee free in the heel-strike impact (`landing_knee_impulse_nms = 0`).
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from model import InitialConditions, MuscleParams, Subject, simulate_cycle
from model.engine import REASON_CODES, simulate_lanes

pytestmark = pytest.mark.slow  # the full engine/reference comparison set (~280 lanes; compiles the engine)

STATURES, MASSES = (1.51, 1.70, 1.88), (51.0, 88.0, 125.0)
LO = np.array([5.0, -30.0, 20.0, -200.0, 25.0, 75.0])
HI = np.array([30.0, -5.0, 45.0, -100.0, 275.0, 275.0])
TABLE1 = np.array(list(itertools.product(range(5, 31, 5), range(-5, -31, -5), range(20, 46, 5), (-100, -150, -200),
                                         range(25, 276, 50), range(75, 276, 50))), dtype=float)
REQUIRED = ("eq11_no_solution", "toe_stub", "landed_behind", "stance_reversed", "front_reversed")


def _random(rng, n):
    ic = LO + (HI - LO) * rng.random((n, 6))
    return rng.random(n) < 0.5, rng.choice(STATURES, n), rng.choice(MASSES, n), ic


def _lanes():
    rng = np.random.default_rng(20260312)
    groups = []  # (name, params, equations, male, stature, mass, ic)
    groups.append(("random", MuscleParams(), "derived", *_random(rng, 200)))
    # Valid lanes and one lane per reason from Table 1's grid, picked by the engine, judged by the reference.
    picked, covered = [], set()
    for male, st, ma in [(True, 1.70, 88.0), (False, 1.51, 51.0), (True, 1.88, 125.0), (False, 1.70, 88.0)]:
        sub = TABLE1[rng.choice(len(TABLE1), 3000, replace=False)]
        r = simulate_lanes(male, st, ma, sub)
        valid = np.flatnonzero(r.valid)[:6]
        picked += [(male, st, ma, sub[k]) for k in valid]
        # one lane per reason, from the first subject that has it (front_reversed is rare: 2 of the
        # 19,440 grid points for the 1.70 m male with s5's defaults, 34 for the 1.88 m 125 kg male)
        for name in REQUIRED:
            k = np.flatnonzero(r.reason == name)
            if len(k) and name not in covered:
                covered.add(name)
                picked.append((male, st, ma, sub[k[0]]))
    m, s, w, ic = (np.array(v) for v in zip(*picked))
    groups.append(("table1", MuscleParams(), "derived", m, s, w, ic))
    groups.append(("paper params", MuscleParams.paper(), "derived", *_random(rng, 24)))
    groups.append(("one-sided knee", MuscleParams(swing_knee_stop="one_sided"), "derived", *_random(rng, 24)))
    groups.append(("paper equations", MuscleParams.paper(), "paper", *_random(rng, 6)))
    # the landing knee as a free hinge in the heel-strike impact (the limited law's extreme, J = 0)
    groups.append(("free landing knee", MuscleParams(landing_knee_impulse_nms=0.0), "derived", *_random(rng, 24)))
    return groups


def _reference(params, equations, male, st, ma, ic):
    out = []
    for k in range(len(ic)):
        subj = Subject("male" if male[k] else "female", float(st[k]), float(ma[k]))
        # The output grid does not change the integration (dense output, events root-found): coarse is faster.
        out.append(simulate_cycle(subj, InitialConditions.from_array(ic[k]), params, equations, dt_out_s=0.05))
    return out


@pytest.fixture(scope="module")
def pairs():
    result = []
    for name, params, equations, male, st, ma, ic in _lanes():
        lanes = simulate_lanes(male, st, ma, ic, params=params, equations=equations)
        result.append((name, lanes, _reference(params, equations, male, st, ma, ic)))
    return result


def _event(cyc, name, side, nth=0):
    times = [e.t_s for e in cyc.events if e.name == name and e.side == side]
    return times[nth] if len(times) > nth else np.nan


def test_the_lanes_cover_every_reason_and_valid_cycles(pairs):
    reasons = [c.reason for _, _, refs in pairs for c in refs]
    assert len(reasons) >= 250
    for name in REQUIRED:
        assert name in reasons, name
    assert sum(r is None for r in reasons) >= 20


def test_same_verdict_and_reason_on_every_lane(pairs):
    bad = []
    for name, lanes, refs in pairs:
        got = lanes.reason_names()
        for k, cyc in enumerate(refs):
            if got[k] != cyc.reason or bool(lanes.valid[k]) != cyc.valid:
                bad.append((name, k, cyc.reason, got[k]))
    assert not bad, bad


def test_event_times_within_1_ms(pairs):
    worst = 0.0
    for _, lanes, refs in pairs:
        for k, cyc in enumerate(refs):
            ref = [_event(cyc, "heel_strike", "right"), _event(cyc, "toe_off", "left"),
                   _event(cyc, "heel_strike", "left"), _event(cyc, "toe_off", "right", 1)]
            got = [lanes.t_hs_right[k], lanes.t_to_left[k], lanes.t_hs_left[k], lanes.t_to_right[k]]
            for a, b in zip(ref, got):
                assert np.isnan(a) == np.isnan(b), (k, ref, got)
                if not np.isnan(a):
                    worst = max(worst, abs(a - b))
    assert worst < 1e-3, worst


def test_states_at_t4_within_0p05_deg_and_0p5_deg_s(pairs):
    n_valid = 0
    for _, lanes, refs in pairs:
        for k, cyc in enumerate(refs):
            np.testing.assert_allclose(lanes.theta0_deg[k], cyc.theta0_deg if cyc.theta0_deg is not None else np.nan,
                                       atol=1e-9)
            if not cyc.valid:
                assert np.all(np.isnan(lanes.error_theta[k])) and np.isnan(lanes.speed_m_s[k])
                continue
            n_valid += 1
            assert np.abs(lanes.theta_end_deg[k] - cyc.theta[-1]).max() < 0.05
            assert np.abs(lanes.dtheta_end_deg_s[k] - cyc.dtheta[-1]).max() < 0.5
            np.testing.assert_allclose(lanes.error_theta[k], cyc.error_theta, atol=0.05)
            assert lanes.speed_m_s[k] == pytest.approx(cyc.speed_m_s, abs=1e-3)
            assert lanes.step_length_m[k] == pytest.approx(cyc.step_length_m, abs=1e-3)
            assert lanes.swing_time_s[k] == pytest.approx(cyc.swing_time_s, abs=1e-3)
            assert lanes.stance_time_s[k] == pytest.approx(cyc.stance_time_s, abs=1e-3)
            assert lanes.global_error()[k] == pytest.approx(cyc.global_error(), abs=0.1)
    assert n_valid >= 20


def test_lane_results_shapes_and_bad_input():
    from model import ModelInputError
    r = simulate_lanes(np.array([True, False]), 1.70, 88.0, np.array([[30, -10, 40, -125, 125, 275], [5, -10, 45, -100, 75, 125]]))
    assert r.valid.dtype == bool and r.reason.shape == (2,) and r.theta_end_deg.shape == (2, 6)
    assert r.reason_names()[1] == "eq11_no_solution" and len(r) == 2
    with pytest.raises(ModelInputError, match="ic_deg"):
        simulate_lanes(True, 1.7, 88.0, np.zeros((3, 5)))
    with pytest.raises(ModelInputError, match="equations"):
        simulate_lanes(True, 1.7, 88.0, np.zeros((1, 6)), equations="printed")
    empty = simulate_lanes(np.zeros(0, bool), np.zeros(0), np.zeros(0), np.zeros((0, 6)))
    assert len(empty) == 0
