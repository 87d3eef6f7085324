"""Gait events from heel and toe keypoints (Zeni et al. 2008, coordinate-based): heel strike at
the forward-most heel position relative to the pelvis (mid-point of the hips), toe-off at the
rear-most toe position, with gates that say why an extremum is not a walking event (issue 11
item 4). Works on the smoothed track.

Gates (each a ``reason`` of an invalid `DetectedEvent`, or of a `Stride` via `gate_strides`):

* ``weak_peak``: the extremum reaches less than ``weak_peak_fraction`` of the median extremum of
  its kind (a heel strike with the heel behind the pelvis is a wobble, not a step). Such an event
  is not a stride boundary (`fusion.strides.NOT_AN_EVENT`);
* ``person_change``: within ``person_change_window_s`` of a frame where the raw pelvis jumps by
  more than ``person_jump_fraction`` of body height (a tracker switching to another person);
* ``not_walking``: pelvis forward speed, averaged over ±``speed_window_s``, below
  ``min_speed_height_per_s`` body heights per second;
* ``keypoint_gap``: inside a filled (masked-in-input) stretch.

Strides (`gate_strides`): ``person_change`` (a pelvis jump inside), ``not_walking`` (pelvis
progression over the stride below ``min_stride_progression_height`` body heights), ``stride_time``
(outside `fusion.STRIDE_TIME_RANGE_S`), ``off_median`` (more than ``max_off_median_fraction`` from
the median of the otherwise valid strides of the recording, both sides).

Body height is the median thigh + shank length / 0.491 (Winter's proportions); every threshold
is a fraction of it, so the gates work on unscaled (pixel) tracks too. The walking direction is
detected from the pelvis' progression (least-squares slope of its x over the walking frames),
not taken from the track's label.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ingest.records import KeypointTrack

from ._params import ParamsMixin
from .errors import FusionError
from .events import STRIDE_TIME_RANGE_S, DetectedEvent, _parabolic
from .keypoint_smoother import KeypointSmoother, KeypointSmootherParams, SmoothedKeypoints

LEG_PER_HEIGHT = 0.491  # Winter: thigh 0.245 H + shank 0.246 H


@dataclass(frozen=True)
class KeypointEventParams(ParamsMixin):
    min_step_ms: float = 500.0
    min_prominence_m: float = 0.1
    weak_peak_fraction: float = 0.5
    person_jump_fraction: float = 0.15
    """Pelvis jump between consecutive frames, in body heights, read as a change of tracked person
    (walking at 2 m/s moves the pelvis 0.04 H per frame at 30 fps)."""
    person_change_window_s: float = 0.5
    min_speed_height_per_s: float = 0.12
    """0.2 m/s for a 1.7 m person: slower than any walking, faster than standing sway."""
    speed_window_s: float = 0.5
    min_stride_progression_height: float = 0.25
    """A stride covers 0.6–0.9 H in adult walking; 0.25 H is below even 0.5 m/s shuffling."""
    max_off_median_fraction: float = 0.3
    stride_time_range_s: tuple[float, float] = STRIDE_TIME_RANGE_S


def pelvis_x(kp) -> np.ndarray:
    hips = [n for n in ("left_hip", "right_hip") if n in kp.names]
    if not hips:
        raise FusionError(f"keypoint events: track has no hip keypoint (has {', '.join(kp.names)}); expected left_hip/right_hip")
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmean(np.stack([kp.point(h)[:, 0] for h in hips]), axis=0)


def body_height(kp) -> float:
    """Median thigh + shank length / 0.491, in the track's units (NaN without hip, knee, ankle)."""
    legs = []
    for s in ("left", "right"):
        if all(f"{s}_{q}" in kp.names for q in ("hip", "knee", "ankle")):
            h, k, a = (kp.point(f"{s}_{q}") for q in ("hip", "knee", "ankle"))
            legs.append(np.hypot(*(h - k).T) + np.hypot(*(k - a).T))
    leg = np.concatenate(legs) if legs else np.array([])
    leg = leg[np.isfinite(leg)]
    return float(np.median(leg) / LEG_PER_HEIGHT) if leg.size else float("nan")


def progression_sign(kp) -> float:
    """+1 when the pelvis moves towards +x over the track, −1 towards −x (least-squares slope)."""
    x = pelvis_x(kp)
    ok = np.isfinite(x)
    if ok.sum() < 2:
        return 1.0
    return 1.0 if np.polyfit(np.asarray(kp.time_s)[ok], x[ok], 1)[0] >= 0 else -1.0


def pelvis_jumps(track, height: float, fraction: float, window_s: float = 0.1) -> np.ndarray:
    """Times (s) where the raw pelvis moves, and stays, by more than `fraction` × `height` from one
    frame to the next: the median pelvis position over the `window_s` after a frame against the
    median over the `window_s` up to it (single-frame triangulation spikes cancel in the medians),
    less the progression of a fast walk (1 H/s) between the two windows."""
    hips = [n for n in ("left_hip", "right_hip") if n in track.names]
    import warnings

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        xy = np.nanmean(np.stack([track.point(h) for h in hips]), axis=0)
    t = np.asarray(track.time_s, dtype=float)
    ok = np.flatnonzero(np.all(np.isfinite(xy), axis=1))
    if ok.size < 4 or not np.isfinite(height):
        return np.array([])
    p, tk = xy[ok], t[ok]
    m = max(2, int(round(window_s / float(np.median(np.diff(t))))))
    excess = np.full(p.shape[0], -np.inf)
    for k in range(m - 1, p.shape[0] - m):
        before, after = np.median(p[k - m + 1:k + 1], axis=0), np.median(p[k + 1:k + 1 + m], axis=0)
        span = float(np.median(tk[k + 1:k + 1 + m]) - np.median(tk[k - m + 1:k + 1]))
        excess[k] = np.hypot(*(after - before)) - (fraction * height + 1.0 * height * span)
    out = []
    flagged = np.flatnonzero(excess > 0)
    for run in np.split(flagged, np.flatnonzero(np.diff(flagged) > 1) + 1) if flagged.size else []:
        k = int(run[np.argmax(excess[run])])  # one jump per run of flagged frames: the largest
        out.append(0.5 * (tk[k] + tk[k + 1]))
    return np.array(out)


