"""The record walker (`ingest.mcap_records.iter_records`) record by record against the `mcap`
library's own StreamReader: the same messages (channel, log time, bytes), schemas, channels,
metadata, header and statistics; and, where the library stops (a file cut inside a chunk, a chunk
whose CRC fails), exactly the library's records minus the lost ones."""
from __future__ import annotations

import os

import numpy as np
import pytest
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from ingest.mcap_records import ScanState, iter_records
from ingest.mcap_write import write_imu_mcap
from ingest.synthetic import synthesize_walk


@pytest.fixture(scope="module")
def walk():
    w = synthesize_walk(n_strides=3, rate_hz=200.0, seed=11, standing_s=1.0)
    rec = w.recording
    rec.channels["pressure_left"] = (np.arange(50) / 25.0, np.linspace(0.0, 1.0, 50))
    return rec


def _walk(path, **kw):
    st = ScanState(path=str(path), file_size=os.path.getsize(path))
    msgs = [(cid, t, bytes(d)) for cid, t, d in iter_records(str(path), st, **kw)]
    return st, msgs


def _library(path):
    with open(path, "rb") as fh:
        return list(StreamReader(fh, validate_crcs=True).records)


def _chunks(path):
    with open(path, "rb") as fh:
        return [r for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk)]


def _lib_messages(records):
    return [(m.channel_id, m.log_time, bytes(m.data)) for m in records if isinstance(m, Message)]


def _unchunked_file(path):
    """An unchunked MCAP with an attachment and a metadata record, written by the library."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, use_chunking=False, enable_data_crcs=True)
        w.start(profile="", library="test")
        sid = w.register_schema("raw", "", b"")
        cid = w.register_channel("/raw", "bytes", sid, metadata={"k": "v"})
        w.add_attachment(log_time=5, create_time=5, name="a.bin", media_type="application/octet-stream", data=b"\x07" * 3000)
        for i in range(40):
            w.add_message(cid, log_time=1000 + i, publish_time=1000 + i, data=bytes([i]) * (i + 1), sequence=i)
        w.add_metadata("note", {"a": "1"})
        w.finish()


@pytest.mark.parametrize("encoding,compression", [("ros2", "zstd"), ("ros2", "lz4"), ("json", "none"), ("protobuf", "zstd"), ("raw", "")])
def test_walk_matches_the_library_record_by_record(tmp_path, walk, encoding, compression):
    p = tmp_path / "f.mcap"
    if encoding == "raw":
        _unchunked_file(p)
    else:
        write_imu_mcap(p, walk, encoding=encoding, compression=compression, chunk_size=16 * 1024, metadata={"extra": {"x": "1"}})
    st, msgs = _walk(p)
    lib = _library(p)
    assert msgs == _lib_messages(lib) and len(msgs) > 0
    assert {k: (s.name, s.encoding, s.data) for k, s in st.schemas.items()} == \
        {r.id: (r.name, r.encoding, r.data) for r in lib if isinstance(r, Schema)}
    assert {k: (c.schema_id, c.topic, c.message_encoding, c.metadata) for k, c in st.channels.items()} == \
        {r.id: (r.schema_id, r.topic, r.message_encoding, r.metadata) for r in lib if isinstance(r, Channel)}
    assert st.metadata == [(r.name, r.metadata) for r in lib if isinstance(r, Metadata)]
    (stats,) = [r for r in lib if isinstance(r, Statistics)]
    assert st.stats_counts == stats.channel_message_counts == st.message_counts
    (header,) = [r for r in lib if isinstance(r, Header)]
    assert (st.profile, st.library) == (header.profile, header.library)
    assert st.n_chunks == len(_chunks(p)) and (st.n_chunks > 3 or encoding == "raw")
    assert st.complete and st.damage == [] and st.truncated_at is None


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_cut_file_keeps_exactly_the_complete_records_before_the_cut(tmp_path, walk, compression):
    p = tmp_path / "f.mcap"
    write_imu_mcap(p, walk, compression=compression, chunk_size=64 * 1024)
    full = _lib_messages(_library(p))
    chunks = _chunks(p)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(Exception):  # the library gives up on the cut file
        _library(cut)
    st, msgs = _walk(cut)
    assert msgs == full[: len(msgs)]  # a prefix of the library's messages, byte for byte
    before_cut = sum(len([r for r in breakup_chunk(c) if isinstance(r, Message)]) for c in chunks[: st.n_chunks])
    assert len(msgs) >= before_cut  # every message of every whole chunk, plus what the cut chunk keeps
    if compression == "none":  # uncompressed: every complete record of the cut chunk is kept
        assert st.partial_chunk_messages > 0
    assert st.truncated_at is not None and "truncated" in st.damage[-1]


def test_a_chunk_failing_its_crc_is_skipped_and_the_rest_kept(tmp_path, walk):
    p = tmp_path / "f.mcap"
    write_imu_mcap(p, walk, compression="none", chunk_size=16 * 1024)
    full = _lib_messages(_library(p))
    chunks = _chunks(p)
    data = bytearray(p.read_bytes())
    k = 2  # flip one byte inside chunk k's message data
    start = data.index(chunks[k].data)
    data[start + len(chunks[k].data) // 2] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(Exception):  # the library stops at the CRC failure
        _library(bad)
    lost = [(m.channel_id, m.log_time, bytes(m.data)) for m in breakup_chunk(chunks[k]) if isinstance(m, Message)]
    st, msgs = _walk(bad, recover=True)
    assert msgs == [m for m in full if m not in lost] and len(lost) > 0
    assert st.n_bad_chunks == 1 and "CRC mismatch" in st.damage[0]

