"""The shank filter without numba (issue 12: a 60-minute log under 150 MB): `fusion._kalman_np`'s
associative scans give the compiled per-sample loops' numbers (`fusion._kalman_scan`, themselves
tested against filterpy in test_fusion_shank_kf.py) to round-off, on synthetic and real recordings,
with blocks that start anywhere, gaps, and both accelerometer gates."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import fusion._kalman_np as knp
import fusion.shank_kf as skf
from fusion.shank_kf import ShankKalman, ShankKalmanParams
from test_fusion_helpers import synth_shank


def _passes(module, kal: ShankKalman, prep: dict):
    m = kal.matrices(prep["dt"])
    Q, ra = m["Q"], float(m["R_acc"][0, 0])
    n = prep["gyro"].size
    r = np.where(np.isfinite(prep["r_acc"]), prep["r_acc"], ra)
    P0 = prep["P0"]
    p0 = np.array([P0[0, 0], P0[0, 1], P0[0, 2], P0[1, 1], P0[1, 2], P0[2, 2]])
    xs, ps, pp = np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 6))
    module.forward_scan(np.ascontiguousarray(prep["gyro"]), np.ascontiguousarray(prep["z_acc"]), r, float(prep["dt"]),
                        float(Q[0, 0]), float(Q[0, 1]), float(Q[1, 1]), float(Q[2, 2]), float(m["R_gyro"][0, 0]),
                        prep["x0"].copy(), p0, xs, ps, pp)
    filtered = (xs.copy(), ps.copy(), pp.copy())
    module.rts_scan(xs, ps, pp, float(prep["dt"]))
    return filtered, (xs, ps)


def _close(got, want, tol=1e-11):
    """Each column within `tol` of that column's largest magnitude (covariance entries span 10 decades)."""
    scale = np.abs(want).max(axis=0)
    assert np.all(np.abs(got - want) <= tol * scale), np.max(np.abs(got - want) / scale, axis=0)


def _compare(kal, prep):
    from fusion import _kalman_scan

    (fx, fp, fpp), (sx, sp) = _passes(knp, kal, prep)
    (gx, gp, gpp), (tx, tp) = _passes(_kalman_scan, kal, prep)
    for got, want in ((fx, gx), (fp, gp), (fpp, gpp), (sx, tx), (sp, tp)):
        _close(got, want)


@pytest.mark.parametrize("block", [knp.BLOCK, 257, 2])
def test_numpy_scans_equal_the_compiled_loops_on_a_synthetic_walk(monkeypatch, block):
    """Both accelerometer gates (two noise levels), a dropped gyro sample, a NaN angle run; scan
    blocks of 2 and 257 samples chain the filter across block edges."""
    monkeypatch.setattr(knp, "BLOCK", block)
    imu, _ = synth_shank(n_strides=6, seed=3, standing_s=1.5)
    kal = ShankKalman(ShankKalmanParams(stance_updates=True))
    prep = kal.prepare(imu)
    prep["gyro"][100] = np.nan
    prep["gyro"][400:403] = np.nan
    assert np.isfinite(prep["z_acc"]).sum() > 100 and prep["stance"].sum() > 20
    _compare(kal, prep)


def test_numpy_scans_equal_the_compiled_loops_on_real_recordings(shared_data):
    from ingest.table import read_marpino_csv

    files = sorted((shared_data / "marpino_walking_dataset" / "csv").glob("*.csv"))
    if not files:
        pytest.skip(f"no Marpino CSVs under {shared_data}")
    for f in files[:2]:
        rec = read_marpino_csv(f)
        for imu in rec.imus:
            if imu.segment in ("shank", "thigh"):
                kal = ShankKalman()
                _compare(kal, kal.prepare(imu))


def test_whole_fit_is_the_same_with_either_kernels(monkeypatch):
    """`ShankKalman.fit` (both passes of the stride-gravity calibration, the first smoothed for its
    mean only with the numpy kernels) gives the same kinematics with either implementation."""
    from ingest.synthetic import synthesize_walk

    imu = synthesize_walk(n_strides=20, rate_hz=200, seed=5, standing_s=1.0).recording.imu("right", "shank")
    out = {}
    for k in ("numpy", "numba"):
        monkeypatch.setattr(skf, "KERNELS", k)
        out[k] = ShankKalman().fit(imu, keep_filtered=False).result_
    a, b = out["numpy"], out["numba"]
    np.testing.assert_allclose(a.angle_deg, b.angle_deg, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.rate_deg_s, b.rate_deg_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.covariance_deg, b.covariance_deg, rtol=0, atol=1e-11 * np.abs(b.covariance_deg).max())


