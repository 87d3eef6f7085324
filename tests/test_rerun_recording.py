"""`ppclmp run --rerun FILE.rrd` read back (issue 13): entity paths, timelines, counts and values
against what was computed — the event markers at the `ppclmp events --json` times, the raw and
filtered signals as recorded and fused, each stride's model overlay against `model.fit.cycle_rates`
(an independent implementation of the fit's stride/cycle alignment) and its residual against the
fit's own RMS, Winter's band, the stick figure's geometry, thigh IMUs, and a video with keypoints."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # whole `ppclmp run`s (the fit)

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data" / "synthetic_walk_ros2.mcap"
DORSCHKY = REPO / "sample_data" / "dorschky_p01_walk.mcap"
DEG = 180.0 / np.pi


@pytest.fixture(scope="module", autouse=True)
def _offline(offline_rerun):  # tests/conftest.py: analytics off, private config
    return offline_rerun


def _json(capsys, argv):
    from pipeline.cli import main

    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    from pipeline.run import run_recording

    return run_recording(str(SAMPLE))


@pytest.fixture(scope="module")
def saved(tmp_path_factory, sample):
    """The CLI's .rrd and JSON of the sample, and `ppclmp events --json` of it."""
    import contextlib
    import io

    from pipeline.cli import main
    from pipeline.rerun_read import read_rrd

    out = tmp_path_factory.mktemp("rrd") / "walk.rrd"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(SAMPLE), "--rerun", str(out), "--json", "--quiet"]) == 0
    run_json = json.loads(buf.getvalue())
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["events", str(SAMPLE), "--json"]) == 0
    events_json = json.loads(buf.getvalue())
    return out, read_rrd(out), run_json, events_json


def test_entity_tree_timelines_and_blueprint(saved, sample):
    from pipeline.rerun_read import has_blueprint

    path, rrd, _run, _ev = saved
    assert path.read_bytes()[:4] == b"RRF2" and has_blueprint(path)
    for seg in ("right_shank", "left_shank"):
        for p in ("rate/measured", "rate/model", "residual", "angle/measured", "angle/model"):
            assert f"/recording/{seg}/{p}" in rrd, p
    for side in ("right", "left"):
        assert f"/recording/strides/{side}" in rrd
        for name in ("heel_strike", "toe_off"):
            assert f"/recording/{side}_shank/rate/{name}" in rrd
        for j in ("hip", "knee", "ankle"):
            assert f"/cycle/{j}/model/{side}" in rrd
    for j in ("hip", "knee", "ankle"):
        assert {f"/cycle/{j}/winter/{k}" for k in ("mean", "minus_sd", "plus_sd")} <= set(rrd)
    assert {"/recording/log", "/figure/model", "/figure/ground"} <= set(rrd)
    # one clock per tree: the recording's MCAP log time (a timestamp), the stride %, nothing wall-clock
    for p, e in rrd.items():
        tl = e.timelines
        if p.startswith("/recording/"):
            assert tl == {"recording_time": "timestamp"}, (p, tl)
        elif p.startswith("/cycle/"):
            assert tl == {"gait_cycle_pct": "sequence"}, (p, tl)
        assert "log_time" not in tl and "log_tick" not in tl
    assert rrd["/figure/model"].timelines == {"recording_time": "timestamp", "gait_cycle_pct": "sequence"}
    # the second IMU-less thigh is not invented
    assert not any(p.startswith("/recording/right_thigh") for p in rrd)


def test_blueprint_arranges_every_logged_tree(saved):
    """The default blueprint: one rate view per segment, the residuals, angles, strides, the three
    joint views on the gait-cycle timeline, the stick figure and the log, each view's origin a
    logged entity tree."""
    from pipeline.rerun_read import blueprint_views

    path, rrd, _run, _ev = saved
    views = blueprint_views(path)
    origins = {v["origin"] for v in views}
    assert {"/recording/right_shank/rate", "/recording/left_shank/rate", "/recording/strides", "/recording/log",
            "/figure", "/cycle/hip", "/cycle/knee", "/cycle/ankle"} <= origins
    assert sum(v["kind"] == "TimeSeries" for v in views) == 2 + 3 + 3 and sum(v["kind"] == "2D" for v in views) == 1
    for o in origins:
        assert any(p == o or p.startswith(o.rstrip("/") + "/") for p in rrd), o


