"""The fit to a recording (`model.fit.fit_to_measurement`, issue 10).

* self-consistency: targets synthesised from the model itself (known initial conditions and lumped
  parameters, gyro noise 0.5 °/s, a residual bias N(0, 1 °/s) per sensor, an IC prior one draw off
  the truth) are fitted back: both shanks' rates (bin means, as fitted) within 15 °/s RMS of the
  noise-free truth (the range is ~550 °/s), heel strike (on the measured clock) and cycle time within 10 ms, θ11 within 6°, θ21
  within 5°, θ22 within 8°, the toe-off offset within 20 ms of 0, the cost at most 1.5× the truth's + 0.5. Seeds 0-2 here; benchmarks/fit.py prints the
  table over 20 seeds, where some fits end in a local minimum worse than the truth (docs/validation.md);
* an invalid start is a result, not an exception; bad targets are clear errors;
* `ppclmp run --json` carries `fit` with the issue's keys; `--cycle-csv` writes the fitted cycle;
* Dorschky P01 (the sample recording; its mocap needs ../shared/data): every target of the issue,
  those met asserted, those missed strict xfails with the measured value (docs/validation.md).
"""
from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from model import WALKING_IC_DEG, InitialConditions, ModelInputError, MuscleParams, Subject, simulate_cycle
from model.params import WALKING_KNEE_IC_DEG
from model.fit import (DEFAULT_PARAMETERS, LUMPED, FitTarget, FitWeights, _Problem, cycle_rates, fit_to_measurement,
                       fits_knee_ic, synthetic_target)

pytestmark = pytest.mark.slow  # the optimizer and end-to-end runs (compiles the engine)

SUBJECT = Subject("male", 1.70, 88.0)
SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "dorschky_p01_walk.mcap"


def _truth(seed):
    rng = np.random.default_rng(1000 + seed)
    base = MuscleParams()
    while True:
        # the default set's periodic gait, with the front knee's θ12, θ̇12 where the fit has them (the
        # six values alone, knee straight, stub a toe with the jointly calibrated yielding knee)
        walk = np.r_[WALKING_IC_DEG, WALKING_KNEE_IC_DEG] if fits_knee_ic(base) else np.array(WALKING_IC_DEG)
        sd = np.array([2.0, 2.0, 2.0, 15.0, 15.0, 15.0, 1.0, 10.0])[:walk.size]
        ic = walk + sd * rng.standard_normal(walk.size)
        params, pv = base, {}
        for name in DEFAULT_PARAMETERS:
            lp = LUMPED[name]
            v = float(np.clip(lp.get(base) + 0.3 * lp.prior_sd * rng.standard_normal(), lp.lo, lp.hi))
            params, pv[name] = lp.set(params, v), v
        if simulate_cycle(SUBJECT, InitialConditions.from_array(ic), params=params).valid:
            return rng, ic, params, pv


