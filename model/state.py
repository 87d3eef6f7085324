"""The state layout shared by every module: θ_s (Eq. 7) and θ̇_s (Eq. 8), and the six free
initial conditions at right toe-off (Eqs. 15–16).

Order of the 6-vectors: θ11, θ12, θ13, θ21, θ22, θ23 (side 1 left, 2 right; joint 1 hip, 2 knee,
3 ankle; flexion / dorsiflexion positive, from the standing neutral posture). Public values are in
degrees and deg/s.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import ModelInputError

STATE_NAMES = ("theta11", "theta12", "theta13", "theta21", "theta22", "theta23")
RATE_NAMES = tuple("d" + n for n in STATE_NAMES)
IC_NAMES = ("theta11", "theta21", "theta22", "dtheta11", "dtheta21", "dtheta22")
# The yielding stance knee's state at t0 (the front, left knee; Eq. 12 sets both 0 in the paper).
KNEE_IC_NAMES = ("theta12", "dtheta12")


def index(side: int, joint: int) -> int:
    """Position of θ_ij in the 6-vector (side 1 left / 2 right, joint 1 hip / 2 knee / 3 ankle)."""
    return 3 * (side - 1) + (joint - 1)


@dataclass(frozen=True)
class InitialConditions:
    """The six free initial conditions at right toe-off t0 (Eqs. 15–16), in deg and deg/s.

    θ12 = θ̇12 = 0 and θ13 = −θ11 (Eqs. 12–14) follow from the straight, flat front leg; θ23 and
    θ̇23 follow from the trailing toe being on the ground (Eq. 11), see `model.initial`.
    With the yielding stance knee (`MuscleParams.stance_knee_yield`) the front knee may start flexed:
    ``theta12``, ``dtheta12`` (deg, deg/s; default 0, Eq. 12), θ13 = −(θ11 − θ12) with the foot flat.
    """

    theta11: float
    theta21: float
    theta22: float
    dtheta11: float
    dtheta21: float
    dtheta22: float
    theta12: float = 0.0
    dtheta12: float = 0.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise ModelInputError(f"initial condition {name}={value!r}: expected a finite number (deg or deg/s)")

    def as_array(self) -> np.ndarray:
        """[θ11, θ21, θ22, θ̇11, θ̇21, θ̇22] in deg, deg/s."""
        return np.array([getattr(self, n) for n in IC_NAMES], dtype=float)

    def as_array8(self) -> np.ndarray:
        """[θ11, θ21, θ22, θ̇11, θ̇21, θ̇22, θ12, θ̇12] in deg, deg/s (the six and the front knee)."""
        return np.array([getattr(self, n) for n in IC_NAMES + KNEE_IC_NAMES], dtype=float)

    @classmethod
    def from_array(cls, values) -> "InitialConditions":
        """From the six values of `IC_NAMES`, or eight with θ12, θ̇12 (`KNEE_IC_NAMES`) appended."""
        values = np.asarray(values, dtype=float).ravel()
        if values.shape not in ((6,), (8,)):
            raise ModelInputError(f"initial conditions: expected 6 values {IC_NAMES} (or 8 with {KNEE_IC_NAMES}), "
                                  f"got {values.size}")
        return cls(*map(float, values))
