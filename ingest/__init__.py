"""Readers that turn recordings (MCAP IMU logs, pose-estimator keypoints, marker files, video)
into typed, SI-unit records with named sides. Imports nothing from the other packages."""
from .errors import IngestError
from .records import ImuRecording, KeypointTrack, Recording, SubjectInfo

__all__ = ["IngestError", "ImuRecording", "KeypointTrack", "Recording", "SubjectInfo"]
