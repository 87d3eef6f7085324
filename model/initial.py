"""Initial conditions at right toe-off (§2.6, Eqs. 11–16).

At t0 the front (left) leg is straight with its foot flat (Eqs. 12–14) and the trailing (right) toe
is on the ground, which fixes θ23 and θ̇23 (Eq. 11). Derived form of Eq. 11, with the rigid foot
pivoting about its toe tip (ankle height L3 above the sole, toe L4 + L5 ahead of the ankle) and
β = θ22 − θ21 − θ23 the heel-rise angle of the trailing foot:

    (L1 + L2) cos θ11 + L3 = L3 cos β + (L4 + L5) sin β + L2 cos(θ22 − θ21) + L1 cos θ21

The printed Eq. 11 has L4 where L3 stands here (and L3 for L4 + L5) and −L1 cos θ21; it is kept as
``equations="paper"``. See docs/equations.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .anthropometry import Body
from .state import InitialConditions


@dataclass(frozen=True)
class ToeOffState:
    """The full Eq. 15–16 state vectors at t0 (radians), or why there is none."""

    theta: np.ndarray | None
    dtheta: np.ndarray | None
    reason: str | None = None


def _solve_rocker(a: float, b: float, c: float) -> float | None:
    """Solve a·cos β + b·sin β = c for the heel-rise β in [0, atan2(b, a)] (heel up, foot not past vertical)."""
    r = math.hypot(a, b)
    if not (a - 1e-15 <= c <= r):
        return None
    delta = math.atan2(b, a)
    return delta - math.acos(min(1.0, c / r))


def toe_off_state(body: Body, ic: InitialConditions, equations: str = "derived") -> ToeOffState:
    """θ_s(t0), θ̇_s(t0) from the six free initial conditions (Eqs. 11–16)."""
    t11, t21, t22 = (math.radians(v) for v in (ic.theta11, ic.theta21, ic.theta22))
    d11, d21, d22 = (math.radians(v) for v in (ic.dtheta11, ic.dtheta21, ic.dtheta22))
    L1, L2, L3 = body.L1, body.L2, body.L3
    knee_rel = t22 - t21
    if equations == "paper":
        a, b = body.L4, body.L3
        c = (L1 + L2) * math.cos(t11) + body.L4 - L2 * math.cos(knee_rel) + L1 * math.cos(t21)
        l1_sign = -1.0
    else:
        a, b = L3, body.L4 + body.L5
        c = (L1 + L2) * math.cos(t11) + L3 - L2 * math.cos(knee_rel) - L1 * math.cos(t21)
        l1_sign = 1.0
    beta = _solve_rocker(a, b, c)
    if beta is None:
        where = "the hip is too high for the trailing leg even on tiptoe" if c > math.hypot(a, b) else \
            "the trailing leg is too long for its toe to be the lowest point (heel below ground)"
        return ToeOffState(None, None, reason=f"eq11_no_solution: {where}")
    # d/dt of Eq. 11 gives β̇ (and θ̇23 = θ̇22 − θ̇21 − β̇).
    slope = b * math.cos(beta) - a * math.sin(beta)
    if abs(slope) < 1e-12:
        return ToeOffState(None, None, reason="eq11_no_solution: foot link vertical (singular Eq. 11)")
    dbeta = (-(L1 + L2) * math.sin(t11) * d11 + L2 * math.sin(knee_rel) * (d22 - d21)
             + l1_sign * L1 * math.sin(t21) * d21) / slope
    t23 = t22 - t21 - beta
    d23 = d22 - d21 - dbeta
    theta = np.array([t11, 0.0, -t11, t21, t22, t23])
    dtheta = np.array([d11, 0.0, -d11, d21, d22, d23])
    return ToeOffState(theta, dtheta)
