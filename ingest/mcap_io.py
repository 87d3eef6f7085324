"""MCAP IMU logs: a streaming, damage-tolerant reader and a writer (ROS 2 CDR, JSON, protobuf).

Reading walks the file record by record (`iter_records`): one record, or one decompressed chunk,
is in memory at a time, so memory does not grow with the file length (only the decoded IMU
samples do: 8 doubles per message). Every chunk's CRC is checked (and the data-section CRC when
the writer stored one); a chunk that fails is never used: by default the read stops with an
`IngestError`, with ``recover=True`` the chunk is skipped and reported in ``Recording.damage``.
A file that ends early (a crashed logger, a copy cut short) keeps every complete record before
the cut; the warning says at which byte the file ends and roughly how many messages were lost.

IMU channels are found by schema (`classify_channel`), never by topic name. The sensor time base
is chosen by ``time_source``: ``"header"`` (the message's own stamp), ``"log"`` (MCAP log time) or
``"auto"`` (header stamps where every IMU message has a non-zero one, else log time); the choice
is recorded in each ImuRecording (``time_source``) and in ``Recording.metadata["time_source"]``.
"""
from __future__ import annotations

import json
import os
import struct
import zlib
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .build import build_imu
from .errors import IngestError
from .imu_schema import (IMU_JSON_SCHEMA, JSON_SCHEMA_NAME, ROS2_IMU_MSGDEF, ROS2_IMU_NAMES, SCALAR_JSON_SCHEMA, SCALAR_JSON_SCHEMA_NAME,
                         SCALAR_TOPIC_PREFIX, imu_proto_class)
from .records import Recording, TimeOrigin
from .sensors import ACC_UNITS, GYRO_UNITS, SensorSpec, guess_gyro_units, load_sensor_map, lookup
from .subject import METADATA_NAME, apply_overrides, subject_from_metadata, subject_to_metadata

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_STATISTICS = 0x07, 0x08, 0x09, 0x0A, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
RECORD_SIZE_LIMIT = 1 << 31
_SKIPPED_OPS = frozenset({OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_METADATA_INDEX, OP_SUMMARY_OFFSET}
                         | set(range(0x80, 0x100)))
SENSORS_METADATA_NAME = "ppclmp.sensors"
_MSG_HEAD = struct.Struct("<HIQQ")
_OPLEN = struct.Struct("<BQ")


# ----------------------------------------------------------------------------------------------
# Low-level record parsing
# ----------------------------------------------------------------------------------------------
@dataclass
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


class _Buf:
    """Cursor over a bytes-like object with the MCAP primitive readers."""

    __slots__ = ("b", "i")

    def __init__(self, b, i=0):
        self.b, self.i = b, i

    def u16(self):
        v = struct.unpack_from("<H", self.b, self.i)[0]; self.i += 2; return v

    def u32(self):
        v = struct.unpack_from("<I", self.b, self.i)[0]; self.i += 4; return v

    def u64(self):
        v = struct.unpack_from("<Q", self.b, self.i)[0]; self.i += 8; return v

    def raw(self, n):
        if self.i + n > len(self.b):
            raise struct.error("field runs past the end of its record")
        v = bytes(self.b[self.i : self.i + n]); self.i += n; return v

    def string(self):
        return self.raw(self.u32()).decode("utf-8")

    def str_map(self):
        n = self.u32(); end = self.i + n; out = {}
        while self.i < end:
            k = self.string(); out[k] = self.string()
        return out


def _parse_schema(body) -> SchemaRec:
    b = _Buf(body)
    sid = b.u16(); name = b.string(); enc = b.string(); data = b.raw(b.u32())
    return SchemaRec(sid, name, enc, data)


def _parse_channel(body) -> ChannelRec:
    b = _Buf(body)
    cid = b.u16(); sid = b.u16(); topic = b.string(); enc = b.string(); md = b.str_map()
    return ChannelRec(cid, sid, topic, enc, md)


def _parse_metadata(body) -> tuple[str, dict[str, str]]:
    b = _Buf(body)
    return b.string(), b.str_map()


def _parse_statistics(body) -> dict[int, int]:
    b = _Buf(body)
    b.u64(); b.u16(); b.u32(); b.u32(); b.u32(); b.u32(); b.u64(); b.u64()
    n = b.u32(); end = b.i + n; counts = {}
    while b.i < end:
        cid = b.u16(); counts[cid] = b.u64()
    return counts


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r} (expected zstd, lz4 or none)")


@dataclass
class ScanState:
    """What the record walk has seen so far (shared by the IMU reader and `scan_mcap`)."""

    path: str
    file_size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    message_counts: dict[int, int] = field(default_factory=dict)
    stats_counts: dict[int, int] | None = None
    n_messages: int = 0
    message_bytes: int = 0
    bytes_read: int = 0
    truncated_at: int | None = None
    damage: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    n_chunks: int = 0
    n_bad_chunks: int = 0
    complete: bool = False
    first_log_time: int | None = None
    partial_chunk_messages: int = 0


