"""Damaged input (issue 11 items 6-7): physically impossible readings are damage per sensor, and
`ppclmp events` treats damage as `ppclmp inspect` does: recovered data used, damage on stderr, exit 1."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ingest.open import open_recording
from ingest.timebase import IMPOSSIBLE_ACC_M_S2, IMPOSSIBLE_GYRO_DEG_S, regularize
from pipeline.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"
CSV = SAMPLE / "synthetic_walk_imu.csv"


def edited_csv(tmp_path, column: str, rows: range, value: str) -> Path:
    lines = CSV.read_text().splitlines()
    h = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    j = lines[h].split(",").index(column)
    for k in rows:
        r = lines[h + 1 + k].split(",")
        r[j] = value
        lines[h + 1 + k] = ",".join(r)
    p = tmp_path / f"edited_{column}.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_regularize_drops_values_beyond_the_physical_limit():
    t = np.arange(100) / 100.0
    v = np.zeros((100, 3))
    v[[10, 11, 50], 1] = [1e30, -1e30, 99.0]  # 99 rad/s = 5670 deg/s: impossible too
    grid, res, rep = regularize(t, {"gyro": v}, limits={"gyro": np.deg2rad(IMPOSSIBLE_GYRO_DEG_S)})
    assert rep.problems["implausible"] == 3 and rep.problems["non_finite"] == 0
    assert np.max(np.abs(res["gyro"])) == 0.0  # dropped and bridged by the neighbours
    assert grid.size == 100
    # 4000 deg/s (a real ±4000 full scale) is not flagged
    v2 = np.zeros((100, 3))
    v2[5, 0] = np.deg2rad(4000.0)
    assert regularize(t, {"gyro": v2}, limits={"gyro": np.deg2rad(IMPOSSIBLE_GYRO_DEG_S)})[2].problems["implausible"] == 0


@pytest.mark.parametrize("column,value,key", [("left_shank_gyro_z_rad_s", "1e30", "gyro"),
                                              ("right_shank_acc_x_m_s2", str(2 * IMPOSSIBLE_ACC_M_S2), "acc")])
def test_impossible_readings_are_damage_per_sensor(tmp_path, capsys, column, value, key):
    p = edited_csv(tmp_path, column, range(500, 503), value)
    rec = open_recording(p)
    side = column.split("_")[0]
    imu = rec.imu(side, "shank")
    other = rec.imu("right" if side == "left" else "left", "shank")
    assert imu.problems["implausible"] == 3 and other.problems["implausible"] == 0
    assert len(rec.damage) == 1 and side + "_shank" in rec.damage[0] and key in rec.damage[0]
    assert main(["inspect", str(p)]) == 1
    out, err = capsys.readouterr()
    assert "implausible=3" in out and "physically impossible" in err


def test_events_on_damaged_input_like_inspect(tmp_path, capsys):
    assert main(["events", str(CSV), "--json"]) == 0
    good, err = capsys.readouterr()
    assert err == ""
    good = json.loads(good)
    assert good["damage"] == []
    for column, value in (("left_shank_gyro_z_rad_s", "1e30"), ("right_shank_gyro_z_rad_s", "nan")):
        p = edited_csv(tmp_path, column, range(700, 730), value)  # a 0.3 s run
        assert main(["events", str(p), "--json"]) == 1
        out, err = capsys.readouterr()
        res = json.loads(out)  # the events are still printed, from the recovered data
        assert len(res["damage"]) == 1
        assert err.startswith("ppclmp events: warning: damaged input:") and "exit status 1" in err
        # a 0.3 s hole bridged by interpolation costs at most the events of one stride
        assert abs(len(res["events"]) - len(good["events"])) <= 4


def test_events_on_a_truncated_mcap_uses_what_precedes_the_cut(tmp_path, capsys):
    src = SAMPLE / "synthetic_walk_ros2.mcap"
    data = src.read_bytes()
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(0.6 * len(data))])
    assert main(["events", str(p), "--json"]) == 1
    out, err = capsys.readouterr()
    res = json.loads(out)
    assert res["events"] and res["damage"] and "truncated" in res["damage"][0]
    assert "damaged input" in err and "truncated" in err
