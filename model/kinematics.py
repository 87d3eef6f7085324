"""Forward kinematics of the planar stick figure (Fig. 1c–d) from θ_s and the hip path, for plots
and overlays: hip, knee, ankle, heel and toe of each leg, vectorised over samples."""
from __future__ import annotations

import numpy as np

from .anthropometry import Body


def leg_points(body: Body, theta_deg: np.ndarray, hip_xy_m: np.ndarray) -> dict[str, np.ndarray]:
    """{"<side>_<point>": (n, 2) metres} for side left/right and point hip, knee, ankle, heel, toe.

    Thigh direction from the hip (sin θ_i1, −cos θ_i1), shank (sin(θ_i1 − θ_i2), −cos(θ_i1 − θ_i2)),
    foot pitch ψ_i = θ_i1 − θ_i2 + θ_i3 (toe up +) with the ankle L3 above the sole, heel L6 behind and
    toe L4 + L5 ahead of it.
    """
    th = np.radians(np.atleast_2d(theta_deg))
    hip = np.atleast_2d(hip_xy_m)
    out: dict[str, np.ndarray] = {}
    for side, off in (("left", 0), ("right", 3)):
        t1, t2, t3 = th[:, off], th[:, off + 1], th[:, off + 2]
        knee = hip + body.L1 * np.column_stack([np.sin(t1), -np.cos(t1)])
        shank = t1 - t2
        ankle = knee + body.L2 * np.column_stack([np.sin(shank), -np.cos(shank)])
        psi = shank + t3
        c, s = np.cos(psi), np.sin(psi)

        def foot(u, v):
            return ankle + np.column_stack([c * u - s * v, s * u + c * v])

        out.update({f"{side}_hip": hip, f"{side}_knee": knee, f"{side}_ankle": ankle,
                    f"{side}_heel": foot(-body.L6, -body.L3), f"{side}_toe": foot(body.L4 + body.L5, -body.L3)})
    return out