def iter_records(path: str, state: ScanState, *, recover: bool = False, validate_crcs: bool = True):
    """Yield ``(channel_id, log_time_ns, data)`` for every readable message, in file order,
    updating `state` (schemas, channels, metadata, damage). Raises IngestError for a file that is
    not an MCAP, a corrupt record, or (unless `recover`) a chunk that fails its CRC."""
    name = path
    size = state.file_size
    if size == 0:
        raise IngestError(f"{name}: empty file (0 bytes); expected an MCAP file starting with the MCAP magic")
    with open(path, "rb", buffering=1 << 20) as fh:
        magic = fh.read(8)
        if magic != MAGIC:
            if MAGIC.startswith(magic):
                raise IngestError(f"{name}: file ends inside the MCAP magic ({len(magic)} bytes); nothing to read")
            raise IngestError(f"{name}: not an MCAP file (starts with {magic[:8]!r}; expected the MCAP magic {MAGIC!r})")
        pos = 8
        crc = zlib.crc32(magic) if validate_crcs else None
        in_data = True
        while True:
            head = fh.read(9)
            if len(head) < 9:
                if len(head) == 0 and state.complete:
                    break
                state.truncated_at = pos
                break
            op, length = _OPLEN.unpack(head)
            if length > RECORD_SIZE_LIMIT or pos + 9 + length > size:
                if pos + 9 + length > size:
                    here = fh.tell()
                    fh.seek(size - 8)
                    intact_end = size - 8 > pos and fh.read(8) == MAGIC
                    fh.seek(here)
                    if intact_end:  # the file ends properly, so this length field itself is corrupt
                        msg = (f"{name}: record at byte {pos} (opcode 0x{op:02x}) claims {length} bytes, past the end of the file, "
                               f"although the file ends with the closing MCAP magic: a corrupt record length")
                        if not recover:
                            raise IngestError(msg + "; refusing to return possibly wrong data")
                        state.damage.append(msg + "; reading stopped there")
                        break
                    state.truncated_at = pos
                    if op == OP_CHUNK and in_data:
                        yield from _iter_partial_chunk(fh.read(size - pos - 9), state)
                    break
                raise IngestError(f"{name}: record at byte {pos} claims {length} bytes (limit {RECORD_SIZE_LIMIT}); corrupt file")
            if op == 0 or 0x10 <= op < 0x80:
                raise IngestError(f"{name}: unknown record opcode 0x{op:02x} at byte {pos}; the file is corrupt (expected MCAP records)")
            if op in _SKIPPED_OPS:
                # records the reader does not need (attachments, indexes): streamed past in pieces,
                # so a large attachment never sits in memory; still covered by the data CRC
                if in_data and crc is not None:
                    crc = zlib.crc32(head, crc)
                left = length
                while left:
                    piece = fh.read(min(left, 1 << 20))
                    if in_data and crc is not None:
                        crc = zlib.crc32(piece, crc)
                    left -= len(piece)
                pos += 9 + length
                state.bytes_read = pos
                continue
            body = fh.read(length)
            if in_data and crc is not None and op != OP_DATA_END:
                crc = zlib.crc32(body, zlib.crc32(head, crc))
            rec_pos, pos = pos, pos + 9 + length
            state.bytes_read = pos
            try:
                if op == OP_MESSAGE:
                    cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(body, 0)
                    if state.first_log_time is None:
                        state.first_log_time = log_time
                    state.n_messages += 1
                    state.message_bytes += length
                    state.message_counts[cid] = state.message_counts.get(cid, 0) + 1
                    yield cid, log_time, body[22:]
                elif op == OP_CHUNK:
                    state.n_chunks += 1
                    yield from _iter_chunk(body, rec_pos, state, recover=recover, validate_crcs=validate_crcs)
                elif op == OP_SCHEMA:
                    s = _parse_schema(body)
                    state.schemas.setdefault(s.id, s)
                elif op == OP_CHANNEL:
                    c = _parse_channel(body)
                    state.channels.setdefault(c.id, c)
                elif op == OP_METADATA:
                    state.metadata.append(_parse_metadata(body))
                elif op == OP_HEADER:
                    b = _Buf(body)
                    state.profile, state.library = b.string(), b.string()
                elif op == OP_STATISTICS:
                    state.stats_counts = _parse_statistics(body)
                elif op == OP_DATA_END:
                    in_data = False
                    stored = struct.unpack_from("<I", body, 0)[0] if length >= 4 else 0
                    if crc is not None and stored != 0 and stored != crc:
                        msg = (f"{name}: data section CRC mismatch (stored 0x{stored:08x}, computed 0x{crc:08x}); "
                               f"some record outside the checked chunks is corrupt")
                        if not recover:
                            raise IngestError(msg + "; refusing to return possibly wrong data")
                        state.damage.append(msg)
                elif op == OP_FOOTER:
                    state.complete = True
                    tail = fh.read(8)
                    if tail != MAGIC:
                        state.damage.append(f"{name}: file is truncated or damaged after its footer (closing MCAP magic "
                                            f"missing); every message was recovered ({state.n_messages})")
                    break
            except IngestError:
                raise
            except (struct.error, UnicodeDecodeError, IndexError) as exc:
                raise IngestError(f"{name}: malformed record (opcode 0x{op:02x}) at byte {rec_pos}: {exc}; the file is corrupt") from None
    if state.truncated_at is not None:
        lost_bytes = size - state.truncated_at
        if not in_data:
            state.damage.append(
                f"{name}: file is truncated at byte {size}, inside its summary section (record at byte {state.truncated_at}); "
                f"every message was recovered ({state.n_messages}), only the index/statistics are lost")
        else:
            if state.partial_chunk_messages:
                what = (f"the chunk starting at byte {state.truncated_at} is incomplete ({lost_bytes} byte(s) of it present): "
                        f"{state.partial_chunk_messages} message(s) recovered from it (complete records only; its CRC cannot "
                        f"be checked) and the rest of it lost")
            else:
                avg = state.message_bytes / state.n_messages if state.n_messages else 0
                est = f" (about {max(1, round(lost_bytes / avg))} message(s))" if avg else ""
                what = (f"the record starting at byte {state.truncated_at} is incomplete and its {lost_bytes} byte(s){est} "
                        f"are unreadable")
            state.damage.append(
                f"{name}: file is truncated at byte {size}: {what}; the summary section is missing; recovered the "
                f"{state.n_messages} message(s) before the cut, anything recorded after it is gone")