def test_event_markers_are_the_events_of_ppclmp_events(saved, sample):
    _path, rrd, run_json, events_json = saved
    assert run_json["events"] == events_json["events"]
    n_logged = 0
    for side in ("right", "left"):
        kin = sample.kinematics[side]
        for name in ("heel_strike", "toe_off"):
            for valid in (True, False):
                want = np.array([e["t_s"] for e in events_json["events"] if e["side"] == side and e["name"] == name and e["valid"] == valid])
                p = f"/recording/{side}_shank/rate/{name}" + ("" if valid else "_rejected")
                if want.size == 0:
                    assert p not in rrd
                    continue
                t_ns, v = rrd[p].scalars("recording_time")
                assert t_ns.size == want.size
                np.testing.assert_allclose(t_ns / 1e9, np.sort(want), atol=1e-6, rtol=0)
                # the marker sits on the filtered shank rate
                np.testing.assert_allclose(v, np.interp(np.sort(want), kin.time_s, kin.rate_deg_s), atol=1e-9)
                n_logged += want.size
    assert n_logged == len(events_json["events"]) >= 40


def test_raw_and_filtered_signals_as_recorded_and_fused(saved, sample):
    _path, rrd, _run, _ev = saved
    for imu in sample.recording.imus:
        key = f"{imu.side}_{imu.segment}"
        t_ns, v = rrd[f"/recording/{key}/rate/measured"].series("recording_time")
        assert t_ns.size == imu.n_samples and v.shape == (imu.n_samples, 2)  # series: raw, filtered
        np.testing.assert_allclose(t_ns / 1e9, imu.time_s, atol=1e-6, rtol=0)
        np.testing.assert_allclose(v[:, 0], imu.sagittal_gyro_rad_s * DEG, rtol=1e-12)
        kin = sample.kinematics[imu.side]
        np.testing.assert_allclose(v[:, 1], kin.rate_deg_s, rtol=1e-12)
        names = rrd[f"/recording/{key}/rate/measured"].static_value("SeriesLines:names")
        assert len(names) == 2 and "raw" in names[0] and "filtered" in names[1]
        t_ns, v = rrd[f"/recording/{key}/angle/measured"].scalars("recording_time")
        np.testing.assert_allclose(v, kin.angle_deg, rtol=1e-12)
        assert t_ns.size == kin.time_s.size


def _overlay_strides(events_json):
    to = np.array(sorted(e["t_s"] for e in events_json["events"] if e["valid"] and e["side"] == "right" and e["name"] == "toe_off"))
    pairs = np.column_stack([to[:-1], to[1:]])
    d = np.diff(to)
    return pairs[(d >= 0.5) & (d <= 2.5)]


def test_overlaid_strides_are_the_fits_toe_offs(sample):
    """`rerun_view.overlay_strides` (vectorised) against `fusion.recording.measured_toe_offs`."""
    from fusion.recording import measured_toe_offs
    from pipeline.rerun_view import overlay_strides

    kins = {**sample.kinematics, **{f"{s}_thigh": k for s, k in sample.thigh_kinematics.items()}}
    to = measured_toe_offs(sample.recording, sample.events, kins)
    d = np.diff(to)
    want = np.column_stack([to[:-1], to[1:]])[(d >= 0.5) & (d <= 2.5)]
    np.testing.assert_array_equal(overlay_strides(sample), want)


