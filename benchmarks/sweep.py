"""Engine vs reference path, and the full Table 1 sweep (issue #3).

    python benchmarks/sweep.py [--n 200] [--threads 2] [--no-grid]

Prints, in one run:
1. cycles per second of `simulate_cycle` (the reference path, default arguments) and of
   `model.engine.simulate_lanes` on the same n seeded combinations (Table 1 grid initial
   conditions × Table 1 subjects), their ratio, and the largest disagreement (deg, deg/s, ms, verdicts);
2. the wall time and cycles/s of the whole Table 1 grid: 6·6·6·3·6·5 = 19,440 initial conditions ×
   2 sexes × 3 statures × 3 masses = 349,920 cycles;
3. the flop count per cycle (counted by hand from model/kernels.py per right-hand-side evaluation and
   per Dormand–Prince step, times the engine's own evaluation counters) and the fraction of this
   machine's peak (measured as numpy/OpenBLAS dgemm on the same threads).
The machine may be shared: the load average is printed with the timings.
"""
from __future__ import annotations

import argparse
import itertools
import os
import time

import numpy as np

from model import InitialConditions, Subject, simulate_cycle
from model.engine import REASON_CODES, simulate_lanes

STATURES, MASSES = (1.51, 1.70, 1.88), (51.0, 88.0, 125.0)
TABLE1_IC = np.array(list(itertools.product(range(5, 31, 5), range(-5, -31, -5), range(20, 46, 5), (-100, -150, -200),
                                            range(25, 276, 50), range(75, 276, 50))), dtype=float)

# Flops counted by hand in model/kernels.py / model/engine.py (+, −, ×, ÷ each 1; sin/cos counted apart):
FLOPS_SS_RHS, TRIG_SS_RHS = 81, 8     # stance_accel 26, swing torques 8, swing mass/bias 28, 2×2 solve 13, ankle 6
FLOPS_DS_RHS, TRIG_DS_RHS = 351, 10   # ds_system 175, torques 17, Baumgarte 28, LDLᵀ + 3 solves 63, Schur 68
FLOPS_STEP = 540                      # DP5 stage sums 280, solution 104, error norm 155 (per attempted step ≈ accepted)
FLOPS_SS_EVENTS, TRIG_SS_EVENTS = 30, 8   # heel and toe heights, per accepted step
FLOPS_DS_EVENTS, TRIG_DS_EVENTS = 60, 6   # trailing toe force (the solve is reused), per accepted step
TRIG_AS_FLOPS = 20                    # a libm sin/cos ≈ 4 ns here ≈ 15–20 flop-times of scalar code


def combinations(n, seed=3):
    rng = np.random.default_rng(seed)
    ic = TABLE1_IC[rng.choice(len(TABLE1_IC), n)]
    return rng.random(n) < 0.5, rng.choice(STATURES, n), rng.choice(MASSES, n), ic


def reference(male, st, ma, ic):
    out = []
    t = time.perf_counter()
    for k in range(len(ic)):
        subj = Subject("male" if male[k] else "female", float(st[k]), float(ma[k]))
        out.append(simulate_cycle(subj, InitialConditions.from_array(ic[k])))
    return out, time.perf_counter() - t


def disagreement(lanes, refs):
    worst_th = worst_dth = worst_t = 0.0
    verdicts = 0
    names = lanes.reason_names()
    for k, c in enumerate(refs):
        if names[k] != c.reason:
            verdicts += 1
            continue
        ev = {}
        for e in c.events:
            ev.setdefault((e.name, e.side), []).append(e.t_s)
        pairs = [(("heel_strike", "right"), 0, lanes.t_hs_right), (("toe_off", "left"), 0, lanes.t_to_left),
                 (("heel_strike", "left"), 0, lanes.t_hs_left), (("toe_off", "right"), 1, lanes.t_to_right)]
        for key, nth, col in pairs:
            if key in ev and len(ev[key]) > nth:
                worst_t = max(worst_t, abs(ev[key][nth] - col[k]))
        if c.valid:
            worst_th = max(worst_th, float(np.abs(c.theta[-1] - lanes.theta_end_deg[k]).max()))
            worst_dth = max(worst_dth, float(np.abs(c.dtheta[-1] - lanes.dtheta_end_deg_s[k]).max()))
    return worst_th, worst_dth, worst_t * 1e3, verdicts


def flops(lanes):
    rhs_ds = lanes.rhs_evals_ds.astype(float)
    rhs_ss = lanes.rhs_evals - rhs_ds
    st_ds = lanes.steps_ds.astype(float)
    st_ss = lanes.steps - st_ds
    attempts = lanes.rhs_evals / 6.0  # 6 evaluations per attempted step (+1 per phase start)
    f = (rhs_ss * FLOPS_SS_RHS + rhs_ds * FLOPS_DS_RHS + attempts * FLOPS_STEP
         + st_ss * FLOPS_SS_EVENTS + st_ds * FLOPS_DS_EVENTS)
    trig = rhs_ss * TRIG_SS_RHS + rhs_ds * TRIG_DS_RHS + st_ss * TRIG_SS_EVENTS + st_ds * TRIG_DS_EVENTS
    return float(f.mean()), float(trig.mean()), float(lanes.rhs_evals.mean()), float(lanes.steps.mean())


