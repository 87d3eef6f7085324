"""Speed of filter + events over a 1-hour, 200 Hz, two-shank log, as a multiple of real time,
beside a plain per-sample filterpy loop (KalmanFilter.predict/update + filterpy's rts_smoother) on
the same data.

    python3 benchmarks/fusion_speed.py [--hours 1] [--rate 200] [--filterpy-minutes 60]

The log is `ingest.synthetic.synthesize_walk` (≈5 min of walking between 3 s standing periods)
repeated to fill the duration (bouts of walking separated by standing). `--filterpy-minutes` < the
log length times filterpy on that first part only and scales it (said in the output).
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fusion.events import GyroEventDetector  # noqa: E402
from fusion.shank_kf import ShankKalman  # noqa: E402
from fusion.strides import strides_from_events, summarize  # noqa: E402
from ingest.records import ImuRecording  # noqa: E402
from ingest.synthetic import synthesize_walk  # noqa: E402


def make_log(hours: float, rate: float) -> dict[str, ImuRecording]:
    bout = synthesize_walk(n_strides=250, rate_hz=rate, seed=0).recording
    reps = int(np.ceil(hours * 3600 / bout.imus[0].duration_s))
    out = {}
    for imu in bout.imus:
        n = imu.n_samples
        t = np.arange(n * reps) / rate
        out[imu.side] = ImuRecording(imu.topic, imu.side, "shank", t, np.tile(imu.gyro_rad_s, (reps, 1)),
                                     np.tile(imu.acc_m_s2, (reps, 1)), ml_axis=imu.ml_axis, ml_sign=imu.ml_sign,
                                     long_axis=imu.long_axis, long_sign=imu.long_sign)
    return out


def ours(imus) -> tuple[float, int]:
    t0 = time.perf_counter()
    n_ev = 0
    for imu in imus.values():
        ShankKalman().fit(imu)
        ev = GyroEventDetector().detect(imu).events_
        summarize(strides_from_events(ev.events, imu.side), imu.side)
        n_ev += len(ev.events)
    return time.perf_counter() - t0, n_ev


def filterpy_loop(imus, n_max: int) -> float:
    from filterpy.kalman import rts_smoother

    t0 = time.perf_counter()
    for imu in imus.values():
        kal = ShankKalman()
        prep = kal.prepare(imu)
        kf = kal.filterpy_filter(prep["dt"], prep["x0"], prep["P0"])
        H, R = kf.H.copy(), kf.R.copy()
        Hg, Rg = H[:1], R[:1, :1]
        xs, Ps = [], []
        g_all, a_all = prep["gyro"][:n_max], prep["z_acc"][:n_max]
        for k in range(g_all.size):
            if k:
                kf.predict()
            a = a_all[k]
            if a == a:
                R[1, 1] = prep["r_acc"][k]
                kf.update(np.array([[g_all[k]], [a]]), R=R, H=H)
            else:
                kf.update(np.array([[g_all[k]]]), R=Rg, H=Hg)
            xs.append(kf.x.copy())
            Ps.append(kf.P.copy())
        n = len(xs)
        rts_smoother(np.array(xs), np.array(Ps), [kf.F] * n, [kf.Q] * n)
        GyroEventDetector().detect(imu)  # same event step as ours (vectorised already)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--filterpy-minutes", type=float, default=120.0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    imus = make_log(args.hours, args.rate)
    n = imus["right"].n_samples
    dur = imus["right"].duration_s
    print(f"log: 2 shanks × {n} samples at {args.rate:.0f} Hz = {dur / 3600:.2f} h (built in {time.perf_counter() - t0:.1f} s); "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}")
    el, n_ev = ours(imus)
    print(f"fusion (ShankKalman forward + RTS, GyroEventDetector, strides), both shanks: {el:.2f} s "
          f"= {dur / el:.0f}× real time ({n_ev} events, {el / (2 * n) * 1e6:.2f} µs per sample per shank)")
    n_fp = min(n, int(args.filterpy_minutes * 60 * args.rate))
    el_fp = filterpy_loop(imus, n_fp)
    scale = n / n_fp
    el_fp_full = el_fp * scale if n_fp < n else el_fp
    note = f" (measured on the first {n_fp / args.rate / 60:.0f} min and scaled ×{scale:.2f})" if n_fp < n else ""
    print(f"per-sample filterpy loop (KalmanFilter predict/update + rts_smoother, same events), both shanks: {el_fp_full:.1f} s{note} "
          f"= {dur / el_fp_full:.0f}× real time")
    print(f"speed-up: {el_fp_full / el:.1f}×  (1-min load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; "
          "both timings share the machine with whatever else runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
