"""The real public files in ../shared/data read correctly (skipped when that folder is absent)."""
from __future__ import annotations

import numpy as np
import pytest

from ingest import IngestError, open_recording
from ingest.mcap_io import iter_decoded, scan_mcap
from ingest.table import read_marpino_csv
from pipeline.cli import main

ROSBAGS = {
    "talker/talker.mcap": ({"/topic": 10, "/rosout": 10, "/parameter_events": 0}, "zstd"),
    "cdr_test/cdr_test_0.mcap": ({"/test_topic": 3, "/array_topic": 4}, "none"),
    "wrong_rmw_test/wrong_rmw_test_0.mcap": ({"/test_topic": 3, "/array_topic": 4}, "none"),
    "test_bag_for_seek/test_bag_for_seek_0.mcap": ({"topic1": 5}, "none"),
    "rosbag2_cpp_bags/only_topics.mcap": ({"/parameter_events": 7, "/rosout": 0, "/events/write_split": 0}, "none"),
}


@pytest.mark.parametrize("rel", sorted(ROSBAGS))
def test_rosbag2_files_scan(shared_data, rel):
    s = scan_mcap(shared_data / "rosbag2_mcap" / rel)
    assert s.profile == "ros2" and s.damage == []
    assert {c.topic: c.n_messages for c in s.channels} == ROSBAGS[rel][0]
    assert all(c.imu_kind is None for c in s.channels)


def test_rosbag2_messages_decode(shared_data):
    msgs = [m for t, _, m in iter_decoded(shared_data / "rosbag2_mcap/talker/talker.mcap") if t == "/topic"]
    assert [m.data for m in msgs] == [f"Hello, world! {i}" for i in range(10)]
    basic = [m for t, _, m in iter_decoded(shared_data / "rosbag2_mcap/cdr_test/cdr_test_0.mcap") if t == "/test_topic"]
    assert [m.int32_value for m in basic][0] == 123
    # old-style schema name test_msgs/BasicTypes also decodes
    assert len(list(iter_decoded(shared_data / "rosbag2_mcap/test_bag_for_seek/test_bag_for_seek_0.mcap"))) == 5
    # a message encoding nobody knows is handed back raw, not guessed
    raw = list(iter_decoded(shared_data / "rosbag2_mcap/wrong_rmw_test/wrong_rmw_test_0.mcap"))
    assert all(isinstance(m, bytes) for _, _, m in raw)


def test_rosbag2_split_folder(shared_data):
    s = scan_mcap(shared_data / "rosbag2_mcap/multiple_files")
    assert [(c.topic, c.n_messages) for c in s.channels] == [("/chatter", 1324 + 1324 + 529)] and s.n_chunks == 3


