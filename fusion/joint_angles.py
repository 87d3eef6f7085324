"""Hip, knee and ankle sagittal angles from (smoothed) keypoints, in the paper's convention.

Segment angles from the vertical, forward positive (distal end ahead of the proximal one, x along
the walking direction, y up): thigh τ = atan2(Δx, −Δy) of hip→knee, shank σ of knee→ankle; foot
φ = atan2(Δy, Δx) of heel→toe (toe up positive). Then, with the pelvis level (the PPCLMP model has
no pelvis segment; a keypoint track carries no pelvis orientation):

    hip flexion θ_i1 = τ,   knee flexion θ_i2 = τ − σ,   ankle dorsiflexion θ_i3 = φ − σ

so that the shank inclination is θ_i1 − θ_i2 = σ as in `fusion.shank_kf`. Angles are then taken
from the neutral posture by subtracting ``neutral_deg`` (e.g. a standing trial's angles; the default
subtracts nothing, so a keypoint foot line that is not parallel to the sole shows as an ankle offset).
Rates come from the smoothed velocities; SDs from the positions' SDs (first order, points
independent).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FusionError
from .keypoint_smoother import SmoothedKeypoints

JOINTS = ("hip", "knee", "ankle")


@dataclass
class JointAngles:
    """``angle_deg[f"{side}_{joint}"]`` (n,), with ``rate_deg_s``, ``sd_deg``, ``rate_sd_deg_s``."""

    time_s: np.ndarray
    angle_deg: dict[str, np.ndarray]
    rate_deg_s: dict[str, np.ndarray]
    sd_deg: dict[str, np.ndarray]
    rate_sd_deg_s: dict[str, np.ndarray]
    neutral_deg: dict[str, float]


def _segment(kp: SmoothedKeypoints, a: str, b: str, sign_x: float, foot: bool = False):
    pa, pb = kp.point(a), kp.point(b)
    va, vb = kp.velocity(a), kp.velocity(b)
    X = sign_x * (pb[:, 0] - pa[:, 0])
    Y = pb[:, 1] - pa[:, 1]
    Xd = sign_x * (vb[:, 0] - va[:, 0])
    Yd = vb[:, 1] - va[:, 1]
    L2 = X**2 + Y**2
    if foot:  # atan2(Δy, Δx)
        ang = np.arctan2(Y, X)
        rate = (X * Yd - Y * Xd) / L2
    else:  # atan2(Δx, −Δy)
        ang = np.arctan2(X, -Y)
        rate = (-Y * Xd + X * Yd) / L2
    var = (np.mean(kp.sd(a) ** 2, axis=1) + np.mean(kp.sd(b) ** 2, axis=1)) / L2
    rvar = (np.mean(kp.velocity_sd(a) ** 2, axis=1) + np.mean(kp.velocity_sd(b) ** 2, axis=1)) / L2
    return np.rad2deg(ang), np.rad2deg(rate), np.rad2deg(np.sqrt(var)) ** 2, np.rad2deg(np.sqrt(rvar)) ** 2


def joint_angles(kp: SmoothedKeypoints, neutral_deg: dict[str, float] | None = None,
                 sides: tuple[str, ...] = ("left", "right")) -> JointAngles:
    from .keypoint_events import progression_sign

    sign_x = progression_sign(kp)  # from the pelvis' travel: ingest's tracks are already mirrored to +x
    neutral_deg = dict(neutral_deg or {})
    ang, rate, var, rvar = {}, {}, {}, {}
    for side in sides:
        need = [f"{side}_{p}" for p in ("hip", "knee", "ankle")]
        missing = [n for n in need if n not in kp.names]
        if missing:
            raise FusionError(f"joint angles: keypoint track lacks {', '.join(missing)} (has {', '.join(kp.names)})")
        th = _segment(kp, f"{side}_hip", f"{side}_knee", sign_x)
        sh = _segment(kp, f"{side}_knee", f"{side}_ankle", sign_x)
        vals = {"hip": (th[0], th[1], th[2], th[3]),
                "knee": (th[0] - sh[0], th[1] - sh[1], th[2] + sh[2], th[3] + sh[3])}
        if f"{side}_heel" in kp.names and f"{side}_toe" in kp.names:
            ft = _segment(kp, f"{side}_heel", f"{side}_toe", sign_x, foot=True)
            vals["ankle"] = (ft[0] - sh[0], ft[1] - sh[1], ft[2] + sh[2], ft[3] + sh[3])
        for joint, (a, r, v, rv) in vals.items():
            key = f"{side}_{joint}"
            ang[key] = a - neutral_deg.get(key, 0.0)
            rate[key], var[key], rvar[key] = r, v, rv
    return JointAngles(time_s=kp.time_s, angle_deg=ang, rate_deg_s=rate, sd_deg={k: np.sqrt(v) for k, v in var.items()},
                       rate_sd_deg_s={k: np.sqrt(v) for k, v in rvar.items()}, neutral_deg=neutral_deg)


def neutral_from_standing(kp: SmoothedKeypoints, t_start_s: float, t_end_s: float,
                          sides: tuple[str, ...] = ("left", "right")) -> dict[str, float]:
    """Mean joint angles over a quiet-standing window: pass the result as ``neutral_deg`` to
    `joint_angles` to measure from the standing neutral posture (paper §2.1.1)."""
    raw = joint_angles(kp, sides=sides)
    sel = (raw.time_s >= t_start_s) & (raw.time_s <= t_end_s)
    if sel.sum() < 2:
        raise FusionError(f"neutral posture: window [{t_start_s}, {t_end_s}] s holds {int(sel.sum())} frames; "
                          f"expected a standing period inside [{raw.time_s[0]:.2f}, {raw.time_s[-1]:.2f}] s")
    return {k: float(np.nanmean(v[sel])) for k, v in raw.angle_deg.items()}
