"""Validation computations behind docs/validation.md (the readers and printing live in
benchmarks/fusion_validation.py; this module takes records and arrays only).

* `marpino_event_errors`: shank-gyro events against foot-pressure events of the same foot.
* `stride_mean_toe_off`: toe-off/heel strike on a stride-mean shank gyro (Dorschky) against the
  stride's GRF events.
* `rise_frac_at_grf_toe_off`: where a force-plate toe-off sits on the rising flank of a stride-mean
  shank rate (the calibration of `GyroEventParams.to_rise_frac`).
* `angle_errors`: RMSE / bias / correlation between two joint-angle curves.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ingest.records import Recording

from .events import GyroEventDetector, GyroEventParams
from .pressure import PressureEventDetector, PressureEventParams, match_events


@dataclass
class EventErrorRow:
    file: str
    group: str
    side: str
    name: str
    errors_ms: np.ndarray
    missed: int
    extra: int
    threshold: float | None = None
    rejected: str = ""


@dataclass
class EventErrors:
    rows: list[EventErrorRow] = field(default_factory=list)

    def select(self, name: str, group: str | None = None, side: str | None = None, exclude_file: str | None = None):
        return [r for r in self.rows if r.name == name and (group is None or r.group == group)
                and (side is None or r.side == side) and (exclude_file is None or r.file != exclude_file)]

    def errors_ms(self, name: str, group: str | None = None, side: str | None = None) -> np.ndarray:
        rows = self.select(name, group, side)
        return np.concatenate([r.errors_ms for r in rows]) if rows else np.zeros(0)

    def n_missed(self, name: str, group: str | None = None) -> int:
        return sum(r.missed for r in self.select(name, group))

    def n_extra(self, name: str, group: str | None = None) -> int:
        return sum(r.extra for r in self.select(name, group))

    def leave_one_file_out_ms(self, name: str, group: str | None = None) -> np.ndarray:
        """Errors after subtracting the median signed error of the *other* files (an offset that
        could be calibrated on independent data; no file is corrected with its own numbers)."""
        out = []
        for f in sorted({r.file for r in self.select(name, group)}):
            others = np.concatenate([r.errors_ms for r in self.select(name, exclude_file=f)] or [np.zeros(0)])
            offset = float(np.median(others)) if others.size else 0.0
            for r in self.select(name, group):
                if r.file == f:
                    out.append(r.errors_ms - offset)
        return np.concatenate(out) if out else np.zeros(0)


def group_of(name: str) -> str:
    low = name.lower()
    return "young" if low.startswith("young") else "elderly" if low.startswith("elderly") else "other"


def _shanks_with_pressure(recordings: dict[str, Recording], gyro_params: GyroEventParams | None):
    """Each (file, recording, side, gyro events) whose shank IMU has a heel-pressure reference."""
    for fname, rec in recordings.items():
        for side in ("right", "left"):
            imu = rec.imu(side, "shank")
            if imu is not None and f"{side}_heel_pressure" in rec.channels:
                yield fname, rec, side, GyroEventDetector(gyro_params).detect(imu).events_


def insole_events(rec: Recording, side: str, ev, pressure_params: PressureEventParams | None = None,
                  margin_s: float = 1.0):
    """(walking interval, pressure events) of one foot: the interval [first valid mid-swing of the
    shank's gyro events `ev` − margin, last + margin] and the insoles' `PressureEventDetector` result
    inside it; (None, None) where no mid-swing is valid."""
    ms = ev.midswing_t_s[ev.midswing_valid]
    if ms.size == 0:
        return None, None
    walking = (float(ms[0] - margin_s), float(ms[-1] + margin_s))
    th, heel = rec.channels[f"{side}_heel_pressure"]
    tt, toe = rec.channels[f"{side}_toe_pressure"]
    return walking, PressureEventDetector(pressure_params).detect(side, th, heel, tt, toe, walking=walking)


def marpino_event_errors(recordings: dict[str, Recording], gyro_params: GyroEventParams | None = None,
                         pressure_params: PressureEventParams | None = None, tolerance_s: float = 0.25,
                         margin_s: float = 1.0) -> EventErrors:
    """Gyro events of each shank against the pressure events of the same foot, inside the walking
    interval [first valid mid-swing − margin, last + margin]. Only valid gyro events are scored;
    a reference event with no valid gyro event within `tolerance_s` counts as missed."""
    out = EventErrors()
    for fname, rec, side, ev in _shanks_with_pressure(recordings, gyro_params):
        walking, pr = insole_events(rec, side, ev, pressure_params, margin_s)
        if pr is None:
            continue
        for name in ("heel_strike", "toe_off"):
            if name in pr.rejected_:
                out.rows.append(EventErrorRow(fname, group_of(fname), side, name, np.zeros(0), 0, 0, rejected=pr.rejected_[name]))
                continue
            ref = np.array([e.t_s for e in pr.events_ if e.name == name])
            det = ev.times(name)
            det = det[(det >= walking[0]) & (det <= walking[1])]
            err, missed, extra = match_events(det, ref, tolerance_s)
            out.rows.append(EventErrorRow(fname, group_of(fname), side, name, 1000 * err, missed, extra,
                                          threshold=pr.thresholds_.get(name)))
    return out


def stride_mean_events(gyro_deg_s: np.ndarray, stride_s: float, params: GyroEventParams | None = None,
                       repeats: int = 7) -> dict[str, float]:
    """Heel strike and toe-off (in % of the stride) detected on a stride-mean sagittal shank gyro
    sampled at len(gyro) points per stride: the stride is tiled `repeats` times and the events of
    the middle copy are returned."""
    g = np.asarray(gyro_deg_s, dtype=float)
    n = g.size
    t = np.arange(n * repeats) * stride_s / n
    ev = GyroEventDetector(params).detect_arrays(t, np.tile(g, repeats), None, side="right")
    mid0, mid1 = (repeats // 2) * stride_s, (repeats // 2 + 1) * stride_s
    out = {}
    for name in ("heel_strike", "toe_off"):
        ts = ev.times(name, valid_only=False)
        # the event belonging to the middle stride: nearest to that stride's share of the cycle
        if ts.size:
            pct = (ts - mid0) / stride_s * 100
            pct = pct[(pct > -25) & (pct < 100)]
            out[name] = float(pct[np.argmin(np.abs(pct - (0.0 if name == "heel_strike" else 60.0)))]) if pct.size else float("nan")
    return out


def rise_frac_at_grf_toe_off(stride_pct: np.ndarray, shank_rate_deg_s: np.ndarray, grf_bw: np.ndarray,
                             threshold_bw: float, stride_s: float) -> tuple[float, float]:
    """On a periodic stride-mean curve (samples at `stride_pct`, % of the stride from heel strike):
    the shank rate where the vertical GRF first falls below `threshold_bw` after 40 %, as a fraction
    of the rate's pre-swing minimum (40–75 %), and the time (ms) from that minimum to the GRF toe-off.
    Both curves are linearly interpolated onto 0.01 % steps."""
    pct = np.asarray(stride_pct, dtype=float)
    pf = np.linspace(0.0, 100.0, 10001)
    period = lambda x: np.interp(pf, np.append(pct, 100.0), np.append(x, np.asarray(x)[0]))  # noqa: E731
    rate, grf = period(shank_rate_deg_s), period(grf_bw)
    i = int(np.argmin(np.where((pf > 40) & (pf < 75), rate, np.inf)))
    j = int(np.flatnonzero((pf > 40) & (grf < threshold_bw))[0])
    return float(rate[j] / rate[i]), float((pf[j] - pf[i]) / 100 * stride_s * 1000)


def angle_errors(reference: np.ndarray, estimate: np.ndarray) -> dict[str, float]:
    """RMSE, mean bias (estimate − reference), RMSE after removing the bias, Pearson r."""
    ref = np.asarray(reference, dtype=float)
    est = np.asarray(estimate, dtype=float)
    ok = np.isfinite(ref) & np.isfinite(est)
    d = est[ok] - ref[ok]
    bias = float(np.mean(d))
    return {"n": int(ok.sum()), "rmse": float(np.sqrt(np.mean(d**2))), "bias": bias,
            "rmse_unbiased": float(np.sqrt(np.mean((d - bias) ** 2))), "r": float(np.corrcoef(ref[ok], est[ok])[0, 1])}


def toe_off_direct_agreement(recordings: dict, thighs: bool = True, params=None) -> dict:
    """Per-stride toe-off estimates against what the thigh and shank gyros say directly at the
    same toe-off (left thigh → θ11, right thigh → θ21, right thigh − right shank → θ22, and their
    rates; each segment's `ShankKalman` kinematics) over `recordings` ({name: Recording} with
    both shanks and both thighs). ``thighs=False`` gives the estimator the shanks only.
    Returns per component (IC_NAMES order) the OLS slope of estimate on reading, r, the share of
    readings inside estimate ± 1.96 SD, and the median data share; plus ``n`` strides."""
    from model.state import IC_NAMES

    from .events import GyroEventDetector
    from .initial_conditions import ToeOffEstimator
    from .recording import segment_kinematics

    est, ref, sd, share = [], [], [], []
    for rec in recordings.values():
        k = segment_kinematics(rec)
        to = GyroEventDetector().detect(rec.imu("right", "shank")).events_.toe_offs
        use = k if thighs else {s: k[s] for s in ("right", "left") if s in k}
        for e in ToeOffEstimator(params).estimate(to, **use).per_stride_:
            lt, rt, rs = (k[s].at(e.t_s)[0] for s in ("left_thigh", "right_thigh", "right"))
            ref.append([lt[0], rt[0], rt[0] - rs[0], lt[1], rt[1], rt[1] - rs[1]])
            est.append(e.mean)
            sd.append(e.sd)
            share.append(e.data_share)
    est, ref, sd, share = map(np.array, (est, ref, sd, share))
    out = {"n": len(est)}
    for i, name in enumerate(IC_NAMES):
        out[name] = {"slope": float(np.polyfit(ref[:, i], est[:, i], 1)[0]),
                     "r": float(np.corrcoef(ref[:, i], est[:, i])[0, 1]),
                     "coverage": float(np.mean(np.abs(est[:, i] - ref[:, i]) < 1.96 * sd[:, i])),
                     "data_share": float(np.median(share[:, i]))}
    return out


MISS_CATEGORIES = ("standing", "weak_reference", "shank_at_rest", "foot_contradicts", "first_last_step", "turn", "other")
"""Why a reference event has no detected event: ``standing`` (no step at all: the foot does not
swing — weight shifts, rising from or sitting down on a chair), ``weak_reference`` (a reference
channel that misses steps the shank made), ``shank_at_rest`` (a toe-off edge where the recording's
own quasi-static gate of that shank, `ShankKalman`'s ``static`` mask, is open: a foot does not leave
the ground while its shank is at rest — a toe insole unloading in a weight shift before the first
step; see `shank_at_rest`), ``foot_contradicts`` (the foot's own IMU, used by
neither the detector nor the reference, says the insole edge is not the foot leaving or landing:
see `FOOT_STILL_DEG_S`), ``first_last_step`` (before the side's first or after its last detected
swing), ``turn`` (the shank turns about its long axis), ``other``. The first two are not walking
events; the rest are walking events the detector missed, and *real* misses leave out
``foot_contradicts`` too (`REFERENCE_CONTRADICTED`)."""
NOT_WALKING = ("standing", "weak_reference", "shank_at_rest")
REFERENCE_CONTRADICTED = ("foot_contradicts",)

FOOT_STILL_DEG_S = 50.0
"""The foot IMU's witness (|foot gyro|, 15 Hz low-pass): a toe-off edge where the foot rotates
slower than this throughout ±`FOOT_TOE_OFF_WINDOW_S` is no foot-off (at every matched Marpino
toe-off edge the foot turns at ≥ 69 deg/s there, the push-off); a heel-strike edge preceded by
≥ `FOOT_REST_BEFORE_HS_S` of such rest is no landing: the foot was down before (at every matched
heel edge the foot had rested ≤ 0.17 s)."""
FOOT_TOE_OFF_WINDOW_S = 0.05
FOOT_REST_BEFORE_HS_S = 0.3


def shank_at_rest(shank_t: np.ndarray, static_mask: np.ndarray, name: str, t_ref: float) -> bool:
    """True where a reference *toe-off* edge at `t_ref` falls on a sample that the shank's own
    quasi-static gate (`ShankKalman.prepare(imu)["static"]`: |‖a‖ − g| < 0.5 m/s², ‖ω‖ < 30 deg/s,
    |dω/dt| < 150 deg/s², thresholds of the filter's standing calibration, not set here) marks at
    rest. The foot leaves the ground in pre-swing, while its shank rotates (at the 48 Marpino toe-off
    edges the detector finds, ‖ω‖ ≥ 46 deg/s, the sagittal rate median −133 deg/s), so such an edge
    is no foot-off but a weight shift of a standing foot. Heel-strike edges are not
    tested: a heel insole can keep loading after the foot has landed and the shank come to rest
    (Young_20180518_1's last left step crosses 20 % 0.15 s after the landing)."""
    if name != "toe_off":
        return False
    k = int(np.searchsorted(shank_t, t_ref))
    k = min(max(k, 0), shank_t.size - 1)
    if k > 0 and abs(shank_t[k - 1] - t_ref) < abs(shank_t[k] - t_ref):
        k -= 1
    return bool(static_mask[k])


def foot_contradicts(foot_t: np.ndarray, foot_rate_deg_s: np.ndarray, name: str, t_ref: float) -> bool:
    """True where the foot IMU says the reference edge at `t_ref` is not the foot leaving
    (toe-off) or landing (heel strike); see `FOOT_STILL_DEG_S`."""
    if name == "toe_off":
        w = np.abs(foot_t - t_ref) <= FOOT_TOE_OFF_WINDOW_S
        return bool(w.any() and np.max(foot_rate_deg_s[w]) < FOOT_STILL_DEG_S)
    w = (foot_t <= t_ref) & (foot_t > t_ref - FOOT_REST_BEFORE_HS_S)
    return bool(w.sum() >= 2 and np.max(foot_rate_deg_s[w]) < FOOT_STILL_DEG_S)


@dataclass
class HonestScore:
    """Every reference event of the whole recording scored (issue 11 item 9): per file, side and
    event kind, the reference count, the errors (ms) of those matched by a *valid* detected event,
    those matched by a detected event with a flag (by flag: `turning`, `weak_swing`, …: found, but
    excluded from the steady-walking strides), the misses by category and the detected events
    without a reference (false positives; none counted on a weak reference channel)."""

    file: str
    side: str
    name: str
    n_reference: int
    errors_ms: np.ndarray
    misses: dict[str, int]
    n_detected_valid: int
    n_false: int
    rejected: str = ""
    flagged: dict[str, int] = field(default_factory=dict)
    flagged_errors_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_detected: int = 0
    n_false_flagged: int = 0
    steady_errors_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_steady_reference: int = 0
    weak_reference: bool = False
    n_found_foot_contradicts: int = 0
    """Found reference events the foot IMU would contradict (the witness rule's own false alarms)."""
    n_false_foot_confirms: int = 0
    """Valid detected events without a reference that the foot IMU does not contradict."""
    n_found_shank_at_rest: int = 0
    """Found reference events the shank's quasi-static gate would call ``shank_at_rest`` (the rule's
    own false alarms)."""

    @property
    def n_walking_reference(self) -> int:
        return self.n_reference - sum(self.misses[c] for c in NOT_WALKING)

    @property
    def n_real_misses(self) -> int:
        """Walking-event misses that no independent signal (the foot IMU) blames on the reference."""
        return sum(v for c, v in self.misses.items() if c not in NOT_WALKING + REFERENCE_CONTRADICTED)

    @property
    def n_found(self) -> int:
        """Reference events with a detected event (valid or flagged) within the tolerance."""
        return self.errors_ms.size + self.flagged_errors_ms.size

    @property
    def sensitivity(self) -> float:
        return self.errors_ms.size / self.n_reference if self.n_reference else float("nan")

    @property
    def ppv(self) -> float:
        return (self.n_detected_valid - self.n_false) / self.n_detected_valid if self.n_detected_valid else float("nan")


def _swing_near(t, slow, r: float, name: str, min_deg_s: float = 50.0) -> bool:
    """A forward swing of the shank (3 Hz gyro ≥ `min_deg_s`) within 1 s after a toe-off / before a
    heel strike at `r`: without one the pressure edge is no step."""
    w = (t > r) & (t < r + 1.0) if name == "toe_off" else (t < r) & (t > r - 1.0)
    return bool(w.any() and np.max(slow[w]) >= min_deg_s)


def _miss_category(r, name, t, slow, static, weak, foot_signal, ms_all, turning) -> str:
    """Why the reference event at `r` found no detected event: the first of `MISS_CATEGORIES` that holds."""
    if not _swing_near(t, slow, r, name):
        return "standing"
    if weak:
        return "weak_reference"
    if shank_at_rest(t, static, name, r):
        return "shank_at_rest"
    if foot_signal is not None and foot_contradicts(foot_signal[0], foot_signal[1], name, r):
        return "foot_contradicts"
    if not ms_all.size or r < ms_all[0] - 0.3 or r > ms_all[-1] + 0.3:
        return "first_last_step"
    if turning(r):
        return "turn"
    return "other"


def honest_event_scores(recordings: dict[str, Recording], gyro_params: GyroEventParams | None = None,
                        pressure_params: PressureEventParams | None = None, tolerance_s: float = 0.25,
                        margin_s: float = 1.0, turn_rate_deg_s: float = 25.0) -> list[HonestScore]:
    """Detected gyro events against *every* foot-pressure event of the recording (the pressure
    thresholds from the walking interval, as in `marpino_event_errors`, so the reference is the
    same; its events from the whole recording). Each reference event takes the nearest unused
    detected event within `tolerance_s`, valid or flagged (a flagged event is found, not missed);
    one with none is a miss of a `MISS_CATEGORIES` category. A reference channel with fewer events
    inside the walking interval than the side's detected swings there minus one is a weak reference
    (its misses are ``weak_reference``, its unmatched detections not counted false). *Steady*:
    reference events inside [first, last] valid mid-swing of the side and not in a turn. A pressure
    channel the reference detector rejects (too weak) is reported in ``rejected``."""
    from .events import lowpass
    from .shank_kf import ShankKalman
    from ._units import DEG_PER_RAD

    out = []
    for fname, rec, side, ev in _shanks_with_pressure(recordings, gyro_params):
        imu = rec.imu(side, "shank")
        t = np.asarray(imu.time_s, dtype=float)
        fs = 1.0 / float(np.median(np.diff(t)))
        slow = lowpass(np.nan_to_num(imu.sagittal_gyro_rad_s) * DEG_PER_RAD, fs, 3.0)
        axial = np.nan_to_num(imu.long_sign * imu.gyro_rad_s[:, imu.long_axis] * DEG_PER_RAD)
        static = ShankKalman().prepare(imu)["static"]
        foot = rec.imu(side, "foot")
        if foot is not None:
            foot_t = np.asarray(foot.time_s, dtype=float)
            foot_w = lowpass(np.linalg.norm(np.nan_to_num(foot.gyro_rad_s), axis=1) * DEG_PER_RAD,
                             1.0 / float(np.median(np.diff(foot_t))), 15.0)
        ms_all = ev.midswing_t_s
        ms_ok = ev.midswing_t_s[ev.midswing_valid]
        th, heel = rec.channels[f"{side}_heel_pressure"]
        tt, toe = rec.channels[f"{side}_toe_pressure"]
        walking = (float(ms_ok[0] - margin_s), float(ms_ok[-1] + margin_s)) if ms_ok.size else None
        pr = PressureEventDetector(pressure_params).detect(side, th, heel, tt, toe, walking=walking, events_everywhere=True)

        def turning(r):
            w = np.abs(t - r) <= 0.6
            return bool(w.any() and abs(float(np.mean(axial[w]))) > turn_rate_deg_s)

        for name in ("heel_strike", "toe_off"):
            det = sorted((e for e in ev.events if e.name == name), key=lambda e: e.t_s)
            n_valid = sum(e.valid for e in det)
            if name in pr.rejected_:
                out.append(HonestScore(fname, side, name, 0, np.zeros(0), dict.fromkeys(MISS_CATEGORIES, 0), n_valid, 0,
                                       rejected=pr.rejected_[name], n_detected=len(det)))
                continue
            ref = np.sort([e.t_s for e in pr.events_ if e.name == name])
            in_walk = ref[(ref >= walking[0]) & (ref <= walking[1])] if walking else ref
            n_sw = int(np.sum((ms_all >= walking[0]) & (ms_all <= walking[1]))) if walking else ms_all.size
            weak = in_walk.size < n_sw - 1
            dt_ = np.array([e.t_s for e in det])
            used = np.zeros(len(det), dtype=bool)
            errors, flagged_err, steady_err, n_steady, n_fc, n_rest = [], [], [], 0, 0, 0
            flagged: dict[str, int] = {}
            misses = dict.fromkeys(MISS_CATEGORIES, 0)
            for r in ref:
                steady = ms_ok.size > 0 and ms_ok[0] <= r <= ms_ok[-1] and not turning(r)
                steady = steady and not weak
                n_steady += steady
                d = np.abs(dt_ - r) if dt_.size else np.zeros(0)
                if d.size:
                    d[used] = np.inf
                i = int(np.argmin(d)) if d.size else -1
                if i >= 0 and d[i] <= tolerance_s:
                    used[i] = True
                    n_fc += foot is not None and foot_contradicts(foot_t, foot_w, name, r)
                    n_rest += shank_at_rest(t, static, name, r)
                    e_ms = 1000 * (det[i].t_s - r)
                    if det[i].valid:
                        errors.append(e_ms)
                        if steady:
                            steady_err.append(e_ms)
                    else:
                        flagged_err.append(e_ms)
                        key = det[i].reason or "invalid"
                        flagged[key] = flagged.get(key, 0) + 1
                    continue
                foot_signal = (foot_t, foot_w) if foot is not None else None
                misses[_miss_category(r, name, t, slow, static, weak, foot_signal, ms_all, turning)] += 1
            unmatched = [e for e, u in zip(det, used) if not u]
            out.append(HonestScore(
                fname, side, name, int(ref.size), np.array(errors), misses, n_valid,
                0 if weak else sum(e.valid for e in unmatched), flagged=flagged, flagged_errors_ms=np.array(flagged_err),
                n_detected=len(det), n_false_flagged=0 if weak else sum(not e.valid for e in unmatched),
                steady_errors_ms=np.array(steady_err), n_steady_reference=int(n_steady), weak_reference=weak,
                n_found_foot_contradicts=int(n_fc), n_found_shank_at_rest=int(n_rest),
                n_false_foot_confirms=0 if weak or foot is None else sum(
                    e.valid and not foot_contradicts(foot_t, foot_w, name, e.t_s) for e in unmatched)))
    return out


@dataclass
class SideToeOff:
    """One file and side: toe-off errors (valid shank events against the toe insole, ms), the
    foot IMU's push-off peak against the same edges (ms), and the terminal double support (ms,
    from the other side's heel strike to this toe-off) by the gyro events and by the insoles."""

    file: str
    side: str
    errors_ms: np.ndarray
    foot_errors_ms: np.ndarray
    gyro_double_support_ms: np.ndarray
    insole_double_support_ms: np.ndarray
    stride_s: np.ndarray

    @property
    def bias_ms(self) -> float:
        return float(np.mean(self.errors_ms)) if self.errors_ms.size else float("nan")

    @property
    def within_ms(self) -> np.ndarray:
        """Errors less this side's own mean (the spread a detector rule could still reduce)."""
        return self.errors_ms - self.bias_ms


def toe_off_error_decomposition(recordings: dict[str, Recording], gyro_params: GyroEventParams | None = None,
                                pressure_params: PressureEventParams | None = None, tolerance_s: float = 0.25,
                                margin_s: float = 1.0) -> list[SideToeOff]:
    """Per file and side, the toe-off errors of `marpino_event_errors` (valid events in the walking
    interval, nearest insole edge within `tolerance_s`) split into a side bias and the spread about
    it, with two signals that neither the detector nor the insole uses beside them: the foot IMU's
    push-off peak (|foot gyro| maximum, 15 Hz, within ±0.2 s of the shank toe-off) and the terminal
    double support each system implies (the other side's heel strike up to 0.4 s / 0.5 s before)."""
    from .events import lowpass
    from ._units import DEG_PER_RAD

    out = []
    for fname, rec in recordings.items():
        ev, refs, walk = {}, {}, {}
        for side in ("right", "left"):
            imu = rec.imu(side, "shank")
            if imu is None or f"{side}_heel_pressure" not in rec.channels:
                continue
            ev[side] = GyroEventDetector(gyro_params).detect(imu).events_
            ms = ev[side].midswing_t_s[ev[side].midswing_valid]
            if ms.size == 0:
                ev.pop(side)
                continue
            walk[side] = (float(ms[0] - margin_s), float(ms[-1] + margin_s))
            th, heel = rec.channels[f"{side}_heel_pressure"]
            tt, toe = rec.channels[f"{side}_toe_pressure"]
            pr = PressureEventDetector(pressure_params).detect(side, th, heel, tt, toe, walking=walk[side])
            refs[side] = {n: np.array([e.t_s for e in pr.events_ if e.name == n]) for n in ("heel_strike", "toe_off")}
        for side in ev:
            other = "left" if side == "right" else "right"
            foot = rec.imu(side, "foot")
            if foot is not None:
                ft = np.asarray(foot.time_s, dtype=float)
                fw = lowpass(np.linalg.norm(np.nan_to_num(foot.gyro_rad_s), axis=1) * DEG_PER_RAD,
                             1.0 / float(np.median(np.diff(ft))), 15.0)
            ref = refs[side]["toe_off"]
            hs = ev[side].heel_strikes
            e, ef, dsg, dsi, st = [], [], [], [], []
            for t0 in ev[side].toe_offs:
                if not (walk[side][0] <= t0 <= walk[side][1]) or ref.size == 0:
                    continue
                r = float(ref[np.argmin(np.abs(ref - t0))])
                if abs(r - t0) > tolerance_s:
                    continue
                e.append(1000 * (t0 - r))
                if foot is not None:
                    w = np.flatnonzero(np.abs(ft - t0) < 0.2)
                    ef.append(1000 * (ft[w[np.argmax(fw[w])]] - r))
                if other in ev:
                    o = ev[other].heel_strikes
                    o = o[(o < t0) & (o > t0 - 0.4)]
                    dsg.append(1000 * (t0 - o[-1]) if o.size else np.nan)
                    p = refs[other]["heel_strike"]
                    p = p[(p < r) & (p > r - 0.5)]
                    dsi.append(1000 * (r - p[-1]) if p.size else np.nan)
                before, after = hs[hs < t0], hs[hs > t0]
                lo, hi = GyroEventParams().stride_time_range_s
                st.append(after[0] - before[-1] if before.size and after.size and lo <= after[0] - before[-1] <= hi else np.nan)
            out.append(SideToeOff(fname, side, np.array(e), np.array(ef), np.array(dsg), np.array(dsi), np.array(st)))
    return out
