"""OpenCV helpers on a synthetic video rendered here: frames, undistortion, coloured-marker tracker."""
from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from ingest import IngestError  # noqa: E402
from ingest.synthetic import synthesize_keypoints, synthesize_walk  # noqa: E402
from ingest.video import MARKER_BGR, Calibration, draw_overlay, read_frames, track_colored_markers, undistort, undistort_points, video_info  # noqa: E402

PX_PER_M, W, H, FPS = 150.0, 640, 360, 30.0
POINTS = ("hip", "knee", "ankle", "heel", "toe")

pytestmark = pytest.mark.slow  # renders, encodes and tracks a video


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    truth = synthesize_keypoints(synthesize_walk(n_strides=1, rate_hz=100.0, seed=2, standing_s=0.3), fps=FPS)
    path = tmp_path_factory.mktemp("vid") / "walk.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    rng = np.random.default_rng(0)
    px = {}
    for p in POINTS:
        xy = truth.point(f"right_{p}")
        px[p] = np.column_stack([W - 40 - xy[:, 0] * PX_PER_M, H - 30 - xy[:, 1] * PX_PER_M])  # walking right-to-left
    for i in range(truth.time_s.size):
        frame = np.clip(rng.normal(110, 6, (H, W, 3)), 0, 255).astype(np.uint8)
        for p in POINTS:
            x, y = px[p][i]
            cv2.circle(frame, (int(round(x)), int(round(y))), 5, MARKER_BGR[p], -1, lineType=cv2.LINE_AA)
        wr.write(frame)
    wr.release()
    return path, truth, px


def test_frames_and_info(video):
    path, truth, _ = video
    info = video_info(path)
    assert (info.width, info.height) == (W, H) and info.fps == pytest.approx(FPS) and info.n_frames == truth.time_s.size
    frames = list(read_frames(path, stop=5))
    assert len(frames) == 5 and frames[1][1] == pytest.approx(1 / FPS) and frames[0][2].shape == (H, W, 3)
    over = draw_overlay(frames[0][2], {"right_hip": (10.0, 10.0), "right_knee": (10.0, 50.0), "right_toe": (np.nan, 1.0)})
    assert over.shape == frames[0][2].shape and not np.array_equal(over, frames[0][2])


def test_colored_marker_tracker(video):
    path, truth, px = video
    rec = track_colored_markers(path, scale_m_per_unit=1 / PX_PER_M)
    k = rec.keypoints
    assert k.names == [f"right_{p}" for p in POINTS] and k.walking_direction == "-x"
    assert not k.mask.any()
    for p in POINTS:
        got, ref = k.point(f"right_{p}"), truth.point(f"right_{p}")
        off = np.median(got - ref, axis=0)  # image origin
        assert np.max(np.abs(got - off - ref)) < 1.5 / PX_PER_M  # within 1.5 px (rounding + JPEG)
    # scale from stature: thigh + shank in pixels against 0.491 * stature
    k2 = track_colored_markers(path, stature_m=1.75).keypoints
    assert k2.scale_m_per_unit == pytest.approx(1 / PX_PER_M, rel=0.02)


def test_undistort_round_trip():
    K = np.array([[500.0, 0, 320], [0, 500.0, 180], [0, 0, 1]])
    D = np.array([-0.2, 0.05, 0.0, 0.0, 0.0])
    cal = Calibration(K, D)
    pts = np.array([[100.0, 50.0], [320.0, 180.0], [600.0, 300.0], [np.nan, 1.0]])
    # distort ideal points with the model, then undistort them back
    norm = (pts[:3] - K[:2, 2]) / K[0, 0]
    r2 = (norm ** 2).sum(axis=1, keepdims=True)
    dist = norm * (1 + D[0] * r2 + D[1] * r2 ** 2) * K[0, 0] + K[:2, 2]
    back = undistort_points(np.vstack([dist, pts[3:]]), cal)
    np.testing.assert_allclose(back[:3], pts[:3], atol=1e-3)
    assert np.isnan(back[3]).all()
    img = np.zeros((360, 640, 3), np.uint8)
    assert undistort(img, cal).shape == img.shape


def test_bad_video(tmp_path):
    p = tmp_path / "x.mp4"
    p.write_bytes(b"not a video")
    with pytest.raises(IngestError, match="cannot open"):
        track_colored_markers(p)


def test_pose_extra_absent_gives_clear_message(tmp_path):
    pytest.importorskip("cv2")
    try:
        import mediapipe  # noqa: F401
        pytest.skip("mediapipe installed; the absent-extra message is not testable here")
    except ImportError:
        pass
    from ingest.pose import extract_pose, main

    with pytest.raises(IngestError, match="mediapipe==0.10.14"):
        extract_pose(tmp_path / "x.mp4")
    assert main([str(tmp_path / "x.mp4"), str(tmp_path / "o.json")]) == 2


def test_inspect_video_and_keypoints_cli(video, tmp_path, capsys):
    import json

    from ingest.keypoints import BODY_25, write_openpose_dir
    from pipeline.cli import main

    path, truth, px = video
    assert main(["inspect", "--json", str(path)]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["format"] == "video" and rep["video"]["n_frames"] == truth.time_s.size and rep["sensors"] == []
    pts = np.full((truth.time_s.size, 25, 2), np.nan)
    conf = np.zeros((truth.time_s.size, 25))
    for p in POINTS:
        j = BODY_25.index({"hip": "RHip", "knee": "RKnee", "ankle": "RAnkle", "heel": "RHeel", "toe": "RBigToe"}[p])
        pts[:, j], conf[:, j] = px[p], 0.8
    write_openpose_dir(tmp_path / "op", pts, conf)
    assert main(["inspect", "--json", str(tmp_path / "op"), "--fps", "30", "--scale-m-per-unit", str(1 / PX_PER_M)]) == 0
    k = json.loads(capsys.readouterr().out)["keypoints"]
    assert k["walking_direction"] == "-x" and abs(k["rate_hz"] - 30) < 1e-6 and k["scale_m_per_unit"] == pytest.approx(1 / PX_PER_M)