@pytest.mark.parametrize("seed", [0, 1, 2])  # 20/20 seeds recovered in benchmarks/fit.py --only self (s8; s6-s7 19/20; s6: the
# stance-knee damper fitted too, so the truths draw it as well: seed 2's truth is a different cycle than the one that
# ended in a wrong basin before)
def test_self_consistency(seed):
    rng, ic, params, pv = _truth(seed)
    tg, truth = synthetic_target(SUBJECT, ic, params, rng=rng)
    w = FitWeights(periodic=0.0)  # the true cycle is not periodic (no cycle of today's model is)
    res = fit_to_measurement(SUBJECT, tg, weights=w, seed=seed)
    assert res.cycle.valid and res.engine_valid
    clean = cycle_rates(truth, tg.pct, bin_mean=True)
    fitted = cycle_rates(res.cycle, tg.pct, bin_mean=True, shift_s=res.toe_off_shift_s)  # bin means: what the fit compares
    for s in ("right_shank", "left_shank"):
        rms = np.sqrt(np.mean((fitted[s] - clean[s]) ** 2))
        assert rms < 15.0, (s, rms)  # benchmarks/fit.py, 20 seeds: 20/20, max 13.6 (s8; s7: seed 10 in a wrong basin, 38.1)
        assert res.correlation[s] > 0.97  # seed 1: left 0.978 at a cost below the truth's (1.23 vs 1.81)
    assert np.all(np.abs(res.ic.as_array()[:3] - ic[:3]) < [6.0, 5.0, 8.0])  # 20/20 seeds: max 4.7, 3.1, 5.4 (s8; s7 5.9, 3.1, 6.0)
    assert abs(res.toe_off_shift_s) < 0.02  # the truth has none
    # the events on the measured clock (the model's t0 lies −δ after the measured toe-off, which is
    # how the fit compares the swing and stance times too): heel strike and the cycle's end
    assert abs(res.cycle.swing_time_s - res.toe_off_shift_s - truth.swing_time_s) < 0.010
    assert abs(res.cycle.cycle_time_s - truth.cycle_time_s) < 0.010
    prob = _Problem(SUBJECT, tg, w, DEFAULT_PARAMETERS, MuscleParams(), 1e-7, 1)
    R, valid = prob.simulate(prob.point(ic, [pv[n] for n in DEFAULT_PARAMETERS])[None])
    assert valid[0] and res.cost <= 1.5 * 0.5 * float(R[0] @ R[0]) + 0.5  # as good an explanation as the truth
    assert set(res.cost_terms) >= {"right_shank", "left_shank", "right_thigh", "left_thigh", "times", "periodic",
                                   "ic_prior", "param_prior", "invalid"}
    assert res.cost == pytest.approx(sum(res.cost_terms.values()), rel=1e-9)
    assert np.all(np.isfinite(res.ic_sd)) and np.all(res.ic_sd > 0)
    assert res.evaluations > 100


def test_a_target_far_from_any_gait_is_a_result_not_an_exception():
    tg, _ = synthetic_target(SUBJECT, WALKING_IC_DEG + WALKING_KNEE_IC_DEG, rng=np.random.default_rng(0), n_strides=3)
    tg.rates = {k: (-3.0 * m, s) for k, (m, s) in tg.rates.items()}  # walking backwards
    tg.ic_mean = np.array([-5.0, 20.0, 5.0, 150.0, -150.0, -50.0])
    res = fit_to_measurement(SUBJECT, tg, n_starts=1, n_scan_ic=40, n_scan_param_sets=1, max_iterations=10)
    assert isinstance(res.reason, str) and res.reason
    assert res.cycle is not None
    if not res.cycle.valid:
        assert not res.converged and "no valid gait" in res.reason


def test_bad_targets_are_clear_errors():
    tg, _ = synthetic_target(SUBJECT, WALKING_IC_DEG + WALKING_KNEE_IC_DEG, rng=np.random.default_rng(0), n_strides=2)
    with pytest.raises(ModelInputError, match="parameters"):
        fit_to_measurement(SUBJECT, tg, parameters=("k_nope",))
    bad = FitTarget(pct=tg.pct, rates={"right_knee": tg.rates["right_shank"]}, stride_s=1.1, stance_s=0.7, swing_s=0.4,
                    ic_mean=tg.ic_mean, ic_cov=tg.ic_cov)
    with pytest.raises(ModelInputError, match="target.rates"):
        fit_to_measurement(SUBJECT, bad)


@pytest.fixture(scope="module")
def run_json(tmp_path_factory):
    from pipeline.cli import main
    out = tmp_path_factory.mktemp("fit")
    csv_path = out / "cycle.csv"
    js = out / "run.json"
    assert main(["run", str(SAMPLE), "--json", "--quiet", "-o", str(js), "--cycle-csv", str(csv_path),
                 "--report", str(out / "r.html"), "--rerun", str(out / "r.rrd")]) == 0
    return json.loads(js.read_text()), csv_path


def test_run_json_carries_the_fit(run_json):
    out, _ = run_json
    fit = out["fit"]
    assert set(fit) >= {"converged", "reason", "cost_terms", "rms_shank_deg_s", "correlation_shank", "evaluations",
                        "seconds", "ic", "ic_sd", "params", "params_sd", "cycle", "E", "toe_off_shift_s"}
    assert set(fit["rms_shank_deg_s"]) == {"right", "left"} and set(fit["correlation_shank"]) == {"right", "left"}
    assert set(fit["signals"]) == {"right_shank", "left_shank", "right_thigh", "left_thigh"}  # thigh IMUs used
    knee = {"theta12", "dtheta12"} if fits_knee_ic(MuscleParams()) else set()  # the yielding stance knee's front knee
    assert set(fit["ic"]) == {"theta11", "theta21", "theta22", "dtheta11", "dtheta21", "dtheta22"} | knee
    assert set(fit["ic_sd"]) == set(fit["ic"])
    assert set(fit["params"]) == set(DEFAULT_PARAMETERS)
    assert set(fit["cycle"]) >= {"valid", "speed_m_s", "cycle_time_s", "events", "global_error"}  # `simulate --json`
    assert "refined" not in out


