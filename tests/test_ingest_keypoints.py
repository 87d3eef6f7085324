"""Keypoint readers: write → read round trips for every format, direction, scaling, masking."""
from __future__ import annotations

import numpy as np
import pytest

from ingest import IngestError, open_recording
from ingest.keypoints import (BODY_25, COCO_17, COCO_WHOLEBODY_23, MEDIAPIPE_33, OPENPOSE_COCO_18, canonical_name, write_coco_json,
                              write_dlc_csv, write_mediapipe_json, write_openpose_dir, write_trc)
from ingest.synthetic import synthesize_keypoints, synthesize_walk

PX_PER_M = 400.0
FPS = 30.0


@pytest.fixture(scope="module")
def truth():
    return synthesize_keypoints(synthesize_walk(n_strides=2, rate_hz=100.0, seed=4, standing_s=0.5), fps=FPS)


def _pixels(truth, layout, reverse=False, width=4000.0, height=1000.0):
    """Truth keypoints in a layout's order, as image pixels (y down); optionally walking right-to-left."""
    n = truth.time_s.size
    px = np.full((n, len(layout), 2), np.nan)
    conf = np.zeros((n, len(layout)))
    for j, name in enumerate(layout):
        c = canonical_name(name)
        if c is None:
            continue
        key = f"{c[0]}_{c[1]}"
        if key in truth.names:
            xy = truth.point(key)
            x = -xy[:, 0] if reverse else xy[:, 0]
            px[:, j, 0] = (width / 2 if reverse else 100.0) + x * PX_PER_M
            px[:, j, 1] = height - 50.0 - xy[:, 1] * PX_PER_M
            conf[:, j] = 0.9
    return px, conf


def _check(track, truth, names=None, atol=1e-6):
    names = names or track.names
    assert set(names) <= set(track.names)
    for nm in names:
        got, ref = track.point(nm), truth.point(nm)
        ok = np.isfinite(got[:, 0])
        assert ok.mean() > 0.9
        # positions are recovered up to a constant offset (image origin)
        off = np.nanmedian(got[ok] - ref[ok], axis=0)
        np.testing.assert_allclose(got[ok] - off, ref[ok], atol=atol)


@pytest.mark.parametrize("reverse", [False, True])
def test_openpose_body25_round_trip(tmp_path, truth, reverse):
    px, conf = _pixels(truth, BODY_25, reverse)
    write_openpose_dir(tmp_path / "op", px, conf)
    rec = open_recording(tmp_path / "op", scale_m_per_unit=1 / PX_PER_M, fps=FPS)
    k = rec.keypoints
    assert k.walking_direction == ("-x" if reverse else "+x")
    assert k.xy_m.shape[1] == 10 and np.allclose(k.confidence[np.isfinite(k.xy_m[..., 0])], 0.9)
    _check(k, truth)
    assert np.allclose(k.time_s[1], 1 / FPS)


def test_openpose_coco18_has_no_feet(tmp_path, truth):
    px, conf = _pixels(truth, OPENPOSE_COCO_18)
    write_openpose_dir(tmp_path / "op18", px, conf)
    k = open_recording(tmp_path / "op18", scale_m_per_unit=1 / PX_PER_M, fps=FPS).keypoints
    assert set(k.names) == {f"{s}_{p}" for s in ("left", "right") for p in ("hip", "knee", "ankle")}
    _check(k, truth)


@pytest.mark.parametrize("layout", [COCO_17, COCO_WHOLEBODY_23])
def test_coco_round_trip(tmp_path, truth, layout):
    px, conf = _pixels(truth, layout, reverse=True)
    write_coco_json(tmp_path / "kp.json", px, conf, names=layout)
    k = open_recording(tmp_path / "kp.json", scale_m_per_unit=1 / PX_PER_M, fps=FPS).keypoints
    assert k.walking_direction == "-x"
    _check(k, truth)


