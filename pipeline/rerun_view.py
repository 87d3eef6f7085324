"""Rerun views of a recording measured against the PPCLMP model, and of model-only cycles
(rerun-sdk 0.41 API). This module owns every entity path, every colour (from `pipeline.style`) and
the blueprints; `pipeline.rerun_sink` owns where the stream goes (file, viewer, web server).

Timelines
  ``recording_time``  the recording's own clock: the very ``t_s`` numbers of ``ppclmp events --json``
                      (MCAP log time / 1e9; a timestamp timeline for an MCAP, a duration otherwise).
  ``gait_cycle_pct``  % of each leg's stride from its own heel strike (Winter's 0 %), 0…100.
  ``cycle_time``      model-only views (`simulate`, `periodic`): s from right toe-off (the model's t0).

Entity tree (``SEG`` is right_shank, left_shank, right_thigh, left_thigh — or any other IMU's
``side_segment``; ``J`` hip, knee, ankle; ``SIDE`` right, left)
  /recording/SEG/rate/measured     two series, the sagittal gyro as recorded and the fusion's smoothed
                                   rate (`segment_kinematics`), on the IMU's sample grid (deg/s)
  /recording/SEG/rate/raw, …/filtered  instead, when there is only one of them (an IMU without
                                   kinematics, a keypoint-derived segment) or their grids differ
  /recording/SEG/rate/model        the fitted (else predicted) cycle laid over each stride
  /recording/SEG/residual          filtered − model (deg/s)
  /recording/SEG/angle/measured    segment inclination (deg, θ_i1 − θ_i2 for a shank, θ_i1 for a thigh)
  /recording/SEG/angle/model
  /recording/SIDE_shank/rate/EVENT[_rejected]  detected heel strikes / toe-offs as markers
  /recording/strides/SIDE          1 from a valid stride's heel strike, 0 from a rejected one (step)
  /recording/log                   text log: warnings, events (valid or why rejected), rejected strides
  /figure/model/…, /figure/keypoints/…, /figure/ground   the planar stick figure, hip-centred
  /video/frames, /video/keypoints  the source video (VP9/H.264/AV1 MP4) with the keypoints on it
  /cycle/J/winter/{mean,minus_sd,plus_sd}, /cycle/J/model/SIDE,
  /cycle/J/measured/SIDE/{mean,minus_sd,plus_sd}, /cycle/J/measured/SIDE/strides (one series per stride)
  /model/J/SIDE, /model/SEG/rate   model-only views on ``cycle_time``
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import style

TIMELINE = "recording_time"
CYCLE_TIMELINE = "gait_cycle_pct"
MODEL_TIMELINE = "cycle_time"
APPLICATION_ID = "ppclmp"

JOINTS = ("hip", "knee", "ankle")
SIDES = ("right", "left")
SEGMENT_KEYS = ("right_shank", "left_shank", "right_thigh", "left_thigh")
# θ columns (left θ11 θ12 θ13, right θ21 θ22 θ23) of a segment's inclination: thigh θ_i1, shank θ_i1 − θ_i2
_SEGMENT_COLS = {"right_thigh": (3, None), "right_shank": (3, 4), "left_thigh": (0, None), "left_shank": (0, 1)}
_JOINT_COL = {("left", "hip"): 0, ("left", "knee"): 1, ("left", "ankle"): 2,
              ("right", "hip"): 3, ("right", "knee"): 4, ("right", "ankle"): 5}
EVENT_NAMES = ("heel_strike", "toe_off")
_EVENT_MARKER = {"heel_strike": "Down", "toe_off": "Up"}
FIGURE_FRAMES_PER_STRIDE = 50  # the stick figure on the recording's clock: every 2 % of each stride
_CHAIN = ("hip", "knee", "ankle", "heel", "toe", "ankle")
KEYPOINTS_BESIDE_M = 1.2  # the keypoint figure drawn this far ahead of the model's (both hip-centred)
PELVIS_M = 0.12  # the pelvis/trunk stub drawn above the hip (the model has no pelvis segment)


# ------------------------------------------------------------------------------------ entity paths
def seg_rate(seg: str, kind: str) -> str:
    return f"/recording/{seg}/rate/{kind}"


def seg_residual(seg: str) -> str:
    return f"/recording/{seg}/residual"


def seg_angle(seg: str, kind: str) -> str:
    return f"/recording/{seg}/angle/{kind}"


def event_path(side: str, name: str, valid: bool) -> str:
    return f"/recording/{side}_shank/rate/{name}" + ("" if valid else "_rejected")


def stride_path(side: str) -> str:
    return f"/recording/strides/{side}"


LOG_PATH = "/recording/log"
FIGURE = "/figure"
FIGURE_GROUND = "/figure/ground"
VIDEO_FRAMES = "/video/frames"
VIDEO_KEYPOINTS = "/video/keypoints"


def cycle_path(joint: str, *parts: str) -> str:
    return "/".join(("/cycle", joint, *parts))


def model_path(*parts: str) -> str:
    return "/".join(("/model", *parts))


# ------------------------------------------------------------------------------------------ colours
def _rgba(rgb, alpha: int = 255) -> tuple[int, int, int, int]:
    return (*rgb, alpha)


def _lighter(rgb, f: float = 0.55) -> tuple[int, int, int]:
    return tuple(int(round(c + (255 - c) * f)) for c in rgb)


def _series(rec: rr.RecordingStream, path: str, name: str, rgb, width: float = 1.5, alpha: int = 255, step: bool = False) -> None:
    kw = {"interpolation_mode": "StepAfter"} if step else {}
    rec.log(path, rr.SeriesLines(colors=[_rgba(rgb, alpha)], names=[name], widths=[width], **kw), static=True)


def _time_column(timeline: str, t_s: np.ndarray, kind: str) -> rr.TimeColumn:
    t = np.asarray(t_s, dtype=float)
    if kind == "timestamp":
        return rr.TimeColumn(timeline, timestamp=np.round(t * 1e9).astype("datetime64[ns]"))
    return rr.TimeColumn(timeline, duration=np.round(t * 1e9).astype("timedelta64[ns]"))


def _scalars(rec: rr.RecordingStream, path: str, timeline: str, t_s, values, kind: str = "duration") -> None:
    rec.send_columns(path, indexes=[_time_column(timeline, t_s, kind)],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _pct_scalars(rec: rr.RecordingStream, path: str, pct, values) -> None:
    rec.send_columns(path, indexes=[rr.TimeColumn(CYCLE_TIMELINE, sequence=np.asarray(pct, dtype=np.int64))],
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


# ------------------------------------------------------------------------------------- the model
def _cycle_samples(cycle):
    """The cycle's samples with the duplicates at phase boundaries dropped, and its period."""
    keep = np.r_[True, np.diff(cycle.t) > 0]
    T = cycle.cycle_time_s if cycle.valid else float(cycle.t[keep][-1])
    return keep, T


