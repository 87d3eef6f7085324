"""Calibrate push-off, the double-stance springs, the swing springs and the terminal-swing knee brake
jointly, so that the default cycle has a physiological double stance (issue 9, docs/equations.md §7).

The default cycle (male 1.70 m 88 kg, `model.WALKING_IC_DEG`, what `ppclmp simulate` runs) and the
same initial conditions for a 1.62 m 60 kg female are simulated on the fast engine; a (1, 24)
evolution strategy minimises a sum of hinge penalties, each zero inside its target range:

* each double stance 9–13 % of the cycle (issue 9: 8–15 %; Winter ≈ 10–12 %), which here is also
  the other foot's toe-off after heel strike (issue 9: 8–14 %);
* trailing knee 33–42° and ankle −18° to −7° at each toe-off (issue 9: 30–45°, −5° to −20°;
  Winter 38.7°, −13°); these targets weigh 5× the others;
* right toe-off 58–66 % of the cycle after right heel strike (Winter ≈ 60 %); each swing
  0.36–0.48 s and the cycle 0.95–1.25 s (Winter: 0.46 s of 1.14 s);
* trailing-toe normal force ≥ 50 N at the engine's accepted double-stance steps;
* swing shank peak ≤ 420 °/s, knee < 10° at heel strike, the swing thigh still moving forward at
  heel strike, step length 0.45–0.74 m and speed 0.9–1.12 m/s (inside the paper's ranges), and E (Eq. 17)
  weakly (the periodic solver needs a gait near closing);
* from the engine's sampled trajectory: the right leg's RMS against Winter (hip ≤ 5°, knee and
  ankle ≤ 8°; weighted 1/6 per degree), the swing knee peak 55–70°, and the swing shank's rate 25 ms before heel strike
  under 0.45 of its swing peak (the terminal-swing brake).

Then the readable path (`simulate_cycle`) reports every number of the best set, including Winter's
RMS, the swing knee peak and the swing shank rate 25 ms before heel strike against its swing peak
(the terminal-swing brake's target: under one half; Dorschky stride: one third).

    python benchmarks/calibrate_gait.py [--seconds 240] [--seed 9] [--explore 0] [--start RUN.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from model import WALKING_IC_DEG, InitialConditions, MuscleParams, Subject, simulate_cycle
from model.engine import simulate_lanes

BOUNDS = {
    "r32": (0.5, 2.5), "knee_frac": (0.0, 1.0), "push_end": (-20.0, -5.0),
    "k12": (0.0, 4.0), "r12": (-20.0, 30.0), "k22": (0.0, 2.0), "r22": (0.0, 80.0),
    "k13": (1.0, 5.0), "r13": (5.0, 40.0), "c1": (0.0, 0.12), "k23": (0.0, 0.6), "r23": (0.0, 80.0), "c2": (0.0, 0.05),
    "brake_deg": (0.0, 35.0), "brake_k": (0.0, 3.0), "brake_d": (0.0, 0.15),
}
SUBJECTS = ((True, 1.70, 88.0, 1.0), (False, 1.62, 60.0, 0.5))  # male (the default cycle), female; weights
WINTER = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"


def values_of(p: MuscleParams) -> dict:
    k, r, d = p.stiffness_nm_per_deg, p.rest_deg, p.damping_nms_per_deg
    return {"r32": p.push_off_nm_per_kg["2"], "knee_frac": p.push_off_knee_fraction, "push_end": p.push_off_end_deg,
            "k12": k["212"], "r12": r["212"], "k22": k["222"], "r22": r["222"],
            "k13": k["213"], "r13": r["213"], "c1": d["21"], "k23": k["223"], "r23": r["223"], "c2": d["22"],
            "brake_deg": p.swing_knee_brake_deg, "brake_k": p.swing_knee_brake_nm_per_deg,
            "brake_d": p.swing_knee_brake_nms_per_deg}


def params_from(v: dict) -> MuscleParams:
    p = MuscleParams()
    for side in (1, 2):
        p = (p.with_stiffness(side, 1, 2, v["k12"], v["r12"]).with_stiffness(side, 2, 2, v["k22"], v["r22"])
             .with_stiffness(side, 1, 3, v["k13"], v["r13"]).with_stiffness(side, 2, 3, v["k23"], v["r23"]))
    damping = {**p.damping_nms_per_deg, "11": v["c1"], "21": v["c1"], "12": v["c2"], "22": v["c2"]}
    return dataclasses.replace(
        p, damping_nms_per_deg=damping, push_off_nm_per_kg={"1": v["r32"], "2": v["r32"]},
        push_off_knee_fraction=v["knee_frac"], push_off_end_deg=v["push_end"], swing_knee_brake_deg=v["brake_deg"],
        swing_knee_brake_nm_per_deg=v["brake_k"], swing_knee_brake_nms_per_deg=v["brake_d"])


def hinge(x, lo, hi, scale):
    return float(np.sum(np.maximum(lo - x, 0) + np.maximum(x - hi, 0)) / scale)


def _winter():
    import csv
    rows = list(csv.DictReader(open(WINTER)))
    pct = np.array([float(r["gait_cycle_pct"]) for r in rows])
    return pct, np.array([[float(r[c]) for c in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")]
                          for r in rows])


WINTER_PCT, WINTER_DEG = _winter() if WINTER.exists() else (None, None)
SAMPLE_DT_S = 0.005


def _trajectory_measures(r, k):
    """Winter RMS (right hip, knee, ankle; cycle re-based to right heel strike), the swing knee
    peak and the right swing shank's rate 25 ms before heel strike over its peak, from the engine's
    sampled trajectory of lane k."""
    n = int(r.n_samples[k])
    t = r.sample_t_s[:n]
    th, dth = r.sample_theta_deg[k, :n], r.sample_dtheta_deg_s[k, :n]
    T, t_hs = r.cycle_time_s[k], r.t_hs_right[k]
    right_swing = t <= t_hs
    left_swing = (t >= r.t_to_left[k]) & (t <= r.t_hs_left[k])
    knee_peak = max(th[right_swing, 4].max(), th[left_swing, 1].max() if left_swing.any() else 0.0)
    shank = dth[right_swing, 3] - dth[right_swing, 4]
    ratio = abs(np.interp(t_hs - 0.025, t[right_swing], shank)) / np.abs(shank).max()
    rms = np.full(3, np.nan)
    if WINTER_PCT is not None:
        ph = ((t - t_hs) % T) / T * 100.0
        o = np.argsort(ph)
        pred = np.column_stack([np.interp(WINTER_PCT, ph[o], th[o, 3 + j], period=100.0) for j in range(3)])
        rms = np.sqrt(np.mean((pred - WINTER_DEG) ** 2, axis=0))
    return rms, knee_peak, ratio


def penalties(cands: list) -> np.ndarray:
    """The penalty of each candidate parameter set (one engine call for all candidates × subjects)."""
    plist = [params_from(v) for v in cands]
    male = np.tile([s[0] for s in SUBJECTS], len(cands))
    st = np.tile([s[1] for s in SUBJECTS], len(cands))
    ma = np.tile([s[2] for s in SUBJECTS], len(cands))
    idx = np.repeat(np.arange(len(cands)), len(SUBJECTS))
    r = simulate_lanes(male, st, ma, np.tile(WALKING_IC_DEG, (len(idx), 1)), plist, params_index=idx,
                       t_max_s=2.5, sample_dt_s=SAMPLE_DT_S)
    total = np.zeros(len(cands))
    for k in range(len(idx)):
        weight = SUBJECTS[k % len(SUBJECTS)][3]
        if not r.valid[k]:
            reached = np.isfinite([r.t_hs_right[k], r.t_to_left[k], r.t_hs_left[k]]).sum()
            total[idx[k]] += weight * (300.0 - 50.0 * reached)
            continue
        ds = r.double_stance_pct[k]
        # the hard targets, weighted 5x
        pen = 5 * hinge(ds, 9.0, 13.0, 1.0) + 0.05 * float(np.sum(np.abs(ds - 11.5)))
        pen += 5 * (hinge(r.toe_off_knee_deg[k], 33.0, 42.0, 2.0) + hinge(r.toe_off_ankle_deg[k], -18.0, -7.0, 2.0))
        pen += hinge(100 * r.stance_time_s[k] / r.cycle_time_s[k], 58.0, 66.0, 2.0)
        swings = np.array([r.t_hs_right[k], r.t_hs_left[k] - r.t_to_left[k]])
        pen += hinge(swings, 0.36, 0.48, 0.02) + hinge(r.cycle_time_s[k], 0.95, 1.25, 0.03)
        f = r.toe_force_min_n[k]
        pen += hinge(f if np.isfinite(f) else 0.0, 50.0, np.inf, 50.0)
        pen += hinge(r.swing_shank_peak_deg_s[k], 0.0, 420.0, 20.0) + hinge(r.knee_at_hs_deg[k], -1.0, 10.0, 2.0)
        pen += hinge(r.speed_m_s[k], 0.9, 1.12, 0.02) + 0.02 * float(r.global_error()[k])
        pen += 2 * hinge(r.step_length_m[k], 0.45, 0.74, 0.02) + hinge(r.thigh_rate_at_hs_deg_s[k], 0.0, np.inf, 10.0)
        rms, knee_peak, ratio = _trajectory_measures(r, k)
        pen += hinge(rms, -np.inf, np.array([5.0, 8.0, 8.0]), 6.0) + hinge(knee_peak, 55.0, 70.0, 3.0)
        pen += hinge(ratio, 0.0, 0.45, 0.05)
        total[idx[k]] += weight * pen
    return total


def penalty(params_values: dict) -> float:
    return float(penalties([params_values])[0])


def readable_report(params: MuscleParams) -> dict:
    """Every number of the default cycle on the reference path, and Winter's RMS."""
    cyc = simulate_cycle(Subject("male", 1.70, 88.0), InitialConditions.from_array(np.array(WALKING_IC_DEG)), params)
    s = cyc.summary()
    out = {k: s.get(k) for k in ("valid", "reason", "speed_m_s", "cycle_time_s", "double_stance_pct",
                                 "contralateral_toe_off_pct", "toe_off_pct", "toe_off_knee_deg", "toe_off_ankle_deg",
                                 "toe_force_min_n", "swing_shank_peak_deg_s", "swing_knee_peak_deg",
                                 "terminal_swing_shank_ratio", "global_error")}
    if cyc.valid and WINTER.exists():
        from pipeline.winter import compare_with_winter  # benchmarks may use the pipeline
        cmp = compare_with_winter(cyc, WINTER)
        out["winter_rms_deg"] = {k: round(float(v), 2) for k, v in cmp.rms_deg.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=240.0)
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--start", default=None, metavar="JSON",
                    help="start from the params of an earlier run's JSON output (default: the current default set)")
    ap.add_argument("--explore", type=int, default=0, help="first evaluate this many uniform random sets")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    keys = list(BOUNDS)
    lo, hi = np.array([BOUNDS[k][0] for k in keys]), np.array([BOUNDS[k][1] for k in keys])
    start = values_of(MuscleParams()) if args.start is None else json.load(open(args.start))["params"]
    x = np.clip(np.array([float(start[k]) for k in keys]), lo, hi)
    best = penalty(dict(zip(keys, x)))
    print(f"start penalty {best:.3f}", file=sys.stderr)
    for _ in range(args.explore // 256):  # global: uniform draws inside the bounds
        cands = lo + (hi - lo) * rng.random((256, len(keys)))
        scores = penalties([dict(zip(keys, c)) for c in cands])
        i = int(np.argmin(scores))
        if scores[i] < best:
            x, best = cands[i], float(scores[i])
        print(f"\rexplore: best penalty {best:.4f}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    sigma = 0.05 * (hi - lo)
    t0, it = time.time(), 0
    while time.time() - t0 < args.seconds and best > 0.0:
        it += 1
        cands = [np.clip(x + sigma * rng.standard_normal(len(x)), lo, hi) for _ in range(32)]
        scores = penalties([dict(zip(keys, c)) for c in cands])
        i = int(np.argmin(scores))
        if scores[i] < best:
            x, best, sigma = cands[i], float(scores[i]), sigma * 1.15
        else:
            sigma = sigma * 0.92
        sigma = np.clip(sigma, 0.002 * (hi - lo), 0.2 * (hi - lo))
        print(f"\r{time.time() - t0:5.0f} s  iteration {it}: penalty {best:.4f}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    values = {k: round(float(v), 4) for k, v in zip(keys, x)}
    params = params_from(values)
    print(json.dumps({"penalty": round(penalty(values), 4), "params": values, "default_cycle": readable_report(params)},
                     indent=1))


if __name__ == "__main__":
    main()
