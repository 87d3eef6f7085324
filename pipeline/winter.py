"""Compare a predicted cycle's right-leg angles with Winter's normative curves (shipped: pipeline/data/).

Winter's curves start at right heel strike (0 %); a PPCLMP cycle starts at right toe-off. The
predicted θ21, θ22, θ23 are re-based to right heel strike and resampled at Winter's 2 % grid.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

JOINTS = ("hip", "knee", "ankle")
WINTER_COLUMNS = ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")


@dataclass
class WinterComparison:
    pct: np.ndarray  # (50,) % of the cycle from right heel strike
    predicted_deg: np.ndarray  # (50, 3) right hip, knee, ankle
    winter_deg: np.ndarray  # (50, 3)
    winter_sd_deg: np.ndarray  # (50, 3)
    rms_deg: dict[str, float]


def load_winter(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    pct = np.array([float(r["gait_cycle_pct"]) for r in rows])
    mean = np.array([[float(r[c]) for c in WINTER_COLUMNS] for r in rows])
    sd = np.array([[float(r[c]) for c in ("hip_flexion_r_deg_sd", "knee_angle_r_deg_sd", "ankle_angle_r_deg_sd")] for r in rows])
    return pct, mean, sd


def compare_with_winter(cycle, winter_csv: str | Path) -> WinterComparison:
    pct, mean, sd = load_winter(winter_csv)
    t_hs = next(e.t_s for e in cycle.events if e.name == "heel_strike" and e.side == "right")
    T = cycle.cycle_time_s
    t = cycle.t
    keep = np.r_[True, np.diff(t) > 0]  # drop the duplicate samples at phase boundaries
    t, th = t[keep], cycle.theta[keep][:, 3:6]
    phase_pct = ((t - t_hs) % T) / T * 100.0
    order = np.argsort(phase_pct)
    pred = np.column_stack([np.interp(pct, phase_pct[order], th[order, j], period=100.0) for j in range(3)])
    rms = {name: float(np.sqrt(np.mean((pred[:, j] - mean[:, j]) ** 2))) for j, name in enumerate(JOINTS)}
    return WinterComparison(pct, pred, mean, sd, rms)


def plot_comparison(cmp: WinterComparison, path: str | Path, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .style import MEASURED, MEASURED_BAND, side_color

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for j, (ax, name) in enumerate(zip(axes, JOINTS)):
        ax.fill_between(cmp.pct, cmp.winter_deg[:, j] - cmp.winter_sd_deg[:, j], cmp.winter_deg[:, j] + cmp.winter_sd_deg[:, j],
                        color=MEASURED_BAND, label="Winter ± SD")
        ax.plot(cmp.pct, cmp.winter_deg[:, j], color=MEASURED, label="Winter mean")
        ax.plot(cmp.pct, cmp.predicted_deg[:, j], color=side_color("right"), label="PPCLMP (right)")
        ax.set_title(f"{name}: RMS {cmp.rms_deg[name]:.1f}°")
        ax.set_xlabel("% gait cycle from right heel strike")
        ax.set_ylabel("flexion (+) deg")
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
