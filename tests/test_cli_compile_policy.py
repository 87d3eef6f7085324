"""The compile policy behind the first run's compile time (issue 12; `model._jit`): one type
specialisation per function whatever constants or defaults its callers pass, the same numbers as
numba's own `njit`, and the cold callers that call (not inline) ``inline='always'`` kernels exist."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit as numba_njit

from model import _jit
from model._jit import njit


def _pair(jit):
    @jit
    def leaf(a, n, flag, sk=0):
        s = 0.0
        for i in range(n):
            s += a[i] * (2.0 if flag else 1.0)
        return s + sk

    @jit
    def caller(a):  # literal ints / bools, an omitted default, a keyword
        return leaf(a, 2, True) + leaf(a, 3, False, 1) + leaf(a, n=4, flag=False, sk=2) + leaf(a, 1, True, sk=0)

    return leaf, caller


def test_one_specialisation_for_literal_and_omitted_arguments():
    a = np.linspace(0.1, 1.0, 5)
    leaf, caller = _pair(njit)
    ref_leaf, ref_caller = _pair(numba_njit)
    assert caller(a) == ref_caller(a)  # bitwise: the same arithmetic
    assert len(leaf.signatures) == 1, leaf.signatures
    assert len(ref_leaf.signatures) > 1  # numba's own njit: one per literal / omitted combination
    assert isinstance(leaf, _jit.OneSpecDispatcher)


def test_inline_always_is_called_not_inlined_in_cold_callers():
    @njit(inline="always")
    def small(x):
        return x * 3.0 + 1.0

    def ds_impact_kernel(x):  # a name in COLD_CALLERS: calls `small`
        return small(x) - 1.0

    def hot(x):
        return small(x) - 1.0

    @njit(inline="always")
    def only_hot(x):
        return x * 5.0

    @njit(cache=False)
    def hot2(x):
        return only_hot(x) + 1.0

    cold_j, hot_j = njit(ds_impact_kernel), njit(hot)
    assert cold_j(2.0) == hot_j(2.0) == 6.0
    assert len(small.signatures) == 1  # compiled on its own for the cold caller
    assert cold_j._compiler.pipeline_class is _jit.CallNotInlineCompiler
    assert hot_j._compiler.pipeline_class is not _jit.CallNotInlineCompiler
    assert hot2(1.0) == 6.0 and len(only_hot.signatures) == 0  # inlined: never compiled on its own
    assert "ds_impact_kernel" in _jit.COLD_CALLERS


def test_cold_callers_name_real_functions():
    import model.engine as engine
    import model.kernels as kernels
    import model.transitions as transitions

    names = {n for m in (kernels, engine, transitions) for n in dir(m)}
    assert _jit.COLD_CALLERS <= names, _jit.COLD_CALLERS - names


@pytest.mark.slow  # compiles the whole model on a cold cache
def test_warmup_compiles_the_fit_kernels_too(capsys):
    """`ppclmp warmup` leaves nothing for `run` to compile: the fit's two kernels included (before,
    a `run` after `warmup` still compiled them, ≈ 4 CPU-s: benchmarks/compile_profile.py --cache)."""
    from model.fit import _bin_means_kernel, _state_at_kernel
    from pipeline.cli import main

    assert main(["warmup", "--quiet"]) == 0
    assert len(_bin_means_kernel.signatures) == 1 and len(_state_at_kernel.signatures) == 1


def test_warmup_compiles_the_numba_filter_only_when_asked(monkeypatch):
    """The default shank filter is numpy (`fusion.shank_kf.KERNELS`): `warmup` leaves
    `fusion._kalman_scan` alone unless ``--numba-filter`` asks for it (the model is stubbed out)."""
    import fusion.shank_kf as skf
    import pipeline.cmd_warmup as w
    from pipeline.cli import main

    assert skf.KERNELS == "numpy"
    calls = []
    monkeypatch.setattr(w, "_numba_filter", lambda: calls.append("filter"))
    monkeypatch.setattr(w, "_parallel_engine", lambda ic: None)
    monkeypatch.setattr(w, "_fit_kernels", lambda ic: None)
    import model
    import model.batch

    monkeypatch.setattr(model, "simulate_cycle", lambda *a, **k: None)
    monkeypatch.setattr(model.batch, "simulate_batch", lambda *a, **k: None)
    assert main(["warmup", "--quiet"]) == 0 and calls == []
    assert main(["warmup", "--quiet", "--numba-filter"]) == 0 and calls == ["filter"]


def test_both_paths_pass_read_only_body_arrays():
    """The readable path's effects (`model.cycle._Arrays`), its phase systems (`phases._body_arrays`)
    and the engine (`engine._lane_bodies`) pass the body and chain vectors read-only: numba types a
    read-only array apart from a writable one, so a writable pair anywhere compiled every kernel it
    reaches a second time (≈ 50 CPU-s of a cold `ppclmp run`, benchmarks/compile_profile.py)."""
    from model import MuscleParams, Subject, cycle, engine, phases

    body = Subject("male", 1.70, 88.0).body
    arr = cycle._Arrays(body, MuscleParams())
    b, c = phases._body_arrays(body)
    B, C, _ = engine._lane_bodies(np.array([True]), np.array([1.70]), np.array([88.0]))
    for a in (arr.b, arr.c, b, c, B, C, B[0], C[0]):
        assert not a.flags.writeable
    assert np.array_equal(arr.b, B[0]) and np.array_equal(arr.c, C[0])


@pytest.mark.slow  # compiles the engine (≈ 25 CPU-s cold), which the quick tier does not otherwise need
def test_one_specialisation_per_model_kernel_after_both_paths():
    """`simulate_cycle` (the readable path) and the engine's sampled lanes (the fit's call) together
    give every model kernel one type specialisation (a second one is a second compile)."""
    from numba.core.dispatcher import Dispatcher

    from model import WALKING_IC, Subject, engine, kernels, simulate_cycle, transitions

    simulate_cycle(Subject("female", 1.62, 61.0), WALKING_IC)
    engine.simulate_lanes(True, 1.70, 88.0, np.tile(WALKING_IC.as_array8(), (3, 1)), sample_dt_s=0.01)
    many = {}
    for mod in (kernels, transitions, engine):
        for name in dir(mod):
            d = getattr(mod, name)
            if isinstance(d, Dispatcher) and d.__module__ == mod.__name__ and len(d.signatures) > 1:
                many[f"{mod.__name__}.{name}"] = d.signatures
    assert not many, many


@pytest.mark.slow  # compiles the parallel engine (≈ 10 CPU-s cold), which the quick tier does not otherwise need
def test_serial_and_parallel_lanes_agree_bitwise():
    """`simulate_lanes` runs small batches in the calling thread (`engine._lane_block` per block) and
    big ones, or any with ``threads`` > 1, on numba's threads (`_run_lanes`): the same numbers."""
    from model import WALKING_IC, engine

    rng = np.random.default_rng(3)
    ic = np.tile(WALKING_IC.as_array8(), (40, 1))
    ic[:, :6] += rng.normal(0.0, 2.0, (40, 6))
    serial = engine.simulate_lanes(True, 1.70, 88.0, ic, sample_dt_s=0.01)
    par = engine.simulate_lanes(True, 1.70, 88.0, ic, sample_dt_s=0.01, threads=2)  # threads > 1: parallel
    assert len(engine._run_lanes.signatures) == 1
    for name in ("valid", "reason_code", "cycle_time_s", "theta_end_deg", "sample_theta_deg", "sample_dtheta_deg_s",
                 "n_samples", "steps", "rhs_evals"):
        a, b = np.asarray(getattr(serial, name)), np.asarray(getattr(par, name))
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    assert serial.valid.sum() > 10
