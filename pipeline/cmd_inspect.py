"""`ppclmp inspect RECORDING [--json]`: what a recording holds, per sensor, and what is wrong with it.

Exit status: 0 for an intact file; 1 when the file is damaged (truncated, corrupt chunks skipped)
but something was recovered — the report is still printed and one warning line goes to stderr;
2 (from the CLI's error handling) when nothing can be read.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys

from ingest import open_recording
from ingest.records import Recording

from .commands import COMMANDS
from .cmd_convert import add_common_options, common_kwargs
from .options import add_output_options


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("inspect", help=COMMANDS["inspect"],
                              description=__doc__.split("\n\n")[0])
    p.add_argument("recording", help="an .mcap file or rosbag2 folder, IMU .csv, .trc, keypoint .json or OpenPose folder")
    p.add_argument("--json", action="store_true", help="print one JSON object (sensors, metadata, warnings) instead of text")
    add_common_options(p)
    add_output_options(p)
    p.set_defaults(func=run)


def _num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


def report(rec: Recording) -> dict:
    """The inspect report as a JSON-ready dict."""
    sensors = []
    for imu in rec.imus:
        axes = "xyz"
        sensors.append({
            "topic": imu.topic, "frame_id": imu.frame_id, "side": imu.side, "segment": imu.segment,
            "n_samples": imu.n_samples, "rate_hz": _num(imu.rate_hz), "duration_s": _num(imu.duration_s),
            "start_s": _num(float(imu.time_s[0])) if imu.n_samples else None,
            "time_source": imu.time_source,
            "units": {"gyro": "rad/s", "acc": "m/s2", "input_gyro": imu.input_units.get("gyro"), "input_acc": imu.input_units.get("acc"),
                      "units_source": imu.input_units.get("units_source")},
            "axis_mapping": {"ml_axis": axes[imu.ml_axis], "ml_sign": int(imu.ml_sign), "long_axis": axes[imu.long_axis],
                             "long_sign": int(imu.long_sign), "source": imu.axis_source,
                             "sagittal_gyro": f"{'+' if imu.ml_sign > 0 else '-'}gyro_{axes[imu.ml_axis]}"},
            "problems": imu.problems, "warnings": imu.warnings,
        })
    kp = None
    if rec.keypoints is not None:
        k = rec.keypoints
        n = int(k.time_s.size)
        kp = {"names": k.names, "n_frames": n, "rate_hz": _num(float((n - 1) / (k.time_s[-1] - k.time_s[0])) if n > 1 else None),
              "duration_s": _num(float(k.time_s[-1] - k.time_s[0]) if n else 0.0), "walking_direction": k.walking_direction,
              "scale_m_per_unit": k.scale_m_per_unit,
              "masked": {nm: int(k.mask[:, i].sum()) for i, nm in enumerate(k.names)}}
    return {
        "path": rec.path, "format": rec.metadata.get("format"), "time_origin": rec.origin().to_dict(),
        "sensors": sensors, "keypoints": kp,
        "subject": dataclasses.asdict(rec.subject), "metadata": rec.metadata,
        "channels": {name: {"n_samples": int(v[1].shape[0])} for name, v in rec.channels.items()},
        "warnings": rec.warnings, "damage": rec.damage,
    }


def _text(rep: dict) -> str:
    o = rep["time_origin"]
    out = [f"{rep['path']}  ({rep['format']})",
           f"times: {o['t_s']} (s), starting at {o['start_ns'] / 1e9:.3f}" + (f" = {o['start_utc']}" if o.get("start_utc") else "")
           + (f"; header stamps + {o['header_offset_ns'] / 1e6:.3f} ms" if o.get("header_offset_ns") is not None else "")]
    s = rep["subject"]
    out.append("subject: " + ", ".join(f"{k}={v}" for k, v in s.items() if v is not None) if any(v is not None for v in s.values())
               else "subject: (no metadata)")
    for x in rep["sensors"]:
        am, u = x["axis_mapping"], x["units"]
        out.append(f"sensor {x['topic']}: {x['side']} {x['segment']}, {x['n_samples']} samples, {x['rate_hz']:.6g} Hz, "
                   f"{x['duration_s']:.3f} s, time from {x['time_source']}")
        out.append(f"    units: gyro {u['input_gyro']} -> rad/s, acc {u['input_acc']} -> m/s2 ({u['units_source']})")
        out.append(f"    axes: sagittal = {am['sagittal_gyro']} ({am['source']}), long axis {'+' if am['long_sign'] > 0 else '-'}{am['long_axis']}")
        probs = {k: v for k, v in x["problems"].items() if v and k != "resampled"}
        out.append("    problems: " + (", ".join(f"{k}={v}" for k, v in probs.items()) if probs else "none")
                   + ("; resampled onto a uniform grid" if x["problems"].get("resampled") else ""))
    if rep["keypoints"]:
        k = rep["keypoints"]
        out.append(f"keypoints: {len(k['names'])} points ({', '.join(k['names'])}), {k['n_frames']} frames, "
                   f"{(k['rate_hz'] or 0):.6g} Hz, walking {k['walking_direction']}, scale {k['scale_m_per_unit']:.6g} m/unit")
    for name, c in rep["channels"].items():
        out.append(f"channel {name}: {c['n_samples']} samples")
    md = {k: v for k, v in rep["metadata"].items() if k != "format" and not k.startswith("ppclmp.sensors.")}
    for k, v in md.items():
        v = str(v)
        out.append(f"metadata {k}: {v if len(v) <= 100 else v[:97] + '...'}")
    out += [f"warning: {w}" for w in rep["warnings"]]
    return "\n".join(out)


def run(args) -> int:
    from ingest.open import detect_format

    from .atomic import STDOUT, OutputSet
    from .options import generator

    outs = OutputSet(force=args.force, inputs=[args.recording])
    out = outs.add(args.output or STDOUT, "-o/--output")

    def emit(text: str) -> None:
        out.render = lambda path: path.write_text(text + "\n")
        outs.commit()

    if detect_format(args.recording) == "video":
        from ingest.video import video_info

        v = dataclasses.asdict(video_info(args.recording))
        if args.json:
            emit(json.dumps({"generator": generator(), "path": args.recording, "format": "video",
                              "time_origin": {"source": "video_frames", "start_ns": 0, "start_s": 0.0, "unit": "s", "t_s": "frame index / fps"},
                              "sensors": [], "keypoints": None, "video": v,
                              "metadata": {}, "warnings": []}, indent=2))
        else:
            emit(f"{args.recording}  (video): {v['width']}x{v['height']}, {v['fps']:.6g} fps, {v['n_frames']} frames; "
                  f"no IMU or keypoints yet: track coloured markers (ingest.video) or extract a pose (ppclmp[pose])")
        return 0
    rec = open_recording(args.recording, recover=True, **common_kwargs(args))
    rep = report(rec)
    emit(json.dumps({"generator": generator(), **rep}, indent=2, default=str) if args.json else _text(rep))
    if rec.damage:
        print(f"ppclmp inspect: warning: {rec.damage[0]}" + (f" (+{len(rec.damage) - 1} more)" if len(rec.damage) > 1 else ""), file=sys.stderr)
        return 1
    return 0
