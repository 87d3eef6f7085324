"""`ppclmp run RECORDING`: one recording end to end — events, toe-off initial conditions, the
PPCLMP cycle they predict, and the model fitted to the recording (its cycle beside the measured one).

Outputs (the text or JSON on stdout or ``-o``, ``--report``, ``--rerun``, …) are checked before any
work, then rendered to temporary files and moved into place together: an error or Ctrl-C leaves
all of them or none.

Exit status: 0; 1 when the input is damaged (truncated, corrupt chunks skipped, impossible readings
dropped): the results come from the data that could be read and the damage is named on stderr (as
`ppclmp inspect` and `ppclmp events`); 2 for unusable input (one line on stderr)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .commands import COMMANDS
from .options import add_output_options, add_subject_options

# Winter's normative angles shipped inside the package (origin and licence: pipeline/data/README.md).
DEFAULT_WINTER = Path(__file__).resolve().parent / "data" / "winter_normal_cadence_2pct.csv"


def _render_text(path: Path, res, args) -> None:
    from .options import generator
    from .run import format_text

    text = json.dumps({"generator": generator(), **res.to_dict()}, indent=2, allow_nan=False) + "\n" if args.json else format_text(res)
    path.write_text(text)


def _render_report(path: Path, res, args) -> None:
    from .report import write_report

    write_report(res, path, _winter(args))


def _rerun_view(res, args):
    """(blueprint, log function) of the whole recording against the model (pipeline.rerun_view)."""
    from .rerun_view import log_recording, recording_segments, run_blueprint

    video = getattr(args, "rerun_video", None)
    bp = run_blueprint(recording_segments(res), video=video is not None and res.recording.keypoints is not None)
    return bp, lambda rec: log_recording(rec, res, video=video)


def _render_rerun(path: Path, res, args) -> None:
    from .rerun_sink import emit

    emit(("save", path), *_rerun_view(res, args))


def _render_cycle_csv(path: Path, res, args) -> None:
    from .cmd_simulate import write_trajectory_csv
    from .run import shown_cycle

    write_trajectory_csv(shown_cycle(res), path)


# Every output of `run`: (argparse dest, option as the user writes it, renderer(path, result, args)).
# A new output is one line here plus its add_argument; `output` None means standard output.
OUTPUTS = [
    ("output", "-o/--output", _render_text),
    ("report", "--report", _render_report),
    ("rerun", "--rerun", _render_rerun),
    ("cycle_csv", "--cycle-csv", _render_cycle_csv),
]


def add_parser(sub) -> None:
    p = sub.add_parser("run", help=COMMANDS["run"], description=__doc__.split("\n\n")[0])
    p.add_argument("recording", help="MCAP log, IMU CSV (a right-shank IMU; optionally left shank and thighs) or keypoint track (.trc, …)")
    add_subject_options(p, what="; overrides the recording's subject metadata")
    p.add_argument("--json", action="store_true", help="print one JSON object (time_origin, events, strides, initial conditions, cycle, …)")
    add_output_options(p)
    p.add_argument("--rerun", metavar="FILE.rrd", help="save a Rerun recording of the whole recording against the model "
                   "(signals, events, each stride's fitted cycle and residual, %% of cycle vs Winter, stick figure; docs/rerun.md)")
    p.add_argument("--rerun-video", metavar="VIDEO", help="the video the keypoint track was extracted from: its frames with the "
                   "keypoints drawn on them in the Rerun views (frame i at the track's frame i)")
    p.add_argument("--cycle-csv", metavar="FILE.csv", help="write the fitted cycle's trajectory (the columns of `ppclmp simulate --out`)")
    p.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report (figures embedded)")
    p.add_argument("--winter", metavar="CSV", help="Winter normative angles for the report (default: the copy shipped with ppclmp)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    from .rerun_sink import add_live_options

    add_live_options(p, what="the recording against the model")
    p.set_defaults(func=run)


def _winter(args) -> Path | None:
    if args.winter:
        return Path(args.winter)
    return DEFAULT_WINTER if DEFAULT_WINTER.is_file() else None


def declare_outputs(args, outputs=None, *, inputs=()):
    """Check every output named on the command line (before any work) and return the OutputSet
    with each one's renderer still to be bound to the result; `outputs` defaults to `OUTPUTS`."""
    from .atomic import STDOUT, OutputSet

    outputs = OUTPUTS if outputs is None else outputs
    outs = OutputSet(force=getattr(args, "force", False), inputs=inputs)
    declared = []
    for dest, option, render in outputs:
        path = getattr(args, dest, None)
        if dest == "output" and path is None:
            path = STDOUT
        o = outs.add(path, option)
        if o is not None:
            declared.append((o, render))
    return outs, declared


def run(args) -> int:
    from .errors import UsageError

    if args.winter and not Path(args.winter).is_file():
        raise UsageError(f"--winter {args.winter}: no such file (expected winter_normal_cadence_2pct.csv)")
    from .rerun_sink import live_targets

    live = live_targets(args)
    if getattr(args, "rerun_video", None) and not Path(args.rerun_video).is_file():
        raise UsageError(f"--rerun-video {args.rerun_video}: no such file")
    outs, declared = declare_outputs(args, inputs=[args.recording] + ([args.rerun_video] if getattr(args, "rerun_video", None) else []))
    show = not args.quiet and sys.stderr.isatty()

    def progress(msg):
        if show:
            print(f"ppclmp run: {msg} …", file=sys.stderr, flush=True)

    from .run import RunInputError, run_recording

    try:
        res = run_recording(args.recording, sex=args.sex, stature_m=args.stature_m, mass_kg=args.mass_kg, progress=progress)
    except RunInputError as exc:
        raise UsageError(str(exc)) from None
    if res.fit is not None and not res.fit.converged:
        print(f"ppclmp run: warning: fit: {res.fit.reason}", file=sys.stderr)
    if getattr(args, "rerun_video", None) and res.recording.keypoints is None:
        print(f"ppclmp run: warning: --rerun-video {args.rerun_video} not shown: {args.recording} has no keypoint track", file=sys.stderr)
    for o, render in declared:
        o.render = lambda path, render=render: render(path, res, args)
    progress("writing the outputs")
    outs.commit()
    if live:
        from .rerun_sink import emit_live

        progress("streaming to Rerun")
        emit_live(live, *_rerun_view(res, args), "run", say=progress)
    from .damage import report_damage

    return report_damage("run", res.recording)  # damaged input: results from the recovered data, exit 1