class KeypointEventDetector:
    """``detect(track_or_smoothed)`` sets ``events_`` (list of DetectedEvent), ``walking_direction_``
    ("+x"/"-x", from progression), ``body_height_`` (track units), ``person_changes_s_`` (times of
    pelvis jumps) and ``pelvis_x_`` (smoothed, in the track's frame) for `gate_strides`."""

    def __init__(self, params: KeypointEventParams | None = None, smoother: KeypointSmootherParams | None = None):
        self.params = params or KeypointEventParams()
        self.smoother = smoother

    def detect(self, track: KeypointTrack | SmoothedKeypoints) -> "KeypointEventDetector":
        p = self.params
        kp = track if isinstance(track, SmoothedKeypoints) else KeypointSmoother(self.smoother).fit(track).result_
        raw = track if isinstance(track, KeypointTrack) else kp
        px = pelvis_x(kp)
        sign = progression_sign(kp)
        self.walking_direction_ = "+x" if sign > 0 else "-x"
        self.body_height_ = body_height(kp)
        self.person_changes_s_ = pelvis_jumps(raw, self.body_height_, p.person_jump_fraction)
        self.pelvis_x_ = px
        self.time_s_ = kp.time_s
        t = kp.time_s
        dt = float(np.median(np.diff(t)))
        dist = max(1, int(p.min_step_ms / 1000 / dt))
        # forward pelvis speed over ±speed_window_s (body heights per second)
        w = max(1, int(round(p.speed_window_s / dt)))
        fwd = sign * px
        k = np.arange(t.size)
        a, b = np.maximum(k - w, 0), np.minimum(k + w, t.size - 1)
        with np.errstate(all="ignore"):
            speed = (fwd[b] - fwd[a]) / np.where(b > a, t[b] - t[a], np.nan) / self.body_height_
        raw_events = []
        for side in ("left", "right"):
            for name, point, s in (("heel_strike", f"{side}_heel", 1.0), ("toe_off", f"{side}_toe", -1.0)):
                if point not in kp.names:
                    continue
                rel = s * sign * (kp.point(point)[:, 0] - px)
                ok = np.isfinite(rel)
                if ok.sum() < 4:
                    continue
                sig = np.where(ok, rel, np.nanmin(rel))
                from scipy.signal import find_peaks  # prominence: scipy's (keypoint tracks are short)

                peaks, _ = find_peaks(sig, distance=dist, prominence=p.min_prominence_m)
                filled = kp.filled[:, kp.names.index(point)]
                for k in peaks:
                    if not ok[max(0, k - 1):k + 2].all():
                        continue
                    raw_events.append((side, name, float(t[k] + _parabolic(sig, k) * dt), float(sig[k]),
                                       bool(filled[max(0, k - 1):k + 2].any()), speed[k]))
        med = {name: np.median([e[3] for e in raw_events if e[1] == name]) for name in ("heel_strike", "toe_off")
               if any(e[1] == name for e in raw_events)}
        self.events_: list[DetectedEvent] = []
        for side, name, ts, value, filled, v in raw_events:
            why = []
            if med[name] > 0 and value < p.weak_peak_fraction * med[name] or med[name] <= 0:
                why.append("weak_peak")
            if self.person_changes_s_.size and np.min(np.abs(self.person_changes_s_ - ts)) <= p.person_change_window_s:
                why.append("person_change")
            if not (np.isfinite(v) and v >= p.min_speed_height_per_s):
                why.append("not_walking")
            if filled:
                why.append("keypoint_gap")
            self.events_.append(DetectedEvent(side, name, ts, not why, "+".join(why), source="keypoints"))
        self.events_.sort(key=lambda e: e.t_s)
        return self

    def gate_strides(self, strides: list) -> list:
        """The stride gates of the module docstring, applied to `fusion.strides.Stride` objects of
        this detector's events (both sides together, for the recording's median)."""
        p = self.params
        t, fwd = self.time_s_, (1.0 if self.walking_direction_ == "+x" else -1.0) * self.pelvis_x_
        out = []
        for s in strides:
            why = [r for r in s.reason.split("+") if r]
            if self.person_changes_s_.size and np.any((self.person_changes_s_ >= s.start_s) & (self.person_changes_s_ <= s.end_s)):
                why.append("person_change")
            a, b = np.interp([s.start_s, s.end_s], t, fwd)
            if not (np.isfinite(a) and np.isfinite(b) and (b - a) >= p.min_stride_progression_height * self.body_height_):
                why.append("not_walking")
            if not p.stride_time_range_s[0] <= s.stride_s <= p.stride_time_range_s[1] and "stride_time" not in why:
                why.append("stride_time")
            out.append(replace(s, valid=not why, reason="+".join(dict.fromkeys(why))))
        ok = [s.stride_s for s in out if s.valid]
        if ok:
            m = float(np.median(ok))
            out = [replace(s, valid=False, reason="off_median") if s.valid and abs(s.stride_s - m) > p.max_off_median_fraction * m
                   else s for s in out]
        return out
