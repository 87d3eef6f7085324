"""Grid search of the yielding stance knee's three constants (docs/equations.md §3, §7) on the fast
engine, the other defaults held: which (k, θ_rest, d) give the default cycle (male 1.70 m 88 kg,
`WALKING_IC_DEG`; and the female 1.62 m 60 kg) issue 9's stance-knee peak (10–25° at 10–20 % of the
cycle) while keeping the double-stance targets it already meets (each double stance 8–15 %, toe-off
knee 30–45°, ankle −5…−20°, toe force ≥ 0).

    python benchmarks/tune_stance_knee.py [--k 4,6,8,...] [--rest 0,5,...] [--d 0,0.1,...]
                                          [--t12 0,10,...] [--dt12 0,...] [--top 15]

(--t12, --dt12: the front knee's state at t0, `model.params.WALKING_KNEE_IC_DEG`.)

Prints the candidates that meet every target on both subjects, best (Winter-like peak of 17.5° at
15 %) first; the reference path (`simulate_cycle`) re-checks the best one.
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import replace

import numpy as np

from model import InitialConditions, MuscleParams, Subject, simulate_cycle
from model.engine import simulate_lanes
from model.params import WALKING_IC_DEG, WALKING_KNEE_IC_DEG

SUBJECTS = ((True, 1.70, 88.0), (False, 1.62, 60.0))
DT = 0.002


def floats(text):
    return [float(v) for v in text.split(",")]


def stance_knee_peak(t_hs, cycle, theta_right_knee, t):
    """(peak deg, % of the cycle after right heel strike) of the right knee within 30 % of the cycle."""
    m = (t >= t_hs) & (t <= t_hs + 0.3 * cycle) & np.isfinite(theta_right_knee)
    if not m.any():
        return math.nan, math.nan
    i = int(np.argmax(theta_right_knee[m]))
    return float(theta_right_knee[m][i]), 100.0 * (float(t[m][i]) - t_hs) / cycle


def evaluate(sets, knee_ics):
    """Per set and subject: (ok, peak, peak %, ds %, to knee, to ankle, toe force, reason); knee_ics
    (n, 2): each set's front knee θ12, θ̇12 at t0."""
    rows = []
    for male, st, ma in SUBJECTS:
        n = len(sets)
        ic = np.hstack([np.tile(WALKING_IC_DEG, (n, 1)), np.asarray(knee_ics, float)])
        r = simulate_lanes(np.full(n, male), st, ma, ic, sets, sample_dt_s=DT, params_index=np.arange(n))
        res = []
        for k in range(n):
            if not r.valid[k]:
                res.append((False, math.nan, math.nan, None, None, None, math.nan, r.reason_names()[k]))
                continue
            pk, pct = stance_knee_peak(r.t_hs_right[k], r.cycle_time_s[k], r.sample_theta_deg[k, :, 4], r.sample_t_s)
            ds, kn, an, tf = r.double_stance_pct[k], r.toe_off_knee_deg[k], r.toe_off_ankle_deg[k], r.toe_force_min_n[k]
            ok = (10 <= pk <= 25 and 10 <= pct <= 20 and np.all((ds >= 8) & (ds <= 15)) and np.all((kn >= 30) & (kn <= 45))
                  and np.all((an >= -20) & (an <= -5)) and tf >= 0)
            res.append((ok, pk, pct, ds, kn, an, tf, None))
        rows.append(res)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--k", type=floats, default=floats("2,4,6,8,10,12,15,20"), help="stiffness (Nm/deg)")
    ap.add_argument("--rest", type=floats, default=floats("0,5,10,15,20,25,30"), help="rest angle (deg)")
    ap.add_argument("--d", type=floats, default=floats("0,0.05,0.1,0.2,0.3"), help="damping (Nm s/deg)")
    ap.add_argument("--t12", type=floats, default=[WALKING_KNEE_IC_DEG[0]], help="front knee at t0 (deg)")
    ap.add_argument("--dt12", type=floats, default=[WALKING_KNEE_IC_DEG[1]], help="its rate (deg/s)")
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args(argv)
    base = MuscleParams()
    grid = list(itertools.product(a.k, a.rest, a.d, a.t12, a.dt12))
    sets = [replace(base, stance_knee_stiffness_nm_per_deg=k, stance_knee_rest_deg=r, stance_knee_damping_nms_per_deg=d)
            for k, r, d, _, _ in grid]
    t0 = time.perf_counter()
    print(f"{len(grid)} sets x {len(SUBJECTS)} subjects ...", file=sys.stderr)
    male, female = evaluate(sets, [g[3:] for g in grid])
    print(f"  {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    good = []
    for g, rm, rf in zip(grid, male, female):
        score = abs(rm[1] - 17.5) / 7.5 + abs(rm[2] - 15) / 5 if np.isfinite(rm[1]) else math.inf
        good.append((not (rm[0] and rf[0]), score, g, rm, rf))
    good.sort(key=lambda v: (v[0], v[1]))
    print("k Nm/deg  rest deg  d Nm s/deg  θ12  θ̇12 | male: ok peak deg @ % ; DS % ; TO knee ; TO ankle ; toe N | female ok peak @ %")
    for bad, score, g, rm, rf in good[:a.top]:
        def fmt(r):
            if r[3] is None:
                return f"invalid ({r[7]})"
            return (f"{'OK ' if r[0] else 'no '} {r[1]:5.1f} @ {r[2]:4.1f} ; {r[3][0]:4.1f} {r[3][1]:4.1f} ; "
                    f"{r[4][0]:4.1f} {r[4][1]:4.1f} ; {r[5][0]:5.1f} {r[5][1]:5.1f} ; {r[6]:5.0f}")
        print(f"{g[0]:6.1f} {g[1]:8.1f} {g[2]:8.2f} {g[3]:5.1f} {g[4]:5.0f} | {fmt(rm)} | {fmt(rf)}")
    bad, score, g, rm, rf = good[0]
    if not bad:
        p = replace(base, stance_knee_stiffness_nm_per_deg=g[0], stance_knee_rest_deg=g[1], stance_knee_damping_nms_per_deg=g[2])
        c = simulate_cycle(Subject("male", 1.70, 88.0), InitialConditions(*WALKING_IC_DEG, *g[3:]), p)
        hs = [e.t_s for e in c.events if e.name == "heel_strike" and e.side == "right"][0]
        pk, pct = stance_knee_peak(hs, c.cycle_time_s, c.theta[:, 4], c.t)
        print(f"reference path, best set: valid {c.valid}, stance knee peak {pk:.1f} deg at {pct:.1f} %, "
              f"DS {np.round(c.double_stance_pct, 1)} %, TO knee {np.round(c.toe_off_knee_deg, 1)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
