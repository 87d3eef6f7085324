"""§2.8 optimisation: enumeration then continuous refinement of the initial conditions minimising E."""
from __future__ import annotations

import json

import numpy as np
import pytest

from model import WALKING_IC_DEG, Subject, simulate_cycle
from model.params import WALKING_KNEE_IC_DEG
from model.errors import ModelInputError
from model.grid import ic_grid
from model.optimize import optimize_initial_conditions
from pipeline.cli import main

pytestmark = pytest.mark.slow  # the optimizer's refinement runs

SUBJECT = Subject(sex="male", stature_m=1.70, mass_kg=88.0)
# 8 points around the walking default (which follows the default set: the pre-rocker grid around
# 16, -8, 25, -100, 90, 125-145 no longer walks with the yielding stance knee), none of them the
# default itself: it is the periodic fixed point, which no refinement could improve on
_W = [round(float(v), 3) for v in WALKING_IC_DEG]
COARSE = {"theta11": [_W[0] - 1, _W[0] + 1], "theta21": [_W[1]], "theta22": [_W[2] - 1, _W[2] + 1],
          "dtheta11": [_W[3]], "dtheta21": [_W[4]], "dtheta22": [_W[5] - 10, _W[5] + 10]}


@pytest.fixture(scope="module")
def result():
    return optimize_initial_conditions(SUBJECT, grid=ic_grid(COARSE), k=2, max_evaluations=40, engine="reference")


def test_refinement_beats_the_grid(result):
    assert result.success, result.message
    assert result.n_grid == 8 and result.n_grid_valid >= 1
    assert result.E <= result.grid_best_E + 1e-9
    best_start = min(result.starts, key=lambda s: s["start_E"])
    assert best_start["start_E"] == pytest.approx(result.grid_best_E, rel=1e-9)
    assert any(s["end_E"] < s["start_E"] - 1e-6 for s in result.starts)  # the local method improves on the grid
    assert result.E < result.grid_best_E
    assert result.n_evaluated == 8 + result.n_refine_evaluations > 8
    # The reported cycle and errors are simulate_cycle at the optimum.
    cyc = simulate_cycle(SUBJECT, result.ic)
    assert cyc.valid and result.cycle.valid
    assert cyc.global_error(0.1) == pytest.approx(result.E, rel=1e-9)
    np.testing.assert_allclose(result.error_theta, cyc.error_theta)
    np.testing.assert_allclose(result.error_dtheta, cyc.error_dtheta)
    s = result.summary()
    # the six of Eqs. 15-16, and the front knee held at the walking default's (the yielding stance knee)
    assert set(s["ic"]) == {"theta11", "theta21", "theta22", "dtheta11", "dtheta21", "dtheta22", "theta12", "dtheta12"}
    assert (s["ic"]["theta12"], s["ic"]["dtheta12"]) == pytest.approx(WALKING_KNEE_IC_DEG, abs=1e-6)
    json.dumps(s)


def test_no_valid_grid_point_is_a_result():
    # θ21 = +30 (trailing hip flexed) cannot put the trailing toe on the ground behind.
    grid = np.array([[5.0, 30.0, 20.0, -100.0, 25.0, 75.0]])
    res = optimize_initial_conditions(SUBJECT, grid=grid, k=1, max_evaluations=5, engine="reference")
    assert not res.success and res.ic is None and "no initial condition" in res.message
    with pytest.raises(ModelInputError, match="method"):
        optimize_initial_conditions(SUBJECT, grid=grid, method="BFGS")
    with pytest.raises(ModelInputError, match="grid"):
        optimize_initial_conditions(SUBJECT, grid=np.zeros((2, 5)))


def test_optimize_cli(tmp_path, capsys):
    (tmp_path / "g.json").write_text(json.dumps({k: {"values": v} for k, v in COARSE.items()}))
    rc = main(["optimize", "--sex", "male", "--stature", "1.70", "--mass", "88", "--grid", str(tmp_path / "g.json"),
               "--starts", "1", "--max-evaluations", "15", "--workers", "1", "--engine", "reference", "--quiet", "--json",
               "--out", str(tmp_path / "cycle.csv")])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["success"] and out["E"] <= out["grid_best_E"] + 1e-9
    assert out["cycle"]["valid"] and (tmp_path / "cycle.csv").read_text().startswith("t_s,")
    rc = main(["optimize", "--sex", "male", "--stature", "1.70", "--mass", "88", "--grid", str(tmp_path / "g.json"),
               "--no-refine", "--workers", "1", "--engine", "reference", "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0 and "optimum" in text and "grid best" in text
    assert main(["optimize", "--sex", "male", "--stature", "1.7", "--mass", "88", "--grid", "nope"]) == 2
    assert "--grid nope" in capsys.readouterr().err
