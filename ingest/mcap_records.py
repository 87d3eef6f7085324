"""MCAP record walking: framing, chunk decompression and CRC checks, with recovery.

The `mcap` library frames records and checks CRCs too, but it cannot keep the complete records
of a file cut inside a chunk, nor skip a chunk whose CRC fails and go on; this walker does both
(tests/test_ingest_mcap_records.py checks it record by record against ``mcap.StreamReader``).
One record, or one decompressed chunk, is in memory at a time. Every chunk's CRC is checked (and
the data-section CRC when the writer stored one); a chunk that fails is never used: by default the
walk stops with an `IngestError`, with ``recover=True`` the chunk is skipped and reported in
``ScanState.damage``. A file that ends early keeps every complete record before the cut.
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import IngestError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_STATISTICS = 0x07, 0x08, 0x09, 0x0A, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
RECORD_SIZE_LIMIT = 1 << 31
_SKIPPED_OPS = frozenset({OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_METADATA_INDEX, OP_SUMMARY_OFFSET}
                         | set(range(0x80, 0x100)))
_MSG_HEAD = struct.Struct("<HIQQ")
_OPLEN = struct.Struct("<BQ")
_REFUSE = "; refusing to return possibly wrong data"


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


def _decompress_partial(compression: str, data: bytes) -> bytes | None:
    """What can be decompressed of a chunk's data cut short (zstd and lz4 decode block by block)."""
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    return None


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

    def add_schema(self, body) -> None:
        s = _parse_schema(body)
        self.schemas.setdefault(s.id, s)

    def add_channel(self, body) -> None:
        c = _parse_channel(body)
        self.channels.setdefault(c.id, c)


def mcap_files(path: str) -> list[str]:
    """The .mcap files of `path`: the file itself, or a rosbag2 folder's split files in order."""
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"), key=lambda f: (len(f.stem), f.stem))
        if not files:
            raise IngestError(f"{path}: directory holds no .mcap file (expected a rosbag2 folder or an .mcap file)")
        return [str(f) for f in files]
    return [str(p)]


def open_state(path: str) -> ScanState:
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise IngestError(f"{path}: cannot open ({exc.strerror})") from None
    return ScanState(path=path, file_size=size)


def _check_magic(name: str, size: int, magic: bytes) -> None:
    if size == 0:
        raise IngestError(f"{name}: empty file (0 bytes); expected an MCAP file starting with the MCAP magic")
    if magic != MAGIC:
        if MAGIC.startswith(magic):
            raise IngestError(f"{name}: file ends inside the MCAP magic ({len(magic)} bytes); nothing to read")
        raise IngestError(f"{name}: not an MCAP file (starts with {magic[:8]!r}; expected the MCAP magic {MAGIC!r})")


class MessageBatch:
    """A run of consecutive Message records of one size inside a chunk (`iter_records` with
    ``batches=True``): ``channel_id`` (k,) uint16, ``log_time`` (k,) uint64, ``data`` (k, size)
    uint8 (a view of the decompressed chunk), in file order."""

    __slots__ = ("channel_id", "log_time", "data")

    def __init__(self, channel_id, log_time, data):
        self.channel_id, self.log_time, self.data = channel_id, log_time, data

    def __len__(self) -> int:
        return self.channel_id.size

    def messages(self):
        """The batch as `iter_records` yields it without batches: ``(channel_id, log_time_ns, data)``."""
        w = self.data.shape[1]
        mv = memoryview(np.ascontiguousarray(self.data).reshape(-1))
        for k, (cid, t) in enumerate(zip(self.channel_id.tolist(), self.log_time.tolist())):
            yield cid, t, mv[k * w:(k + 1) * w]


_BATCH_MIN = 8
_BATCH_MAX = 4096