def test_mediapipe_round_trip_and_masking(tmp_path, truth):
    px, conf = _pixels(truth, MEDIAPIPE_33, width=1920, height=1080)
    conf[5:9, MEDIAPIPE_33.index("left_heel")] = 0.1  # occluded heel: masked, not dropped
    write_mediapipe_json(tmp_path / "mp.json", px, conf, image_width=1920, image_height=1080, fps=FPS)
    rec = open_recording(tmp_path / "mp.json", scale_m_per_unit=1 / PX_PER_M, min_confidence=0.5)
    k = rec.keypoints
    j = k.names.index("left_heel")
    assert k.mask[5:9, j].all() and np.isnan(k.xy_m[5:9, j]).all() and not k.mask[10:, j].any()
    assert np.allclose(k.confidence[5:9, j], 0.1)
    assert any("left_heel: 4 of" in w for w in rec.warnings)
    _check(k, truth, atol=1e-4)  # normalised coordinates stored as float


def test_dlc_round_trip_unsided_names(tmp_path, truth):
    layout = ["hip", "knee", "ankle", "heel", "toe"]
    px, conf = _pixels(truth, [f"right_{n}" for n in layout])
    write_dlc_csv(tmp_path / "dlc.csv", px, conf, layout)
    k = open_recording(tmp_path / "dlc.csv", scale_m_per_unit=1 / PX_PER_M, fps=FPS).keypoints
    assert k.names == [f"right_{n}" for n in layout]
    _check(k, truth)


def test_scale_from_stature(tmp_path, truth):
    px, conf = _pixels(truth, BODY_25)
    write_openpose_dir(tmp_path / "op", px, conf)
    k = open_recording(tmp_path / "op", stature_m=1.75, fps=FPS).keypoints
    assert k.scale_m_per_unit == pytest.approx(1 / PX_PER_M, rel=1e-9)
    k = open_recording(tmp_path / "op", fps=FPS).keypoints
    assert k.scale_m_per_unit == 1.0 and any("no scale given" in w for w in k.warnings)


def test_trc_round_trip_walking_minus_x(tmp_path, truth):
    names = ["RHip", "RKnee", "RAnkle", "RHeel", "RBigToe", "LHip", "LKnee", "LAnkle", "LHeel", "LBigToe"]
    xyz = np.zeros((truth.time_s.size, len(names), 3))
    for j, nm in enumerate(names):
        c = canonical_name(nm)
        xy = truth.point(f"{c[0]}_{c[1]}")
        xyz[:, j, 0] = 1.0  # lateral offset on X (walking along -Z)
        xyz[:, j, 2] = -xy[:, 0] * 1000.0
        xyz[:, j, 1] = xy[:, 1] * 1000.0
    write_trc(tmp_path / "m.trc", truth.time_s, names, xyz, units="mm")
    k = open_recording(tmp_path / "m.trc").keypoints
    assert k.walking_direction == "-x" and k.scale_m_per_unit == 1e-3
    for nm in truth.names:
        np.testing.assert_allclose(k.point(nm), truth.point(nm), atol=1e-9)


def test_bad_keypoint_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"foo": 1}')
    with pytest.raises(IngestError, match="unrecognised keypoint JSON"):
        open_recording(p)
    p.write_text('{"people": [{"pose_keypoints_2d": [1, 2, 0.5]}]}')
    with pytest.raises(IngestError, match="expected 25"):
        open_recording(p)
    t = tmp_path / "x.trc"
    t.write_text("PathFileType\t4\n")
    with pytest.raises(IngestError, match="TRC"):
        open_recording(t)


def test_canonical_names():
    assert canonical_name("RKnee")[:2] == ("right", "knee")
    assert canonical_name("L.Heel")[:2] == ("left", "heel")
    assert canonical_name("right_foot_index")[:2] == ("right", "toe")
    assert canonical_name("R.GTR")[:2] == ("right", "hip")
    assert canonical_name("r_mknee_study") is None and canonical_name("R.Knee.Medial") is None
    assert canonical_name("knee") is None and canonical_name("knee", "left")[:2] == ("left", "knee")
