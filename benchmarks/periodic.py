"""The periodic-gait solver on issue 9's cases: evaluations, seconds and results per case, and the
periodic cycle's right-leg angles against Winter (docs/validation.md, "Periodic gait").

    python benchmarks/periodic.py [--cases male,female,speed1.0,speed1.3] [--free NAMES]
                                  [--params default|RUN.json] [--figure docs/figures/periodic_vs_winter.png]
                                  [--breakdown] [--sensitivity]

--free replaces the free parameters of the cases without a target speed (default: each case's
own, see CASES); the speed cases free `model.periodic.DEFAULT_SPEED_FREE`. --params RUN.json
takes a parameter set written by benchmarks/calibrate_gait.py (its "params" values).

Per case: converged / reason, iterations, cycles simulated, seconds, the readable path's residuals
max |ε_θ|, max |ε_θ̇| and E (Eq. 17), the Floquet multipliers' moduli, the speed, five strides
repeated from the answer (largest angle deviation per stride), then against Winter
(../shared/data/winter_normative): hip / knee / ankle RMS, the stance knee's peak and its timing,
the swing knee's peak, and the swing shank's rate 25 ms before heel strike against its swing peak.
--breakdown: per case, each joint's error against Winter split into offset and shape and by
Winter's phases (`PHASE_BANDS`); --sensitivity: for the male case, the Winter RMS change on the
re-solved periodic cycle per unit (calibrate_gait.SCALE) of each calibrated parameter, and per
+1° / +10 °/s of each initial condition on one open cycle.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from model import Subject  # noqa: E402
from model.periodic import find_periodic_gait, repeat_strides  # noqa: E402
from pipeline.winter import compare_with_winter, plot_comparison  # noqa: E402

WINTER = REPO.parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"
# case: (subject, target speed, free parameters solved for unless --free is given; () with a
# target speed = model.periodic.DEFAULT_SPEED_FREE). With the heel rocker of the default set the
# six initial conditions alone close the cycle (docs/validation.md "Periodic gait"): no free parameter.
CASES = {
    "male": (Subject("male", 1.70, 88.0), None, ()),
    "female": (Subject("female", 1.62, 60.0), None, ()),
    "speed1.0": (Subject("male", 1.70, 88.0), 1.0, ()),
    "speed1.3": (Subject("male", 1.70, 88.0), 1.3, ()),
}


def landmarks(cycle) -> dict:
    """Right-leg landmarks from right heel strike: stance knee peak (0–30 % of the cycle) and its
    timing, swing knee peak, and the right shank's rate (θ̇21 − θ̇22, its absolute inclination) 25 ms
    before right heel strike against its peak |rate| in that swing."""
    t = cycle.t
    T = cycle.cycle_time_s
    hs = next(e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == "right")
    keep = np.r_[True, np.diff(t) > 0]
    tt, th, dth, ph = t[keep], cycle.theta[keep], cycle.dtheta[keep], cycle.phase[keep]
    pct = ((tt - hs) % T) / T * 100.0
    knee = th[:, 4]
    st = pct <= 30.0
    i = int(np.argmax(np.where(st, knee, -np.inf)))
    sw = np.array([p.endswith("right swing") for p in ph])
    shank = dth[:, 3] - dth[:, 4]
    swing_peak = float(np.max(np.abs(shank[sw]))) if sw.any() else math.nan
    m = sw & (tt < hs)
    before = float(np.interp(hs - 0.025, tt[m], shank[m])) if m.sum() > 1 else math.nan
    return {"stance_knee_peak_deg": float(knee[i]), "stance_knee_peak_pct": float(pct[i]),
            "swing_knee_peak_deg": float(np.max(knee[sw])) if sw.any() else math.nan,
            "shank_rate_25ms_before_hs_deg_s": before, "shank_swing_peak_deg_s": swing_peak,
            "shank_ratio": abs(before) / swing_peak if swing_peak else math.nan}


# Winter's phases of the gait cycle (% from right heel strike), for the error breakdown.
PHASE_BANDS = ((0, 12, "loading response"), (12, 50, "mid/terminal stance"), (50, 62, "pre-swing"),
               (62, 75, "initial swing"), (75, 87, "mid swing"), (87, 100, "terminal swing"))


def phase_breakdown(cmp) -> dict:
    """Where each joint's RMS against Winter comes from: per joint its mean offset and the RMS
    left after removing it (shape), and per phase of `PHASE_BANDS` the mean error, the RMS and the
    share of the joint's sum of squared errors."""
    out = {}
    for j, name in enumerate(("hip", "knee", "ankle")):
        e = cmp.predicted_deg[:, j] - cmp.winter_deg[:, j]
        rows = []
        for a, b, band in PHASE_BANDS:
            m = (cmp.pct >= a) & (cmp.pct < b)
            rows.append({"phase": band, "pct": (a, b), "mean_deg": float(e[m].mean()),
                         "rms_deg": float(np.sqrt(np.mean(e[m] ** 2))),
                         "share": float(np.sum(e[m] ** 2) / np.sum(e ** 2))})
        out[name] = {"rms_deg": float(np.sqrt(np.mean(e ** 2))), "offset_deg": float(e.mean()),
                     "shape_deg": float(e.std()), "phases": rows}
    return out


