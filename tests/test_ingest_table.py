"""The project's IMU CSV (round trip) and the sample_data files."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ingest import IngestError, open_recording
from ingest.table import read_imu_csv, write_imu_csv
from ingest.synthetic import synthesize_walk
from pipeline.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def test_imu_csv_round_trip(tmp_path):
    w = synthesize_walk(n_strides=2, rate_hz=100.0, seed=7, standing_s=0.5)
    p = tmp_path / "w.csv"
    write_imu_csv(p, w.recording)
    rec = read_imu_csv(p)
    assert rec.subject == w.recording.subject
    for src in w.recording.imus:
        got = rec.imu(src.side)
        np.testing.assert_allclose(got.gyro_rad_s, src.gyro_rad_s, atol=1e-12)
        np.testing.assert_allclose(got.acc_m_s2, src.acc_m_s2, atol=1e-12)
        assert abs(got.rate_hz - 100.0) < 1e-6 and (got.ml_axis, got.ml_sign, got.axis_source) == (2, src.ml_sign, "declared")


def test_imu_csv_units_in_column_names(tmp_path):
    t = np.arange(300) / 100.0
    z = 300 * np.clip(np.sin(2 * np.pi * t), 0, None) ** 4 - 50
    cols = {"time_s": t, "left_shank_gyro_x_deg_s": 0 * t, "left_shank_gyro_y_deg_s": 0 * t, "left_shank_gyro_z_deg_s": -z,
            "left_shank_acc_x_g": 1 + 0 * t, "left_shank_acc_y_g": 0 * t, "left_shank_acc_z_g": 0 * t, "left_toe_pressure": t * 2}
    p = tmp_path / "u.csv"
    p.write_text("# subject_id: S1\n# height: 172 cm\n" + ",".join(cols) + "\n"
                 + "\n".join(",".join(repr(float(v[i])) for v in cols.values()) for i in range(t.size)) + "\n")
    rec = open_recording(p)
    imu = rec.imus[0]
    assert rec.subject.subject_id == "S1" and rec.subject.stature_m == pytest.approx(1.72)
    assert imu.input_units["gyro"] == "deg/s" and imu.ml_sign == -1.0 and imu.axis_source == "detected"
    assert np.rad2deg(imu.sagittal_gyro_rad_s).max() == pytest.approx(250, abs=1)
    assert np.median(imu.acc_m_s2[:, 0]) == pytest.approx(9.80665)
    assert "left_toe_pressure" in rec.channels


def test_imu_csv_errors(tmp_path):
    p = tmp_path / "e.csv"
    p.write_text("time_s,left_shank_gyro_x_rad_s\n0,1\n0.01,2\n")
    with pytest.raises(IngestError, match="needs x, y and z"):
        open_recording(p)
    p.write_text("time_s,foo\n0,1\n")
    with pytest.raises(IngestError, match="no IMU columns"):
        open_recording(p)
    p.write_text("time_s,left_shank_gyro_x_rad_s\n0,abc\n")  # non-numeric cell
    with pytest.raises(IngestError, match="malformed"):
        open_recording(p)


@pytest.mark.parametrize("name", ["synthetic_walk_ros2.mcap", "synthetic_walk_json.mcap", "synthetic_walk_protobuf.mcap",
                                  "synthetic_walk_imu.csv"])
def test_sample_data_reads_and_matches_its_truth(name, capsys):
    p = SAMPLE / name
    truth = json.loads(p.with_name(p.stem + ".truth.json").read_text())
    assert truth["label"] == "synthetic"
    rec = open_recording(p)
    params = truth["parameters"]
    for imu in rec.imus:
        assert imu.segment == "shank" and abs(imu.rate_hz - params["rate_hz"]) < 1e-6
        assert np.rad2deg(imu.sagittal_gyro_rad_s).max() > 250
    assert rec.subject.stature_m == params["stature_m"]
    assert main(["inspect", "--json", str(p)]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert sorted(s["side"] for s in rep["sensors"]) == ["left", "right"]
    # the file is what the documented script makes
    from ingest.synthetic import synthesize_walk

    kw = {k: params[k] for k in ("n_strides", "rate_hz", "seed", "speed_m_s", "stature_m", "mass_kg")}
    w = synthesize_walk(**kw, sex=rec.subject.sex)
    np.testing.assert_allclose(rec.imu("right").gyro_rad_s, w.recording.imu("right").gyro_rad_s, atol=1e-9)


def test_sample_data_labelled():
    readme = (SAMPLE / "README.md").read_text()
    notice = (SAMPLE / "NOTICE").read_text()
    for f in SAMPLE.iterdir():
        if f.name in ("README.md", "NOTICE"):
            continue
        assert f"`{f.name}`" in readme or (".truth." in f.name and "`*.truth." in readme), f.name
    assert "Apache" in notice and "Marpino" in notice
    assert sum(f.stat().st_size for f in SAMPLE.iterdir()) < 5e6


def test_convert_csv_to_json_mcap_and_back(tmp_path, capsys):
    out = tmp_path / "o.mcap"
    assert main(["convert", str(SAMPLE / "synthetic_walk_imu.csv"), str(out), "--encoding", "json", "--mass-kg", "90"]) == 0
    a, b = open_recording(SAMPLE / "synthetic_walk_imu.csv"), open_recording(out)
    assert b.subject.mass_kg == 90.0
    np.testing.assert_allclose(b.imu("left").gyro_rad_s, a.imu("left").gyro_rad_s, atol=1e-9)
    capsys.readouterr()


def test_imu_csv_bad_axis_header(tmp_path):
    w = synthesize_walk(n_strides=1, rate_hz=50.0, seed=7, standing_s=0.5)
    p = tmp_path / "w.csv"
    write_imu_csv(p, w.recording)
    text = p.read_text().replace("# left_shank.ml_axis: 2", "# left_shank.ml_axis: zwei")
    p.write_text(text)
    with pytest.raises(IngestError, match="ml_axis: zwei"):
        open_recording(p)
    p.write_text(text.replace("# left_shank.ml_axis: zwei", "# left_shank.ml_axis: 7"))
    with pytest.raises(IngestError, match="ml_axis"):
        open_recording(p)
