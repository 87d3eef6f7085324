"""Functional knee-offset calibration for a side with a thigh and a shank IMU but no standing period.

Without a standing calibration (`ShankKalmanParams.neutral_from_standing` finds no quiet standing
run) each segment angle is its *sensor's* inclination, fixed from the stride's gravity
(`ShankKalmanParams.stride_gravity_updates`); a sensor tilted on its segment (sensor-to-segment
misalignment) is invisible to that, and the knee θ_i2 = thigh − shank carries the difference of the
two sensors' tilts. Here that difference is measured from the gait itself: the knee's terminal-swing
extension — the per-stride minimum of thigh − shank within [−15 %, +5 %] of the stride around each
heel strike — is a population quantity (Winter's normative knee: `POPULATION_EXTENSION_DEG` ±
`POPULATION_EXTENSION_SD_DEG`). It enters as a measurement of the offset c (the knee's correction):

    y = population − median_k(min_k knee),   var_y = σ_pop² + (1.2533 · MAD-SD)² / n
    prior c ~ N(0, σ_thigh² + σ_shank²)       (per-sensor misalignment SDs, `KneeOffsetParams`)
    c = share · y,  sd_c = √share · σ_y,      share = σ_c² / (σ_c² + σ_y²)

The measurement sees only the knee (the difference); which sensor is tilted it cannot tell. The
correction is split between the two segments in proportion to their prior misalignment variances
(the minimum-variance split; the Marpino standing offsets give the shank the larger SD), and only onto segments that lack a standing
calibration (a calibrated segment's zero is its standing posture, not moved). Each moved segment's
angle variance grows by sd_c²·share_seg so that the knee's variance grows by at least sd_c².
docs/fusion.md "Functional knee offset" gives the law, the constant's origin and the checks.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ._params import ParamsMixin
from .errors import FusionError

POPULATION_EXTENSION_DEG = 0.54
"""Winter's normal-cadence knee flexion, minimum of the ensemble mean over the terminal-swing window
(85 … 100 % ∪ 0 … 5 % of the stride from heel strike): 0.54° at 98 % (pipeline/data/
winter_normal_cadence_2pct.csv, `knee_flexion_deg`; D. A. Winter 2009 via BioMAC-Sim-Toolbox)."""
POPULATION_EXTENSION_SD_DEG = 3.28
"""Winter's SD at that point (`knee_angle_r_deg_sd` at 98 %; the file floors SDs at 2.86°, this is above it)."""


@dataclass(frozen=True)
class KneeOffsetParams(ParamsMixin):
    enabled: bool = True
    """Apply the functional knee offset where a side's thigh or shank has no standing calibration."""
    population_extension_deg: float = POPULATION_EXTENSION_DEG
    population_extension_sd_deg: float = POPULATION_EXTENSION_SD_DEG
    thigh_misalignment_sd_deg: float = 4.7
    """Prior SD of a thigh sensor's sagittal tilt on its segment: the RMS of the standing
    calibrations' mounting offsets of the eight Marpino thighs (benchmarks/knee_offset.py)."""
    shank_misalignment_sd_deg: float = 7.0
    """The same for a shank sensor (the eight Marpino shanks)."""
    before_frac: float = 0.15
    """The extension window starts this fraction of the median stride before each heel strike …"""
    after_frac: float = 0.05
    """… and ends this fraction after it."""
    min_strides: int = 3
    """Fewer usable strides: no functional offset (reported with source ``"none"``)."""


@dataclass
class KneeOffset:
    """The knee (θ_i2 = thigh − shank) correction of one side, added to the knee (deg)."""

    side: str
    offset_deg: float
    sd_deg: float
    source: str
    """``"functional"`` (this calibration), ``"standing"`` (both segments standing-calibrated: none
    needed, offset 0) or ``"none"`` (not applied: the reason says why)."""
    reason: str = ""
    n_strides: int = 0
    measured_extension_deg: float = float("nan")
    """Median per-stride terminal-swing knee minimum before the correction."""
    extension_scatter_deg: float = float("nan")
    measurement_deg: float = float("nan")
    """y = population − measured extension (the offset the population value alone asks for)."""
    measurement_sd_deg: float = float("nan")
    prior_sd_deg: float = float("nan")
    data_share: float = 0.0
    thigh_share: float = 0.0
    """Fraction of the correction put on the thigh (the rest, negated, on the shank)."""
    population_deg: float = POPULATION_EXTENSION_DEG
    population_sd_deg: float = POPULATION_EXTENSION_SD_DEG

    def to_dict(self) -> dict:
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 4)
        return {"side": self.side, "knee_offset_deg": num(self.offset_deg), "sd_deg": num(self.sd_deg),
                "source": self.source, "reason": self.reason, "n_strides": self.n_strides,
                "measured_extension_deg": num(self.measured_extension_deg),
                "extension_scatter_deg": num(self.extension_scatter_deg),
                "measurement_deg": num(self.measurement_deg), "measurement_sd_deg": num(self.measurement_sd_deg),
                "prior_sd_deg": num(self.prior_sd_deg), "data_share": num(self.data_share),
                "thigh_share": num(self.thigh_share),
                "population": {"extension_deg": self.population_deg, "sd_deg": self.population_sd_deg,
                               "origin": "Winter 2009 normal cadence, knee minimum 85-105 % of stride"}}

    def summary_line(self) -> str:
        if self.source == "functional":
            return (f"{self.side} knee offset {self.offset_deg:+.1f} ± {self.sd_deg:.1f} deg (functional: terminal-swing "
                    f"extension {self.measured_extension_deg:.1f} deg over {self.n_strides} strides vs Winter "
                    f"{self.population_deg:.1f} ± {self.population_sd_deg:.1f}; data share {self.data_share:.2f})")
        if self.source == "standing":
            return f"{self.side} knee offset 0 (standing calibration)"
        return f"{self.side} knee offset not applied: {self.reason}"


