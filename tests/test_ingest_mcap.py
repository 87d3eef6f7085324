"""MCAP IMU round trips (ROS 2 CDR, JSON, protobuf), time bases, units, sensor maps, resampling."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ingest import IngestError, open_recording
from ingest.imu_schema import IMU_JSON_SCHEMA, ROS2_IMU_MSGDEF
from ingest.mcap_io import _cdr_imu_encode, _cdr_imu_fast, iter_decoded, read_mcap, scan_mcap, write_imu_mcap
from ingest.records import ImuRecording, Recording, SubjectInfo
from ingest.synthetic import synthesize_walk


@pytest.fixture(scope="module")
def walk():
    return synthesize_walk(n_strides=3, rate_hz=200.0, seed=5, standing_s=1.0)


@pytest.mark.parametrize("encoding", ["ros2", "json", "protobuf"])
@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_round_trip(tmp_path, walk, encoding, compression):
    p = tmp_path / f"w_{encoding}.mcap"
    units = {} if encoding == "ros2" else {"gyro_units": "deg/s", "acc_units": "g"}
    write_imu_mcap(p, walk.recording, encoding=encoding, compression=compression, chunk_size=32 * 1024, **units)
    rec = open_recording(p)
    assert rec.subject == walk.recording.subject
    assert len(rec.imus) == 2
    for src in walk.recording.imus:
        got = rec.imu(src.side, "shank")
        assert got is not None and got.topic == src.topic
        assert got.n_samples == src.n_samples
        assert abs(got.rate_hz - 200.0) < 1e-6
        # times are MCAP log time / 1e9 (the writer's default start 1.7e9 s); float64 resolves Unix seconds to 0.24 µs
        assert rec.time_origin.source == "mcap_log_time" and rec.time_origin.start_ns == 1_700_000_000 * 10**9
        np.testing.assert_allclose(got.time_s - 1.7e9, src.time_s, atol=5e-7, rtol=0)
        np.testing.assert_allclose(got.gyro_rad_s, src.gyro_rad_s, atol=1e-9, rtol=0)
        np.testing.assert_allclose(got.acc_m_s2, src.acc_m_s2, atol=1e-9, rtol=0)
        assert (got.ml_axis, got.ml_sign, got.axis_source) == (2, src.ml_sign, "declared")
        assert got.time_source == "header"
        assert got.problems["gaps"] == got.problems["duplicates"] == 0
        assert got.input_units["gyro"] == ("rad/s" if encoding == "ros2" else "deg/s")
    assert rec.damage == []


def test_fast_cdr_matches_mcap_ros2():
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    enc = serialize_dynamic("sensor_msgs/msg/Imu", ROS2_IMU_MSGDEF)["sensor_msgs/msg/Imu"]
    dec = generate_dynamic("sensor_msgs/msg/Imu", ROS2_IMU_MSGDEF)["sensor_msgs/msg/Imu"]
    for frame in ["", "l", "left_shank", "abcdefg", "x" * 13]:
        ours = _cdr_imu_encode(1_700_000_123_456_789_012, frame, (0.1, -2.5, 3.25), (9.81, -0.5, 1e-3))
        m = dec(ours)
        assert m.header.frame_id == frame and m.angular_velocity.y == -2.5 and m.linear_acceleration.x == 9.81
        assert m.header.stamp.sec == 1_700_000_123 and m.header.stamp.nanosec == 456_789_012
        assert m.orientation_covariance[0] == -1.0
        lib = enc({"header": {"stamp": {"sec": 5, "nanosec": 7}, "frame_id": frame}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
                   "orientation_covariance": [0.0] * 9, "angular_velocity": {"x": 1.0, "y": 2.0, "z": 3.0},
                   "angular_velocity_covariance": [0.0] * 9, "linear_acceleration": {"x": 4.0, "y": 5.0, "z": 6.0},
                   "linear_acceleration_covariance": [0.0] * 9})
        assert _cdr_imu_fast(lib) == (5_000_000_007, frame, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


def test_library_written_ros2_file_is_read(tmp_path):
    """A file written by mcap-ros2-support's own Writer (not ours) reads identically."""
    from mcap_ros2.writer import Writer

    p = tmp_path / "lib.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", ROS2_IMU_MSGDEF)
        for i in range(400):
            t = 1_000_000_000 + i * 10_000_000
            for side, sgn in (("left", -1), ("right", 1)):
                w.write_message(f"/{side}/imu", schema, {
                    "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": f"{side}_shank"},
                    "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}, "orientation_covariance": [0.0] * 9,
                    "angular_velocity": {"x": 0.0, "y": 0.0, "z": sgn * (3.0 * max(np.sin(i / 20.0), 0) ** 6 - max(-np.sin(i / 20.0), 0) ** 2)},
                    "angular_velocity_covariance": [0.0] * 9,
                    "linear_acceleration": {"x": 9.8, "y": 0.0, "z": 0.0}, "linear_acceleration_covariance": [0.0] * 9}, log_time=t + 2_000_000)
        w.finish()
    rec = read_mcap(p)
    left, right = rec.imu("left"), rec.imu("right")
    assert left.frame_id == "left_shank" and abs(left.rate_hz - 100.0) < 1e-6
    assert left.axis_source == "detected" and left.ml_sign == -1.0 and right.ml_sign == 1.0
    assert left.sagittal_gyro_rad_s.max() > 2.5 and right.sagittal_gyro_rad_s.max() > 2.5
    # log time (2 ms later) is available on request, and the latency is reported
    rec_log = read_mcap(p, time_source="log")
    assert rec_log.imus[0].time_source == "log"
    assert rec.metadata["latency_ms./left/imu"].startswith("log time - header stamp: median 2.000 ms")
    # either way the times are log time / 1e9: the header-stamped grid is moved onto the log clock
    assert rec.time_origin.header_offset_ns == 2_000_000 and rec.time_origin.start_ns == 1_002_000_000
    for imu in rec.imus:
        np.testing.assert_allclose(imu.time_s, rec_log.imu(imu.side).time_s, atol=1e-9, rtol=0)
        assert abs(imu.time_s[0] - 1.002) < 1e-9


