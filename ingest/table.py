"""Table (CSV) IMU recordings: the Marpino walking data set's raw-integer sheets, and the project's
own self-describing IMU CSV (read and write).

Project IMU CSV (``ppclmp-imu-csv``): optional ``# key: value`` comment lines first (subject
metadata: ``subject_id``, ``sex``, ``stature_m``, ``mass_kg``; anything else goes to
``Recording.metadata``), then a header row with ``time_s`` and, per sensor,
``<side>_<segment>_<gyro|acc>_<x|y|z>_<unit>`` with unit ``rad_s`` / ``deg_s`` for gyro and
``m_s2`` / ``g`` for acc, e.g. ``left_shank_gyro_z_deg_s``. Any other numeric column becomes an
auxiliary channel in ``Recording.channels``.
"""
from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from .build import build_imu
from .errors import IngestError
from .records import Recording, TimeOrigin
from .sensors import SensorSpec, load_sensor_map, lookup
from .subject import apply_overrides, subject_from_metadata, subject_to_metadata
from .timebase import regularize

MARPINO_SENSORS = {
    # suffix: (side, segment, declared ml axis/sign or None to detect)
    1: ("right", "foot", None),
    2: ("right", "shank", (2, 1.0)),
    3: ("right", "thigh", (2, 1.0)),
    4: ("left", "thigh", (2, -1.0)),
    5: ("left", "shank", (2, -1.0)),
    6: ("left", "foot", None),
}
MARPINO_ACC_PER_RAW = 9.81 / 10000.0  # README: acc [m/s²] = raw / 10000 × 9.81
MARPINO_GYRO_DEG_PER_RAW = 1.0 / 100.0  # README: gyro [deg/s] = raw / 100
MARPINO_RATE_HZ = 100.0

_COL = re.compile(r"^(left|right)_(shank|thigh|foot|pelvis|trunk)_(gyro|acc)_([xyz])_(rad_s|deg_s|m_s2|g)$")
_UNIT = {"rad_s": "rad/s", "deg_s": "deg/s", "m_s2": "m/s2", "g": "g"}


