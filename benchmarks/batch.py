"""Patients per minute of `ppclmp batch` on a synthetic cohort: local process pool, sequential
(one process), and a 2-worker Dask LocalCluster on 127.0.0.1 (worker processes, no dashboard).

    PYTHONPATH=$PWD python benchmarks/batch.py [--patients 50] [--strides 6] [--modes pool,dask,sequential]

Each mode writes the whole cohort into a fresh folder (per patient: the full run — ingest,
events, initial conditions, predicted cycle, the fit — and its report, JSON and .rrd); the time
includes starting the workers (each loads the compiled model from numba's cache). The load
average before and after each mode is printed beside it: on a shared machine the other users'
work is in the numbers. One JSON line per mode on stdout, as it finishes.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

NO_DASHBOARD = {"dashboard_address": "127.0.0.1:0", "scheduler_kwargs": {"dashboard": False}}


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_mode(mode: str, manifest: Path, out: Path, workers: int) -> dict:
    from pipeline.batch import run_batch
    from pipeline.batch_manifest import load_inputs

    inputs = load_inputs(manifest)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    if mode == "dask":
        import distributed

        with distributed.LocalCluster(host="127.0.0.1", n_workers=workers, threads_per_worker=1, processes=True,
                                      **NO_DASHBOARD) as cluster:
            res = run_batch(inputs, out, scheduler=cluster.scheduler_address, progress=False)
    else:
        res = run_batch(inputs, out, jobs=1 if mode == "sequential" else workers, progress=False)
    wall = time.perf_counter() - t0
    n = res.n_patients
    return {"mode": mode, "workers": 1 if mode == "sequential" else workers, "patients": n, "ok": res.counts.get("ok", 0),
            "failed": res.counts.get("failed", 0), "wall_s": round(wall, 1), "patients_per_min": round(60.0 * n / wall, 2),
            "loadavg_1min_before": round(load0[0], 2), "loadavg_1min_after": round(os.getloadavg()[0], 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--patients", type=int, default=50)
    ap.add_argument("--strides", type=int, default=6, help="strides per synthetic walk (default 6, ~16 s of data)")
    ap.add_argument("--modes", default="pool,dask,sequential")
    ap.add_argument("--workers", type=int, default=2, help="pool processes and Dask workers (default 2)")
    ap.add_argument("--dir", default=None, help="work folder (default: a temporary one, removed after)")
    a = ap.parse_args(argv)
    from pipeline.batch_synthetic import cohort

    with tempfile.TemporaryDirectory(prefix="ppclmp-bench-batch-") as tmp:
        base = Path(a.dir or tmp)
        manifest = cohort(base / "cohort", a.patients, seed=0, n_strides=a.strides)
        print(json.dumps({"machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version()},
                          "patients": a.patients, "strides_per_walk": a.strides}), flush=True)
        for mode in a.modes.split(","):
            print(json.dumps(run_mode(mode, manifest, base / f"out-{mode}", a.workers)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