def _iter_chunk(body, rec_pos, state: ScanState, *, recover, validate_crcs):
    name = state.path
    b = _Buf(body)
    start, end, usize, ucrc = b.u64(), b.u64(), b.u64(), b.u32()
    compression = b.string()
    clen = b.u64()
    data = body[b.i : b.i + clen]

    def bad(why):
        state.n_bad_chunks += 1
        t0 = state.first_log_time if state.first_log_time is not None else start
        msg = (f"{name}: chunk at byte {rec_pos} (log time {(start - t0) / 1e9:.3f}–{(end - t0) / 1e9:.3f} s after the first "
               f"message) is corrupt: {why}")
        if not recover:
            raise IngestError(msg + "; refusing to return possibly wrong data (use recover=True / inspect to skip it)")
        state.damage.append(msg + "; chunk skipped")

    if len(data) != clen:
        return bad(f"its data is {len(data)} bytes, its header says {clen}")
    if usize > RECORD_SIZE_LIMIT:
        return bad(f"implausible uncompressed size {usize} bytes")
    try:
        raw = _decompress(compression, bytes(data), usize)
    except ValueError as exc:
        raise IngestError(f"{name}: chunk at byte {rec_pos}: {exc}") from None
    except Exception as exc:  # zstd / lz4 errors on damaged compressed data
        return bad(f"{compression} decompression failed ({type(exc).__name__})")
    if len(raw) != usize:
        return bad(f"decompressed to {len(raw)} bytes, expected {usize}")
    if validate_crcs and ucrc != 0:
        got = zlib.crc32(raw)
        if got != ucrc:
            return bad(f"CRC mismatch (stored 0x{ucrc:08x}, computed 0x{got:08x})")
    if (yield from _chunk_records(raw, state, partial=False)) is False:
        return bad("a record inside runs past its end")


def _iter_partial_chunk(rest: bytes, state: ScanState):
    """Messages of a chunk cut short by truncation: decompress what is there (zstd and lz4 decode
    block by block) and yield every complete record. Best effort: the chunk's CRC covers its whole
    data and cannot be checked, which the damage report says."""
    try:
        b = _Buf(rest)
        b.u64(); b.u64(); b.u64(); b.u32()
        compression = b.string()
        b.u64()
        data = bytes(rest[b.i :])
        if compression == "":
            raw = data
        elif compression == "zstd":
            import zstandard

            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == "lz4":
            import lz4.frame

            raw = lz4.frame.LZ4FrameDecompressor().decompress(data)
        else:
            return
    except Exception:
        return
    before = state.n_messages
    try:
        yield from _chunk_records(raw, state, partial=True)
    except (struct.error, UnicodeDecodeError, IndexError):
        pass
    state.partial_chunk_messages = state.n_messages - before


def _chunk_records(raw, state: ScanState, *, partial: bool):
    """Yield the messages in decompressed chunk data (registering schemas and channels); returns
    False on a record that runs past the end (for a partial chunk: just stops there)."""
    mv = memoryview(raw)
    i, n = 0, len(raw)
    unpack_oplen, unpack_msg = _OPLEN.unpack_from, _MSG_HEAD.unpack_from
    counts = state.message_counts
    while i < n:
        if i + 9 > n:
            return partial
        op, length = unpack_oplen(raw, i)
        j = i + 9
        if j + length > n:
            return partial
        if op == OP_MESSAGE:
            cid, _seq, log_time, _pub = unpack_msg(raw, j)
            if state.first_log_time is None:
                state.first_log_time = log_time
            counts[cid] = counts.get(cid, 0) + 1
            state.n_messages += 1
            state.message_bytes += length
            yield cid, log_time, mv[j + 22 : j + length]
        elif op == OP_SCHEMA:
            s = _parse_schema(mv[j : j + length])
            state.schemas.setdefault(s.id, s)
        elif op == OP_CHANNEL:
            c = _parse_channel(mv[j : j + length])
            state.channels.setdefault(c.id, c)
        i = j + length
    return True


