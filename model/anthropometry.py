"""Anthropometry of the planar link system (§2.1, Table 1, Eqs. 1–2).

Link lengths L_i = L0·l_i (Eq. 1) and masses M_i = M0·m_i (Eq. 2) from the male or female ratios of
Table 1; any measured length may override its ratio. Index convention of Table 1:
lengths 1 upper leg (thigh), 2 lower leg (shank), 3 ankle height, 4 forefoot, 5 mid-foot, 6 heel;
masses 1 upper leg, 2 lower leg, 3 foot, 4 upper body (lumped as a point mass at the hip).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import ModelInputError

# Table 1, link-length ratios l_i (of stature) and link-mass ratios m_i (of body mass).
LENGTH_RATIOS = {
    "male": {"thigh": 0.257, "shank": 0.229, "ankle_height": 0.042, "forefoot": 0.026, "midfoot": 0.1, "heel": 0.03},
    "female": {"thigh": 0.254, "shank": 0.230, "ankle_height": 0.039, "forefoot": 0.039, "midfoot": 0.09, "heel": 0.03},
}
MASS_RATIOS = {
    "male": {"thigh": 0.132, "shank": 0.044, "foot": 0.014, "upper_body": 0.62},
    "female": {"thigh": 0.135, "shank": 0.046, "foot": 0.013, "upper_body": 0.61},
}
G_M_S2 = 9.81


def _positive(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ModelInputError(f"{name}={value!r}: expected a positive number") from None
    if not math.isfinite(value) or value <= 0:
        raise ModelInputError(f"{name}={value!r}: expected a positive, finite number")
    return value


@dataclass(frozen=True)
class Subject:
    """A walker: sex (selects Table 1's ratios), stature L0 and body mass M0.

    ``lengths_m`` may override any Table 1 length by name (``thigh``, ``shank``, ``ankle_height``,
    ``forefoot``, ``midfoot``, ``heel``) with a measured value in metres.
    """

    sex: str
    stature_m: float
    mass_kg: float
    lengths_m: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.sex not in LENGTH_RATIOS:
            raise ModelInputError(f"sex={self.sex!r}: expected 'male' or 'female' (selects Table 1's ratios)")
        object.__setattr__(self, "stature_m", _positive("stature_m", self.stature_m))
        object.__setattr__(self, "mass_kg", _positive("mass_kg", self.mass_kg))
        if self.stature_m > 3.0:
            raise ModelInputError(f"stature_m={self.stature_m}: expected metres (e.g. 1.70), not centimetres")
        for name, value in self.lengths_m.items():
            if name not in LENGTH_RATIOS["male"]:
                raise ModelInputError(f"lengths_m[{name!r}]: unknown link; expected one of {sorted(LENGTH_RATIOS['male'])}")
            _positive(f"lengths_m[{name!r}]", value)

    @property
    def body(self) -> "Body":
        r, m = LENGTH_RATIOS[self.sex], MASS_RATIOS[self.sex]
        L = {k: float(self.lengths_m.get(k, self.stature_m * v)) for k, v in r.items()}  # Eq. 1
        M = {k: self.mass_kg * v for k, v in m.items()}  # Eq. 2
        return Body(
            L1=L["thigh"], L2=L["shank"], L3=L["ankle_height"], L4=L["forefoot"], L5=L["midfoot"], L6=L["heel"],
            M1=M["thigh"], M2=M["shank"], M3=M["foot"], M4=M["upper_body"], M0=self.mass_kg,
        )


@dataclass(frozen=True)
class Body:
    """Link lengths (m) and masses (kg) in the paper's numbering, derived from a `Subject`."""

    L1: float
    L2: float
    L3: float
    L4: float
    L5: float
    L6: float
    M1: float
    M2: float
    M3: float
    M4: float
    M0: float

    @property
    def toe_from_ankle_m(self) -> float:
        """Horizontal distance from the ankle to the toe tip of the rigid foot (mid-foot + forefoot)."""
        return self.L5 + self.L4

    @property
    def foot_link_m(self) -> float:
        """Distance from the toe tip to the ankle joint (the trailing foot's link in double stance)."""
        return math.hypot(self.L4 + self.L5, self.L3)

    @property
    def foot_link_angle_rad(self) -> float:
        """δ0: elevation of the ankle seen from the toe tip with the foot flat."""
        return math.atan2(self.L3, self.L4 + self.L5)
