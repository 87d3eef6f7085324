"""Shared last step of every IMU reader: raw arrays → an `ImuRecording` in SI on a uniform grid,
with side, segment and axis convention chosen (declared, inferred or detected) and reported."""
from __future__ import annotations

import numpy as np

from .errors import IngestError
from .records import ImuRecording
from .sensors import ACC_UNITS, GYRO_UNITS, SensorSpec, detect_long_axis, detect_ml_axis, infer_segment, infer_side
from .timebase import IMPOSSIBLE_ACC_M_S2, IMPOSSIBLE_GYRO_DEG_S, regularize


def _in_si(x, factor: float, owned: bool) -> np.ndarray:
    """x (n, 3) × factor as a new array; an owned float64 array (contiguous or a column view of the
    caller's own rows) scaled in place (x × 1 is x: untouched), the same numbers without a copy."""
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    if not owned:
        return x * factor
    if factor != 1.0:
        x *= factor
    return x


def build_imu(
    *,
    path: str,
    topic: str,
    frame_id: str | None,
    time_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    gyro_units: str,
    acc_units: str,
    spec: SensorSpec | None,
    time_source: str,
    rate_hz: float | None = None,
    units_source: str = "declared by the format",
    saturation: dict[str, float] | None = None,
    side: str | None = None,
    segment: str | None = None,
    channel_label: str | None = None,
    owned: bool = False,
) -> ImuRecording:
    """`gyro`/`acc` are (n, 3) in `gyro_units`/`acc_units`; `spec` the sensor-map entry (or None).
    `owned`: the caller hands over `gyro` and `acc` (float64 arrays or column views of its own
    rows, writable), so that they become the record's arrays without a copy, converted to SI in
    place (a long log: 48 bytes a sample)."""
    label = f"{path}: channel {channel_label or topic}"
    spec = spec or SensorSpec()
    gyro_units = spec.gyro_units or gyro_units
    acc_units = spec.acc_units or acc_units
    if spec.gyro_units or spec.acc_units:
        units_source = "declared in the sensor map"
    side = spec.side or side or (infer_side(frame_id, topic) if channel_label else infer_side(topic, frame_id))
    if side is None:
        raise IngestError(
            f"{label}: cannot tell which side this IMU is on (topic {topic!r}, frame_id {frame_id!r} name neither "
            f"left nor right); expected a sensor map entry, e.g. --sensor-map '{{\"{topic}\": {{\"side\": \"left\"}}}}'"
        )
    segment = spec.segment or segment or infer_segment(topic, frame_id) or "shank"
    gyro = _in_si(gyro, GYRO_UNITS[gyro_units], owned)
    acc = _in_si(acc, ACC_UNITS[acc_units], owned)
    sat = None
    if saturation:
        sat = {"gyro": saturation.get("gyro", 0.0) * GYRO_UNITS[gyro_units], "acc": saturation.get("acc", 0.0) * ACC_UNITS[acc_units]}
    limits = {"gyro": np.deg2rad(IMPOSSIBLE_GYRO_DEG_S), "acc": IMPOSSIBLE_ACC_M_S2}
    grid, res, rep = regularize(time_s, {"gyro": gyro, "acc": acc}, rate_hz=rate_hz, label=label, saturation=sat, limits=limits,
                                overwrite=owned)
    if grid.size < 2:
        raise IngestError(f"{label}: only {grid.size} usable sample(s); expected at least 2 to define a sampling rate")
    warnings = list(rep.warnings)
    # damage (issue 11 items 6-7): readings lost as impossible or non-finite; the rest is used
    damage = [w for w in rep.warnings if "physically impossible" in w or "non-finite" in w]
    ml_axis, ml_sign, axis_source = _sagittal_axis(spec, segment, res, label, warnings)
    long_axis, long_sign = _long_axis(spec, res["acc"], ml_axis)
    return ImuRecording(
        topic=topic,
        side=side,  # type: ignore[arg-type]
        segment=segment,  # type: ignore[arg-type]
        time_s=grid,
        gyro_rad_s=res["gyro"],
        acc_m_s2=res["acc"],
        ml_axis=int(ml_axis),
        ml_sign=float(ml_sign),
        long_axis=int(long_axis),
        long_sign=float(long_sign),
        frame_id=frame_id,
        source=path,
        warnings=warnings,
        time_source=time_source,
        axis_source=axis_source,
        input_units={"gyro": gyro_units, "acc": acc_units, "units_source": units_source},
        problems=dict(rep.problems, resampled=int(rep.resampled)),
        damage=damage,
        grid_rate_hz=float(rep.rate_hz) if np.isfinite(rep.rate_hz) else None,
    )


def _sagittal_axis(spec: SensorSpec, segment: str, res: dict, label: str, warnings: list[str]) -> tuple[int, float, str]:
    """The medio-lateral (sagittal rotation) gyro axis and its sign: declared in the sensor map
    (checked against the data, a warning where they differ) or detected from the largest rotation."""
    if spec.ml_axis is not None and spec.ml_sign is not None:
        ml_axis, ml_sign, axis_source = spec.ml_axis, spec.ml_sign, "declared"
        if segment in ("shank", "thigh") and res["gyro"].shape[0] >= 200:
            # the sagittal axis lies across the segment: rotation about the long axis (a turn's yaw
            # while the segment is upright, axial rotation) is left out of the comparison
            along = spec.long_axis if spec.long_axis is not None else detect_long_axis(res["acc"])[0]
            across = [a for a in range(3) if a != along]
            d_axis, d_sign = detect_ml_axis(res["gyro"][:, across[0]:across[1] + 1:across[1] - across[0]])  # a view, not a copy
            d_axis = across[min(d_axis, len(across) - 1)]
            if (d_axis, d_sign) != (ml_axis, ml_sign):
                warnings.append(
                    f"{label}: declared sagittal axis {'+' if ml_sign > 0 else '-'}gyro_{'xyz'[ml_axis]}, but the largest rotation "
                    f"in the data is about {'+' if d_sign > 0 else '-'}gyro_{'xyz'[d_axis]}; check the mounting (kept as declared)")
    else:
        d_axis, d_sign = detect_ml_axis(res["gyro"])
        ml_axis = spec.ml_axis if spec.ml_axis is not None else d_axis
        if spec.ml_axis is not None and spec.ml_axis != d_axis:
            d_sign = detect_ml_axis(res["gyro"][:, [spec.ml_axis] * 3])[1]
        ml_sign = spec.ml_sign if spec.ml_sign is not None else d_sign
        axis_source = "detected"
        if ml_sign < 0:
            warnings.append(f"{label}: medio-lateral axis {'xyz'[ml_axis]} reads negative for forward rotation (mirrored mounting); using {'+' if ml_sign > 0 else '-'}gyro_{'xyz'[ml_axis]}")
    return ml_axis, ml_sign, axis_source


def _long_axis(spec: SensorSpec, acc: np.ndarray, ml_axis: int) -> tuple[int, float]:
    """The segment's long axis and its sign: declared, or the axis gravity reads along (never the sagittal one)."""
    if spec.long_axis is not None and spec.long_sign is not None:
        long_axis, long_sign = spec.long_axis, spec.long_sign
    else:
        long_axis, long_sign = detect_long_axis(acc)
        if long_axis == ml_axis:  # the long axis must differ from the sagittal one: best of the other two
            m = np.array([np.nanmedian(acc[:, j]) for j in range(3)])
            others = [a for a in range(3) if a != ml_axis]
            long_axis = max(others, key=lambda a: abs(m[a]))
            long_sign = 1.0 if m[long_axis] >= 0 else -1.0
    return long_axis, long_sign