def test_each_strides_model_overlay_and_residual(saved, sample):
    """The model at each overlaid sample equals `model.fit.cycle_rates` at that sample's % of its
    right toe-off stride (the fit's own alignment, toe-off shift included); the residual is the
    filtered rate minus it; averaged over strides on the fit's 2 % grid it reproduces the fit's RMS."""
    from model.fit import cycle_rates

    _path, rrd, run_json, events_json = saved
    fit = sample.fit
    assert fit is not None and run_json["fit"]["toe_off_shift_s"] == pytest.approx(fit.toe_off_shift_s, abs=1e-4)
    strides = _overlay_strides(events_json)
    assert len(strides) >= 8
    for side in ("right", "left"):
        sig = f"{side}_shank"
        kin = sample.kinematics[side]
        t_ns, model = rrd[f"/recording/{sig}/rate/model"].scalars("recording_time")
        _t, resid = rrd[f"/recording/{sig}/residual"].scalars("recording_time")
        ok = np.isfinite(model)
        t = t_ns[ok] / 1e9
        k = np.searchsorted(strides[:, 0], t + 1e-7, side="right") - 1
        a, b = strides[k, 0], strides[k, 1]
        assert np.all((t >= a - 1e-6) & (t < b + 1e-6))
        # every sample inside a stride is overlaid, once
        inside = sum(int(((kin.time_s >= s0) & (kin.time_s < s1)).sum()) for s0, s1 in strides)
        assert ok.sum() == inside
        pct = 100.0 * (t - a) / (b - a)
        want = cycle_rates(fit.cycle, pct, names=(sig,), shift_s=fit.toe_off_shift_s)[sig]
        # t read back from integer ns of a ~1.7e9 s clock (float64 steps of 2.4e-7 s): rates agree to 0.01 deg/s
        # plus what one such step moves the model where it is steep (≈ 6e4 deg/s² around heel strike)
        step = 100.0 * 2.5e-7 / (b - a)
        lo, hi = (cycle_rates(fit.cycle, pct + s, names=(sig,), shift_s=fit.toe_off_shift_s)[sig] for s in (-step, step))
        slack = 1e-2 + np.abs(hi - lo)
        assert np.all(np.abs(model[ok] - want) <= slack), float(np.max(np.abs(model[ok] - want) - slack))
        meas = np.interp(t, kin.time_s, kin.rate_deg_s)
        np.testing.assert_allclose(resid[ok], meas - model[ok], atol=1e-2)
        # the residual's stride mean on the fit's grid: its RMS is the fit's reported RMS (same strides)
        bins = np.clip(np.round(pct / 2.0).astype(int), 0, 50)
        mean_resid = np.array([resid[ok][bins == i].mean() for i in range(51)])
        rms = float(np.sqrt(np.mean(mean_resid**2)))
        assert rms == pytest.approx(fit.rms_deg_s[sig], rel=0.25, abs=3.0), (side, rms, fit.rms_deg_s[sig])


def test_text_log_holds_warnings_events_and_rejected_strides(saved, sample):
    _path, rrd, run_json, events_json = saved
    t_ns, rows = rrd["/recording/log"].rows("recording_time", "TextLog:text")
    text = [r[0] for r in rows]
    _t, levels = rrd["/recording/log"].rows("recording_time", "TextLog:level")
    rejected = [s for s in run_json["strides"] if not s["valid"]]
    assert len(text) == len(run_json["warnings"]) + len(run_json["events"]) + len(rejected)
    for w in run_json["warnings"]:
        assert f"warning: {w}" in text
    assert sum(lv[0] == "WARN" for lv in levels) == len(run_json["warnings"]) + sum(not e["valid"] for e in run_json["events"]) + len(rejected)
    for e in run_json["events"]:
        if not e["valid"]:
            assert any(e["reason"] in x for x in text)
    assert np.all(np.diff(t_ns) >= 0)
    # stride validity steps: one row per stride plus the last stride's end
    for side in ("right", "left"):
        st = [s for s in run_json["strides"] if s["side"] == side]
        t_ns, v = rrd[f"/recording/strides/{side}"].scalars("recording_time")
        assert t_ns.size == len(st) + 1
        np.testing.assert_array_equal(v[:-1], [1.0 if s["valid"] else 0.0 for s in st])
        np.testing.assert_allclose(t_ns[:-1] / 1e9, [s["start_s"] for s in st], atol=1e-6)


