"""The optimisation problem of §2.8: the initial conditions at right toe-off that minimise the global
error E = ‖ε_θ‖ + f‖ε_θ̇‖ (Eq. 17), i.e. the most nearly periodic gait cycle.

1. Enumeration, as in the paper: every initial condition of a grid (default Table 1's 19,440) for
   the given subject through `simulate_batch`; the valid cycle with the smallest E is the grid best.
2. Refinement: from each of the k best grid points, a continuous local search
   (`scipy.optimize.minimize`, Nelder–Mead by default, or Powell) on the six free initial
   conditions, scaled by the grid's step per coordinate so that deg and deg/s weigh alike.
   The objective is E from `simulate_batch` with the same engine as the enumeration (one lane per
   call: the fast engine when available, else `simulate_cycle`); an invalid cycle scores a constant
   penalty (well above any valid E), which the simplex simply retreats from. The start point is
   part of the initial simplex, so the refined E is never larger than the start's.
3. The reported cycle, E and error vectors are `simulate_cycle`'s (the reference path) at the
   optimum; with the fast engine they agree with the search's E to its tolerance (rtol 1e-8).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .anthropometry import Subject
from .batch import DEFAULT_F, BatchResult, resolve_engine, simulate_batch
from .cycle import GaitCycle, simulate_cycle
from .errors import ModelInputError
from .grid import paper_ic_grid
from .params import WALKING_KNEE_IC_DEG, MuscleParams
from .state import IC_NAMES, KNEE_IC_NAMES, InitialConditions

METHODS = ("Nelder-Mead", "Powell")
DEFAULT_SCALE = np.array([5.0, 5.0, 5.0, 50.0, 50.0, 50.0])  # Table 1's steps (deg, deg/s)


@dataclass
class OptimizationResult:
    """The optimum of E over the initial conditions (deg, deg/s); `success` False if no grid point walked."""

    success: bool
    message: str
    ic: InitialConditions | None
    E: float
    error_theta: np.ndarray
    error_dtheta: np.ndarray
    cycle: GaitCycle | None
    grid_best_ic: InitialConditions | None
    grid_best_E: float
    n_grid: int
    n_grid_valid: int
    n_refine_evaluations: int
    f: float
    method: str
    starts: list[dict] = field(default_factory=list)
    search_E: float = math.nan  # E at the optimum as the search's engine computed it
    engine: str = "reference"

    @property
    def n_evaluated(self) -> int:
        """Cycles simulated: the grid plus the refinement's objective evaluations."""
        return self.n_grid + self.n_refine_evaluations

    def summary(self) -> dict:
        def num(x):
            return None if x is None or not np.isfinite(x) else round(float(x), 6)

        def ic(x):  # the six of Eqs. 15-16, and the held front knee's θ12, θ̇12 where it is not straight
            if x is None:
                return None
            names = IC_NAMES + KNEE_IC_NAMES if (x.theta12 or x.dtheta12) else IC_NAMES
            return {n: num(getattr(x, n)) for n in names}
        return {"success": self.success, "message": self.message, "f": self.f, "method": self.method,
                "engine": self.engine, "search_E": num(self.search_E),
                "ic": ic(self.ic), "E": num(self.E),
                "error_theta_deg": [num(v) for v in self.error_theta], "error_dtheta_deg_s": [num(v) for v in self.error_dtheta],
                "grid_best_ic": ic(self.grid_best_ic), "grid_best_E": num(self.grid_best_E),
                "n_grid": self.n_grid, "n_grid_valid": self.n_grid_valid,
                "n_refine_evaluations": self.n_refine_evaluations, "n_evaluated": self.n_evaluated,
                "starts": [{**s, "start_ic": ic(s["start_ic"]), "end_ic": ic(s["end_ic"]),
                            "start_E": num(s["start_E"]), "end_E": num(s["end_E"])} for s in self.starts],
                "cycle": None if self.cycle is None else self.cycle.summary(f=self.f)}


