"""Where the cold numba compile of a `ppclmp` command goes (issue 12: the one-time compile).

Runs the command in a fresh child process on an empty ``NUMBA_CACHE_DIR`` (as on a fresh install)
with a listener on numba's own events (``numba:compile`` — one per cache miss, i.e. per function and
type specialisation —, ``numba:run_pass`` — every compiler pass — and ``numba:llvm_lock`` — every
llvmlite call: LLVM IR parsing, linking, optimisation, machine code). The child's thread CPU time
between two events is charged to the innermost compile (self time: a callee's compile, nested in its
caller's type inference, is the callee's), split into

* ``typing``: the ``nopython_type_inference`` pass (with inlined ``inline='always'`` bodies typed again
  at each call site),
* ``llvm``: time inside the LLVM lock (IR building/linking/optimisation/codegen of the function's
  module, which links in every non-inlined callee's library and optimises it once more),
* ``parfor``: the parfor passes and the gufunc of a ``parallel=True`` function,
* ``other``: the rest (untyped passes, inlining ``inline_inlinables``, numba's lowering to IR, caching).

Prints one row per compiled function (sorted by self CPU), how many specialisations it got and its
options (inline / parallel / fastmath), then the totals and the child's CPU from getrusage.

    python benchmarks/compile_profile.py                       # `ppclmp run sample_data/synthetic_walk_ros2.mcap --quiet`
    python benchmarks/compile_profile.py --command simulate    # any ppclmp command line
    python benchmarks/compile_profile.py --top 15 --json /tmp/profile.json
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = f"run {REPO / 'sample_data' / 'synthetic_walk_ros2.mcap'} --quiet"
PARFOR_PASSES = ("parfor", "Parfor")


def _child(argv: list[str], out: str) -> int:
    """Run `ppclmp argv` here, recording numba's events; write them to `out` (JSON)."""
    from numba.core import event as ev

    rec = []  # (kind, start?, thread_cpu, wall, data)
    disp_info = {}
    clock = time.thread_time  # the compiler runs in the calling thread

    class L(ev.Listener):
        def on_start(self, e):
            rec.append((e.kind, 1, clock(), time.perf_counter(), _data(e)))

        def on_end(self, e):
            rec.append((e.kind, 0, clock(), time.perf_counter(), _data(e)))

    def _data(e):
        d = e.data
        if e.kind == "numba:compile":
            disp = d["dispatcher"]
            f = disp.py_func
            key = f"{f.__module__}.{f.__qualname__}"
            if key not in disp_info:
                opts = dict(getattr(disp, "targetoptions", {}) or {})
                inl = opts.get("inline", "never")
                disp_info[key] = {"inline": "cost model" if callable(inl) else str(inl),
                                  "parallel": bool(opts.get("parallel", False)),
                                  "fastmath": bool(opts.get("fastmath", False))}
            return {"fn": key, "sig": str(tuple(d["args"]))}
        if e.kind == "numba:run_pass":
            return {"pass": d["name"].split(" [")[0], "qualname": d["qualname"]}
        return None

    listener = L()
    for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
        ev.register(kind, listener)
    from pipeline.cli import main

    t0 = time.perf_counter()
    c0 = time.process_time()
    rc = main(argv)
    total_wall, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
        ev.unregister(kind, listener)
    with open(out, "w") as fh:
        json.dump({"rc": rc, "events": rec, "disp": disp_info, "wall": total_wall, "cpu": total_cpu}, fh)
    return rc