def cycle_time_at(cycle, pct: np.ndarray, shift_s: float = 0.0) -> np.ndarray:
    """The model's time at ``pct`` % of a measured right toe-off → toe-off stride whose 0 % lies
    ``shift_s`` before the model's t0 (`model.fit.cycle_rates`' convention, wrapped round a valid cycle)."""
    _keep, T = _cycle_samples(cycle)
    tau = np.asarray(pct, float) / 100.0 * T
    return (tau + shift_s) % T if cycle.valid else tau


def segment_model(cycle, seg: str, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model inclination (deg) and rate (deg/s) of segment `seg` at model times `tau`."""
    keep, _T = _cycle_samples(cycle)
    a, b = _SEGMENT_COLS[seg]
    t = cycle.t[keep]
    th, dth = cycle.theta[keep], cycle.dtheta[keep]
    ang = th[:, a] - (th[:, b] if b is not None else 0.0)
    rate = dth[:, a] - (dth[:, b] if b is not None else 0.0)
    return np.interp(tau, t, ang), np.interp(tau, t, rate)


def _phase_at(cycle, tau: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(cycle.t, tau, side="right") - 1, 0, len(cycle.t) - 1)
    return np.asarray(cycle.phase, dtype=object)[idx]


def _in_swing(phase: str, side: str) -> bool:
    return str(phase).endswith(f"{side} swing")


def figure_frames(body, cycle, tau: np.ndarray):
    """Stick-figure frames at model times `tau`: (strips per frame, RGBA colours per frame, phase
    labels (n,)). Strips per frame: left leg, right leg (hip, knee, ankle, heel, toe, ankle), the
    pelvis stub above the hip. x from the hip (the figure walks on the spot), y the height above the
    ground, flipped for the screen (y down): the ground is the line y = 0."""
    from model.kinematics import leg_points

    keep, _T = _cycle_samples(cycle)
    t = cycle.t[keep]
    th = np.column_stack([np.interp(tau, t, cycle.theta[keep][:, j]) for j in range(6)])
    hip_y = np.interp(tau, t, cycle.hip_xy_m[keep][:, 1])
    pts = leg_points(body, th, np.column_stack([np.zeros_like(hip_y), hip_y]))
    phase = _phase_at(cycle, tau)
    strips, colors = [], []
    for i in range(len(tau)):
        row_s, row_c = [], []
        for side in ("left", "right"):
            row_s.append(np.array([pts[f"{side}_{p}"][i] for p in _CHAIN]) * [1.0, -1.0])
            rgb = style.side_rgb(side)
            row_c.append(_rgba(_lighter(rgb) if _in_swing(phase[i], side) else rgb))
        row_s.append(np.array([[0.0, -hip_y[i]], [0.0, -hip_y[i] - PELVIS_M]]))
        row_c.append(_rgba(style.phase_rgb(phase[i])))
        strips.append(row_s)
        colors.append(row_c)
    return strips, colors, phase


def strips_array(points: np.ndarray, lengths) -> "pa.Array":
    """LineStrip2D components as one Arrow array, built in numpy: `points` (N, 2) of every strip
    one after the other, `lengths` the points per strip (rerun's per-strip Python conversion costs
    ~70 µs a strip, which a long recording's stick figure cannot afford)."""
    import pyarrow as pa

    dtype = rr.components.LineStrip2DBatch._ARROW_DATATYPE
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1), type=pa.float32())
    inner = pa.FixedSizeListArray.from_arrays(flat, type=dtype.value_type)
    offsets = pa.array(np.r_[0, np.cumsum(np.asarray(lengths, dtype=np.int64))].astype(np.int32), type=pa.int32())
    return pa.ListArray.from_arrays(offsets, inner, type=dtype)


