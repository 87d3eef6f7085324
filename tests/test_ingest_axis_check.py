"""The declared-sagittal-axis check of `ingest.build.build_imu` looks across the segment only: a
thigh that turns with the body (yaw about its upright long axis) is not said to be mis-mounted,
a wrongly declared axis still is."""
from __future__ import annotations

import numpy as np

from ingest.build import build_imu
from ingest.sensors import SensorSpec


def _thigh(yaw_deg_s: float):
    t = np.arange(0, 20, 0.01)
    s = np.sin(2 * np.pi * t / 1.1)
    sag = 220 * np.clip(s, 0, None) + 80 * np.clip(s, None, 0)    # swing about z: the forward peak is the larger
    yaw = yaw_deg_s * np.sin(2 * np.pi * t / 8.0)                 # turns: about the long axis x
    gyro = np.column_stack([yaw, 10 * np.sin(2 * np.pi * t / 0.55), sag])
    acc = np.column_stack([np.full(t.size, 9.81), np.zeros(t.size), np.zeros(t.size)])
    return t, gyro, acc


def _warnings(gyro, acc, t, ml_axis):
    spec = SensorSpec(side="right", segment="thigh", ml_axis=ml_axis, ml_sign=1.0, long_axis=0, long_sign=1.0)
    imu = build_imu(path="x", topic="/imu/right_thigh", frame_id=None, time_s=t, gyro=gyro, acc=acc, gyro_units="deg/s",
                    acc_units="m/s2", spec=spec, time_source="table")
    return [w for w in imu.warnings if "declared sagittal axis" in w]


def test_turning_about_the_long_axis_is_not_a_mounting_error():
    t, gyro, acc = _thigh(yaw_deg_s=300.0)  # more variance about x (the long axis) than about z
    assert np.var(gyro[:, 0]) > np.var(gyro[:, 2])
    assert _warnings(gyro, acc, t, ml_axis=2) == []


def test_a_wrongly_declared_axis_is_still_named():
    t, gyro, acc = _thigh(yaw_deg_s=0.0)
    (w,) = _warnings(gyro, acc, t, ml_axis=1)
    assert "+gyro_y" in w and "gyro_z" in w
