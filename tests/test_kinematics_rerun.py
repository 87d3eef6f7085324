"""Stick-figure kinematics checked against the toe-off geometry, and the Rerun overlay file."""
from __future__ import annotations

import numpy as np
import pytest

from model import Subject
from model.kinematics import leg_points
from pipeline.cli import main

SUBJECT = Subject("male", 1.70, 88.0)


def test_feet_on_the_ground_at_toe_off_and_heel_strike(cycle):
    pts = leg_points(SUBJECT.body, cycle.theta, cycle.hip_xy_m)
    # t0: left foot flat (heel and toe on the ground), right toe on the ground (Eq. 11).
    assert abs(pts["left_heel"][0, 1]) < 1e-9 and abs(pts["left_toe"][0, 1]) < 1e-9
    assert abs(pts["right_toe"][0, 1]) < 1e-9
    t_hs = next(e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == "right")
    i = np.flatnonzero(np.isclose(cycle.t, t_hs, atol=1e-12))[0]  # the last swing sample
    assert abs(pts["right_heel"][i, 1]) < 1e-8
    # The swing leg never goes below the ground before heel strike.
    swing = cycle.t <= t_hs
    assert pts["right_toe"][swing, 1].min() > -1e-8 and pts["right_heel"][swing, 1].min() > -1e-8
    # Segment lengths are preserved.
    b = SUBJECT.body
    assert np.allclose(np.linalg.norm(pts["right_knee"] - pts["right_hip"], axis=1), b.L1)
    assert np.allclose(np.linalg.norm(pts["right_ankle"] - pts["right_knee"], axis=1), b.L2)


def test_simulate_writes_a_rerun_recording(tmp_path, capsys):
    out = tmp_path / "cycle.rrd"
    assert main(["simulate", "--ic", "16,-8,25,-100,90,145", "--rerun", str(out)]) == 0
    data = out.read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 10_000
    assert not list(tmp_path.glob("*.part"))