def _log_figure_rows(rec, index: rr.TimeColumn, strips, colors, labels=None, repeat: int = 1) -> None:
    """Stick-figure frames (`figure_frames`) as rows of `index`; `repeat`: the frames tiled that
    many times (the same cycle laid over each stride)."""
    flat = [s for row in strips for s in row]
    pts = np.tile(np.concatenate(flat), (repeat, 1))
    lens = np.tile([len(s) for s in flat], repeat)
    cols = np.tile(np.array([c for row in colors for c in row], dtype=np.uint8), (repeat, 1))
    per_row = np.tile([len(row) for row in strips], repeat)
    kw = {}
    if labels is not None:
        kw["labels"] = [lab for row, lab in zip(strips, labels) for lab in ([""] * (len(row) - 1) + [lab])] * repeat
    rec.send_columns(f"{FIGURE}/model", indexes=[index],
                     columns=rr.LineStrips2D.columns(strips=strips_array(pts, lens), colors=cols,
                                                     radii=np.full(len(lens), 0.012, np.float32), **kw).partition(per_row))


def _log_ground(rec) -> None:
    rec.log(FIGURE_GROUND, rr.LineStrips2D([[[-1.0, 0.0], [1.0 + KEYPOINTS_BESIDE_M, 0.0]]], colors=[_rgba(style.GROUND_RGB)],
                                           radii=[0.004]), static=True)


# -------------------------------------------------------------------------------- model-only views
def log_model_cycle(rec: rr.RecordingStream, body, cycle, frame_every_s: float = 0.01) -> None:
    """A predicted cycle on its own clock (``cycle_time``, s from right toe-off): joint angles per
    side, segment rates, the stick figure with the phase by colour (`simulate`, `periodic`)."""
    keep, _T = _cycle_samples(cycle)
    t = cycle.t[keep]
    for side in SIDES:
        for j in JOINTS:
            p = model_path(j, side)
            _series(rec, p, f"θ_{1 if side == 'left' else 2}{JOINTS.index(j) + 1} {side} {j} (deg)", style.side_rgb(side))
            _scalars(rec, p, MODEL_TIMELINE, t, cycle.theta[keep][:, _JOINT_COL[(side, j)]])
    for seg in SEGMENT_KEYS:
        ang, rate = segment_model(cycle, seg, t)
        side = seg.split("_")[0]
        p = model_path(seg, "rate")
        _series(rec, p, f"{seg.replace('_', ' ')} rate (deg/s)", style.side_rgb(side), width=1.0 if seg.endswith("thigh") else 2.0)
        _scalars(rec, p, MODEL_TIMELINE, t, rate)
    tau = np.arange(0.0, float(t[-1]) + 1e-12, frame_every_s)
    strips, colors, phase = figure_frames(body, cycle, tau)
    labels = [style.PHASE_SHORT.get(str(p), str(p)) for p in phase]
    _log_figure_rows(rec, _time_column(MODEL_TIMELINE, tau, "duration"), strips, colors, labels)
    _log_ground(rec)
    lines = [f"{'valid gait cycle' if cycle.valid else 'invalid gait: ' + str(cycle.reason)}"]
    for e in cycle.events:
        lines.append(f"{e.side} {e.name} at {e.t_s:.3f} s")
    rec.send_columns(LOG_PATH, indexes=[_time_column(MODEL_TIMELINE, [0.0] + [e.t_s for e in cycle.events], "duration")],
                     columns=rr.TextLog.columns(text=lines, level=["INFO" if cycle.valid else "WARN"] + ["INFO"] * len(cycle.events)))


def model_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial2DView(origin=FIGURE, name="stick figure (sagittal, m; phase by colour)"),
                         rrb.TextLogView(origin=LOG_PATH, name="events"), row_shares=[3, 1]),
            rrb.Vertical(*[rrb.TimeSeriesView(origin=model_path(j), name=f"{j} θ_i{k} (deg)") for k, j in enumerate(JOINTS, 1)],
                         rrb.TimeSeriesView(origin="/model", contents=[f"+ {model_path(s, 'rate')}" for s in SEGMENT_KEYS],
                                            name="segment rates (deg/s)")),
            column_shares=[2, 3]),
        rrb.TimePanel(timeline=MODEL_TIMELINE),
        collapse_panels=True)


# ----------------------------------------------------------------------------------- a recording
@dataclass
class Segment:
    key: str
    kin: object | None  # fusion.shank_kf.ShankKinematics
    imu: object | None  # ingest.records.ImuRecording


@dataclass
class RecordingView:
    """What `log_recording` logged, for the caller and the tests: counts per entity path."""

    timeline_kind: str
    rows: dict = field(default_factory=dict)
    strides: list = field(default_factory=list)  # (start_s, end_s) of the right toe-off strides overlaid

    def add(self, path: str, n: int) -> None:
        self.rows[path] = self.rows.get(path, 0) + int(n)


def timeline_kind(time_origin: dict | None) -> str:
    return "timestamp" if (time_origin or {}).get("source") == "mcap_log_time" else "duration"


def segments_of(res) -> dict[str, Segment]:
    """Every IMU of the recording and every segment the fusion gave kinematics for."""
    out: dict[str, Segment] = {}
    kins = {f"{s}_shank": k for s, k in res.kinematics.items()}
    kins.update({f"{s}_thigh": k for s, k in res.thigh_kinematics.items()})
    for imu in res.recording.imus:
        key = f"{imu.side}_{imu.segment}"
        out[key] = Segment(key, kins.get(key), imu)
    for key, k in kins.items():
        if key not in out:
            out[key] = Segment(key, k, None)
    return dict(sorted(out.items(), key=lambda kv: (SEGMENT_KEYS.index(kv[0]) if kv[0] in SEGMENT_KEYS else 9, kv[0])))


