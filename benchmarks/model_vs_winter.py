"""Figure and RMS of one predicted cycle's right hip, knee and ankle beside Winter's normative curves.

    python benchmarks/model_vs_winter.py [--ic 30,-10,40,-125,125,275] [--out docs/figures/cycle_vs_winter.png]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from model import InitialConditions, Subject, simulate_cycle
from pipeline.winter import compare_with_winter, plot_comparison

REPO = Path(__file__).resolve().parents[1]
WINTER = REPO.parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ic", default="30,-10,40,-125,125,275")
    ap.add_argument("--out", default=str(REPO / "docs" / "figures" / "cycle_vs_winter.png"))
    args = ap.parse_args()
    ic = InitialConditions.from_array([float(v) for v in args.ic.split(",")])
    cyc = simulate_cycle(Subject("male", 1.70, 88.0), ic)
    if not cyc.valid:
        raise SystemExit(f"invalid cycle: {cyc.reason}: {cyc.detail}")
    cmp = compare_with_winter(cyc, WINTER)
    plot_comparison(cmp, args.out, title=f"PPCLMP (default set), male 1.70 m 88 kg, IC {args.ic}")
    shank = np.abs(cyc.dtheta[:, 3] - cyc.dtheta[:, 4]).max()
    i_hs = int(np.searchsorted(cyc.t, cyc.swing_time_s)) - 1
    print(f"speed {cyc.speed_m_s:.3f} m/s  step {cyc.step_length_m:.3f} m  swing {cyc.swing_time_s:.3f} s  "
          f"stance {cyc.stance_time_s:.3f} s  cycle {cyc.cycle_time_s:.3f} s  E(f=0.1) {cyc.global_error(0.1):.1f}")
    print(f"peak right shank angular velocity {shank:.0f} deg/s; right thigh rate at heel strike {cyc.dtheta[i_hs, 3]:.0f} deg/s")
    print("RMS vs Winter (deg): " + ", ".join(f"{k} {v:.1f}" for k, v in cmp.rms_deg.items()))
    print("ranges of motion (deg): " + ", ".join(f"{n} {cyc.theta[:, j].min():.0f}..{cyc.theta[:, j].max():.0f}"
                                                 for n, j in (("hip", 3), ("knee", 4), ("ankle", 5))))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
