"""`ppclmp optimize`: the initial conditions minimising the global error E (Eq. 17, §2.8)."""
from __future__ import annotations

from .commands import COMMANDS

import json

import numpy as np

from model import MuscleParams, Subject
from model.batch import DEFAULT_F, ENGINES, resolve_engine
from model.optimize import METHODS, optimize_initial_conditions
from model.state import IC_NAMES

from .errors import UsageError
from .cmd_simulate import format_summary, write_trajectory_csv
from .sweep import SweepInputError, load_grid, pooled_batch


def add_parser(sub) -> None:
    p = sub.add_parser("optimize", help=COMMANDS["optimize"],
                       description="Enumerate a grid of initial conditions (default Table 1's 19,440) for one subject, "
                                   "then refine the best ones by a continuous local search; report the optimum, E, the "
                                   "error vectors and the gait cycle.")
    p.add_argument("--sex", choices=["male", "female"], required=True)
    p.add_argument("--stature", type=float, required=True, metavar="M", help="stature in metres")
    p.add_argument("--mass", type=float, required=True, metavar="KG", help="body mass in kg")
    p.add_argument("--f", type=float, default=DEFAULT_F, help=f"weight f of the rate error in E (Eq. 17), default {DEFAULT_F}")
    p.add_argument("--grid", default="paper", metavar="paper|FILE",
                   help="initial conditions to enumerate: 'paper' (Table 1, default), a CSV or a JSON of ranges "
                        "(as for `ppclmp sweep`)")
    p.add_argument("--starts", type=int, default=3, metavar="K", help="refine from the K best grid points (default 3)")
    p.add_argument("--method", choices=METHODS, default="Nelder-Mead", help="local method (default Nelder-Mead)")
    p.add_argument("--max-evaluations", type=int, default=300, metavar="N",
                   help="cycles simulated per refinement start at most (default 300)")
    p.add_argument("--no-refine", action="store_true", help="enumeration only, as in the paper")
    p.add_argument("--engine", choices=ENGINES, default="auto", help="engine for the enumeration (default auto)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local parallelism of the enumeration (default: all cores): fast-engine threads or "
                        "reference-engine processes")
    p.add_argument("--equations", choices=["derived", "paper"], default="derived")
    p.add_argument("--params", choices=["default", "paper"], default="default")
    p.add_argument("--out", metavar="FILE.csv", help="write the optimal cycle's trajectory as CSV")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.starts < 1:
        raise UsageError(f"--starts {args.starts}: expected 1 or more")
    if args.max_evaluations < 1:
        raise UsageError(f"--max-evaluations {args.max_evaluations}: expected 1 or more")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected 1 or more")
    if not (args.f >= 0):
        raise UsageError(f"--f {args.f}: expected a non-negative number")
    subject = Subject(sex=args.sex, stature_m=args.stature, mass_kg=args.mass)
    params = MuscleParams.paper() if args.params == "paper" else MuscleParams()
    try:
        grid = load_grid(args.grid)
    except SweepInputError as exc:
        raise UsageError(str(exc)) from None
    engine = resolve_engine(args.engine)
    n = len(grid)

    def batch(ic):
        return pooled_batch(np.full(n, subject.sex, dtype=object), np.full(n, subject.stature_m), np.full(n, subject.mass_kg),
                            ic, params=params, equations=args.equations, engine=engine, f=args.f, workers=args.workers,
                            progress=not args.quiet)

    res = optimize_initial_conditions(subject, params=params, grid=grid, f=args.f, k=args.starts, method=args.method,
                                      equations=args.equations, engine=engine, max_evaluations=args.max_evaluations,
                                      batch=batch, refine=not args.no_refine)
    if args.out and res.cycle is not None:
        write_trajectory_csv(res.cycle, args.out)
    if args.json:
        print(json.dumps(res.summary()))
        return 0 if res.success else 1
    if not res.success:
        print(f"optimize: {res.message}")
        return 1
    fmt = lambda ic: ", ".join(f"{nm} {v:g}" for nm, v in zip(IC_NAMES, ic.as_array()))  # noqa: E731
    print(f"optimum (f={res.f}): E = {res.E:.4f}   [{fmt(res.ic)}]")
    print(f"grid best: E = {res.grid_best_E:.4f}   [{fmt(res.grid_best_ic)}]  "
          f"({res.n_grid_valid:,} valid of {res.n_grid:,} grid points)")
    print(f"refinement: {res.method} from {len(res.starts)} start(s), {res.n_refine_evaluations} cycles; "
          f"{res.n_evaluated:,} cycles simulated in all")
    print(format_summary(res.cycle.summary(f=res.f)))
    return 0
