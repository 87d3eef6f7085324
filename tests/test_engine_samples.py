"""The engine's optional sampled trajectory (`simulate_lanes(..., sample_dt_s=dt)`): equal to the
reference path's trajectory (`simulate_cycle`, recorded on the same k·dt grid) at every sample, and
purely additive (the other outputs are bit-identical with sampling on or off); and per-lane
parameter sets (`params=[...]`, `params_index`) equal to one call per set."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from model import WALKING_IC_DEG, InitialConditions, MuscleParams, Subject, simulate_cycle
from model.engine import simulate_lanes

pytestmark = pytest.mark.slow  # compiles the engine

DT = 0.01
ICS = np.array([WALKING_IC_DEG, (18.0, -10.0, 30.0, -120.0, 120.0, 180.0), (14.0, -6.0, 35.0, -60.0, 150.0, 260.0),
                (25.0, -20.0, 40.0, -150.0, 200.0, 250.0)])


@pytest.fixture(scope="module")
def lanes():
    return simulate_lanes(True, 1.70, 88.0, ICS, sample_dt_s=DT, rtol=1e-9, atol=1e-11)


def test_samples_match_reference(lanes):
    subject = Subject("male", 1.70, 88.0)
    n_checked = 0
    for i, ic in enumerate(ICS):
        cyc = simulate_cycle(subject, InitialConditions.from_array(ic), dt_out_s=DT)
        assert lanes.valid[i] == cyc.valid
        n = int(lanes.n_samples[i])
        assert n >= 2
        if cyc.valid:  # samples run from t0 to t4
            assert (n - 1) * DT <= cyc.cycle_time_s + 1e-12 < n * DT
        for k in range(n):
            ts = lanes.sample_t_s[k]
            idx = np.flatnonzero(np.abs(cyc.t - ts) < 1e-9)
            if len(idx) != 1:  # a sample on an impact instant (both sides recorded): skip
                continue
            j = idx[0]
            np.testing.assert_allclose(lanes.sample_theta_deg[i, k], cyc.theta[j], atol=2e-3)
            np.testing.assert_allclose(lanes.sample_dtheta_deg_s[i, k], cyc.dtheta[j], atol=2e-2)
            n_checked += 1
        assert np.all(np.isnan(lanes.sample_theta_deg[i, n:]))
    assert n_checked > 150


def test_sampling_is_additive():
    params = MuscleParams()
    off = simulate_lanes(True, 1.70, 88.0, ICS, params=params)
    on = simulate_lanes(True, 1.70, 88.0, ICS, params=params, sample_dt_s=0.005)
    assert off.sample_theta_deg is None and on.sample_theta_deg.shape == (len(ICS), 601, 6)
    for f in dataclasses.fields(off):
        a = getattr(off, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, getattr(on, f.name), err_msg=f.name)


def test_per_lane_params_equal_separate_calls():
    """`params` as a sequence with `params_index`: each lane as if simulated with its own set."""
    a, b = MuscleParams(), MuscleParams().with_stiffness(1, 1, 3, 2.0).with_stiffness(2, 1, 3, 2.0)
    idx = np.array([0, 1, 1, 0])
    both = simulate_lanes(True, 1.70, 88.0, ICS, params=[a, b], params_index=idx, sample_dt_s=0.01)
    for q, p in enumerate((a, b)):
        one = simulate_lanes(True, 1.70, 88.0, ICS[idx == q], params=p, sample_dt_s=0.01)
        for name in ("reason", "t_hs_right", "t_to_right", "theta_end_deg", "dtheta_end_deg_s", "sample_dtheta_deg_s"):
            np.testing.assert_array_equal(getattr(both, name)[idx == q], getattr(one, name), err_msg=name)
    # the two sets differ where it matters (the swing hip spring changes the swing)
    ref_b = simulate_lanes(True, 1.70, 88.0, ICS[idx == 0], params=b)
    assert not np.allclose(both.t_hs_right[idx == 0], ref_b.t_hs_right, equal_nan=True)