def test_the_default_filter_imports_no_numba():
    code = ("import sys; from ingest.synthetic import synthesize_walk; from fusion.shank_kf import ShankKalman; "
            "imu = synthesize_walk(n_strides=4, rate_hz=100, seed=1).recording.imu('right', 'shank'); "
            "ShankKalman().fit(imu); ShankKalman().fit_windows(imu, [imu.time_s[200]]); "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[-1] == "False"


def test_unknown_kernels_name_is_a_clear_error(monkeypatch):
    from fusion.errors import FusionError

    monkeypatch.setattr(skf, "KERNELS", "fortran")
    imu, _ = synth_shank(n_strides=2, seed=1)
    with pytest.raises(FusionError, match="KERNELS='fortran'"):
        ShankKalman().fit(imu)


def test_prepare_blocks_columns_are_prepares_arrays_at_any_slice(monkeypatch):
    """`ShankKalman.prepare_blocks` computes the passes' inputs block by block when read: every
    slice (across block edges, single samples, the whole) is `prepare`'s array bit for bit, and a
    stride update set on the lazy column is read back where it was set and nowhere else."""
    monkeypatch.setattr(skf, "_PREP_BLOCK", 1000)  # many blocks on a short walk
    imu, _ = synth_shank(n_strides=25)
    kal = ShankKalman()
    whole, lazy = kal.prepare(imu), kal.prepare_blocks(imu)
    n = whole["gyro"].size
    assert n > 3000
    for k in ("gyro", "z_acc", "r_acc", "force", "axial"):
        col = lazy[k]
        assert col.size == n and isinstance(whole[k], np.ndarray)
        for a, b in ((0, n), (0, 1), (999, 1001), (1000, 2000), (1234, 3456), (n - 5, n)):
            np.testing.assert_array_equal(col[a:b], whole[k][a:b], err_msg=f"{k}[{a}:{b}]")
        assert np.array_equal(col[1500], whole[k][1500], equal_nan=True)
        np.testing.assert_array_equal(np.asarray(col), whole[k])
    for k in ("static", "stance", "x0", "P0", "offset", "calibrated", "dt"):
        np.testing.assert_array_equal(lazy[k], whole[k])
    mid = int(np.flatnonzero(~np.isfinite(whole["z_acc"]))[10])
    lazy["z_acc"][mid], lazy["r_acc"][mid] = 0.125, 4e-4
    z, r = lazy["z_acc"][0:n], lazy["r_acc"][0:n]
    assert z[mid] == 0.125 and r[mid] == 4e-4 and lazy["z_acc"][mid] == 0.125
    other = np.arange(n) != mid
    np.testing.assert_array_equal(z[other], whole["z_acc"][other])
    np.testing.assert_array_equal(r[other], whole["r_acc"][other])
    with pytest.raises(TypeError):
        lazy["force"][3] = 1.0


def test_fit_windows_with_lazy_inputs_is_fit_windows_on_whole_arrays(monkeypatch):
    """`fit_windows` reads its inputs through `prepare_blocks`; with `prepare`'s whole arrays put in
    their place the windows are bit for bit the same (a lazily built operand rounds no differently)."""
    from ingest.synthetic import tiled_walk_recording

    imu = tiled_walk_recording(1.0, 200.0, path="walk").imus[0]  # steady strides: the stride-gravity sums run
    times = imu.time_s[::400][2:-2]
    lazy = ShankKalman().fit_windows(imu, times, chunk=2048)
    lazy_prepare = ShankKalman.prepare_blocks

    def whole_arrays(self, imu_):
        prep = lazy_prepare(self, imu_)
        for k in ("gyro", "z_acc", "r_acc", "force", "axial"):
            prep[k] = np.asarray(prep[k])
        return prep

    monkeypatch.setattr(ShankKalman, "prepare_blocks", whole_arrays)
    whole = ShankKalman().fit_windows(imu, times, chunk=2048)
    assert lazy.n_stride_updates == whole.n_stride_updates > 0
    for k in ("rows", "angle_deg", "rate_deg_s", "bias_deg_s", "covariance_deg"):
        np.testing.assert_array_equal(getattr(lazy, k), getattr(whole, k), err_msg=k)
