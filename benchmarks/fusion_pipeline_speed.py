"""Wall time and peak memory of a long two-shank log through decode, events and filtering
(issue 12: a 20-minute 200 Hz two-shank recording in ≤ 4 s warm; a 60-minute one under 150 MB peak).

    python3 benchmarks/fusion_pipeline_speed.py [--minutes 20] [--rate-hz 200] [--repeat 2] [--log FILE]

Writes a two-shank ROS 2 IMU MCAP (`benchmarks/ingest_read.py`'s log: a synthetic 20-stride walk
with standing, tiled) into a temporary folder, then in a fresh process per repeat (imports not
timed: they are the import benchmark's business; numba's import included in them, the loading of its
cached kernels not) times `ingest.open_recording` (decode),
`fusion.recording.detect_events` (events + strides) and `ShankKalman().fit` (forward + RTS) of both
shanks, and prints each part, the total, real-time factor and the process's peak RSS (VmHWM), and
the peak of each stage alone (VmHWM reset through /proc/self/clear_refs before it, where Linux allows;
what the stage holds at its end stays resident into the next one).

Two filter paths side by side, each repeat in its own process: ``whole`` (`ShankKalman.fit`: the
per-sample smoothed kinematics of the whole log, what `ppclmp run` uses for its plots) and
``windows`` (`ShankKalman.fit_windows` at the right toe-offs: blocks of 32768 samples, only the
windows around the toe-offs kept — ±`ToeOffEstimator.reads_within_s()`, 0.17 s —, what
`fusion.recording.estimate_initial_conditions` uses; the same numbers there). ``--kernels`` picks
the filter's implementation (`fusion.shank_kf.KERNELS`: numpy by default, numba). Then ``events-cli``: the peak of a whole `ppclmp events LOG -o FILE` process
(it imports neither numba nor the model).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))


def _reset_peak() -> bool:
    """Reset this process's VmHWM to its current RSS (Linux ≥ 4.0: write 5 to clear_refs)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def events_cli(path: str) -> dict:
    from ingest_read import peak_rss_mb

    from pipeline.cli import main

    out = Path(tempfile.mkdtemp()) / "events.txt"
    t0, c0 = time.perf_counter(), time.process_time()
    rc = main(["events", path, "-o", str(out)])
    return {"rc": rc, "total_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "peak_rss_mb": peak_rss_mb(),
            "lines": len(out.read_text().splitlines())}


def child(path: str, mode: str = "whole", kernels: str = "numpy") -> dict:
    import fusion.shank_kf as skf

    skf.KERNELS = kernels
    if kernels == "numba":
        import fusion._kalman_scan  # noqa: F401  (numba: an import like the others; loading the cached kernels is timed)
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.recording import detect_events
    from fusion.shank_kf import ShankKalman
    from ingest import open_recording
    from ingest_read import peak_rss_mb

    base = peak_rss_mb()
    stage_peaks = {}
    c0, t0 = time.process_time(), time.perf_counter()
    rec = open_recording(path)
    t1 = time.perf_counter()
    stage_peaks["decode"] = peak_rss_mb()
    overall = stage_peaks["decode"]
    resets = _reset_peak()
    ev = detect_events(rec)
    t2 = time.perf_counter()
    stage_peaks["events"] = peak_rss_mb()
    overall = max(overall, stage_peaks["events"])
    _reset_peak()
    right_to = [e.t_s for e in ev.events if e.valid and e.side == "right" and e.name == "toe_off"]
    window = ToeOffEstimator().reads_within_s()  # as fusion.recording.estimate_initial_conditions
    for imu in rec.imus:
        if imu.segment == "shank":
            if mode == "windows":
                ShankKalman().fit_windows(imu, right_to, window_s=window)
            else:
                ShankKalman().fit(imu, keep_filtered=False)
    t3, c3 = time.perf_counter(), time.process_time()
    stage_peaks["filter"] = peak_rss_mb()
    overall = max(overall, stage_peaks["filter"])
    n = sum(i.n_samples for i in rec.imus)
    return {"decode_s": t1 - t0, "events_s": t2 - t1, "filter_s": t3 - t2, "total_s": t3 - t0, "cpu_s": c3 - c0, "samples": n,
            "duration_s": float(rec.imus[0].time_s[-1] - rec.imus[0].time_s[0]), "events": len(ev.events),
            "peak_rss_mb": overall if resets else peak_rss_mb(), "rss_after_imports_mb": base,
            "stage_peak_rss_mb": stage_peaks if resets else None, "numba_imported": "numba" in sys.modules}


