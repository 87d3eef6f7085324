"""Size scaling of the lumped parameters (`MuscleParams.size_reference`, `kernels.for_body`;
docs/equations.md §7 "Size scaling").

The independent check is dynamic similarity: two subjects of one sex whose lengths differ by λ and
masses by μ (Table 1's ratios are proportional) walk the same gait on a time scale √λ if, and only
if, every torque law scales by μλ (per angle), μλ√λ (per angular rate) and every other dimensional
setting by its own unit. With the scaling the angles repeat at t·√λ; without it they do not.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from model import MuscleParams, Subject, WALKING_IC, simulate_cycle
from model import kernels as K
from model.engine import simulate_lanes
from model.errors import ModelInputError
from model.state import InitialConditions

REF = ("male", 1.70, 88.0)
SCALED = dataclasses.replace(MuscleParams(), size_reference=REF)
LAM, MU = 1.1, 1.3   # length and mass ratios of the second subject


def _scaled_ic(ic: InitialConditions, lam: float) -> InitialConditions:
    v = np.array(ic.as_array8(), float)
    v[[3, 4, 5, 7]] /= math.sqrt(lam)   # rates on the time scale √λ
    return InitialConditions(*v)


def _angles_at(cycle, t):
    keep = np.r_[True, np.diff(cycle.t) > 0]
    return np.column_stack([np.interp(t, cycle.t[keep], cycle.theta[keep, j]) for j in range(6)])


def test_the_reference_subject_is_unchanged():
    s = Subject(*REF)
    c0, c1 = simulate_cycle(s, WALKING_IC, MuscleParams()), simulate_cycle(s, WALKING_IC, SCALED)
    assert c0.valid and c1.valid
    assert np.array_equal(c0.theta, c1.theta) and c0.cycle_time_s == c1.cycle_time_s


def test_scaled_subjects_walk_dynamically_similar_gaits_and_unscaled_ones_do_not():
    small = Subject("male", 1.70, 88.0)
    big = Subject("male", 1.70 * LAM, 88.0 * MU)
    ic_big = _scaled_ic(WALKING_IC, LAM)
    a = simulate_cycle(small, WALKING_IC, SCALED)
    b = simulate_cycle(big, ic_big, SCALED)
    assert a.valid and b.valid
    r = math.sqrt(LAM)
    assert b.cycle_time_s == pytest.approx(a.cycle_time_s * r, rel=1e-6)
    assert b.speed_m_s == pytest.approx(a.speed_m_s * r, rel=1e-6)
    assert [e.name for e in b.events] == [e.name for e in a.events]
    for ea, eb in zip(a.events, b.events):
        assert eb.t_s == pytest.approx(ea.t_s * r, abs=1e-6)
    t = np.linspace(0.0, a.cycle_time_s, 400)
    # degrees; the two recordings' 1 ms grids fall differently on the impacts (linear interpolation)
    assert np.max(np.abs(_angles_at(b, t * r) - _angles_at(a, t))) < 0.01
    # the same absolute values for both (MuscleParams() without a reference): no longer similar
    # (measured: the big subject's relatively softer springs stub its toe in the first swing)
    c = simulate_cycle(big, ic_big, MuscleParams())
    assert not c.valid or abs(c.cycle_time_s - a.cycle_time_s * r) > 1e-3 or np.max(
        np.abs(_angles_at(c, t * r) - _angles_at(a, t))) > 0.5


def test_for_body_scales_each_law_by_its_units():
    p = K.param_vector(SCALED)
    b_ref = K.body_vector(Subject(*REF).body)
    assert np.array_equal(K.for_body(p, b_ref)[:K.P_SIZE_REF_KG], p[:K.P_SIZE_REF_KG], equal_nan=True)
    big = K.body_vector(Subject("male", 1.70 * LAM, 88.0 * MU).body)
    q = K.for_body(p, big)
    s_t, s_d = MU * LAM, MU * LAM * math.sqrt(LAM)
    for o in (0, K.NPS):
        assert q[o + K.P_K13] == pytest.approx(p[o + K.P_K13] * s_t, rel=1e-12)
        assert q[o + K.P_K12] == pytest.approx(p[o + K.P_K12] * s_t, rel=1e-12)
        assert q[o + K.P_D1] == pytest.approx(p[o + K.P_D1] * s_d, rel=1e-12)
        assert q[o + K.P_PUSH_PER_KG] == pytest.approx(p[o + K.P_PUSH_PER_KG] * LAM, rel=1e-12)
        assert q[o + K.P_R13] == p[o + K.P_R13]   # rest angles are angles
    assert q[K.P_SK_K] == pytest.approx(p[K.P_SK_K] * s_t, rel=1e-12)
    assert q[K.P_ANKLE_OMEGA] == pytest.approx(p[K.P_ANKLE_OMEGA] / math.sqrt(LAM), rel=1e-12)
    assert q[K.P_TOE_CLEARANCE] == pytest.approx(p[K.P_TOE_CLEARANCE] * LAM, rel=1e-12)
    assert q[K.P_SIZE_REF_KG] == 0.0 and np.array_equal(K.for_body(q, b_ref), q, equal_nan=True)   # scaled once
    plain = K.param_vector(MuscleParams())
    assert plain[K.P_SIZE_REF_KG] == 0.0 and np.array_equal(K.for_body(plain, big), plain, equal_nan=True)
    assert K.param_vector(MuscleParams.paper())[K.P_SIZE_REF_KG] == 0.0


def test_engine_agrees_with_the_readable_path_on_scaled_subjects():
    subjects = [Subject("female", 1.62, 60.0), Subject("male", 1.85, 95.0), Subject(*REF)]
    ic = WALKING_IC.as_array8()
    r = simulate_lanes([s.sex for s in subjects], [s.stature_m for s in subjects], [s.mass_kg for s in subjects],
                       np.array([ic] * len(subjects)), SCALED, rtol=1e-10, atol=1e-12)
    for k, s in enumerate(subjects):
        c = simulate_cycle(s, WALKING_IC, SCALED)
        assert bool(r.valid[k]) == c.valid
        if c.valid:
            assert r.cycle_time_s[k] == pytest.approx(c.cycle_time_s, abs=1e-5)
            assert np.max(np.abs(r.theta_end_deg[k] - c.theta[-1])) < 2e-3


def test_size_reference_is_checked():
    with pytest.raises(ModelInputError, match="size_reference"):
        MuscleParams(size_reference=("male", -1.0, 88.0))
    with pytest.raises(ModelInputError, match="size_reference"):
        MuscleParams(size_reference=("robot", 1.7, 88.0))
