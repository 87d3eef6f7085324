"""Optional: sagittal keypoints from a plain video with MediaPipe's pose landmarker, offline.

Only the legacy ``mediapipe.solutions.pose`` wheels (``mediapipe==0.10.14`` for Python 3.11) carry
the landmark model inside the package; newer wheels download it at run time, which cannot work
offline. Install the extra into the same environment, then run on a video::

    pip install -e '.[pose]'        # mediapipe 0.10.14 runs with numpy 2.4 and protobuf 4.25 (both pinned)
    python -m ingest.pose walk.mp4 walk_pose.json
    ppclmp inspect walk_pose.json --stature-m 1.75

This module needs only numpy, OpenCV (mediapipe brings ``opencv-contrib-python``) and mediapipe;
nothing here is imported unless called, and a missing mediapipe gives a one-line `IngestError`.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from .errors import IngestError
from .keypoints import MEDIAPIPE_33, to_sagittal, write_mediapipe_json
from .records import Recording
from .video import Calibration, read_frames, undistort_points, video_info


def _mediapipe_pose():
    try:
        import mediapipe as mp  # `mediapipe.solutions` is an attribute alias, not an importable module path
        return mp.solutions.pose
    except (ImportError, AttributeError):
        raise IngestError("pose extraction needs the optional extra: pip install 'ppclmp[pose]' (mediapipe==0.10.14, "
                          "Python 3.11, bundled model); or use ingest.video.track_colored_markers") from None


def extract_landmarks(path: str | os.PathLike, *, model_complexity: int = 1):
    """Run MediaPipe pose on every frame → ``(time_s (n,), pixels (n, 33, 2), visibility (n, 33), VideoInfo)``;
    frames without a detected person are NaN with visibility 0."""
    path = os.fspath(path)
    mp_pose = _mediapipe_pose()
    info = video_info(path)
    times, pts, conf = [], [], []
    with mp_pose.Pose(static_image_mode=False, model_complexity=model_complexity, enable_segmentation=False) as pose:
        for _i, t, frame in read_frames(path):
            res = pose.process(np.ascontiguousarray(frame[:, :, ::-1]))  # MediaPipe wants RGB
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
    return np.asarray(times), np.asarray(pts), np.asarray(conf), info


def extract_pose(path: str | os.PathLike, *, model_complexity: int = 1, calibration: Calibration | None = None,
                 stature_m: float | None = None, scale_m_per_unit: float | None = None, min_confidence: float = 0.5,
                 direction: str = "auto") -> Recording:
    """MediaPipe pose on a video → Recording with a sagittal KeypointTrack (33 landmarks reduced to
    hip/knee/ankle/heel/toe per side; visibility kept as confidence, low visibility masked)."""
    path = os.fspath(path)
    t, px, conf, _info = extract_landmarks(path, model_complexity=model_complexity)
    if calibration is not None:
        px = undistort_points(px, calibration)
    track = to_sagittal(t, MEDIAPIPE_33, px, conf, source=path, image_coords=True, stature_m=stature_m,
                        scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction)
    rec = Recording(path=path, keypoints=track, metadata={"format": "video_mediapipe_pose", "mediapipe_model_complexity": str(model_complexity)})
    rec.warnings.extend(track.warnings)
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ingest.pose", description="MediaPipe pose landmarks of a video -> JSON (readable by ppclmp)")
    ap.add_argument("video")
    ap.add_argument("output", help="landmarks JSON (format mediapipe_pose, see docs/ingest.md)")
    ap.add_argument("--model-complexity", type=int, default=1, choices=[0, 1, 2])
    a = ap.parse_args(argv)
    try:
        t, px, conf, info = extract_landmarks(a.video, model_complexity=a.model_complexity)
    except IngestError as exc:
        print(f"ingest.pose: error: {exc}", file=sys.stderr)
        return 2
    fps = info.fps if info.fps > 0 else 30.0
    write_mediapipe_json(a.output, px, conf, image_width=info.width, image_height=info.height, fps=fps)
    print(f"wrote {a.output}: {t.size} frames, {info.width}x{info.height}, {fps:.6g} fps")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
