"""Reading MCAP IMU logs into a Recording: scan, stream and read (record walk in `mcap_records`,
message decoding in `mcap_decode`).

The sensor time base is chosen by ``time_source``: ``"header"`` (the message's own stamp),
``"log"`` (MCAP log time) or ``"auto"`` (header stamps where every IMU message has a non-zero
one, else log time); the choice is recorded in each ImuRecording (``time_source``) and in
``Recording.metadata["time_source"]``. Only the decoded samples are kept (8 doubles per message),
so memory does not grow with the file length otherwise.
"""
from __future__ import annotations

import json
import os
from array import array
from dataclasses import dataclass, field

import numpy as np

from .build import build_imu
from .errors import IngestError
from .imu_schema import JSON_SCHEMA_NAME, SCALAR_JSON_SCHEMA_NAME, SCALAR_TOPIC_PREFIX, SENSORS_METADATA_NAME
from .mcap_decode import _cdr_imu_fast, _ImuDecoder, classify_channel, decode_scalar, imu_channel_problem
from .mcap_records import MessageBatch, ScanState, iter_records, mcap_files, open_state
from .records import ImuRecording, Recording, TimeOrigin
from .sensors import SensorSpec, guess_gyro_units, load_sensor_map, lookup
from .subject import METADATA_NAME, apply_overrides, subject_from_metadata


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


def scan_mcap(path: str | os.PathLike, *, recover: bool = True) -> McapScan:
    """Every channel of an MCAP file (or rosbag2 folder) with its schema and message count,
    without decoding messages; damage is reported, not raised, unless nothing can be read."""
    path = os.fspath(path)
    channels: dict[tuple[str, str], ChannelSummary] = {}
    metadata: dict[str, dict[str, str]] = {}
    damage, warnings, n_msgs, n_chunks = [], [], 0, 0
    profile = library = ""
    for f in mcap_files(path):
        st = open_state(f)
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


def _unknown_channel(f: str, cid: int) -> IngestError:
    return IngestError(f"{f}: message on channel id {cid} before (or without) its Channel record; corrupt or non-conforming MCAP")


