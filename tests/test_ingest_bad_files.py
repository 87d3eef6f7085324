"""Every bad-file case: one clear line on stderr naming the file, a non-zero exit, and for a
truncated file the messages before the cut recovered."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ingest import IngestError, open_recording
from ingest.mcap_io import write_imu_mcap
from ingest.synthetic import synthesize_walk
from pipeline.cli import main


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    w = synthesize_walk(n_strides=4, rate_hz=100.0, seed=3, standing_s=1.0)
    p = d / "good.mcap"
    write_imu_mcap(p, w.recording, chunk_size=16 * 1024)
    return p, w


def _cli(capsys, *args):
    rc = main(["inspect", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_error_line(err, path):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    assert "Traceback" not in err
    return lines[0]


def test_good_file_exits_zero(capsys, good):
    rc, out, err = _cli(capsys, "--json", good[0])
    assert rc == 0 and err == ""
    rep = json.loads(out)
    assert {s["side"] for s in rep["sensors"]} == {"left", "right"}
    for s in rep["sensors"]:
        assert s["segment"] == "shank" and s["n_samples"] == good[1].recording.imus[0].n_samples
        assert abs(s["rate_hz"] - 100.0) < 1e-6 and s["topic"].startswith("/imu/")
    assert rep["metadata"]["subject.stature_m"] == "1.75" and rep["warnings"] == []


def test_empty_file(tmp_path, capsys):
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    rc, _, err = _cli(capsys, p)
    assert rc == 2 and "empty file" in _one_error_line(err, p)


def test_not_an_mcap(tmp_path, capsys):
    p = tmp_path / "photo.mcap"
    p.write_bytes(b"\xff\xd8\xff\xe0JFIF" + bytes(200))
    rc, _, err = _cli(capsys, p)
    assert rc == 2 and "not an MCAP file" in _one_error_line(err, p)


def test_no_imu_channel(tmp_path, capsys):
    from mcap.writer import Writer

    p = tmp_path / "strings.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start("ros2", "test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00")
        w.finish()
    rc, _, err = _cli(capsys, p)
    line = _one_error_line(err, p)
    assert rc == 2 and "no IMU channel" in line and "/chatter" in line


def test_unknown_imu_schema_encoding(tmp_path, capsys):
    from mcap.writer import Writer

    p = tmp_path / "weird.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start("", "test")
        sid = w.register_schema("vendor/Imu", "flatbuffer", b"\x00\x01")
        cid = w.register_channel("/imu/left", "flatbuffer", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"\x00" * 40)
        w.finish()
    rc, _, err = _cli(capsys, p)
    line = _one_error_line(err, p)
    assert rc == 2 and "channel /imu/left" in line and "vendor/Imu" in line and "not a readable IMU schema" in line


def test_undecodable_messages(tmp_path, capsys):
    from mcap.writer import Writer

    from ingest.imu_schema import IMU_JSON_SCHEMA

    p = tmp_path / "badjson.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start("", "test")
        sid = w.register_schema("ppclmp.Imu", "jsonschema", json.dumps(IMU_JSON_SCHEMA).encode())
        cid = w.register_channel("/imu/left", "json", sid)
        for i in range(5):
            w.add_message(cid, log_time=i, publish_time=i, data=b'{"angular_velocity": 3}')
        w.finish()
    rc, _, err = _cli(capsys, p)
    line = _one_error_line(err, p)
    assert rc == 2 and "channel /imu/left" in line and "could not be decoded" in line


@pytest.mark.parametrize("fraction", [0.3, 0.75, 0.999])
def test_truncated_recovers_what_precedes_the_cut(tmp_path, capsys, good, fraction):
    data = good[0].read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(len(data) * fraction)])
    rec = open_recording(p)  # truncation is recovered, not raised
    assert rec.damage and "truncated" in rec.damage[0]
    src = good[1].recording
    for imu in rec.imus:
        ref = src.imu(imu.side)
        n = imu.n_samples
        assert 0 < n <= ref.n_samples
        np.testing.assert_allclose(imu.gyro_rad_s, ref.gyro_rad_s[:n], atol=1e-9)  # what precedes the cut, exactly
    rc, out, err = _cli(capsys, "--json", p)
    assert rc == 1
    line = _one_error_line(err, p)
    assert "warning" in line and "truncated" in line
    rep = json.loads(out)
    assert rep["sensors"] and any("truncated" in w for w in rep["warnings"])


def test_truncated_before_any_message(tmp_path, capsys, good):
    p = tmp_path / "stub.mcap"
    p.write_bytes(good[0].read_bytes()[:40])
    rc, _, err = _cli(capsys, p)
    line = _one_error_line(err, p)
    assert rc == 2 and "truncated" in line


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_corrupt_chunk_is_never_silently_used(tmp_path, capsys, good, compression):
    p0 = tmp_path / "c0.mcap"
    write_imu_mcap(p0, good[1].recording, chunk_size=16 * 1024, compression=compression)
    data = bytearray(p0.read_bytes())
    data[len(data) // 2] ^= 0x20
    p = tmp_path / "corrupt.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(IngestError, match="corrupt"):
        open_recording(p)
    rec = open_recording(p, recover=True)
    assert rec.damage and any("corrupt" in d for d in rec.damage)
    rc, out, err = _cli(capsys, p)
    assert rc == 1 and "corrupt" in _one_error_line(err, p)
    assert "sensor /imu/left_shank" in out


def test_missing_file(tmp_path, capsys):
    p = tmp_path / "nope.mcap"
    rc, _, err = _cli(capsys, p)
    assert rc == 2 and "no such file" in _one_error_line(err, p)


def test_unrecognised_format(tmp_path, capsys):
    p = tmp_path / "notes.bin"
    p.write_bytes(b"\x00\x01\x02garbage")
    rc, _, err = _cli(capsys, p)
    assert rc == 2 and "unrecognised recording format" in _one_error_line(err, p)


def test_convert_bad_input(tmp_path, capsys):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    rc = main(["convert", str(p), str(tmp_path / "o.mcap")])
    _, err = capsys.readouterr()
    assert rc == 2 and "time_s" in _one_error_line(err, p)
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_truncation_inside_a_big_chunk_recovers_its_complete_records(tmp_path, good, compression):
    src = good[1].recording
    p0 = tmp_path / "big.mcap"
    write_imu_mcap(p0, src, compression=compression, chunk_size=1 << 20)  # one chunk holds the whole walk
    data = p0.read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: len(data) // 2])
    rec = open_recording(p)
    assert "incomplete" in rec.damage[0] and "recovered from it" in rec.damage[0]
    for imu in rec.imus:
        n = imu.n_samples
        assert n > 0.3 * src.imus[0].n_samples  # most of what precedes the cut, not just whole chunks
        np.testing.assert_allclose(imu.gyro_rad_s, src.imu(imu.side).gyro_rad_s[:n], atol=1e-9)
