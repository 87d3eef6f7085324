"""The shank and keypoint filters' process and measurement models are filterpy's (issue 11 item 10):
Q from ``filterpy.common.Q_continuous_white_noise``, F of the kinematic model, and each filter as a
filterpy ``KalmanFilter`` (the batch passes are checked against filterpy's own per-sample loop in
tests/test_fusion_shank_kf.py and tests/test_fusion_keypoints.py)."""
from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from scipy.linalg import block_diag

from fusion.keypoint_smoother import ca_matrices
from fusion.shank_kf import ShankKalman, ShankKalmanParams
from fusion._units import RAD_PER_DEG


@pytest.mark.parametrize("dt", [0.005, 0.01, 1 / 60])
def test_shank_model_is_filterpy_continuous_white_noise(dt):
    p = ShankKalmanParams()
    m = ShankKalman(p).matrices(dt)
    q_a = (p.angular_accel_density_deg_s2_rthz * RAD_PER_DEG) ** 2
    q_b = (p.bias_walk_deg_s_rtsec * RAD_PER_DEG) ** 2
    want = block_diag(Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q_a), [[q_b * dt]])
    np.testing.assert_allclose(m["Q"], want, rtol=1e-12, atol=0)
    kf = ShankKalman(p).filterpy_filter(dt, np.zeros(3), np.eye(3))
    np.testing.assert_array_equal(kf.F, m["F"])
    np.testing.assert_array_equal(kf.H, np.vstack([m["H_gyro"], m["H_acc"]]))


@pytest.mark.parametrize("dt", [1 / 30, 1 / 60, 1 / 150])
def test_keypoint_model_is_filterpy_continuous_white_noise(dt):
    F, Q = ca_matrices(dt, 300.0)
    np.testing.assert_allclose(Q, Q_continuous_white_noise(dim=3, dt=dt, spectral_density=300.0**2), rtol=1e-12, atol=0)
    np.testing.assert_allclose(F, [[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]], rtol=0, atol=1e-15)
