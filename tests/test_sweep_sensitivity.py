"""Table 3 statistics and % of variation explained, on synthetic data with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from model.errors import ModelInputError
from model.sensitivity import describe, reason_counts, sensitivity_table, variance_explained


def _grid(n_levels=5):
    g = np.meshgrid(*[np.linspace(-1, 1, n_levels)] * 3, indexing="ij")
    return {f"x{k + 1}": v.ravel() for k, v in enumerate(g)}


def test_single_driver_explains_everything():
    rng = np.random.default_rng(0)
    x = _grid()
    y = 3.0 * x["x1"] + 0.01 * rng.standard_normal(x["x1"].size)
    for ss in ("type2", "sequential", "simple"):
        r = variance_explained(x, y, ss=ss)
        assert r["percent"]["x1"] == pytest.approx(100.0, abs=0.1), ss
        assert r["percent"]["x2"] < 0.05 and r["percent"]["x3"] < 0.05
        assert r["r2_percent"] == pytest.approx(100.0, abs=0.1)


def test_orthogonal_shares_and_sequential_sum():
    x = _grid()
    y = x["x1"] + 2.0 * x["x2"]  # balanced grid: 1 : 4 of the variance, nothing left over
    for ss in ("type2", "sequential", "simple"):
        p = variance_explained(x, y, ss=ss)["percent"]
        assert p["x1"] == pytest.approx(20.0) and p["x2"] == pytest.approx(80.0) and p["x3"] == pytest.approx(0.0, abs=1e-9)
    # Unbalanced (correlated) inputs: sequential shares add up to R², type II shares do not need to.
    rng = np.random.default_rng(1)
    a = rng.standard_normal(500)
    b = a + 0.5 * rng.standard_normal(500)
    y = a + b + rng.standard_normal(500)
    r = variance_explained({"a": a, "b": b}, y, ss="sequential")
    assert sum(r["percent"].values()) == pytest.approx(r["r2_percent"])
    simple = variance_explained({"a": a, "b": b}, y, ss="simple")["percent"]
    assert sum(simple.values()) > r["r2_percent"]  # the paper's >100 % columns come from this


def test_factor_coding_sees_nonlinear_effects():
    x = _grid()
    y = x["x1"] ** 2
    assert variance_explained(x, y, coding="linear")["percent"]["x1"] < 1e-6
    assert variance_explained(x, y, coding="factor")["percent"]["x1"] == pytest.approx(100.0)


def test_constant_output_and_stats():
    x = _grid(3)
    r = variance_explained(x, np.zeros(27))
    assert np.isnan(r["percent"]["x1"]) and np.isnan(r["r2_percent"])
    d = describe([1.0, 2.0, 3.0, np.nan])
    assert d == {"n": 3, "mean": 2.0, "sd": 1.0, "min": 1.0, "max": 3.0}
    with pytest.raises(ModelInputError, match="ss="):
        variance_explained(x, np.ones(27), ss="type3")
    with pytest.raises(ModelInputError, match="input 'x1'"):
        variance_explained({"x1": np.ones(3)}, np.ones(4))


def test_table_over_valid_rows_and_reasons():
    rng = np.random.default_rng(2)
    x = _grid(4)
    n = x["x1"].size
    valid = rng.random(n) > 0.3
    y = np.where(valid, 2 * x["x2"] + 0.001 * rng.standard_normal(n), np.nan)
    reason = np.where(valid, "", np.where(rng.random(n) > 0.5, "toe_stub", "landed_behind")).astype(object)
    t = sensitivity_table(x, {"y": y}, valid, reason)
    assert t.n_total == n and t.n_valid == int(valid.sum())
    # Type II on the unbalanced valid subset: x1, x3 are slightly correlated with x2 there.
    assert 90.0 < t.percent["y"]["x2"] <= 100.0 and t.r2_percent["y"] == pytest.approx(100.0, abs=0.01)
    assert t.stats["y"]["n"] == t.n_valid
    assert sum(t.reasons.values()) == n - t.n_valid and set(t.reasons) <= {"toe_stub", "landed_behind"}
    md = t.to_markdown()
    assert md.splitlines()[0] == "| | y |" and "| % all (R²) | 100 |" in md
    assert reason_counts([True, False, False], ["", "a", None]) == {"a": 1, "unknown": 1}


def test_sensitivity_command_outputs_match_the_batch_columns():
    from model.batch import EPS_DTHETA_NAMES, EPS_THETA_NAMES
    from pipeline.cmd_sensitivity import OUTPUTS

    assert OUTPUTS[:12] == (*EPS_THETA_NAMES, *EPS_DTHETA_NAMES)