def _read_csv_table(path: str) -> tuple[list[str], np.ndarray, dict[str, str]]:
    """(column names, float array, '# key: value' comments) of a comma-separated table."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise IngestError(f"{path}: not a text CSV file (bytes that are not UTF-8); expected a comma-separated table") from None
    comments: dict[str, str] = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        line = lines[i].lstrip("#").strip()
        if ":" in line:
            k, v = line.split(":", 1)
            comments[k.strip()] = v.strip()
        i += 1
    if i >= len(lines):
        raise IngestError(f"{path}: empty CSV (no header row); expected a header such as 'time_s,left_shank_gyro_z_rad_s,...'")
    names = [c.strip() for c in lines[i].split(",")]
    body = "\n".join(lines[i + 1 :])
    if not body.strip():
        raise IngestError(f"{path}: CSV has a header but no data rows")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2)
    except ValueError as exc:
        why = str(exc).splitlines()[-1].strip()
        if "''" not in why:  # anything but an empty cell (a missing value) is malformed
            raise IngestError(f"{path}: malformed CSV ({why}); expected {len(names)} numeric columns per row") from None
        try:  # empty cells become NaN: dropped and counted as non-finite samples by the timebase
            data = np.genfromtxt(io.StringIO(body), delimiter=",", dtype=float, invalid_raise=True)
        except ValueError as exc2:
            raise IngestError(f"{path}: malformed CSV row ({str(exc2).splitlines()[-1].strip()}); expected {len(names)} numeric columns per row") from None
    data = np.atleast_2d(data)
    if data.shape[1] != len(names):
        raise IngestError(f"{path}: rows have {data.shape[1]} columns but the header names {len(names)}")
    return names, data, comments


def is_marpino_header(names: list[str]) -> bool:
    return "Time_2" in names and "Gyro_read_z_2" in names


def read_marpino_csv(path: str | os.PathLike, *, sensor_map=None, subject_overrides=None, rate_hz: float | None = None) -> Recording:
    """Read one Marpino walking-data-set CSV (``Time_k``, ``Acc_read_*_k``, ``Gyro_read_*_k``,
    ``Ext*``): six IMUs (right/left foot, shank, thigh) and the two foot-pressure insoles.

    Raw integers are converted with the data set's factors (acc raw/10000·9.81 m/s², gyro
    raw/100 deg/s → rad/s). The sagittal axis of shank and thigh sensors is gyro z, positive forward
    on the right, mirrored (``ml_sign = -1``) on the left, and the long axis x, pointing up (both
    declared, as the README says). LongDistance_7 is no exception: its subject sits at the start
    and the end (thighs horizontal: gravity on the thigh sensors' y), and walks with the thighs'
    x vertical (median acc x 9.1–9.5 m/s²). Each sensor is
    named ``/imu/<side>_<segment>`` (frame_id ``sensor_<k>``, the data set's sensor number) and
    resampled onto a 100 Hz grid on the shared clock (time 0 = the earliest stamp in the file).
    Foot pressures go to ``Recording.channels`` as ``right_toe_pressure``, ``right_heel_pressure``,
    ``left_toe_pressure``, ``left_heel_pressure`` (raw ADC counts, higher = more load).
    """
    path = os.fspath(path)
    rate = float(rate_hz) if rate_hz else MARPINO_RATE_HZ
    names, data, _ = _read_csv_table(path)
    if not is_marpino_header(names):
        raise IngestError(f"{path}: not a Marpino walking-data-set table (expected columns Time_2, Gyro_read_z_2, ...)")
    col = {n: data[:, j] for j, n in enumerate(names)}
    smap = load_sensor_map(sensor_map)
    time_cols = [n for n in names if n.startswith("Time_") or n.startswith("Ext_time_")]
    t0 = min(float(np.nanmin(col[n][:3])) for n in time_cols)  # shared device clock, ms
    rec = Recording(path=path)
    rec.time_origin = TimeOrigin("table", 0, detail=f"Marpino device clock: t_s = (Time_k - {t0:g}) / 1000, its first stamp {t0:g} ms as 0")
    rec.metadata.update({"format": "marpino_csv", "source": "Marpino/Walking-dataset (raw integers, 100 Hz)"})
    for k, (side, segment, axes) in MARPINO_SENSORS.items():
        req = [f"Time_{k}"] + [f"{q}_read_{a}_{k}" for q in ("Acc", "Gyro") for a in "xyz"]
        if not all(r in col for r in req):
            continue
        topic = f"/imu/{side}_{segment}"
        spec = lookup(smap, topic, f"sensor_{k}") or SensorSpec()
        declared = SensorSpec(side=side, segment=segment)
        if axes is not None:
            declared.ml_axis, declared.ml_sign = axes
            # README: x is the segment long axis, pointing up. Declared, not detected from gravity:
            # a subject who sits (LongDistance_7 starts and ends seated) holds the thighs horizontal,
            # so the axis nearest ±g over the recording would be the thigh's antero-posterior y
            declared.long_axis, declared.long_sign = 0, 1.0
        for f in SensorSpec.__dataclass_fields__:  # user's map wins over the data set's defaults
            if getattr(spec, f) is not None:
                setattr(declared, f, getattr(spec, f))
        t = (col[f"Time_{k}"] - t0) / 1000.0
        gyro = np.column_stack([col[f"Gyro_read_{a}_{k}"] for a in "xyz"]) * MARPINO_GYRO_DEG_PER_RAW
        acc = np.column_stack([col[f"Acc_read_{a}_{k}"] for a in "xyz"]) * MARPINO_ACC_PER_RAW
        imu = build_imu(
            path=path, topic=topic, frame_id=f"sensor_{k}", time_s=t, gyro=gyro, acc=acc,
            gyro_units="deg/s", acc_units="m/s2", spec=declared, time_source="table",
            rate_hz=rate, units_source="Marpino README factors (gyro raw/100 deg/s, acc raw/10000*9.81 m/s2)",
        )
        imu.input_units = {"gyro": "raw/100 deg/s", "acc": "raw/10000 g (g = 9.81 m/s2)", "units_source": "Marpino README"}
        rec.imus.append(imu)
        rec.warnings.extend(imu.warnings)
    for k, side in ((1, "right"), (6, "left")):
        tc, toe, heel = f"Ext_time_{k}", f"Ext1_{k}", f"Ext2_{k}"
        if all(c in col for c in (tc, toe, heel)):
            grid, res, rep = regularize((col[tc] - t0) / 1000.0, {"toe": col[toe], "heel": col[heel]},
                                        rate_hz=rate, label=f"{path}: channel {side}_foot_pressure")
            rec.channels[f"{side}_toe_pressure"] = (grid, res["toe"])
            rec.channels[f"{side}_heel_pressure"] = (grid, res["heel"])
            rec.warnings.extend(rep.warnings)
    if not rec.imus:
        raise IngestError(f"{path}: Marpino table has no complete sensor (expected Time_k, Acc_read_[xyz]_k, Gyro_read_[xyz]_k for k in 1..6)")
    rec.subject = apply_overrides(rec.subject, subject_overrides)
    return rec


def read_imu_csv(path: str | os.PathLike, *, sensor_map=None, subject_overrides=None, rate_hz: float | None = None) -> Recording:
    """Read the project's IMU CSV (see the module docstring for the format)."""
    path = os.fspath(path)
    names, data, comments = _read_csv_table(path)
    if "time_s" not in names:
        raise IngestError(f"{path}: no 'time_s' column (has {', '.join(names[:8])}{'...' if len(names) > 8 else ''}); expected the ppclmp IMU CSV format, see docs/ingest.md")
    t = data[:, names.index("time_s")]
    sensors: dict[tuple[str, str], dict] = {}
    aux = []
    for j, n in enumerate(names):
        m = _COL.match(n)
        if m:
            side, seg, q, ax, unit = m.groups()
            s = sensors.setdefault((side, seg), {"gyro": {}, "acc": {}, "gyro_units": None, "acc_units": None})
            if q == "gyro" and unit not in ("rad_s", "deg_s") or q == "acc" and unit not in ("m_s2", "g"):
                raise IngestError(f"{path}: column {n!r}: unit {unit!r} does not fit {q} (expected {'rad_s/deg_s' if q == 'gyro' else 'm_s2/g'})")
            if s[f"{q}_units"] not in (None, _UNIT[unit]):
                raise IngestError(f"{path}: columns of {side}_{seg}_{q} mix units")
            s[f"{q}_units"] = _UNIT[unit]
            s[q]["xyz".index(ax)] = data[:, j]
        elif n != "time_s":
            aux.append(j)
    if not sensors:
        raise IngestError(f"{path}: no IMU columns found; expected columns like 'left_shank_gyro_z_rad_s' and 'left_shank_acc_x_m_s2'")
    smap = load_sensor_map(sensor_map)
    md = dict(comments)
    rec = Recording(path=path, metadata={k: v for k, v in md.items()})
    rec.metadata["format"] = "ppclmp_imu_csv"
    for (side, seg), s in sensors.items():
        topic = f"{side}_{seg}"
        for q in ("gyro", "acc"):
            if sorted(s[q]) != [0, 1, 2]:
                raise IngestError(f"{path}: sensor {topic}: {q} needs x, y and z columns (found {''.join('xyz'[i] for i in sorted(s[q])) or 'none'})")
        spec = lookup(smap, topic) or SensorSpec()
        declared = {}
        for key in ("ml_axis", "ml_sign", "long_axis", "long_sign"):
            mk = f"{topic}.{key}"
            if getattr(spec, key) is None and mk in md:
                try:
                    declared[key] = int(float(md[mk])) if key.endswith("axis") else float(md[mk])
                except ValueError:
                    raise IngestError(f"{path}: header line '# {mk}: {md[mk]}' is not a number (expected an axis 0-2 or a sign ±1)") from None
        if declared:
            checked = load_sensor_map({topic: declared}, f"{path}: header lines")[topic]
            for key, v in declared.items():
                setattr(spec, key, getattr(checked, key))
        imu = build_imu(
            path=path, topic=topic, frame_id=topic, time_s=t,
            gyro=np.column_stack([s["gyro"][i] for i in range(3)]), acc=np.column_stack([s["acc"][i] for i in range(3)]),
            gyro_units=s["gyro_units"], acc_units=s["acc_units"], spec=spec, time_source="table", rate_hz=rate_hz,
            units_source="column names", side=side, segment=seg,
        )
        rec.imus.append(imu)
        rec.warnings.extend(imu.warnings)
    for j in aux:
        rec.channels[names[j]] = (t.copy(), data[:, j].copy())
    rec.subject = apply_overrides(subject_from_metadata(md, path), subject_overrides)
    return rec


def write_imu_csv(path: str | os.PathLike, rec: Recording, *, metadata: dict[str, str] | None = None) -> None:
    """Write `rec`'s IMUs (which must share one time grid) in the project's IMU CSV format, SI units.

    Axis conventions are written as ``<side>_<segment>.ml_axis`` etc. comment lines, so a read back
    reproduces them."""
    if not rec.imus:
        raise IngestError(f"{path}: nothing to write (recording has no IMU)")
    t = rec.imus[0].time_s
    for imu in rec.imus[1:]:
        if imu.time_s.shape != t.shape or not np.allclose(imu.time_s, t, atol=1e-9):
            raise IngestError(f"{path}: IMUs {rec.imus[0].topic} and {imu.topic} are on different time grids; the CSV holds one time_s column")
    md = dict(subject_to_metadata(rec.subject))
    md.update(metadata or {})
    cols, header = [t], ["time_s"]
    for imu in rec.imus:
        p = f"{imu.side}_{imu.segment}"
        md[f"{p}.ml_axis"], md[f"{p}.ml_sign"] = str(imu.ml_axis), str(int(imu.ml_sign))
        md[f"{p}.long_axis"], md[f"{p}.long_sign"] = str(imu.long_axis), str(int(imu.long_sign))
        for i, a in enumerate("xyz"):
            cols.append(imu.gyro_rad_s[:, i]); header.append(f"{p}_gyro_{a}_rad_s")
        for i, a in enumerate("xyz"):
            cols.append(imu.acc_m_s2[:, i]); header.append(f"{p}_acc_{a}_m_s2")
    buf = io.StringIO()
    buf.write("# format: ppclmp-imu-csv v1\n")
    for k, v in md.items():
        buf.write(f"# {k}: {v}\n")
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, np.column_stack(cols), delimiter=",", fmt="%.17g")
    Path(path).write_text(buf.getvalue())
