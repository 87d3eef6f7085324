"""One recording end to end: ingest → shank kinematics and events (fusion) → the initial
conditions at right toe-off with their uncertainty → one PPCLMP cycle predicted from them → the
predicted right-shank angular velocity beside the measured one, stride by stride.

This is the design card's main job: a wearable recording in, an understanding of the walk out.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fusion.events import STRIDE_TIME_RANGE_S
from fusion.initial_conditions import ToeOffEstimate, ToeOffEstimator
from fusion.recording import RecordingEvents, detect_events
from fusion.shank_kf import ShankKalman, ShankKinematics
from ingest.open import open_recording
from ingest.records import Recording
from model import IC_NAMES, GaitCycle, InitialConditions, Subject, simulate_cycle
from model.batch import simulate_batch

N_PCT = 101  # the stride resampled at 0, 1, …, 100 % from right toe-off
CHI2_6_95 = 12.5916  # 95 % quantile of χ² with 6 degrees of freedom
N_CANDIDATES = 2000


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
class Refinement:
    """The most periodic valid cycle (smallest E, Eq. 17) among initial conditions consistent with
    the measurement: draws from N(μ, Σ) of the toe-off estimate inside its 95 % ellipsoid."""

    ic: InitialConditions | None
    mahalanobis: float
    E: float
    n_candidates: int
    n_valid: int
    cycle: GaitCycle | None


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
    refinement: Refinement | None = None
    refined_comparison: ShankComparison | None = None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 4)
        strides = [s for s in self.events.strides if s.valid and s.side == "right"]
        measured = {"stride_s": num(np.mean([s.stride_s for s in strides])) if strides else None,
                    "stance_s": num(np.mean([s.stance_s for s in strides if s.stance_s])) if strides else None,
                    "swing_s": num(np.mean([s.swing_s for s in strides if s.swing_s])) if strides else None}
        def cmp_dict(c):
            return None if c is None else {"n_strides": c.n_strides, "rms_deg_s": num(c.rms_deg_s)}
        ref = self.refinement
        refined = None if ref is None else {
            "n_candidates": ref.n_candidates, "n_valid": ref.n_valid,
            "ic": None if ref.ic is None else dict(zip(IC_NAMES, map(float, ref.ic.as_array()))),
            "mahalanobis": num(ref.mahalanobis), "E": num(ref.E),
            "cycle": None if ref.cycle is None else ref.cycle.summary(),
            "right_shank_rate_vs_measured": cmp_dict(self.refined_comparison)}
        ev = self.events.to_dict()  # the same event and stride dicts as `ppclmp events --json`, same clock
        return {"recording": self.path,
                "time_origin": ev["time_origin"],
                "subject": {"sex": self.subject.sex, "stature_m": self.subject.stature_m, "mass_kg": self.subject.mass_kg},
                "events": ev["events"],
                "strides": ev["strides"],
                "event_counts": {"n": len(self.events.events), "n_valid": sum(e.valid for e in self.events.events)},
                "measured_right_stride": measured,
                "initial_conditions": self.initial_conditions.to_dict(),
                "cycle": self.cycle.summary(),
                "right_shank_rate_vs_measured": cmp_dict(self.comparison),
                "refined": refined,
                "warnings": self.warnings}


def _subject(rec: Recording, sex, stature_m, mass_kg) -> Subject:
    s = rec.subject
    values = {"sex": sex or s.sex, "stature_m": stature_m or s.stature_m, "mass_kg": mass_kg or s.mass_kg}
    missing = [k for k, v in values.items() if v is None]
    if missing:
        flags = " ".join(f"--{k.replace('_', '-')} {dict(sex='male|female', stature_m='M', mass_kg='KG')[k]}" for k in missing)
        raise RunInputError(f"{rec.path}: the recording's metadata has no subject {', '.join(missing)} (the model needs them; "
                            f"no defaults are assumed): give {flags} on the command line, or store them in the file "
                            f"(ppclmp convert IN OUT.mcap --sex … --stature-m … --mass-kg …)")
    return Subject(values["sex"], values["stature_m"], values["mass_kg"])


def compare_right_shank(cycle: GaitCycle, kin: ShankKinematics, toe_offs: np.ndarray) -> ShankComparison | None:
    """Each measured right stride (toe-off to toe-off) and the predicted cycle on a % grid."""
    if not cycle.valid or len(toe_offs) < 2:
        return None
    pct = np.linspace(0.0, 100.0, N_PCT)
    keep = np.r_[True, np.diff(cycle.t) > 0]
    t, w = cycle.t[keep], (cycle.dtheta[:, 3] - cycle.dtheta[:, 4])[keep]
    predicted = np.interp(pct / 100.0 * cycle.cycle_time_s, t, w)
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


def refine(subject: Subject, est: ToeOffEstimate, n: int = N_CANDIDATES, seed: int = 0) -> Refinement:
    """Search the measurement's 95 % ellipsoid for the valid cycle of smallest E (fast engine)."""
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(est.covariance + 1e-9 * np.eye(6))
    z = rng.standard_normal((4 * n, 6))
    z = z[np.sum(z * z, axis=1) <= CHI2_6_95][:n]
    cand = np.vstack([est.mean, est.mean + z @ L.T])
    m = len(cand)
    res = simulate_batch(np.full(m, subject.sex), np.full(m, subject.stature_m), np.full(m, subject.mass_kg), cand)
    E = np.where(res.valid, res.E, np.inf)
    if not np.isfinite(E).any():
        return Refinement(None, float("nan"), float("nan"), len(cand), 0, None)
    k = int(np.argmin(E))
    d = np.linalg.solve(L, cand[k] - est.mean)
    ic = InitialConditions.from_array(cand[k])
    return Refinement(ic, float(np.sqrt(d @ d)), float(E[k]), len(cand), int(res.valid.sum()), simulate_cycle(subject, ic))