def overlay_strides(res) -> np.ndarray:
    """(n, 2) right toe-off → toe-off intervals the model is laid over: consecutive valid right
    toe-offs `run.MIN_STRIDE_S`–`MAX_STRIDE_S` apart (fusion's stride gate, 0.6–2.5 s) at which
    every segment has finite kinematics — the toe-offs the fit used
    (`fusion.recording.measured_toe_offs`, here vectorised: its per-toe-off loop cost 0.6 s on a
    one-hour log)."""
    from .run import MAX_STRIDE_S, MIN_STRIDE_S

    to = np.array(sorted(e.t_s for e in res.events.events if e.valid and e.side == "right" and e.name == "toe_off"))
    for k in [*res.kinematics.values(), *res.thigh_kinematics.values()]:
        if not to.size:
            break
        t = k.time_s
        i = np.clip(np.searchsorted(t, to) - 1, 0, t.size - 2)
        ok = (to >= t[0]) & (to <= t[-1])
        for y in (k.angle_deg, k.rate_deg_s):
            ok &= np.isfinite(y[i]) & np.isfinite(y[i + 1])
        to = to[ok]
    if to.size < 2:
        return np.zeros((0, 2))
    pairs = np.column_stack([to[:-1], to[1:]])
    d = pairs[:, 1] - pairs[:, 0]
    return pairs[(d >= MIN_STRIDE_S) & (d <= MAX_STRIDE_S)]


def stride_samples(time_s: np.ndarray, strides: np.ndarray):
    """Indices of the samples inside each stride [a, b) and their % of it, concatenated, plus
    the stride number of each sample."""
    lo = np.searchsorted(time_s, strides[:, 0], side="left")
    hi = np.searchsorted(time_s, strides[:, 1], side="left")
    counts = np.maximum(hi - lo, 0)
    k = np.repeat(np.arange(len(strides)), counts)
    idx = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)]) if len(strides) else np.zeros(0, int)
    a, b = strides[k, 0], strides[k, 1]
    pct = 100.0 * (time_s[idx] - a) / (b - a)
    return idx.astype(int), pct, k


def _with_gaps(t: np.ndarray, k: np.ndarray, y_list, strides: np.ndarray):
    """Insert one NaN sample after each stride that the next one does not start where it ends, so
    that a line is not drawn across the gap."""
    if t.size == 0:
        return t, y_list
    last = np.r_[k[1:] != k[:-1], True]
    ends = np.flatnonzero(last)
    nxt = np.r_[strides[1:, 0], np.inf]
    gap = ends[nxt[k[ends]] > strides[k[ends], 1] + 1e-9]
    gap = gap[gap < t.size - 1] if gap.size else gap
    if gap.size == 0:
        return t, y_list
    t2 = np.insert(t, gap + 1, t[gap] + 1e-6)
    return t2, [np.insert(np.asarray(y, float), gap + 1, np.nan) for y in y_list]


def log_recording(rec: rr.RecordingStream, res, *, video: str | None = None) -> RecordingView:
    """Everything about one `pipeline.run.RunResult` on its own clock (see the module docstring)."""
    from .run import shown_cycle

    kind = timeline_kind(res.events.time_origin)
    view = RecordingView(kind)
    segs = segments_of(res)
    cycle = shown_cycle(res)
    shift = res.fit.toe_off_shift_s if res.fit is not None else 0.0
    strides = overlay_strides(res) if len(cycle.t) else np.zeros((0, 2))
    view.strides = [tuple(map(float, s)) for s in strides]

    def scal(path, t, y):
        _scalars(rec, path, TIMELINE, t, y, kind)
        view.add(path, len(t))

    # -- measured signals and the model laid over each stride
    for key, s in segs.items():
        _log_segment(rec, key, s, cycle, strides, shift, kind, view, scal)
    # -- events as markers on the shank rate, rejected strides, the text log
    _log_events(rec, res, segs, kind, view, scal)
    # -- the stick figure on the recording's clock, beside the keypoints
    if len(strides) and len(cycle.t):
        pct = np.arange(FIGURE_FRAMES_PER_STRIDE) * (100.0 / FIGURE_FRAMES_PER_STRIDE)
        strips, colors, _phase = figure_frames(res.subject.body, cycle, cycle_time_at(cycle, pct, shift))
        n = len(strides)
        t = (strides[:, :1] + (strides[:, 1:] - strides[:, :1]) * pct[None, :] / 100.0).ravel()
        _log_figure_rows(rec, _time_column(TIMELINE, t, kind), strips, colors, repeat=n)
        view.add(f"{FIGURE}/model", len(t))
    _log_ground(rec)
    kp = res.recording.keypoints
    if kp is not None and kp.time_s.size:
        view.add(f"{FIGURE}/keypoints", log_keypoint_figure(rec, kp, kind))
        if video is not None:
            view.add(VIDEO_FRAMES, log_video(rec, video, kp, kind))

    # -- the second timeline: % of each stride from heel strike, beside Winter's band
    log_cycle_pct(rec, res, cycle, view)
    return view


