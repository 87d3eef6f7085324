"""Many gait cycles at once: `simulate_batch` over arrays of subjects and initial conditions.

Two engines give the same quantities:
- ``"reference"`` loops `model.cycle.simulate_cycle` (always available; the ground truth the tests
  compare against);
- ``"fast"`` calls `model.engine.simulate_lanes`, the compiled many-lane engine;
- ``"auto"`` (default) is ``"fast"``: the engine is part of the package (numba is a dependency),
  so there is nothing to fall back from; the name stays for the CLIs' ``--engine auto``.

The result is a `BatchResult` of arrays; `BatchResult.to_columns()` gives the columns of a sweep's
Parquet file (see `COLUMNS`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .anthropometry import Subject
from .cycle import DEFAULT_F, REASONS, global_error, simulate_cycle  # noqa: F401  (re-exported)
from .errors import ModelInputError
from .grid import normalize_sex
from .params import MuscleParams
from .state import IC_NAMES, InitialConditions

ENGINES = ("auto", "fast", "reference")
EPS_THETA_NAMES = tuple(f"eps_theta{i}{j}" for i in (1, 2) for j in (1, 2, 3))
EPS_DTHETA_NAMES = tuple(f"eps_dtheta{i}{j}" for i in (1, 2) for j in (1, 2, 3))
GAIT_NAMES = ("step_length_m", "swing_time_s", "stance_time_s", "cycle_time_s", "speed_m_s")
INPUT_NAMES = (*IC_NAMES, "sex", "stature_m", "mass_kg")
COLUMNS = (*INPUT_NAMES, "valid", "reason", *EPS_THETA_NAMES, *EPS_DTHETA_NAMES, "E", *GAIT_NAMES)


def resolve_engine(engine: str) -> str:
    """'auto' → 'fast'; checks the name."""
    if engine not in ENGINES:
        raise ModelInputError(f"engine={engine!r}: expected one of {ENGINES}")
    return "fast" if engine == "auto" else engine


@dataclass
class BatchResult:
    """n gait cycles. Angles deg, rates deg/s; errors NaN and gait parameters NaN where invalid.

    error_theta / error_dtheta: (n, 6) ε_θ (Eq. 9), ε_θ̇ (Eq. 10) in Eq. 7 order.
    reason: machine-readable reason ("" when valid), the codes of `model.cycle.REASONS`.
    E: the global error (Eq. 17) with weight `f`.
    """

    sex: np.ndarray
    stature_m: np.ndarray
    mass_kg: np.ndarray
    ic_deg: np.ndarray
    valid: np.ndarray
    reason: np.ndarray
    error_theta: np.ndarray
    error_dtheta: np.ndarray
    step_length_m: np.ndarray
    swing_time_s: np.ndarray
    stance_time_s: np.ndarray
    cycle_time_s: np.ndarray
    speed_m_s: np.ndarray
    f: float = DEFAULT_F
    engine: str = "reference"

    def __len__(self) -> int:
        return len(self.valid)

    @property
    def E(self) -> np.ndarray:
        """E = ‖ε_θ‖ + f‖ε_θ̇‖ (Eq. 17); NaN where invalid."""
        return global_error(self.error_theta, self.error_dtheta, self.f)

    def to_columns(self) -> dict[str, np.ndarray]:
        """The sweep file's columns (`COLUMNS` order): inputs, valid, reason, ε's, E, gait parameters."""
        cols: dict[str, np.ndarray] = {n: self.ic_deg[:, k] for k, n in enumerate(IC_NAMES)}
        cols["sex"] = np.asarray(self.sex, dtype=object)
        cols["stature_m"] = self.stature_m
        cols["mass_kg"] = self.mass_kg
        cols["valid"] = self.valid
        cols["reason"] = np.asarray(self.reason, dtype=object)
        for k, n in enumerate(EPS_THETA_NAMES):
            cols[n] = self.error_theta[:, k]
        for k, n in enumerate(EPS_DTHETA_NAMES):
            cols[n] = self.error_dtheta[:, k]
        cols["E"] = self.E
        for n in GAIT_NAMES:
            cols[n] = getattr(self, n)
        return cols


def _check(sex, stature_m, mass_kg, ic_deg, params, equations, f):
    sex = normalize_sex(np.atleast_1d(sex))
    n = len(sex)
    st = np.broadcast_to(np.asarray(stature_m, dtype=float), (n,)).copy() if np.ndim(stature_m) == 0 else np.asarray(stature_m, dtype=float)
    ma = np.broadcast_to(np.asarray(mass_kg, dtype=float), (n,)).copy() if np.ndim(mass_kg) == 0 else np.asarray(mass_kg, dtype=float)
    ic = np.asarray(ic_deg, dtype=float)
    if ic.ndim == 1:
        ic = ic.reshape(1, -1)
    if sex.ndim != 1 or st.shape != (n,) or ma.shape != (n,):
        raise ModelInputError(f"sex, stature_m, mass_kg: expected equal-length 1-D arrays, got {sex.shape}, {st.shape}, {ma.shape}")
    if ic.shape not in ((n, 6), (n, 8)):
        raise ModelInputError(f"ic_deg: expected shape ({n}, 6) in the order {IC_NAMES} (or ({n}, 8) with θ12, θ̇12), "
                              f"got {ic.shape}")
    if not np.isfinite(ic).all():
        raise ModelInputError("ic_deg: expected finite deg, deg/s")
    if not (np.isfinite(st).all() and (st > 0).all()):
        raise ModelInputError("stature_m: expected positive metres")
    if not (np.isfinite(ma).all() and (ma > 0).all()):
        raise ModelInputError("mass_kg: expected positive kilograms")
    params = MuscleParams() if params is None else params
    if not isinstance(params, MuscleParams):
        raise ModelInputError(f"params: expected model.MuscleParams, got {type(params).__name__}")
    if equations not in ("derived", "paper"):
        raise ModelInputError(f"equations={equations!r}: expected 'derived' or 'paper'")
    if not (isinstance(f, (int, float)) and math.isfinite(f) and f >= 0):
        raise ModelInputError(f"f={f!r}: expected a non-negative number")
    return sex, st, ma, ic, params


def simulate_batch(sex, stature_m, mass_kg, ic_deg, params: MuscleParams | None = None, equations: str = "derived",
                   engine: str = "auto", f: float = DEFAULT_F, threads: int | None = None) -> BatchResult:
    """Simulate n gait cycles: sex (n,) 'male'/'female' (or M/F, or bool True = male), stature_m
    (n,), mass_kg (n,) (scalars broadcast), ic_deg (n, 6) in `IC_NAMES` order (deg, deg/s), or (n, 8)
    with the front knee θ12, θ̇12 (`model.state.KNEE_IC_NAMES`) appended.

    threads: the fast engine's worker threads (default all cores); the reference engine is serial."""
    sex, st, ma, ic, params = _check(sex, stature_m, mass_kg, ic_deg, params, equations, f)
    engine = resolve_engine(engine)
    if engine == "fast":
        return _fast(sex, st, ma, ic, params, equations, f, threads)
    return _reference(sex, st, ma, ic, params, equations, f)