def _message_run(raw, i: int, n: int, length: int) -> MessageBatch | None:
    """The Message records of `length` starting at byte `i` of chunk data `raw`, as one batch, if
    at least `_BATCH_MIN` records of that same size follow each other there (checked: opcode and
    length field of each); else None. Chunks of one sensor type (a fixed-size CDR message) are
    nearly all one such run, which numpy then frames and decodes without a Python step per message."""
    size = 9 + length
    m = min((n - i) // size, _BATCH_MAX)
    if m < _BATCH_MIN or length < 22:
        return None
    v = np.frombuffer(raw, dtype=np.uint8, count=m * size, offset=i).reshape(m, size)
    ok = (v[:, 0] == OP_MESSAGE) & (np.ascontiguousarray(v[:, 1:9]).view("<u8")[:, 0] == length)
    run = m if ok.all() else int(np.argmin(ok))
    if run < _BATCH_MIN:
        return None
    v = v[:run]
    return MessageBatch(np.ascontiguousarray(v[:, 9:11]).view("<u2")[:, 0], np.ascontiguousarray(v[:, 15:23]).view("<u8")[:, 0],
                        v[:, 31:])


def iter_records(path: str, state: ScanState, *, recover: bool = False, validate_crcs: bool = True, batches: bool = False):
    """Yield ``(channel_id, log_time_ns, data)`` for every readable message, in file order,
    updating `state` (schemas, channels, metadata, damage). Raises IngestError for a file that is
    not an MCAP, a corrupt record, or (unless `recover`) a chunk that fails its CRC.
    ``batches=True``: runs of same-size messages inside a chunk come as one `MessageBatch`
    instead (same messages, same order, same `state` updates)."""
    size = state.file_size
    with open(path, "rb", buffering=1 << 20) as fh:
        magic = fh.read(8)
        _check_magic(path, size, magic)
        pos = 8
        crc = zlib.crc32(magic) if validate_crcs else None
        in_data = True
        while True:
            head = fh.read(9)
            if len(head) < 9:
                if not (len(head) == 0 and state.complete):
                    state.truncated_at = pos
                break
            op, length = _OPLEN.unpack(head)
            if length > RECORD_SIZE_LIMIT or pos + 9 + length > size:
                yield from _overrun(fh, state, pos, op, length, in_data, recover)
                break
            if op == 0 or 0x10 <= op < 0x80:
                raise IngestError(f"{path}: unknown record opcode 0x{op:02x} at byte {pos}; the file is corrupt (expected MCAP records)")
            if op in _SKIPPED_OPS:
                if in_data:
                    crc = _skip_record(fh, head, length, crc)
                else:
                    _skip_record(fh, head, length, None)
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
                    yield _top_level_message(state, body, length)
                elif op == OP_CHUNK:
                    state.n_chunks += 1
                    yield from _iter_chunk(body, rec_pos, state, recover=recover, validate_crcs=validate_crcs, batches=batches)
                elif op == OP_DATA_END:
                    in_data = False
                    _check_data_crc(state, body, crc, recover)
                elif op == OP_FOOTER:
                    state.complete = True
                    if fh.read(8) != MAGIC:
                        state.damage.append(f"{path}: file is truncated or damaged after its footer (closing MCAP magic "
                                            f"missing); every message was recovered ({state.n_messages})")
                    break
                else:
                    _other_record(state, op, body)
            except (struct.error, UnicodeDecodeError, IndexError) as exc:
                raise IngestError(f"{path}: malformed record (opcode 0x{op:02x}) at byte {rec_pos}: {exc}; the file is corrupt") from None
    if state.truncated_at is not None:
        state.damage.append(_truncation_report(state, in_data))


def _skip_record(fh, head: bytes, length: int, crc):
    """Stream past a record the reader does not need (attachments, indexes) in pieces, so a large
    attachment never sits in memory; still covered by the data CRC (returned updated)."""
    if crc is not None:
        crc = zlib.crc32(head, crc)
    left = length
    while left:
        piece = fh.read(min(left, 1 << 20))
        if crc is not None:
            crc = zlib.crc32(piece, crc)
        left -= len(piece)
    return crc


def _top_level_message(state: ScanState, body, length: int):
    cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(body, 0)
    if state.first_log_time is None:
        state.first_log_time = log_time
    state.n_messages += 1
    state.message_bytes += length
    state.message_counts[cid] = state.message_counts.get(cid, 0) + 1
    return cid, log_time, body[22:]


def _other_record(state: ScanState, op: int, body) -> None:
    """Schema, Channel, Metadata, Header and Statistics records into `state`."""
    if op == OP_SCHEMA:
        state.add_schema(body)
    elif op == OP_CHANNEL:
        state.add_channel(body)
    elif op == OP_METADATA:
        state.metadata.append(_parse_metadata(body))
    elif op == OP_HEADER:
        b = _Buf(body)
        state.profile, state.library = b.string(), b.string()
    elif op == OP_STATISTICS:
        state.stats_counts = _parse_statistics(body)


def _check_data_crc(state: ScanState, body, crc, recover: bool) -> None:
    stored = struct.unpack_from("<I", body, 0)[0] if len(body) >= 4 else 0
    if crc is not None and stored != 0 and stored != crc:
        msg = (f"{state.path}: data section CRC mismatch (stored 0x{stored:08x}, computed 0x{crc:08x}); "
               f"some record outside the checked chunks is corrupt")
        if not recover:
            raise IngestError(msg + _REFUSE)
        state.damage.append(msg)


def _overrun(fh, state: ScanState, pos: int, op: int, length: int, in_data: bool, recover: bool):
    """A record whose length runs past the end of the file (a cut file: keep the complete records
    of a cut chunk) or past the size limit (corrupt)."""
    name, size = state.path, state.file_size
    if pos + 9 + length <= size:
        raise IngestError(f"{name}: record at byte {pos} claims {length} bytes (limit {RECORD_SIZE_LIMIT}); corrupt file")
    here = fh.tell()
    fh.seek(size - 8)
    intact_end = size - 8 > pos and fh.read(8) == MAGIC
    fh.seek(here)
    if intact_end:  # the file ends properly, so this length field itself is corrupt
        msg = (f"{name}: record at byte {pos} (opcode 0x{op:02x}) claims {length} bytes, past the end of the file, "
               f"although the file ends with the closing MCAP magic: a corrupt record length")
        if not recover:
            raise IngestError(msg + _REFUSE)
        state.damage.append(msg + "; reading stopped there")
        return
    state.truncated_at = pos
    if op == OP_CHUNK and in_data:
        yield from _iter_partial_chunk(fh.read(size - pos - 9), state)


def _truncation_report(state: ScanState, in_data: bool) -> str:
    name, size = state.path, state.file_size
    lost_bytes = size - state.truncated_at
    if not in_data:
        return (f"{name}: file is truncated at byte {size}, inside its summary section (record at byte {state.truncated_at}); "
                f"every message was recovered ({state.n_messages}), only the index/statistics are lost")
    if state.partial_chunk_messages:
        what = (f"the chunk starting at byte {state.truncated_at} is incomplete ({lost_bytes} byte(s) of it present): "
                f"{state.partial_chunk_messages} message(s) recovered from it (complete records only; its CRC cannot "
                f"be checked) and the rest of it lost")
    else:
        avg = state.message_bytes / state.n_messages if state.n_messages else 0
        est = f" (about {max(1, round(lost_bytes / avg))} message(s))" if avg else ""
        what = (f"the record starting at byte {state.truncated_at} is incomplete and its {lost_bytes} byte(s){est} "
                f"are unreadable")
    return (f"{name}: file is truncated at byte {size}: {what}; the summary section is missing; recovered the "
            f"{state.n_messages} message(s) before the cut, anything recorded after it is gone")


def _iter_chunk(body, rec_pos, state: ScanState, *, recover, validate_crcs, batches=False):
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
    if (yield from _chunk_records(raw, state, partial=False, batches=batches)) is False:
        return bad("a record inside runs past its end")


def _iter_partial_chunk(rest: bytes, state: ScanState):
    """Messages of a chunk cut short by truncation: decompress what is there and yield every
    complete record. Best effort: the chunk's CRC covers its whole data and cannot be checked,
    which the damage report says."""
    try:
        b = _Buf(rest)
        b.u64(); b.u64(); b.u64(); b.u32()
        compression = b.string()
        b.u64()
        raw = _decompress_partial(compression, bytes(rest[b.i :]))
    except Exception:
        return
    if raw is None:
        return
    before = state.n_messages
    try:
        yield from _chunk_records(raw, state, partial=True)
    except (struct.error, UnicodeDecodeError, IndexError):
        pass
    state.partial_chunk_messages = state.n_messages - before


def _chunk_records(raw, state: ScanState, *, partial: bool, batches: bool = False):
    """Yield the messages in decompressed chunk data (registering schemas and channels); returns
    False on a record that runs past the end (for a partial chunk: just stops there). With
    `batches`, runs of same-size messages come as `MessageBatch` objects."""
    mv = memoryview(raw)
    i, n = 0, len(raw)
    unpack_oplen, unpack_msg = _OPLEN.unpack_from, _MSG_HEAD.unpack_from
    counts = state.message_counts
    next_try = 0 if batches else n  # byte position from which a batch is tried again
    while i < n:
        if i + 9 > n:
            return partial
        op, length = unpack_oplen(raw, i)
        j = i + 9
        if j + length > n:
            return partial
        if op == OP_MESSAGE and i >= next_try:
            b = _message_run(raw, i, n, length)
            if b is not None:
                if state.first_log_time is None:
                    state.first_log_time = int(b.log_time[0])
                ids, cnt = np.unique(b.channel_id, return_counts=True)
                for cid, c in zip(ids.tolist(), cnt.tolist()):
                    counts[cid] = counts.get(cid, 0) + c
                state.n_messages += len(b)
                state.message_bytes += len(b) * length
                yield b
                i += len(b) * (9 + length)
                continue
            next_try = i + _BATCH_MIN * (9 + length)
        if op == OP_MESSAGE:
            cid, _seq, log_time, _pub = unpack_msg(raw, j)
            if state.first_log_time is None:
                state.first_log_time = log_time
            counts[cid] = counts.get(cid, 0) + 1
            state.n_messages += 1
            state.message_bytes += length
            yield cid, log_time, mv[j + 22 : j + length]
        elif op == OP_SCHEMA:
            state.add_schema(mv[j : j + length])
        elif op == OP_CHANNEL:
            state.add_channel(mv[j : j + length])
        i = j + length
    return True
