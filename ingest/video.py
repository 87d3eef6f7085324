"""Video helpers on OpenCV (``opencv-python-headless``): frames for overlays, undistortion with a
given calibration, overlay drawing, and a coloured-marker tracker for users without a pose
estimator.

The tracker expects a side view (camera roughly perpendicular to the walking direction) of
stickers or balls of distinct colours on the near leg's hip (greater trochanter), knee (lateral
epicondyle), ankle (lateral malleolus), heel and toe (5th metatarsal head). Each frame is
converted to HSV; per marker the largest blob inside its colour range gives the centroid
(confidence = blob area / expected area, capped at 1; no blob → masked). Default colours
(`DEFAULT_MARKERS`): hip red, knee green, ankle blue, heel yellow, toe magenta.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import IngestError
from .keypoints import to_sagittal
from .records import Recording


def _cv2():
    import cv2

    return cv2


@dataclass
class VideoInfo:
    path: str
    fps: float
    n_frames: int
    width: int
    height: int


@dataclass
class Calibration:
    """Pinhole camera intrinsics in OpenCV's convention: ``camera_matrix`` (3×3, pixels) and
    ``dist_coeffs`` (k1, k2, p1, p2[, k3 ...])."""

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "Calibration":
        """``{"camera_matrix": [[fx,0,cx],[0,fy,cy],[0,0,1]], "dist_coeffs": [k1,k2,p1,p2,k3]}``
        (OpenCap's ``cameraIntrinsics`` keys ``intrinsicMat`` / ``distortion`` are accepted too)."""
        try:
            d = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise IngestError(f"{path}: cannot read calibration JSON ({exc})") from None
        K = d.get("camera_matrix", d.get("intrinsicMat"))
        D = d.get("dist_coeffs", d.get("distortion"))
        K = np.asarray(K, dtype=float) if K is not None else None
        if K is None or K.shape != (3, 3) or D is None:
            raise IngestError(f"{path}: calibration needs camera_matrix (3x3) and dist_coeffs")
        return cls(K, np.asarray(D, dtype=float).ravel())


def video_info(path: str | os.PathLike) -> VideoInfo:
    cv2 = _cv2()
    path = os.fspath(path)
    if not Path(path).is_file():
        raise IngestError(f"{path}: no such video file")
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            raise IngestError(f"{path}: OpenCV cannot open this video (unsupported codec or not a video)")
        return VideoInfo(path, float(cap.get(cv2.CAP_PROP_FPS) or 0.0), int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0),
                         int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    finally:
        cap.release()


def read_frames(path: str | os.PathLike, *, start: int = 0, stop: int | None = None, step: int = 1,
                calibration: Calibration | None = None):
    """Yield ``(index, time_s, frame)`` (BGR uint8) one at a time (a long video is never held in
    memory), optionally undistorted. ``time_s`` = index / fps."""
    cv2 = _cv2()
    info = video_info(path)
    fps = info.fps if info.fps > 0 else 30.0
    cap = cv2.VideoCapture(os.fspath(path))
    try:
        if start:
            cap.set(cv2.CAP_PROP_POS_FRAMES, start)
        i = start
        maps = None
        while stop is None or i < stop:
            ok, frame = cap.read()
            if not ok:
                break
            if (i - start) % step == 0:
                if calibration is not None:
                    if maps is None:
                        h, w = frame.shape[:2]
                        maps = cv2.initUndistortRectifyMap(calibration.camera_matrix, calibration.dist_coeffs, None,
                                                           calibration.camera_matrix, (w, h), cv2.CV_32FC1)
                    frame = cv2.remap(frame, maps[0], maps[1], cv2.INTER_LINEAR)
                yield i, i / fps, frame
            i += 1
    finally:
        cap.release()


def undistort(frame: np.ndarray, calibration: Calibration) -> np.ndarray:
    """Undistorted copy of one frame (same camera matrix, so pixel scale is kept)."""
    return _cv2().undistort(frame, calibration.camera_matrix, calibration.dist_coeffs)


def undistort_points(pixels_xy: np.ndarray, calibration: Calibration) -> np.ndarray:
    """Undistort pixel coordinates (..., 2) (NaN kept) into the same camera matrix's pixels."""
    cv2 = _cv2()
    p = np.asarray(pixels_xy, dtype=float)
    flat = p.reshape(-1, 2)
    out = np.full_like(flat, np.nan)
    ok = np.all(np.isfinite(flat), axis=1)
    if ok.any():
        u = cv2.undistortPoints(flat[ok].reshape(-1, 1, 2).astype(np.float64), calibration.camera_matrix, calibration.dist_coeffs,
                                P=calibration.camera_matrix)
        out[ok] = u.reshape(-1, 2)
    return out.reshape(p.shape)


def draw_overlay(frame: np.ndarray, points_px: dict[str, tuple[float, float]], *, color=(255, 255, 255), radius: int = 5,
                 chains=(("hip", "knee", "ankle", "heel", "toe", "ankle"),)) -> np.ndarray:
    """Copy of `frame` with keypoints (name → pixel x, y; NaN skipped) and the leg chain drawn."""
    cv2 = _cv2()
    out = frame.copy()
    for side in ("left", "right", ""):
        for chain in chains:
            pts = [points_px.get(f"{side}_{n}" if side else n) for n in chain]
            for a, b in zip(pts, pts[1:]):
                if a is not None and b is not None and np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
                    cv2.line(out, (int(round(a[0])), int(round(a[1]))), (int(round(b[0])), int(round(b[1]))), color, 2)
    for _name, p in points_px.items():
        if p is not None and np.all(np.isfinite(p)):
            cv2.circle(out, (int(round(p[0])), int(round(p[1]))), radius, color, -1)
    return out


# HSV ranges (OpenCV: H 0-179, S and V 0-255); red wraps around 0, so it has two ranges.
DEFAULT_MARKERS: dict[str, list[tuple[tuple[int, int, int], tuple[int, int, int]]]] = {
    "hip": [((0, 120, 80), (8, 255, 255)), ((172, 120, 80), (179, 255, 255))],  # red
    "knee": [((45, 120, 80), (75, 255, 255))],  # green
    "ankle": [((105, 120, 80), (130, 255, 255))],  # blue
    "heel": [((22, 120, 80), (35, 255, 255))],  # yellow
    "toe": [((140, 120, 80), (165, 255, 255))],  # magenta
}
# BGR colours that fall inside those ranges (for rendering test videos)
MARKER_BGR = {"hip": (0, 0, 255), "knee": (0, 255, 0), "ankle": (255, 0, 0), "heel": (0, 255, 255), "toe": (255, 0, 255)}


def find_markers(frame: np.ndarray, markers=DEFAULT_MARKERS, *, min_area_px: float = 8.0, expected_area_px: float = 60.0):
    """{point: (x, y, confidence)} for one BGR frame (x, y NaN and confidence 0 where not found)."""
    cv2 = _cv2()
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    out = {}
    for name, ranges in markers.items():
        mask = None
        for lo, hi in ranges:
            m = cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
            mask = m if mask is None else cv2.bitwise_or(mask, m)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            out[name] = (np.nan, np.nan, 0.0)
            continue
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = float(stats[k, cv2.CC_STAT_AREA])
        if area < min_area_px:
            out[name] = (np.nan, np.nan, 0.0)
            continue
        # intensity-weighted centroid of the blob is its moment centroid on the binary mask
        cx, cy = cents[k]
        out[name] = (float(cx), float(cy), min(1.0, area / expected_area_px))
    return out


def track_colored_markers(
    path: str | os.PathLike,
    *,
    side: str = "right",
    markers=DEFAULT_MARKERS,
    calibration: Calibration | None = None,
    stature_m: float | None = None,
    scale_m_per_unit: float | None = None,
    min_confidence: float = 0.3,
    min_area_px: float = 8.0,
    expected_area_px: float = 60.0,
    direction: str = "auto",
) -> Recording:
    """Track coloured markers through a video → Recording with a sagittal KeypointTrack named
    ``<side>_<point>``. Pixel centroids are undistorted with `calibration` when given, then scaled
    (``scale_m_per_unit`` metres per pixel, or from ``stature_m``) and oriented (walking direction)
    by `ingest.keypoints.to_sagittal`."""
    path = os.fspath(path)
    if side not in ("left", "right"):
        raise IngestError(f"{path}: side {side!r} (expected 'left' or 'right': the leg facing the camera)")
    names = list(markers)
    times, rows = [], []
    for _i, t, frame in read_frames(path):
        found = find_markers(frame, markers, min_area_px=min_area_px, expected_area_px=expected_area_px)
        times.append(t)
        rows.append([found[n] for n in names])
    if not rows:
        raise IngestError(f"{path}: video has no readable frames")
    arr = np.asarray(rows, dtype=float)  # (n, k, 3)
    px, conf = arr[..., :2], arr[..., 2]
    if calibration is not None:
        px = undistort_points(px, calibration)
    track = to_sagittal(np.asarray(times), [f"{side}_{n}" for n in names], px, conf, source=path, image_coords=True,
                        stature_m=stature_m, scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction)
    rec = Recording(path=path, keypoints=track, metadata={"format": "video_colored_markers", "markers": ", ".join(names)})
    rec.warnings.extend(track.warnings)
    return rec