def run_recording(path: str, *, sex: str | None = None, stature_m: float | None = None, mass_kg: float | None = None,
                  progress=None) -> RunResult:
    say = progress or (lambda msg: None)
    say("reading")
    rec = open_recording(path)
    subject = _subject(rec, sex, stature_m, mass_kg)
    say("events")
    events = detect_events(rec)
    kin: dict[str, ShankKinematics] = {}
    for side in ("right", "left"):
        imu = rec.imu(side, "shank")
        if imu is not None:
            say(f"filtering the {side} shank")
            kin[side] = ShankKalman().fit(imu).result_
    if "right" not in kin:
        raise RunInputError(f"{path}: no right-shank IMU; the initial conditions at right toe-off need one "
                            "(map a sensor to side 'right', segment 'shank')")
    toe_offs = np.array(sorted(e.t_s for e in events.events if e.valid and e.side == "right" and e.name == "toe_off"))
    if toe_offs.size == 0:
        raise RunInputError(f"{path}: no valid right toe-off found (is there walking in the recording?)")
    say("initial conditions")
    est = ToeOffEstimator().estimate(toe_offs, right=kin["right"], left=kin.get("left")).recording_
    say("predicting the cycle")
    cycle = simulate_cycle(subject, est.as_initial_conditions())
    warnings = list(rec.warnings)
    if not cycle.valid:
        warnings.append(f"the cycle predicted from the measured initial conditions is not a valid gait: {cycle.reason} — {cycle.detail}")
    cmp = compare_right_shank(cycle, kin["right"], toe_offs)
    say("searching the measurement's 95 % ellipsoid for the most periodic valid cycle")
    ref = refine(subject, est)
    ref_cmp = None if ref.cycle is None else compare_right_shank(ref.cycle, kin["right"], toe_offs)
    if ref.cycle is None:
        warnings.append(f"no valid cycle among {ref.n_candidates} initial conditions consistent with the measurement")
    return RunResult(path, subject, rec, events, kin, est, cycle, cmp, ref, ref_cmp, warnings)


def format_text(res: RunResult) -> str:
    ic = res.initial_conditions
    lines = [f"{res.path}: {res.subject.sex}, {res.subject.stature_m:.2f} m, {res.subject.mass_kg:.0f} kg",
             f"events: {len(res.events.events)} ({sum(e.valid for e in res.events.events)} valid)",
             f"initial conditions at right toe-off (mean ± SD over {ic.n_strides} strides):"]
    for name, m, s, src in zip(IC_NAMES, ic.mean, ic.sd, ic.source):
        unit = "deg/s" if name.startswith("d") else "deg"
        lines.append(f"  {name:9s} {m:8.1f} ± {s:5.1f} {unit:5s} ({src})")
    c = res.cycle.summary()
    if c["valid"]:
        lines.append(f"predicted cycle: speed {c['speed_m_s']:.2f} m/s, step {c['step_length_m']:.2f} m, "
                     f"swing {c['swing_time_s']:.2f} s, stance {c['stance_time_s']:.2f} s, E {c['global_error']:.1f}")
    else:
        lines.append(f"predicted cycle: invalid — {c['reason']}: {c['detail']}")
    if res.comparison is not None:
        lines.append(f"right shank angular velocity, predicted vs measured (mean of {res.comparison.n_strides} strides): "
                     f"RMS {res.comparison.rms_deg_s:.0f} deg/s")
    ref = res.refinement
    if ref is not None and ref.cycle is not None:
        r = ref.cycle.summary()
        lines.append(f"most periodic valid cycle within the measurement's 95 % ellipsoid ({ref.n_valid} of {ref.n_candidates} "
                     f"candidates walk; {ref.mahalanobis:.1f} SD from the estimate):")
        lines.append("  ic " + ", ".join(f"{n} {v:.1f}" for n, v in zip(IC_NAMES, ref.ic.as_array())))
        lines.append(f"  speed {r['speed_m_s']:.2f} m/s, step {r['step_length_m']:.2f} m, swing {r['swing_time_s']:.2f} s, "
                     f"stance {r['stance_time_s']:.2f} s, E {r['global_error']:.1f}")
        if res.refined_comparison is not None:
            lines.append(f"  right shank angular velocity vs measured: RMS {res.refined_comparison.rms_deg_s:.0f} deg/s")
    lines += [f"warning: {w}" for w in res.warnings]
    return "\n".join(lines) + "\n"


def shown_cycle(res: RunResult) -> GaitCycle:
    """The cycle to draw: the measured initial conditions' if it walks, else the refined one."""
    if res.cycle.valid or res.refinement is None or res.refinement.cycle is None:
        return res.cycle
    return res.refinement.cycle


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