@dataclass
class _Samples:
    """What `read_mcap` collects over all files: per (topic, frame_id) an array of
    ``[log_s, stamp_ns - base_stamp, gx, gy, gz, ax, ay, az]`` rows, per scalar channel
    ``[log_ns - base_log, stamp_ns - base_stamp, value]`` rows, and what went wrong."""

    bufs: dict[tuple[str, str], array] = field(default_factory=dict)  # one topic may carry several sensors
    imu_topics: set[str] = field(default_factory=set)
    decoders: dict[tuple, _ImuDecoder] = field(default_factory=dict)
    bad_msgs: dict[str, tuple[int, str]] = field(default_factory=dict)
    scalars: dict[str, array] = field(default_factory=dict)
    bad_scalars: dict[str, int] = field(default_factory=dict)
    zero_stamps: dict[tuple[str, str], int] = field(default_factory=dict)
    other_channels: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    damage: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    base_log: int | None = None
    base_stamp: int | None = None
    keep: frozenset | None = None
    """Indices (in order of first message) of the sensors whose rows are kept; None: all. Each other
    sensor's buffer holds one value a message, ``log_s · 1e9 − stamp`` (what `log_clock` takes the
    median of), so the time base is the whole file's while one sensor's samples are in memory."""
    lat_only: set = field(default_factory=set)
    reserve: dict = field(default_factory=dict)
    """Sensor index → its message count, known from an earlier pass: its row buffer is allocated
    whole at once and filled (``fill``), not grown (growing it by reallocation leaves the old
    blocks free in the C heap, up to twice its size resident while a long log is read)."""
    fill: dict = field(default_factory=dict)

    def new_buf(self, key) -> array:
        """The buffer of a sensor met for the first time (rows, or latencies only: see `keep`)."""
        i = len(self.bufs)
        if self.keep is not None and i not in self.keep:
            buf = self.bufs[key] = array("d")
            self.lat_only.add(key)
        elif i in self.reserve:
            buf = self.bufs[key] = array("d", [0.0]) * (8 * int(self.reserve[i]))
            self.fill[key] = 0
        else:
            buf = self.bufs[key] = array("d")
        return buf

    def put_rows(self, key, rows: np.ndarray) -> None:
        """Append message rows (m, 8) to a reserved buffer (extended past its reserve if need be)."""
        buf, p = self.bufs[key], self.fill[key]
        m = rows.size
        if p + m <= len(buf):
            np.frombuffer(buf, dtype=float)[p:p + m] = rows.reshape(-1)
        else:
            del buf[p:]
            buf.frombytes(rows.tobytes())
        self.fill[key] = p + m

    def close_reserved(self) -> None:
        """Cut the reserved buffers to what was written."""
        for key, p in self.fill.items():
            del self.bufs[key][p:]
        self.fill.clear()

    def n_rows(self, key) -> int:
        """Messages decoded for sensor `key`."""
        return len(self.bufs[key]) if key in self.lat_only else len(self.bufs[key]) // 8

    def entry(self, f: str, st: ScanState, cid: int):
        """How messages of channel `cid` are handled: None (skipped), ``("scalar", name, buffer)``
        or ``[decoder, topic, last frame_id, its buffer]`` for an IMU channel."""
        ch = st.channels.get(cid)
        if ch is None:
            raise _unknown_channel(f, cid)
        sc = st.schemas.get(ch.schema_id)
        kind = classify_channel(ch, sc)
        if kind is None:
            if sc is not None and sc.name == SCALAR_JSON_SCHEMA_NAME and ch.message_encoding == "json":
                name = ch.topic[len(SCALAR_TOPIC_PREFIX):] if ch.topic.startswith(SCALAR_TOPIC_PREFIX) else ch.topic
                return ("scalar", name, self.scalars.setdefault(name, array("d")))
            return None
        dkey = (ch.topic, sc.name, sc.encoding, ch.message_encoding)
        dec = self.decoders.get(dkey)
        if dec is None:
            other = next((k[1] for k in self.decoders if k[0] == ch.topic), None)
            if other is not None:
                raise IngestError(f"{f}: channel {ch.topic}: carries two different schemas ({sc.name!r} and {other!r}); "
                                  f"expected one IMU schema per topic")
            dec = self.decoders[dkey] = _ImuDecoder(kind, ch, sc, f)
        self.imu_topics.add(ch.topic)
        return [dec, ch.topic, None, None, True]

    def add_scalar(self, ent, log_time: int, data) -> None:
        try:
            stamp, value = decode_scalar(data)
        except Exception:
            self.bad_scalars[ent[1]] = self.bad_scalars.get(ent[1], 0) + 1
            return
        if self.base_log is None:
            self.base_log = log_time
        if stamp and self.base_stamp is None:
            self.base_stamp = stamp
        ent[2].extend((float(log_time - self.base_log), float(stamp - self.base_stamp) if stamp else float("nan"), value))

    def read_file(self, f: str, recover: bool) -> ScanState:
        """Decode every IMU and scalar message of one file into the buffers (the hot loop; runs of
        same-size ROS 2 messages are decoded by `_read_batch` with numpy, `_unbatched` yields the rest).
        `base_log` / `base_stamp` are set once (None → the first value) by whichever step meets the
        first message, and held here as locals; `self.base_*` is always up to date."""
        st = open_state(f)
        ents: dict[int, list | tuple | None] = {}
        fast, bufs, zero_stamps = _cdr_imu_fast, self.bufs, self.zero_stamps
        base_log, base_stamp = self.base_log, self.base_stamp
        for cid, log_time, data in self._unbatched(f, st, ents, recover):
            ent = ents.get(cid, False)
            if ent is False:
                ent = ents[cid] = self.entry(f, st, cid)
            if ent is None:
                continue
            if ent.__class__ is tuple:  # auxiliary scalar channel
                self.add_scalar(ent, log_time, data)
                continue
            dec = ent[0]
            try:
                out = fast(data) if dec.fast_ready else None
                if out is None:
                    out = dec.decode(data)
            except IngestError:
                raise
            except Exception as exc:
                n, first = self.bad_msgs.get(ent[1], (0, f"{type(exc).__name__}: {exc}"))
                self.bad_msgs[ent[1]] = (n + 1, first)
                continue
            stamp, frame, gx, gy, gz, ax, ay, az = out
            if base_log is None:  # perhaps set meanwhile by a batch or a scalar message
                base_log = self.base_log
                if base_log is None:
                    base_log = self.base_log = log_time
            if frame != ent[2] or ent[3] is None:
                key = (ent[1], frame)
                buf = bufs.get(key)
                if buf is None:
                    buf = self.new_buf(key)
                ent[2], ent[3], ent[4] = frame, buf, 0 if key in self.lat_only else (2 if key in self.fill else 1)
            if stamp:
                if base_stamp is None:
                    base_stamp = self.base_stamp
                    if base_stamp is None:
                        base_stamp = self.base_stamp = stamp
                st_rel = float(stamp - base_stamp)
            else:
                key = (ent[1], frame)
                zero_stamps[key] = zero_stamps.get(key, 0) + 1
                st_rel = float("nan")
            if ent[4] == 1:
                ent[3].extend(((log_time - base_log) * 1e-9, st_rel, gx, gy, gz, ax, ay, az))
            elif ent[4] == 2:  # a reserved buffer
                self.put_rows((ent[1], frame), np.array(((log_time - base_log) * 1e-9, st_rel, gx, gy, gz, ax, ay, az)))
            else:  # a sensor not kept: its latency only (`keep`), by `log_clock`'s own operations (× 1e-9 then × 1e9: bit for bit)
                ent[3].append((log_time - base_log) * 1e-9 * 1e9 - st_rel)
        return st

    def _unbatched(self, f: str, st: ScanState, ents: dict, recover: bool):
        """The messages of `f` that `_read_batch` does not decode, one by one, in file order:
        ``(channel_id, log_time_ns, data)``."""
        for item in iter_records(f, st, recover=recover, batches=True):
            if item.__class__ is MessageBatch:
                if not self._read_batch(f, st, ents, item):
                    yield from item.messages()
            else:
                yield item

    def _read_batch(self, f: str, st: ScanState, ents: dict, b: MessageBatch) -> bool:
        """Decode a batch of messages at once when every one is a ROS 2 IMU message of a channel
        whose CDR fast path has been checked (`_ImuDecoder.fast_ready`) or of a skipped channel,
        with the fixed little-endian layout of `_cdr_imu_fast`. Returns False (nothing done) for
        anything else: the caller then takes the messages one by one, so the rows and every
        counter are exactly those of the per-message loop."""
        ids = np.unique(b.channel_id).tolist()
        topic_of = {}
        for cid in ids:
            ent = ents.get(cid, False)
            if ent is False:
                ent = ents[cid] = self.entry(f, st, cid)
            if ent is None:
                continue
            if ent.__class__ is tuple or ent[0].kind != "ros2" or not ent[0].fast_ready:
                return False
            topic_of[cid] = ent[1]
        keep = np.isin(b.channel_id, list(topic_of)) if len(topic_of) < len(ids) else slice(None)
        d = b.data[keep]
        cids = b.channel_id[keep]
        if d.shape[0] == 0:
            return True
        width = d.shape[1]
        if width < 16 or not ((d[:, 0] == 0) & (d[:, 1] == 1)).all():
            return False
        slen = np.ascontiguousarray(d[:, 12:16]).view("<u4")[:, 0].astype(np.int64)
        pos = 4 + ((12 + slen + 7) & ~7) + 13 * 8  # angular_velocity, as in _cdr_imu_fast
        if slen.min() < 1 or (pos + 15 * 8).max() > width:
            return False
        vals = np.empty((d.shape[0], 15))
        for p in np.unique(pos).tolist():
            rows = pos == p
            vals[rows] = np.ascontiguousarray(d[rows, p:p + 120]).view("<f8")
        stamp = np.ascontiguousarray(d[:, 4:8]).view("<i4")[:, 0].astype(np.int64) * 1_000_000_000 + \
            np.ascontiguousarray(d[:, 8:12]).view("<u4")[:, 0].astype(np.int64)
        log = b.log_time[keep].astype(np.int64)
        if self.base_log is None:
            self.base_log = int(log[0])
        has = stamp != 0
        if self.base_stamp is None and has.any():
            self.base_stamp = int(stamp[np.argmax(has)])
        st_rel = np.where(has, (stamp - (self.base_stamp or 0)).astype(float), np.nan)
        log_s = (log - self.base_log).astype(float) * 1e-9
        # frame_id of each message (one per sensor, usually a handful of distinct strings) as a code
        frame_names: list[str] = []
        fcode = np.empty(d.shape[0], dtype=np.int64)
        for n in np.unique(slen).tolist():
            rows = np.flatnonzero(slen == n)
            if n > 1:
                fb = np.ascontiguousarray(d[rows, 16:16 + n - 1]).view(np.dtype((np.void, n - 1)))[:, 0]
                uniq, inv = np.unique(fb, return_inverse=True)
                names = [bytes(u).decode("utf-8", "replace") for u in uniq.tolist()]
            else:
                names, inv = [""], np.zeros(rows.size, dtype=np.int64)
            fcode[rows] = np.array([len(frame_names) + j for j in range(len(names))])[inv.reshape(-1)]
            frame_names += names
        code = cids.astype(np.int64) * (len(frame_names) + 1) + fcode
        rows_all = np.column_stack([log_s, st_rel, vals[:, 0:3], vals[:, 12:15]])
        uc, first = np.unique(code, return_index=True)
        for c in uc[np.argsort(first)].tolist():
            sel = code == c
            key = (topic_of[c // (len(frame_names) + 1)], frame_names[c % (len(frame_names) + 1)])
            buf = self.bufs.get(key)
            if buf is None:
                buf = self.new_buf(key)
            if key in self.lat_only:  # the same operations as `log_clock` on the rows
                d = log_s[sel] * 1e9
                d -= st_rel[sel]
                buf.frombytes(d.tobytes())
            elif key in self.fill:
                self.put_rows(key, rows_all[sel])
            else:
                buf.frombytes(rows_all[sel].tobytes())
            z = int((~has[sel]).sum())
            if z:
                self.zero_stamps[key] = self.zero_stamps.get(key, 0) + z
        return True

    def summarize_file(self, f: str, st: ScanState) -> None:
        """One file's damage, non-IMU channels, metadata and lost-message counts."""
        self.damage += st.damage
        self.warnings += st.warnings
        for ch in st.channels.values():
            sc = st.schemas.get(ch.schema_id)
            if classify_channel(ch, sc) is None:
                self.other_channels[ch.topic] = f"{sc.name if sc else 'no schema'}, {ch.message_encoding}"
                prob = imu_channel_problem(ch, sc)
                if prob and prob not in self.problems:
                    self.problems.append(prob)
        for name, md in st.metadata:
            self.metadata.setdefault(name, {}).update(md)
        for cid, expected in (st.stats_counts or {}).items():
            got = st.message_counts.get(cid, 0)
            ch = st.channels.get(cid)
            if got < expected and ch is not None:
                self.damage.append(f"{f}: channel {ch.topic}: {expected - got} of {expected} message(s) could not be read")

    def nonempty(self, label: str) -> dict[tuple[str, str], array]:
        """The sensors that hold samples; raises IngestError when none does or a channel is unreadable."""
        self.close_reserved()
        bufs = self.bufs
        if self.problems and not any(len(b) for b in bufs.values()):
            raise IngestError(f"{label}: {self.problems[0]}")
        for topic, (n, first) in self.bad_msgs.items():
            total = n + sum(self.n_rows(k) for k in bufs if k[0] == topic)
            msg = f"{label}: channel {topic}: {n} of {total} message(s) could not be decoded (first: {first})"
            if n == total:
                raise IngestError(msg + "; expected IMU messages matching the channel's schema")
            self.damage.append(msg + "; skipped")
        nonempty = {t: b for t, b in bufs.items() if len(b)}
        if nonempty:
            return nonempty
        if self.imu_topics:
            raise IngestError(f"{label}: IMU channel(s) {', '.join(sorted(self.imu_topics))} hold no messages; expected IMU samples")
        found = ", ".join(f"{t} ({s})" for t, s in sorted(self.other_channels.items())) or "none"
        extra = f" ({self.damage[0]})" if self.damage else ""
        raise IngestError(f"{label}: no IMU channel (channels found: {found}){extra}; expected a channel with schema "
                          f"sensor_msgs/msg/Imu (ros2msg/cdr), {JSON_SCHEMA_NAME} (JSON) or a protobuf IMU message")

    def time_base(self, label: str, time_source: str, nonempty) -> tuple[str, str]:
        """The chosen time base ("header" or "log") and why."""
        missing = [t for t in nonempty if self.zero_stamps.get(t)]
        if time_source == "auto":
            if not missing and self.base_stamp is not None:
                return "header", "auto: every IMU message has a header stamp"
            return "log", "auto: header stamps missing (zero), using MCAP log time"
        if time_source == "header" and missing:
            raise IngestError(f"{label}: channel {missing[0][0]}: {self.zero_stamps[missing[0]]} message(s) without a header stamp; "
                              f"time_source='header' needs one in every message (use 'log' or 'auto')")
        return time_source, "requested"

    def log_clock(self, chosen: str, nonempty) -> tuple[int | None, int]:
        """``(header_offset_ns, start_ns)``: the clock of every time is MCAP log time / 1e9.
        Header-stamped samples keep their stamps' spacing and are moved onto the log clock by the
        median of (log time - header stamp) over all IMU messages, so the same instant has the
        same number whichever time source is used, and a logger whose stamps lag log time is not
        shifted early."""
        if chosen != "header":
            return None, self.base_log
        lat = []
        for key, b in nonempty.items():
            if key in self.lat_only:
                d = np.frombuffer(b, dtype=float)
                lat.append(np.median(d, overwrite_input=True))
                del d
                continue
            a = np.frombuffer(b, dtype=float).reshape(-1, 8)
            d = a[:, 0] * 1e9
            d -= a[:, 1]  # in place: a[:, 0] * 1e9 - a[:, 1], one temporary
            lat.append(np.median(d, overwrite_input=True))
            del a, d
        offset_ns = int(round(float(np.median(lat)))) + (self.base_log - self.base_stamp)
        return offset_ns, self.base_stamp + offset_ns


def _stored_sensor_map(label: str, s: _Samples) -> dict:
    """The sensor map the writer stored in the ``ppclmp.sensors`` metadata record."""
    specs: dict[str, dict] = {}
    for k, v in s.metadata.get(SENSORS_METADATA_NAME, {}).items():
        try:
            specs[k] = json.loads(v)
        except ValueError:
            s.warnings.append(f"{label}: metadata {SENSORS_METADATA_NAME}.{k} is not JSON; ignored")
    return load_sensor_map(specs, f"{label}: metadata {SENSORS_METADATA_NAME}") if specs else {}


def _merged_spec(smap, stored_map, names) -> SensorSpec:
    """The user's sensor map entry, falling back field by field to the stored one."""
    spec, stored = lookup(smap, *names), lookup(stored_map, *names)
    merged = SensorSpec()
    for fld in SensorSpec.__dataclass_fields__:
        v = getattr(spec, fld) if spec and getattr(spec, fld) is not None else (getattr(stored, fld) if stored else None)
        setattr(merged, fld, v)
    return merged


_COMPACT_ROWS = 65536


def _compact_rows(a: np.ndarray) -> None:
    """Move the gyro and acc columns (2..7) of the (n, 8) message rows `a` to the front of its own
    memory as (n, 6) rows, in place: rows [r0, r1) land in [6 r0, 6 r1), before any row not yet read
    (which starts at 8 r1), each block copied out before it is written."""
    flat = a.reshape(-1)
    n = a.shape[0]
    for r0 in range(0, n, _COMPACT_ROWS):
        r1 = min(n, r0 + _COMPACT_ROWS)
        flat[6 * r0:6 * r1] = a[r0:r1, 2:8].reshape(-1)  # the right side is a copy (a strided view, reshaped)


def _sensor(label: str, s: _Samples, rec: Recording, key, buf: array, chosen: str, shared: bool, specs, rate_hz) -> ImuRecording:
    """One sensor's ImuRecording from its message rows in `buf` (8 doubles a message: log time,
    stamp, gyro, acc): units, saturation, the deg/s check and the log-time latency (recorded in
    ``rec.metadata``). The gyro and acc columns are compacted in place to the front of `buf`, which
    is then shortened and becomes the record's memory (48 bytes a sample, no second copy while the
    other sensors' buffers are still held)."""
    a = np.frombuffer(buf, dtype=float).reshape(-1, 8)
    topic, frame = key
    dec = next(d for k, d in s.decoders.items() if k[0] == topic)
    merged = _merged_spec(*specs, (frame, topic) if shared else (topic, frame))
    units_source = dec.units_source or ("ROS 2 convention (REP 103: rad/s, m/s2)" if dec.kind == "ros2" else f"{JSON_SCHEMA_NAME} default (rad/s, m/s2)")
    sat = {}
    for q in ("gyro", "acc"):
        fs = dec.ch.metadata.get(f"{q}_full_scale")
        if fs:
            try:
                sat[q] = float(fs)
            except ValueError:
                s.warnings.append(f"{label}: channel {topic}: {q}_full_scale {fs!r} is not a number; ignored")
    latency = None
    if s.base_stamp is not None and np.isfinite(a[:, 1]).any():
        # log time minus sensor stamp: transport/logging latency (reported, never applied)
        # in place, the same operations as (a[:, 0] - a[:, 1] * 1e-9) + offset: one temporary
        lat = a[:, 1] * 1e-9
        np.subtract(a[:, 0], lat, out=lat)
        lat += (s.base_log - s.base_stamp) * 1e-9
        if not np.isfinite(lat).all():
            lat = lat[np.isfinite(lat)]
        lo_ms, hi_ms = lat.min() * 1e3, lat.max() * 1e3
        latency = f"log time - header stamp: median {np.median(lat, overwrite_input=True) * 1e3:.3f} ms, min {lo_ms:.3f}, max {hi_ms:.3f}"
        del lat
    time_s = np.array(a[:, 0]) if chosen == "log" else a[:, 1] * 1e-9
    n = a.shape[0]
    _compact_rows(a)
    del a
    try:
        del buf[6 * n:]  # the time columns' 16 bytes a message, freed (no view of buf is left)
    except BufferError:  # pragma: no cover - a view still held: the tail stays allocated, the values are right
        pass
    v = np.frombuffer(buf, dtype=float, count=6 * n).reshape(n, 6)
    gyro, acc = v[:, :3], v[:, 3:]
    del v
    # the deg/s check on the readings as stored (before build_imu may resample them in place)
    deg_s_max = None
    if (merged.gyro_units is None and dec.gyro_units is None) and guess_gyro_units(gyro) == "deg/s":
        deg_s_max = float(np.nanmax(np.abs(gyro)))
    imu = build_imu(path=label, topic=topic, frame_id=frame or None, time_s=time_s,
                    channel_label=f"{topic} (frame_id {frame})" if shared else None, gyro=gyro, acc=acc,
                    gyro_units=dec.gyro_units or "rad/s", acc_units=dec.acc_units or "m/s2", spec=merged, time_source=chosen,
                    rate_hz=rate_hz, units_source=units_source, saturation=sat or None, owned=True)
    del time_s, acc
    if deg_s_max is not None:
        imu.warnings.append(f"{label}: channel {topic}: gyro values up to {deg_s_max:.0f} look like deg/s, "
                            f"but rad/s is {'the ROS convention' if dec.kind == 'ros2' else 'assumed (no units declared)'}; "
                            f"declare gyro_units in the sensor map if so")
    if latency is not None:
        rec.metadata[f"latency_ms.{imu.topic}" + (f"[{frame}]" if shared else "")] = latency
    return imu


def _add_scalars(rec: Recording, s: _Samples, chosen: str, label: str, offset_ns: int | None) -> None:
    for name, buf in s.scalars.items():
        a = np.frombuffer(buf, dtype=float).reshape(-1, 3)
        if a.shape[0] == 0:
            continue
        use_stamp = chosen == "header" and np.all(np.isfinite(a[:, 1]))
        # onto the same log clock as the IMUs: stamps + the header offset, or log time itself
        t = (a[:, 1] * 1e-9 + (s.base_stamp + offset_ns) * 1e-9) if use_stamp else (a[:, 0] * 1e-9 + s.base_log * 1e-9)
        order = np.argsort(t, kind="stable")
        rec.channels[name] = (t[order], a[order, 2].copy())
    for name, n in s.bad_scalars.items():
        rec.warnings.append(f"{label}: channel {SCALAR_TOPIC_PREFIX}{name}: {n} message(s) could not be decoded; skipped")


def read_mcap(
    path: str | os.PathLike,
    *,
    sensor_map=None,
    subject_overrides=None,
    time_source: str = "auto",
    recover: bool = False,
    rate_hz: float | None = None,
    sensors=None,
) -> Recording:
    """Read every IMU channel of an MCAP file (or a split rosbag2 folder) into a Recording.

    `sensor_map` (see `ingest.sensors`) maps topic / frame_id to side, segment, axes and units;
    without it they are inferred, detected and reported. `subject_overrides` replaces subject
    fields read from the ``subject`` metadata record. `recover` skips corrupt chunks instead of
    raising (truncated tails are always recovered, with a warning). `sensors`: indices into the
    IMUs of the whole read (``read_mcap(path).imus``) to build; the others are decoded for the
    time base only (one value a message), so the result's IMUs are the whole read's, bit for bit
    (`iter_imu_recordings`)."""
    return _read_mcap(path, sensor_map=sensor_map, subject_overrides=subject_overrides, time_source=time_source,
                      recover=recover, rate_hz=rate_hz, sensors=sensors)[0]


def _read_mcap(path, *, sensor_map, subject_overrides, time_source, recover, rate_hz, sensors,
               reserve=None) -> tuple[Recording, list[int]]:
    """`read_mcap` and the message count of each IMU of the whole file (`reserve`: such counts from
    an earlier read, see `_Samples.reserve`)."""
    label = path = os.fspath(path)
    if time_source not in ("auto", "header", "log"):
        raise IngestError(f"{path}: time_source {time_source!r} (expected 'auto', 'header' or 'log')")
    smap = load_sensor_map(sensor_map)
    s = _Samples(keep=None if sensors is None else frozenset(int(i) for i in sensors), reserve=dict(reserve or {}))
    for f in mcap_files(path):
        s.summarize_file(f, s.read_file(f, recover))
    nonempty = s.nonempty(label)
    chosen, why = s.time_base(label, time_source, nonempty)
    offset_ns, start_ns = s.log_clock(chosen, nonempty)
    rec = Recording(path=label)
    rec.time_origin = TimeOrigin("mcap_log_time", int(start_ns), offset_ns,
                                 "IMU samples timed by header stamps, moved onto the log clock by header_offset_ns "
                                 "(median log time - header stamp)" if chosen == "header" else "IMU samples timed by MCAP log time")
    md_flat = {f"{name}.{k}": v for name, md in s.metadata.items() for k, v in md.items()}
    rec.metadata.update(md_flat)
    rec.metadata["time_source"] = f"{chosen} ({why})"
    rec.metadata["start_time_unix_ns"] = str(start_ns)
    rec.metadata["format"] = "mcap"
    specs = (smap, _stored_sensor_map(label, s))
    n_frames: dict[str, int] = {}
    for tp, _fr in nonempty:
        n_frames[tp] = n_frames.get(tp, 0) + 1
    n_imus = len(nonempty)
    counts = [s.n_rows(k) for k in nonempty]
    if s.keep is not None and any(not 0 <= i < n_imus for i in s.keep):
        raise IngestError(f"{label}: sensors={sorted(s.keep)}: the file has {n_imus} IMU(s) (indices 0..{n_imus - 1})")
    for key in list(nonempty):
        buf = nonempty.pop(key)
        s.bufs.pop(key, None)
        if key in s.lat_only:
            del buf
            continue
        imu = _sensor(label, s, rec, key, buf, chosen, n_frames[key[0]] > 1, specs, rate_hz)
        del buf
        imu.time_s = imu.time_s + start_ns * 1e-9  # onto the log clock (regularized above on relative time, exactly)
        rec.imus.append(imu)
        rec.warnings.extend(imu.warnings)
    rec.warnings = s.warnings + s.damage + rec.warnings + s.problems
    rec.damage = s.damage
    subj = {k.split(".", 1)[1]: v for k, v in md_flat.items() if k.startswith(METADATA_NAME + ".")}
    rec.subject = apply_overrides(subject_from_metadata(subj, f"{label}: metadata '{METADATA_NAME}'"), subject_overrides)
    _add_scalars(rec, s, chosen, label, offset_ns)
    other = {t: v for t, v in s.other_channels.items() if not v.startswith(SCALAR_JSON_SCHEMA_NAME)}
    if other:
        rec.metadata["other_channels"] = ", ".join(sorted(other))
    return rec, counts


def iter_decoded(path: str | os.PathLike, *, recover: bool = False):
    """Yield ``(topic, log_time_ns, message)`` for every message of any channel, decoded with the
    mcap-ros2-support (ros2msg/cdr), mcap-protobuf-support (protobuf) or json decoders; messages of
    encodings none of them reads are yielded as raw bytes. For inspection and tests, not speed."""
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory as PbFactory
    from mcap_ros2.decoder import DecoderFactory as RosFactory

    ros, pb = RosFactory(), PbFactory()
    for f in mcap_files(os.fspath(path)):
        st = open_state(f)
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
    for f in mcap_files(os.fspath(path)):
        st = open_state(f)
        decs: dict[int, _ImuDecoder | None] = {}
        for cid, log_time, data in iter_records(f, st, recover=recover):
            dec = decs.get(cid, False)
            if dec is False:
                ch = st.channels.get(cid)
                if ch is None:
                    raise _unknown_channel(f, cid)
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