def test_cycle_timeline_against_winter(saved, sample):
    from pipeline.cmd_run import DEFAULT_WINTER
    from pipeline.winter import compare_with_winter, load_winter

    _path, rrd, _run, _ev = saved
    wp, wm, wsd = load_winter(DEFAULT_WINTER)
    for k, j in enumerate(("hip", "knee", "ankle")):
        t, v = rrd[f"/cycle/{j}/winter/mean"].scalars("gait_cycle_pct")
        np.testing.assert_array_equal(t, wp.astype(int))
        np.testing.assert_allclose(v, wm[:, k])
        _t, lo = rrd[f"/cycle/{j}/winter/minus_sd"].scalars("gait_cycle_pct")
        np.testing.assert_allclose(lo, wm[:, k] - wsd[:, k])
        t, v = rrd[f"/cycle/{j}/model/right"].scalars("gait_cycle_pct")
        np.testing.assert_array_equal(t, np.arange(101))
    cyc = sample.fit.cycle
    if not cyc.valid:
        pytest.skip(f"the fitted cycle is not a valid gait ({cyc.reason}): no heel strike to compare from")
    cmp = compare_with_winter(cyc, DEFAULT_WINTER)  # winter.py's own re-basing to right heel strike
    for k, j in enumerate(("hip", "knee", "ankle")):
        _t, v = rrd[f"/cycle/{j}/model/right"].scalars("gait_cycle_pct")
        np.testing.assert_allclose(v[wp.astype(int)], cmp.predicted_deg[:, k], atol=0.05)


def test_stick_figure_geometry(saved, sample, events_strides=None):
    _path, rrd, _run, events_json = saved
    body = sample.subject.body
    t_ns, strips = rrd["/figure/model"].rows("recording_time", "LineStrips2D:strips")
    assert len(strips) == 50 * len(_overlay_strides(events_json))
    feet_y = []
    for row in strips[::7]:
        assert len(row) == 3  # left leg, right leg, pelvis
        for leg in row[:2]:
            p = np.array(leg)
            assert np.linalg.norm(p[1] - p[0]) == pytest.approx(body.L1, abs=1e-5)
            assert np.linalg.norm(p[2] - p[1]) == pytest.approx(body.L2, abs=1e-5)
            feet_y += [p[3, 1], p[4, 1]]  # heel, toe (screen y: down is +, the ground is 0)
    assert max(feet_y) == pytest.approx(0.0, abs=2e-3)  # feet reach the ground, never go through it
    _t, pct_rows = rrd["/figure/model"].rows("gait_cycle_pct", "LineStrips2D:strips")
    assert len(pct_rows) == 101
    _t, labels = rrd["/figure/model"].rows("gait_cycle_pct", "LineStrips2D:labels")
    assert {lab[-1] for lab in labels} <= {"right swing", "left swing", "double stance (right in front)", "double stance (left in front)"}


def test_thigh_imus_and_measured_joint_angles(tmp_path, capsys):
    """Dorschky P01 (both shanks and thighs): every IMU's signals, the thighs' overlays, and the
    measured hip (thigh inclination) and knee (thigh − shank) per stride on the cycle timeline."""
    from pipeline.cli import main
    from pipeline.rerun_read import read_rrd

    out = tmp_path / "dorschky.rrd"
    assert main(["run", str(DORSCHKY), "--rerun", str(out), "--quiet", "--json"]) == 0
    run_json = json.loads(capsys.readouterr().out)
    rrd = read_rrd(out)
    from ingest import open_recording

    rec = open_recording(DORSCHKY)
    raw = sorted(p for p in rrd if p.endswith("/rate/measured"))
    assert raw == sorted(f"/recording/{i.side}_{i.segment}/rate/measured" for i in rec.imus) and len(raw) == 4
    for i in rec.imus:  # every IMU's raw gyro, as recorded
        _t, v = rrd[f"/recording/{i.side}_{i.segment}/rate/measured"].series("recording_time")
        np.testing.assert_allclose(v[:, 0], i.sagittal_gyro_rad_s * DEG, rtol=1e-12)
    for seg in ("right_thigh", "left_thigh"):
        assert f"/recording/{seg}/rate/model" in rrd and f"/recording/{seg}/residual" in rrd
    for side in ("right", "left"):
        valid = [s for s in run_json["strides"] if s["side"] == side and s["valid"]]
        for j in ("hip", "knee"):
            t, per_pct = rrd[f"/cycle/{j}/measured/{side}/strides"].rows("gait_cycle_pct", "Scalars:scalars")
            np.testing.assert_array_equal(t, np.arange(101))
            rows = np.array(per_pct).T  # (strides, 101): one series per stride
            assert 0 < len(rows) <= len(valid)
            _t, mean = rrd[f"/cycle/{j}/measured/{side}/mean"].scalars("gait_cycle_pct")
            np.testing.assert_allclose(mean, rows.mean(axis=0), atol=1e-9)
        # knee = thigh − shank inclination, at the first stride's heel strike
        s0 = valid[0]["start_s"]
        th_t, th = rrd[f"/recording/{side}_thigh/angle/measured"].scalars("recording_time")
        sh_t, sh = rrd[f"/recording/{side}_shank/angle/measured"].scalars("recording_time")
        knee0 = np.interp(s0, th_t / 1e9, th) - np.interp(s0, sh_t / 1e9, sh)
        _t, per_pct = rrd[f"/cycle/knee/measured/{side}/strides"].rows("gait_cycle_pct", "Scalars:scalars")
        assert per_pct[0][0] == pytest.approx(knee0, abs=0.5)  # 0 % of the first stride
    assert "/cycle/ankle/measured/right/mean" not in rrd  # no foot sensor: no measured ankle