def _log_segment(rec, key: str, s, cycle, strides, shift: float, kind: str, view: RecordingView, scal) -> None:
    """One segment's measured rate (raw and filtered) and angle, and, over each stride, the
    model's rate and angle and the measured − model residual."""
    side = key.split("_")[0]
    rgb = style.side_rgb(side)
    name = key.replace("_", " ")
    raw = s.imu is not None and s.imu.n_samples > 0
    k = s.kin
    if raw and k is not None and np.array_equal(s.imu.time_s, k.time_s):
        # one entity, two series (raw, filtered) on the one sample grid: half the rows of two entities
        p = seg_rate(key, "measured")
        rec.log(p, rr.SeriesLines(colors=[_rgba(rgb, style.RAW_ALPHA), _rgba(rgb)], widths=[1.0, 2.0],
                                  names=[f"{name} gyro, raw (deg/s)", f"{name} rate, filtered (deg/s)"]), static=True)
        rec.send_columns(p, indexes=[_time_column(TIMELINE, k.time_s, kind)],
                         columns=rr.Scalars.columns(scalars=np.column_stack([np.degrees(s.imu.sagittal_gyro_rad_s), k.rate_deg_s])))
        view.add(p, k.time_s.size)
    else:
        if raw:
            _series(rec, seg_rate(key, "raw"), f"{name} gyro, raw (deg/s)", rgb, width=1.0, alpha=style.RAW_ALPHA)
            scal(seg_rate(key, "raw"), s.imu.time_s, np.degrees(s.imu.sagittal_gyro_rad_s))
        if k is not None:
            _series(rec, seg_rate(key, "filtered"), f"{name} rate, filtered (deg/s)", rgb, width=2.0)
            scal(seg_rate(key, "filtered"), k.time_s, k.rate_deg_s)
    if k is None:
        return
    _series(rec, seg_angle(key, "measured"), f"{key.replace('_', ' ')} angle, measured (deg)", rgb, width=2.0)
    scal(seg_angle(key, "measured"), k.time_s, k.angle_deg)
    if key not in _SEGMENT_COLS or not len(strides):
        return
    idx, pct, kk = stride_samples(k.time_s, strides)
    tau = cycle_time_at(cycle, pct, shift)
    m_ang, m_rate = segment_model(cycle, key, tau)
    t = k.time_s[idx]
    resid = k.rate_deg_s[idx] - m_rate
    t2, (m_ang, m_rate, resid) = _with_gaps(t, kk, [m_ang, m_rate, resid], strides)
    _series(rec, seg_rate(key, "model"), f"{key.replace('_', ' ')} rate, model (deg/s)", style.MEASURED_RGB, width=1.5)
    scal(seg_rate(key, "model"), t2, m_rate)
    _series(rec, seg_angle(key, "model"), f"{key.replace('_', ' ')} angle, model (deg)", style.MEASURED_RGB, width=1.5)
    scal(seg_angle(key, "model"), t2, m_ang)
    _series(rec, seg_residual(key), f"{key.replace('_', ' ')} measured − model (deg/s)", rgb, width=1.0)
    scal(seg_residual(key), t2, resid)


def _log_events(rec, res, segs, kind: str, view: RecordingView, scal) -> None:
    """Gait events as markers on the shank rate (valid and rejected), each side's strides as a
    valid/rejected step line, and the text log (warnings, events, rejected strides) in time order."""
    log_t, log_text, log_level = [], [], []
    t_first = min([float(s.kin.time_s[0]) for s in segs.values() if s.kin is not None] +
                  [float(s.imu.time_s[0]) for s in segs.values() if s.imu is not None and s.imu.n_samples] + [0.0] * (not segs))
    for w in res.warnings:
        log_t.append(t_first)
        log_text.append(f"warning: {w}")
        log_level.append("WARN")
    for side in SIDES:
        shank = segs.get(f"{side}_shank")
        for name in EVENT_NAMES:
            for valid in (True, False):
                ev = [e for e in res.events.events if e.side == side and e.name == name and e.valid == valid]
                if not ev:
                    continue
                t = np.array([e.t_s for e in ev])
                y = (np.interp(t, shank.kin.time_s, shank.kin.rate_deg_s) if shank is not None and shank.kin is not None
                     else np.zeros_like(t))
                p = event_path(side, name, valid)
                rgb = style.side_rgb(side) if valid else style.EVENT_REJECTED_RGB
                rec.log(p, rr.SeriesPoints(colors=[_rgba(rgb)], markers=[_EVENT_MARKER[name]], marker_sizes=[6.0 if valid else 5.0],
                                           names=[f"{side} {name.replace('_', ' ')}{'' if valid else ' (rejected)'}"]), static=True)
                scal(p, t, y)
    for e in res.events.events:
        log_t.append(e.t_s)
        log_text.append(f"{e.side} {e.name.replace('_', ' ')}: " + ("valid" if e.valid else f"rejected ({e.reason or 'no reason given'})"))
        log_level.append("INFO" if e.valid else "WARN")
    for side in SIDES:
        st = [s for s in res.events.strides if s.side == side]
        if not st:
            continue
        _series(rec, stride_path(side), f"{side} stride valid (1) / rejected (0)", style.side_rgb(side), step=True)
        t = np.array([s.start_s for s in st] + [st[-1].end_s])
        y = np.array([1.0 if s.valid else 0.0 for s in st] + [np.nan])
        scal(stride_path(side), t, y)
        for s in st:
            if not s.valid:
                log_t.append(s.start_s)
                log_text.append(f"{side} stride {s.start_s:.3f}–{s.end_s:.3f} s rejected ({s.reason})")
                log_level.append("WARN")
    if log_t:
        order = np.argsort(np.asarray(log_t), kind="stable")
        rec.send_columns(LOG_PATH, indexes=[_time_column(TIMELINE, np.asarray(log_t)[order], kind)],
                         columns=rr.TextLog.columns(text=[log_text[i] for i in order], level=[log_level[i] for i in order]))
        view.add(LOG_PATH, len(log_t))


