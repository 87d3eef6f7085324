"""Readers that turn recordings (MCAP IMU logs, pose-estimator keypoints, marker files, video)
into typed, SI-unit records with named sides, and writers for round trips. Imports nothing from
the other packages.

Entry point: `open_recording(path)`; see docs/ingest.md for formats, sensor maps and units. Every
public name is importable from `ingest` itself; the readers and writers load on first use, so
``import ingest`` stays light."""
from __future__ import annotations

import importlib

from .errors import IngestError
from .open import detect_format, iter_imu_recordings, open_recording
from .records import ImuRecording, KeypointTrack, Recording, SubjectInfo, TimeOrigin

_LAZY = {
    "read_mcap": "mcap_read", "scan_mcap": "mcap_read", "iter_imu_messages": "mcap_read", "iter_decoded": "mcap_read",
    "write_imu_mcap": "mcap_write",
    "read_imu_csv": "table", "write_imu_csv": "table", "read_marpino_csv": "table",
    "read_trc": "keypoints", "write_trc": "keypoints", "read_openpose": "keypoints", "read_keypoint_json": "keypoints",
    "read_dlc_csv": "keypoints", "to_sagittal": "keypoints",
    "SensorSpec": "sensors", "load_sensor_map": "sensors",
    "regularize": "timebase",
    "synthesize_walk": "synthetic", "synthesize_keypoints": "synthetic", "SyntheticWalk": "synthetic",
    "track_colored_markers": "video", "video_info": "video",
}

__all__ = ["IngestError", "ImuRecording", "KeypointTrack", "Recording", "SubjectInfo", "TimeOrigin", "open_recording", "iter_imu_recordings", "detect_format",
           *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ingest' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