def child_stream(path: str, kernels: str = "numpy") -> dict:
    """``stream``: the same events and toe-off windows as ``windows``, one sensor in memory at a time
    (`ingest.iter_imu_recordings`: an MCAP decoded once per sensor): each shank's events as it is
    read, the right shank's windows at once, a shank read before the right one read again after."""
    import fusion.shank_kf as skf

    skf.KERNELS = kernels
    if kernels == "numba":
        import fusion._kalman_scan  # noqa: F401
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.recording import detect_events
    from fusion.shank_kf import ShankKalman
    from ingest import iter_imu_recordings
    from ingest_read import peak_rss_mb

    base = peak_rss_mb()
    resets = _reset_peak()
    c0, t0 = time.process_time(), time.perf_counter()
    window = ToeOffEstimator().reads_within_s()
    events, right_to, pending, n, dur = [], None, [], 0, 0.0
    secs = {"decode": 0.0, "events": 0.0, "filter": 0.0}
    peaks = {"decode": 0.0, "events": 0.0, "filter": 0.0}

    def stage(name, fn):
        _reset_peak()
        ta = time.perf_counter()
        out = fn()
        secs[name] += time.perf_counter() - ta
        peaks[name] = max(peaks[name], peak_rss_mb())
        return out

    def passes(sensors=None):
        it = iter_imu_recordings(path, sensors=sensors)
        while (rec := stage("decode", lambda: next(it, None))) is not None:
            yield rec
            del rec

    i = -1
    for rec in passes():  # not enumerate(): its result tuple holds the last sensor while the next one is decoded
        i += 1
        imu = rec.imus[0]
        if imu.segment != "shank":
            continue
        ev = stage("events", lambda: detect_events(rec).events)
        events += ev
        n += imu.n_samples
        dur = float(imu.time_s[-1] - imu.time_s[0])
        if imu.side == "right":
            right_to = [e.t_s for e in ev if e.valid and e.side == "right" and e.name == "toe_off"]
        if right_to is None:
            pending.append(i)
        else:
            stage("filter", lambda: ShankKalman().fit_windows(imu, right_to, window_s=window))
        del rec, imu, ev
    for rec in passes(pending):
        stage("filter", lambda: ShankKalman().fit_windows(rec.imus[0], right_to, window_s=window))
        del rec
    t3, c3 = time.perf_counter(), time.process_time()
    return {"decode_s": secs["decode"], "events_s": secs["events"], "filter_s": secs["filter"], "total_s": t3 - t0, "cpu_s": c3 - c0,
            "samples": n, "duration_s": dur, "events": len(events), "peak_rss_mb": max(peaks.values()) if resets else peak_rss_mb(),
            "rss_after_imports_mb": base, "stage_peak_rss_mb": peaks if resets else None, "numba_imported": "numba" in sys.modules,
            "passes": i + 1 + len(pending)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--rate-hz", type=float, default=200.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--log", help="use this two-shank MCAP (written there first if it does not exist) instead of a temporary one")
    ap.add_argument("--modes", default="whole,windows,stream,events-cli", help="comma-separated: whole, windows, stream, events-cli")
    ap.add_argument("--kernels", default="numpy", help="comma-separated filter kernels (fusion.shank_kf.KERNELS): numpy, numba")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="whole", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        run = {"events-cli": lambda: events_cli(args.child), "stream": lambda: child_stream(args.child, args.kernels)}.get(
            args.mode, lambda: child(args.child, args.mode, args.kernels))
        print(json.dumps(run()))
        return 0
    from ingest_read import make_log

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.log) if args.log else Path(tmp) / "long.mcap"
        t = time.perf_counter()
        if not path.exists():  # --log FILE is written on the first run and reused after
            make_log(path, args.minutes, args.rate_hz)
        print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs",
              file=sys.stderr)
        print(f"log: {args.minutes:g} min, 2 shanks at {args.rate_hz:g} Hz, {path.stat().st_size / 1e6:.1f} MB (written in "
              f"{time.perf_counter() - t:.1f} s)", file=sys.stderr)
        rows = []
        runs = [(m, k) for m in args.modes.split(",") for k in (args.kernels.split(",") if m != "events-cli" else ["–"])]
        for mode, kern in runs:
            label = mode if kern == "–" else f"{mode} ({kern})"
            for i in range(args.repeat):
                out = subprocess.run([sys.executable, __file__, "--child", str(path), "--mode", mode, "--kernels", kern if kern != "–" else "numpy"],
                                     check=True, capture_output=True, text=True).stdout
                r = json.loads(out.strip().splitlines()[-1])
                rows.append((label, r))
                _print_run(label, i, r)
        print("\n| path (filter kernels) | total s | CPU s | x real time | peak RSS MB | after imports MB | decode / events / filter peak MB |")
        print("|---|---|---|---|---|---|---|")
        for mode, r in rows:
            st = r.get("stage_peak_rss_mb") or {}
            rt = f"{r['duration_s'] / r['total_s']:.0f}" if "duration_s" in r else "–"
            print(f"| {mode} | {r['total_s']:.2f} | {r['cpu_s']:.2f} | {rt} | {r['peak_rss_mb']:.0f} | {r.get('rss_after_imports_mb', float('nan')):.0f} | "
                  + (" / ".join(f"{st[k]:.0f}" for k in ("decode", "events", "filter")) if st else "–") + " |")
    return 0


