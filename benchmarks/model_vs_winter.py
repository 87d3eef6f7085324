"""Figure and RMS of one predicted cycle's right hip, knee and ankle beside Winter's normative curves.

    python benchmarks/model_vs_winter.py [--ic θ11,θ21,θ22,θ̇11,θ̇21,θ̇22[,θ12,θ̇12]] [--out docs/figures/cycle_vs_winter.png]

Default --ic: `WALKING_IC_DEG` and `WALKING_KNEE_IC_DEG` (the default set's periodic gait).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from model import WALKING_IC, InitialConditions, Subject, simulate_cycle
from pipeline.winter import compare_with_winter, plot_comparison

REPO = Path(__file__).resolve().parents[1]
WINTER = REPO.parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ic", default=",".join(repr(float(v)) for v in WALKING_IC.as_array8()))  # with θ12, θ̇12
    ap.add_argument("--out", default=str(REPO / "docs" / "figures" / "cycle_vs_winter.png"))
    args = ap.parse_args()
    ic = InitialConditions.from_array([float(v) for v in args.ic.split(",")])
    cyc = simulate_cycle(Subject("male", 1.70, 88.0), ic)
    if not cyc.valid:
        raise SystemExit(f"invalid cycle: {cyc.reason}: {cyc.detail}")
    cmp = compare_with_winter(cyc, WINTER)
    ic_text = ",".join(f"{v:.4g}" for v in map(float, args.ic.split(",")))
    plot_comparison(cmp, args.out, title=f"PPCLMP (default set), male 1.70 m 88 kg, IC {ic_text}")
    thigh = cyc.thigh_rate_at_hs_deg_s
    print(f"speed {cyc.speed_m_s:.3f} m/s  step {cyc.step_length_m:.3f} m (right {cyc.step_lengths_m[0]:.3f}, "
          f"left {cyc.step_lengths_m[1]:.3f})  swing {cyc.swing_time_s:.3f} s  stance {cyc.stance_time_s:.3f} s  "
          f"cycle {cyc.cycle_time_s:.3f} s  E(f=0.1) {cyc.global_error(0.1):.1f}")
    strikes = [e.t_s for e in cyc.events if e.name == "heel_strike"]
    released = sum(any(abs(e.t_s - t) < 1e-12 for t in strikes) for e in cyc.events if e.name == "toe_off")
    print(f"double stances of zero duration (trailing foot released at heel strike): {released} of 2")
    ds, to_k, to_a = cyc.double_stance_s, cyc.toe_off_knee_deg, cyc.toe_off_ankle_deg
    print(f"double stances {ds[0]:.3f} / {ds[1]:.3f} s = {cyc.double_stance_pct[0]:.1f} / {cyc.double_stance_pct[1]:.1f} % "
          f"of the cycle (= the other foot's toe-off after heel strike); right toe-off at {cyc.toe_off_pct:.1f} %")
    print(f"trailing leg at toe-off (left t2 / right t4): knee {to_k[0]:.1f} / {to_k[1]:.1f} deg, ankle {to_a[0]:.1f} / "
          f"{to_a[1]:.1f} deg; smallest toe normal force in double stance {np.nanmin(cyc.toe_force_min_n):.0f} N")
    ratio = cyc.terminal_swing_shank_ratio
    print(f"swing knee peak {cyc.swing_knee_peak_deg:.1f} deg; shank rate 25 ms before heel strike / swing peak: "
          f"right {ratio[0]:.2f}, left {ratio[1]:.2f}")
    print(f"peak swing shank angular velocity {cyc.swing_shank_peak_deg_s:.0f} deg/s; swing thigh rate at heel strike "
          f"right {thigh[0]:.1f}, left {thigh[1]:.1f} deg/s")
    print("RMS vs Winter (deg): " + ", ".join(f"{k} {v:.1f}" for k, v in cmp.rms_deg.items()))
    print("ranges of motion (deg): " + ", ".join(f"{n} {cyc.theta[:, j].min():.0f}..{cyc.theta[:, j].max():.0f}"
                                                 for n, j in (("hip", 3), ("knee", 4), ("ankle", 5))))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
