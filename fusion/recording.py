"""Events and strides of a whole `Recording`: every shank IMU (shank gyro detector) or, when the
recording has no shank IMU, its keypoints (heel/toe kinematics)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ingest.records import Recording

from .errors import FusionError
from .events import DetectedEvent, GyroEventDetector, GyroEventParams
from .strides import Stride, StrideSummary, strides_from_events, summarize


@dataclass
class RecordingEvents:
    path: str
    source: str  # "shank_gyro" | "keypoints"
    events: list[DetectedEvent]
    strides: list[Stride]
    summaries: dict[str, StrideSummary]
    params: dict = field(default_factory=dict)
    time_origin: dict = field(default_factory=dict)
    """The clock of every ``t_s`` (`ingest.records.TimeOrigin.to_dict`): MCAP log time / 1e9 for MCAPs."""
    damage: list[str] = field(default_factory=list)
    """`Recording.damage`: what could not be read (the events use the rest)."""
    walking_direction: str | None = None
    """Keypoints: "+x"/"-x" of the track's frame, detected from the pelvis' progression."""

    def to_dict(self) -> dict:
        return _clean({"recording": self.path, "source": self.source, "time_origin": self.time_origin, "damage": self.damage,
                       "walking_direction": self.walking_direction,
                       "events": [e.to_dict() for e in self.events],
                       "strides": [s.to_dict() for s in self.strides],
                       "summary": {side: s.to_dict() for side, s in self.summaries.items()},
                       "params": self.params})


def _clean(obj):
    """NaN/inf → None so the result is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def detect_events(rec: Recording, params: GyroEventParams | None = None) -> RecordingEvents:
    params = params or GyroEventParams()
    shanks = [imu for imu in rec.imus if imu.segment == "shank"]
    events: list[DetectedEvent] = []
    det = None
    walking_direction = None
    if shanks:
        source = "shank_gyro"
        for imu in shanks:
            events += GyroEventDetector(params).detect(imu).events_.events
        used = {"gyro_events": params.to_dict()}
    elif rec.keypoints is not None:
        from .keypoint_events import KeypointEventDetector

        det = KeypointEventDetector().detect(rec.keypoints)
        events = det.events_
        source = "keypoints"
        used = {"keypoint_events": det.params.to_dict()}
        walking_direction = det.walking_direction_
    else:
        segs = ", ".join(f"{i.side} {i.segment}" for i in rec.imus) or "none"
        raise FusionError(f"{rec.path}: no shank IMU and no keypoints to detect gait events from (IMUs: {segs}); "
                          "expected a left and/or right shank IMU, or a keypoint track with heel and toe points")
    events.sort(key=lambda e: e.t_s)
    strides, summaries = [], {}
    for side in ("left", "right"):
        if any(e.side == side for e in events):
            s = strides_from_events(events, side, params.stride_time_range_s)
            strides += s
            summaries[side] = summarize(s, side)
    if det is not None:  # keypoints: person change, not walking, off the recording's median
        strides = det.gate_strides(strides)
        summaries = {side: summarize([s for s in strides if s.side == side], side) for side in summaries}
    strides.sort(key=lambda s: s.start_s)
    return RecordingEvents(path=rec.path, source=source, events=events, strides=strides, summaries=summaries, params=used,
                           time_origin=rec.origin().to_dict(), damage=list(rec.damage),
                           walking_direction=walking_direction)


def segment_kinematics(rec: Recording, keypoints: bool = True, at_times=None, window_s: float | None = None) -> dict:
    """Shank and thigh kinematics of `rec`, keyed as `ToeOffEstimator.estimate` takes them:
    ``right``, ``left`` (shanks), ``right_thigh``, ``left_thigh``. IMUs: `ShankKalman` (the same
    filter for a thigh: its angle is the segment's inclination from the standing posture, for a
    thigh the model's hip angle θ_i1). A recording without shank IMUs but with keypoints (and
    `keypoints`): `keypoint_segment_kinematics` of the track.

    `at_times` (s): the IMU kinematics are needed only near these times (e.g. the toe-offs):
    `ShankKalman.fit_windows` (bounded memory, the same numbers within ±`window_s` of them;
    default `fusion.shank_kf.WINDOW_S`) instead of the whole per-sample result."""
    from .shank_kf import ShankKalman

    out = {}
    for side in ("right", "left"):
        for segment, key in (("shank", side), ("thigh", f"{side}_thigh")):
            imu = rec.imu(side, segment)
            if imu is not None:
                out[key] = ShankKalman().fit(imu, keep_filtered=False).result_ if at_times is None else \
                    ShankKalman().fit_windows(imu, at_times, window_s=window_s)
    if keypoints and not any(k in out for k in ("right", "left")) and rec.keypoints is not None:
        out = keypoint_segment_kinematics(rec.keypoints)
    return out


