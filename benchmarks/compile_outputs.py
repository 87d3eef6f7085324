"""Do two builds of the model compute the same numbers? (issue 12: a compile-policy change must not
change a result.) Writes every output array of a fixed set of engine lanes and `simulate_cycle`
trajectories to an .npz, or compares two such files bit for bit (NaN equal to NaN, -0.0 not equal
to 0.0: the float64 bit patterns).

    python benchmarks/compile_outputs.py --write /tmp/before.npz      # on one build (its own cache)
    python benchmarks/compile_outputs.py --write /tmp/after.npz       # on the other
    python benchmarks/compile_outputs.py --compare /tmp/before.npz /tmp/after.npz

The set: `simulate_lanes` on 600 random Table 1 grid lanes (3 parameter sets: the default, Table 1
exactly, the one-sided swing knee; derived and printed equations) and on 200 walking lanes with the
sampled trajectory (the fit's call, 8-state with the yielding stance knee); `simulate_cycle` at 12
initial conditions (walking ± noise, default / Table 1 / one-sided, derived / printed).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np


def _lane_arrays(prefix: str, res, out: dict) -> None:
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray) and v.dtype != object:
            out[f"{prefix}.{f.name}"] = v


def _cycle_arrays(prefix: str, cyc, out: dict) -> None:
    for name in ("t", "theta", "dtheta", "ddtheta", "hip_xy_m", "phase", "theta0_deg", "dtheta0_deg_s", "toe_force_n"):
        v = getattr(cyc, name)
        if v is not None:
            out[f"{prefix}.{name}"] = np.asarray(v)
    out[f"{prefix}.valid"] = np.array(cyc.valid)
    out[f"{prefix}.reason"] = np.array(str(cyc.reason))
    out[f"{prefix}.events"] = np.array([(e.t_s) for e in cyc.events], dtype=float)
    out[f"{prefix}.event_names"] = np.array(";".join(f"{e.name}/{e.side}" for e in cyc.events))
    out[f"{prefix}.steps"] = np.array(cyc.step_lengths_m, dtype=float)
    out[f"{prefix}.disc"] = np.array([cyc.discontinuities[k] for k in sorted(cyc.discontinuities)], dtype=float)


def write(path: str) -> int:
    from model import WALKING_IC, InitialConditions, MuscleParams, Subject, simulate_cycle
    from model.engine import simulate_lanes

    rng = np.random.default_rng(12)
    grid = np.stack([rng.choice(np.arange(5, 31, 5), 600), rng.choice(np.arange(-30, -4, 5), 600),
                     rng.choice(np.arange(20, 46, 5), 600), rng.choice([-100, -150, -200], 600),
                     rng.choice(np.arange(25, 276, 50), 600), rng.choice(np.arange(75, 276, 50), 600)], axis=1).astype(float)
    sets = {"default": MuscleParams(), "paper": MuscleParams.paper(),
            "one_sided": MuscleParams(swing_knee_stop="one_sided")}
    out: dict = {}
    t0 = time.perf_counter()
    for i, (name, params) in enumerate(sets.items()):
        part = grid[i * 200:(i + 1) * 200]
        for eq in ("derived", "paper"):
            _lane_arrays(f"grid.{name}.{eq}", simulate_lanes(True, 1.70, 88.0, part, params=params, equations=eq), out)
    walk = np.tile(WALKING_IC.as_array8(), (200, 1))
    walk[:, :6] += rng.normal(0.0, 1.0, walk[:, :6].shape)
    _lane_arrays("walk", simulate_lanes(False, 1.62, 61.0, walk, sample_dt_s=0.01), out)
    subj = Subject("female", 1.62, 61.0)
    for k in range(12):
        ic8 = WALKING_IC.as_array8().copy()
        ic8[:6] += rng.normal(0.0, 0.5, 6)
        params = list(sets.values())[k % 3]
        eq = "paper" if k % 4 == 3 else "derived"
        ic = InitialConditions.from_array(ic8 if params.stance_knee_yield and eq == "derived" else ic8[:6])
        _cycle_arrays(f"cycle{k}", simulate_cycle(subj, ic, params=params, equations=eq), out)
    np.savez(path, **out)
    print(f"{path}: {len(out)} arrays ({time.perf_counter() - t0:.1f} s)")
    return 0


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path, allow_pickle=True), np.load(b_path, allow_pickle=True)
    keys = sorted(set(a.files) | set(b.files))
    bad = []
    for k in keys:
        if k not in a.files or k not in b.files:
            bad.append(f"{k}: only in {'the first' if k in a.files else 'the second'}")
            continue
        x, y = a[k], b[k]
        if x.shape != y.shape or x.dtype != y.dtype:
            bad.append(f"{k}: shape/dtype {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
        elif x.dtype.kind == "f":
            if not np.array_equal(x.view(np.int64) if x.dtype == np.float64 else x, y.view(np.int64) if y.dtype == np.float64 else y):
                diff = np.nanmax(np.abs(x - y)) if x.size else 0.0
                bad.append(f"{k}: {int(np.sum(x.view(np.int64) != y.view(np.int64)))} of {x.size} differ (max |diff| {diff:.3g})")
        elif not np.array_equal(x, y):
            bad.append(f"{k}: differs")
    n = sum(a[k].size for k in a.files)
    if bad:
        print(f"{len(bad)} of {len(keys)} arrays differ:\n  " + "\n  ".join(bad[:40]))
        return 1
    print(f"bitwise equal: {len(keys)} arrays, {n} values")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="NPZ")
    g.add_argument("--compare", nargs=2, metavar=("A", "B"))
    a = ap.parse_args()
    return write(a.write) if a.write else compare(*a.compare)


if __name__ == "__main__":
    sys.exit(main())
