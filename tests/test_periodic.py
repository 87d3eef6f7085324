"""The periodic-gait solver (issue 9): the shooting machinery on maps with known fixed points, then
the PPCLMP stride map, `find_periodic_gait` and `ppclmp periodic`."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from model import InitialConditions, ModelInputError, MuscleParams, Subject, find_periodic_gait, simulate_cycle
from model.periodic import (FREE_PARAMETERS, StrideMap, check_free_names, gauss_newton_shooting, repeat_strides,
                            with_free_values)
from model.state import IC_NAMES
from tests.conftest import REPO

# ---------------------------------------------------------------------------------------------
# The machinery, on a map with a known fixed point (independent of the gait model)
# ---------------------------------------------------------------------------------------------

X_STAR = np.array([10.0, -8.0, 30.0, -12.0, 9.0, 14.0])
LAMBDA = np.array([0.0, 0.4, -0.7, 1.8, 3.0, 0.2])  # the map's multipliers at X_STAR: stable and unstable


def _known_map(kink_at: float | None = None, invalid_outside: float | None = None, invalid_slab=None):
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    A = Q @ np.diag(LAMBDA) @ Q.T

    def P(X):
        d = X - X_STAR
        Y = X_STAR + d @ A.T + 0.05 * np.sin(d) ** 2 * np.array([1, -1, 1, 1, -1, 1]) + 0.01 * d[:, [1]] * d[:, [2]]
        if kink_at is not None:  # an "event": the map's slope in x0 changes beyond kink_at (continuous, not smooth)
            Y = Y + np.where(X[:, [0]] > kink_at, 0.3 * (X[:, [0]] - kink_at), 0.0)
        return Y

    def evaluate(U):
        ok = np.ones(len(U), bool) if invalid_outside is None else np.max(np.abs(U - X_STAR), axis=1) < invalid_outside
        if invalid_slab is not None:  # no valid gait for lo < x0 − x0* < hi (between the start and the answer)
            d0 = U[:, 0] - X_STAR[0]
            ok &= ~((d0 > invalid_slab[0]) & (d0 < invalid_slab[1]))
        R = P(U) - U
        R[~ok] = np.nan  # an invalid gait has no end state
        return R, ok
    return evaluate


def test_machinery_finds_the_known_fixed_point_and_its_multipliers():
    res = gauss_newton_shooting(_known_map(), X_STAR + np.array([3, 2.5, -3, 2, -2, 1.0]), tol=1e-10)
    assert res.converged, res.reason
    np.testing.assert_allclose(res.u, X_STAR, atol=1e-9)
    moduli = np.sort(np.abs(np.linalg.eigvals(np.eye(6) + res.jacobian)))
    np.testing.assert_allclose(moduli, np.sort(np.abs(LAMBDA)), atol=1e-5)
    assert res.iterations <= 10


def test_machinery_rejects_invalid_trials_and_copes_with_a_kink():
    # No valid gait in a slab between the start and the fixed point (trial steps that land there
    # must be rejected and the solver must jump over it), and a kink exactly at the start (its
    # Jacobian column has different one-sided slopes).
    start = X_STAR + np.array([3.5, 2.5, -3, 2, -2, 1.0])
    res = gauss_newton_shooting(_known_map(kink_at=X_STAR[0] + 3.5, invalid_slab=(1.0, 2.0)), start, tol=1e-10)
    assert res.converged, res.reason
    np.testing.assert_allclose(res.u, X_STAR, atol=1e-9)
    assert any(h["valid_trials"] < h["trials"] for h in res.history), "no trial left the valid region: the test tests nothing"
    assert res.kinked_columns >= 1


def test_machinery_reports_a_map_without_fixed_point():
    def evaluate(U):  # r = c + 0.1 sin(u): |r| >= 0.4 everywhere, a least-squares minimum but no root
        return np.full_like(U, 0.5) + 0.1 * np.sin(U), np.ones(len(U), bool)
    res = gauss_newton_shooting(evaluate, np.zeros(6), tol=1e-8, max_iterations=30)
    assert not res.converged
    assert "stalled" in res.reason
    assert np.max(np.abs(res.r)) == pytest.approx(0.4, abs=1e-3)


def test_machinery_refuses_an_invalid_start():
    res = gauss_newton_shooting(_known_map(invalid_outside=1.0), X_STAR + 5.0)
    assert not res.converged and "not a valid gait" in res.reason


# ---------------------------------------------------------------------------------------------
# The stride map and the parameter map
# ---------------------------------------------------------------------------------------------

def test_free_parameter_names_and_values():
    assert check_free_names(["push_off", "swing_hip_k"]) == ("push_off", "swing_hip_k")
    with pytest.raises(ModelInputError, match="bogus"):
        check_free_names(["bogus"])
    with pytest.raises(ModelInputError, match="at most 3"):
        check_free_names(list(FREE_PARAMETERS)[:4])
    p = with_free_values(MuscleParams(), ("swing_hip_k", "push_off"), (3.5, 1.1))
    assert p.stiffness_nm_per_deg["113"] == p.stiffness_nm_per_deg["213"] == 3.5
    assert p.push_off_nm_per_kg == {"1": 1.1, "2": 1.1}
    assert p.stiffness_nm_per_deg["123"] == MuscleParams().stiffness_nm_per_deg["123"]


def test_stride_map_residual_is_the_readable_paths_eq9_10():
    """The engine's residual rows equal simulate_cycle's signed θ_s(t4) − θ_s(t0), f·(θ̇_s(t4) − θ̇_s(t0))."""
    subject = Subject("male", 1.70, 88.0)
    params = MuscleParams()
    smap = StrideMap(subject, params)
    ic = np.array([16.0, -8.0, 25.0, -100.0, 90.0, 145.0])
    R, ok = smap(smap.to_u(ic)[None, :])
    cyc = simulate_cycle(subject, InitialConditions.from_array(ic), params=params)
    assert ok[0] == cyc.valid
    if not cyc.valid:
        pytest.skip(f"the walking default is not a valid cycle on this model ({cyc.reason})")
    d_th = cyc.theta[-1] - cyc.theta[0]
    d_dth = cyc.dtheta[-1] - cyc.dtheta0_deg_s
    if smap.knee:   # the yielding stance knee: θ12, f·θ̇12 are free rows after the six, in u's order
        expect = np.concatenate([d_th[[0, 3, 4]], 0.1 * d_dth[[0, 3, 4]], d_th[[1]], 0.1 * d_dth[[1]],
                                 d_th[[2, 5]], 0.1 * d_dth[[2, 5]]])
        ic8 = np.concatenate([ic, [0.0, 0.0]])
        np.testing.assert_allclose(smap.from_u(smap.to_u(ic))[0], ic8)
    else:
        expect = np.concatenate([d_th[[0, 3, 4]], 0.1 * d_dth[[0, 3, 4]], d_th[[1, 2, 5]], 0.1 * d_dth[[1, 2, 5]]])
        np.testing.assert_allclose(smap.from_u(smap.to_u(ic))[0], ic)
    np.testing.assert_allclose(R[0], expect, atol=2e-3)


# ---------------------------------------------------------------------------------------------
# The real model (issue 9's targets)
# ---------------------------------------------------------------------------------------------
# The six initial conditions alone meet all twelve components of Eqs. 9–10 only if both heel
# strikes leave the front ankle at the same height (the foot is set flat about its ankle, so the
# stance foot keeps its heel-contact height); that is a seventh condition, met by freeing the
# swing ankle's target (docs/validation.md, "Periodic gait"). Where the fixed point would stub the
# swing toe, a second (push-off) or third (swing hip rest) free parameter moves it off that
# boundary; with a target speed DEFAULT_SPEED_FREE frees all three.

MALE, FEMALE = Subject("male", 1.70, 88.0), Subject("female", 1.62, 60.0)


def gait_params() -> MuscleParams:
    """Issue 9's calibrated double-stance set (branch gait, commit 1a35332: its `MuscleParams()`),
    built explicitly so that these tests do not depend on which default a checkout carries."""
    from model.params import _symmetric
    return MuscleParams(stiffness_nm_per_deg=_symmetric({(1, 2): 3.9, (2, 2): 1.6, (1, 3): 2.5, (2, 3): 0.0}),
                        rest_deg=_symmetric({(1, 2): -12.3, (2, 2): 18.7, (1, 3): 30.7, (2, 3): 0.0}),
                        damping_nms_per_deg={"11": 0.12, "21": 0.12, "12": 0.044, "22": 0.044},
                        push_off_nm_per_kg={"1": 1.55, "2": 1.55}, push_off_knee_fraction=0.15, push_off_end_deg=-7.0,
                        heel_strike_contact_s=0.01, swing_ankle_early_return=True, swing_knee_brake_deg=0.0,
                        swing_knee_brake_nm_per_deg=0.0, swing_knee_brake_nms_per_deg=0.0,
                        swing_ankle_target_deg=11.0, heel_rocker_ratio=0.0, stance_knee_yield=False)


# An earlier candidate of the same calibration (12:17): closes with the swing-ankle target alone.
DS_VALUES = {"r32": 1.6551, "knee_frac": 0.0929, "push_end": -7.0004, "k12": 3.1757, "r12": -9.0552, "k22": 1.993,
             "r22": 26.9907, "k13": 3.228, "r13": 27.1898, "c1": 0.12, "k23": 0.0, "r23": 64.6864, "c2": 0.0485,
             "brake_deg": 2.5088, "brake_k": 0.6178, "brake_d": 0.0903}


def ds_params() -> MuscleParams:
    import dataclasses
    v = DS_VALUES
    p = MuscleParams()
    for side in (1, 2):
        p = (p.with_stiffness(side, 1, 2, v["k12"], v["r12"]).with_stiffness(side, 2, 2, v["k22"], v["r22"])
             .with_stiffness(side, 1, 3, v["k13"], v["r13"]).with_stiffness(side, 2, 3, v["k23"], v["r23"]))
    return dataclasses.replace(
        p, damping_nms_per_deg={**p.damping_nms_per_deg, "11": v["c1"], "21": v["c1"], "12": v["c2"], "22": v["c2"]},
        push_off_nm_per_kg={"1": v["r32"], "2": v["r32"]}, push_off_knee_fraction=v["knee_frac"],
        push_off_end_deg=v["push_end"], swing_knee_brake_deg=v["brake_deg"], swing_knee_brake_nm_per_deg=v["brake_k"],
        swing_knee_brake_nms_per_deg=v["brake_d"], heel_strike_contact_s=0.01, swing_ankle_early_return=True,
        swing_ankle_target_deg=11.0, heel_rocker_ratio=0.0, stance_knee_yield=False)


# name: (subject, parameter set, free parameters, target speed). With a target speed, free=()
# means DEFAULT_SPEED_FREE. Without one, the male closes with the swing-ankle target (the heel-strike
# ankle height) and the push-off (which moves the fixed point off the toe-stub boundary), the
# female needs the swing hip's stiffness as well.
CASES = {
    "male": (MALE, "gait", ("swing_ankle_target", "push_off"), None),
    # with swing_ankle_target + push_off only, the female's shooting stalls on the toe-stub boundary
    # (max |eps_theta| 0.0147 deg, E 0.024): the swing hip's stiffness moves it off
    "female": (FEMALE, "gait", ("swing_ankle_target", "push_off", "swing_hip_k"), None),
    "male-1.0": (MALE, "gait", (), 1.0),
    # At 1.3 m/s this (pre-rocker) set's shooting used to stall at max |r| 0.0054 on the toe-stub
    # boundary; since gait ad91da5 moved WALKING_IC_DEG (the last of the default starts) it converges
    # (the xfail it carried is removed).
    "male-1.3": (MALE, "gait", (), 1.3),
    "ds-male": (MALE, "ds", ("swing_ankle_target",), None),
    # The default set with the heel rocker (docs/equations.md §4): the stance ankle ends L3 above the
    # floor at every foot flat, so Eq. 11 holds at t4 and the six initial conditions alone close the
    # cycle (no free parameter); the target speeds free DEFAULT_SPEED_FREE.
    "rocker-male": (MALE, "default", (), None),
    "rocker-female": (FEMALE, "default", (), None),
    "rocker-male-1.0": (MALE, "default", (), 1.0),
    "rocker-male-1.3": (MALE, "default", (), 1.3),
}
_SOLVED: dict = {}
PRE_ROCKER_WALKING_IC = (16.0, -8.0, 25.0, -100.0, 90.0, 145.0)
# WALKING_IC_DEG from gait ad91da5 until s5's calibration made it the default set's fixed point: the
# default starts of find_periodic_gait end with WALKING_IC_DEG, which the "gait"/"ds" cases relied on.
GAIT_WALKING_IC = (18.0, -10.0, 44.0, -100.0, 100.0, 170.0)


def _case(name):
    c = CASES[name]
    return c.values[0] if hasattr(c, "values") else c


def _solve(name):
    if name not in _SOLVED:
        subject, pset, free, speed = _case(name)
        params = {"gait": gait_params, "ds": ds_params, "default": MuscleParams}[pset]()
        res = find_periodic_gait(subject, params=params, free=free, target_speed_m_s=speed)
        for seed in ((GAIT_WALKING_IC, PRE_ROCKER_WALKING_IC) if pset != "default" else ()):
            if res.converged:
                break
            # the last starts these cases had: WALKING_IC_DEG of the sets before s5's calibration and before the rocker
            alt = find_periodic_gait(subject, params=params, free=free, target_speed_m_s=speed, seed_ic=seed)
            res = alt if alt.converged else res
        _SOLVED[name] = res
    return _SOLVED[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=c.marks) if hasattr(c, "marks") else n for n, c in CASES.items()])
def test_periodic_gait_converges(name):
    res = _solve(name)
    assert res.converged, res.reason
    assert res.residual_theta_deg < 0.01 and res.residual_dtheta_deg_s < 0.1
    assert res.E < 0.05
    assert res.cycle.valid and 0.9 <= res.cycle.speed_m_s <= 1.5
    if res.target_speed_m_s is not None:
        assert res.cycle.speed_m_s == pytest.approx(res.target_speed_m_s, abs=0.005)
    # six initial conditions, eight with the yielding stance knee (θ12, θ̇12 at t0 free too)
    assert len(res.floquet_multipliers) == (8 if res.params.stance_knee_yield else 6)
    # the map's image lies on the toe-off surface: one multiplier is (numerically) zero
    assert np.min(np.abs(res.floquet_multipliers)) < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["male", "female", "male-1.3", "ds-male",
                                  "rocker-male", "rocker-female", "rocker-male-1.0", "rocker-male-1.3"])
def test_five_strides_repeat(name):
    res = _solve(name)
    if not res.converged:
        pytest.fail(f"no periodic gait to repeat: {res.reason}")
    cycles, dev = repeat_strides(_case(name)[0], res.ic, res.params, n=5)
    assert len(dev) == 5 and all(c.valid for c in cycles)
    assert np.max(dev) < 0.05, f"stride deviations {dev} deg (Floquet |lambda| {np.abs(res.floquet_multipliers)})"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rocker-male", "rocker-female"])
def test_the_rocker_closes_with_the_six_initial_conditions_alone(name):
    """No free parameter, all twelve components of Eqs. 9–10 closed (θ23, θ̇23 included: the stance
    ankle stands L3 above the floor at t4 as at t0), and the cycle meets issue 9's double-stance targets."""
    res = _solve(name)
    assert res.converged and res.free == {}
    assert max(abs(v) for v in res.residual_components.values()) < 1e-3
    c = res.cycle
    assert np.all((c.double_stance_pct >= 8.0) & (c.double_stance_pct <= 15.0))
    assert np.all((c.toe_off_knee_deg >= 30.0) & (c.toe_off_knee_deg <= 45.0))
    assert np.all((c.toe_off_ankle_deg >= -20.0) & (c.toe_off_ankle_deg <= -5.0))
    assert np.all(c.toe_force_min_n > 0.0)
    assert np.all(c.terminal_swing_shank_ratio < 0.5)