def test_time_source_auto_falls_back_to_log_time(tmp_path, walk):
    p = tmp_path / "nostamp.mcap"
    write_imu_mcap(p, walk.recording, encoding="json", write_stamps=False)
    rec = read_mcap(p)
    assert rec.imus[0].time_source == "log" and "auto" in rec.metadata["time_source"]
    with pytest.raises(IngestError, match="header stamp"):
        read_mcap(p, time_source="header")


def test_sensor_map_and_subject_override(tmp_path, walk):
    p = tmp_path / "w.mcap"
    write_imu_mcap(p, walk.recording)
    smap = {"/imu/left_shank": {"side": "right", "segment": "thigh", "ml_axis": 1, "ml_sign": 1}}
    rec = read_mcap(p, sensor_map=smap, subject_overrides={"mass_kg": 80.0, "subject_id": "P7"})
    imu = next(i for i in rec.imus if i.topic == "/imu/left_shank")
    assert (imu.side, imu.segment, imu.ml_axis, imu.ml_sign) == ("right", "thigh", 1, 1.0)
    assert rec.subject == SubjectInfo("P7", "male", 1.75, 80.0)
    mp = tmp_path / "map.json"
    mp.write_text(json.dumps({"/imu/*_shank": {"segment": "foot"}}))
    rec = read_mcap(p, sensor_map=str(mp))
    assert {i.segment for i in rec.imus} == {"foot"}
    with pytest.raises(IngestError, match="side"):
        read_mcap(p, sensor_map={"/imu/left_shank": {"side": "middle"}})


def _recording(t, gyro_z, topic="/imu/right_shank", acc=None):
    n = t.size
    g = np.zeros((n, 3)); g[:, 2] = gyro_z
    a = np.tile([9.81, 0.0, 0.0], (n, 1)) if acc is None else acc
    return Recording(path="x", imus=[ImuRecording(topic, "right", "shank", t, g, a)])