def _runtime() -> int:
    """CPU seconds of `simulate_lanes` over Table 1's 19,440 grid points (male 1.70 m 88 kg, 1 thread)
    and with the sampled trajectory (the fit's call), best of 3: the run-time cost of a compile policy."""
    import itertools

    import numpy as np

    from model import WALKING_IC
    from model.engine import simulate_lanes

    grid = np.array(list(itertools.product(range(5, 31, 5), range(-5, -31, -5), range(20, 46, 5), (-100, -150, -200),
                                           range(25, 276, 50), range(75, 276, 50))), dtype=float)
    rng = np.random.default_rng(1)
    walk = np.tile(WALKING_IC.as_array8(), (2000, 1))
    walk[:, :6] += rng.normal(0.0, 1.0, walk[:, :6].shape)
    simulate_lanes(True, 1.70, 88.0, grid[:8], threads=1)  # compile or load
    simulate_lanes(True, 1.70, 88.0, walk[:8], threads=1, sample_dt_s=0.01)
    for name, ic, kw in (("Table 1 grid, 19,440 lanes", grid, {}), ("walking default +- 1 deg, 2,000 lanes, sampled", walk,
                                                                     {"sample_dt_s": 0.01})):
        best = []
        for _ in range(3):

            p0 = time.process_time()
            r = simulate_lanes(True, 1.70, 88.0, ic, threads=1, **kw)
            best.append(time.process_time() - p0)
        print(f"{name}: {min(best):.3f} CPU-s (best of 3; {[round(b, 3) for b in best]}), valid {int(r.valid.sum())}, "
              f"load {os.getloadavg()[0]:.2f}")
    return 0