def print_breakdown(cmp) -> None:
    for name, d in phase_breakdown(cmp).items():
        print(f"    {name}: RMS {d['rms_deg']:.1f} = offset {d['offset_deg']:+.1f} and shape {d['shape_deg']:.1f} deg; "
              + "; ".join(f"{r['phase']} {r['mean_deg']:+.0f}/{r['rms_deg']:.0f} ({100 * r['share']:.0f} %)"
                          for r in d["phases"]))


def sensitivity(subject, params, seed_ic) -> None:
    """Winter RMS per joint on the periodic cycle when each calibrated parameter (and each initial
    condition, the cycle then not periodic) moves by one unit of benchmarks/calibrate_gait.py's
    SCALE, re-solving the fixed point from `seed_ic` (deg per unit)."""
    from calibrate_gait import KEYS, SCALE, params_from, values_of
    from model import InitialConditions, simulate_cycle
    base = compare_with_winter(find_periodic_gait(subject, params=params, seed_ic=seed_ic).cycle, WINTER).rms_deg
    v0 = values_of(params)
    print("  d(RMS hip, knee, ankle) on the periodic cycle per unit of SCALE (unit in brackets):")
    for k in KEYS:
        v = dict(v0)
        v[k] = v[k] + SCALE[k]
        res = find_periodic_gait(subject, params=params_from(v), seed_ic=seed_ic)
        if not res.converged:
            print(f"    {k} [{SCALE[k]:g}]: no fixed point ({res.reason[:60]})")
            continue
        rms = compare_with_winter(res.cycle, WINTER).rms_deg
        print(f"    {k} [{SCALE[k]:g}]: " + ", ".join(f"{rms[j] - base[j]:+.2f}" for j in ("hip", "knee", "ankle"))
              + f"; speed {res.cycle.speed_m_s:.3f} m/s")
    print("  ... per +1 deg (or +10 deg/s) of an initial condition, one open cycle (not periodic):")
    x0 = getattr(seed_ic, "as_array8", seed_ic.as_array)()
    for i, name in enumerate(("theta11", "theta21", "theta22", "dtheta11", "dtheta21", "dtheta22")):
        x = x0.copy()
        x[i] += 1.0 if i < 3 else 10.0
        cyc = simulate_cycle(subject, InitialConditions.from_array(x), params)
        if not cyc.valid:
            print(f"    {name}: invalid ({cyc.reason})")
            continue
        rms = compare_with_winter(cyc, WINTER).rms_deg
        print(f"    {name}: " + ", ".join(f"{rms[j] - base[j]:+.2f}" for j in ("hip", "knee", "ankle"))
              + f"; E {cyc.global_error(0.1):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--free", default=None, help="comma-separated FREE_PARAMETERS names for the cases without a target "
                                               "speed ('' for none; default: each case's own set)")
    ap.add_argument("--params", default="default", help="default, or a benchmarks/calibrate_gait.py JSON")
    ap.add_argument("--override", default="", help="MuscleParams scalar fields, e.g. heel_strike_contact_s=0.01,swing_ankle_early_return=1")
    ap.add_argument("--figure", default=str(REPO / "docs" / "figures" / "periodic_vs_winter.png"))
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--breakdown", action="store_true", help="per case: Winter's error by phase, offset and shape")
    ap.add_argument("--sensitivity", action="store_true",
                    help="male case: the Winter RMS per unit of each calibrated parameter and initial condition")
    args = ap.parse_args()
    free_all = None if args.free is None else tuple(n for n in args.free.split(",") if n)
    params = None
    if args.params != "default":
        import dataclasses
        import json
        from calibrate_gait import params_from
        run = json.load(open(args.params))
        params = params_from(run["params"])
        print(f"parameters: {args.params} {run['params']}")
    if args.override:
        import dataclasses
        from model import MuscleParams
        base = params or MuscleParams()
        extra = {}
        for item in args.override.split(","):
            k, v = item.split("=")
            cur = getattr(base, k)
            extra[k] = (None if v == "None" else bool(float(v)) if isinstance(cur, bool)
                        else float(v) if cur is None else type(cur)(float(v)))
        params = dataclasses.replace(base, **extra)
        print(f"overrides: {extra}")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    for name in args.cases.split(","):
        subject, speed, free = CASES[name]
        if free_all is not None and not speed:
            free = free_all
        t0 = time.perf_counter()
        res = find_periodic_gait(subject, params=params, free=() if speed else free, target_speed_m_s=speed,
                                 progress=None if args.quiet else (lambda s: print("   ", s, file=sys.stderr)))
        wall = time.perf_counter() - t0
        s = res.summary()
        print(f"\n== {name}: {subject.sex} {subject.stature_m} m {subject.mass_kg} kg"
              + (f", target {speed} m/s" if speed else ""))
        print(f"  converged {res.converged}: {res.reason}")
        print(f"  {res.iterations} iterations, {res.evaluations} cycles simulated, {wall:.1f} s")
        print("  ic: " + ", ".join(f"{k} {v:.3f}" for k, v in s["ic"].items()))
        if res.free:
            print("  free: " + ", ".join(f"{k} {v:.4g}" for k, v in res.free.items()))
        print(f"  readable path: max |eps_theta| {res.residual_theta_deg:.3g} deg, max |eps_dtheta| "
              f"{res.residual_dtheta_deg_s:.3g} deg/s, E {res.E:.4g}; speed {s['speed_m_s']} m/s")
        print("  signed residuals: " + ", ".join(f"{k} {v:+.3g}" for k, v in s["residual_components"].items()))
        print(f"  Floquet |lambda|: {s['floquet_multipliers']} ({'stable' if res.stable else 'unstable'}); "
              f"cond(J) {res.jacobian_condition:.3g}")
        if res.cycle is None or not res.cycle.valid:
            continue
        c = res.cycle.summary()
        print(f"  cycle: {c['cycle_time_s']} s, swing {c['swing_time_s']} s, step {c['step_length_m']} m")
        _, dev = repeat_strides(subject, res.ic, res.params, n=5)
        print(f"  five strides from the answer: largest angle deviation per stride {np.round(dev, 4).tolist()} deg")
        if WINTER.is_file():
            cmp = compare_with_winter(res.cycle, WINTER)
            lm = landmarks(res.cycle)
            print("  vs Winter: RMS " + ", ".join(f"{k} {v:.1f}" for k, v in cmp.rms_deg.items()) + " deg; "
                  f"stance knee peak {lm['stance_knee_peak_deg']:.1f} deg at {lm['stance_knee_peak_pct']:.0f} %; "
                  f"swing knee peak {lm['swing_knee_peak_deg']:.1f} deg; shank 25 ms before HS "
                  f"{lm['shank_rate_25ms_before_hs_deg_s']:.0f} of peak {lm['shank_swing_peak_deg_s']:.0f} deg/s "
                  f"(ratio {lm['shank_ratio']:.2f})")
            if args.breakdown:
                print_breakdown(cmp)
            if name == "male" and args.sensitivity:
                sensitivity(subject, res.params, res.ic)
            if name == "male" and args.figure:
                plot_comparison(cmp, args.figure, title=f"periodic PPCLMP gait ({args.params} set"
                                + (f", free {', '.join(f'{k} {v:.2f}' for k, v in res.free.items())}" if res.free else "")
                                + "), male 1.70 m 88 kg"
                                + ("" if res.converged else " — NOT converged"))
                print(f"  wrote {args.figure}")
        else:
            print(f"  (Winter data not found at {WINTER})")


if __name__ == "__main__":
    main()
