"""Property-based tests: whatever the bytes, the readers either return records or raise IngestError."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ingest import IngestError, open_recording
from ingest.mcap_io import MAGIC, write_imu_mcap
from ingest.synthetic import synthesize_walk
from ingest.timebase import regularize

pytestmark = pytest.mark.slow  # fuzzing

SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    w = synthesize_walk(n_strides=1, rate_hz=50.0, seed=9, standing_s=0.5)
    out = {}
    for enc, comp in (("ros2", "zstd"), ("json", "none"), ("protobuf", "lz4")):
        p = d / f"{enc}.mcap"
        try:
            write_imu_mcap(p, w.recording, encoding=enc, compression=comp, chunk_size=4096)
        except Exception:  # lz4 may be absent: fall back to no compression
            write_imu_mcap(p, w.recording, encoding=enc, compression="none", chunk_size=4096)
        out[enc] = p
    return d, out  # paths only: hypothesis prints fixture values in a falsifying example


def _read(path, **kw):
    try:
        rec = open_recording(path, **kw)
    except IngestError as exc:
        msg = str(exc)
        assert str(path) in msg and "\n" not in msg
        return None
    for imu in rec.imus:
        assert imu.gyro_rad_s.shape == (imu.n_samples, 3) and imu.acc_m_s2.shape == (imu.n_samples, 3)
        assert np.all(np.diff(imu.time_s) > 0)
    return rec


@SETTINGS
@given(data=st.binary(max_size=2000), with_magic=st.booleans())
def test_random_bytes(tmp_path, data, with_magic):
    p = tmp_path / "random.mcap"
    p.write_bytes((MAGIC if with_magic else b"") + data)
    _read(p)


@SETTINGS
@given(enc=st.sampled_from(["ros2", "json", "protobuf"]), frac=st.floats(0.0, 1.0))
def test_random_truncation(tmp_path, small_files, enc, frac):
    data = small_files[1][enc].read_bytes()
    p = tmp_path / "trunc.mcap"
    p.write_bytes(data[: int(len(data) * frac)])
    rec = _read(p)
    if rec is not None and len(data[: int(len(data) * frac)]) < len(data):
        assert rec.damage


@SETTINGS
@given(enc=st.sampled_from(["ros2", "json", "protobuf"]), flips=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 7)), min_size=1, max_size=4),
       recover=st.booleans())
def test_random_bit_flips(tmp_path, small_files, enc, flips, recover):
    data = bytearray(small_files[1][enc].read_bytes())
    for pos, bit in flips:
        data[min(int(pos * len(data)), len(data) - 1)] ^= 1 << bit
    p = tmp_path / "flip.mcap"
    p.write_bytes(bytes(data))
    _read(p, recover=recover)


@SETTINGS
@given(text=st.text(max_size=400))
def test_random_csv_and_json_text(tmp_path, text):
    for name in ("r.csv", "r.json", "r.trc"):
        p = tmp_path / name
        p.write_text(text)
        _read(p)


@SETTINGS
@given(t=st.lists(st.one_of(st.floats(-1e3, 1e3), st.just(float("nan"))), min_size=0, max_size=60))
def test_regularize_never_crashes(t):
    t = np.array(t, dtype=float)
    v = np.arange(t.size, dtype=float)
    try:
        grid, out, rep = regularize(t, {"v": v}, label="fuzz")
    except IngestError as exc:
        assert "implausible" in str(exc)
        return
    if grid.size >= 2:
        assert np.all(np.diff(grid) > 0)
        assert out["v"].shape[0] == grid.size


_json = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 40) | st.floats(-1e3, 1e3) | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=6) | st.dictionaries(
        st.sampled_from(["people", "pose_keypoints_2d", "annotations", "keypoints", "image_id", "score", "categories",
                         "frames", "landmarks", "x", "y", "visibility", "timestamp_ms", "format", "fps", "image_width"]), kids, max_size=5),
    max_leaves=30)


@SETTINGS
@given(doc=_json)
def test_structured_keypoint_json(tmp_path, doc):
    import json

    p = tmp_path / "k.json"
    p.write_text(json.dumps(doc))
    _read(p, fps=30.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(smap=st.dictionaries(st.sampled_from(["/imu/left_shank", "/imu/*", "x"]), st.one_of(_json, st.dictionaries(
    st.sampled_from(["side", "segment", "ml_axis", "ml_sign", "long_axis", "long_sign", "gyro_units", "acc_units", "bogus"]), _json,
    max_size=4)), max_size=3))
def test_random_sensor_maps(small_files, smap):
    path = small_files[0] / "ros2.mcap"
    try:
        rec = open_recording(path, sensor_map=smap)
    except IngestError as exc:
        assert "\n" not in str(exc)
        return
    assert rec.imus


_cols = st.sampled_from(["time_s", "left_shank_gyro_x_rad_s", "left_shank_gyro_y_rad_s", "left_shank_gyro_z_deg_s",
                         "left_shank_gyro_z_rad_s", "left_shank_acc_x_g", "left_shank_acc_y_m_s2", "left_shank_acc_z_g",
                         "right_thigh_gyro_x_rad_s", "right_thigh_acc_q_g", "foo", "Time_2", "Gyro_read_z_2", "Acc_read_x_2"])
_cell = st.one_of(st.integers(-3, 3).map(str), st.floats(-1e3, 1e3).map(repr), st.just(""), st.just("nan"), st.just("x"))


@SETTINGS
@given(cols=st.lists(_cols, min_size=1, max_size=9), rows=st.lists(st.lists(_cell, min_size=1, max_size=10), max_size=30),
       comments=st.lists(st.sampled_from(["# stature_m: 1.8", "# height: 5 cm", "# left_shank.ml_axis: 1", "# left_shank.ml_sign: 3",
                                          "# sex: x", "# mass_kg: -1"]), max_size=3))
def test_structured_csv(tmp_path, cols, rows, comments):
    p = tmp_path / "t.csv"
    p.write_text("\n".join(comments + [",".join(cols)] + [",".join(r) for r in rows]) + "\n")
    _read(p)


@SETTINGS
@given(names=st.lists(st.sampled_from(["RHip", "RKnee", "RAnkle", "LHeel", "R.MT2", "Neck", ""]), min_size=0, max_size=5),
       units=st.sampled_from(["m", "mm", "cm", "furlong", ""]),
       rows=st.lists(st.lists(_cell, min_size=0, max_size=12), max_size=12), kind=st.sampled_from(["trc", "dlc"]))
def test_structured_trc_and_dlc(tmp_path, names, units, rows, kind):
    if kind == "trc":
        text = ("PathFileType\t4\t(X/Y/Z)\tx.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n60\t60\t1\t1\t" + units + "\n"
                + "Frame#\tTime\t" + "\t\t\t".join(names) + "\n\t\tX1\tY1\tZ1\n\n" + "\n".join("\t".join(r) for r in rows))
        p = tmp_path / "x.trc"
    else:
        k = len(names)
        text = ("scorer," + ",".join(["s"] * 3 * k) + "\nbodyparts," + ",".join(n for n in names for _ in range(3))
                + "\ncoords," + ",".join(["x", "y", "likelihood"] * k) + "\n" + "\n".join(",".join(r) for r in rows))
        p = tmp_path / "x.csv"
    p.write_text(text)
    _read(p, fps=30.0)