# ----------------------------------------------------------------------------------------------
# IMU channels: classification and decoding
# ----------------------------------------------------------------------------------------------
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
            ts = m.get("timestamp")
            stamp = int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"]) if isinstance(ts, dict) else 0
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


# ----------------------------------------------------------------------------------------------
# Public: scan and read
# ----------------------------------------------------------------------------------------------
@dataclass
class ChannelSummary:
    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    n_messages: int
    imu_kind: str | None
    problem: str | None = None


@dataclass
class McapScan:
    path: str
    profile: str
    library: str
    channels: list[ChannelSummary]
    metadata: dict[str, dict[str, str]]
    n_messages: int
    n_chunks: int
    damage: list[str]
    warnings: list[str]


def _mcap_files(path: str) -> list[str]:
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"), key=lambda f: (len(f.stem), f.stem))
        if not files:
            raise IngestError(f"{path}: directory holds no .mcap file (expected a rosbag2 folder or an .mcap file)")
        return [str(f) for f in files]
    return [str(p)]


def _open_state(path: str) -> ScanState:
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise IngestError(f"{path}: cannot open ({exc.strerror})") from None
    return ScanState(path=path, file_size=size)


def scan_mcap(path: str | os.PathLike, *, recover: bool = True) -> McapScan:
    """Every channel of an MCAP file (or rosbag2 folder) with its schema and message count,
    without decoding messages; damage is reported, not raised, unless nothing can be read."""
    path = os.fspath(path)
    channels: dict[tuple[str, str], ChannelSummary] = {}
    metadata: dict[str, dict[str, str]] = {}
    damage, warnings, n_msgs, n_chunks = [], [], 0, 0
    profile = library = ""
    for f in _mcap_files(path):
        st = _open_state(f)
        for _ in iter_records(f, st, recover=recover):
            pass
        profile, library = profile or st.profile, library or st.library
        for cid, ch in st.channels.items():
            sc = st.schemas.get(ch.schema_id)
            key = (ch.topic, sc.name if sc else "")
            cs = channels.get(key)
            if cs is None:
                cs = channels[key] = ChannelSummary(ch.topic, sc.name if sc else "", sc.encoding if sc else "", ch.message_encoding, 0,
                                                    classify_channel(ch, sc), imu_channel_problem(ch, sc))
            cs.n_messages += st.message_counts.get(cid, 0)
        for name, md in st.metadata:
            metadata.setdefault(name, {}).update(md)
        damage += st.damage
        warnings += st.warnings
        n_msgs += st.n_messages
        n_chunks += st.n_chunks
    return McapScan(path, profile, library, list(channels.values()), metadata, n_msgs, n_chunks, damage, warnings)