def _empty(n):
    return {"valid": np.zeros(n, bool), "reason": np.full(n, "", dtype=object),
            "error_theta": np.full((n, 6), np.nan), "error_dtheta": np.full((n, 6), np.nan),
            **{g: np.full(n, np.nan) for g in GAIT_NAMES}}


def _reference(sex, st, ma, ic, params, equations, f) -> BatchResult:
    n = len(sex)
    out = _empty(n)
    subjects: dict[tuple, Subject] = {}
    for k in range(n):
        key = (sex[k], float(st[k]), float(ma[k]))
        subj = subjects.get(key) or subjects.setdefault(key, Subject(sex=key[0], stature_m=key[1], mass_kg=key[2]))
        # The output grid does not change the integration (dense output, events exact): a coarse one is faster.
        cyc = simulate_cycle(subj, InitialConditions.from_array(ic[k]), params=params, equations=equations, dt_out_s=0.05)
        out["valid"][k] = cyc.valid
        out["reason"][k] = "" if cyc.valid else str(cyc.reason)
        if cyc.valid:
            out["error_theta"][k] = cyc.error_theta
            out["error_dtheta"][k] = cyc.error_dtheta
            for g in GAIT_NAMES:
                out[g][k] = getattr(cyc, g)
    return BatchResult(sex=sex, stature_m=st, mass_kg=ma, ic_deg=ic, f=float(f), engine="reference", **out)


def _fast(sex, st, ma, ic, params, equations, f, threads) -> BatchResult:
    from . import engine  # numba: imported on first use, not with model.batch
    kw = {} if threads is None else {"threads": int(threads)}
    lanes = engine.simulate_lanes(sex == "male", st, ma, ic, params, equations=equations, **kw)
    n = len(sex)
    valid = np.asarray(lanes.valid, dtype=bool).reshape(n)
    codes = np.asarray(lanes.reason).reshape(n)
    reason = np.full(n, "", dtype=object)
    for k in np.flatnonzero(~valid):
        reason[k] = engine.REASON_CODES[int(codes[k])]
    out = _empty(n)
    out["valid"], out["reason"] = valid, reason
    et = np.asarray(lanes.error_theta, dtype=float).reshape(n, 6).copy()
    ed = np.asarray(lanes.error_dtheta, dtype=float).reshape(n, 6).copy()
    et[~valid] = np.nan
    ed[~valid] = np.nan
    out["error_theta"], out["error_dtheta"] = et, ed
    for g in GAIT_NAMES:
        v = np.asarray(getattr(lanes, g), dtype=float).reshape(n).copy()
        v[~valid] = np.nan
        out[g] = v
    return BatchResult(sex=sex, stature_m=st, mass_kg=ma, ic_deg=ic, f=float(f), engine="fast", **out)


__all__ = ["BatchResult", "simulate_batch", "global_error", "resolve_engine", "COLUMNS",
           "INPUT_NAMES", "EPS_THETA_NAMES", "EPS_DTHETA_NAMES", "GAIT_NAMES", "REASONS", "ENGINES", "DEFAULT_F"]
