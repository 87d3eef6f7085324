"""MCAP IMU channels: which channels are IMU data (by schema, never by topic name) and decoding
their messages (ROS 2 CDR with a checked fast path, JSON, protobuf), plus ppclmp's auxiliary
scalar channels."""
from __future__ import annotations

import json
import struct

from .errors import IngestError
from .imu_schema import JSON_SCHEMA_NAME, ROS2_IMU_NAMES
from .mcap_records import ChannelRec, SchemaRec
from .sensors import ACC_UNITS, GYRO_UNITS


def classify_channel(ch: ChannelRec, schema: SchemaRec | None) -> str | None:
    """``"ros2"``, ``"json"``, ``"protobuf"`` for an IMU channel, None for any other channel.
    Raises nothing; `imu_channel_problem` says why an IMU-looking channel cannot be read."""
    if schema is None:
        return None
    if schema.name in ROS2_IMU_NAMES and schema.encoding == "ros2msg" and ch.message_encoding == "cdr":
        return "ros2"
    if ch.message_encoding == "json" and schema.encoding == "jsonschema":
        try:
            props = json.loads(schema.data.decode("utf-8")).get("properties", {})
        except (ValueError, UnicodeDecodeError, AttributeError):
            return None
        if isinstance(props, dict) and "angular_velocity" in props and "linear_acceleration" in props:
            return "json"
    if ch.message_encoding == "protobuf" and schema.encoding == "protobuf":
        try:
            from google.protobuf.descriptor_pb2 import FileDescriptorSet

            fds = FileDescriptorSet.FromString(schema.data)
        except Exception:
            return None
        for fd in fds.file:
            for mt in fd.message_type:
                full = f"{fd.package}.{mt.name}" if fd.package else mt.name
                if full == schema.name:
                    names = {f.name for f in mt.field}
                    if {"angular_velocity", "linear_acceleration"} <= names:
                        return "protobuf"
    return None


def imu_channel_problem(ch: ChannelRec, schema: SchemaRec | None) -> str | None:
    """Why a channel that looks like IMU data cannot be decoded (or None)."""
    sname = schema.name if schema else ""
    looks_imu = "imu" in sname.lower() or (schema is None and "imu" in ch.topic.lower())
    if not looks_imu:
        return None
    if schema is None:
        return f"channel {ch.topic}: has no schema (schema id {ch.schema_id}); expected sensor_msgs/msg/Imu (ros2msg/cdr), ppclmp.Imu JSON or protobuf"
    if classify_channel(ch, schema) is None:
        return (f"channel {ch.topic}: schema {sname!r} (schema encoding {schema.encoding!r}, message encoding "
                f"{ch.message_encoding!r}) is not a readable IMU schema; expected sensor_msgs/msg/Imu with ros2msg/cdr, "
                f"{JSON_SCHEMA_NAME} with jsonschema/json, or a protobuf message with angular_velocity and linear_acceleration")
    return None


_CDR_HEAD = struct.Struct("<iII")
_CDR_BODY = struct.Struct("<3d9d3d")
_FRAME_CACHE: dict[bytes, str] = {}


def _cdr_imu_fast(data):
    """(stamp_ns, frame_id, gx, gy, gz, ax, ay, az) from little-endian CDR sensor_msgs/msg/Imu
    (fixed layout after the frame_id string; offsets are relative to the CDR origin at byte 4)."""
    if data[0] != 0 or data[1] != 1:
        return None
    sec, nsec, slen = _CDR_HEAD.unpack_from(data, 4)
    fb = bytes(data[16 : 16 + max(slen - 1, 0)])
    frame = _FRAME_CACHE.get(fb)
    if frame is None:
        frame = fb.decode("utf-8", "replace")
        if len(_FRAME_CACHE) < 1024:
            _FRAME_CACHE[fb] = frame
    p = 4 + ((12 + slen + 7) & ~7)  # after the string, aligned to 8 from the CDR origin
    v = _CDR_BODY.unpack_from(data, p + 13 * 8)
    return sec * 1_000_000_000 + nsec, frame, v[0], v[1], v[2], v[12], v[13], v[14]