def log_keypoint_figure(rec, kp, kind: str) -> int:
    """The measured keypoints per frame, drawn like the model (x from the hips' midpoint, y above
    the track's floor: its 1st-percentile heel/toe height) `KEYPOINTS_BESIDE_M` ahead of it: the
    points and each side's hip-knee-ankle-heel-toe chain."""
    import warnings

    names = list(kp.names)
    hips = [names.index(f"{s}_hip") for s in SIDES if f"{s}_hip" in names] or list(range(len(names)))
    feet = [i for i, n in enumerate(names) if n.endswith(("_heel", "_toe"))] or list(range(len(names)))
    xy = np.asarray(kp.xy_m, float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames with every hip masked: NaN, not drawn
        centre_x = np.nanmean(xy[:, hips, 0], axis=1)
        floor = np.nanpercentile(xy[:, feet, 1], 1) if np.isfinite(xy[:, feet, 1]).any() else 0.0
    rel = np.stack([xy[..., 0] - centre_x[:, None] + KEYPOINTS_BESIDE_M, -(xy[..., 1] - floor)], axis=-1)
    ok = np.all(np.isfinite(rel), axis=2)
    n = kp.time_s.size
    pos, cols, lengths = [], [], []
    for i in range(n):
        sel = np.flatnonzero(ok[i])
        pos.append(rel[i, sel])
        cols += [_rgba(style.side_rgb(names[j])) for j in sel]
        lengths.append(sel.size)
    tcol = _time_column(TIMELINE, kp.time_s, kind)
    rec.send_columns(f"{FIGURE}/keypoints/points", indexes=[tcol],
                     columns=rr.Points2D.columns(positions=np.concatenate(pos) if pos else np.zeros((0, 2)), colors=cols,
                                                 radii=[0.015] * len(cols)).partition(lengths))
    for side in SIDES:
        chain = [names.index(f"{side}_{p}") for p in _CHAIN if f"{side}_{p}" in names]
        if len(chain) < 2:
            continue
        sel = ok[:, chain]
        pts = rel[:, chain][sel]  # row-major: frame by frame, the chain's visible points in order
        rec.send_columns(f"{FIGURE}/keypoints/{side}_leg", indexes=[tcol],
                         columns=rr.LineStrips2D.columns(strips=strips_array(pts, sel.sum(axis=1)),
                                                         colors=np.tile(np.array(_rgba(style.KEYPOINT_RGB), np.uint8), (n, 1)),
                                                         radii=np.full(n, 0.006, np.float32)))
    return n


def log_video(rec, video: str, kp, kind: str) -> int:
    """The source video as an MP4 asset (transcoded to VP9 when Rerun cannot decode its codec) with
    one frame reference per keypoint frame on the recording's clock (frame i at the keypoints'
    time of frame i: the readers' index / fps), and the keypoints drawn on it in pixels."""
    from .rerun_video import playable_mp4

    mp4, info = playable_mp4(video)
    asset = rr.AssetVideo(path=str(mp4))
    rec.log(VIDEO_FRAMES, asset, static=True)
    ts = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
    n = min(ts.size, kp.time_s.size)
    if ts.size != kp.time_s.size:  # frames are matched by index: say how many could be
        rec.send_columns(LOG_PATH, indexes=[_time_column(TIMELINE, kp.time_s[:1], kind)],
                         columns=rr.TextLog.columns(text=[f"warning: the video has {ts.size} frames, the keypoint track "
                                                          f"{kp.time_s.size}: the first {n} are shown, matched by index"],
                                                    level=["WARN"]))
    rec.send_columns(VIDEO_FRAMES, indexes=[_time_column(TIMELINE, kp.time_s[:n], kind)],
                     columns=rr.VideoFrameReference.columns_nanos(ts[:n]))
    # pixels from the track's metres: ingest.keypoints.to_sagittal's map inverted
    sign = -1.0 if kp.walking_direction == "-x" else 1.0
    px = np.asarray(kp.xy_m, float)[:n] / kp.scale_m_per_unit
    px = np.stack([sign * px[..., 0], -px[..., 1]], axis=-1)
    ok = np.all(np.isfinite(px), axis=2)
    names = list(kp.names)
    pos, cols, lengths = [], [], []
    for i in range(n):
        sel = np.flatnonzero(ok[i])
        pos.append(px[i, sel])
        cols += [_rgba(style.side_rgb(names[j])) for j in sel]
        lengths.append(sel.size)
    rec.send_columns(VIDEO_KEYPOINTS, indexes=[_time_column(TIMELINE, kp.time_s[:n], kind)],
                     columns=rr.Points2D.columns(positions=np.concatenate(pos) if pos else np.zeros((0, 2)), colors=cols,
                                                 radii=[max(2.0, info.height / 150.0)] * len(cols)).partition(lengths))
    return n


# ------------------------------------------------------------------------ % of the gait cycle
def model_joint_pct(cycle, side: str, pct: np.ndarray) -> dict[str, np.ndarray]:
    """The model's hip/knee/ankle angles of `side` at `pct` % of that leg's stride from its heel strike."""
    keep, T = _cycle_samples(cycle)
    t = cycle.t[keep]
    hs = [e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == side]
    t0 = hs[0] if hs and cycle.valid else 0.0
    tau = (t0 + np.asarray(pct, float) / 100.0 * T) % T if cycle.valid else np.asarray(pct, float) / 100.0 * T
    return {j: np.interp(tau, t, cycle.theta[keep][:, _JOINT_COL[(side, j)]]) for j in JOINTS}


def measured_joint_strides(res, side: str, pct: np.ndarray) -> dict[str, np.ndarray]:
    """Measured joint angles per valid heel strike → heel strike stride of `side`: {joint: (n, len(pct))}.
    Keypoints give hip, knee and ankle (`fusion.joint_angles`); a thigh and a shank IMU give the hip
    (thigh inclination, the pelvis taken level as in the model) and the knee (θ_i2 = thigh − shank)."""
    strides = np.array([(s.start_s, s.end_s) for s in res.events.strides if s.side == side and s.valid]).reshape(-1, 2)
    if not len(strides):
        return {}
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    kp = res.recording.keypoints
    if kp is not None and kp.time_s.size:
        from fusion.errors import FusionError
        from fusion.joint_angles import joint_angles
        from fusion.keypoint_smoother import KeypointSmoother

        try:
            ja = joint_angles(KeypointSmoother().fit(kp).result_, sides=(side,))
        except FusionError:  # the track lacks this side's hip, knee or ankle: no measured angles from it
            ja = None
        for j in JOINTS:
            if ja is not None and f"{side}_{j}" in ja.angle_deg:
                series[j] = (ja.time_s, ja.angle_deg[f"{side}_{j}"])
    thigh = res.thigh_kinematics.get(side)
    shank = res.kinematics.get(side)
    if "hip" not in series and thigh is not None and not str(thigh.topic).startswith("keypoints"):
        series["hip"] = (thigh.time_s, thigh.angle_deg)
        if shank is not None and "knee" not in series:
            series["knee"] = (thigh.time_s, thigh.angle_deg - np.interp(thigh.time_s, shank.time_s, shank.angle_deg))
    out = {}
    for j, (t, y) in series.items():
        inside = (strides[:, 0] >= t[0]) & (strides[:, 1] <= t[-1])
        st = strides[inside]
        if not len(st):
            continue
        tt = st[:, :1] + (st[:, 1:] - st[:, :1]) * np.asarray(pct, float)[None, :] / 100.0
        out[j] = np.interp(tt, t, y)
    return out


def log_cycle_pct(rec, res, cycle, view: RecordingView) -> None:
    from .cmd_run import DEFAULT_WINTER
    from .winter import load_winter

    pct = np.arange(101)
    if DEFAULT_WINTER.is_file():
        wp, wm, wsd = load_winter(DEFAULT_WINTER)
        for k, j in enumerate(JOINTS):
            for name, v in (("mean", wm[:, k]), ("minus_sd", wm[:, k] - wsd[:, k]), ("plus_sd", wm[:, k] + wsd[:, k])):
                p = cycle_path(j, "winter", name)
                rgb = style.MEASURED_RGB if name == "mean" else style.MEASURED_BAND_RGB
                _series(rec, p, f"Winter {j} {name.replace('_', ' ')}", rgb, width=1.5 if name == "mean" else 3.0)
                _pct_scalars(rec, p, wp.astype(int), v)
                view.add(p, len(wp))
    if len(cycle.t):
        for side in SIDES:
            m = model_joint_pct(cycle, side, pct)
            for j in JOINTS:
                p = cycle_path(j, "model", side)
                _series(rec, p, f"model {side} {j} (deg)", style.side_rgb(side), width=2.5)
                _pct_scalars(rec, p, pct, m[j])
                view.add(p, len(pct))
        # the model's stick figure on this timeline too, from right heel strike
        keep, T = _cycle_samples(cycle)
        hs = [e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == "right"]
        t0 = hs[0] if hs and cycle.valid else 0.0
        tau = (t0 + pct / 100.0 * T) % T if cycle.valid else pct / 100.0 * T
        strips, colors, phase = figure_frames(res.subject.body, cycle, tau)
        labels = [style.PHASE_SHORT.get(str(p), str(p)) for p in phase]
        _log_figure_rows(rec, rr.TimeColumn(CYCLE_TIMELINE, sequence=pct), strips, colors, labels)
    for side in SIDES:
        meas = measured_joint_strides(res, side, pct)
        for j, m in meas.items():
            rgb = style.side_rgb(side)
            for name, v in (("mean", m.mean(axis=0)), ("minus_sd", m.mean(axis=0) - m.std(axis=0)),
                            ("plus_sd", m.mean(axis=0) + m.std(axis=0))):
                p = cycle_path(j, "measured", side, name)
                _series(rec, p, f"measured {side} {j} {name.replace('_', ' ')} ({len(m)} strides)",
                        rgb if name == "mean" else _lighter(rgb, 0.6), width=2.0 if name == "mean" else 1.0)
                _pct_scalars(rec, p, pct, v)
                view.add(p, len(pct))
            # every stride as one series of one entity: row k holds each stride's angle at k %
            p = cycle_path(j, "measured", side, "strides")
            ns = len(m)
            rec.log(p, rr.SeriesLines(colors=[_rgba(_lighter(rgb, 0.75))] * ns, widths=[0.75] * ns,
                                      names=[f"{side} {j} stride {i + 1}" for i in range(ns)]), static=True)
            rec.send_columns(p, indexes=[rr.TimeColumn(CYCLE_TIMELINE, sequence=pct)],
                             columns=rr.Scalars.columns(scalars=m.T.ravel()).partition(np.full(len(pct), ns)))
            view.add(p, ns)


def run_blueprint(segs: list[str], video: bool = False) -> rrb.Blueprint:
    """Left: the stick figure (model beside the keypoints), the video, the text log. Right, tab
    'recording': each segment's rate (raw, filtered, model, events), the residuals, the angles and
    the stride validity, following the time cursor ±5 s; tab 'gait cycle (%)': hip, knee, ankle vs
    Winter's band (select the gait_cycle_pct timeline)."""
    window = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-5.0),
                                  end=rrb.TimeRangeBoundary.cursor_relative(seconds=5.0))
    with_model = [s for s in segs if s in _SEGMENT_COLS]
    rate_views = [rrb.TimeSeriesView(origin=f"/recording/{s}/rate", name=f"{s.replace('_', ' ')} angular velocity (deg/s)",
                                     time_ranges=[window]) for s in segs]
    rec_tab = rrb.Vertical(
        *rate_views,
        rrb.TimeSeriesView(origin="/recording", contents=[f"+ {seg_residual(s)}" for s in with_model] or ["+ /recording/none"],
                           name="measured − model (deg/s)", time_ranges=[window]),
        rrb.TimeSeriesView(origin="/recording", contents=[f"+ /recording/{s}/angle/**" for s in segs] or ["+ /recording/none"],
                           name="segment angles (deg)", time_ranges=[window]),
        rrb.TimeSeriesView(origin="/recording/strides", name="strides: valid 1 / rejected 0", time_ranges=[window]),
        name="recording")
    cyc_tab = rrb.Vertical(*[rrb.TimeSeriesView(origin=cycle_path(j), name=f"{j} (deg) vs Winter, % of stride from heel strike")
                             for j in JOINTS], name="gait cycle (%)")
    left = [rrb.Spatial2DView(origin=FIGURE, name="stick figure: model (phase by colour) beside keypoints")]
    if video:
        left.append(rrb.Spatial2DView(origin="/video", name="video with keypoints"))
    left.append(rrb.TextLogView(origin=LOG_PATH, name="log: warnings, events, rejected strides"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=[3] + [3] * video + [2]),
                       rrb.Tabs(rec_tab, cyc_tab, active_tab=0), column_shares=[2, 3]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True)


