"""`ppclmp warmup`: compile the model's numba kernels once, into the cache, so that the first real
`simulate`, `run` or `optimize` starts in seconds (for an install step or an image build)."""
from __future__ import annotations

import sys
import time

from .commands import COMMANDS


def add_parser(sub) -> None:
    p = sub.add_parser("warmup", help=COMMANDS["warmup"], description=__doc__)
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.add_argument("--numba-filter", action="store_true",
                   help="also compile the shank filter's numba loops (fusion._kalman_scan: only for fusion.shank_kf.KERNELS = "
                        "'numba'; the default filter is numpy and compiles nothing)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .compile_notice import compile_notice

    t0 = time.perf_counter()
    with compile_notice("warmup", quiet=args.quiet):
        import numpy as np

        from model import WALKING_IC, Subject, simulate_cycle
        from model._numba_cache import STATE
        from model.batch import simulate_batch

        subject = Subject(sex="male", stature_m=1.70, mass_kg=88.0)
        simulate_cycle(subject, WALKING_IC)  # the reference path (simulate, run)
        ic = np.tile(WALKING_IC.as_array8(), (4, 1))
        ic[1:, 3] += np.array([-10.0, 0.0, 10.0])
        simulate_batch(np.full(4, "male"), np.full(4, 1.70), np.full(4, 88.0), ic)  # the fast engine (run's fit)
        _parallel_engine(ic)  # its thread-parallel form (optimize, sweep: big batches)
        _fit_kernels(ic)  # the fit's read-outs of the sampled trajectories (run)
        if getattr(args, "numba_filter", False):
            _numba_filter()
    where = {"numba": "numba's cache", "tmp": f"the temporary cache {STATE['dir']}",
             "off": "nowhere (no writable cache folder: each process compiles again)"}.get(STATE["mode"], "numba's cache")
    if not args.quiet:
        print(f"ppclmp warmup: model compiled or loaded in {time.perf_counter() - t0:.1f} s; cached in {where}", file=sys.stderr)
    return 0


def _numba_filter() -> None:
    """Compile `fusion._kalman_scan`'s forward pass and RTS smoother, which the shank/thigh filter
    uses only with ``fusion.shank_kf.KERNELS = "numba"`` (the default, "numpy", needs no compile)."""
    import numpy as np

    from fusion._kalman_scan import forward_scan, rts_scan

    xs, ps, pp = np.zeros((2, 3)), np.zeros((2, 6)), np.zeros((2, 6))
    eye6 = np.array([1.0, 0, 0, 1.0, 0, 1.0])
    forward_scan(np.zeros(2), np.zeros(2), np.ones(2), 0.01, 1.0, 0.0, 1.0, 1.0, 1.0, np.zeros(3), eye6, xs, ps, pp)
    rts_scan(xs, ps, pp, 0.01)


def _parallel_engine(ic) -> None:
    """Compile `model.engine._run_lanes` (parallel=True), which `simulate_lanes` uses for big batches
    (`engine.PARALLEL_MIN_LANES`) or ``threads`` > 1 only."""
    from model.engine import simulate_lanes

    simulate_lanes(True, 1.70, 88.0, ic, threads=2)


def _fit_kernels(ic) -> None:
    """Compile `model.fit`'s two kernels with the argument types the fit passes (`run`'s fit to the
    recording: the engine's sampled trajectories, benchmarks/compile_profile.py lists them)."""
    import numpy as np

    from model.engine import simulate_lanes
    from model.fit import _bin_means_kernel, _c, _state_at_kernel

    res = simulate_lanes(True, 1.70, 88.0, ic[:2], sample_dt_s=0.01)
    ns, n = res.n_samples.astype(np.int64), len(res)
    T, shift = np.where(res.valid, res.cycle_time_s, 1.0), np.zeros(n)
    lo, hi = np.array([0.0, 0.5]), np.array([0.5, 1.0])
    ia, ib = np.array([0], np.int64), np.array([-1], np.int64)
    _bin_means_kernel(_c(res.sample_theta_deg), res.theta_end_deg, ns, res.valid, T, shift, lo, hi, float(res.sample_dt_s),
                      ia, ib, False)
    _state_at_kernel(_c(res.sample_theta_deg), _c(res.sample_dtheta_deg_s), res.theta_end_deg, res.dtheta_end_deg_s, ns, res.valid,
                     T, shift, float(res.sample_dt_s))
