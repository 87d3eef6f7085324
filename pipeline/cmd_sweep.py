"""`ppclmp sweep`: the sensitivity-analysis grid (Table 1) through the model, to one Parquet file."""
from __future__ import annotations

import json

from model import MuscleParams
from model.batch import DEFAULT_F, ENGINES

from .commands import COMMANDS
from .errors import UsageError
from .sweep import DEFAULT_CHUNK, SweepInputError, load_grid, load_subjects, run_sweep


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help=COMMANDS["sweep"],
                       description="Simulate every combination of initial conditions × subjects (default: Table 1's "
                                   "349,920) and write one row per combination to a Parquet file, in chunks: an "
                                   "interrupted sweep resumes where it stopped when the same command is run again.")
    p.add_argument("--grid", default="paper", metavar="paper|FILE",
                   help="initial conditions: 'paper' (Table 1, default), a CSV with columns theta11, theta21, theta22, "
                        "dtheta11, dtheta21, dtheta22 (deg, deg/s, one per row), or a JSON of ranges "
                        '{"theta11": [start, stop, step], ...}')
    p.add_argument("--subjects", default="paper", metavar="paper|FILE",
                   help="subjects: 'paper' (Table 1: M/F × 1.51/1.70/1.88 m × 51/88/125 kg, default) or a CSV with "
                        "columns sex, stature_m, mass_kg")
    p.add_argument("--out", default="results.parquet", metavar="FILE.parquet", help="results file (default results.parquet)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local parallelism (default: all cores): threads of the fast engine, or worker processes "
                        "of the reference engine")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the chunks on an existing Dask distributed cluster instead of local processes")
    p.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK, metavar="N",
                   help=f"combinations per chunk / part file (default {DEFAULT_CHUNK})")
    p.add_argument("--engine", choices=ENGINES, default="auto",
                   help="'fast' (model.engine), 'reference' (simulate_cycle per combination) or 'auto' (= fast)")
    p.add_argument("--equations", choices=["derived", "paper"], default="derived")
    p.add_argument("--params", choices=["default", "paper"], default="default",
                   help="lumped muscle parameters: the walking default set or Table 1 as printed")
    p.add_argument("--f", type=float, default=DEFAULT_F, help=f"weight f in E (Eq. 17), default {DEFAULT_F}; stored in the file")
    p.add_argument("--keep-parts", action="store_true", help="keep <out>.parts/ after combining")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected 1 or more")
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size {args.chunk_size}: expected 1 or more")
    if not (args.f >= 0):
        raise UsageError(f"--f {args.f}: expected a non-negative number")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise UsageError(f"--scheduler {args.scheduler!r}: expected an address like tcp://HOST:PORT")
    from .atomic import check_output

    check_output(args.out, "--out", force=True)  # before any work: a folder, an unwritable place (resuming is normal)
    try:
        ic = load_grid(args.grid)
        subjects = load_subjects(args.subjects)
        params = MuscleParams.paper() if args.params == "paper" else MuscleParams()
        res = run_sweep(args.out, ic, subjects, params=params, equations=args.equations, engine=args.engine, f=args.f,
                        chunk_size=args.chunk_size, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, keep_parts=args.keep_parts,
                        sources={"grid": str(args.grid), "subjects": str(args.subjects), "params": args.params})
    except SweepInputError as exc:
        raise UsageError(str(exc)) from None
    s = res.summary()
    if args.json:
        print(json.dumps(s))
    else:
        state = "already complete" if res.up_to_date else f"{s['wall_s']:.1f} s"
        print(f"sweep: {res.n_combinations:,} combinations ({len(ic):,} initial conditions × {len(subjects)} subjects), "
              f"{res.n_valid:,} valid ({s['valid_fraction']:.2%}), {res.n_chunks} chunks ({res.chunks_resumed} resumed), "
              f"{state}, engine {res.engine} → {res.out}")
    return 0