def optimize_initial_conditions(subject: Subject, params: MuscleParams | None = None, grid: np.ndarray | None = None,
                                f: float = DEFAULT_F, k: int = 3, method: str = "Nelder-Mead", equations: str = "derived",
                                engine: str = "auto", max_evaluations: int = 300, scale=None, batch=None,
                                refine: bool = True, knee_ic_deg=None) -> OptimizationResult:
    """Minimise E (Eq. 17) over the initial conditions for one subject (see the module docstring).

    grid: (n, 6) initial conditions in `IC_NAMES` order (default Table 1's); k: refinement starts;
    knee_ic_deg: the front knee's (θ12 deg, θ̇12 deg/s) at t0, held fixed for every candidate (Table 1
    has no range for it; default: straight, Eq. 12, with the paper's locked stance knee, and the
    walking default's `WALKING_KNEE_IC_DEG` with the yielding stance knee, whose straight-knee
    starts stub a toe);
    max_evaluations: objective evaluations per start; scale: per-coordinate step used to normalise
    the search (default the grid's spacing, else Table 1's steps); batch: optional callable
    ``batch(ic_deg) -> BatchResult`` replacing the in-process `simulate_batch` (e.g. a process pool).
    """
    params, refine_engine, grid = _checked_inputs(subject, params, grid, method, k, engine, max_evaluations)
    n = len(grid)
    knee = _front_knee_ic(params, equations, knee_ic_deg)

    def full(x6):  # the six searched values, and the held front knee where the model has one
        x6 = np.atleast_2d(np.asarray(x6, dtype=float))
        return x6 if knee is None else np.hstack([x6, np.tile(knee, (len(x6), 1))])

    def ic_of(x6) -> InitialConditions:
        return InitialConditions.from_array(full(x6)[0])

    # 1. Enumeration.
    if batch is None:
        res: BatchResult = simulate_batch(np.full(n, subject.sex, dtype=object), np.full(n, subject.stature_m),
                                          np.full(n, subject.mass_kg), full(grid), params=params, equations=equations,
                                          engine=engine, f=f)
    else:
        res = batch(full(grid))
    E = np.asarray(res.E, dtype=float)
    ok = np.asarray(res.valid, bool) & np.isfinite(E)
    n_valid = int(ok.sum())
    nan6 = np.full(6, np.nan)
    if n_valid == 0:
        return OptimizationResult(False, "no initial condition of the grid gives a valid gait cycle", None, math.nan,
                                  nan6, nan6, None, None, math.nan, n, 0, 0, f, method)
    order = np.flatnonzero(ok)[np.argsort(E[ok], kind="stable")]
    best_grid = int(order[0])
    grid_best_ic = ic_of(grid[best_grid])
    grid_best_E = float(E[best_grid])

    if scale is None:
        scale = np.array([_spacing(grid[:, j], DEFAULT_SCALE[j]) for j in range(6)])
    scale = np.asarray(scale, dtype=float)
    penalty = 10.0 * max(1.0, float(np.nanmax(E[ok])))

    cache: dict[tuple, float] = {}
    one = (np.array([subject.sex], dtype=object), np.array([subject.stature_m]), np.array([subject.mass_kg]))

    def energy(x) -> float:
        key = tuple(np.round(x, 9))
        if key not in cache:
            r = simulate_batch(*one, full(x), params=params, equations=equations,
                               engine=refine_engine, f=f)
            e = float(r.E[0]) if r.valid[0] else math.nan
            cache[key] = e if np.isfinite(e) else penalty
        return cache[key]

    # 2. Refinement from the k best grid points.
    starts = []
    best_x, best_e = grid[best_grid].copy(), None
    for idx in order[:k]:
        x0 = grid[idx].copy()
        e0 = energy(x0)
        entry = {"start_ic": ic_of(x0), "start_E": e0, "end_ic": ic_of(x0),
                 "end_E": e0, "nfev": 0, "grid_E": float(E[idx])}
        if refine:
            before = len(cache)
            x1 = x0 + _local_search(lambda z, x0=x0: energy(x0 + z * scale), method, max_evaluations) * scale
            e1 = energy(x1)
            if e1 > e0:  # cannot happen for Nelder–Mead (start in the simplex); keep the start for Powell's sake
                x1, e1 = x0, e0
            entry.update(end_ic=ic_of(x1), end_E=e1, nfev=len(cache) - before)
        starts.append(entry)
        if best_e is None or entry["end_E"] < best_e:
            best_x, best_e = entry["end_ic"].as_array(), entry["end_E"]

    cyc = simulate_cycle(subject, ic_of(best_x), params=params, equations=equations)
    if not cyc.valid:  # the penalty keeps the optimum valid; guard anyway
        cyc = simulate_cycle(subject, grid_best_ic, params=params, equations=equations)
        best_x = grid_best_ic.as_array()
    msg = (f"grid best E {grid_best_E:.4g} of {n_valid} valid / {n}; refined from {len(starts)} start(s) "
           f"by {method} to E {cyc.global_error(f):.4g}" if refine else f"grid best E {grid_best_E:.4g} (no refinement)")
    return OptimizationResult(True, msg, ic_of(best_x), cyc.global_error(f), cyc.error_theta,
                              cyc.error_dtheta, cyc, grid_best_ic, grid_best_E, n, n_valid, len(cache), f, method, starts,
                              search_E=float(best_e), engine=refine_engine)


