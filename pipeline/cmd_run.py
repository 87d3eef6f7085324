"""`ppclmp run RECORDING`: one recording end to end — events, toe-off initial conditions, the
PPCLMP cycle they predict, and the predicted right-shank angular velocity beside the measured one."""
from __future__ import annotations

from .commands import COMMANDS

import json
import sys

from pathlib import Path

from .atomic import write_text_atomic

DEFAULT_WINTER = Path(__file__).resolve().parents[2] / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"


def add_parser(sub) -> None:
    p = sub.add_parser("run", help=COMMANDS["run"],
                       description=__doc__.split("\n\n")[0])
    p.add_argument("recording", help="MCAP log or IMU CSV with a right-shank IMU (and optionally a left one)")
    p.add_argument("--sex", choices=["male", "female"], help="override the recording's subject metadata")
    p.add_argument("--stature-m", type=float, help="override the recording's stature (m)")
    p.add_argument("--mass-kg", type=float, help="override the recording's body mass (kg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("-o", "--output", help="write the text/JSON output to this file (atomically)")
    p.add_argument("--rerun", metavar="FILE.rrd", help="save a Rerun recording: predicted stick figure and angles, measured shank rates")
    p.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report (figures embedded)")
    p.add_argument("--winter", metavar="CSV", help="Winter normative angles for the report (default: ../shared/data if present)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=run)


def run(args) -> int:
    from .errors import UsageError
    from .run import RunInputError, format_text, rerun_measured, run_recording, shown_cycle

    show = not args.quiet and sys.stderr.isatty()

    def progress(msg):
        if show:
            print(f"ppclmp run: {msg} …", file=sys.stderr, flush=True)

    try:
        res = run_recording(args.recording, sex=args.sex, stature_m=args.stature_m, mass_kg=args.mass_kg, progress=progress)
    except RunInputError as exc:
        raise UsageError(str(exc)) from None
    text = json.dumps(res.to_dict(), indent=2, allow_nan=False) + "\n" if args.json else format_text(res)
    if args.output:
        write_text_atomic(args.output, text)
    else:
        sys.stdout.write(text)
    if args.report:
        from .report import write_report
        winter = Path(args.winter) if args.winter else DEFAULT_WINTER
        if args.winter and not winter.is_file():
            raise UsageError(f"--winter {args.winter}: no such file (expected winter_normal_cadence_2pct.csv)")
        write_report(res, args.report, winter if winter.is_file() else None)
    if args.rerun:
        from .rerun_view import save_cycle_rrd
        save_cycle_rrd(args.rerun, res.subject.body, shown_cycle(res), measured=rerun_measured(res))
    return 0
