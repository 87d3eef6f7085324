"""Random search over the lumped parameters for physiological walking (docs/equations.md §7).

For each random parameter set: the fast engine runs N random initial conditions from Table 1's
valid ranges; the cycles inside the paper's gait ranges (speed, step, swing, stance) are re-run on
the reference path to measure the two physiological criteria the fast engine does not report: the
peak shank angular velocity (Winter ≈ 350 °/s) and the swing thigh's rate at heel strike (Winter
≈ −6 °/s). Prints one JSON line per set, then the best few.

    python benchmarks/param_search.py [--sets 500] [--ics 400] [--seed 3]
"""
from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from model import InitialConditions, MuscleParams, Subject, simulate_cycle
from model.batch import simulate_batch

RANGES = dict(k13=(1.8, 3.5), r13=(18, 32), k23=(0.1, 2.0), r23=(30, 90), k12=(1.5, 3.5), r12=(-8, 6),
              k22=(0.0, 1.5), r22=(10, 80), c1=(0.02, 0.08), c2=(0.02, 0.08), hz=(2, 8), po=(0.3, 1.5), end=(-30, -5))


def build(d: dict) -> MuscleParams:
    p = MuscleParams()
    for s in (1, 2):
        p = (p.with_stiffness(s, 1, 3, d["k13"], d["r13"]).with_stiffness(s, 2, 3, d["k23"], d["r23"])
             .with_stiffness(s, 1, 2, d["k12"], d["r12"]).with_stiffness(s, 2, 2, d["k22"], d["r22"]))
    return dataclasses.replace(p, damping_nms_per_deg={"11": d["c1"], "21": d["c1"], "12": d["c2"], "22": d["c2"]},
                               swing_ankle_hz=d["hz"], push_off_nm_per_kg={"1": d["po"], "2": d["po"]},
                               push_off_end_deg=d["end"], swing_knee_stop=d["stop"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", type=int, default=500)
    ap.add_argument("--ics", type=int, default=400)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    rng0 = np.random.default_rng(args.seed)
    n = args.ics
    ics = np.column_stack([rng0.uniform(5, 30, n), rng0.uniform(-10, -5, n), rng0.uniform(25, 45, n),
                           rng0.uniform(-200, -100, n), rng0.uniform(75, 175, n), rng0.uniform(125, 275, n)])
    subject = Subject("male", 1.70, 88.0)
    found = []
    for it in range(args.sets):
        rng = np.random.default_rng(args.seed * 100_000 + it)
        d = {k: float(rng.uniform(*r)) for k, r in RANGES.items()}
        d["stop"] = "lock" if rng.random() < 0.7 else "one_sided"
        p = build(d)
        r = simulate_batch(np.full(n, "male"), np.full(n, 1.70), np.full(n, 88.0), ics, params=p)
        ok = (r.valid & (r.speed_m_s >= 0.87) & (r.speed_m_s <= 1.15) & (r.step_length_m >= 0.35) & (r.step_length_m <= 0.76)
              & (r.swing_time_s >= 0.10) & (r.swing_time_s <= 0.56) & (r.stance_time_s >= 0.21) & (r.stance_time_s <= 1.1))
        res = []
        for k in np.flatnonzero(ok)[:12]:
            c = simulate_cycle(subject, InitialConditions(*ics[k]), p)
            if c.valid:
                shank = float(np.abs(c.dtheta[:, [0, 3]] - c.dtheta[:, [1, 4]]).max())
                i = int(np.searchsorted(c.t, c.swing_time_s)) - 1
                res.append({"ic": [round(v, 2) for v in ics[k]], "shank_peak_deg_s": round(shank), "thigh_at_hs_deg_s": round(float(c.dtheta[i, 3]))})
        row = {"set": it, "valid": int(r.valid.sum()), "in_ranges": int(ok.sum()), "params": d, "cycles": res}
        print(json.dumps(row), flush=True)
        found += [(c["shank_peak_deg_s"], c["thigh_at_hs_deg_s"], it) for c in res]
    print("best by shank peak (deg/s, thigh at HS deg/s, set):", sorted(found)[:8])


if __name__ == "__main__":
    main()