def test_run_on_dorschky_reaches_a_valid_cycle_that_follows_the_shanks(run_json):
    """What today's model reaches on Dorschky P01 (docs/validation.md has the full table; the
    issue's targets RMS ≤ 8 %, r ≥ 0.97, E ≤ 5, speed and stride time are not all met)."""
    fit = run_json[0]["fit"]
    assert fit["cycle"]["valid"]
    assert fit["correlation_shank"]["right"] > 0.8 and fit["correlation_shank"]["left"] > 0.8
    assert fit["rms_pct_of_range"]["right_shank"] < 20.0
    assert abs(fit["cycle"]["cycle_time_s"] - 1.214) < 0.15


def test_cycle_csv_is_the_fitted_cycle(run_json):
    out, path = run_json
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:2] == ["t_s", "theta11_deg"] and header[-1] == "phase" and len(header) == 1 + 18 + 3
    t = np.array([float(r[0]) for r in rows[1:]])
    assert t[0] == 0.0 and t[-1] == pytest.approx(out["fit"]["cycle"]["cycle_time_s"], abs=1e-5)


def test_report_and_rerun_show_the_fit(run_json):
    out = run_json[1].parent
    html = (out / "r.html").read_text()
    assert "<h2>Model fitted to the recording</h2>" in html and "right thigh" in html
    assert html.count("data:image/png;base64,") >= 2
    assert (out / "r.rrd").stat().st_size > 10_000


def test_the_shift_grid_starts_each_walking_lane_at_its_cheapest_offset():
    """`_Problem.simulate(..., shift_grid=)` (the start scan's and the hops' δ grid, s8): each walking
    row's δ becomes the grid value whose residuals, simulated afresh at that δ, cost least; an invalid
    row keeps its δ; the residuals returned are those at the chosen δ."""
    rng, ic, params, pv = _truth(0)
    tg, _ = synthetic_target(SUBJECT, ic, params, rng=rng, n_strides=3)
    prob = _Problem(SUBJECT, tg, FitWeights(), DEFAULT_PARAMETERS, MuscleParams(), 1e-6, 1)
    x = prob.point(ic, [pv[n] for n in DEFAULT_PARAMETERS], 0.03)
    bad = prob.point(np.r_[WALKING_IC_DEG[:3], -300.0, 400.0, 600.0], prob.p0, 0.03)  # a lane that falls
    grid = np.array([-0.06, -0.02, 0.0, 0.02, 0.05])
    R, valid, X = prob.simulate(np.vstack([x, bad]), shift_grid=grid)
    assert valid[0] and not valid[1]
    assert X[1, -1] == 0.03  # invalid: its δ as given
    costs = []
    for d in grid:
        Rd, _ = prob.simulate(np.r_[x[:-1], d][None])
        costs.append(float(Rd[0] @ Rd[0]))
    assert X[0, -1] == grid[int(np.argmin(costs))] == 0.0  # the truth has no offset
    assert float(R[0] @ R[0]) == pytest.approx(min(costs), rel=1e-9)
    assert np.all(X[:, :-1] == np.vstack([x, bad])[:, :-1])