@pytest.mark.parametrize("rel", sorted(ROSBAGS) + ["multiple_files"])
def test_rosbag2_files_have_no_imu_and_say_so(shared_data, capsys, rel):
    p = shared_data / "rosbag2_mcap" / rel
    with pytest.raises(IngestError, match="no IMU channel"):
        open_recording(p)
    assert main(["inspect", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0]
    if "wrong_rmw" in rel:
        assert "wrong_format" in err[0]


def test_marpino_csv(shared_data):
    for f in sorted((shared_data / "marpino_walking_dataset/csv").glob("*.csv")):
        rec = read_marpino_csv(f)
        assert {(i.side, i.segment) for i in rec.imus} == {(s, g) for s in ("left", "right") for g in ("shank", "thigh", "foot")}
        for side in ("left", "right"):
            sh = rec.imu(side, "shank")
            assert abs(sh.rate_hz - 100.0) < 1e-6 and sh.ml_axis == 2
            g = np.rad2deg(sh.sagittal_gyro_rad_s)
            assert g.max() > 200 and g.max() > 1.2 * -g.min(), f.name  # mid-swing peak positive on both sides
            # long axis x up: ~ +1 g at rest in the first 0.5 s
            assert 8.5 < np.median(sh.acc_m_s2[:50, 0]) < 11.0
        assert rec.imu("left", "shank").ml_sign == -1.0 and rec.imu("right", "shank").ml_sign == 1.0
        for ch in ("right_toe_pressure", "right_heel_pressure", "left_toe_pressure", "left_heel_pressure"):
            t, v = rec.channels[ch]
            assert t.shape == v.shape and abs((t.size - 1) / (t[-1] - t[0]) - 100.0) < 1e-6
            assert 0 <= np.median(v) < 2100


def test_marpino_left_foot_duplicates_reported(shared_data):
    rec = read_marpino_csv(shared_data / "marpino_walking_dataset/csv/Young_20180518_1.csv")
    foot = rec.imu("left", "foot")
    assert foot.problems["duplicates"] == 700 and foot.problems["resampled"] == 1
    assert abs(foot.rate_hz - 100.0) < 1e-6


def test_convert_marpino_to_mcap(shared_data, tmp_path, capsys):
    src = shared_data / "marpino_walking_dataset/csv/Elderly_20180417_10.csv"
    out = tmp_path / "elderly.mcap"
    assert main(["convert", str(src), str(out), "--subject-id", "E10", "--stature-m", "1.65", "--sex", "female"]) == 0
    a, b = read_marpino_csv(src), open_recording(out)
    assert b.subject.subject_id == "E10" and b.subject.stature_m == 1.65
    for imu in a.imus:
        got = b.imu(imu.side, imu.segment)
        np.testing.assert_allclose(got.gyro_rad_s, imu.gyro_rad_s, atol=1e-9)
        np.testing.assert_allclose(got.acc_m_s2, imu.acc_m_s2, atol=1e-9)
        assert (got.ml_axis, got.ml_sign) == (imu.ml_axis, imu.ml_sign)


def test_opencap_trc(shared_data):
    rec = open_recording(shared_data / "opencap_walk/walk.trc")
    k = rec.keypoints
    assert k.xy_m.shape == (222, 10, 2) and k.walking_direction == "+x" and k.scale_m_per_unit == 1.0
    assert abs(k.time_s[1] - 1 / 60) < 1e-6
    hip = k.point("right_hip")
    assert 5.0 < hip[-1, 0] - hip[0, 0] < 6.0  # walks about 5.45 m
    assert 0.85 < np.nanmean(hip[:, 1]) < 1.1 and np.nanmin(k.point("right_toe")[:, 1]) < 0.1
    assert rec.subject.subject_id == "sdu_benchmark" and rec.subject.stature_m == 1.86 and rec.subject.mass_kg == 83.0
    assert rec.subject.sex == "male"


def test_bmc_trc_in_millimetres(shared_data):
    k = open_recording(shared_data / "bmc_demotu/walk1.trc").keypoints
    assert k.scale_m_per_unit == 1e-3 and k.xy_m.shape == (364, 10, 2)
    assert abs(k.time_s[1] - k.time_s[0] - 1 / 150) < 1e-3
    assert 0.8 < np.nanmean(k.point("right_hip")[:, 1]) < 1.1  # greater trochanter height in metres


def test_convert_keeps_foot_pressure_channels(shared_data, tmp_path, capsys):
    src = shared_data / "marpino_walking_dataset/csv/Young_20180518_1.csv"
    out = tmp_path / "young.mcap"
    assert main(["convert", str(src), str(out)]) == 0
    capsys.readouterr()
    a, b = read_marpino_csv(src), open_recording(out)
    assert set(b.channels) == set(a.channels)
    for name, (t, v) in a.channels.items():
        # the MCAP's clock is log time / 1e9, starting at the writer's 1.7e9 s (float64: 0.24 µs resolution)
        np.testing.assert_allclose(b.channels[name][0] - b.time_origin.start_s, t, atol=5e-7)
        np.testing.assert_array_equal(b.channels[name][1], v)
    assert "other_channels" not in b.metadata
