"""`ppclmp convert INPUT OUTPUT`: turn a CSV/table (or any readable) IMU recording into a ROS 2 IMU
MCAP (or JSON / protobuf channels, or the project's IMU CSV), with subject metadata, written
atomically."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ingest import IngestError, open_recording
from ingest.mcap_write import write_imu_mcap
from ingest.table import write_imu_csv

from .commands import COMMANDS



def add_common_options(p) -> None:
    p.add_argument("--sensor-map", metavar="JSON|FILE", help="topic/frame_id -> side, segment, ml_axis, ml_sign, units (JSON text or file)")
    p.add_argument("--time-source", choices=["auto", "header", "log"], default="auto", help="MCAP time base (default: auto)")
    p.add_argument("--rate-hz", type=float, help="resample onto this rate (default: the recording's nominal rate)")
    p.add_argument("--subject-id")
    p.add_argument("--sex", choices=["male", "female"])
    p.add_argument("--stature-m", type=float)
    p.add_argument("--mass-kg", type=float)
    p.add_argument("--fps", type=float, help="keypoint files without time stamps: frame rate")
    p.add_argument("--scale-m-per-unit", type=float, help="keypoint files in pixels: metres per pixel (else from --stature-m)")
    p.add_argument("--min-confidence", type=float, default=0.3, help="keypoints below this confidence are masked (default 0.3)")


def common_kwargs(args) -> dict:
    smap = args.sensor_map
    if smap and smap.lstrip().startswith("{"):
        try:
            smap = json.loads(smap)
        except json.JSONDecodeError as exc:
            raise IngestError(f"--sensor-map: not valid JSON ({exc.msg}); expected e.g. '{{\"/imu/l\": {{\"side\": \"left\"}}}}'") from None
    subj = {k: getattr(args, k) for k in ("subject_id", "sex", "stature_m", "mass_kg") if getattr(args, k) is not None}
    kw = {"sensor_map": smap, "subject_overrides": subj or None, "time_source": args.time_source, "rate_hz": args.rate_hz,
          "min_confidence": args.min_confidence}
    if args.fps is not None:
        kw["fps"] = args.fps
    if args.scale_m_per_unit is not None:
        kw["scale_m_per_unit"] = args.scale_m_per_unit
    return kw


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("convert", help=COMMANDS["convert"],
                              description=__doc__)
    p.add_argument("input", help="IMU recording: Marpino CSV, ppclmp IMU CSV, or MCAP")
    p.add_argument("output", help="output .mcap (or .csv for the project's IMU CSV)")
    p.add_argument("--encoding", choices=["ros2", "json", "protobuf"], default="ros2", help="MCAP message encoding (default ros2)")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a terminal)")
    p.add_argument("--force", action="store_true", help="replace OUTPUT even when it does not look like a ppclmp output")
    add_common_options(p)
    p.set_defaults(func=run)


def _bar(done: int, total: int) -> None:
    """A one-line progress bar on stderr (only on a terminal)."""
    frac = done / total if total else 1.0
    sys.stderr.write(f"\rppclmp convert: writing [{'#' * int(30 * frac):<30s}] {100 * frac:5.1f} % of {total} messages")
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(args) -> int:
    from .atomic import OutputSet

    outs = OutputSet(force=args.force, inputs=[args.input])
    target = outs.add(args.output, "OUTPUT")
    out = Path(args.output)
    if out.suffix.lower() not in (".mcap", ".csv"):
        print(f"ppclmp convert: warning: {args.output} does not end in .mcap; writing an MCAP file anyway "
              "(name it .mcap so that other tools recognise it, or .csv for the IMU CSV)", file=sys.stderr)
    rec = open_recording(args.input, **common_kwargs(args))
    if not rec.imus:
        raise IngestError(f"{args.input}: holds no IMU data to convert (keypoint files cannot become an IMU MCAP)")

    def render(tmp):
        if out.suffix.lower() == ".csv":
            write_imu_csv(tmp, rec, metadata={"generator": "ppclmp convert", "converted_from": str(args.input)})
        else:
            write_imu_mcap(tmp, rec, encoding=args.encoding, compression=args.compression,
                           metadata={"provenance": {"converted_from": str(args.input), "tool": "ppclmp convert"}},
                           progress=None if args.quiet or not sys.stderr.isatty() else _bar)

    target.render = render
    outs.commit()
    print(f"wrote {out}: " + ", ".join(f"{i.topic} ({i.side} {i.segment}, {i.n_samples} samples, {i.rate_hz:.6g} Hz)" for i in rec.imus))
    for w in rec.warnings:
        print(f"warning: {w}")
    return 0
