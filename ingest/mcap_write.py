"""MCAP IMU writer (ROS 2 CDR, JSON or protobuf `ppclmp.Imu`), built on the `mcap` library's Writer."""
from __future__ import annotations

import json
import os
import struct

import numpy as np

from .errors import IngestError
from .imu_schema import (IMU_JSON_SCHEMA, JSON_SCHEMA_NAME, ROS2_IMU_MSGDEF, SCALAR_JSON_SCHEMA, SCALAR_JSON_SCHEMA_NAME,
                         SCALAR_TOPIC_PREFIX, SENSORS_METADATA_NAME, imu_proto_class)
from .records import Recording
from .sensors import ACC_UNITS, GYRO_UNITS
from .subject import METADATA_NAME, subject_to_metadata


def _cdr_imu_encode(stamp_ns: int, frame_id: str, g, a) -> bytes:
    fb = frame_id.encode() + b"\x00"
    head = struct.pack("<4siII", b"\x00\x01\x00\x00", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000, len(fb)) + fb
    pad = (-(len(head) - 4)) % 8
    cov = (0.0,) * 9
    # orientation unknown: quaternion identity with orientation_covariance[0] = -1 (REP 145)
    return head + b"\x00" * pad + struct.pack("<4d9d3d9d3d9d", 0.0, 0.0, 0.0, 1.0, -1.0, *cov[1:], g[0], g[1], g[2], *cov, a[0], a[1], a[2], *cov)


DEFAULT_START_NS = 1_700_000_000 * 1_000_000_000


def _log_time_ns(rec: Recording, start_time_ns: int | None):
    """time_s (s) -> MCAP log time (int ns) for `write_imu_mcap` (see there)."""
    o = rec.time_origin
    if o is not None and o.source == "mcap_log_time":
        base_ns, ref_s = (o.start_ns if start_time_ns is None else int(start_time_ns)), o.start_ns * 1e-9
    else:
        base_ns, ref_s = (DEFAULT_START_NS if start_time_ns is None else int(start_time_ns)), 0.0
    return lambda t: base_ns + np.round((np.asarray(t, dtype=float) - ref_s) * 1e9).astype(np.int64)


def _json_stamp(stamp_ns: int) -> dict:
    return {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000}


def _check_args(path, rec: Recording, encoding: str, compression: str, gyro_units: str, acc_units: str):
    """The mcap CompressionType for `compression`, after checking every argument."""
    from mcap.writer import CompressionType

    if encoding not in ("ros2", "json", "protobuf"):
        raise IngestError(f"{path}: encoding {encoding!r} (expected ros2, json or protobuf)")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}.get(compression)
    if comp is None:
        raise IngestError(f"{path}: compression {compression!r} (expected zstd, lz4 or none)")
    if encoding == "ros2" and (gyro_units != "rad/s" or acc_units != "m/s2"):
        raise IngestError(f"{path}: ROS 2 sensor_msgs/msg/Imu is rad/s and m/s2 by definition (got {gyro_units}, {acc_units})")
    if not rec.imus:
        raise IngestError(f"{path}: nothing to write (recording has no IMU)")
    return comp


def _register_channels(w, rec: Recording, encoding: str, gyro_units: str, acc_units: str) -> list[int]:
    """The IMU schema and one channel per topic (several sensors may share one, told apart by
    frame_id); returns each IMU's channel id."""
    if encoding == "ros2":
        sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", ROS2_IMU_MSGDEF.encode())
        menc = "cdr"
    elif encoding == "json":
        sid = w.register_schema(JSON_SCHEMA_NAME, "jsonschema", json.dumps(IMU_JSON_SCHEMA).encode())
        menc = "json"
    else:
        from mcap_protobuf.schema import register_schema

        sid = register_schema(w, imu_proto_class())
        menc = "protobuf"
    by_topic: dict[str, int] = {}
    for imu in rec.imus:
        if imu.topic not in by_topic:
            cmd = {} if encoding == "ros2" else {"gyro_units": gyro_units, "acc_units": acc_units}
            by_topic[imu.topic] = w.register_channel(imu.topic, menc, sid, metadata=cmd)
    return [by_topic[imu.topic] for imu in rec.imus]


def _merge_order(rec: Recording, to_ns):
    """``(time_ns, sensor, sample, order)`` of all sensors' samples merged in time order: on each
    stream's running maximum, so sensors interleave and a sensor's own (possibly non-monotonic)
    sample order is kept as it is."""
    streams = [to_ns(imu.time_s) for imu in rec.imus]
    all_t = np.concatenate(streams)
    all_k = np.concatenate([np.full(s.size, k) for k, s in enumerate(streams)])
    all_i = np.concatenate([np.arange(s.size) for s in streams])
    merge = np.concatenate([np.maximum.accumulate(s) if s.size else s for s in streams])
    return all_t, all_k, all_i, np.lexsort((all_i, all_k, merge))


def _imu_encoder(encoding: str, gyro_units: str, acc_units: str, write_stamps: bool):
    """``encode(stamp_ns, frame_id, g, a) -> bytes`` for the chosen encoding."""
    if encoding == "ros2":
        return _cdr_imu_encode
    if encoding == "json":
        def encode_json(stamp, frame, g, a):
            m = {"frame_id": frame, "angular_velocity": {"x": float(g[0]), "y": float(g[1]), "z": float(g[2])},
                 "linear_acceleration": {"x": float(a[0]), "y": float(a[1]), "z": float(a[2])},
                 "gyro_units": gyro_units, "acc_units": acc_units}
            if write_stamps:
                m["timestamp"] = _json_stamp(stamp)
            return json.dumps(m, separators=(",", ":")).encode()
        return encode_json
    cls = imu_proto_class()

    def encode_protobuf(stamp, frame, g, a):
        m = cls(timestamp_ns=stamp, frame_id=frame, gyro_units=gyro_units, acc_units=acc_units)
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in g)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in a)
        return m.SerializeToString()
    return encode_protobuf


