"""Typed records that every reader in `ingest/` produces.

Everything is SI at this boundary: seconds, rad/s, m/s², metres. Sides are named ``"left"`` /
``"right"`` (the paper's side 1 / side 2). Angles are not measured here; `fusion/` derives them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Side = Literal["left", "right"]
Segment = Literal["shank", "thigh", "foot", "pelvis", "trunk"]
SIDE_NUMBER = {"left": 1, "right": 2}  # the paper's index i


@dataclass(frozen=True)
class SubjectInfo:
    """Who walked: the inputs Eqs. 1–2 need, all optional until the model is run."""

    subject_id: str | None = None
    sex: Literal["male", "female"] | None = None
    stature_m: float | None = None
    mass_kg: float | None = None


@dataclass(frozen=True)
class TimeOrigin:
    """The clock every ``time_s`` of a `Recording` is on, and where the recording starts on it.

    ``source``: ``"mcap_log_time"`` (seconds = MCAP log time / 1e9, usually Unix time; samples
    timed by header stamps are mapped onto it by the median log-minus-stamp offset, reported as
    ``header_offset_ns``), ``"table"`` (the table's own time column, as written), ``"keypoints"``
    (the keypoint file's frame times), ``"synthetic"`` (seconds from the synthetic walk's start).
    ``start_ns``: the recording's first instant on that clock, in integer nanoseconds; a time
    ``t_s`` is ``t_s - start_ns / 1e9`` seconds after the start.
    """

    source: str
    start_ns: int
    header_offset_ns: int | None = None
    detail: str = ""

    @property
    def start_s(self) -> float:
        return self.start_ns * 1e-9

    def to_dict(self) -> dict:
        d = {"source": self.source, "start_ns": int(self.start_ns), "start_s": self.start_s, "unit": "s",
             "t_s": {"mcap_log_time": "MCAP log time / 1e9",
                     "table": "the table's time column",
                     "keypoints": "the keypoint file's frame times",
                     "synthetic": "seconds from the synthetic walk's start"}.get(self.source, self.source)}
        if self.source == "mcap_log_time" and 0 < self.start_ns < 4_102_444_800 * 10**9:  # before 2100: a Unix time
            import datetime as _dt
            d["start_utc"] = _dt.datetime.fromtimestamp(self.start_ns // 10**9, _dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S") + \
                f".{self.start_ns % 10**9:09d}Z"
        if self.header_offset_ns is not None:
            d["header_offset_ns"] = int(self.header_offset_ns)
        if self.detail:
            d["detail"] = self.detail
        return d


@dataclass
class ImuRecording:
    """One IMU on one segment, on a uniform time grid after ingest's resampling.

    ``gyro_rad_s`` and ``acc_m_s2`` are (n, 3) in the sensor frame; ``ml_axis`` is the sensor axis
    (0, 1, 2) that is medio-lateral and ``ml_sign`` the sign that makes a positive reading mean the
    segment rotates forward (flexion of the shank: its distal end moving forward). ``warnings``
    records what ingest found and fixed (gaps, duplicates, saturation, unit assumptions).
    """

    topic: str
    side: Side
    segment: Segment
    time_s: np.ndarray
    gyro_rad_s: np.ndarray
    acc_m_s2: np.ndarray
    ml_axis: int = 2
    ml_sign: float = 1.0
    long_axis: int = 0
    long_sign: float = 1.0
    frame_id: str | None = None
    source: str | None = None
    warnings: list[str] = field(default_factory=list)
    # Added by issue 4 (all optional, defaults keep older call sites valid):
    time_source: str = "unknown"  # "header" (sensor stamp), "log" (MCAP log time), "table", "synthetic"
    axis_source: str = "default"  # how ml_axis/ml_sign were chosen: "declared", "detected", "default"
    input_units: dict[str, str] = field(default_factory=dict)  # e.g. {"gyro": "deg/s", "acc": "g"}
    problems: dict[str, int] = field(default_factory=dict)  # counts: gaps, duplicates, non_monotonic, saturated, ...
    # Added by issue 11: the rate ingest built the uniform grid at (exact; time_s on a Unix-time
    # clock only resolves 0.24 µs, so (n - 1) / duration is off in the 8th digit). None: from time_s.
    grid_rate_hz: float | None = None
    # Added by issue 11 item 7: readings lost to damage (physically impossible or non-finite
    # values, dropped and bridged); each line also appears in `warnings`. Empty when intact.
    damage: list[str] = field(default_factory=list)

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def rate_hz(self) -> float:
        if self.n_samples < 2:
            return float("nan")
        if self.grid_rate_hz is not None:
            return float(self.grid_rate_hz)
        return float((self.n_samples - 1) / (self.time_s[-1] - self.time_s[0]))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if self.n_samples else 0.0

    @property
    def sagittal_gyro_rad_s(self) -> np.ndarray:
        """Angular velocity about the medio-lateral axis, forward rotation positive."""
        return self.ml_sign * self.gyro_rad_s[:, self.ml_axis]


@dataclass
class KeypointTrack:
    """Sagittal-plane keypoints over time, in metres, x forward (walking direction), y up.

    ``xy_m`` is (n_frames, n_points, 2); ``confidence`` (n_frames, n_points) in [0, 1] (1 where the
    source has none); ``mask`` is True where a point is missing or below the confidence threshold
    (its coordinates are NaN there). ``names`` follow ``"<side>_<point>"`` with point in
    hip, knee, ankle, heel, toe (e.g. ``"right_knee"``).
    """

    time_s: np.ndarray
    names: list[str]
    xy_m: np.ndarray
    confidence: np.ndarray
    mask: np.ndarray
    source: str | None = None
    walking_direction: Literal["+x", "-x"] = "+x"
    scale_m_per_unit: float = 1.0
    warnings: list[str] = field(default_factory=list)

    def point(self, name: str) -> np.ndarray:
        """(n_frames, 2) track of one named point (NaN where masked)."""
        try:
            return self.xy_m[:, self.names.index(name), :]
        except ValueError:
            raise KeyError(f"keypoint {name!r} not in track (has {', '.join(self.names)})") from None


@dataclass
class Recording:
    """What one file holds: its IMUs and/or keypoints, the subject, and ingest's warnings."""

    path: str
    imus: list[ImuRecording] = field(default_factory=list)
    keypoints: KeypointTrack | None = None
    subject: SubjectInfo = field(default_factory=SubjectInfo)
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    # Added by issue 4: auxiliary time series that are not IMU data, name -> (time_s, values), e.g.
    # "right_toe_pressure", "right_heel_pressure" (raw counts) from the Marpino foot-pressure insoles.
    channels: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    # Added by issue 4: what part of the file could not be read (truncated tail, corrupt chunks
    # skipped on request); empty for an intact file. Each entry also appears in `warnings`.
    damage: list[str] = field(default_factory=list)
    # Added by issue 11: the clock of every time_s above (see TimeOrigin); readers set it, and
    # `origin()` derives one (the first sample's time, on the file's own clock) where they did not.
    time_origin: TimeOrigin | None = None

    def origin(self) -> TimeOrigin:
        """`time_origin`, or one derived from the first sample when the reader set none."""
        if self.time_origin is not None:
            return self.time_origin
        starts = [float(i.time_s[0]) for i in self.imus if i.n_samples]
        if self.keypoints is not None and self.keypoints.time_s.size:
            starts.append(float(self.keypoints.time_s[0]))
        source = "keypoints" if not self.imus and self.keypoints is not None else "table"
        return TimeOrigin(source, int(round(min(starts) * 1e9)) if starts else 0)

    def imu(self, side: Side, segment: Segment = "shank") -> ImuRecording | None:
        for rec in self.imus:
            if rec.side == side and rec.segment == segment:
                return rec
        return None