def read_mcap(
    path: str | os.PathLike,
    *,
    sensor_map=None,
    subject_overrides=None,
    time_source: str = "auto",
    recover: bool = False,
    rate_hz: float | None = None,
) -> Recording:
    """Read every IMU channel of an MCAP file (or a split rosbag2 folder) into a Recording.

    `sensor_map` (see `ingest.sensors`) maps topic / frame_id to side, segment, axes and units;
    without it they are inferred, detected and reported. `subject_overrides` replaces subject
    fields read from the ``subject`` metadata record. `recover` skips corrupt chunks instead of
    raising (truncated tails are always recovered, with a warning)."""
    path = os.fspath(path)
    if time_source not in ("auto", "header", "log"):
        raise IngestError(f"{path}: time_source {time_source!r} (expected 'auto', 'header' or 'log')")
    smap = load_sensor_map(sensor_map)
    files = _mcap_files(path)
    # per topic: array of [log_s, stamp_ns - base, gx, gy, gz, ax, ay, az]
    bufs: dict[tuple[str, str], array] = {}  # (topic, frame_id) -> samples: one topic may carry several sensors
    imu_topics: set[str] = set()
    decoders: dict[str, _ImuDecoder] = {}
    bad_msgs: dict[str, tuple[int, str]] = {}
    scalars: dict[str, array] = {}  # auxiliary channel name -> [log_ns, stamp_ns, value] * n
    bad_scalars: dict[str, int] = {}
    zero_stamps: dict[tuple[str, str], int] = {}
    other_channels: dict[str, str] = {}
    problems: list[str] = []
    metadata_recs: dict[str, dict[str, str]] = {}
    damage, warnings = [], []
    base_log = base_stamp = None
    for f in files:
        st = _open_state(f)
        # per channel id: [decoder, topic, last frame_id, its buffer] (None for non-IMU channels)
        ents: dict[int, list | None] = {}
        fast = _cdr_imu_fast
        for cid, log_time, data in iter_records(f, st, recover=recover):
            ent = ents.get(cid, False)
            if ent is False:
                ch = st.channels.get(cid)
                if ch is None:
                    raise IngestError(f"{f}: message on channel id {cid} before (or without) its Channel record; corrupt or non-conforming MCAP")
                sc = st.schemas.get(ch.schema_id)
                kind = classify_channel(ch, sc)
                if kind is None:
                    ent = None
                    if sc is not None and sc.name == SCALAR_JSON_SCHEMA_NAME and ch.message_encoding == "json":
                        name = ch.topic[len(SCALAR_TOPIC_PREFIX):] if ch.topic.startswith(SCALAR_TOPIC_PREFIX) else ch.topic
                        ent = ("scalar", name, scalars.setdefault(name, array("d")))
                else:
                    dkey = (ch.topic, sc.name, sc.encoding, ch.message_encoding)
                    dec = decoders.get(dkey)
                    if dec is None:
                        if any(k[0] == ch.topic for k in decoders):
                            raise IngestError(f"{f}: channel {ch.topic}: carries two different schemas ({sc.name!r} and "
                                              f"{next(k[1] for k in decoders if k[0] == ch.topic)!r}); expected one IMU schema per topic")
                        dec = decoders[dkey] = _ImuDecoder(kind, ch, sc, f)
                    imu_topics.add(ch.topic)
                    ent = [dec, ch.topic, None, None]
                ents[cid] = ent
            if ent is None:
                continue
            if ent.__class__ is tuple:  # auxiliary scalar channel
                try:
                    m = json.loads(bytes(data))
                    ts = m.get("timestamp")
                    stamp = int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"]) if isinstance(ts, dict) else 0
                    value = float(m["value"])
                    if base_log is None:
                        base_log = log_time
                    if stamp and base_stamp is None:
                        base_stamp = stamp
                    ent[2].extend((float(log_time - base_log), float(stamp - base_stamp) if stamp else float("nan"), value))
                except Exception:
                    bad_scalars[ent[1]] = bad_scalars.get(ent[1], 0) + 1
                continue
            dec = ent[0]
            try:
                out = fast(data) if dec.fast_ready else None
                if out is None:
                    out = dec.decode(data)
            except IngestError:
                raise
            except Exception as exc:
                topic = ent[1]
                n, first = bad_msgs.get(topic, (0, f"{type(exc).__name__}: {exc}"))
                bad_msgs[topic] = (n + 1, first)
                continue
            stamp, frame, gx, gy, gz, ax, ay, az = out
            if base_log is None:
                base_log = log_time
            if frame != ent[2] or ent[3] is None:
                key = (ent[1], frame)
                buf = bufs.get(key)
                if buf is None:
                    buf = bufs[key] = array("d")
                ent[2], ent[3] = frame, buf
            if stamp:
                if base_stamp is None:
                    base_stamp = stamp
                st_rel = float(stamp - base_stamp)
            else:
                key = (ent[1], frame)
                zero_stamps[key] = zero_stamps.get(key, 0) + 1
                st_rel = float("nan")
            ent[3].extend(((log_time - base_log) * 1e-9, st_rel, gx, gy, gz, ax, ay, az))
        ents.clear()  # drop references to the sample buffers, so each is freed once converted below
        buf = None
        damage += st.damage
        warnings += st.warnings
        for ch in st.channels.values():
            sc = st.schemas.get(ch.schema_id)
            if classify_channel(ch, sc) is None:
                other_channels[ch.topic] = f"{sc.name if sc else 'no schema'}, {ch.message_encoding}"
                prob = imu_channel_problem(ch, sc)
                if prob and prob not in problems:
                    problems.append(prob)
        for name, md in st.metadata:
            metadata_recs.setdefault(name, {}).update(md)
        if st.stats_counts:
            for cid, expected in st.stats_counts.items():
                got = st.message_counts.get(cid, 0)
                ch = st.channels.get(cid)
                if got < expected and ch is not None:
                    damage.append(f"{f}: channel {ch.topic}: {expected - got} of {expected} message(s) could not be read")
    label = path
    if problems and not any(len(b) for b in bufs.values()):
        raise IngestError(f"{label}: {problems[0]}")
    for topic, (n, first) in bad_msgs.items():
        total = n + sum(len(b) for (tp, _), b in bufs.items() if tp == topic) // 8
        msg = f"{label}: channel {topic}: {n} of {total} message(s) could not be decoded (first: {first})"
        if n == total:
            raise IngestError(msg + "; expected IMU messages matching the channel's schema")
        damage.append(msg + "; skipped")
    nonempty = {t: b for t, b in bufs.items() if len(b)}
    if not nonempty:
        if imu_topics:
            raise IngestError(f"{label}: IMU channel(s) {', '.join(sorted(imu_topics))} hold no messages; expected IMU samples")
        found = ", ".join(f"{t} ({s})" for t, s in sorted(other_channels.items())) or "none"
        extra = f" ({damage[0]})" if damage else ""
        raise IngestError(f"{label}: no IMU channel (channels found: {found}){extra}; expected a channel with schema "
                          f"sensor_msgs/msg/Imu (ros2msg/cdr), {JSON_SCHEMA_NAME} (JSON) or a protobuf IMU message")
    # time base
    if time_source == "auto":
        use_header = not any(zero_stamps.get(t) for t in nonempty) and base_stamp is not None
        chosen = "header" if use_header else "log"
        why = "auto: every IMU message has a header stamp" if use_header else "auto: header stamps missing (zero), using MCAP log time"
    else:
        chosen, why = time_source, "requested"
        if chosen == "header" and any(zero_stamps.get(t) for t in nonempty):
            bad = [t for t in nonempty if zero_stamps.get(t)]
            raise IngestError(f"{label}: channel {bad[0][0]}: {zero_stamps[bad[0]]} message(s) without a header stamp; time_source='header' needs one in every message (use 'log' or 'auto')")
    # The clock of every time below: MCAP log time / 1e9 (the design's contract). Header-stamped
    # samples keep their stamps' spacing and are moved onto the log clock by the median of
    # (log time - header stamp) over all IMU messages, so the same instant has the same number
    # whichever time source is used, and a logger whose stamps lag log time is not shifted early.
    offset_ns = None
    if chosen == "header":
        lat = [np.median(np.frombuffer(b, dtype=float).reshape(-1, 8)[:, 0] * 1e9 - np.frombuffer(b, dtype=float).reshape(-1, 8)[:, 1])
               for b in nonempty.values()]
        offset_ns = int(round(float(np.median(lat)))) + (base_log - base_stamp)
        start_ns = base_stamp + offset_ns
    else:
        start_ns = base_log
    shift_s = start_ns * 1e-9
    rec = Recording(path=label)
    rec.time_origin = TimeOrigin("mcap_log_time", int(start_ns), offset_ns,
                                 "IMU samples timed by header stamps, moved onto the log clock by header_offset_ns "
                                 "(median log time - header stamp)" if chosen == "header" else "IMU samples timed by MCAP log time")
    md_flat = {}
    for name, md in metadata_recs.items():
        for k, v in md.items():
            md_flat[f"{name}.{k}"] = v
    rec.metadata.update(md_flat)
    rec.metadata["time_source"] = f"{chosen} ({why})"
    rec.metadata["start_time_unix_ns"] = str(start_ns)
    rec.metadata["format"] = "mcap"
    stored_specs: dict[str, dict] = {}
    for k, v in metadata_recs.get(SENSORS_METADATA_NAME, {}).items():
        try:
            stored_specs[k] = json.loads(v)
        except ValueError:
            warnings.append(f"{label}: metadata {SENSORS_METADATA_NAME}.{k} is not JSON; ignored")
    stored_map = load_sensor_map(stored_specs, f"{label}: metadata {SENSORS_METADATA_NAME}") if stored_specs else {}
    n_frames = {}
    for tp, _fr in nonempty:
        n_frames[tp] = n_frames.get(tp, 0) + 1
    for key in list(nonempty):
        topic, frame = key
        buf = nonempty.pop(key)
        bufs.pop(key, None)
        a = np.frombuffer(buf, dtype=float).reshape(-1, 8)
        dec = next(d for k, d in decoders.items() if k[0] == topic)
        t = a[:, 0] if chosen == "log" else a[:, 1] * 1e-9
        shared = n_frames[topic] > 1  # several sensors on one topic: frame_id identifies each
        names = (frame, topic) if shared else (topic, frame)
        spec = lookup(smap, *names)
        stored = lookup(stored_map, *names)
        merged = SensorSpec()
        for fld in SensorSpec.__dataclass_fields__:
            v = getattr(spec, fld) if spec and getattr(spec, fld) is not None else (getattr(stored, fld) if stored else None)
            setattr(merged, fld, v)
        gyro_units = dec.gyro_units or "rad/s"
        acc_units = dec.acc_units or "m/s2"
        units_source = dec.units_source or ("ROS 2 convention (REP 103: rad/s, m/s2)" if dec.kind == "ros2" else f"{JSON_SCHEMA_NAME} default (rad/s, m/s2)")
        sat = {}
        for q in ("gyro", "acc"):
            fs = dec.ch.metadata.get(f"{q}_full_scale")
            if fs:
                try:
                    sat[q] = float(fs)
                except ValueError:
                    warnings.append(f"{label}: channel {topic}: {q}_full_scale {fs!r} is not a number; ignored")
        imu = build_imu(path=label, topic=topic, frame_id=frame or None, time_s=t, channel_label=f"{topic} (frame_id {frame})" if shared else None, gyro=a[:, 2:5], acc=a[:, 5:8],
                        gyro_units=gyro_units, acc_units=acc_units, spec=merged, time_source=chosen, rate_hz=rate_hz,
                        units_source=units_source, saturation=sat or None)
        if (merged.gyro_units is None and dec.gyro_units is None) and guess_gyro_units(a[:, 2:5]) == "deg/s":
            imu.warnings.append(f"{label}: channel {topic}: gyro values up to {np.nanmax(np.abs(a[:, 2:5])):.0f} look like deg/s, "
                                f"but rad/s is {'the ROS convention' if dec.kind == 'ros2' else 'assumed (no units declared)'}; "
                                f"declare gyro_units in the sensor map if so")
        if base_stamp is not None and np.isfinite(a[:, 1]).any():
            # log time minus sensor stamp: transport/logging latency (reported, never applied)
            lat = (a[:, 0] - a[:, 1] * 1e-9) + (base_log - base_stamp) * 1e-9
            lat = lat[np.isfinite(lat)]
            rec.metadata[f"latency_ms.{imu.topic}" + (f"[{frame}]" if shared else "")] = (
                f"log time - header stamp: median {np.median(lat) * 1e3:.3f} ms, min {lat.min() * 1e3:.3f}, max {lat.max() * 1e3:.3f}")
        imu.time_s = imu.time_s + shift_s  # onto the log clock (regularized above on relative time, exactly)
        rec.imus.append(imu)
        rec.warnings.extend(imu.warnings)
        del a, buf, t  # free this sensor's raw buffer before the next one is converted
    rec.warnings = warnings + damage + rec.warnings + problems
    rec.damage = damage
    subj = {k.split(".", 1)[1]: v for k, v in md_flat.items() if k.startswith(METADATA_NAME + ".")}
    rec.subject = apply_overrides(subject_from_metadata(subj, f"{label}: metadata '{METADATA_NAME}'"), subject_overrides)
    for name, buf in scalars.items():
        a = np.frombuffer(buf, dtype=float).reshape(-1, 3)
        if a.shape[0] == 0:
            continue
        use_stamp = chosen == "header" and np.all(np.isfinite(a[:, 1]))
        # onto the same log clock as the IMUs: stamps + the header offset, or log time itself
        t = (a[:, 1] * 1e-9 + (base_stamp + offset_ns) * 1e-9) if use_stamp else (a[:, 0] * 1e-9 + base_log * 1e-9)
        order = np.argsort(t, kind="stable")
        rec.channels[name] = (t[order], a[order, 2].copy())
    for name, n in bad_scalars.items():
        rec.warnings.append(f"{label}: channel {SCALAR_TOPIC_PREFIX}{name}: {n} message(s) could not be decoded; skipped")
    other = {t: v for t, v in other_channels.items() if not v.startswith(SCALAR_JSON_SCHEMA_NAME)}
    if other:
        rec.metadata["other_channels"] = ", ".join(sorted(other))
    return rec


