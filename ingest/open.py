"""`open_recording`: one entry point for every recording format, chosen by content first and
extension second."""
from __future__ import annotations

import dataclasses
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
    _release_freed_memory()  # the decode's message buffers, freed but still resident in the C heap
    return rec


def iter_imu_recordings(path: str | os.PathLike, *, sensors=None, **options):
    """`open_recording(path, **options)` one IMU at a time: yields Recordings with its metadata,
    subject, time origin, damage and channels and one of its IMUs each (``imus == [imu]``, in its
    order; `sensors`: only these indices). An MCAP is decoded once per IMU, keeping that sensor's
    samples and only one value a message of the others (their latency, for the shared time base),
    so a long log holds one sensor at a time; each IMU is bit for bit `open_recording`'s. Other
    formats are read once and split. ``warnings`` holds the recording's and that IMU's own."""
    path = os.fspath(path)
    if detect_format(path) not in ("mcap", "mcap_dir"):
        rec = open_recording(path, **options)
        for i, imu in enumerate(rec.imus):
            if sensors is None or i in sensors:
                yield dataclasses.replace(rec, imus=[imu])
        return
    from .mcap_read import _read_mcap

    opts = {"sensor_map": None, "subject_overrides": None, "time_source": "auto", "recover": False, "rate_hz": None}
    unknown = set(options) - set(opts)
    if unknown:
        raise IngestError(f"{path}: iter_imu_recordings: options {sorted(unknown)} do not apply to an MCAP")
    opts.update(options)
    todo = None if sensors is None else [int(i) for i in sensors]
    stamp = _file_stamp(path)
    i, n, counts = 0, 1, _COUNTS.get(stamp)
    while (i < n) if todo is None else (i < len(todo)):
        k = i if todo is None else todo[i]
        rec, counts = _read_mcap(path, sensors=[k], reserve={k: counts[k]} if counts and k < len(counts) else None, **opts)
        n = len(counts)
        _COUNTS.clear()  # the last file's only: a hint for the next pass (a wrong one costs nothing but memory)
        _COUNTS[stamp] = counts
        rec.damage += [d for d in rec.imus[0].damage if d not in rec.damage]
        _release_freed_memory()  # the decode's message buffers
        yield rec
        del rec  # before the next pass: one sensor in memory at a time
        _release_freed_memory()
        i += 1


_COUNTS: dict = {}
"""Messages per IMU of the file last streamed, by `_file_stamp`: later passes allocate each sensor's
buffer whole (`ingest.mcap_read._Samples.reserve`)."""


def _file_stamp(path: str):
    try:
        st = os.stat(path)
        return (os.path.realpath(path), st.st_size, st.st_mtime_ns)
    except OSError:
        return None


def _release_freed_memory() -> None:
    """Give the C heap's free pages back to the system (glibc ``malloc_trim``; elsewhere nothing):
    what the last sensor's arrays and their temporaries left free, before the next pass decodes
    another sensor (glibc keeps freed blocks below its adaptive mmap threshold, up to 32 MB, in the heap,
    and a long log's blocks are that size)."""
    global _TRIM
    if _TRIM is None:
        try:
            import ctypes

            _TRIM = ctypes.CDLL("libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _TRIM = False
    if _TRIM:
        _TRIM(0)


_TRIM = None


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
