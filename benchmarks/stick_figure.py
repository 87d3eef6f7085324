"""Stick figures of one predicted cycle (every 50 ms), to look at the gait.

    python benchmarks/stick_figure.py [--ic 18,-10,44,-100,100,170] [--out docs/figures/stick_figure.png]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from model import WALKING_IC, InitialConditions, Subject, simulate_cycle  # noqa: E402
from model.kinematics import leg_points  # noqa: E402
from pipeline.style import side_color  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ic", default=",".join(repr(float(v)) for v in WALKING_IC.as_array8()))  # with θ12, θ̇12
    ap.add_argument("--out", default=str(REPO / "docs" / "figures" / "stick_figure.png"))
    args = ap.parse_args()
    subject = Subject("male", 1.70, 88.0)
    cyc = simulate_cycle(subject, InitialConditions.from_array([float(v) for v in args.ic.split(",")]))
    pts = leg_points(subject.body, cyc.theta, cyc.hip_xy_m)
    fig, ax = plt.subplots(figsize=(13, 3.2), constrained_layout=True)
    idx = np.searchsorted(cyc.t, np.arange(0, cyc.t[-1], 0.05))
    for i in idx:
        for side, color in (("left", side_color("left")), ("right", side_color("right"))):  # pipeline.style
            chain = np.array([pts[f"{side}_{p}"][i] for p in ("hip", "knee", "ankle", "heel", "toe", "ankle")])
            ax.plot(chain[:, 0], chain[:, 1], color=color, lw=1)
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_title(f"{'valid' if cyc.valid else cyc.reason}: every 50 ms, right leg green, left red; IC {args.ic}")
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