def _kin_at(kin, t: np.ndarray) -> np.ndarray:
    """Angle of `kin` at times `t` (NaN where it has none: outside the recording or the windows)."""
    out = np.full(t.size, np.nan)
    for i, ti in enumerate(t):
        try:
            out[i] = kin.at(float(ti))[0][0]
        except FusionError:  # outside the recording / the windows kept by fit_windows
            pass
    return out


def extension_windows(heel_strikes_s, params: KneeOffsetParams | None = None) -> tuple[np.ndarray, float]:
    """[start, stop] (s) of each heel strike's terminal-swing window, and the median stride (s) used;
    only heel strikes whose preceding interval is one walking stride (`fusion.events.STRIDE_TIME_RANGE_S`)."""
    from .events import STRIDE_TIME_RANGE_S

    p = params or KneeOffsetParams()
    hs = np.sort(np.asarray(heel_strikes_s, dtype=float))
    if hs.size < 2:
        return np.zeros((0, 2)), float("nan")
    d = np.diff(hs)
    ok = (d >= STRIDE_TIME_RANGE_S[0]) & (d <= STRIDE_TIME_RANGE_S[1])
    if not ok.any():
        return np.zeros((0, 2)), float("nan")
    stride = float(np.median(d[ok]))
    h = hs[1:][ok]
    return np.column_stack([h - p.before_frac * stride, h + p.after_frac * stride]), stride


def terminal_extensions(thigh, shank, heel_strikes_s, params: KneeOffsetParams | None = None) -> np.ndarray:
    """Per heel strike, the minimum knee (thigh − shank angle, deg) over its terminal-swing window
    (sampled every 5 ms through the kinematics' ``at``; a window not wholly covered is skipped)."""
    win, _ = extension_windows(heel_strikes_s, params)
    out = []
    for a, b in win:
        t = np.arange(a, b, 0.005)
        k = _kin_at(thigh, t) - _kin_at(shank, t)
        if t.size and np.all(np.isfinite(k)):
            out.append(float(k.min()))
    return np.array(out)


def functional_knee_offset(side: str, thigh, shank, heel_strikes_s, params: KneeOffsetParams | None = None) -> KneeOffset:
    """The knee offset of `side` from its thigh and shank kinematics (`ShankKinematics` or
    `WindowedKinematics` covering the extension windows) and that side's heel strikes (s)."""
    p = params or KneeOffsetParams()
    pop = dict(population_deg=p.population_extension_deg, population_sd_deg=p.population_extension_sd_deg)
    cal_t, cal_s = bool(thigh.calibrated_from_standing), bool(shank.calibrated_from_standing)
    if cal_t and cal_s:
        return KneeOffset(side, 0.0, 0.0, "standing", "both segments calibrated from standing", **pop)
    if not p.enabled:
        return KneeOffset(side, 0.0, float("nan"), "none", "disabled (KneeOffsetParams.enabled = False)", **pop)
    ext = terminal_extensions(thigh, shank, heel_strikes_s, p)
    if ext.size < p.min_strides:
        return KneeOffset(side, 0.0, float("nan"), "none", f"{ext.size} usable strides (< {p.min_strides})",
                          n_strides=int(ext.size), **pop)
    med = float(np.median(ext))
    scatter = float(1.4826 * np.median(np.abs(ext - med)))
    y = p.population_extension_deg - med
    var_y = p.population_extension_sd_deg ** 2 + (1.2533 * scatter) ** 2 / ext.size  # the median's SE
    var_t = 0.0 if cal_t else p.thigh_misalignment_sd_deg ** 2
    var_s = 0.0 if cal_s else p.shank_misalignment_sd_deg ** 2
    var_c = var_t + var_s
    share = var_c / (var_c + var_y)
    return KneeOffset(side, share * y, float(np.sqrt(share * var_y)), "functional", "no standing calibration of the "
                      + ("thigh and shank" if not (cal_t or cal_s) else "thigh" if not cal_t else "shank"),
                      n_strides=int(ext.size), measured_extension_deg=med, extension_scatter_deg=scatter,
                      measurement_deg=y, measurement_sd_deg=float(np.sqrt(var_y)), prior_sd_deg=float(np.sqrt(var_c)),
                      data_share=share, thigh_share=var_t / var_c, **pop)