def test_video_frames_and_keypoints_on_the_recordings_clock(tmp_path, capsys):
    """A keypoint JSON extracted from a video (MediaPipe layout) and the video itself (mp4v, which
    Rerun cannot play, so transcoded to VP9): one frame reference per keypoint frame at the
    keypoints' times, the keypoints drawn in the video's pixels exactly where the JSON has them."""
    import cv2

    from ingest.keypoints import MEDIAPIPE_33, write_mediapipe_json
    from ingest.synthetic import synthesize_keypoints, synthesize_walk
    from pipeline.cli import main
    from pipeline.rerun_read import read_rrd

    fps, px_per_m, W, H = 30.0, 60.0, 160, 120
    walk = synthesize_walk(n_strides=8, rate_hz=100.0, seed=3)
    kp = synthesize_keypoints(walk, fps=fps)
    n = kp.time_s.size
    pix = np.full((n, 33, 2), np.nan)
    for name in kp.names:
        side, point = name.split("_")
        j = MEDIAPIPE_33.index(f"{side}_{'foot_index' if point == 'toe' else point}")
        xy = kp.point(name)
        pix[:, j, 0] = 20.0 + xy[:, 0] * px_per_m
        pix[:, j, 1] = 110.0 - xy[:, 1] * px_per_m
    vis = np.where(np.isfinite(pix[..., 0]), 1.0, 0.0)
    track = tmp_path / "walk_pose.json"
    write_mediapipe_json(track, np.nan_to_num(pix), vis, image_width=W, image_height=H, fps=fps)
    video = tmp_path / "walk.mp4"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), fps, (W, H))
    for i in range(n):
        frame = np.full((H, W, 3), 40, np.uint8)
        cv2.putText(frame, str(i), (5, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        w.write(frame)
    w.release()
    out = tmp_path / "video.rrd"
    assert main(["run", str(track), "--rerun", str(out), "--rerun-video", str(video), "--quiet", "--json",
                 "--sex", "male", "--stature-m", "1.75", "--mass-kg", "70"]) == 0
    capsys.readouterr()
    rrd = read_rrd(out)
    frames = rrd["/video/frames"]
    blob = frames.static_value("AssetVideo:blob")  # one blob per row
    assert blob is not None and bytes(blob[0][:12])[4:8] == b"ftyp"  # an MP4
    import rerun as rr

    playable = tmp_path / "logged.mp4"
    playable.write_bytes(bytes(blob[0]))
    assert len(rr.AssetVideo(path=str(playable)).read_frame_timestamps_nanos()) == n  # rerun decodes it (mp4v it does not)
    t_ns, refs = frames.rows("recording_time", "VideoFrameReference:timestamp")
    assert len(refs) == n
    np.testing.assert_allclose(t_ns / 1e9, np.arange(n) / fps, atol=1e-6)
    np.testing.assert_allclose(np.array([r[0] if isinstance(r, list) else r for r in refs], float) / 1e9, np.arange(n) / fps, atol=2e-3)
    t_ns, pts = rrd["/video/keypoints"].rows("recording_time", "Points2D:positions")
    assert len(pts) == n
    legs = [MEDIAPIPE_33.index(f"{s}_{p}") for s in ("left", "right") for p in ("hip", "knee", "ankle", "heel", "foot_index")]
    for i in (0, n // 3, n - 1):
        got = np.array(pts[i])
        want = pix[i, legs]
        assert got.shape == want.shape
        # the same points, in some order: each wanted pixel has a logged one within 1e-3 px
        d = np.linalg.norm(got[None, :, :] - want[:, None, :], axis=2)
        assert d.min(axis=1).max() < 1e-3
    assert {"/figure/keypoints/points", "/figure/keypoints/right_leg", "/figure/keypoints/left_leg"} <= set(rrd)
    # the keypoints give measured ankle angles on the cycle timeline
    assert "/cycle/ankle/measured/right/mean" in rrd


def test_rejected_events_and_strides_are_marked(shared_data, tmp_path, capsys):
    """A real walk (Marpino Young_20180518_1: two events rejected as weak swings, one stride rejected):
    the rejected events are orange markers of their own at their `events --json` times, and the log
    says why, at those times."""
    from pipeline.cli import main
    from pipeline.rerun_read import read_rrd

    walk = shared_data / "marpino_walking_dataset" / "csv" / "Young_20180518_1.csv"
    ev = _json(capsys, ["events", str(walk), "--json"])
    rejected = [e for e in ev["events"] if not e["valid"]]
    assert rejected, "the walk was chosen for its rejected events"
    out = tmp_path / "marpino.rrd"
    assert main(["run", str(walk), "--rerun", str(out), "--quiet", "--sex", "male", "--stature-m", "1.75", "--mass-kg", "70"]) == 0
    capsys.readouterr()
    rrd = read_rrd(out)
    for side in ("right", "left"):
        for name in ("heel_strike", "toe_off"):
            want = sorted(e["t_s"] for e in rejected if e["side"] == side and e["name"] == name)
            p = f"/recording/{side}_shank/rate/{name}_rejected"
            if not want:
                assert p not in rrd
                continue
            t_ns, _v = rrd[p].scalars("recording_time")
            np.testing.assert_allclose(t_ns / 1e9, want, atol=1e-6)
            assert rrd[p].static_value("SeriesPoints:colors") is not None
    t_ns, rows = rrd["/recording/log"].rows("recording_time", "TextLog:text")
    for e in rejected:
        i = int(np.argmin(np.abs(t_ns / 1e9 - e["t_s"])))
        near = [rows[k][0] for k in range(len(rows)) if abs(t_ns[k] / 1e9 - e["t_s"]) < 1e-6]
        assert any(f"rejected ({e['reason']})" in x and e["name"].replace("_", " ") in x for x in near), (e, rows[i])
    bad = [s for s in ev["strides"] if not s["valid"]]
    assert any("stride" in r[0] and bad[0]["reason"] in r[0] for r in rows)
    t_ns, v = rrd[f"/recording/strides/{bad[0]['side']}"].scalars("recording_time")
    k = int(np.argmin(np.abs(t_ns / 1e9 - bad[0]["start_s"])))
    assert v[k] == 0.0


def test_library_entry_points(saved, sample, tmp_path):
    """`save_recording_rrd` writes what `ppclmp run --rerun` writes; the older `save_cycle_rrd(...,
    measured=, measured_mean=)` (one cycle with the measured strides on its clock) still works."""
    from pipeline.rerun_read import read_rrd
    from pipeline.rerun_view import save_cycle_rrd, save_recording_rrd
    from pipeline.run import rerun_fit_measured, rerun_measured, shown_cycle

    _path, rrd, _run, _ev = saved
    view = save_recording_rrd(tmp_path / "lib.rrd", sample)
    lib = read_rrd(tmp_path / "lib.rrd")
    assert set(lib) == set(rrd) and view.rows["/recording/log"] == len(rrd["/recording/log"].rows("recording_time", "TextLog:text")[0])
    fm = rerun_fit_measured(sample)
    save_cycle_rrd(tmp_path / "cycle.rrd", sample.subject.body, shown_cycle(sample), measured=rerun_measured(sample), measured_mean=fm)
    cyc = read_rrd(tmp_path / "cycle.rrd")
    t, m = cyc["/model/right_shank/measured/mean"].scalars("cycle_time")
    np.testing.assert_allclose(m, fm["right_shank"][1], atol=1e-12)
    assert "/model/right_shank/measured" in cyc and "/model/knee/right" in cyc
