"""The default set walks physiologically (issue #2's criteria), checked on the reference path:
inside the paper's gait ranges, no shank far faster than Winter's (~370 °/s), the swing thigh still
moving forward and the knee nearly straight at heel strike; the physiological measures themselves
are checked against finite differences of the trajectory and against the fast engine."""
from __future__ import annotations

import numpy as np
import pytest

from model.engine import simulate_lanes

from model.params import WALKING_IC_DEG

TABLE1_RANGES = ((5, 30), (-10, -5), (25, 45), (-200, -100), (75, 175), (125, 275))
WINTER_SHANK_PEAK_DEG_S = 371  # benchmarks/fit_swing_to_winter.py, Winter's natural cadence (1.1 s cycle)


def test_walking_ic_is_inside_table1s_valid_ranges():
    for v, (lo, hi) in zip(WALKING_IC_DEG, TABLE1_RANGES):
        assert lo <= v <= hi


def test_walks_inside_the_papers_gait_ranges(cycle):
    assert cycle.valid, cycle.detail
    assert 0.87 <= cycle.speed_m_s <= 1.15
    assert 0.35 <= cycle.step_length_m <= 0.76
    assert 0.10 <= cycle.swing_time_s <= 0.56
    assert 0.21 <= cycle.stance_time_s <= 1.1


def test_physiological_swing(cycle):
    assert cycle.swing_shank_peak_deg_s < 1.25 * WINTER_SHANK_PEAK_DEG_S
    assert np.all(cycle.thigh_rate_at_hs_deg_s > 0.0)  # the swing thigh still moving forward
    knee_at_hs = [cycle.theta[np.flatnonzero(np.isclose(cycle.t, e.t_s, atol=1e-12))[0], 4 if e.side == "right" else 1]
                  for e in cycle.events if e.name == "heel_strike"]
    assert max(knee_at_hs) < 10.0  # Winter: ~4° at heel strike


def test_physiological_measures_match_finite_differences(cycle):
    """thigh_rate_at_hs_deg_s is the rate just before heel strike; the shank peak the largest
    |θ̇_i1 − θ̇_i2| in swing: both against finite differences of the recorded angles (1 ms grid)."""
    t, th = cycle.t, cycle.theta
    for k, (side, col) in enumerate((("right", 3), ("left", 0))):
        t_hs = [e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == side][0]
        i = np.flatnonzero(np.isclose(t, t_hs, atol=1e-12))[0]
        j = i - 2  # two samples before (≤ 2 ms), the same phase
        fd = (th[i, col] - th[j, col]) / (t[i] - t[j])
        assert cycle.thigh_rate_at_hs_deg_s[k] == pytest.approx(fd, abs=2.0)
    swing = np.array([p.endswith("right swing") for p in cycle.phase])
    shank, ts = th[swing, 3] - th[swing, 4], t[swing]
    step = np.diff(ts) > 1e-9  # transitions record an instant twice
    fd_peak = np.max(np.abs(np.diff(shank)[step] / np.diff(ts)[step]))
    right_peak = np.max(np.abs(cycle.dtheta[swing, 3] - cycle.dtheta[swing, 4]))
    assert right_peak == pytest.approx(fd_peak, rel=0.02)
    assert cycle.swing_shank_peak_deg_s >= right_peak


@pytest.mark.slow  # compiles the engine
def test_engine_reports_the_same_measures(cycle):
    r = simulate_lanes(True, 1.70, 88.0, np.array([WALKING_IC_DEG]))
    assert r.valid[0]
    assert r.swing_shank_peak_deg_s[0] == pytest.approx(cycle.swing_shank_peak_deg_s, rel=0.01)
    np.testing.assert_allclose(r.thigh_rate_at_hs_deg_s[0], cycle.thigh_rate_at_hs_deg_s, atol=0.5)
