"""`ppclmp batch MANIFEST|FOLDER|STUDY.json --out DIR`: every patient's report, and the cohort's.

Per patient (DIR/patients/<id>/): a self-contained HTML report, the run's JSON, a Rerun
recording and, with --pdf, a PDF; for the cohort: DIR/index.html (sortable table, plots, the
patients that failed and why), DIR/summary.csv and DIR/study.json (the configuration and input
hashes: `ppclmp batch DIR/study.json --out NEW` regenerates the reports). Exit status: 0 when
every patient is done from an intact file, 1 when any failed or was damaged, 2 for a bad manifest
or argument, 130 on Ctrl-C (finished patients are kept; the same command finishes the rest).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .commands import COMMANDS


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help=COMMANDS["batch"], description=__doc__.split("\n\n")[0],
                       epilog="Manifest CSV columns: patient_id, recording, sex, stature_m, mass_kg (empty subject fields: "
                              "from the recording); optional keypoints, video, sensor_map, time_source, notes. Relative "
                              "paths are relative to the manifest.")
    p.add_argument("input", metavar="MANIFEST|FOLDER|STUDY.json",
                   help="a manifest CSV, a folder of recordings (one patient per file, subject from each file), or the "
                        "study.json of an earlier batch (regenerates its reports)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (new, empty, or an earlier batch's: finished patients are skipped)")
    p.add_argument("--pdf", action="store_true", help="also print each report to PDF (needs Chromium: apt-get install chromium)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the patients on an existing Dask distributed cluster")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="local worker processes (default: one per core; 1 = in this process)")
    p.add_argument("--force", action="store_true", help="redo every patient, even those whose outputs are complete and current")
    p.add_argument("--winter", metavar="CSV", help="Winter normative angles for the reports (default: the copy shipped with ppclmp)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--json", action="store_true", help="print the batch summary as one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from .errors import UsageError

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: expected 1 or more")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise UsageError(f"--scheduler {args.scheduler!r}: expected an address like tcp://HOST:PORT")
    if args.scheduler is not None and args.jobs is not None:
        raise UsageError("--jobs and --scheduler: give one (the cluster's workers set the parallelism)")
    if args.winter and not Path(args.winter).is_file():
        raise UsageError(f"--winter {args.winter}: no such file (expected winter_normal_cadence_2pct.csv)")
    from .batch import run_batch
    from .batch_manifest import BatchInputError, load_inputs
    from .cmd_run import DEFAULT_WINTER

    try:
        inputs = load_inputs(args.input)
        pdf = args.pdf or (inputs.kind == "study" and bool(inputs.config.get("pdf")))
        winter = Path(args.winter) if args.winter else (DEFAULT_WINTER if DEFAULT_WINTER.is_file() else None)
        res = run_batch(inputs, args.out, pdf=pdf, jobs=args.jobs, scheduler=args.scheduler, force=args.force,
                        progress=not args.quiet, winter_csv=winter)
    except BatchInputError as exc:
        raise UsageError(str(exc)) from None
    s = res.summary()
    if args.json:
        print(json.dumps(s))
    else:
        print(f"batch: {s['n_patients']} patients: {s.get('ok', 0)} done, {s.get('damaged', 0)} done from a damaged file, "
              f"{s.get('failed', 0)} failed; {s['ran']} run, {s['skipped']} skipped (complete and current); "
              f"{s['wall_s']:.0f} s ({s['mode']}) → {s['index']}")
    if not args.quiet:
        for r in res.rows:
            if r["status"] != "ok":
                print(f"ppclmp batch: {r['patient_id']}: {r['status']}: {r.get('reason', '')}", file=sys.stderr)
    return 0 if s.get("failed", 0) == 0 and s.get("damaged", 0) == 0 and s.get("not run", 0) == 0 else 1