def analyse(data: dict) -> tuple[dict, dict]:
    """Per function: self CPU split by category, specialisations; totals per category."""
    rows = defaultdict(lambda: {"typing": 0.0, "llvm": 0.0, "parfor": 0.0, "other": 0.0, "sigs": set(), "wall": 0.0,
                                "passes": defaultdict(float)})
    comp, passes = [], []  # stacks
    by_pass = defaultdict(float)
    llvm = 0
    last_cpu = last_wall = None
    for kind, start, cpu, wall, d in data["events"]:
        if comp and last_cpu is not None:
            fn = comp[-1]
            dt, dw = cpu - last_cpu, wall - last_wall
            if llvm:
                cat = "llvm"
            elif passes and (any(s in passes[-1]["pass"] for s in PARFOR_PASSES) or "parfor" in passes[-1]["qualname"]):
                cat = "parfor"
            elif passes and passes[-1]["pass"] == "nopython_type_inference":
                cat = "typing"
            else:
                cat = "other"
            if passes and "__numba_parfor_gufunc" in passes[-1]["qualname"]:
                cat = "parfor"
            rows[fn][cat] += dt
            rows[fn]["wall"] += dw
            pname = ("llvm:" if llvm else "") + (passes[-1]["pass"] if passes else "(outside passes)")
            by_pass[pname] += dt
            rows[fn]["passes"][pname] += dt
        last_cpu, last_wall = cpu, wall
        if kind == "numba:compile":
            if start:
                comp.append(d["fn"])
                rows[d["fn"]]["sigs"].add(d["sig"])
            else:
                comp.pop()
        elif kind == "numba:run_pass":
            if start:
                passes.append(d)
            else:
                passes.pop()
        elif kind == "numba:llvm_lock":
            llvm += 1 if start else -1
    totals = defaultdict(float)
    for r in rows.values():
        for k in ("typing", "llvm", "parfor", "other", "wall"):
            totals[k] += r[k]
    totals["by_pass"] = dict(sorted(by_pass.items(), key=lambda kv: -kv[1]))
    return rows, totals


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--command", default=DEFAULT, help="the ppclmp command line (default: run on the ROS 2 sample)")
    ap.add_argument("--top", type=int, default=40, help="rows to print (by self CPU)")
    ap.add_argument("--cache", default=None, help="NUMBA_CACHE_DIR (default: a new empty folder)")
    ap.add_argument("--json", default=None, help="also write the per-function table here")
    ap.add_argument("--passes", type=int, default=0, help="also print each of the top rows' N costliest compiler passes")
    ap.add_argument("--runtime", action="store_true",
                    help="instead: the engine's CPU time on Table 1's grid for one subject (1 thread, best of 3; warm cache)")
    ap.add_argument("--child", nargs=2, metavar=("OUT", "ARGV"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return _child(shlex.split(a.child[1]), a.child[0])
    if a.runtime:
        return _runtime()

    cache = a.cache or tempfile.mkdtemp(prefix="ppclmp-compile-profile-")
    out = tempfile.mktemp(prefix="ppclmp-compile-events-", suffix=".json")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO))
    load0 = os.getloadavg()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, __file__, "--child", out, a.command], env=env, cwd=REPO,
                       stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    load1 = os.getloadavg()
    if p.returncode != 0 and not os.path.exists(out):
        print(f"compile_profile: the child failed (exit {p.returncode})", file=sys.stderr)
        return 1
    data = json.loads(Path(out).read_text())
    os.unlink(out)
    rows, totals = analyse(data)
    disp = data["disp"]
    print(f"ppclmp {a.command}  (exit {data['rc']})")
    print(f"cache {cache}; {os.cpu_count()} cores; load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end")
    print(f"child process: {wall:.1f} s wall, {cpu:.1f} CPU-s (getrusage children); the command itself "
          f"{data['wall']:.1f} s wall, {data['cpu']:.1f} CPU-s")
    comp_cpu = sum(totals[k] for k in ("typing", "llvm", "parfor", "other"))
    print(f"numba compiling: {comp_cpu:.1f} CPU-s ({totals['wall']:.1f} s wall) in {len(rows)} functions, "
          f"{sum(len(r['sigs']) for r in rows.values())} specialisations: typing {totals['typing']:.1f}, "
          f"LLVM {totals['llvm']:.1f}, parfor {totals['parfor']:.1f}, other {totals['other']:.1f} CPU-s\n")
    order = sorted(rows, key=lambda k: -sum(rows[k][c] for c in ("typing", "llvm", "parfor", "other")))
    print("| function | specialisations | options | self CPU s | typing | LLVM | parfor | other |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    table = []
    for k in order:
        r = rows[k]
        s = sum(r[c] for c in ("typing", "llvm", "parfor", "other"))
        info = disp.get(k, {})
        opts = ",".join(x for x in (("parallel" if info.get("parallel") else ""), ("fastmath" if info.get("fastmath") else ""),
                                    (f"inline={info['inline']}" if info.get("inline") not in (None, "never") else "")) if x)
        top_passes = sorted(r["passes"].items(), key=lambda kv: -kv[1])
        table.append({"function": k, "specialisations": len(r["sigs"]), "signatures": sorted(r["sigs"]), "options": opts,
                      "self_cpu_s": s, **{c: r[c] for c in ("typing", "llvm", "parfor", "other")},
                      "passes": dict(top_passes)})
        if len(table) <= a.top:
            print(f"| `{k}` | {len(r['sigs'])} | {opts or '-'} | {s:.2f} | {r['typing']:.2f} | {r['llvm']:.2f} | "
                  f"{r['parfor']:.2f} | {r['other']:.2f} |")
    if a.passes:
        print(f"\nthe top rows' {a.passes} costliest passes (CPU-s):")
        for t in table[:a.top]:
            print(f"  {t['function']}: " + ", ".join(f"{n} {v:.2f}" for n, v in list(t["passes"].items())[:a.passes]))
    print("\ncompile CPU by compiler pass (llvm: inside the LLVM lock), top 12:")
    for name, v in list(totals["by_pass"].items())[:12]:
        print(f"  {v:7.2f}  {name}")
    multi = [t for t in table if t["specialisations"] > 1]
    if multi:
        print("\nfunctions with more than one specialisation:")
        for t in multi:
            print(f"  {t['function']}: " + " | ".join(t["signatures"]))
    if a.json:
        Path(a.json).write_text(json.dumps({"command": a.command, "wall_s": wall, "cpu_s": cpu, "load": [load0, load1],
                                            "totals": totals, "functions": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