def test_irregular_stamps_are_detected_and_resampled(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(2000) / 200.0
    t = t + rng.uniform(-0.2, 0.2, t.size) / 200.0  # jitter
    z = np.sin(2 * np.pi * 1.0 * t) * 3 + 0.2 * np.sin(2 * np.pi * 0.3 * t)
    keep = np.ones(t.size, bool); keep[500:540] = False  # 0.2 s gap
    t2, z2 = t[keep], z[keep]
    t2 = np.insert(t2, 100, t2[100]); z2 = np.insert(z2, 100, z2[100])  # duplicate
    t2 = np.insert(t2, 300, t2[290]); z2 = np.insert(z2, 300, z2[290])  # goes back in time
    p = tmp_path / "irr.mcap"
    write_imu_mcap(p, _recording(t2, z2))
    rec = read_mcap(p)
    imu = rec.imus[0]
    assert imu.problems["gaps"] == 1 and imu.problems["duplicates"] == 1 and imu.problems["non_monotonic"] == 1
    assert imu.problems["resampled"] == 1
    assert abs(imu.rate_hz - 200.0) < 1e-6
    tr = imu.time_s - rec.time_origin.start_s  # seconds from the log's start
    assert np.allclose(np.diff(tr), 1 / 200.0, atol=5e-7)  # float64 resolution of Unix seconds
    ok = (tr < t[495] - t[0]) & (tr > 0.05)
    np.testing.assert_allclose(imu.gyro_rad_s[ok, 2], np.interp(tr[ok] + t2[0], t, z), atol=0.02)
    text = " ".join(imu.warnings)
    assert "gap" in text and "duplicate" in text and "non-monotonic" in text


def test_saturation_is_reported(tmp_path):
    t = np.arange(1000) / 100.0
    z = np.clip(12 * np.sin(2 * np.pi * t), -8.0, 8.0)
    rec = read_mcap(_write(tmp_path, _recording(t, z)))
    assert rec.imus[0].problems["saturated"] > 50
    assert any("saturated" in w for w in rec.imus[0].warnings)


def _write(tmp_path, rec, **kw):
    p = tmp_path / "x.mcap"
    write_imu_mcap(p, rec, **kw)
    return p


def test_deg_s_in_a_ros2_file_is_flagged(tmp_path):
    t = np.arange(500) / 100.0
    rec = read_mcap(_write(tmp_path, _recording(t, 300 * np.sin(2 * np.pi * t))))
    assert any("look like deg/s" in w for w in rec.warnings)
    rec = read_mcap(tmp_path / "x.mcap", sensor_map={"/imu/right_shank": {"gyro_units": "deg/s"}})
    assert np.nanmax(rec.imus[0].gyro_rad_s[:, 2]) == pytest.approx(np.deg2rad(300), rel=1e-3)


def test_split_rosbag_folder_is_concatenated(tmp_path, walk):
    folder = tmp_path / "bag"
    folder.mkdir()
    r = walk.recording
    n = r.imus[0].n_samples
    for k, sl in enumerate((slice(0, n // 2), slice(n // 2, n))):
        part = Recording(path="p", subject=r.subject, imus=[ImuRecording(i.topic, i.side, i.segment, i.time_s[sl], i.gyro_rad_s[sl],
                                                                       i.acc_m_s2[sl], ml_sign=i.ml_sign) for i in r.imus])
        write_imu_mcap(folder / f"bag_{k}.mcap", part)
    rec = open_recording(folder)
    assert rec.imus[0].n_samples == n
    np.testing.assert_allclose(rec.imus[0].gyro_rad_s, r.imus[0].gyro_rad_s, atol=1e-9)


def test_scan_and_iter_decoded(tmp_path, walk):
    p = _write(tmp_path, walk.recording, encoding="protobuf")
    s = scan_mcap(p)
    assert [c.imu_kind for c in s.channels] == ["protobuf", "protobuf"]
    assert sum(c.n_messages for c in s.channels) == 2 * walk.recording.imus[0].n_samples
    topic, _, msg = next(iter_decoded(p))
    assert topic.startswith("/imu/") and hasattr(msg, "angular_velocity")


def test_published_json_schema_file_matches_code():
    from pathlib import Path

    import ingest

    f = Path(ingest.__file__).parent / "schemas" / "imu.schema.json"
    assert json.loads(f.read_text()) == IMU_JSON_SCHEMA


def test_attachments_and_metadata_do_not_disturb(tmp_path, walk):
    from mcap.writer import Writer

    from ingest.imu_schema import ROS2_IMU_MSGDEF
    from ingest.mcap_io import _cdr_imu_encode

    p = tmp_path / "att.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh, enable_data_crcs=True)
        w.start("ros2", "test")
        w.add_attachment(create_time=0, log_time=0, name="video.mp4", media_type="video/mp4", data=bytes(3 << 20))
        sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", ROS2_IMU_MSGDEF.encode())
        cid = w.register_channel("/imu/right_shank", "cdr", sid)
        for i in range(300):
            t = 10**9 + i * 5_000_000
            w.add_message(cid, log_time=t, publish_time=t, data=_cdr_imu_encode(t, "right_shank", (0, 0, np.sin(i / 10)), (9.8, 0, 0)))
        w.add_metadata("subject", {"id": "A1", "height": "181 cm", "weight": "77"})
        w.finish()
    rec = read_mcap(p)
    assert rec.subject == SubjectInfo("A1", None, 1.81, 77.0)
    assert rec.imus[0].n_samples == 300 and abs(rec.imus[0].rate_hz - 200) < 1e-6 and rec.damage == []


@pytest.mark.slow  # writes and streams long files
def test_streaming_memory_does_not_grow_with_file_length(tmp_path):
    import tracemalloc

    from ingest.mcap_io import iter_imu_messages

    peaks = []
    for seconds in (15, 60):
        n = int(seconds * 200)
        t = np.arange(n) / 200.0
        p = tmp_path / f"s{seconds}.mcap"
        write_imu_mcap(p, _recording(t, np.sin(t)), chunk_size=64 * 1024)
        tracemalloc.start()
        count = sum(1 for _ in iter_imu_messages(p))
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert count == n
    assert peaks[1] < 1.3 * peaks[0] + 64 * 1024, peaks  # 4x the file, about the same peak (one chunk)


def test_two_sensors_on_one_topic_are_split_by_frame_id(tmp_path, walk):
    imus = [ImuRecording("/imu/data", i.side, i.segment, i.time_s, i.gyro_rad_s, i.acc_m_s2, ml_sign=i.ml_sign,
                         frame_id=f"{i.side}_shank_imu") for i in walk.recording.imus]
    p = tmp_path / "one_topic.mcap"
    write_imu_mcap(p, Recording(path="x", imus=imus))
    rec = read_mcap(p)
    assert sorted((i.topic, i.frame_id, i.side) for i in rec.imus) == [("/imu/data", "left_shank_imu", "left"),
                                                                       ("/imu/data", "right_shank_imu", "right")]
    for src in walk.recording.imus:
        np.testing.assert_allclose(rec.imu(src.side).gyro_rad_s, src.gyro_rad_s, atol=1e-9)
    # without the stored sensor metadata, sides come from the frame_ids and axes are detected
    rec2 = read_mcap(p, sensor_map={"left_shank_imu": {"segment": "shank"}})
    assert {i.side for i in rec2.imus} == {"left", "right"}


def test_writer_reports_progress_to_the_end(tmp_path):
    from ingest.mcap_io import write_imu_mcap
    from ingest.synthetic import synthesize_walk

    rec = synthesize_walk(n_strides=3, rate_hz=100.0, seed=5).recording
    seen = []
    write_imu_mcap(tmp_path / "w.mcap", rec, progress=lambda done, total: seen.append((done, total)))
    total = sum(i.n_samples for i in rec.imus)
    assert seen[0] == (0, total) and seen[-1] == (total, total)
    assert all(a <= b for (a, _), (b, _) in zip(seen, seen[1:]))