def _write_scalars(w, rec: Recording, to_ns, write_stamps: bool) -> None:
    ssid = w.register_schema(SCALAR_JSON_SCHEMA_NAME, "jsonschema", json.dumps(SCALAR_JSON_SCHEMA).encode())
    for name, (tc, vc) in rec.channels.items():
        cid = w.register_channel(SCALAR_TOPIC_PREFIX + name, "json", ssid)
        tns = to_ns(tc)
        for seq, (t, v) in enumerate(zip(tns.tolist(), np.asarray(vc, dtype=float).tolist())):
            m = {"value": v}
            if write_stamps:
                m["timestamp"] = _json_stamp(t)
            w.add_message(cid, log_time=t, publish_time=t, sequence=seq, data=json.dumps(m, separators=(",", ":")).encode())


def _write_metadata(w, rec: Recording, metadata: dict[str, dict[str, str]] | None) -> None:
    subj = subject_to_metadata(rec.subject)
    if subj:
        w.add_metadata(METADATA_NAME, subj)
    sensors = {}
    for imu in rec.imus:
        shared = sum(i.topic == imu.topic for i in rec.imus) > 1 and imu.frame_id
        sensors[imu.frame_id if shared else imu.topic] = json.dumps({
            "side": imu.side, "segment": imu.segment, "ml_axis": imu.ml_axis, "ml_sign": imu.ml_sign,
            "long_axis": imu.long_axis, "long_sign": imu.long_sign})
    w.add_metadata(SENSORS_METADATA_NAME, sensors)
    for name, md in (metadata or {}).items():
        w.add_metadata(name, {str(k): str(v) for k, v in md.items()})


def write_imu_mcap(
    path: str | os.PathLike,
    rec: Recording,
    *,
    encoding: str = "ros2",
    compression: str = "zstd",
    chunk_size: int = 1 << 20,
    start_time_ns: int | None = None,
    metadata: dict[str, dict[str, str]] | None = None,
    gyro_units: str = "rad/s",
    acc_units: str = "m/s2",
    write_stamps: bool = True,
    write_channels: bool = True,
    progress=None,
    stamp_offset_ns: int = 0,
) -> None:
    """Write `rec`'s IMUs to an MCAP file: ``encoding`` "ros2" (sensor_msgs/msg/Imu, CDR), "json"
    (ppclmp.Imu) or "protobuf" (ppclmp.Imu). Messages are interleaved in time order; header stamps
    and log times are the recording's times in ns: for a recording read from an MCAP (its
    ``time_origin`` is ``mcap_log_time``) the times themselves (``time_s`` is log time / 1e9), else
    ``start_time_ns + time_s`` (default start 1.7e18 ns, 2023-11-14). An explicit `start_time_ns`
    moves an MCAP-timed recording so that its start lies there. Subject metadata goes into a ``subject``
    metadata record, each sensor's side/segment/axes into ``ppclmp.sensors`` (so a read back
    declares them). JSON/protobuf can store non-SI units (`gyro_units`, `acc_units`), declared in
    every message; ROS 2 is always rad/s and m/s². Auxiliary `rec.channels` (e.g. foot pressure)
    are written as JSON ``ppclmp.Scalar`` channels ``/ppclmp/channels/<name>`` (after the IMU
    messages) and read back into ``Recording.channels``. `stamp_offset_ns` is added to every header
    stamp (not to log time): a negative value makes the stamps lag log time, as a logger's
    transport latency does. `progress(done, total)` is called now and then."""
    from mcap.writer import Writer

    comp = _check_args(path, rec, encoding, compression, gyro_units, acc_units)
    gk, ak = 1.0 / GYRO_UNITS[gyro_units], 1.0 / ACC_UNITS[acc_units]
    to_ns = _log_time_ns(rec, start_time_ns)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=comp, enable_data_crcs=True)
        w.start(profile="ros2" if encoding == "ros2" else "", library="ppclmp ingest")
        chans = _register_channels(w, rec, encoding, gyro_units, acc_units)
        all_t, all_k, all_i, order = _merge_order(rec, to_ns)
        encode = _imu_encoder(encoding, gyro_units, acc_units, write_stamps)
        seqs = [0] * len(rec.imus)
        frames = [imu.frame_id or imu.topic.strip("/").replace("/", "_") for imu in rec.imus]
        g_all = [np.asarray(imu.gyro_rad_s, dtype=float) * gk for imu in rec.imus]
        a_all = [np.asarray(imu.acc_m_s2, dtype=float) * ak for imu in rec.imus]
        n_total = len(order)
        for n_done, o in enumerate(order):
            if progress is not None and n_done % 20000 == 0:
                progress(n_done, n_total)
            k, i, t = int(all_k[o]), int(all_i[o]), int(all_t[o])
            data = encode(t + stamp_offset_ns if write_stamps else 0, frames[k], g_all[k][i], a_all[k][i])
            w.add_message(chans[k], log_time=t, data=data, publish_time=t, sequence=seqs[k])
            seqs[k] += 1
        if progress is not None:
            progress(n_total, n_total)
        if write_channels and rec.channels:
            _write_scalars(w, rec, to_ns, write_stamps)
        _write_metadata(w, rec, metadata)
        w.finish()
