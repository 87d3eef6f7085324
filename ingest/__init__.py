"""Readers that turn recordings (MCAP IMU logs, pose-estimator keypoints, marker files, video)
into typed, SI-unit records with named sides. Imports nothing from the other packages.

Entry point: `open_recording(path)`; see docs/ingest.md for formats, sensor maps and units."""
from .errors import IngestError
from .open import detect_format, open_recording
from .records import ImuRecording, KeypointTrack, Recording, SubjectInfo, TimeOrigin

__all__ = ["IngestError", "ImuRecording", "KeypointTrack", "Recording", "SubjectInfo", "TimeOrigin", "open_recording", "detect_format"]