def dgemm_peak(threads):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(threads))
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        threadpool_limits = None
    n = 3000
    a, b = np.random.default_rng(0).random((n, n)), np.random.default_rng(1).random((n, n))
    best = np.inf
    ctx = threadpool_limits(threads) if threadpool_limits else None
    try:
        a @ b
        for _ in range(3):
            t = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t)
    finally:
        if ctx is not None:
            ctx.__exit__(None, None, None)
    return 2 * n ** 3 / best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="combinations for the reference comparison")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--no-grid", action="store_true", help="skip the full Table 1 grid")
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start; engine threads {args.threads}")
    t = time.perf_counter()
    simulate_lanes(True, 1.70, 88.0, TABLE1_IC[:2])
    print(f"engine compile / cache load: {time.perf_counter() - t:.1f} s")

    male, st, ma, ic = combinations(args.n)
    refs, t_ref = reference(male, st, ma, ic)
    reps = max(1, 20000 // args.n)
    big = [np.tile(v, reps) if v.ndim == 1 else np.tile(v, (reps, 1)) for v in (male, st, ma, ic)]
    t = time.perf_counter()
    lanes_big = simulate_lanes(*big, threads=args.threads)
    t_eng = (time.perf_counter() - t) / reps
    lanes = simulate_lanes(male, st, ma, ic, threads=args.threads)
    assert np.array_equal(lanes.reason_code, lanes_big.reason_code[:args.n])
    th, dth, ms, verdicts = disagreement(lanes, refs)
    n_valid = int(sum(c.valid for c in refs))
    print(f"\n{args.n} combinations (Table 1 grid initial conditions x subjects, seed 3; {n_valid} valid):")
    print(f"  reference simulate_cycle : {args.n / t_ref:10.1f} cycles/s  ({t_ref / args.n * 1e3:.1f} ms per cycle, 1 thread)")
    print(f"  engine simulate_lanes    : {args.n / t_eng:10.1f} cycles/s  (the same {args.n} lanes x {reps}, {args.threads} threads)")
    print(f"  ratio                    : {t_ref / t_eng:10.0f} x")
    print(f"  largest disagreement     : {th:.2e} deg, {dth:.2e} deg/s, {ms:.2e} ms; verdicts differing: {verdicts} of {args.n}")

    if not args.no_grid:
        g = len(TABLE1_IC)
        subjects = list(itertools.product((True, False), STATURES, MASSES))
        male = np.repeat([s[0] for s in subjects], g)
        st = np.repeat([s[1] for s in subjects], g)
        ma = np.repeat([s[2] for s in subjects], g)
        ic = np.tile(TABLE1_IC, (len(subjects), 1))
        t, cpu = time.perf_counter(), time.process_time()
        grid = simulate_lanes(male, st, ma, ic, threads=args.threads)
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
        n = len(ic)
        counts = np.bincount(grid.reason_code, minlength=len(REASON_CODES))
        print(f"\nTable 1 grid: {g} initial conditions x {len(subjects)} subjects = {n} cycles")
        print(f"  wall time {wall:.2f} s on {args.threads} threads = {n / wall:,.0f} cycles/s "
              f"(the paper's 1,049,760 would take {1049760 / (n / wall):.1f} s); load average {os.getloadavg()[0]:.2f}")
        print(f"  CPU time {cpu:.2f} s = {n / cpu:,.0f} cycles per CPU-second: {args.threads * n / cpu:,.0f} cycles/s "
              f"on {args.threads} unshared cores")
        print("  verdicts: " + ", ".join(f"{REASON_CODES[k] or 'valid'} {counts[k]}" for k in range(len(counts)) if counts[k]))
        f, trig, rhs, steps = flops(grid)
        f_eq = f + trig * TRIG_AS_FLOPS
        peak = dgemm_peak(args.threads)
        rate = f * n / wall
        print(f"  work per attempted cycle: {rhs:.0f} right-hand sides, {steps:.0f} steps, {f / 1e3:.1f} kflop "
              f"+ {trig:.0f} sin/cos ({f_eq / 1e3:.1f} kflop counting a sin/cos as {TRIG_AS_FLOPS} flops)")
        print(f"  achieved {rate / 1e9:.2f} Gflop/s ({f_eq * n / wall / 1e9:.2f} with sin/cos) = "
              f"{rate / peak * 100:.1f} % ({f_eq * n / wall / peak * 100:.1f} %) of this machine's dgemm peak "
              f"{peak / 1e9:.1f} Gflop/s on {args.threads} threads")


if __name__ == "__main__":
    main()
