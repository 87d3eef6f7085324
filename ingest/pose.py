"""Optional: sagittal keypoints from a plain video with MediaPipe's pose landmarker, offline.

Install with ``pip install 'ppclmp[pose]'`` (pins ``mediapipe==0.10.14``): only the legacy
``mediapipe.solutions.pose`` wheels carry the landmark model inside the package; newer wheels
download it at run time, which cannot work offline. Nothing here is imported unless called.
"""
from __future__ import annotations

import os

import numpy as np

from .errors import IngestError
from .keypoints import MEDIAPIPE_33, to_sagittal
from .records import Recording
from .video import Calibration, read_frames, undistort_points, video_info


def _mediapipe_pose():
    try:
        import mediapipe as mp  # noqa: F401
        from mediapipe.solutions import pose as mp_pose
    except ImportError:
        raise IngestError("pose extraction needs MediaPipe with its bundled model: pip install 'ppclmp[pose]' "
                          "(mediapipe==0.10.14, Python 3.11); or use ingest.video.track_colored_markers") from None
    return mp_pose


def extract_pose(path: str | os.PathLike, *, model_complexity: int = 1, calibration: Calibration | None = None,
                 stature_m: float | None = None, scale_m_per_unit: float | None = None, min_confidence: float = 0.5,
                 direction: str = "auto") -> Recording:
    """Run MediaPipe pose on every frame of a video → Recording with a sagittal KeypointTrack
    (33 landmarks reduced to hip/knee/ankle/heel/toe per side; visibility kept as confidence)."""
    path = os.fspath(path)
    mp_pose = _mediapipe_pose()
    info = video_info(path)
    times, pts, conf = [], [], []
    with mp_pose.Pose(static_image_mode=False, model_complexity=model_complexity, enable_segmentation=False) as pose:
        for _i, t, frame in read_frames(path):
            res = pose.process(np.ascontiguousarray(frame[:, :, ::-1]))
            p = np.full((33, 2), np.nan)
            c = np.zeros(33)
            if res.pose_landmarks is not None:
                for j, lm in enumerate(res.pose_landmarks.landmark):
                    p[j] = (lm.x * info.width, lm.y * info.height)
                    c[j] = lm.visibility
            times.append(t)
            pts.append(p)
            conf.append(c)
    if not times:
        raise IngestError(f"{path}: video has no readable frames")
    px = np.asarray(pts)
    if calibration is not None:
        px = undistort_points(px, calibration)
    track = to_sagittal(np.asarray(times), MEDIAPIPE_33, px, np.asarray(conf), source=path, image_coords=True,
                        stature_m=stature_m, scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction)
    rec = Recording(path=path, keypoints=track, metadata={"format": "video_mediapipe_pose", "mediapipe_model_complexity": str(model_complexity)})
    rec.warnings.extend(track.warnings)
    return rec
