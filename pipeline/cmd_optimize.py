"""`ppclmp optimize`: the initial conditions minimising the global error E (Eq. 17, §2.8)."""
from __future__ import annotations

import json
import sys

import numpy as np

from model import MuscleParams, Subject
from model.batch import DEFAULT_F, ENGINES, resolve_engine
from model.optimize import METHODS, optimize_initial_conditions
from model.state import IC_NAMES

from .commands import COMMANDS
from .errors import UsageError
from .options import add_output_options, add_subject_options
from .cmd_simulate import format_summary, write_trajectory_csv
from .sweep import SweepInputError, load_grid, pooled_batch


def add_parser(sub) -> None:
    p = sub.add_parser("optimize", help=COMMANDS["optimize"],
                       description="Enumerate a grid of initial conditions (default Table 1's 19,440) for one subject, "
                                   "then refine the best ones by a continuous local search; report the optimum, E, the "
                                   "error vectors and the gait cycle.")
    add_subject_options(p, required=True)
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
    p.add_argument("--trajectory-csv", "--out", dest="trajectory_csv", metavar="FILE.csv",
                   help="write the optimal cycle's trajectory as CSV (--out: the old spelling)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    add_output_options(p)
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
    from .atomic import STDOUT, OutputSet
    from .options import generator

    outs = OutputSet(force=args.force)
    text_out = outs.add(args.output or STDOUT, "-o/--output")
    csv_out = outs.add(args.trajectory_csv, "--trajectory-csv")
    subject = Subject(sex=args.sex, stature_m=args.stature_m, mass_kg=args.mass_kg)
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
    if csv_out is not None:
        if res.cycle is None:
            outs.items.remove(csv_out)
            print(f"ppclmp optimize: no optimal cycle; --trajectory-csv {csv_out.path} not written", file=sys.stderr)
        else:
            csv_out.render = lambda path: write_trajectory_csv(res.cycle, path)
    if args.json:
        lines = [json.dumps({"generator": generator(), **res.summary()})]
    elif not res.success:
        lines = [f"optimize: {res.message}"]
    else:
        fmt = lambda ic: ", ".join(f"{nm} {v:g}" for nm, v in zip(IC_NAMES, ic.as_array()))  # noqa: E731
        lines = [f"optimum (f={res.f}): E = {res.E:.4f}   [{fmt(res.ic)}]",
                 f"grid best: E = {res.grid_best_E:.4f}   [{fmt(res.grid_best_ic)}]  "
                 f"({res.n_grid_valid:,} valid of {res.n_grid:,} grid points)",
                 f"refinement: {res.method} from {len(res.starts)} start(s), {res.n_refine_evaluations} cycles; "
                 f"{res.n_evaluated:,} cycles simulated in all",
                 format_summary(res.cycle.summary(f=res.f))]
    text = "\n".join(lines) + "\n"
    text_out.render = lambda path: path.write_text(text)
    outs.commit()
    return 0 if res.success else 1