def test_the_fit_kernels_see_one_array_layout():
    """The engine's sampled trajectories are strided views, `_take_lanes`'s (the δ grid's lanes)
    contiguous copies; numba compiles a kernel once per array layout, so both go through `_c`: the
    plain and the grid path read out with the one specialisation `ppclmp warmup` compiles (a second
    one was a second compile in every cold `run`; test_cli_compile_policy's warmup test found it)."""
    from model.fit import _bin_means_kernel, _state_at_kernel

    rng, ic, params, pv = _truth(0)
    tg, _ = synthetic_target(SUBJECT, ic, params, rng=rng, n_strides=3)
    prob = _Problem(SUBJECT, tg, FitWeights(), DEFAULT_PARAMETERS, MuscleParams(), 1e-6, 1)
    x = prob.point(ic, [pv[n] for n in DEFAULT_PARAMETERS], 0.03)
    prob.simulate(x[None])
    prob.simulate(np.vstack([x, x]), shift_grid=np.array([-0.02, 0.0, 0.02]))
    assert len(_bin_means_kernel.signatures) == 1, _bin_means_kernel.signatures
    assert len(_state_at_kernel.signatures) <= 1, _state_at_kernel.signatures


def test_a_parameter_that_is_off_in_the_base_set_is_a_clear_error():
    tg, _ = synthetic_target(SUBJECT, WALKING_IC_DEG + WALKING_KNEE_IC_DEG, rng=np.random.default_rng(0), n_strides=2)
    with pytest.raises(ModelInputError, match="heel_off_ankle_deg is off"):
        fit_to_measurement(SUBJECT, tg, parameters=DEFAULT_PARAMETERS + ("heel_off_ankle_deg",),
                           base_params=replace(MuscleParams(), heel_off_ankle_deg=None))


def test_a_fit_stopped_by_its_budget_is_polished():
    """With a tiny budget the best local fit stops on max_nfev (status 0) and gets one more budget."""
    rng, ic, params, pv = _truth(0)
    tg, _ = synthetic_target(SUBJECT, ic, params, rng=rng, n_strides=3)
    msgs = []
    res = fit_to_measurement(SUBJECT, tg, n_starts=1, n_scan_ic=40, n_scan_param_sets=1, max_iterations=3, n_hops=0,
                             progress=msgs.append)
    assert "polishing the best fit" in msgs
    assert res.cycle is not None and isinstance(res.reason, str)


# ---- Dorschky P01 against the issue's targets ("What it must show"): met ones assert with a
# tolerance, missed ones are strict xfails (an improvement shows as XPASS, then move it up).