@pytest.mark.slow
def test_six_initial_conditions_alone_leave_the_ankle_height_condition():
    """Without a free parameter the least-squares optimum of Eqs. 9–10 is not a fixed point, and
    what is left is in θ23 / θ̇23 or spread by the least squares, as docs/validation.md states;
    the square system on the six free rows closes them exactly but leaves θ23, θ̇23."""
    res = find_periodic_gait(MALE, params=ds_params(), seed_ic=_solve("ds-male").ic if _solve("ds-male").converged
                             else None, rows="free", polish_steps=0)
    assert not res.converged
    rc = res.residual_components
    assert res.free_residuals()[0] < 1e-4 and res.free_residuals()[1] < 1e-3
    assert abs(rc["theta23"]) > 0.05 or abs(rc["dtheta23"]) > 1.0, rc


# ---------------------------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------------------------

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pipeline.cli", "periodic", *args], capture_output=True, text=True,
                          cwd=REPO, env={**__import__("os").environ, "PYTHONPATH": str(REPO)})


@pytest.mark.slow
def test_cli_json_keys_and_csv(tmp_path):
    out = tmp_path / "periodic.csv"
    from model import WALKING_IC_DEG
    seed = ",".join(repr(float(v)) for v in WALKING_IC_DEG)  # the default set's own (its knee: WALKING_KNEE_IC_DEG)
    p = _cli("--sex", "male", "--stature-m", "1.70", "--mass-kg", "88", "--seed-ic", seed,
             "--max-iterations", "2", "--json", "--quiet", "--out", str(out))
    assert p.returncode in (0, 1), p.stderr
    assert p.stderr == ""  # --quiet
    s = json.loads(p.stdout)
    for key in ("converged", "reason", "ic", "residual_theta_deg", "residual_dtheta_deg_s", "E", "floquet_multipliers",
                "free", "evaluations", "seconds", "cycle"):
        assert key in s, key
    # the six, and with the yielding stance knee (the default set) the front knee's θ12, θ̇12
    assert list(s["ic"]) in (list(IC_NAMES), list(IC_NAMES) + ["theta12", "dtheta12"])
    assert (p.returncode == 0) == s["converged"]
    # `cycle` is exactly `ppclmp simulate --json` for those initial conditions
    ic = ",".join(repr(s["ic"][n]) for n in s["ic"])
    sim = subprocess.run([sys.executable, "-m", "pipeline.cli", "simulate", "--ic", ic, "--json"], capture_output=True,
                         text=True, cwd=REPO, env={**__import__("os").environ, "PYTHONPATH": str(REPO)})
    assert sim.returncode == 0, sim.stderr
    sim_s = json.loads(sim.stdout)
    assert s["generator"].startswith("ppclmp")
    assert set(sim_s) - {"generator"} == set(s["cycle"])
    assert sim_s["valid"] == s["cycle"]["valid"]
    if s["cycle"]["valid"]:
        assert sim_s["global_error"] == pytest.approx(s["cycle"]["global_error"], abs=1e-4)
        assert s["E"] == pytest.approx(s["cycle"]["global_error"], abs=1e-6)
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and header[-1] == "phase" and "theta22_deg" in header


def test_cli_lists_every_free_parameter():
    from pipeline.cmd_periodic import FREE_NAMES
    assert FREE_NAMES == tuple(FREE_PARAMETERS)


def test_cli_bad_free_name_is_one_line_exit_2():
    p = _cli("--sex", "male", "--stature-m", "1.70", "--mass-kg", "88", "--free", "push_off,knee_magic", "--quiet")
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--free" in lines[0] and "knee_magic" in lines[0]
    assert "Traceback" not in p.stderr
