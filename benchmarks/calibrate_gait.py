"""Calibrate the default lumped parameters against Winter on the PERIODIC cycle (issue 9,
docs/equations.md §7, docs/validation.md "Periodic gait").

The unknowns are up to all of `KEYS` (the push-off, the double-stance and swing springs, the
damping, the swing-ankle target, the heel rocker's κ, the terminal-swing knee brake), each in its
own scale (`SCALE`), shared by every case of `CASES` (the default cycle: male 1.70 m 88 kg; the
1.62 m 60 kg female; the male at 1.0 and 1.3 m/s), **and** each case's own six initial conditions
(θ11, θ21, θ22 in deg, their rates × f = 0.1) and, with a target speed, its own
`model.periodic.DEFAULT_SPEED_FREE` values: every case the issue asks to close stays on its fixed
point while the shared parameters move. One damped Gauss–Newton / Levenberg–Marquardt solve
(`model.periodic.gauss_newton_shooting`, batched central-difference Jacobians on the fast engine
at rtol 1e-9; lanes already simulated are cached) minimises the sum of squares of

* **periodicity** (weight `W_PERIODIC` = 30), per case: all twelve components of Eqs. 9–10,
  θ_s(t4) − θ_s(t0) in deg and f·(θ̇_s(t4) − θ̇_s(t0)), and (v − v*)/1 cm/s with a target speed: the
  objective is evaluated within ~0.01° of the stride map's fixed point, not on an open cycle; each
  answer is then polished onto its exact fixed point by `model.find_periodic_gait` and every
  reported number is the readable path's;
* **Winter** (../shared/data/winter_normative, 2 % grid from right heel strike), the default cycle
  only: the right hip, knee and ankle errors / (√50 · target), targets 5°, 8°, 8° (issue 9), so that
  this block's sum of squares is Σ (RMS_j / target_j)²; and, weight 1, Winter's timing: right
  toe-off 58–64 % of the cycle, the cycle 0.95–1.25 s;
* **issue 9's targets** as hinge rows, zero inside ranges a little inside the issue's (weight
  `W_TARGET` = 3 per unit on the default cycle, × 0.3 on the other cases): each double stance
  9–13.5 % (8–15; it is also the other foot's toe-off, 8–14), trailing knee 32–44° (30–45) and
  ankle −18…−6° (−5…−20) at each toe-off (tighter ranges, e.g. 35–42° and −16…−8°, cost several
  degrees of Winter RMS), trailing-toe force ≥ 50 N (≥ 0), swing knee peak 56–69° (55–70), swing
  shank rate 25 ms before heel strike ≤ 0.4 of its swing peak (< 0.5), speed 0.95–1.45 m/s
  (0.9–1.5; the default cycle 0.95–1.34, inside Table 2's 0.83–1.36), swing knee < 10° at heel
  strike, swing shank peak ≤ 430 °/s and swing thigh |rate| at heel strike ≤ 120 °/s
  (tests/test_model_walks.py: < 1.25 × Winter's 371 °/s, < 150 °/s);
* **clearance** (weight 3, every case): the swing toe's lowest height after its first rise ≥ 5 mm
  (healthy walking: 1–2 cm; with less the optimum grazes the floor, where the engine and the
  readable path can disagree on a toe stub);
* **a prior** (weight 0.05 per unit of `SCALE`) toward the starting set, so that directions the
  objective does not see stay where they were; a parameter outside `BOUNDS` is clipped and costs
  10 per unit of `SCALE` outside.

    python benchmarks/calibrate_gait.py [--keys all|K1,K2,..] [--cases male,female,speed1.0,speed1.3]
                                        [--iterations 40] [--seconds 220] [--start RUN.json] [--out RUN.json]
                                        [--heel-off ANKLE,RATIO,RAMP] [--landing-knee J] [--open-start]
                                        [--size-scaling] [--winter-weight W]

--landing-knee J starts with the landing knee's impulse limit `MuscleParams.landing_knee_impulse_nms`
= J (N·m·s) and calibrates it as the key ``knee_imp`` (unless --keys leaves it out: then J stays
fixed); --size-scaling states the values for the male 1.70 m 88 kg and scales them to each case's
subject (`MuscleParams.size_reference`: the female then walks the male's gait at her size);
--winter-weight W multiplies the Winter rows (the objective printed is then the weighted one;
`--iterations 0 --seconds 0` on the result gives the plain one); --open-start lets a case whose start has no periodic gait start from the solver's nearest
valid cycle (its periodicity rows then pull it onto a fixed point).

Without --start it starts from `MuscleParams()` and finds each case's fixed point first. Prints the
objective by block (start, final), then each case's polished periodic cycle; --out writes
{"objective", "params", "ic" (the male fixed point: WALKING_IC_DEG), "cases", "periodic_cycle"},
which --start and `benchmarks/periodic.py --params` read.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from model import MuscleParams, Subject  # noqa: E402
from model.engine import simulate_lanes  # noqa: E402
from model.periodic import (DEFAULT_F, DEFAULT_SPEED_FREE, DEP_IDX, FREE_IDX, FREE_PARAMETERS,  # noqa: E402
                            SPEED_SCALE_M_S, gauss_newton_shooting, with_free_values)

BOUNDS = {
    "r32": (0.5, 2.5), "knee_frac": (0.0, 1.0), "push_end": (-20.0, -5.0),
    "k12": (0.0, 6.0), "r12": (-30.0, 30.0), "k22": (0.0, 4.0), "r22": (0.0, 80.0),
    "k13": (0.5, 6.0), "r13": (5.0, 45.0), "c1": (0.0, 0.3), "k23": (0.0, 0.6), "r23": (0.0, 80.0), "c2": (0.0, 0.1),
    "ankle_target": (-5.0, 25.0), "rocker": (1.0, 20.0),
    "brake_deg": (0.0, 45.0), "brake_k": (0.0, 3.0), "brake_d": (0.0, 0.15),
}
# one unit of the solver's u per parameter (about what moves the gait by a degree or so)
SCALE = {"r32": 0.05, "knee_frac": 0.05, "push_end": 1.0, "k12": 0.2, "r12": 1.0, "k22": 0.1, "r22": 1.0,
         "k13": 0.2, "r13": 1.0, "c1": 0.01, "k23": 0.05, "r23": 2.0, "c2": 0.005, "ankle_target": 1.0,
         "rocker": 0.5, "brake_deg": 1.0, "brake_k": 0.1, "brake_d": 0.01}
# The yielding stance knee (MuscleParams.stance_knee_*, where this checkout has it): its spring,
# rest angle and damping join the calibration, and each case gets the front knee's θ12, θ̇12 at t0.
HAS_STANCE_KNEE = hasattr(MuscleParams(), "stance_knee_stiffness_nm_per_deg")
if HAS_STANCE_KNEE:
    BOUNDS.update({"sk_k": (0.0, 40.0), "sk_rest": (-10.0, 60.0), "sk_d": (0.0, 0.3)})
    SCALE.update({"sk_k": 0.5, "sk_rest": 1.0, "sk_d": 0.005})
# Heel-off (the forefoot rocker, MuscleParams.heel_off_*): calibrated when the start has it on
# (--heel-off ANKLE,RATIO,RAMP or a --start with it); not a key otherwise.
HEEL_OFF_BOUNDS = {"ho_ankle": (-5.0, 30.0), "ho_ratio": (1.0, 4.0), "ho_ramp": (1.0, 20.0)}
HEEL_OFF_SCALE = {"ho_ankle": 1.0, "ho_ratio": 0.05, "ho_ramp": 1.0}
HAS_HEEL_OFF = hasattr(MuscleParams(), "heel_off_ankle_deg")
if HAS_HEEL_OFF:
    BOUNDS.update(HEEL_OFF_BOUNDS)
    SCALE.update(HEEL_OFF_SCALE)
# The landing knee's impulse limit (MuscleParams.landing_knee_impulse_nms, N·m·s): calibrated when the
# start has it (--landing-knee J or a --start with it); not a key otherwise (None: the rigid law).
LANDING_KNEE_BOUNDS = {"knee_imp": (0.0, 20.0)}
HAS_LANDING_KNEE = hasattr(MuscleParams(), "landing_knee_impulse_nms")
if HAS_LANDING_KNEE:
    BOUNDS.update(LANDING_KNEE_BOUNDS)
    SCALE.update({"knee_imp": 0.2})
OPTIONAL = tuple(HEEL_OFF_BOUNDS) + tuple(LANDING_KNEE_BOUNDS)
KEYS = tuple(k for k in BOUNDS if k not in OPTIONAL)
SUBJECT = Subject("male", 1.70, 88.0)
WINTER = REPO.parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"
RMS_TARGET_DEG = np.array([5.0, 8.0, 8.0])
W_PERIODIC, W_TARGET, W_PRIOR, W_BOUND = 30.0, 3.0, 0.05, 10.0
# --size-scaling: the lumped values are the reference subject's (the default cycle's male) and scale to
# the others by dynamic similarity (MuscleParams.size_reference); a run's values then carry "size_scaling": 1.
SIZE_REFERENCE = ("male", 1.70, 88.0)
W_WINTER = 1.0   # --winter-weight: the Winter block's rows × this (1: the objective every table reports)
SAMPLE_DT_S = 0.002
RTOL = 1e-9


def values_of(p: MuscleParams) -> dict:
    k, r, d = p.stiffness_nm_per_deg, p.rest_deg, p.damping_nms_per_deg
    return {"r32": p.push_off_nm_per_kg["2"], "knee_frac": p.push_off_knee_fraction, "push_end": p.push_off_end_deg,
            "k12": k["212"], "r12": r["212"], "k22": k["222"], "r22": r["222"],
            "k13": k["213"], "r13": r["213"], "c1": d["21"], "k23": k["223"], "r23": r["223"], "c2": d["22"],
            "ankle_target": p.swing_ankle_target_deg, "rocker": p.heel_rocker_ratio,
            "brake_deg": p.swing_knee_brake_deg, "brake_k": p.swing_knee_brake_nm_per_deg,
            "brake_d": p.swing_knee_brake_nms_per_deg,
            **({"sk_k": p.stance_knee_stiffness_nm_per_deg, "sk_rest": p.stance_knee_rest_deg,
                "sk_d": p.stance_knee_damping_nms_per_deg} if HAS_STANCE_KNEE else {}),
            **({"ho_ankle": p.heel_off_ankle_deg, "ho_ratio": p.heel_off_ratio, "ho_ramp": p.heel_off_ramp_deg}
               if HAS_HEEL_OFF and p.heel_off_ankle_deg is not None else {}),
            **({"knee_imp": p.landing_knee_impulse_nms}
               if HAS_LANDING_KNEE and p.landing_knee_impulse_nms is not None else {}),
            **({"size_scaling": 1.0} if getattr(p, "size_reference", None) is not None else {})}


def params_from(v: dict) -> MuscleParams:
    """MuscleParams from a dict of `KEYS` values (missing keys: today's defaults)."""
    v = {**values_of(MuscleParams()), **v}
    p = MuscleParams()
    for side in (1, 2):
        p = (p.with_stiffness(side, 1, 2, v["k12"], v["r12"]).with_stiffness(side, 2, 2, v["k22"], v["r22"])
             .with_stiffness(side, 1, 3, v["k13"], v["r13"]).with_stiffness(side, 2, 3, v["k23"], v["r23"]))
    damping = {**p.damping_nms_per_deg, "11": v["c1"], "21": v["c1"], "12": v["c2"], "22": v["c2"]}
    return dataclasses.replace(
        p, damping_nms_per_deg=damping, push_off_nm_per_kg={"1": v["r32"], "2": v["r32"]},
        push_off_knee_fraction=v["knee_frac"], push_off_end_deg=v["push_end"], swing_ankle_target_deg=v["ankle_target"],
        heel_rocker_ratio=v["rocker"], swing_knee_brake_deg=v["brake_deg"],
        swing_knee_brake_nm_per_deg=v["brake_k"], swing_knee_brake_nms_per_deg=v["brake_d"],
        **({"stance_knee_stiffness_nm_per_deg": v["sk_k"], "stance_knee_rest_deg": v["sk_rest"],
            "stance_knee_damping_nms_per_deg": v["sk_d"]} if HAS_STANCE_KNEE else {}),
        **({"heel_off_ankle_deg": v["ho_ankle"], "heel_off_ratio": v["ho_ratio"], "heel_off_ramp_deg": v["ho_ramp"]}
           if v.get("ho_ankle") is not None else {}),
        **({"landing_knee_impulse_nms": v["knee_imp"]} if v.get("knee_imp") is not None else {}),
        **({"size_reference": SIZE_REFERENCE} if v.get("size_scaling") else {}))


def _winter():
    import csv
    rows = list(csv.DictReader(open(WINTER)))
    pct = np.array([float(r["gait_cycle_pct"]) for r in rows])
    return pct, np.array([[float(r[c]) for c in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")]
                          for r in rows])


WINTER_PCT, WINTER_DEG = _winter() if WINTER.exists() else (None, None)


def hinge(x, lo, hi, unit):
    return (max(lo - x, 0.0) + max(x - hi, 0.0)) / unit if np.isfinite(x) else 10.0


def trajectory_measures(r, k, body=None):
    """From the engine's sampled trajectory of lane k: the right leg's angles on Winter's grid
    (50, 3) (cycle re-based to right heel strike), the swing knee peak (both swings), and the right
    swing shank's |rate| 25 ms before heel strike over its swing peak, the swing toe's clearance,
    and the right stance knee's peak (deg) and its % of the cycle (0–30 % after heel strike)."""
    n = int(r.n_samples[k])
    t = r.sample_t_s[:n]
    th, dth = r.sample_theta_deg[k, :n], r.sample_dtheta_deg_s[k, :n]
    T, t_hs = r.cycle_time_s[k], r.t_hs_right[k]
    right_swing = t <= t_hs
    left_swing = (t >= r.t_to_left[k]) & (t <= r.t_hs_left[k])
    knee_peak = max(th[right_swing, 4].max(), th[left_swing, 1].max() if left_swing.any() else 0.0)
    shank = dth[right_swing, 3] - dth[right_swing, 4]
    ratio = abs(np.interp(t_hs - 0.025, t[right_swing], shank)) / np.abs(shank).max()
    ph = ((t - t_hs) % T) / T * 100.0
    o = np.argsort(ph)
    pred = np.column_stack([np.interp(WINTER_PCT, ph[o], th[o, 3 + j], period=100.0) for j in range(3)])
    stance = ph <= 30.0
    i = int(np.argmax(np.where(stance, th[:, 4], -np.inf)))
    return pred, knee_peak, ratio, toe_clearance_m(th[right_swing], body or SUBJECT.body), (th[i, 4], ph[i])


def toe_clearance_m(th_deg, b) -> float:
    """The right swing toe's lowest height (m) after its first local maximum, the left (stance) foot
    flat with its ankle L3 above the floor and its knee straight (the single stance of the sampled
    right swing; the same geometry as `model.kernels.swing_heel_toe_y`)."""
    a = np.radians(th_deg)
    psi = a[:, 3] - a[:, 4] + a[:, 5]
    h = (b.L3 + b.L2 * np.cos(a[:, 0] - a[:, 1]) + b.L1 * np.cos(a[:, 0]) - b.L1 * np.cos(a[:, 3])
         - b.L2 * np.cos(a[:, 3] - a[:, 4]) + (b.L4 + b.L5) * np.sin(psi) - b.L3 * np.cos(psi))
    peak = np.flatnonzero((h[1:-1] >= h[2:]) & (h[1:-1] > 0.002))
    return float(h[peak[0] + 1:].min()) if peak.size else float(h[-1])


# The cases solved together. Each has its own six initial conditions (and, with a target speed,
# its own `model.periodic.DEFAULT_SPEED_FREE` values), so that every case the issue asks to close
# stays on its fixed point while the shared parameters move. Winter's curves and the timing rows
# weigh on the default cycle only; the targets weigh `target_weight` on each case.
CASES = (
    {"name": "male", "subject": Subject("male", 1.70, 88.0), "speed": None, "winter": True, "target_weight": 1.0,
     "speed_range": (0.95, 1.34)},  # the default cycle inside Table 2's 0.83–1.36 m/s (tests/test_model_walks.py)
    {"name": "female", "subject": Subject("female", 1.62, 60.0), "speed": None, "winter": False, "target_weight": 0.3},
    {"name": "speed1.0", "subject": Subject("male", 1.70, 88.0), "speed": 1.0, "winter": False, "target_weight": 0.3},
    {"name": "speed1.3", "subject": Subject("male", 1.70, 88.0), "speed": 1.3, "winter": False, "target_weight": 0.3},
)


class Objective:
    """The batched residual of the calibration, u = [per case: θ11, θ21, θ22, f·θ̇11, f·θ̇21, f·θ̇22
    (deg, f·deg/s) and, with a target speed, its DEFAULT_SPEED_FREE values / their scale; then the
    shared parameters (p − p0)/SCALE]. Lanes whose inputs were simulated before are taken from a
    cache (a Jacobian column of one case's initial conditions re-simulates only that case)."""

    def __init__(self, keys, start_values: dict, cases=CASES):
        self.keys = tuple(keys)
        self.cases = tuple(cases)
        self.p0 = np.array([float(start_values[k]) for k in self.keys])
        self.scale = np.array([SCALE[k] for k in self.keys])
        self.lo = np.array([BOUNDS[k][0] for k in self.keys])
        self.hi = np.array([BOUNDS[k][1] for k in self.keys])
        self.start_values = dict(start_values)
        self.blocks: dict[str, slice] = {}
        self.free = tuple(DEFAULT_SPEED_FREE)
        self.fscale = np.array([FREE_PARAMETERS[n][2] for n in self.free])
        self.flo = np.array([FREE_PARAMETERS[n][3][0] for n in self.free])
        self.fhi = np.array([FREE_PARAMETERS[n][3][1] for n in self.free])
        self.n_ic = 8 if HAS_STANCE_KNEE and params_from(self.start_values).stance_knee_yield else 6
        self.sizes = [self.n_ic + (len(self.free) if c["speed"] else 0) for c in self.cases]
        self._cache: dict = {}

    def to_u(self, case_starts: list, values: dict | None = None) -> np.ndarray:
        """case_starts: per case (ic6, free values or None)."""
        parts = []
        for c, (ic, fv) in zip(self.cases, case_starts):
            ic = np.asarray(ic, float)
            parts += [ic[:3], DEFAULT_F * ic[3:6]]
            if self.n_ic == 8:  # θ12, f·θ̇12 (0, 0 from a six-value start: Eq. 12's straight knee)
                parts.append(np.array([ic[6], DEFAULT_F * ic[7]]) if ic.size == 8 else np.zeros(2))
            if c["speed"]:
                parts.append(np.asarray(fv, float) / self.fscale)
        p = self.p0 if values is None else np.array([float(values[k]) for k in self.keys])
        parts.append((p - self.p0) / self.scale)
        return np.concatenate(parts)

    def from_u(self, u):
        """([(ic6, free values or None) per case], shared p)."""
        u = np.asarray(u, float)
        out, o = [], 0
        for c, n in zip(self.cases, self.sizes):
            ic = np.concatenate([u[o:o + 3], u[o + 3:o + 6] / DEFAULT_F]
                                + ([[u[o + 6], u[o + 7] / DEFAULT_F]] if self.n_ic == 8 else []))
            fv = u[o + self.n_ic:o + n] * self.fscale if c["speed"] else None
            out.append((ic, fv))
            o += n
        return out, self.p0 + u[o:] * self.scale

    def values(self, p) -> dict:
        return {**self.start_values, **{k: float(v) for k, v in zip(self.keys, np.clip(p, self.lo, self.hi))}}

    def case_rows(self, c, r, k, fv) -> np.ndarray:
        """The rows of one case from lane k of the engine's results r (see the module docstring)."""
        out, names = [], []

        def add(name, vals):
            vals = np.atleast_1d(np.asarray(vals, float))
            out.append(vals)
            names.append((name, vals.size))

        f = DEFAULT_F
        d_th = r.theta_end_deg[k] - r.theta0_deg[k]
        d_dth = r.dtheta_end_deg_s[k] - r.dtheta0_deg_s[k]
        idx = list(FREE_IDX) + list(DEP_IDX)
        per = np.concatenate([d_th[idx], f * d_dth[idx]])
        if c["speed"]:
            per = np.append(per, (r.speed_m_s[k] - c["speed"]) / SPEED_SCALE_M_S)
            fc = np.clip(fv, self.flo, self.fhi)
            add("bounds", W_BOUND * (fv - fc) / self.fscale)
        add("periodic", W_PERIODIC * per)
        pred, knee_peak, ratio, clearance, (sk_peak, sk_pct) = trajectory_measures(r, k, c["subject"].body)
        if c["winter"]:
            add("winter", W_WINTER * ((pred - WINTER_DEG) / (math.sqrt(len(WINTER_PCT)) * RMS_TARGET_DEG)).T.ravel())
            add("timing", [hinge(100 * r.stance_time_s[k] / r.cycle_time_s[k], 58.0, 64.0, 2.0),
                           hinge(r.cycle_time_s[k], 0.95, 1.25, 0.05)])
        ds = r.double_stance_pct[k]
        tgt = [hinge(ds[0], 9.0, 13.5, 1.0), hinge(ds[1], 9.0, 13.5, 1.0)]
        tgt += [hinge(v, 32.0, 44.0, 2.0) for v in np.atleast_1d(r.toe_off_knee_deg[k])]
        tgt += [hinge(v, -18.0, -6.0, 2.0) for v in np.atleast_1d(r.toe_off_ankle_deg[k])]
        fmin = r.toe_force_min_n[k]
        tgt += [hinge(fmin if np.isfinite(fmin) else 0.0, 50.0, np.inf, 50.0)]
        tgt += [hinge(knee_peak, 56.0, 69.0, 2.0), hinge(ratio, 0.0, 0.4, 0.05),
                hinge(r.speed_m_s[k], *c.get("speed_range", (0.95, 1.45)), 0.02)]
        tgt += [hinge(float(np.max(r.knee_at_hs_deg[k])), -1.0, 10.0, 2.0),
                hinge(r.swing_shank_peak_deg_s[k], 0.0, 430.0, 20.0),
                hinge(float(np.max(np.abs(r.thigh_rate_at_hs_deg_s[k]))), 0.0, 120.0, 10.0)]
        if self.n_ic == 8 and c["winter"]:  # issue 9: stance knee peak 10–25° at 10–20 % of the cycle
            tgt += [hinge(sk_peak, 12.0, 23.0, 2.0), hinge(sk_pct, 11.0, 19.0, 2.0)]
        add("targets", c["target_weight"] * W_TARGET * np.array(tgt))
        add("clearance", W_TARGET * hinge(clearance, 0.005, np.inf, 0.0025))
        return out, names

    def __call__(self, U):
        U = np.atleast_2d(np.asarray(U, float))
        decoded = [self.from_u(u) for u in U]
        todo = {}  # cache key -> (case index, ic, params, free values)
        keys = []
        for starts, p in decoded:
            pc = tuple(np.round(np.clip(p, self.lo, self.hi), 12))
            row = []
            for ci, (c, (ic, fv)) in enumerate(zip(self.cases, starts)):
                key = (ci, tuple(np.round(ic, 12)), pc, None if fv is None else tuple(np.round(fv, 12)))
                row.append(key)
                if key not in self._cache and key not in todo and np.isfinite(ic).all():
                    params = params_from(self.values(p))
                    if fv is not None:
                        params = with_free_values(params, self.free, np.clip(fv, self.flo, self.fhi))
                    todo[key] = (ci, ic, params, fv)
            keys.append(row)
        if todo:
            items = list(todo.items())
            c_sub = [self.cases[v[0]]["subject"] for _, v in items]
            r = simulate_lanes(np.array([s.sex == "male" for s in c_sub]), np.array([s.stature_m for s in c_sub]),
                               np.array([s.mass_kg for s in c_sub]), np.array([v[1] for _, v in items]),
                               [v[2] for _, v in items], params_index=np.arange(len(items)), t_max_s=3.0, rtol=RTOL,
                               atol=1e-11, sample_dt_s=SAMPLE_DT_S)
            for k, (key, (ci, ic, params, fv)) in enumerate(items):
                self._cache[key] = self.case_rows(self.cases[ci], r, k, fv) if r.valid[k] else None
        if len(self._cache) > 20000:
            self._cache.clear()
        R, ok = [], np.zeros(len(U), bool)
        for i, ((starts, p), row) in enumerate(zip(decoded, keys)):
            parts = [self._cache.get(key) for key in row]
            if any(x is None for x in parts):
                R.append(None)
                continue
            pc = np.clip(p, self.lo, self.hi)
            vals, names = [], []
            for out, nm in parts:
                vals += out
                names += nm
            vals += [W_PRIOR * (pc - self.p0) / self.scale, W_BOUND * (p - pc) / self.scale]
            names += [("prior", len(p)), ("bounds", len(p))]
            R.append(np.concatenate(vals))
            ok[i] = True
            if not self.blocks:
                o = 0
                for name, size in names:
                    self.blocks.setdefault(name, []).append(slice(o, o + size))
                    o += size
        m = next((x.size for x in R if x is not None), 1)
        return np.array([x if x is not None else np.full(m, np.nan) for x in R]), ok

    def report(self, rvec) -> dict:
        return {name: round(float(sum(np.sum(rvec[s] ** 2) for s in sl)), 4) for name, sl in self.blocks.items()}


def _ic_values(ic) -> np.ndarray:
    """The six initial conditions, or eight with the front knee's θ12, θ̇12 where this checkout has them."""
    return getattr(ic, "as_array8", ic.as_array)()


def periodic_report(params: MuscleParams, case: dict, seed_ic, free_values=None) -> dict:
    """Polish one case onto its exact fixed point (`model.find_periodic_gait` from this seed) and
    report it on the readable path (Winter, landmarks)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    from model import find_periodic_gait
    from periodic import landmarks
    from pipeline.winter import compare_with_winter
    if case["speed"] and free_values is not None:
        params = with_free_values(params, DEFAULT_SPEED_FREE, free_values)
    res = find_periodic_gait(case["subject"], params=params, seed_ic=seed_ic, target_speed_m_s=case["speed"])
    out = {"converged": res.converged, "reason": res.reason, "E": res.E,
           "ic": None if res.ic is None else [round(float(v), 6) for v in _ic_values(res.ic)],
           "free": {k: round(v, 6) for k, v in res.free.items()},
           "floquet_max": float(np.max(np.abs(res.floquet_multipliers))) if res.floquet_multipliers.size else None}
    c = res.cycle
    if c is not None and c.valid:
        s = c.summary()
        out.update({k: s.get(k) for k in ("speed_m_s", "cycle_time_s", "step_length_m", "double_stance_pct",
                                          "contralateral_toe_off_pct", "toe_off_pct", "toe_off_knee_deg",
                                          "toe_off_ankle_deg", "toe_force_min_n", "swing_knee_peak_deg",
                                          "terminal_swing_shank_ratio")})
        if WINTER.exists():
            out["winter_rms_deg"] = {k: round(float(v), 2) for k, v in compare_with_winter(c, WINTER).rms_deg.items()}
            out["landmarks"] = {k: round(float(v), 3) for k, v in landmarks(c).items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--keys", default="all", help="comma-separated names of KEYS to calibrate (default: all)")
    ap.add_argument("--start", default=None, metavar="JSON",
                    help="start from an earlier run's --out (its params and each case's fixed point)")
    ap.add_argument("--cases", default=",".join(c["name"] for c in CASES))
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=220.0, help="stop the solve after about this long")
    ap.add_argument("--out", default=None)
    ap.add_argument("--heel-off", default=None, metavar="ANKLE,RATIO,RAMP",
                    help="start with heel-off on (deg, ratio, deg) and calibrate its three values with the rest")
    ap.add_argument("--set", default=None, metavar="K=V,..", help="override starting values of KEYS (e.g. push_end=-14)")
    ap.add_argument("--landing-knee", type=float, default=None, metavar="J",
                    help="start with the landing knee's impulse limit J (N·m·s) and calibrate it with the rest")
    ap.add_argument("--open-start", action="store_true",
                    help="where the start has no periodic gait for a case, start that case from the solver's "
                         "nearest valid cycle (the periodicity rows then close it)")
    ap.add_argument("--size-scaling", action="store_true",
                    help="state the lumped values for the male 1.70 m 88 kg and scale them to each case's subject "
                         "(MuscleParams.size_reference; a --start that has it keeps it)")
    ap.add_argument("--winter-weight", type=float, default=1.0,
                    help="multiply the Winter block's rows (default 1; the objective printed is the weighted one)")
    args = ap.parse_args()
    global W_WINTER
    W_WINTER = args.winter_weight
    if WINTER_PCT is None:
        raise SystemExit(f"calibrate_gait: Winter's curves not found at {WINTER}")
    start = values_of(MuscleParams())
    if args.heel_off:
        try:
            a, r, w = (float(x) for x in args.heel_off.split(","))
        except ValueError:
            raise SystemExit("--heel-off: expected three numbers ANKLE,RATIO,RAMP") from None
        start.update({"ho_ankle": a, "ho_ratio": r, "ho_ramp": w})
    if args.landing_knee is not None:
        start["knee_imp"] = args.landing_knee
    if args.size_scaling:
        start["size_scaling"] = 1.0
    overrides = {}
    if args.set:
        for kv in args.set.split(","):
            k, _, v = kv.partition("=")
            if k not in BOUNDS:
                raise SystemExit(f"--set: unknown name {k!r}")
            overrides[k] = float(v)
    start.update(overrides)
    all_keys = KEYS + (tuple(HEEL_OFF_BOUNDS) if "ho_ankle" in start or args.start else ()) \
        + (tuple(LANDING_KNEE_BOUNDS) if "knee_imp" in start or args.start else ())
    keys = all_keys if args.keys == "all" else tuple(k for k in args.keys.split(",") if k)
    for k in keys:
        if k not in BOUNDS:
            raise SystemExit(f"--keys: unknown name {k!r}; expected some of {', '.join(KEYS)}")
    names = [n for n in args.cases.split(",") if n]
    cases = [c for c in CASES if c["name"] in names]
    if not cases or cases[0]["name"] != "male":
        raise SystemExit(f"--cases: expected 'male' first, then some of {', '.join(c['name'] for c in CASES)}")
    found = {}
    if args.start:
        run = json.load(open(args.start))
        start.update(run["params"])
        start.update(overrides)   # --set wins over the --start's values
        if args.landing_knee is not None:
            start["knee_imp"] = args.landing_knee
        if args.size_scaling:
            start["size_scaling"] = 1.0
        if "ho_ankle" not in start:
            keys = tuple(k for k in keys if k not in HEEL_OFF_BOUNDS)
        if start.get("knee_imp") is None:
            keys = tuple(k for k in keys if k not in LANDING_KNEE_BOUNDS)
        found = {k: v for k, v in run.get("cases", {}).items() if v.get("ic")}
    starts = []
    for c in cases:
        if c["name"] not in found:  # the start's own fixed point
            from model import find_periodic_gait
            print(f"fixed point of {c['name']} for the start ...", file=sys.stderr)
            res = find_periodic_gait(c["subject"], params=params_from(start), target_speed_m_s=c["speed"])
            if not res.converged and not (args.open_start and res.cycle is not None and res.cycle.valid):
                raise SystemExit(f"calibrate_gait: the starting set has no periodic gait for {c['name']}: {res.reason}")
            if not res.converged:
                print(f"  {c['name']}: no periodic gait at the start; starting from the nearest valid cycle "
                      f"(E {res.cycle.global_error(DEFAULT_F):.3g})", file=sys.stderr)
            found[c["name"]] = {"ic": _ic_values(res.ic).tolist(), "free": res.free}
        fr = found[c["name"]].get("free") or {}
        starts.append((found[c["name"]]["ic"], [fr[n] for n in DEFAULT_SPEED_FREE] if c["speed"] else None))
    if args.out:  # the start and its fixed points, for a --start of a rerun
        Path(args.out + ".start.json").write_text(json.dumps({"params": start, "cases": found}, indent=1, default=float))
    obj = Objective(keys, start, cases)
    u0 = obj.to_u(starts)
    R0, ok0 = obj(u0[None, :])
    if not ok0[0]:
        raise SystemExit("calibrate_gait: the start is not a valid gait in every case")
    print(f"start objective {np.sum(R0[0] ** 2):.4f} by block {obj.report(R0[0])}", file=sys.stderr)
    t0 = time.time()
    h = np.full(u0.size, 1e-3)

    def cb(info):
        print(f"  {time.time() - t0:5.0f} s iteration {info['iteration']}: objective {info['residual_norm'] ** 2:.4f} "
              f"(step {info['step']}, {info['valid_trials']}/{info['trials']} valid)", file=sys.stderr, flush=True)

    u, done, reason, radius = u0, 0, "no iteration", 3.0
    while done < args.iterations and time.time() - t0 < args.seconds:  # chunks of 8, so that --seconds holds
        res = gauss_newton_shooting(obj, u, h=h, tol=0.0, max_iterations=min(8, args.iterations - done), radius=radius,
                                    callback=cb)
        u, reason = res.u, res.reason
        radius = res.history[-1]["radius"] if res.history else radius
        done += max(res.iterations, 1)
        if reason.startswith("stalled") or reason.startswith("no valid"):
            break
    R1, _ = obj(u[None, :])
    print(f"final objective {np.sum(R1[0] ** 2):.4f} by block {obj.report(R1[0])} ({reason})", file=sys.stderr)
    ends, p = obj.from_u(u)
    values = {k: round(float(v), 4) for k, v in obj.values(p).items()}
    params = params_from(values)
    reports = {}
    for c, (ic, fv) in zip(cases, ends):
        print(f"polishing {c['name']} on the readable path ...", file=sys.stderr)
        reports[c["name"]] = periodic_report(params, c, ic, fv)
    out = {"objective": {"start": obj.report(R0[0]), "final": obj.report(R1[0]), "reason": reason},
           "params": values, "ic": reports["male"].get("ic"),
           "cases": {n: {"ic": r.get("ic"), "free": r.get("free")} for n, r in reports.items()},
           "periodic_cycle": reports}
    text = json.dumps(out, indent=1, default=float)
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
