"""The batched MCAP decode (`ingest.mcap_records.MessageBatch`, `_Samples._read_batch`) gives
exactly what the per-message loop gives: same samples bit for bit, same metadata, warnings, damage."""
from __future__ import annotations

import numpy as np
import pytest

import ingest.mcap_records as mr
from ingest import open_recording
from ingest.mcap_io import write_imu_mcap
from ingest.records import ImuRecording, Recording
from ingest.synthetic import synthesize_walk


def _snapshot(path, **kw):
    rec = open_recording(path, **kw)
    return ([(i.topic, i.frame_id, i.time_s.tobytes(), i.gyro_rad_s.tobytes(), i.acc_m_s2.tobytes()) for i in rec.imus],
            sorted(rec.metadata.items()), list(rec.warnings), list(rec.damage), rec.time_origin,
            {k: (t.tobytes(), v.tobytes()) for k, (t, v) in rec.channels.items()})


def _both(monkeypatch, path, **kw):
    batched = _snapshot(path, **kw)
    with monkeypatch.context() as m:
        m.setattr(mr, "_BATCH_MIN", 10**9)  # never batch: the per-message loop
        single = _snapshot(path, **kw)
    return batched, single


@pytest.fixture(scope="module")
def walk():
    return synthesize_walk(n_strides=6, rate_hz=200.0, seed=3, standing_s=1.0).recording


@pytest.mark.parametrize("kw", [{}, {"write_stamps": False}, {"stamp_offset_ns": -250_000_000}, {"compression": "none"},
                                {"chunk_size": 4096}])
def test_batched_read_equals_per_message(tmp_path, monkeypatch, walk, kw):
    p = tmp_path / "w.mcap"
    write_imu_mcap(p, walk, **kw)
    batched, single = _both(monkeypatch, p)
    assert batched == single


def test_mixed_sizes_channels_and_frames(tmp_path, monkeypatch, walk):
    """Different frame_id lengths (different message sizes), auxiliary scalar channels, a JSON IMU."""
    a, b = walk.imus
    imus = [ImuRecording(a.topic, a.side, a.segment, a.time_s, a.gyro_rad_s, a.acc_m_s2, ml_sign=a.ml_sign,
                         frame_id="a_very_long_frame_identifier_of_the_left_sensor"),
            ImuRecording(b.topic, b.side, b.segment, b.time_s, b.gyro_rad_s, b.acc_m_s2, ml_sign=b.ml_sign, frame_id="r")]
    rec = Recording(path="x", imus=imus, subject=walk.subject,
                    channels={"right_heel_pressure": (a.time_s, np.sin(a.time_s))})
    p = tmp_path / "mixed.mcap"
    write_imu_mcap(p, rec, chunk_size=8192)
    batched, single = _both(monkeypatch, p)
    assert batched == single
    assert {x[1] for x in batched[0]} == {"a_very_long_frame_identifier_of_the_left_sensor", "r"}
    pj = tmp_path / "json.mcap"
    write_imu_mcap(pj, rec, encoding="json")
    assert _both(monkeypatch, pj)[0] == _both(monkeypatch, pj)[1]


def test_truncated_file_recovers_the_same(tmp_path, monkeypatch, walk):
    p = tmp_path / "w.mcap"
    write_imu_mcap(p, walk, chunk_size=16384)
    raw = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: int(len(raw) * 0.6)])
    batched, single = _both(monkeypatch, cut, recover=True)
    assert batched == single and batched[3]  # damage reported


def test_batches_really_used(tmp_path, walk):
    p = tmp_path / "w.mcap"
    write_imu_mcap(p, walk)
    st = mr.open_state(str(p))
    items = list(mr.iter_records(str(p), st, batches=True))
    n_batched = sum(len(x) for x in items if isinstance(x, mr.MessageBatch))
    assert n_batched >= 0.95 * st.n_messages
    st2 = mr.open_state(str(p))
    flat = [(c, t, bytes(d)) for c, t, d in mr.iter_records(str(p), st2)]
    again = []
    for x in items:
        again += [(c, t, bytes(d)) for c, t, d in x.messages()] if isinstance(x, mr.MessageBatch) else [(x[0], x[1], bytes(x[2]))]
    assert again == flat and st.message_counts == st2.message_counts and st.message_bytes == st2.message_bytes