class _ImuDecoder:
    """Decodes one IMU channel's messages to ``(stamp_ns, frame_id, gx, gy, gz, ax, ay, az)``
    plus the units each message declares."""

    def __init__(self, kind: str, ch: ChannelRec, schema: SchemaRec, path: str):
        self.kind, self.ch, self.schema, self.path = kind, ch, schema, path
        self.gyro_units = ch.metadata.get("gyro_units")
        self.acc_units = ch.metadata.get("acc_units")
        self.units_source = "channel metadata" if (self.gyro_units or self.acc_units) else None
        self._lib = None
        self._checked = False
        self._fast = True
        self.fast_ready = False  # True once the CDR fast path has been checked against mcap-ros2 on a message
        if kind == "protobuf":
            from mcap_protobuf.decoder import DecoderFactory

            from mcap.records import Schema

            try:
                self._lib = DecoderFactory().decoder_for("protobuf", Schema(id=schema.id, name=schema.name, encoding=schema.encoding, data=schema.data))
            except Exception as exc:
                raise IngestError(f"{path}: channel {ch.topic}: protobuf schema {schema.name!r} cannot be loaded ({exc})") from None

    def _ros_lib(self):
        if self._lib is None:
            from mcap_ros2._dynamic import generate_dynamic

            try:
                types = generate_dynamic(self.schema.name, self.schema.data.decode())
            except Exception as exc:
                raise IngestError(f"{self.path}: channel {self.ch.topic}: ros2msg schema {self.schema.name!r} cannot be parsed ({exc})") from None
            self._lib = types[self.schema.name]
        return self._lib

    def decode(self, data):
        if self.kind == "ros2":
            out = None
            if self._fast:
                try:
                    out = _cdr_imu_fast(data)
                except (struct.error, IndexError, ValueError):
                    out = None
                if out is not None and self._checked:
                    return out
            m = self._ros_lib()(bytes(data))
            ref = (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.header.frame_id,
                   m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z,
                   m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z)
            if not self._checked:  # the fast path must agree with mcap-ros2-support on the first message
                self._checked = True
                self._fast = out == ref
                self.fast_ready = self._fast
            return ref
        if self.kind == "json":
            m = json.loads(bytes(data))
            stamp = _json_stamp(m)
            g, a = m["angular_velocity"], m["linear_acceleration"]
            self._units(m.get("gyro_units"), m.get("acc_units"))
            return (stamp, str(m.get("frame_id") or ""), float(g["x"]), float(g["y"]), float(g["z"]),
                    float(a["x"]), float(a["y"]), float(a["z"]))
        m = self._lib(bytes(data))
        self._units(getattr(m, "gyro_units", "") or None, getattr(m, "acc_units", "") or None)
        stamp = int(getattr(m, "timestamp_ns", 0) or 0)
        g, a = m.angular_velocity, m.linear_acceleration
        return stamp, str(getattr(m, "frame_id", "") or ""), g.x, g.y, g.z, a.x, a.y, a.z

    def _units(self, gu, au):
        for kind, val, table in (("gyro", gu, GYRO_UNITS), ("acc", au, ACC_UNITS)):
            if val is None:
                continue
            if val not in table:
                raise ValueError(f"{kind}_units {val!r} (expected one of {', '.join(table)})")
            cur = getattr(self, f"{kind}_units")
            if cur is None:
                setattr(self, f"{kind}_units", val)
                self.units_source = "message fields"
            elif cur != val:
                raise ValueError(f"{kind}_units changes from {cur!r} to {val!r} within the channel")


def decode_scalar(data) -> tuple[int, float]:
    """``(stamp_ns, value)`` of a ppclmp.Scalar JSON message (stamp 0 when it has none)."""
    m = json.loads(bytes(data))
    return _json_stamp(m), float(m["value"])


def _json_stamp(m: dict) -> int:
    """A JSON message's ``timestamp`` {sec, nsec} in ns (0 when it has none)."""
    ts = m.get("timestamp")
    return int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"]) if isinstance(ts, dict) else 0
