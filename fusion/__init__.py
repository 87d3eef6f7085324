"""Filters and estimators between ingest's records and the model: shank kinematics, joint angles,
gait events and the toe-off initial conditions, each with its uncertainty.

Every public name is importable from `fusion` itself (loaded on first use); docs/fusion.md
describes each algorithm. The joint-angle function stays `fusion.joint_angles.joint_angles`: at
package level that name is the submodule's."""
from __future__ import annotations

import importlib

from .errors import FusionError

_LAZY = {
    "ShankKalman": "shank_kf", "ShankKalmanParams": "shank_kf", "ShankKinematics": "shank_kf",
    "GyroEventDetector": "events", "GyroEventParams": "events", "DetectedEvent": "events", "ShankEvents": "events",
    "STRIDE_TIME_RANGE_S": "events",
    "ToeOffEstimator": "initial_conditions", "ToeOffEstimate": "initial_conditions", "ToeOffParams": "initial_conditions",
    "Prior": "initial_conditions", "fuse": "initial_conditions", "estimate_from_angles": "initial_conditions",
    "Stride": "strides", "StrideSummary": "strides", "Variability": "strides", "strides_from_events": "strides",
    "summarize": "strides",
    "detect_events": "recording", "estimate_initial_conditions": "recording", "RecordingEvents": "recording",
    "RecordingInitialConditions": "recording", "segment_kinematics": "recording",
    "keypoint_segment_kinematics": "recording", "measured_toe_offs": "recording",
    "KeypointSmoother": "keypoint_smoother", "KeypointSmootherParams": "keypoint_smoother", "SmoothedKeypoints": "keypoint_smoother",
    "KeypointEventDetector": "keypoint_events", "KeypointEventParams": "keypoint_events",
    "JointAngles": "joint_angles", "neutral_from_standing": "joint_angles",
    "KneeOffset": "knee_offset", "KneeOffsetParams": "knee_offset", "calibrate_recording_knees": "knee_offset",
    "PressureEventDetector": "pressure", "PressureEventParams": "pressure", "match_events": "pressure",
}

__all__ = ["FusionError", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'fusion' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