# ----------------------------------------------------------------------------------------------
# Writer
# ----------------------------------------------------------------------------------------------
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
    transport latency does."""
    from mcap.writer import CompressionType, Writer

    if encoding not in ("ros2", "json", "protobuf"):
        raise IngestError(f"{path}: encoding {encoding!r} (expected ros2, json or protobuf)")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}.get(compression)
    if comp is None:
        raise IngestError(f"{path}: compression {compression!r} (expected zstd, lz4 or none)")
    if encoding == "ros2" and (gyro_units != "rad/s" or acc_units != "m/s2"):
        raise IngestError(f"{path}: ROS 2 sensor_msgs/msg/Imu is rad/s and m/s2 by definition (got {gyro_units}, {acc_units})")
    if not rec.imus:
        raise IngestError(f"{path}: nothing to write (recording has no IMU)")
    gk, ak = 1.0 / GYRO_UNITS[gyro_units], 1.0 / ACC_UNITS[acc_units]
    to_ns = _log_time_ns(rec, start_time_ns)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size, compression=comp, enable_data_crcs=True)
        profile = "ros2" if encoding == "ros2" else ""
        w.start(profile=profile, library="ppclmp ingest")
        if encoding == "ros2":
            sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", ROS2_IMU_MSGDEF.encode())
            menc = "cdr"
        elif encoding == "json":
            sid = w.register_schema(JSON_SCHEMA_NAME, "jsonschema", json.dumps(IMU_JSON_SCHEMA).encode())
            menc = "json"
        else:
            from mcap_protobuf.schema import register_schema

            cls = imu_proto_class()
            sid = register_schema(w, cls)
            menc = "protobuf"
        chans, by_topic = [], {}
        for imu in rec.imus:  # one channel per topic (several sensors may share one, told apart by frame_id)
            if imu.topic not in by_topic:
                cmd = {} if encoding == "ros2" else {"gyro_units": gyro_units, "acc_units": acc_units}
                by_topic[imu.topic] = w.register_channel(imu.topic, menc, sid, metadata=cmd)
            chans.append(by_topic[imu.topic])
        # time-ordered merge of all sensors
        streams = []
        for k, imu in enumerate(rec.imus):
            tns = to_ns(imu.time_s)
            streams.append((tns, k))
        all_t = np.concatenate([s[0] for s in streams])
        all_k = np.concatenate([np.full(s[0].size, s[1]) for s in streams])
        all_i = np.concatenate([np.arange(s[0].size) for s in streams])
        # merge on each stream's running maximum: sensors interleave in time order, and a sensor's
        # own (possibly non-monotonic) sample order is kept as it is
        merge = np.concatenate([np.maximum.accumulate(s[0]) if s[0].size else s[0] for s in streams])
        order = np.lexsort((all_i, all_k, merge))
        seqs = [0] * len(rec.imus)
        frames = [imu.frame_id or imu.topic.strip("/").replace("/", "_") for imu in rec.imus]
        g_all = [np.asarray(imu.gyro_rad_s, dtype=float) * gk for imu in rec.imus]
        a_all = [np.asarray(imu.acc_m_s2, dtype=float) * ak for imu in rec.imus]
        if encoding == "protobuf":
            cls = imu_proto_class()
        n_total = len(order)
        for n_done, o in enumerate(order):
            if progress is not None and n_done % 20000 == 0:
                progress(n_done, n_total)
            k, i, t = int(all_k[o]), int(all_i[o]), int(all_t[o])
            g, a = g_all[k][i], a_all[k][i]
            stamp = t + stamp_offset_ns if write_stamps else 0
            if encoding == "ros2":
                data = _cdr_imu_encode(stamp, frames[k], g, a)
            elif encoding == "json":
                m = {"frame_id": frames[k], "angular_velocity": {"x": float(g[0]), "y": float(g[1]), "z": float(g[2])},
                     "linear_acceleration": {"x": float(a[0]), "y": float(a[1]), "z": float(a[2])},
                     "gyro_units": gyro_units, "acc_units": acc_units}
                if write_stamps:
                    m["timestamp"] = {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000}
                data = json.dumps(m, separators=(",", ":")).encode()
            else:
                m = cls(timestamp_ns=stamp, frame_id=frames[k], gyro_units=gyro_units, acc_units=acc_units)
                m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in g)
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in a)
                data = m.SerializeToString()
            w.add_message(chans[k], log_time=t, data=data, publish_time=t, sequence=seqs[k])
            seqs[k] += 1
        if progress is not None:
            progress(n_total, n_total)
        if write_channels and rec.channels:
            ssid = w.register_schema(SCALAR_JSON_SCHEMA_NAME, "jsonschema", json.dumps(SCALAR_JSON_SCHEMA).encode())
            for name, (tc, vc) in rec.channels.items():
                cid = w.register_channel(SCALAR_TOPIC_PREFIX + name, "json", ssid)
                tns = to_ns(tc)
                for seq, (t, v) in enumerate(zip(tns.tolist(), np.asarray(vc, dtype=float).tolist())):
                    m = {"value": v}
                    if write_stamps:
                        m["timestamp"] = {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000}
                    w.add_message(cid, log_time=t, publish_time=t, sequence=seq, data=json.dumps(m, separators=(",", ":")).encode())
        subj = subject_to_metadata(rec.subject)
        if subj:
            w.add_metadata(METADATA_NAME, subj)
        w.add_metadata(SENSORS_METADATA_NAME, {
            (imu.frame_id if sum(i.topic == imu.topic for i in rec.imus) > 1 and imu.frame_id else imu.topic): json.dumps({"side": imu.side, "segment": imu.segment, "ml_axis": imu.ml_axis, "ml_sign": imu.ml_sign,
                                   "long_axis": imu.long_axis, "long_sign": imu.long_sign})
            for imu in rec.imus})
        for name, md in (metadata or {}).items():
            w.add_metadata(name, {str(k): str(v) for k, v in md.items()})
        w.finish()


def iter_decoded(path: str | os.PathLike, *, recover: bool = False):
    """Yield ``(topic, log_time_ns, message)`` for every message of any channel, decoded with the
    mcap-ros2-support (ros2msg/cdr), mcap-protobuf-support (protobuf) or json decoders; messages of
    encodings none of them reads are yielded as raw bytes. For inspection and tests, not speed."""
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory as PbFactory
    from mcap_ros2.decoder import DecoderFactory as RosFactory

    ros, pb = RosFactory(), PbFactory()
    for f in _mcap_files(os.fspath(path)):
        st = _open_state(f)
        cache: dict[int, object] = {}
        for cid, log_time, data in iter_records(f, st, recover=recover):
            ch = st.channels[cid]
            if cid not in cache:
                sc = st.schemas.get(ch.schema_id)
                msc = Schema(id=sc.id, name=sc.name, encoding=sc.encoding, data=sc.data) if sc else None
                dec = None
                try:
                    dec = ros.decoder_for(ch.message_encoding, msc) or pb.decoder_for(ch.message_encoding, msc)
                except Exception as exc:
                    raise IngestError(f"{f}: channel {ch.topic}: schema {sc.name if sc else None!r} cannot be loaded ({exc})") from None
                if dec is None and ch.message_encoding == "json":
                    dec = lambda b: json.loads(bytes(b))  # noqa: E731
                cache[cid] = dec
            dec = cache[cid]
            yield ch.topic, log_time, (dec(bytes(data)) if dec else bytes(data))


def iter_imu_messages(path: str | os.PathLike, *, recover: bool = False):
    """Stream the IMU messages of an MCAP file (or rosbag2 folder) without keeping them: yields
    ``(topic, log_time_ns, stamp_ns, gyro_xyz, acc_xyz)`` in file order, in the units the channel
    declares (see `read_mcap` for SI conversion, time base and resampling). Memory stays at one
    chunk, however long the file."""
    for f in _mcap_files(os.fspath(path)):
        st = _open_state(f)
        decs: dict[int, _ImuDecoder | None] = {}
        for cid, log_time, data in iter_records(f, st, recover=recover):
            dec = decs.get(cid, False)
            if dec is False:
                ch = st.channels.get(cid)
                if ch is None:
                    raise IngestError(f"{f}: message on channel id {cid} before (or without) its Channel record; corrupt or non-conforming MCAP")
                sc = st.schemas.get(ch.schema_id)
                kind = classify_channel(ch, sc)
                dec = decs[cid] = _ImuDecoder(kind, ch, sc, f) if kind else None
            if dec is None:
                continue
            try:
                stamp, _frame, gx, gy, gz, ax, ay, az = dec.decode(data)
            except Exception:
                continue
            yield dec.ch.topic, log_time, stamp, (gx, gy, gz), (ax, ay, az)
