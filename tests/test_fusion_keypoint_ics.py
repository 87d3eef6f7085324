"""Initial conditions from keypoints through the same estimator as IMUs (issue 11 item 3, fusion
side): the OpenCap sample's four segment inclinations measure all six components; a track without
progression has no right toe-off (the run command's 'no walking person')."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fusion.initial_conditions import ToeOffEstimator
from fusion.recording import estimate_initial_conditions, measured_toe_offs, segment_kinematics
from ingest.open import open_recording
from model.state import IC_NAMES

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


@pytest.fixture(scope="module")
def rec():
    return open_recording(SAMPLE / "opencap_walk_legs.trc")


def test_keypoints_measure_all_six(rec):
    kins = segment_kinematics(rec)
    assert set(kins) == {"right", "left", "right_thigh", "left_thigh"}
    to = measured_toe_offs(rec, kins=kins)
    assert to.size >= 3 and np.all(np.diff(to) > 0.9)  # one per stride (1.1 s)
    est = ToeOffEstimator().estimate(to, **kins).estimate_
    assert est.source == ("measured",) * 6
    assert np.all(est.data_share[:3] > 0.8)  # the angles are the keypoints', not Winter's
    # the same numbers as the prior-free keypoint path (estimate_from_angles on joint angles)
    alt = estimate_initial_conditions(rec).best
    assert np.all(np.abs(est.mean - alt.mean) < np.maximum(est.sd, alt.sd)), dict(zip(IC_NAMES, est.mean - alt.mean))
    # against OpenCap's IK at the same toe-offs (a model-based estimate from the same video): hip
    # and knee of the trailing leg within 2 SD (the thigh is from the vertical, IK's hip from the pelvis)
    ik = np.genfromtxt(SAMPLE / "opencap_walk_ik_angles.csv", delimiter=",", names=True)
    for i, col in ((1, "hip_flexion_r_deg"), (2, "knee_angle_r_deg")):
        per = np.array([e.mean[i] for e in ToeOffEstimator().estimate(to, **kins).per_stride_])
        ref = np.interp(to, ik["time_s"], ik[col])
        assert abs(np.mean(per - ref)) < 2 * est.sd[i], (col, per, ref)


def test_no_progression_no_toe_off(rec):
    k = rec.keypoints
    hips = [k.names.index(n) for n in ("left_hip", "right_hip")]
    travel = np.nanmean(k.xy_m[:, hips, 0], axis=1)
    xy = k.xy_m.copy()
    xy[..., 0] -= (travel - travel[0])[:, None]
    still = replace(rec, keypoints=replace(k, xy_m=xy))
    assert measured_toe_offs(still, kins=segment_kinematics(still)).size == 0