# --------------------------------------------------------------------------------------- entry points
def new_stream(recording_id: str | None = None) -> rr.RecordingStream:
    """A recording stream with no wall-clock ``log_time``/``log_tick`` timelines (they would make
    every file differ and compete with the recording's own clock)."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    rr.set_log_time_enabled(False, recording=rec)
    try:
        rr.set_log_tick_enabled(False, recording=rec)
    except TypeError:  # pragma: no cover - signature differs
        pass
    return rec


def log_measured_on_cycle(rec, measured: dict | None = None, measured_mean: dict | None = None) -> None:
    """Measured data on the model's clock (``cycle_time``), beside `log_model_cycle`'s rates:
    `measured` {side: (time_s, shank rate deg/s)}, `measured_mean` {signal: (time_s, mean, SD)}
    (`pipeline.run.rerun_measured` / `rerun_fit_measured`)."""
    for side, (t, w) in (measured or {}).items():
        p = model_path(f"{side}_shank", "measured")
        _series(rec, p, f"{side} shank rate, measured (deg/s)", style.MEASURED_RGB, width=1.0)
        _scalars(rec, p, MODEL_TIMELINE, t, w)
    for signal, (t, m, sd) in (measured_mean or {}).items():
        m, sd = np.asarray(m, float), np.asarray(sd, float)
        for name, v in (("mean", m), ("minus_sd", m - sd), ("plus_sd", m + sd)):
            p = model_path(signal, "measured", name)
            _series(rec, p, f"{signal.replace('_', ' ')} measured {name.replace('_', ' ')} (deg/s)",
                    style.MEASURED_RGB if name == "mean" else style.MEASURED_BAND_RGB, width=1.5)
            _scalars(rec, p, MODEL_TIMELINE, t, v)


def save_cycle_rrd(path, body, cycle, measured: dict | None = None, measured_mean: dict | None = None) -> None:
    """An .rrd file of one model cycle (atomically): `simulate --rerun`, `periodic --rerun`; with
    `measured`/`measured_mean` also those on the cycle's clock (`log_measured_on_cycle`)."""
    from .atomic import atomic_path
    from .rerun_sink import emit

    def log(rec):
        log_model_cycle(rec, body, cycle)
        log_measured_on_cycle(rec, measured, measured_mean)

    with atomic_path(path) as tmp:
        emit(("save", tmp), model_blueprint(), log)


def save_recording_rrd(path, res, *, video: str | None = None) -> RecordingView:
    """An .rrd file (atomically) of a whole `pipeline.run.RunResult` against the model — what
    `ppclmp run --rerun FILE.rrd` writes (`log_recording`, `run_blueprint`)."""
    from .atomic import atomic_path
    from .rerun_sink import emit

    held = {}
    bp = run_blueprint(recording_segments(res), video=video is not None and res.recording.keypoints is not None)
    with atomic_path(path) as tmp:
        emit(("save", tmp), bp, lambda rec: held.setdefault("view", log_recording(rec, res, video=video)))
    return held["view"]


def recording_segments(res) -> list[str]:
    return list(segments_of(res))
