"""Time to log a long recording's Rerun overlays against the time to process it (issue 13: under 10 %).

    python benchmarks/rerun_overlays.py [--hours 1] [--rate 200] [--keep FILE.rrd]

The log: `ingest.synthetic.synthesize_walk` (250 strides between 3 s standing periods) repeated to
fill the duration, two shank IMUs at ``--rate`` Hz, written as a ROS 2 MCAP (not timed). Then

* processing: `pipeline.run.run_recording` on the MCAP (read, events, shank Kalman smoother,
  toe-off initial conditions, predicted cycle, the fit) — what `ppclmp run` does before writing;
* overlays: `pipeline.rerun_view.log_recording` into an .rrd file through `pipeline.rerun_sink.emit`
  (what `ppclmp run --rerun FILE.rrd` adds): raw and filtered rates and angles, every stride's model
  and residual, event markers, stride validity, the text log, the stick figure on the recording's
  clock (50 frames per stride) and the gait-cycle timeline — file written, flushed and closed.

Prints both times, their ratio, the rows logged and the file size. A benchmark, not a test.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ingest.mcap_write import write_imu_mcap  # noqa: E402
from ingest.records import ImuRecording, Recording  # noqa: E402
from ingest.synthetic import synthesize_walk  # noqa: E402


def make_recording(hours: float, rate: float) -> Recording:
    bout = synthesize_walk(n_strides=250, rate_hz=rate, seed=0).recording
    reps = int(np.ceil(hours * 3600 / bout.imus[0].duration_s))
    imus = []
    for imu in bout.imus:
        n = imu.n_samples
        t = np.arange(n * reps) / rate
        imus.append(ImuRecording(imu.topic, imu.side, imu.segment, t, np.tile(imu.gyro_rad_s, (reps, 1)),
                                 np.tile(imu.acc_m_s2, (reps, 1)), ml_axis=imu.ml_axis, ml_sign=imu.ml_sign,
                                 long_axis=imu.long_axis, long_sign=imu.long_sign))
    return Recording(path="synthetic-long", imus=imus, subject=bout.subject, metadata=dict(bout.metadata))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--keep", metavar="FILE.rrd", help="keep the .rrd here (default: a temporary file)")
    a = ap.parse_args()
    os.environ.setdefault("XDG_CONFIG_HOME", tempfile.mkdtemp(prefix="ppclmp-rerun-cfg-"))  # no Rerun state of the user's touched
    from pipeline.rerun_sink import emit
    from pipeline.rerun_view import log_recording, recording_segments, run_blueprint
    from pipeline.run import run_recording

    with tempfile.TemporaryDirectory() as d:
        mcap = Path(d) / "long.mcap"
        t0 = time.perf_counter()
        rec = make_recording(a.hours, a.rate)
        write_imu_mcap(mcap, rec, start_time_ns=1_700_000_000 * 10**9)
        dur = rec.imus[0].time_s[-1]
        print(f"log: {dur / 3600:.2f} h, {len(rec.imus)} shank IMUs at {a.rate:g} Hz, {sum(i.n_samples for i in rec.imus):,} samples "
              f"({mcap.stat().st_size / 2**20:.0f} MiB MCAP, written in {time.perf_counter() - t0:.0f} s)", flush=True)
        from model import WALKING_IC, simulate_lanes

        simulate_lanes(True, 1.70, 88.0, WALKING_IC.as_array8()[None])  # the engine's compile is not processing time
        t0 = time.perf_counter()
        res = run_recording(str(mcap))
        t_proc = time.perf_counter() - t0
        n_str = sum(1 for s in res.events.strides if s.valid)
        print(f"processing (run_recording): {t_proc:.1f} s — {len(res.events.events):,} events, {n_str:,} valid strides, "
              f"fit {'converged' if res.fit is not None and res.fit.converged else 'not converged'}", flush=True)
        out = Path(a.keep) if a.keep else Path(d) / "long.rrd"
        holder = {}
        t0 = time.perf_counter()
        bp = run_blueprint(recording_segments(res))
        emit(("save", out), bp, lambda r: holder.setdefault("view", log_recording(r, res)))
        t_log = time.perf_counter() - t0
        view = holder["view"]
        rows = sum(view.rows.values())
        print(f"overlays (log_recording → .rrd): {t_log:.1f} s — {rows:,} rows on {len(view.rows)} entities, "
              f"{len(view.strides):,} strides overlaid, file {out.stat().st_size / 2**20:.0f} MiB", flush=True)
        ratio = t_log / t_proc
        print(f"ratio: {100 * ratio:.1f} % of the processing time (goal < 10 %: {'met' if ratio < 0.10 else 'NOT met'})")
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
              f"numpy {np.__version__}, rerun-sdk {__import__('rerun').__version__}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