def _print_run(mode: str, i: int, r: dict) -> None:
    if mode.startswith("events-cli"):
        print(f"{mode} run {i + 1}: ppclmp events {r['total_s']:.2f} s (CPU {r['cpu_s']:.2f} s, exit {r['rc']}), {r['lines']} lines; "
              f"peak RSS {r['peak_rss_mb']:.0f} MB (imports included)")
        return
    if mode.startswith("stream"):
        print(f"{mode} run {i + 1}: {r['passes']} passes over the file: decode {r['decode_s']:.2f} s, events {r['events_s']:.2f} s, "
              f"filter {r['filter_s']:.2f} s, total {r['total_s']:.2f} s = {r['duration_s'] / r['total_s']:.0f}x real time "
              f"(CPU {r['cpu_s']:.2f} s); {r['events']} events; peak RSS {r['peak_rss_mb']:.0f} MB (after imports {r['rss_after_imports_mb']:.0f} MB)")
        if r["stage_peak_rss_mb"]:
            print("  peak RSS by stage: " + ", ".join(f"{k} {v:.0f} MB" for k, v in r["stage_peak_rss_mb"].items()))
        return
    print(f"{mode} run {i + 1}: decode {r['decode_s']:.2f} s, events {r['events_s']:.2f} s, filter {r['filter_s']:.2f} s, "
          f"total {r['total_s']:.2f} s = {r['duration_s'] / r['total_s']:.0f}x real time (CPU {r['cpu_s']:.2f} s); {r['events']} events; "
          f"peak RSS {r['peak_rss_mb']:.0f} MB (after imports {r['rss_after_imports_mb']:.0f} MB); numba imported: {r['numba_imported']}")
    if r["stage_peak_rss_mb"]:
        print("  peak RSS by stage: " + ", ".join(f"{k} {v:.0f} MB" for k, v in r["stage_peak_rss_mb"].items()))


if __name__ == "__main__":
    sys.exit(main())
