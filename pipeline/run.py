"""One recording end to end: ingest → shank (and thigh) kinematics and events (fusion) → the
initial conditions at right toe-off with their uncertainty → one PPCLMP cycle predicted from them →
the model fitted to the recording (`model.fit.fit_to_measurement`: initial conditions and lumped
parameters matching the measured segment angular velocities, stride times and periodicity) → the
fitted cycle beside the measured strides.

This is the design card's main job: a wearable recording in, an understanding of the walk out.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from fusion.events import STRIDE_TIME_RANGE_S
from fusion.initial_conditions import ToeOffEstimate, ToeOffEstimator
from fusion.knee_offset import calibrate_recording_knees
from fusion.recording import RecordingEvents, detect_events, measured_toe_offs, segment_kinematics
from fusion.shank_kf import ShankKinematics
from ingest.open import open_recording
from ingest.records import Recording
from model.anthropometry import Subject
from model.state import IC_NAMES

if TYPE_CHECKING:  # the cycle and the fit (scipy.integrate, numba) are imported when a run needs them
    from model import GaitCycle
    from model.fit import FitResult, FitTarget

N_PCT = 101  # the stride resampled at 0, 1, …, 100 % from right toe-off
N_PCT_FIT = 51  # the fit's grid: 0, 2, …, 100 %
MIN_STRIDE_S, MAX_STRIDE_S = STRIDE_TIME_RANGE_S  # fusion's stride gate: a right toe-off to toe-off interval outside it is not one walking stride


class RunInputError(ValueError):
    """The recording lacks what the end-to-end run needs (names what and how to supply it)."""


@dataclass
class ShankComparison:
    """Predicted vs measured right-shank angular velocity (deg/s) over a stride from right toe-off."""

    pct: np.ndarray
    predicted_deg_s: np.ndarray
    measured_mean_deg_s: np.ndarray
    measured_sd_deg_s: np.ndarray
    n_strides: int
    rms_deg_s: float


@dataclass
class RunResult:
    path: str
    subject: Subject
    recording: Recording
    events: RecordingEvents
    kinematics: dict[str, ShankKinematics]
    initial_conditions: ToeOffEstimate
    cycle: GaitCycle
    comparison: ShankComparison | None
    fit: FitResult | None = None
    fit_comparison: ShankComparison | None = None
    thigh_kinematics: dict[str, ShankKinematics] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    knee_offsets: dict = field(default_factory=dict)  # side → fusion.knee_offset.KneeOffset (thigh + shank IMUs)

    def to_dict(self) -> dict:
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 4)
        strides = [s for s in self.events.strides if s.valid and s.side == "right"]
        measured = {"stride_s": num(np.mean([s.stride_s for s in strides])) if strides else None,
                    "stance_s": num(np.mean([s.stance_s for s in strides if s.stance_s])) if strides else None,
                    "swing_s": num(np.mean([s.swing_s for s in strides if s.swing_s])) if strides else None}
        def cmp_dict(c):
            return None if c is None else {"n_strides": c.n_strides, "rms_deg_s": num(c.rms_deg_s)}
        fit = None
        if self.fit is not None:
            fit = {**self.fit.summary(), "signals": list(self.fit.measured),
                   "right_shank_rate_vs_measured": cmp_dict(self.fit_comparison)}
        ev = self.events.to_dict()  # the same event and stride dicts as `ppclmp events --json`, same clock
        return {"recording": self.path,
                "time_origin": ev["time_origin"],
                "subject": {"sex": self.subject.sex, "stature_m": self.subject.stature_m, "mass_kg": self.subject.mass_kg},
                "events": ev["events"],
                "strides": ev["strides"],
                "event_counts": {"n": len(self.events.events), "n_valid": sum(e.valid for e in self.events.events)},
                "measured_right_stride": measured,
                "initial_conditions": {**self.initial_conditions.to_dict(),
                                       "knee_offsets": {side: o.to_dict() for side, o in self.knee_offsets.items()}},
                "cycle": self.cycle.summary(),
                "right_shank_rate_vs_measured": cmp_dict(self.comparison),
                "fit": fit,
                "damage": list(self.recording.damage),  # as `ppclmp events --json`: what could not be read
                "warnings": self.warnings}


def _subject(rec: Recording, sex, stature_m, mass_kg) -> Subject:
    s = rec.subject
    values = {"sex": sex or s.sex, "stature_m": stature_m or s.stature_m, "mass_kg": mass_kg or s.mass_kg}
    missing = [k for k, v in values.items() if v is None]
    if missing:
        flags = " ".join(f"--{k.replace('_', '-')} {dict(sex='male|female', stature_m='M', mass_kg='KG')[k]}" for k in missing)
        raise RunInputError(f"{rec.path}: the recording's metadata has no subject {', '.join(missing)} (the model needs them; "
                            f"no defaults are assumed): give {flags} on the command line, or store them in the file "
                            f"(ppclmp convert IN OUT.mcap --sex … --stature-m … --mass-kg …)"
                            + ("; the file is damaged (`ppclmp inspect` names how), which may have cost its metadata" if getattr(rec, "damage", None) else ""))
    return Subject(values["sex"], values["stature_m"], values["mass_kg"])


def compare_right_shank(cycle: GaitCycle, kin: ShankKinematics, toe_offs: np.ndarray,
                        shift_s: float = 0.0) -> ShankComparison | None:
    """Each measured right stride (toe-off to toe-off) and the predicted cycle on a % grid; the
    model at p·t4 + ``shift_s`` for the stride's p (the fit's toe-off offset: the cycle's t0 lies
    −shift_s after the detected toe-off), wrapped round."""
    if not cycle.valid or len(toe_offs) < 2:
        return None
    pct = np.linspace(0.0, 100.0, N_PCT)
    keep = np.r_[True, np.diff(cycle.t) > 0]
    t, w = cycle.t[keep], (cycle.dtheta[:, 3] - cycle.dtheta[:, 4])[keep]
    predicted = np.interp((pct / 100.0 * cycle.cycle_time_s + shift_s) % cycle.cycle_time_s, t, w)
    strides = []
    for a, b in zip(toe_offs[:-1], toe_offs[1:]):
        if not STRIDE_TIME_RANGE_S[0] <= b - a <= STRIDE_TIME_RANGE_S[1]:  # not one walking stride (a turn, a stop, a missed toe-off)
            continue
        strides.append(np.interp(a + pct / 100.0 * (b - a), kin.time_s, kin.rate_deg_s))
    if not strides:
        return None
    m = np.array(strides)
    mean = m.mean(axis=0)
    return ShankComparison(pct, predicted, mean, m.std(axis=0), len(strides),
                           float(np.sqrt(np.mean((predicted - mean) ** 2))))


def stride_matrix(kin: ShankKinematics, toe_offs: np.ndarray, pct: np.ndarray) -> np.ndarray:
    """(n_strides, len(pct)) segment rate (deg/s) of each right toe-off → toe-off stride on a % grid."""
    rows = [np.interp(a + pct / 100.0 * (b - a), kin.time_s, kin.rate_deg_s)
            for a, b in zip(toe_offs[:-1], toe_offs[1:]) if MIN_STRIDE_S <= b - a <= MAX_STRIDE_S]
    return np.array(rows).reshape(len(rows), len(pct))


def measurement_target(kin: dict, thigh: dict, toe_offs: np.ndarray, events: RecordingEvents,
                       est: ToeOffEstimate) -> FitTarget | None:
    """The fit's target from the recording: each measured shank's and thigh's rate, mean and SD over
    the right toe-off → toe-off strides, the right side's stride / stance / swing times, the fusion
    prior on the initial conditions. None when there is not one whole stride."""
    from model.fit import FitTarget

    pct = np.linspace(0.0, 100.0, N_PCT_FIT)
    rates = {}
    for seg, group in (("shank", kin), ("thigh", thigh)):
        for side, k in group.items():
            m = stride_matrix(k, toe_offs, pct)
            if len(m):
                rates[f"{side}_{seg}"] = (m.mean(axis=0), m.std(axis=0))
    if "right_shank" not in rates:
        return None
    strides = [s for s in events.strides if s.valid and s.side == "right" and MIN_STRIDE_S <= s.stride_s <= MAX_STRIDE_S]
    d = np.diff(toe_offs)
    d = d[(d >= MIN_STRIDE_S) & (d <= MAX_STRIDE_S)]
    stance = [s.stance_s for s in strides if s.stance_s]
    swing = [s.swing_s for s in strides if s.swing_s]
    return FitTarget(pct=pct, rates=rates, stride_s=float(np.mean(d)),
                     stance_s=float(np.mean(stance)) if stance else float("nan"),
                     swing_s=float(np.mean(swing)) if swing else float("nan"),
                     ic_mean=est.mean, ic_cov=est.covariance, n_strides=len(d))


def run_recording(path: str, *, sex: str | None = None, stature_m: float | None = None, mass_kg: float | None = None,
                  progress=None, open_options: dict | None = None) -> RunResult:
    """`open_options`: passed to `ingest.open.open_recording` (e.g. ``sensor_map``, ``time_source``)."""
    from model import simulate_cycle
    from model.fit import fit_to_measurement

    say = progress or (lambda msg: None)
    say("reading")
    rec = open_recording(path, recover=True, **(open_options or {}))  # damage: the recovered data are used, `report_damage` names it
    subject = _subject(rec, sex, stature_m, mass_kg)
    say("events")
    events = detect_events(rec)
    say("segment kinematics")
    kins = segment_kinematics(rec)  # shank + thigh IMUs, or keypoint-derived segment inclinations
    kins, knee_offsets = calibrate_recording_knees(rec, kins, events=events)  # no standing period: the functional knee offset
    if "right" not in kins:
        raise RunInputError(f"{path}: no right shank IMU and no keypoints with right knee/ankle; the initial conditions "
                            "at right toe-off need one (map a sensor to side 'right', segment 'shank')")
    kin = {side: kins[side] for side in ("right", "left") if side in kins}
    thigh = {side: kins[f"{side}_thigh"] for side in ("right", "left") if f"{side}_thigh" in kins}
    toe_offs = measured_toe_offs(rec, events, kins)
    if toe_offs.size == 0:
        raise RunInputError(f"{path}: no walking person found (no valid right toe-off; see ppclmp events for the gate reasons)")
    say("initial conditions")
    est = ToeOffEstimator().estimate(toe_offs, **kins).estimate_
    say("predicting the cycle")
    cycle = simulate_cycle(subject, est.as_initial_conditions())
    warnings = list(rec.warnings)
    if not cycle.valid:
        warnings.append(f"the cycle predicted from the measured initial conditions is not a valid gait: {cycle.reason} — {cycle.detail}")
    cmp = compare_right_shank(cycle, kin["right"], toe_offs)
    target = measurement_target(kin, thigh, toe_offs, events, est)
    fit = fit_cmp = None
    if target is None:
        warnings.append(f"no whole right stride (toe-off to toe-off, {MIN_STRIDE_S:g}-{MAX_STRIDE_S:g} s): the model was not fitted")
    else:
        say(f"fitting the model to {', '.join(target.rates)} over {target.n_strides} strides")
        fit = fit_to_measurement(subject, target, progress=lambda m: say(f"fit: {m}"))
        if not fit.converged:
            warnings.append(f"fit: {fit.reason}")
        fit_cmp = compare_right_shank(fit.cycle, kin["right"], toe_offs, fit.toe_off_shift_s)
    return RunResult(path, subject, rec, events, kin, est, cycle, cmp, fit, fit_cmp, thigh, warnings, knee_offsets)


def format_text(res: RunResult) -> str:
    ic = res.initial_conditions
    lines = [f"{res.path}: {res.subject.sex}, {res.subject.stature_m:.2f} m, {res.subject.mass_kg:.0f} kg",
             f"events: {len(res.events.events)} ({sum(e.valid for e in res.events.events)} valid)",
             f"initial conditions at right toe-off (mean ± SD over {ic.n_strides} strides; from "
             f"{', '.join(s.replace('_', ' ') for s in ic.sensors) or 'the prior'}; data share = 1 − posterior / prior variance):"]
    lines += [f"  {line}" for line in ic.summary_lines()]  # PRIOR-DOMINATED flags, components outside Table 1
    lines += [f"  {o.summary_line()}" for o in res.knee_offsets.values()]
    c = res.cycle.summary()
    if c["valid"]:
        lines.append(f"predicted cycle: speed {c['speed_m_s']:.2f} m/s, step {c['step_length_m']:.2f} m, "
                     f"swing {c['swing_time_s']:.2f} s, stance {c['stance_time_s']:.2f} s, E {c['global_error']:.1f}")
    else:
        lines.append(f"predicted cycle: invalid — {c['reason']}: {c['detail']}")
    if res.comparison is not None:
        lines.append(f"right shank angular velocity, predicted vs measured (mean of {res.comparison.n_strides} strides): "
                     f"RMS {res.comparison.rms_deg_s:.0f} deg/s")
    fit = res.fit
    if fit is not None:
        r = fit.cycle.summary()
        lines.append(f"model fitted to {', '.join(s.replace('_', ' ') for s in fit.measured)} "
                     f"({'converged' if fit.converged else 'NOT converged'}: {fit.reason}; {fit.evaluations} cycles, {fit.seconds:.1f} s):")
        names = IC_NAMES + ("theta12", "dtheta12")  # the front knee's, where the fit has them (len(ic_sd) == 8)
        lines.append("  ic " + ", ".join(f"{n} {v:.1f} ± {sd:.1f}" for n, v, sd in zip(names, fit.ic_values, fit.ic_sd)))
        lines.append("  params " + ", ".join(f"{n} {v:.3g} ± {fit.params_sd[n]:.2g}" for n, v in fit.params.items()))
        lines.append(f"  the model's t0 {-1e3 * fit.toe_off_shift_s:+.0f} ± {1e3 * fit.toe_off_shift_sd_s:.0f} ms after the detected right toe-off")
        if r["valid"]:
            lines.append(f"  fitted cycle: speed {r['speed_m_s']:.2f} m/s, step {r['step_length_m']:.2f} m, cycle {r['cycle_time_s']:.3f} s, "
                         f"swing {r['swing_time_s']:.2f} s, stance {r['stance_time_s']:.2f} s, E {r['global_error']:.1f}")
        else:
            lines.append(f"  nearest cycle found: invalid — {r['reason']}: {r['detail']}")
        for s in fit.measured:
            if s in fit.rms_deg_s:
                lines.append(f"  {s.replace('_', ' ')} angular velocity, fitted vs measured mean: RMS {fit.rms_deg_s[s]:.0f} deg/s "
                             f"({100 * fit.rms_deg_s[s] / fit.range_deg_s[s]:.1f} % of range), r {fit.correlation[s]:.3f}")
    damage = set(res.recording.damage)  # named on stderr by `report_damage`
    lines += [f"warning: {w}" for w in res.warnings if w not in damage]
    return "\n".join(lines) + "\n"


def shown_cycle(res: RunResult) -> GaitCycle:
    """The cycle to draw: the fitted one (the nearest found when no valid gait is near the data),
    else the one predicted from the measured initial conditions."""
    return res.cycle if res.fit is None else res.fit.cycle


def rerun_measured(res: RunResult) -> dict:
    """{side: (time_s, rate deg/s)} of one measured stride per side, aligned to the predicted cycle's t = 0."""
    out = {}
    toe = sorted(e.t_s for e in res.events.events if e.valid and e.side == "right" and e.name == "toe_off")
    if not toe:
        return out
    t0 = toe[0]
    for side, k in res.kinematics.items():
        sel = (k.time_s >= t0) & (k.time_s <= t0 + max(shown_cycle(res).t[-1], 0.0) + 1e-9)
        out[side] = (k.time_s[sel] - t0, k.rate_deg_s[sel])
    return out


def rerun_fit_measured(res: RunResult) -> dict:
    """{signal: (time_s, mean, SD)} of the measured stride mean on the fitted cycle's time axis
    (% of the stride × the fitted cycle time), for the Rerun overlay."""
    fit = res.fit
    if fit is None or not len(fit.cycle.t):
        return {}
    T = fit.cycle.cycle_time_s if fit.cycle.valid else float(fit.cycle.t[-1])
    t = fit.pct / 100.0 * T + fit.toe_off_shift_s  # on the cycle's clock, wrapped round
    t = t % T if fit.cycle.valid else t
    order = np.argsort(t, kind="stable")
    return {s: (t[order], m[order], sd[order]) for s, (m, sd) in fit.measured.items()}