def _checked_inputs(subject, params, grid, method, k, engine, max_evaluations):
    """The arguments checked (one `ModelInputError` naming the argument) and defaulted: the muscle
    parameters, the refinement's engine and the (n, 6) grid."""
    if not isinstance(subject, Subject):
        raise ModelInputError(f"subject: expected model.Subject, got {type(subject).__name__}")
    params = MuscleParams() if params is None else params
    if method not in METHODS:
        raise ModelInputError(f"method={method!r}: expected one of {METHODS}")
    if not (isinstance(k, int) and k >= 1):
        raise ModelInputError(f"k={k!r}: expected a positive number of starts")
    refine_engine = resolve_engine(engine)
    if not (max_evaluations >= 1):
        raise ModelInputError(f"max_evaluations={max_evaluations!r}: expected a positive number")
    grid = paper_ic_grid() if grid is None else np.asarray(grid, dtype=float)
    if grid.ndim != 2 or grid.shape[1] != 6 or len(grid) == 0:
        raise ModelInputError(f"grid: expected an (n, 6) array of {IC_NAMES}, got shape {grid.shape}")
    return params, refine_engine, grid


def _local_search(objective, method: str, max_evaluations: int) -> np.ndarray:
    """One refinement (step 2): `method` from z = 0 on the scaled coordinates; the z it ends at."""
    if method == "Nelder-Mead":
        simplex = np.vstack([np.zeros(6), 0.5 * np.eye(6)])
        opt = minimize(objective, np.zeros(6), method="Nelder-Mead",
                       options={"initial_simplex": simplex, "maxfev": int(max_evaluations),
                                "xatol": 1e-3, "fatol": 1e-4})
    else:
        opt = minimize(objective, np.zeros(6), method="Powell",
                       options={"maxfev": int(max_evaluations), "xtol": 1e-3, "ftol": 1e-6,
                                "direc": 0.5 * np.eye(6)})
    return np.asarray(opt.x)


def _front_knee_ic(params: MuscleParams, equations: str, knee_ic_deg) -> np.ndarray | None:
    """The held (θ12, θ̇12), or None where the stance knee is locked (the six ICs of Eqs. 15-16)."""
    if not (params.stance_knee_yield and equations != "paper"):
        if knee_ic_deg is not None and np.any(np.asarray(knee_ic_deg, dtype=float) != 0.0):
            raise ModelInputError("knee_ic_deg: the front knee is straight at t0 (Eq. 12) with the locked stance knee")
        return None
    knee = np.asarray(WALKING_KNEE_IC_DEG if knee_ic_deg is None else knee_ic_deg, dtype=float)
    if knee.shape != (2,) or not np.all(np.isfinite(knee)):
        raise ModelInputError(f"knee_ic_deg: expected finite (θ12 deg, θ̇12 deg/s), got {knee_ic_deg!r}")
    return knee


def _spacing(values: np.ndarray, default: float) -> float:
    u = np.unique(values)
    return float(np.min(np.diff(u))) if len(u) > 1 else float(default)