@pytest.fixture(scope="module")
def dorschky_metrics(run_json, shared_data):
    """Every number the issue names for Dorschky P01, from `ppclmp run --json` / --cycle-csv and
    the stride's optical mocap (right hip flexion, knee flexion; aligned at the detected right
    toe-off, at its place in the sample's heel-strike stride, with the fitted toe-off offset)."""
    out, path = run_json
    fit = out["fit"]
    cyc = fit["cycle"]
    m = {"valid": bool(cyc["valid"]), "E": fit["E"], "speed_m_s": cyc["speed_m_s"], "stride_s": cyc["cycle_time_s"],
         "rms_pct_right": fit["rms_pct_of_range"]["right_shank"], "r_right": fit["correlation_shank"]["right"],
         "r_left": fit["correlation_shank"]["left"]}
    d = np.genfromtxt(shared_data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    rows = list(csv.reader(open(path, newline="")))
    t = np.array([float(r[0]) for r in rows[1:]])
    hip, knee = (np.array([float(r[rows[0].index(c)]) for r in rows[1:]]) for c in ("theta21_deg", "theta22_deg"))
    pct = np.linspace(0, 100, 101)
    keep = np.r_[True, np.diff(t) > 0]
    tt = (pct / 100 * cyc["cycle_time_s"] + fit["toe_off_shift_s"]) % cyc["cycle_time_s"]
    # the sample repeats the mocap stride from its heel strike at t = 0: the detected right toe-off's place in it
    toe = min(e["t_s"] for e in out["events"] if e["side"] == "right" and e["name"] == "toe_off" and e["valid"])
    pct_to = 100.0 * ((toe - out["time_origin"]["start_s"]) % 1.214) / 1.214
    u = (pct_to + pct) % 100
    ref_hip = np.interp(u, np.arange(101), np.degrees(np.r_[d["angle_hip_flexion_r_mean"], d["angle_hip_flexion_r_mean"][0]]))
    ref_knee = np.interp(u, np.arange(101), -np.degrees(np.r_[d["angle_knee_angle_r_mean"], d["angle_knee_angle_r_mean"][0]]))
    k, h = np.interp(tt, t[keep], knee[keep]), np.interp(tt, t[keep], hip[keep])
    m.update(knee_rmse_deg=float(np.sqrt(np.mean((k - ref_knee) ** 2))), knee_r=float(np.corrcoef(k, ref_knee)[0, 1]),
             hip_r=float(np.corrcoef(h, ref_hip)[0, 1]))
    return m


def _missed(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@pytest.mark.parametrize("name, ok", [
    pytest.param("valid", lambda m: m["valid"], id="valid"),
    pytest.param("speed", lambda m: abs(m["speed_m_s"] / 1.292 - 1) <= 0.10, id="speed-within-10%"),
    pytest.param("stride", lambda m: abs(m["stride_s"] / 1.214 - 1) <= 0.05, id="stride-within-5%"),
    pytest.param("E", lambda m: m["E"] <= 5.0, id="E<=5"),
    # met again on the jointly calibrated default set with the yielding knee: r 0.952 (`benchmarks/fit.py --only
    # dorschky`, main c503b7f; 0.912 on the knee's first constants, 0.953 with the straight knee)
    pytest.param("knee_r", lambda m: m["knee_r"] >= 0.95, id="knee-r>=0.95"),
    pytest.param("hip_r", lambda m: m["hip_r"] >= 0.95, id="hip-r>=0.95",
                 marks=_missed("measured r 0.945 since the functional knee offset moved fusion's thigh angles by +2.2..2.4 deg "
                               "(benchmarks/fit.py --only dorschky; fit seeds 0-5: 0.937-0.945; 0.956 before it, s7 0.957)")),
    pytest.param("rms_right", lambda m: m["rms_pct_right"] <= 8.0, id="right-shank-rms<=8%",
                 marks=_missed("measured 9.4 % of range (benchmarks/fit.py --only dorschky; fit seeds 0-5: 8.8-9.4 %, s7 8.9 %): "
                               "the loading response (the model's "
                               "landing knee is straight and held, so for the 80 ms on the heel rocker its shank turns at "
                               "-50..-93 deg/s where the measured one turns at -100..-175; benchmarks/fit.py --only knee)")),
    pytest.param("r_right", lambda m: m["r_right"] >= 0.97, id="right-shank-r>=0.97",
                 marks=_missed("measured r 0.953 (benchmarks/fit.py --only dorschky; fit seeds 0-5: 0.953-0.959, s7 0.957)")),
    pytest.param("r_left", lambda m: m["r_left"] >= 0.97, id="left-shank-r>=0.97",
                 marks=_missed("measured r 0.954 (benchmarks/fit.py --only dorschky; fit seeds 0-5: 0.954-0.961, s7 0.953)")),
    pytest.param("knee_rmse", lambda m: m["knee_rmse_deg"] <= 8.0, id="knee-rmse<=8deg",
                 marks=_missed("measured 10.7° (benchmarks/fit.py --only dorschky; fit seeds 0-5: 10.7-12.9°; s7 12.7°), a −9.6° "
                               "mean offset (stance −11°): the fitted stance knee flexes 12.8° in the loading response where mocap "
                               "and IMUs show 23-24° "
                               "(benchmarks/fit.py --only knee_level); "
                               "more yield raises the cost or stubs a toe (benchmarks/fit.py --only knee)")),
])
def test_dorschky_issue_targets(dorschky_metrics, name, ok):
    assert ok(dorschky_metrics), (name, dorschky_metrics)


def test_toe_off_shift_sign_convention(cycle):
    """toe_off_shift_s = δ: the measured stride's p % is compared with the model at p·t4 + δ, so the
    model's t0 appears at −δ/t4 of the measured stride (δ < 0: the model's toe-off comes after the
    detected one) — the wording of `ppclmp run`'s text and docs/validation.md."""
    T = cycle.cycle_time_s
    delta = -0.07
    keep = np.r_[True, np.diff(cycle.t) > 0]
    at_t0 = float((cycle.dtheta[keep, 3] - cycle.dtheta[keep, 4])[1])  # just after t0 (the rate is continuous there)
    p = np.array([100.0 * (-delta + cycle.t[keep][1]) / T])
    assert cycle_rates(cycle, p, ("right_shank",), shift_s=delta)["right_shank"][0] == pytest.approx(at_t0, abs=1e-6)
