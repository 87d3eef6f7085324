"""A video Rerun can play: rerun-sdk 0.41 decodes AV1, H.264 and VP9 in MP4 (``rr.AssetVideo``);
anything else (OpenCV's default ``mp4v``, AVI, MOV, …) is transcoded to VP9 with OpenCV's ``vp09``
writer into a temporary MP4 kept for the life of the process."""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

from .errors import UsageError

_TEMP_DIRS: list[str] = []


def _cleanup() -> None:
    for d in _TEMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def rerun_can_play(path: str | os.PathLike) -> bool:
    import rerun as rr

    if Path(path).suffix.lower() not in (".mp4", ".m4v", ".mov"):
        return False
    try:
        rr.AssetVideo(path=str(path)).read_frame_timestamps_nanos()
    except Exception:  # noqa: BLE001 - rerun raises a plain error naming the codec
        return False
    return True


def transcode_vp9(path: str | os.PathLike, out: str | os.PathLike) -> int:
    """Every frame of `path` into a VP9 MP4 at `out` (same size and frame rate); returns the frame count."""
    from ingest.video import read_frames, video_info

    import cv2

    info = video_info(path)
    fps = info.fps if info.fps > 0 else 30.0
    w = cv2.VideoWriter(os.fspath(out), cv2.VideoWriter_fourcc(*"vp09"), fps, (info.width, info.height))
    if not w.isOpened():
        raise UsageError(f"{path}: Rerun cannot play this video's codec and OpenCV cannot write VP9 here "
                         "(convert it to an H.264, VP9 or AV1 MP4)")
    n = 0
    try:
        for _i, _t, frame in read_frames(path):
            w.write(frame)
            n += 1
    finally:
        w.release()
    return n


def playable_mp4(path: str | os.PathLike):
    """(an MP4 Rerun can play: `path` itself or a VP9 copy, `ingest.video.VideoInfo` of `path`)."""
    from ingest.errors import IngestError
    from ingest.video import video_info

    try:
        info = video_info(path)
    except IngestError as exc:
        raise UsageError(str(exc)) from None
    if rerun_can_play(path):
        return Path(path), info
    d = tempfile.mkdtemp(prefix="ppclmp-video-")
    _TEMP_DIRS.append(d)
    out = Path(d) / (Path(path).stem + ".vp9.mp4")
    transcode_vp9(path, out)
    return out, info
