"""`open_recording`: one entry point for every recording format, chosen by content first and
extension second."""
from __future__ import annotations

import os
from pathlib import Path

from .errors import IngestError
from .records import Recording
from .subject import apply_overrides

MCAP_MAGIC = b"\x89MCAP0\r\n"
VIDEO_EXTENSIONS = {".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm"}


def detect_format(path: str | os.PathLike) -> str:
    """One of ``mcap``, ``mcap_dir``, ``marpino_csv``, ``imu_csv``, ``dlc_csv``, ``trc``,
    ``openpose_dir``, ``keypoint_json``, ``video``; IngestError when nothing fits."""
    path = os.fspath(path)
    p = Path(path)
    if p.is_dir():
        if any(p.glob("*.mcap")):
            return "mcap_dir"
        if any(p.glob("*_keypoints.json")) or any(p.glob("*.json")):
            return "openpose_dir"
        raise IngestError(f"{path}: directory holds neither .mcap files (a rosbag2 folder) nor OpenPose *_keypoints.json frames")
    if not p.exists():
        raise IngestError(f"{path}: no such file")
    try:
        with open(p, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise IngestError(f"{path}: cannot open ({exc.strerror})") from None
    ext = p.suffix.lower()
    if head.startswith(MCAP_MAGIC) or ext == ".mcap":
        return "mcap"
    if ext in VIDEO_EXTENSIONS:
        return "video"
    if not head:
        raise IngestError(f"{path}: empty file (0 bytes); expected a recording (MCAP, CSV, TRC or keypoint JSON)")
    text = head.decode("utf-8", "replace")
    if ext == ".trc" or text.startswith("PathFileType"):
        return "trc"
    if ext == ".json" or text.lstrip().startswith(("{", "[")):
        return "keypoint_json"
    first = text.splitlines()[0] if text.splitlines() else ""
    if "Time_2" in first and "Gyro_read_z_2" in first:
        return "marpino_csv"
    if first.lower().startswith("scorer"):
        return "dlc_csv"
    if ext == ".csv" or "," in first:
        return "imu_csv"
    raise IngestError(f"{path}: unrecognised recording format (extension {ext or 'none'!r}, starts with {head[:16]!r}); "
                      f"expected .mcap, .csv (IMU table or DeepLabCut), .trc, keypoint .json or an OpenPose folder")


def open_recording(
    path: str | os.PathLike,
    *,
    sensor_map=None,
    subject_overrides=None,
    time_source: str = "auto",
    recover: bool = False,
    rate_hz: float | None = None,
    **keypoint_options,
) -> Recording:
    """Read any supported recording into a `Recording` (IMUs on uniform grids in SI units and/or a
    sagittal `KeypointTrack`), with subject metadata and warnings.

    `sensor_map`: dict or JSON file (see `ingest.sensors`); `subject_overrides`: dict or
    SubjectInfo with fields to replace; `time_source`: "auto" / "header" / "log" (MCAP only);
    `recover`: skip corrupt MCAP chunks instead of raising; `rate_hz`: force the output rate.
    Keypoint formats accept `keypoint_options` (e.g. ``stature_m``, ``scale_m_per_unit``,
    ``min_confidence``, ``fps``) — see `ingest.keypoints`."""
    rec = _open(os.fspath(path), sensor_map=sensor_map, subject_overrides=subject_overrides, time_source=time_source,
                recover=recover, rate_hz=rate_hz, **keypoint_options)
    for imu in rec.imus:  # per-sensor damage (impossible / non-finite readings) is the recording's damage too
        rec.damage += [d for d in imu.damage if d not in rec.damage]
    return rec


def _open(path, *, sensor_map, subject_overrides, time_source, recover, rate_hz, **keypoint_options) -> Recording:
    fmt = detect_format(path)
    if fmt in ("mcap", "mcap_dir"):
        from .mcap_read import read_mcap

        return read_mcap(path, sensor_map=sensor_map, subject_overrides=subject_overrides, time_source=time_source,
                         recover=recover, rate_hz=rate_hz)
    if fmt == "marpino_csv":
        from .table import read_marpino_csv

        return read_marpino_csv(path, sensor_map=sensor_map, subject_overrides=subject_overrides, rate_hz=rate_hz)
    if fmt == "imu_csv":
        from .table import read_imu_csv

        return read_imu_csv(path, sensor_map=sensor_map, subject_overrides=subject_overrides, rate_hz=rate_hz)
    if fmt == "video":
        raise IngestError(f"{path}: a video is not a recording of keypoints; extract them first with "
                          f"ingest.video.track_colored_markers (markers on the leg) or ingest.pose.extract_pose (pip install ppclmp[pose])")
    from . import keypoints as kp

    if fmt != "trc" and "stature_m" not in keypoint_options:  # scale pixel keypoints from a given stature
        st = subject_overrides.get("stature_m") if isinstance(subject_overrides, dict) else getattr(subject_overrides, "stature_m", None)
        if st is not None:
            keypoint_options["stature_m"] = float(st)

    readers = {"trc": kp.read_trc, "dlc_csv": kp.read_dlc_csv, "openpose_dir": kp.read_openpose, "keypoint_json": kp.read_keypoint_json}
    rec = readers[fmt](path, **keypoint_options)
    rec.subject = apply_overrides(rec.subject, subject_overrides)
    return rec
