"""The optional `[pose]` extra: MediaPipe's bundled landmarker on a rendered side-view walker.

Skips unless `pip install -e '.[pose]'` was run (CI does not install it: ~300 MB). Run here once in a
fresh venv with the extra: 53 of 60 frames detected.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("mediapipe", reason="the optional extra ppclmp[pose] (mediapipe==0.10.14) is not installed")


def render_walker(path, n_frames=60, fps=30, size=(640, 480)):
    """A crude person walking left to right: head, torso, arms and legs swinging."""
    w, h = size
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for f in range(n_frames):
        img = np.full((h, w, 3), 235, np.uint8)
        x, ph = 200 + 3 * f, 2 * math.pi * f / fps
        cv2.circle(img, (x, 90), 28, (140, 170, 210), -1)
        cv2.ellipse(img, (x, 180), (38, 70), 0, 0, 360, (90, 60, 40), -1)
        for sgn in (1, -1):
            a = 0.4 * sgn * math.sin(ph)
            hip, knee = (x, 250), (int(x + 80 * math.sin(a)), int(250 + 80 * math.cos(a)))
            ankle = (int(knee[0] + 80 * math.sin(a - 0.3 * abs(math.sin(ph)))), int(knee[1] + 80 * math.cos(a)))
            cv2.line(img, hip, knee, (60, 60, 120), 26)
            cv2.line(img, knee, ankle, (60, 60, 120), 22)
            cv2.line(img, ankle, (ankle[0] + 30, ankle[1]), (30, 30, 30), 14)
            elbow = (int(x - 40 * math.sin(a)), 195)
            cv2.line(img, (x, 130), elbow, (90, 60, 40), 18)
            cv2.line(img, elbow, (int(elbow[0] - 30 * math.sin(a)), 250), (140, 170, 210), 14)
        vw.write(img)
    vw.release()


def test_pose_extra_finds_the_walker_and_ingest_reads_it(tmp_path):
    from ingest.open import open_recording
    from ingest.pose import main as pose_main

    video, out = tmp_path / "walker.mp4", tmp_path / "walker_pose.json"
    render_walker(video)
    assert pose_main([str(video), str(out)]) == 0
    rec = open_recording(out, stature_m=1.75)
    kp = rec.keypoints
    assert kp is not None and kp.xy_m.shape[0] == 60
    seen = np.mean(~kp.mask[:, kp.names.index("right_hip")])
    assert seen >= 0.5  # the person is found in most frames
    assert kp.walking_direction == "+x"
