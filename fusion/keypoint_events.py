"""Gait events from heel and toe keypoints (Zeni et al. 2008, coordinate-based): heel strike at
the forward-most heel position relative to the pelvis (mid-point of the hips), toe-off at the
rear-most toe position. Works on the smoothed track; extrema closer than ``min_step_ms`` to a
stronger one of the same kind, or less prominent than ``min_prominence_m``, are ignored; an event
inside a filled (masked-in-input) stretch is flagged invalid."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from ingest.records import KeypointTrack

from ._params import ParamsMixin
from .errors import FusionError
from .events import DetectedEvent, _parabolic
from .keypoint_smoother import KeypointSmoother, KeypointSmootherParams, SmoothedKeypoints


@dataclass(frozen=True)
class KeypointEventParams(ParamsMixin):
    min_step_ms: float = 500.0
    min_prominence_m: float = 0.1


class KeypointEventDetector:
    """``detect(track_or_smoothed)`` sets ``events_`` (list of DetectedEvent)."""

    def __init__(self, params: KeypointEventParams | None = None, smoother: KeypointSmootherParams | None = None):
        self.params = params or KeypointEventParams()
        self.smoother = smoother

    def detect(self, track: KeypointTrack | SmoothedKeypoints) -> "KeypointEventDetector":
        kp = track if isinstance(track, SmoothedKeypoints) else KeypointSmoother(self.smoother).fit(track).result_
        sign = -1.0 if kp.walking_direction == "-x" else 1.0
        hips = [n for n in ("left_hip", "right_hip") if n in kp.names]
        if not hips:
            raise FusionError(f"keypoint events: track has no hip keypoint (has {', '.join(kp.names)}); expected left_hip/right_hip")
        pelvis_x = np.nanmean(np.stack([kp.point(h)[:, 0] for h in hips]), axis=0)
        t = kp.time_s
        dt = float(np.median(np.diff(t)))
        dist = max(1, int(self.params.min_step_ms / 1000 / dt))
        self.events_: list[DetectedEvent] = []
        for side in ("left", "right"):
            for name, point, s in (("heel_strike", f"{side}_heel", 1.0), ("toe_off", f"{side}_toe", -1.0)):
                if point not in kp.names:
                    continue
                rel = s * sign * (kp.point(point)[:, 0] - pelvis_x)
                ok = np.isfinite(rel)
                if ok.sum() < 4:
                    continue
                sig = np.where(ok, rel, np.nanmin(rel))
                peaks, _ = find_peaks(sig, distance=dist, prominence=self.params.min_prominence_m)
                filled = kp.filled[:, kp.names.index(point)]
                for k in peaks:
                    if not ok[max(0, k - 1):k + 2].all():
                        continue
                    ts = float(t[k] + _parabolic(sig, k) * dt)
                    valid = not filled[max(0, k - 1):k + 2].any()
                    self.events_.append(DetectedEvent(side, name, ts, valid, "" if valid else "keypoint_gap", source="keypoints"))
        self.events_.sort(key=lambda e: e.t_s)
        return self
