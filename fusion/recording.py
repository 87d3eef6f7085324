"""Events and strides of a whole `Recording`: every shank IMU (shank gyro detector) or, when the
recording has no shank IMU, its keypoints (heel/toe kinematics)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ingest.records import Recording

from .errors import FusionError
from .events import GaitEvent, GyroEventDetector, GyroEventParams
from .strides import Stride, StrideSummary, strides_from_events, summarize


@dataclass
class RecordingEvents:
    path: str
    source: str  # "shank_gyro" | "keypoints"
    events: list[GaitEvent]
    strides: list[Stride]
    summaries: dict[str, StrideSummary]
    params: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return _clean({"recording": self.path, "source": self.source,
                       "events": [e.to_dict() for e in self.events],
                       "strides": [s.to_dict() for s in self.strides],
                       "summary": {side: s.to_dict() for side, s in self.summaries.items()},
                       "params": self.params})


def _clean(obj):
    """NaN/inf → None so the result is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def detect_events(rec: Recording, params: GyroEventParams | None = None) -> RecordingEvents:
    params = params or GyroEventParams()
    shanks = [imu for imu in rec.imus if imu.segment == "shank"]
    events: list[GaitEvent] = []
    if shanks:
        source = "shank_gyro"
        for imu in shanks:
            events += GyroEventDetector(params).detect(imu).events_.events
        used = {"gyro_events": params.to_dict()}
    elif rec.keypoints is not None:
        from .keypoint_events import KeypointEventDetector

        det = KeypointEventDetector().detect(rec.keypoints)
        events = det.events_
        source = "keypoints"
        used = {"keypoint_events": det.params.to_dict()}
    else:
        segs = ", ".join(f"{i.side} {i.segment}" for i in rec.imus) or "none"
        raise FusionError(f"{rec.path}: no shank IMU and no keypoints to detect gait events from (IMUs: {segs}); "
                          "expected a left and/or right shank IMU, or a keypoint track with heel and toe points")
    events.sort(key=lambda e: e.t_s)
    strides, summaries = [], {}
    for side in ("left", "right"):
        if any(e.side == side for e in events):
            s = strides_from_events(events, side, params.stride_time_range_s)
            strides += s
            summaries[side] = summarize(s, side)
    strides.sort(key=lambda s: s.start_s)
    return RecordingEvents(path=rec.path, source=source, events=events, strides=strides, summaries=summaries, params=used)
