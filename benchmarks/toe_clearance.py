"""How high does a rigid planar foot clear the ground when it follows Winter's mean angles?

Places both legs of the model's anthropometry (Table 1, 1.70 m male) and rigid foot (Fig. 1d:
ankle height L3, toe L4 + L5 ahead, heel L6 behind) at Winter's normative hip, knee and ankle
angles (../shared/data/winter_normative), the contralateral leg half a cycle later, and prints the
swing toe's height above the stance foot's lowest point through swing. With Winter's own angles the
toe passes below the ground in mid-swing: the reason the default swing ankle is held dorsiflexed
(docs/equations.md §5, `MuscleParams.swing_ankle_target_deg`).

    python benchmarks/toe_clearance.py [--dorsiflexion-deg 0]
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from model import Subject

WINTER = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"


def foot_points(body, hip_deg: float, knee_deg: float, ankle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Toe and heel relative to the hip for one leg's angles (flexion / dorsiflexion positive)."""
    h, k, a = (math.radians(v) for v in (hip_deg, knee_deg, ankle_deg))
    shank = h - k
    ankle = np.array([body.L1 * math.sin(h) + body.L2 * math.sin(shank), -body.L1 * math.cos(h) - body.L2 * math.cos(shank)])
    pitch = shank + a
    c, s = math.cos(pitch), math.sin(pitch)
    toe = ankle + np.array([(body.L4 + body.L5) * c + body.L3 * s, (body.L4 + body.L5) * s - body.L3 * c])
    heel = ankle + np.array([-body.L6 * c + body.L3 * s, -body.L6 * s - body.L3 * c])
    return toe, heel


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--winter", default=str(WINTER))
    ap.add_argument("--dorsiflexion-deg", type=float, default=0.0, help="added to Winter's swing ankle angle")
    ap.add_argument("--toe-off-pct", type=float, default=60.0)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.winter)))
    pct = np.array([float(r["gait_cycle_pct"]) for r in rows])
    ang = np.array([[float(r[c]) for c in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")] for r in rows])
    body = Subject("male", 1.70, 88.0).body
    n, half = len(pct), len(pct) // 2
    print(f"{'% cycle':>7s} {'toe (cm)':>9s} {'heel (cm)':>9s}   (1.70 m male, swing ankle + {args.dorsiflexion_deg:g}°)")
    heights = []
    for i in range(n):
        if pct[i] < args.toe_off_pct:
            continue
        j = (i + half) % n
        swing = ang[i] + np.array([0.0, 0.0, args.dorsiflexion_deg])
        toe, heel = foot_points(body, *swing)
        ground = min(p[1] for p in foot_points(body, *ang[j]))
        h_toe, h_heel = 100 * (toe[1] - ground), 100 * (heel[1] - ground)
        print(f"{pct[i]:7.0f} {h_toe:9.1f} {h_heel:9.1f}")
        heights.append((pct[i], h_toe))
    # mid-swing minimum: the lowest toe after it has first risen (its first local maximum)
    h = np.array([v for _, v in heights])
    k = int(np.argmax(np.diff(h) < 0))
    m = k + int(np.argmin(h[k:]))
    print(f"mid-swing minimum toe height: {h[m]:.1f} cm at {heights[m][0]:.0f} % "
          "(measured in healthy walking: about 1-2 cm above the ground)")


if __name__ == "__main__":
    main()