def _shifted(kin, delta_deg: float, var_deg2: float):
    cov = kin.covariance_deg.copy()
    cov[..., 0, 0] += var_deg2
    return dataclasses.replace(kin, angle_deg=kin.angle_deg + delta_deg, covariance_deg=cov)


def apply_knee_offset(thigh, shank, off: KneeOffset):
    """(thigh, shank) with the knee moved by ``off.offset_deg``: the thigh's angle by
    +thigh_share·c and the shank's by −(1 − thigh_share)·c, each angle variance grown by its share
    of sd_c² (so the knee's grows by sd_c²). Unchanged (the same objects) unless source is functional."""
    if off.source != "functional" or off.offset_deg == 0.0 and off.sd_deg == 0.0:
        return thigh, shank
    a = off.thigh_share
    v = off.sd_deg ** 2
    return _shifted(thigh, a * off.offset_deg, a * v), _shifted(shank, -(1.0 - a) * off.offset_deg, (1.0 - a) * v)


def calibrate_knees(kins: dict, heel_strikes: dict, params: KneeOffsetParams | None = None) -> tuple[dict, dict]:
    """`kins` (keyed as `fusion.recording.segment_kinematics` returns them) with each side's knee
    offset applied where the side has both a thigh and a shank, and the `KneeOffset` per such side.
    `heel_strikes`: side → heel-strike times (s)."""
    out, offsets = dict(kins), {}
    for side in ("right", "left"):
        th, sh = kins.get(f"{side}_thigh"), kins.get(side)
        if th is None or sh is None:
            continue
        off = functional_knee_offset(side, th, sh, heel_strikes.get(side, ()), params)
        out[f"{side}_thigh"], out[side] = apply_knee_offset(th, sh, off)
        offsets[side] = off
    return out, offsets


def extension_centres(heel_strikes_s, params: KneeOffsetParams | None = None) -> tuple[np.ndarray, float]:
    """Centres (s) and half-width (s, plus 20 ms) of the extension windows, for `ShankKalman.fit_windows`."""
    win, _ = extension_windows(heel_strikes_s, params)
    if not len(win):
        return np.zeros(0), 0.0
    return win.mean(axis=1), float(0.5 * np.max(win[:, 1] - win[:, 0])) + 0.02


def calibrate_recording_knees(rec, kins: dict, params: KneeOffsetParams | None = None,
                              events=None) -> tuple[dict, dict]:
    """`calibrate_knees` for a `Recording`'s IMU kinematics (`fusion.recording.segment_kinematics`):
    each side's heel strikes from its shank IMU (`GyroEventDetector`, valid ones; taken from
    `events`, the recording's `fusion.recording.detect_events`, when the caller has them); where `kins` are
    windows around other times (`ShankKalman.fit_windows`), the thigh and shank are filtered again
    on the extension windows for the measurement only. Keypoint kinematics are left alone (no
    sensor on a segment: nothing to calibrate)."""
    from .events import GyroEventDetector
    from .shank_kf import ShankKalman, ShankKinematics

    p = params or KneeOffsetParams()
    out, offsets = dict(kins), {}
    for side in ("right", "left"):
        th, sh = kins.get(f"{side}_thigh"), kins.get(side)
        ti, si = rec.imu(side, "thigh"), rec.imu(side, "shank")
        if th is None or sh is None or ti is None or si is None or str(sh.topic).startswith("keypoints"):
            continue
        if th.calibrated_from_standing and sh.calibrated_from_standing or not p.enabled:
            off = functional_knee_offset(side, th, sh, (), p)
        else:
            hs = _heel_strikes(events, side) if events is not None and events.source == "shank_gyro" else \
                GyroEventDetector().detect(si).events_.heel_strikes
            mt, ms = th, sh
            if not isinstance(th, ShankKinematics) or not isinstance(sh, ShankKinematics):
                centres, half = extension_centres(hs, p)
                if centres.size:
                    mt = ShankKalman(th.params).fit_windows(ti, centres, window_s=half)
                    ms = ShankKalman(sh.params).fit_windows(si, centres, window_s=half)
            off = functional_knee_offset(side, mt, ms, hs, p)
        out[f"{side}_thigh"], out[side] = apply_knee_offset(th, sh, off)
        offsets[side] = off
    return out, offsets


def _heel_strikes(events, side: str) -> np.ndarray:
    """The valid heel strikes (s) of `side` in a `RecordingEvents` (the same detector and parameters
    as `GyroEventDetector().detect(shank).events_.heel_strikes`)."""
    return np.array([e.t_s for e in events.events if e.valid and e.side == side and e.name == "heel_strike"])
