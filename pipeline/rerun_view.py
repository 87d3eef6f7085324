"""Rerun overlays: a predicted PPCLMP cycle as a moving stick figure and joint-angle time series,
optionally beside measured shank kinematics, saved as an .rrd file that opens already arranged.

One function per entity tree, the time line set explicitly ("time", seconds), and a blueprint with
the stick figure on the left and the angle plots on the right (rerun-sdk 0.41 API).
"""
from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from model.kinematics import leg_points

from .atomic import atomic_path

COLORS = {"left": (220, 60, 60), "right": (40, 160, 70)}  # Fig. 1b: right green, left red
JOINT_NAMES = ("hip", "knee", "ankle")


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/figure", name="stick figure (sagittal, m)"),
            rrb.Vertical(*[rrb.TimeSeriesView(origin=f"/angles/{j}", name=f"{j} θ_i{k} (deg)")
                           for k, j in enumerate(JOINT_NAMES, start=1)],
                         rrb.TimeSeriesView(origin="/shank", name="shank angular velocity (deg/s)"),
                         rrb.TimeSeriesView(origin="/thigh", name="thigh angular velocity (deg/s)")),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def log_stick_figure(rec: rr.RecordingStream, body, cycle, stride: int = 10) -> None:
    pts = leg_points(body, cycle.theta, cycle.hip_xy_m)
    rec.log("/figure/ground", rr.LineStrips2D([[[-1.0, 0.0], [float(cycle.hip_xy_m[:, 0].max()) + 1.0, 0.0]]],
                                              colors=[(120, 120, 120)]), static=True)
    for i in range(0, len(cycle.t), stride):
        rec.set_time("time", duration=float(cycle.t[i]))
        for side in ("left", "right"):
            chain = [pts[f"{side}_{p}"][i] for p in ("hip", "knee", "ankle", "heel", "toe", "ankle")]
            # y up in the model, y down on screen: flip for display.
            rec.log(f"/figure/{side}_leg", rr.LineStrips2D([[[float(x), -float(y)] for x, y in chain]],
                                                           colors=[COLORS[side]], radii=[0.01]))


def log_angles(rec: rr.RecordingStream, cycle, prefix: str = "predicted") -> None:
    times = rr.TimeColumn("time", duration=np.asarray(cycle.t, dtype=float))
    for j, name in enumerate(JOINT_NAMES):
        for side, off in (("left", 0), ("right", 3)):
            rec.send_columns(f"/angles/{name}/{prefix}_{side}", indexes=[times],
                             columns=rr.Scalars.columns(scalars=cycle.theta[:, off + j]))
    for side, off in (("left", 0), ("right", 3)):
        shank = cycle.dtheta[:, off] - cycle.dtheta[:, off + 1]
        rec.send_columns(f"/shank/{prefix}_{side}", indexes=[times], columns=rr.Scalars.columns(scalars=shank))
        rec.send_columns(f"/thigh/{prefix}_{side}", indexes=[times], columns=rr.Scalars.columns(scalars=cycle.dtheta[:, off]))


def log_measured_shank(rec: rr.RecordingStream, side: str, time_s: np.ndarray, rate_deg_s: np.ndarray) -> None:
    """Measured shank angular velocity (e.g. fusion's filtered gyro) beside the prediction."""
    rec.send_columns(f"/shank/measured_{side}", indexes=[rr.TimeColumn("time", duration=np.asarray(time_s, float))],
                     columns=rr.Scalars.columns(scalars=np.asarray(rate_deg_s, float)))


def log_measured_mean(rec: rr.RecordingStream, signal: str, time_s, mean_deg_s, sd_deg_s) -> None:
    """A measured stride mean ± SD (e.g. what the model was fitted to), signal "right_shank" etc."""
    side, seg = signal.split("_")
    times = [rr.TimeColumn("time", duration=np.asarray(time_s, float))]
    m, sd = np.asarray(mean_deg_s, float), np.asarray(sd_deg_s, float)
    for name, v in (("mean", m), ("mean_minus_sd", m - sd), ("mean_plus_sd", m + sd)):
        rec.send_columns(f"/{seg}/measured_{name}_{side}", indexes=times, columns=rr.Scalars.columns(scalars=v))


def save_cycle_rrd(path, body, cycle, measured: dict | None = None, measured_mean: dict | None = None) -> None:
    """Write an .rrd file of one cycle (atomically); `measured`: {side: (time_s, shank rate deg/s)};
    `measured_mean`: {signal: (time_s, mean, SD)} of the strides the cycle was fitted to."""
    rec = rr.RecordingStream("ppclmp")
    with atomic_path(path) as tmp:
        rec.save(str(tmp), default_blueprint=blueprint())
        log_stick_figure(rec, body, cycle)
        log_angles(rec, cycle)
        for side, (t, w) in (measured or {}).items():
            log_measured_shank(rec, side, t, w)
        for signal, (t, m, sd) in (measured_mean or {}).items():
            log_measured_mean(rec, signal, t, m, sd)
        rec.flush()
        rec.disconnect()
