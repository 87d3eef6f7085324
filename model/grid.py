"""The sensitivity-analysis grid of Table 1 (§2.7.1) as arrays.

Initial conditions at right toe-off, in the order of `model.state.IC_NAMES`
(θ11, θ21, θ22, θ̇11, θ̇21, θ̇22; deg, deg/s), and subjects (sex × stature × mass).

Order (documented, tested, and the row order of a sweep's results):
- initial conditions: θ11 varies fastest, then θ21, θ22, θ̇11, θ̇21 and θ̇22 slowest — the paper's
  own enumeration (§2.7.1: "θ11 from 5 to 30° ... Then θ21 was decreased by 5° ...");
- subjects: sex slowest (male, female), then stature, then mass fastest;
- combinations: subject outer, initial conditions inner, so combination c is subject
  ``c // n_ic`` with initial condition ``c % n_ic``.

The Table 1 grid: θ11 5..30 step 5 (6), θ21 −5..−30 step −5 (6), θ22 20..45 step 5 (6),
θ̇11 −100..−200 step −50 (3), θ̇21 25..275 step 50 (6), θ̇22 75..275 step 50 (5) = 19,440 initial
conditions; 2 sexes × 3 statures × 3 masses = 18 subjects; 349,920 combinations.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelInputError
from .state import IC_NAMES

# Table 1 "(start, stop, step)", stop inclusive.
PAPER_IC_RANGES: dict[str, tuple[float, float, float]] = {
    "theta11": (5.0, 30.0, 5.0),
    "theta21": (-5.0, -30.0, -5.0),
    "theta22": (20.0, 45.0, 5.0),
    "dtheta11": (-100.0, -200.0, -50.0),
    "dtheta21": (25.0, 275.0, 50.0),
    "dtheta22": (75.0, 275.0, 50.0),
}
PAPER_SEXES = ("male", "female")
PAPER_STATURES_M = (1.51, 1.70, 1.88)
PAPER_MASSES_KG = (51.0, 88.0, 125.0)

SEX_ALIASES = {"male": "male", "m": "male", "female": "female", "f": "female"}


def range_values(start: float, stop: float, step: float, name: str = "range") -> np.ndarray:
    """start, start+step, … up to and including stop (Table 1's "(start, stop, step)")."""
    start, stop, step = float(start), float(stop), float(step)
    if not np.isfinite([start, stop, step]).all():
        raise ModelInputError(f"{name}: expected finite start, stop, step, got {(start, stop, step)}")
    if step == 0.0:
        if start != stop:
            raise ModelInputError(f"{name}: step 0 needs start == stop, got {(start, stop, step)}")
        return np.array([start])
    if (stop - start) * step < 0:
        raise ModelInputError(f"{name}: step {step} does not lead from {start} to {stop}")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(n)


def ic_grid(values: dict[str, "np.ndarray | list[float]"] | None = None) -> np.ndarray:
    """All combinations of per-IC values, shape (n, 6) in IC_NAMES order, θ11 varying fastest.

    `values` maps each name of IC_NAMES to its values (deg, deg/s); default Table 1's ranges.
    """
    if values is None:
        values = {k: range_values(*r, name=k) for k, r in PAPER_IC_RANGES.items()}
    missing = [n for n in IC_NAMES if n not in values]
    unknown = [n for n in values if n not in IC_NAMES]
    if missing or unknown:
        raise ModelInputError(f"ic grid: expected values for exactly {IC_NAMES}; missing {missing}, unknown {unknown}")
    axes = []
    for n in IC_NAMES:
        v = np.asarray(values[n], dtype=float).ravel()
        if v.size == 0 or not np.isfinite(v).all():
            raise ModelInputError(f"ic grid {n}: expected one or more finite values")
        axes.append(v)
    # meshgrid with the LAST axis slowest: reverse, index "ij", then reverse columns back.
    mesh = np.meshgrid(*axes[::-1], indexing="ij")
    return np.stack([m.ravel() for m in mesh[::-1]], axis=1)


def paper_ic_grid() -> np.ndarray:
    """Table 1's 19,440 initial conditions, (19440, 6), θ11 fastest."""
    return ic_grid()


def normalize_sex(values) -> np.ndarray:
    """'male'/'female' (also M/F, any case) or booleans (True = male) → array of 'male'/'female'."""
    arr = np.asarray(values)
    if arr.dtype == bool:
        return np.where(arr, "male", "female").astype(object)
    out = np.empty(arr.shape, dtype=object)
    for i, v in np.ndenumerate(arr):
        key = str(v).strip().lower()
        if key not in SEX_ALIASES:
            raise ModelInputError(f"sex={v!r}: expected male/female (or M/F)")
        out[i] = SEX_ALIASES[key]
    return out


@dataclass(frozen=True)
class Subjects:
    """Subjects as parallel arrays: sex ('male'/'female'), stature (m), mass (kg)."""

    sex: np.ndarray
    stature_m: np.ndarray
    mass_kg: np.ndarray

    def __post_init__(self) -> None:
        sex = normalize_sex(np.atleast_1d(self.sex))
        st = np.atleast_1d(np.asarray(self.stature_m, dtype=float))
        ma = np.atleast_1d(np.asarray(self.mass_kg, dtype=float))
        if not (sex.shape == st.shape == ma.shape) or sex.ndim != 1:
            raise ModelInputError(f"subjects: sex, stature_m, mass_kg must be 1-D of equal length, got {sex.shape}, {st.shape}, {ma.shape}")
        if not (np.isfinite(st).all() and (st > 0).all()):
            raise ModelInputError("subjects stature_m: expected positive metres")
        if not (np.isfinite(ma).all() and (ma > 0).all()):
            raise ModelInputError("subjects mass_kg: expected positive kilograms")
        object.__setattr__(self, "sex", sex)
        object.__setattr__(self, "stature_m", st)
        object.__setattr__(self, "mass_kg", ma)

    def __len__(self) -> int:
        return len(self.sex)


def paper_subjects() -> Subjects:
    """Table 1's 18 subjects: sex (slowest) × stature × mass (fastest)."""
    sex, st, ma = np.meshgrid(np.array(PAPER_SEXES, dtype=object), np.array(PAPER_STATURES_M),
                              np.array(PAPER_MASSES_KG), indexing="ij")
    return Subjects(sex.ravel(), st.ravel(), ma.ravel())


@dataclass(frozen=True)
class Combinations:
    """The sweep's combinations (subject outer, initial conditions inner) without materialising them."""

    ic_deg: np.ndarray
    subjects: Subjects

    def __post_init__(self) -> None:
        ic = np.asarray(self.ic_deg, dtype=float)
        if ic.ndim != 2 or ic.shape[1] != 6 or len(ic) == 0:
            raise ModelInputError(f"ic_deg: expected an (n, 6) array of {IC_NAMES}, got shape {ic.shape}")
        if not np.isfinite(ic).all():
            raise ModelInputError("ic_deg: expected finite values")
        if len(self.subjects) == 0:
            raise ModelInputError("subjects: expected at least one subject")
        object.__setattr__(self, "ic_deg", ic)

    def __len__(self) -> int:
        return len(self.ic_deg) * len(self.subjects)

    def take(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Rows start..stop-1: {'combination', 'sex', 'stature_m', 'mass_kg', 'ic_deg'}."""
        idx = np.arange(max(0, start), min(stop, len(self)), dtype=np.int64)
        s, i = np.divmod(idx, len(self.ic_deg))
        return {"combination": idx, "sex": self.subjects.sex[s], "stature_m": self.subjects.stature_m[s],
                "mass_kg": self.subjects.mass_kg[s], "ic_deg": self.ic_deg[i]}


def paper_combinations() -> Combinations:
    """Table 1's 349,920 combinations."""
    return Combinations(paper_ic_grid(), paper_subjects())
