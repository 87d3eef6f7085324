"""Fit the lumped muscle parameters (stiffness k and rest angle per joint and phase) to real joint
torque–angle data, as the paper describes (§2.1.2): linear least squares T = −k(θ − θ⁰) on the
Dorschky et al. (2019) stride means in ../shared/data/biomac_imu2d_dorschky, scaled to 88 kg.

    python benchmarks/fit_lumped_params.py [--mass 88]
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "biomac_imu2d_dorschky" / "P01_normwalking.csv"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mass", type=float, default=88.0)
    ap.add_argument("--csv", default=str(DATA))
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.csv)))
    col = lambda n: np.array([float(r[n]) for r in rows])  # noqa: E731
    hip, knee = np.degrees(col("angle_hip_flexion_r_mean")), -np.degrees(col("angle_knee_angle_r_mean"))
    m_hip, m_knee, m_ankle = col("moment_hip_flexion_r_mean"), -col("moment_knee_angle_r_mean"), col("moment_ankle_angle_r_mean")
    grf = col("GRF_GRF_y_r_mean")
    to = int(np.argmax(grf < 0.01 * grf.max()))  # right toe-off, % stride; stride starts at right HS, left HS at 50 %
    scale = args.mass / 73.0
    print(f"Dorschky P01 (73 kg), scaled to {args.mass:g} kg; right toe-off at {to} % of the stride")
    print(f"{'joint / phase':28s} {'k (Nm/deg)':>10s} {'rest (deg)':>10s} {'r²':>5s}")
    for name, sl, th, m in [("swing hip (k_i13)", slice(to, 100), hip, m_hip), ("swing knee (k_i23)", slice(to, 100), knee, m_knee),
                            ("DS front hip (k_i12)", slice(0, 12), hip, m_hip), ("DS trailing hip (k_i12)", slice(50, to), hip, m_hip),
                            ("DS trailing knee (k_i22)", slice(50, to), knee, m_knee)]:
        A = np.c_[th[sl], np.ones(sl.stop - sl.start)]
        (a, b), *_ = np.linalg.lstsq(A, m[sl], rcond=None)
        r2 = 1 - np.var(m[sl] - A @ [a, b]) / np.var(m[sl])
        print(f"{name:28s} {-a * scale:10.3f} {b / -a:10.1f} {r2:5.2f}")
    print(f"{'DS trailing ankle r_i32':28s} {-m_ankle[50:to].mean() / 73.0:10.3f} Nm/kg (mean plantar-flexor moment)")


if __name__ == "__main__":
    main()
