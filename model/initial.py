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

from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .anthropometry import Body
from .state import InitialConditions


@dataclass(frozen=True)
class ToeOffState:
    """The full Eq. 15–16 state vectors at t0 (radians), or why there is none."""

    theta: np.ndarray | None
    dtheta: np.ndarray | None
    reason: str | None = None


_REASONS = {
    K.EQ11_TOO_HIGH: "eq11_no_solution: the hip is too high for the trailing leg even on tiptoe",
    K.EQ11_HEEL_BELOW: "eq11_no_solution: the trailing leg is too long for its toe to be the lowest point (heel below ground)",
    K.EQ11_SINGULAR: "eq11_no_solution: foot link vertical (singular Eq. 11)",
}


def toe_off_state(body: Body, ic: InitialConditions, equations: str = "derived") -> ToeOffState:
    """θ_s(t0), θ̇_s(t0) from the six free initial conditions (Eqs. 11–16), solved in closed form
    (a·cos β + b·sin β = c for the heel rise β in [0, atan2(b, a)]: heel up, foot not past vertical;
    θ̇23 from the time derivative of Eq. 11) by `model.kernels.toe_off_kernel`."""
    from .phases import _body_arrays
    b, _ = _body_arrays(body)
    ic_rad = np.radians(ic.as_array8())
    theta, dtheta = np.empty(6), np.empty(6)
    status = K.toe_off_kernel(b, equations == "paper", ic_rad, theta, dtheta)
    if status != K.EQ11_OK:
        return ToeOffState(None, None, reason=_REASONS[status])
    return ToeOffState(theta, dtheta)