def keypoint_segment_kinematics(track) -> dict:
    """The four segments' inclinations from a keypoint track, as `ShankKinematics` (angle and rate
    from `KeypointSmoother`, their SDs to first order; bias 0): shank σ = knee→ankle, thigh τ =
    hip→knee from the vertical, forward positive (`fusion.joint_angles`), so that
    ``ToeOffEstimator().estimate(toe_offs, **keypoint_segment_kinematics(track))`` measures all six
    initial conditions from keypoints the way it does from shank + thigh IMUs."""
    import numpy as np

    from .joint_angles import _segment
    from .keypoint_events import progression_sign
    from .keypoint_smoother import KeypointSmoother, SmoothedKeypoints
    from .shank_kf import ShankKinematics

    kp = track if isinstance(track, SmoothedKeypoints) else KeypointSmoother().fit(track).result_
    sign = progression_sign(kp)
    out = {}
    n = kp.time_s.size
    for side in ("right", "left"):
        for key, a, b in ((side, f"{side}_knee", f"{side}_ankle"), (f"{side}_thigh", f"{side}_hip", f"{side}_knee")):
            if a not in kp.names or b not in kp.names:
                continue
            ang, rate, var, rvar = _segment(kp, a, b, sign)
            cov = np.zeros((n, 3, 3))
            cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2] = var, rvar, 1e-6
            out[key] = ShankKinematics(side=side, topic=f"keypoints {a}->{b}", time_s=kp.time_s, angle_deg=ang,
                                       rate_deg_s=rate, bias_deg_s=np.zeros(n), covariance_deg=cov,
                                       static_mask=np.zeros(n, bool), stance_mask=np.zeros(n, bool), gyro_deg_s=rate,
                                       mounting_offset_deg=0.0, calibrated_from_standing=False, smoothed=True)
    return out


def measured_toe_offs(rec: Recording, events: "RecordingEvents | None" = None, kins: dict | None = None):
    """Valid right toe-offs of `rec` (s, sorted; from `detect_events`: shank gyro, or keypoints for a
    keypoint-only recording) at which every segment of `kins` has finite kinematics."""
    import numpy as np

    events = events or detect_events(rec)
    t = np.array(sorted(e.t_s for e in events.events if e.valid and e.side == "right" and e.name == "toe_off"))
    if kins:
        ok = [all(k.time_s[0] <= t0 <= k.time_s[-1] and np.all(np.isfinite(k.at(t0)[0])) for k in kins.values()) for t0 in t]
        t = t[np.array(ok, dtype=bool)] if t.size else t
    return t


@dataclass
class RecordingInitialConditions:
    """Toe-off initial conditions of a recording: from the shank IMUs (``imu``), the keypoints
    (``keypoints``), and ``best`` (their fusion when both exist, else whichever exists)."""

    imu: "ToeOffEstimator | None"
    keypoints: "list[ToeOffEstimate]"
    best: "ToeOffEstimate"
    knee_offsets: dict = field(default_factory=dict)
    """side → `fusion.knee_offset.KneeOffset` for each side with a thigh and a shank IMU."""


def estimate_initial_conditions(rec: Recording, prior=None, knee=None) -> RecordingInitialConditions:
    """The six initial conditions at right toe-off for a whole recording (see
    `fusion.initial_conditions`): shank (and thigh) IMUs → Kalman smoother + gyro events +
    `ToeOffEstimator` (thighs make θ11, θ21, θ22 and their rates measured);
    keypoints → smoother + joint angles + keypoint toe-offs + `estimate_from_angles` (robust mean
    over strides); both → `fuse` of the two recording estimates (the clocks must be shared).
    A side with thigh and shank IMUs and no standing calibration gets the functional knee offset
    (`fusion.knee_offset.calibrate_recording_knees`, params `knee`: a `KneeOffsetParams`)."""
    import numpy as np

    from .initial_conditions import ToeOffEstimate, ToeOffEstimator, estimate_from_angles, fuse
    from .joint_angles import joint_angles
    from .keypoint_events import KeypointEventDetector
    from .keypoint_smoother import KeypointSmoother
    from .knee_offset import calibrate_recording_knees
    imu_est, knee_offsets = None, {}
    right = rec.imu("right", "shank")
    if right is not None:
        to = GyroEventDetector().detect(right).events_.toe_offs
        est = ToeOffEstimator(prior=prior)
        kins, knee_offsets = calibrate_recording_knees(rec, segment_kinematics(rec, at_times=to, window_s=est.reads_within_s()), knee)
        imu_est = est.estimate(to, **kins)
    kp_list: list[ToeOffEstimate] = []
    kp_mean = None
    if rec.keypoints is not None:
        kp = KeypointSmoother().fit(rec.keypoints).result_
        ja = joint_angles(kp)
        tos = [e.t_s for e in KeypointEventDetector().detect(kp).events_ if e.side == "right" and e.name == "toe_off" and e.valid]
        for t0 in tos:
            est = estimate_from_angles(t0, ja.time_s, ja.angle_deg, ja.sd_deg, ja.rate_deg_s, ja.rate_sd_deg_s)
            if np.all(np.isfinite(est.mean)) and np.all(np.isfinite(est.covariance)):
                kp_list.append(est)
        if kp_list:
            means = np.array([e.mean for e in kp_list])
            n = len(kp_list)
            scatter = np.cov(means.T, ddof=1) / n if n > 1 else np.zeros((6, 6))
            cov = scatter + np.mean([e.covariance for e in kp_list], axis=0)
            kp_mean = ToeOffEstimate(np.median(means, axis=0), cov, ("measured",) * 6, n_strides=n,
                                     sensors=("keypoints",), uses_prior=False)
    if imu_est is None and kp_mean is None:
        raise FusionError(f"{rec.path}: no right shank IMU and no usable keypoint toe-offs; the initial conditions at "
                          "right toe-off need a right shank IMU or keypoints with hip/knee/ankle/heel/toe")
    if imu_est is not None and kp_mean is not None:
        best = fuse(imu_est.estimate_, kp_mean)
    else:
        best = imu_est.estimate_ if imu_est is not None else kp_mean
    return RecordingInitialConditions(imu=imu_est, keypoints=kp_list, best=best, knee_offsets=knee_offsets)


initial_conditions = estimate_initial_conditions
"""The former name of `estimate_initial_conditions` (``fusion.initial_conditions`` is a module)."""
