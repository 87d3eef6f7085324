"""The fit to a recording (`model.fit.fit_to_measurement`, issue 10): speed, self-consistency and
real recordings.

    PYTHONPATH=$PWD python benchmarks/fit.py [--seeds 20] [--only self|dorschky|marpino|speed|knee|knee_level|spread] [--repeat 3] [--fit-seeds 3] [--before] [--figure docs/figures/fit_dorschky.png]

* self-consistency: targets synthesised from the model itself (`model.fit.synthetic_target`: the
  readable cycle at known initial conditions and lumped parameters, 10 strides at 100 Hz, white gyro
  noise 0.5 deg/s, a constant residual bias N(0, 1 deg/s) per sensor, the IC prior centred one draw of
  N(0, diag(3°, 3°, 4°, 30, 30, 50 °/s)²) off the truth), fitted back with the periodicity weight 0
  (the true cycles are not periodic: the model's cycles are not) — errors of the fitted ICs and
  parameters against the truth, the fitted right-shank rate against the noise-free truth;
* Dorschky P01 (`sample_data/dorschky_p01_walk.mcap`, the measured stride mean of both shanks and
  thighs repeated): the `ppclmp run` pipeline's fit against the issue's targets, and the fitted
  knee / hip angles against the stride's optical mocap angles (../shared/data);
* Marpino (all five walks, ../shared/data; no subject metadata: male, 1.75 m, 70 kg as the tests);
* ``--only knee``: why the fitted stance knee does not yield (`knee_analysis`: the right-shank cost
  over the stance-knee spring at the fitted Dorschky point, and its profile with the rest refitted);
* ``--only spread [--before]``: the fit's own cost over fit seeds 0-2 on the six recordings (what
  the fit's settings are tuned on; ``--before`` with the s7 settings too);
* ``--only knee_level``: why the fitted knee sits below the mocap knee (`knee_level`: the mocap knee
  against the IMUs' thigh − shank integral, and the fitted θ22 at toe-off with the IC prior, its θ22
  and δ changed).

Seconds are wall time of one fit on this machine with the numba cache warm (the first call compiles);
``--only speed`` fits the Dorschky target ``--repeat`` times and prints wall and CPU seconds, cycles
simulated and the seconds of each stage (`FitResult.stage_seconds`), with the load average (the
machine is shared: wall time under load is not the fit's).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from model import WALKING_IC_DEG, InitialConditions, MuscleParams, Subject, simulate_cycle  # noqa: E402
from model.params import WALKING_KNEE_IC_DEG  # noqa: E402
from model.fit import (DEFAULT_PARAMETERS, LUMPED, FitWeights, cycle_rates, fit_to_measurement, fits_knee_ic,  # noqa: E402
                       synthetic_target)

SHARED = REPO.parent / "shared" / "data"
DORSCHKY_CSV = SHARED / "biomac_imu2d_dorschky" / "P01_normwalking.csv"
DORSCHKY_MCAP = REPO / "sample_data" / "dorschky_p01_walk.mcap"
DORSCHKY_STRIDE_S, DORSCHKY_SPEED = 1.214, 1.292
IC_TRUTH_SD = np.array([2.0, 2.0, 2.0, 15.0, 15.0, 15.0])
KNEE_TRUTH_SD = np.array([1.0, 10.0])  # θ12 (deg), θ̇12 (deg/s) about WALKING_KNEE_IC_DEG


def truth_draw(rng, subject):
    """Known initial conditions and parameters near the walking default that give a valid cycle."""
    base = MuscleParams()
    while True:
        # the default's periodic gait with its front-knee θ12, θ̇12 where the fit has them (knee
        # straight, the six values alone stub a toe with the jointly calibrated yielding knee)
        walk = np.r_[WALKING_IC_DEG, WALKING_KNEE_IC_DEG] if fits_knee_ic(base) else np.array(WALKING_IC_DEG)
        ic = walk + np.r_[IC_TRUTH_SD, KNEE_TRUTH_SD][:walk.size] * rng.standard_normal(walk.size)
        params, pv = base, {}
        for name in DEFAULT_PARAMETERS:
            lp = LUMPED[name]
            v = float(np.clip(lp.get(base) + 0.3 * lp.prior_sd * rng.standard_normal(), lp.lo, lp.hi))
            params, pv[name] = lp.set(params, v), v
        cyc = simulate_cycle(subject, InitialConditions.from_array(ic), params=params)
        if cyc.valid:
            return ic, params, pv, cyc


_LABEL = {"k_hip_swing_nm_per_deg": "k_hip,sw", "rest_hip_swing_deg": "rest_hip,sw", "k_knee_swing_nm_per_deg": "k_knee,sw",
          "rest_knee_swing_deg": "rest_knee,sw", "push_off_nm_per_kg": "push-off", "push_off_knee_fraction": "push knee share",
          "k_knee_ds_nm_per_deg": "k_knee,ds", "rest_knee_ds_deg": "rest_knee,ds", "k_hip_ds_nm_per_deg": "k_hip,ds",
          "rest_hip_ds_deg": "rest_hip,ds", "k_knee_stance_nm_per_deg": "k_knee,st", "rest_knee_stance_deg": "rest_knee,st",
          "d_knee_stance_nms_per_deg": "d_knee,st"}


def _digits(name: str) -> int:
    return 1 if name.startswith("rest") else (3 if "knee_swing" in name or name.startswith("d_") else 2)


def self_consistency(n_seeds: int) -> tuple[str, dict]:
    subject = Subject("male", 1.70, 88.0)
    rows, stats = [], {"ic_err": [], "rms": [], "rms_left": [], "rms_bin": [], "cost_ratio": [], "sec": [], "nfev": [], "conv": [], "p_err": []}
    w = FitWeights(periodic=0.0)
    for seed in range(n_seeds):
        rng = np.random.default_rng(1000 + seed)
        ic, params, pv, truth = truth_draw(rng, subject)
        tg, _ = synthetic_target(subject, ic, params, rng=rng)
        res = fit_to_measurement(subject, tg, weights=w, seed=seed)
        clean = cycle_rates(truth, tg.pct)  # vs res.predicted, which carries the fitted toe-off offset
        cb, fb = cycle_rates(truth, tg.pct, bin_mean=True), cycle_rates(res.cycle, tg.pct, bin_mean=True, shift_s=res.toe_off_shift_s)
        rms_bin = max(float(np.sqrt(np.mean((fb[s] - cb[s]) ** 2))) for s in ("right_shank", "left_shank"))
        from model.fit import _Problem
        prob = _Problem(subject, tg, w, DEFAULT_PARAMETERS, MuscleParams(), 1e-7, 1)
        R, _v = prob.simulate(prob.point(ic, [pv[n] for n in DEFAULT_PARAMETERS])[None])
        c_truth = 0.5 * float(R[0] @ R[0])
        stats["rms_bin"].append(rms_bin)
        stats["cost_ratio"].append(res.cost <= 1.5 * c_truth + 0.5)
        rms_truth = float(np.sqrt(np.mean((res.predicted.get("right_shank", np.nan) - clean["right_shank"]) ** 2)))
        rms_left = float(np.sqrt(np.mean((res.predicted.get("left_shank", np.nan) - clean["left_shank"]) ** 2)))
        stats["rms_left"].append(rms_left)
        err = res.ic.as_array() - ic[:6]  # the six of Eqs. 15-16 (the knee's are not tabled)
        perr = {k: res.params[k] - pv[k] for k in pv}
        stats["ic_err"].append(err)
        stats["p_err"].append([perr[k] for k in DEFAULT_PARAMETERS])
        stats["rms"].append(rms_truth)
        stats["sec"].append(res.seconds)
        stats["nfev"].append(res.evaluations)
        stats["conv"].append(res.converged)
        rows.append(f"| {seed} | {'yes' if res.converged else 'no'} | " + " | ".join(f"{e:+.1f}" for e in err)
                    + " | " + " | ".join(f"{perr[k]:+.{_digits(k)}f}" for k in DEFAULT_PARAMETERS)
                    + f" | {rms_truth:.1f} / {rms_left:.1f} | {rms_bin:.1f} | "
                    f"{res.cost:.2f} / {c_truth:.2f} | "
                    f"{res.evaluations} | {res.seconds:.2f} |")
        print(rows[-1], file=sys.stderr)
    e = np.abs(np.array(stats["ic_err"]))
    pe = np.abs(np.array(stats["p_err"]))
    head = ["| seed | converged | Δθ11 | Δθ21 | Δθ22 | Δθ̇11 | Δθ̇21 | Δθ̇22 | " + " | ".join(f"Δ{_LABEL.get(k, k)}" for k in DEFAULT_PARAMETERS)
            + " | shank RMS vs truth, right / left (°/s) | worse shank, bin means (°/s) | cost fit / truth | cycles | s |",
            "|" + "---|" * (13 + len(DEFAULT_PARAMETERS))]
    rec = sum(b < 15.0 and c for b, c in zip(stats["rms_bin"], stats["cost_ratio"]))
    summ = ["", f"Over {n_seeds} seeds: **recovered {rec}/{n_seeds}** (both shanks' bin means within 15 °/s RMS of the "
            f"truth, the test's tolerance, and the cost ≤ 1.5× the truth's + 0.5); converged {sum(stats['conv'])}/{n_seeds}; |ΔIC| median "
            + ", ".join(f"{v:.1f}" for v in np.median(e, axis=0)) + "; 90th percentile "
            + ", ".join(f"{v:.1f}" for v in np.percentile(e, 90, axis=0))
            + " (deg, deg/s); |Δparam| median " + ", ".join(f"{_LABEL.get(k, k)} {v:.3g}" for k, v in zip(DEFAULT_PARAMETERS, np.median(pe, axis=0)))
            + f"; shank RMS vs the noise-free truth: right median {np.median(stats['rms']):.1f} °/s, 90th percentile "
            f"{np.percentile(stats['rms'], 90):.1f}, max {np.max(stats['rms']):.1f}; left median {np.median(stats['rms_left']):.1f}, "
            f"90th percentile {np.percentile(stats['rms_left'], 90):.1f}, max {np.max(stats['rms_left']):.1f}; "
            f"worse shank's bin-mean RMS (what the fit compares) median {np.median(stats['rms_bin']):.1f} °/s, "
            f"{sum(np.array(stats['rms_bin']) < 12)}/{n_seeds} below 12 °/s; the fit's cost ≤ 1.5× the truth's + 0.5 in "
            f"{sum(stats['cost_ratio'])}/{n_seeds}; "
            f"seconds per fit median {np.median(stats['sec']):.2f} (max {np.max(stats['sec']):.2f}), "
            f"cycles simulated median {int(np.median(stats['nfev']))}."]
    return "\n".join(head + rows + summ), stats


def mocap_angles(pct_to: float, pct: np.ndarray) -> dict:
    """Dorschky's right hip flexion and knee flexion (deg, flexion +) at `pct` % of the stride from right
    toe-off, the toe-off at `pct_to` % of their heel-strike-based stride."""
    d = np.genfromtxt(DORSCHKY_CSV, delimiter=",", names=True)
    u = np.arange(101)
    out = {}
    for name, col, sign in (("hip", "angle_hip_flexion_r_mean", 1.0), ("knee", "angle_knee_angle_r_mean", -1.0)):
        v = np.degrees(sign * d[col])
        v = np.r_[v, v[0]]
        out[name] = np.interp((pct_to + pct) % 100.0, u, v)
    return out


def recording_row(path, label, sex=None, stature=None, mass=None, mocap=False):
    from pipeline.run import run_recording
    t = time.perf_counter()
    res = run_recording(str(path), sex=sex, stature_m=stature, mass_kg=mass)
    wall = time.perf_counter() - t
    fit = res.fit
    cyc = fit.cycle
    s = cyc.summary()
    row = {"label": label, "valid": cyc.valid, "converged": fit.converged, "reason": fit.reason,
           "E": s["global_error"], "speed": s["speed_m_s"], "cycle_s": s["cycle_time_s"],
           "stride_meas_s": res.fit.pct is not None and float(np.mean(np.diff(sorted(
               e.t_s for e in res.events.events if e.valid and e.side == "right" and e.name == "toe_off"))[:1])),
           "seconds_fit": fit.seconds, "evaluations": fit.evaluations, "seconds_run": wall,
           "signals": list(fit.measured)}
    for side in ("right", "left"):
        n = f"{side}_shank"
        row[f"rms_{side}"] = fit.rms_deg_s.get(n, np.nan)
        row[f"pct_{side}"] = 100 * fit.rms_deg_s.get(n, np.nan) / fit.range_deg_s.get(n, np.nan)
        row[f"r_{side}"] = fit.correlation.get(n, np.nan)
    if mocap and cyc.valid:
        toe = sorted(e.t_s for e in res.events.events if e.valid and e.side == "right" and e.name == "toe_off")
        pct_to = 100.0 * ((toe[0] - res.kinematics["right"].time_s[0]) % DORSCHKY_STRIDE_S) / DORSCHKY_STRIDE_S
        pct = np.linspace(0, 100, 101)
        ref = mocap_angles(pct_to, pct)
        tt = (pct / 100.0 * cyc.cycle_time_s + fit.toe_off_shift_s) % cyc.cycle_time_s  # the fitted toe-off offset
        keep = np.r_[True, np.diff(cyc.t) > 0]
        knee = np.interp(tt, cyc.t[keep], cyc.theta[keep, 4])
        hip = np.interp(tt, cyc.t[keep], cyc.theta[keep, 3])
        row["knee_rmse"] = float(np.sqrt(np.mean((knee - ref["knee"]) ** 2)))
        row["knee_r"] = float(np.corrcoef(knee, ref["knee"])[0, 1])
        row["hip_r"] = float(np.corrcoef(hip, ref["hip"])[0, 1])
        row["hip_rmse"] = float(np.sqrt(np.mean((hip - ref["hip"]) ** 2)))
        row["pct_to"] = pct_to
        stance = (pct / 100.0 * cyc.cycle_time_s + fit.toe_off_shift_s) % cyc.cycle_time_s >= cyc.swing_time_s
        d = knee - ref["knee"]
        row["knee_bias"] = float(np.mean(d))
        row["knee_rmse_swing"], row["knee_rmse_stance"] = (float(np.sqrt(np.mean(d[s] ** 2))) for s in (~stance, stance))
        row["knee_bias_swing"], row["knee_bias_stance"] = (float(np.mean(d[s])) for s in (~stance, stance))
        row["knee_peak"], row["knee_peak_ref"] = float(knee.max()), float(ref["knee"].max())
        row["_curves"] = (pct, knee, hip, ref)
    row["_res"] = res
    return row


def fmt(v, spec):
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def dorschky(figure: str | None) -> str:
    if not DORSCHKY_MCAP.is_file():
        return "(sample_data/dorschky_p01_walk.mcap missing)"
    row = recording_row(DORSCHKY_MCAP, "Dorschky P01", mocap=DORSCHKY_CSV.is_file())
    t = ["| quantity | target | fitted | met |", "|---|---|---|---|"]

    def line(name, target, value, ok):
        t.append(f"| {name} | {target} | {value} | {'yes' if ok else '**no**'} |")
    line("fitted cycle valid", "yes", "yes" if row["valid"] else f"no ({row['reason']})", row["valid"])
    line("right shank RMS", "≤ 8 % of range", f"{fmt(row['rms_right'], '.0f')} °/s = {fmt(row['pct_right'], '.1f')} %",
         row["pct_right"] <= 8)
    line("left shank RMS", "(reported)", f"{fmt(row['rms_left'], '.0f')} °/s = {fmt(row['pct_left'], '.1f')} %", True)
    line("right shank r", "≥ 0.97", fmt(row["r_right"], ".3f"), row["r_right"] >= 0.97)
    line("left shank r", "≥ 0.97", fmt(row["r_left"], ".3f"), row["r_left"] >= 0.97)
    E = row["E"] if row["E"] is not None else np.nan
    line("E (Eq. 17, f = 0.1)", "≤ 5", fmt(E, ".1f"), E <= 5)
    sp = row["speed"] if row["speed"] is not None else np.nan
    line("speed", "1.292 m/s ± 10 %", f"{fmt(sp, '.3f')} m/s ({fmt(100 * (sp / DORSCHKY_SPEED - 1), '+.0f')} %)",
         abs(sp / DORSCHKY_SPEED - 1) <= 0.10)
    ct = row["cycle_s"] if row["cycle_s"] is not None else np.nan
    line("stride time", "1.214 s ± 5 %", f"{fmt(ct, '.3f')} s ({fmt(100 * (ct / DORSCHKY_STRIDE_S - 1), '+.1f')} %)",
         abs(ct / DORSCHKY_STRIDE_S - 1) <= 0.05)
    if "knee_rmse" in row:
        line("knee RMSE vs mocap", "≤ 8°", f"{row['knee_rmse']:.1f}°", row["knee_rmse"] <= 8)
        line("knee r vs mocap", "≥ 0.95", f"{row['knee_r']:.3f}", row["knee_r"] >= 0.95)
        line("hip r vs mocap", "≥ 0.95", f"{row['hip_r']:.3f} (RMSE {row['hip_rmse']:.1f}°)", row["hip_r"] >= 0.95)
    fit = row["_res"].fit
    t.append("")
    if "knee_bias" in row:
        t.append(f"Knee against mocap: mean error {row['knee_bias']:+.1f}° (swing {row['knee_bias_swing']:+.1f}°, RMSE "
                 f"{row['knee_rmse_swing']:.1f}°; stance {row['knee_bias_stance']:+.1f}°, RMSE {row['knee_rmse_stance']:.1f}°); "
                 f"peak swing flexion {row['knee_peak']:.0f}° against {row['knee_peak_ref']:.0f}°; without the mean offset "
                 f"the RMSE would be {np.sqrt(max(row['knee_rmse'] ** 2 - row['knee_bias'] ** 2, 0)):.1f}°.")
    t.append(f"Toe-off offset fitted: toe_off_shift_s {1e3 * fit.toe_off_shift_s:+.0f} ± {1e3 * fit.toe_off_shift_sd_s:.0f} ms, "
             f"i.e. the model's t0 lies {-1e3 * fit.toe_off_shift_s:+.0f} ms after the detected right toe-off "
             "(the comparisons above use it).")
    t.append(f"Signals fitted: {', '.join(row['signals'])}; {row['evaluations']} cycles simulated, fit {row['seconds_fit']:.2f} s "
             f"(whole `ppclmp run` {row['seconds_run']:.1f} s); converged: {row['converged']} ({row['reason']}).")
    t.append("Where the fit's time went (s / cycles simulated): " + ", ".join(
        f"{k} {v:.2f} / {fit.stage_evaluations.get(k, 0)}" for k, v in fit.stage_seconds.items()) + ".")
    t.append("Fitted: " + ", ".join(f"{k} {v:.1f}" for k, v in json.loads(json.dumps(fit.summary()["ic"])).items())
             + "; " + ", ".join(f"{k} {v:.4g}" for k, v in fit.params.items()) + ".")
    t.append("Other signals: " + ", ".join(f"{n.replace('_', ' ')} RMS {fit.rms_deg_s[n]:.0f} °/s "
                                          f"({100 * fit.rms_deg_s[n] / fit.range_deg_s[n]:.1f} %), r {fit.correlation[n]:.3f}"
                                          for n in fit.measured if "thigh" in n and n in fit.rms_deg_s) + ".")
    if figure:
        plot(row, figure)
        t.append(f"\nFigure: `{figure}`.")
    return "\n".join(t)


def plot(row, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fit = row["_res"].fit
    names = list(fit.measured)
    n = len(names) + (2 if "_curves" in row else 0)
    ncol = 2
    nrow = (n + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.8 * nrow), constrained_layout=True, squeeze=False)
    col = {"right": "tab:green", "left": "tab:red"}
    axs = list(axes.ravel())
    for ax, name in zip(axs, names):
        m, sd = fit.measured[name]
        ax.fill_between(fit.pct, m - sd, m + sd, color="0.85")
        ax.plot(fit.pct, m, color="0.3", label="measured (Dorschky P01 IMU)")
        if name in fit.predicted:
            ax.plot(fit.pct, fit.predicted[name], color=col[name.split("_")[0]],
                    label=f"fitted: RMS {fit.rms_deg_s[name]:.0f} °/s, r {fit.correlation[name]:.3f}")
        ax.set_title(f"{name.replace('_', ' ')} angular velocity (°/s)", fontsize=9)
        ax.legend(fontsize=7)
    k = len(names)
    if "_curves" in row:
        pct, knee, hip, ref = row["_curves"]
        for ax, name, pred in ((axs[k], "knee", knee), (axs[k + 1], "hip", hip)):
            ax.plot(pct, ref[name], color="0.3", label="mocap (Dorschky P01)")
            ax.plot(pct, pred, color="tab:green", label="fitted cycle θ22" if name == "knee" else "fitted cycle θ21")
            ax.set_title(f"right {name} flexion (deg)", fontsize=9)
            ax.legend(fontsize=7)
        k += 2
    for ax in axs[k:]:
        ax.set_visible(False)
    for ax in axs[:k]:
        ax.set_xlabel("% stride from right toe-off (t = 0)", fontsize=8)
    fig.suptitle(f"PPCLMP fitted to Dorschky P01 walking (x origin: right toe-off); cycle valid: {row['valid']}", fontsize=10)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def marpino() -> str:
    files = sorted((SHARED / "marpino_walking_dataset" / "csv").glob("*.csv"))
    if not files:
        return "(../shared/data/marpino_walking_dataset absent)"
    t = ["| walk | valid | converged | right shank RMS °/s (% range) | r | left shank RMS °/s (% range) | r | E | speed m/s | "
         "cycle s | cycles | fit s |", "|" + "---|" * 12]
    for f in files:
        row = recording_row(f, f.stem, "male", 1.75, 70.0)
        t.append(f"| {f.stem} | {'yes' if row['valid'] else 'no'} | {'yes' if row['converged'] else 'no'} | "
                 f"{fmt(row['rms_right'], '.0f')} ({fmt(row['pct_right'], '.1f')}) | {fmt(row['r_right'], '.3f')} | "
                 f"{fmt(row['rms_left'], '.0f')} ({fmt(row['pct_left'], '.1f')}) | {fmt(row['r_left'], '.3f')} | "
                 f"{fmt(row['E'], '.1f')} | {fmt(row['speed'], '.2f')} | {fmt(row['cycle_s'], '.3f')} | {row['evaluations']} | "
                 f"{row['seconds_fit']:.2f} |")
        print(t[-1], file=sys.stderr)
    return "\n".join(t)


S6_SETTINGS = dict(jacobian_refresh=1, max_iterations=30, screen_iterations=10, rtol=1e-6)
"""`fit_to_measurement`'s settings before s7 (forward-difference Jacobians only)."""
S7_SETTINGS = dict(scan_shift_grid_s=None, hop_shift_grid_s=None)
"""`fit_to_measurement`'s settings before s8 (the scan and the hops at their δ, no grid), for ``--before``."""


def speed(repeat: int, before: bool = False) -> str:
    """The Dorschky fit alone, ``repeat`` times warm: wall and CPU seconds, cycles, stages; with
    ``before`` each repeat also fits with `S7_SETTINGS` (interleaved: the same load for both)."""
    import model.fit as F
    import pipeline.run as R
    captured = {}
    real = F.fit_to_measurement

    def grab(subject, target, **kw):  # run_recording imports model.fit's function when it runs
        captured["args"] = (subject, target)
        return real(subject, target, **kw)
    F.fit_to_measurement = grab
    try:
        R.run_recording(str(DORSCHKY_MCAP))
    finally:
        F.fit_to_measurement = real
    subject, target = captured["args"]
    t = ["| run | settings | wall s | CPU s | cycles | per cycle ms (CPU) | Jacobians FD / Broyden | cost | scan | starts | hops | "
         "polish | readable path |", "|" + "---|" * 13]
    for k in range(repeat):
        for label, kw in ([("s7", S7_SETTINGS)] if before else []) + [("default", {})]:
            w0, c0 = time.perf_counter(), time.process_time()
            fit = fit_to_measurement(subject, target, **kw)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            st, jc = fit.stage_seconds, fit.jacobians
            t.append(f"| {k + 1} | {label} | {wall:.2f} | {cpu:.2f} | {fit.evaluations} | {1e3 * cpu / fit.evaluations:.2f} | "
                     f"{jc.get('forward_difference', 0)} / {jc.get('broyden', 0)} | {fit.cost:.2f} | "
                     + " | ".join(f"{st.get(s, 0.0):.2f}" for s in ("scan", "starts", "hops", "polish", "readable_path")) + " |")
            print(t[-1], file=sys.stderr)
    try:
        load = " (load average %.1f %.1f %.1f)" % tuple(__import__("os").getloadavg())
    except OSError:
        load = ""
    return "\n".join(t) + f"\n\nDorschky P01 target, fit only, numba cache warm{load}."


def _dorschky_fit():
    """(subject, target, FitResult) of `ppclmp run`'s fit on the Dorschky sample."""
    import model.fit as F
    import pipeline.run as R
    captured = {}
    real = F.fit_to_measurement

    def grab(subject, target, **kw):  # run_recording imports model.fit's function when it runs
        captured["args"] = (subject, target)
        captured["res"] = real(subject, target, **kw)
        return captured["res"]
    F.fit_to_measurement = grab
    try:
        R.run_recording(str(DORSCHKY_MCAP))
    finally:
        F.fit_to_measurement = real
    return captured["args"] + (captured["res"],)


def _local_fit(prob, x0, budget=40):
    """A plain least_squares run of `_Problem` ``prob`` from ``x0`` (forward-difference Jacobian on one
    batch of lanes, δ's column analytic): the profile's inner fit."""
    from scipy.optimize import least_squares
    sc = prob.scale

    def fun(z):
        return prob.simulate((z * sc)[None])[0][0]

    def jac(z):
        r0, _v, D = prob.simulate((z * sc)[None], with_dshift=True)
        step = np.where(z + 0.02 <= prob.hi / sc, 0.02, -0.02)
        nf = prob.n - 1
        Rp, _ = prob.simulate((z[None] + np.diag(step)[:nf]) * sc)
        J = np.zeros((r0.shape[1], prob.n))
        J[:, :nf] = ((Rp - r0[0]) / step[:nf, None]).T
        J[:, -1] = D[0] * sc[-1]
        return J
    z0 = np.clip(x0 / sc, prob.lo / sc, prob.hi / sc)
    sol = least_squares(fun, z0, jac=jac, bounds=(prob.lo / sc, prob.hi / sc), method="trf", x_scale="jac", max_nfev=budget)
    r, v = prob.simulate((sol.x * sc)[None])
    return sol.x * sc, 0.5 * float(r[0] @ r[0]), prob.cost_terms(r[0]), bool(v[0])


def _recording_targets():
    """[(name, subject, target)] of `ppclmp run`'s fit for Dorschky P01 and the five Marpino walks (the
    fit itself not run)."""
    import model.fit as F
    import pipeline.run as R

    class _Got(Exception):
        pass
    recs = [("Dorschky P01", DORSCHKY_MCAP, {})] if DORSCHKY_MCAP.is_file() else []
    recs += [(f.stem, f, dict(sex="male", stature_m=1.75, mass_kg=70.0))
             for f in sorted((SHARED / "marpino_walking_dataset" / "csv").glob("*.csv"))]
    out, real = [], F.fit_to_measurement
    for name, path, kw in recs:
        got = {}

        def grab(subject, target, **k):
            got["a"] = (subject, target)
            raise _Got
        F.fit_to_measurement = grab
        try:
            R.run_recording(str(path), **kw)
        except _Got:
            pass
        finally:
            F.fit_to_measurement = real
        out.append((name,) + got["a"])
    return out


def spread(n_fit_seeds: int, before: bool = False) -> str:
    """The fit's own cost over fit seeds 0…n−1 (the scan's draws, the hops' kicks) on all six
    recordings: what the fit's settings are tuned on (never the mocap metrics). With ``before`` also
    `S7_SETTINGS`, and the geometric mean over the recordings of the ratio of the median costs."""
    sets = ([("s7", S7_SETTINGS)] if before else []) + [("default", {})]
    t = ["| recording | " + " | ".join(f"{lab}: cost per fit seed | converged | cycles (mean)" for lab, _ in sets) + " |",
         "|---|" + "---|---|---|" * len(sets)]
    med = {lab: [] for lab, _ in sets}
    for name, subject, target in _recording_targets():
        cells = []
        for lab, kw in sets:
            fits = [fit_to_measurement(subject, target, seed=s, **kw) for s in range(n_fit_seeds)]
            c = [f.cost for f in fits]
            med[lab].append(float(np.median(c)))
            cells.append(" / ".join(f"{v:.2f}" for v in c) + f" | {sum(f.converged for f in fits)}/{len(fits)} | "
                         f"{np.mean([f.evaluations for f in fits]):.0f}")
        t.append(f"| {name} | " + " | ".join(cells) + " |")
        print(t[-1], file=sys.stderr)
    if before:
        r = np.array(med["default"]) / np.array(med["s7"])
        t.append(f"\nMedian cost default / s7 per recording: {', '.join(f'{v:.3f}' for v in r)}; geometric mean "
                 f"{np.exp(np.mean(np.log(r))):.3f}, worst {r.max():.3f}.")
    return "\n".join(t)


def knee_level() -> str:
    """Why the fitted knee sits ≈ 11° below the mocap knee (docs/validation.md, s8): (1) is the mocap
    knee offset? Its shape against the knee the IMUs measure (∫ femur_r_gyro_z − tibia_r_gyro_z, the
    stride's drift removed linearly, its mean set to the mocap's); (2) what holds the fitted θ22 at the
    detected toe-off: the fit rerun with fusion's θ22 estimate moved to the mocap value, with no IC
    prior, with δ held at the force plate's toe-off, and with fusion's θ22 SD ×3."""
    import copy
    if not (DORSCHKY_MCAP.is_file() and DORSCHKY_CSV.is_file()):
        return "(sample_data/dorschky_p01_walk.mcap or ../shared/data/biomac_imu2d_dorschky missing)"
    d = np.genfromtxt(DORSCHKY_CSV, delimiter=",", names=True)
    knee = -np.degrees(d["angle_knee_angle_r_mean"])
    rate = np.degrees(d["femur_r_gyro_z_mean"] - d["tibia_r_gyro_z_mean"])
    dt = DORSCHKY_STRIDE_S / len(rate)
    k_imu = np.r_[0.0, np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)]
    drift = k_imu[-1] + 0.5 * (rate[-1] + rate[0]) * dt
    k_imu = k_imu - drift * np.arange(len(rate)) / len(rate)
    k_imu += knee.mean() - k_imu.mean()
    grf_to = int(np.argmax(d["GRF_GRF_y_r_mean"][40:] < 0.005) + 40)

    def feats(k):  # the heel-strike stride (0 % = right heel strike)
        ts = k[85:].min()
        return ts, k[:40].max(), k[:40].max() - ts, k[20:50].min(), k[grf_to], k.max()
    out = [f"(1) The mocap knee against the IMUs' (heel-strike stride; right toe-off on the force plate at {grf_to} %): knee-rate r "
           f"{np.corrcoef(np.gradient(knee, dt), rate)[0, 1]:.3f}, angle RMS difference {np.sqrt(np.mean((k_imu - knee) ** 2)):.1f}° "
           f"(max {np.abs(k_imu - knee).max():.1f}°), drift of the gyro integral over the stride {drift:+.1f}°.", "",
           "| knee (°) | terminal-swing minimum | loading-response peak | its flexion from that minimum | mid-stance minimum | "
           "at force-plate toe-off | swing peak |", "|---|---|---|---|---|---|---|"]
    for name, k in (("mocap", knee), ("IMU (∫ thigh − shank gyro)", k_imu)):
        out.append(f"| {name} | " + " | ".join(f"{v:.1f}" for v in feats(k)) + " |")
    subject, target, fit = _dorschky_fit()
    from pipeline.run import run_recording
    res = run_recording(str(DORSCHKY_MCAP))
    toe = sorted(e.t_s for e in res.events.events if e.valid and e.side == "right" and e.name == "toe_off")
    pct_to = 100.0 * ((toe[0] - res.kinematics["right"].time_s[0]) % DORSCHKY_STRIDE_S) / DORSCHKY_STRIDE_S
    pct = np.linspace(0, 100, 101)
    ref = mocap_angles(pct_to, pct)["knee"]
    plate_shift = -(grf_to - pct_to) / 100.0 * DORSCHKY_STRIDE_S  # δ that puts the model's t0 at the plate's toe-off

    def model_knee(f, p=pct):
        cyc = f.cycle
        keep = np.r_[True, np.diff(cyc.t) > 0]
        tt = (p / 100.0 * cyc.cycle_time_s + f.toe_off_shift_s) % cyc.cycle_time_s
        return np.interp(tt, cyc.t[keep], cyc.theta[keep, 4])
    k_fit = model_knee(fit, (np.arange(len(knee)) - pct_to) % 100.0)  # on the heel-strike stride
    out.append(f"| fitted cycle (`ppclmp run`'s fit) | " + " | ".join(f"{v:.1f}" for v in feats(k_fit)) + " |")
    i_mid = int(round((30.0 - pct_to) % 100))  # 30 % of the heel-strike stride: mid-stance
    out += ["", f"(2) The fitted θ22 at the detected right toe-off ({pct_to:.1f} % of the heel-strike stride; the force plate's "
            f"{1e3 * -plate_shift:.0f} ms later). Fusion's estimate there: θ22 {target.ic_mean[2]:.1f} ± "
            f"{np.sqrt(target.ic_cov[2, 2]):.1f}° (mocap {ref[0]:.1f}°). Fit seed 0:", "",
            "| fit | cost | δ (ms) | θ22 at the detected toe-off | θ22 at the model's t0 | mid-stance knee (30 % of the HS stride) | "
            "knee RMSE | mean error |", "|---|---|---|---|---|---|---|---|"]
    W = FitWeights()
    cases = [("as `ppclmp run`", target, W, fit)]
    tg = copy.deepcopy(target)
    tg.ic_mean = tg.ic_mean.copy()
    tg.ic_mean[2] = ref[0]
    cases.append((f"fusion's θ22 moved to the mocap's {ref[0]:.1f}°", tg, W, None))
    tg = copy.deepcopy(target)
    C = tg.ic_cov.copy()
    C[2, :] *= 3.0
    C[:, 2] *= 3.0
    tg.ic_cov = C
    cases.append(("fusion's θ22 SD ×3", tg, W, None))
    cases.append(("no IC prior (weight 0)", target, replace_weights(W, ic_prior=0.0), None))
    cases.append((f"δ held at the force plate's toe-off, N({1e3 * plate_shift:.0f} ms, 3 ms)", target,
                  replace_weights(W, toe_off_shift_prior_s=plate_shift, toe_off_shift_prior_sd_s=0.003), None))
    for label, tg, w, f in cases:
        f = f if f is not None else fit_to_measurement(subject, tg, weights=w)
        k = model_knee(f)
        e = k - ref
        out.append(f"| {label} | {f.cost:.2f} | {1e3 * f.toe_off_shift_s:+.0f} | {k[0]:.1f} | {f.ic_values[2]:.1f} | "
                   f"{k[i_mid]:.1f} (mocap {ref[i_mid]:.1f}) | {np.sqrt(np.mean(e ** 2)):.1f}° | {e.mean():+.1f}° |")
        print(out[-1], file=sys.stderr)
    return "\n".join(out)


def replace_weights(w, **kw):
    from dataclasses import replace as _replace
    return _replace(w, **kw)


def knee_analysis() -> str:
    """Why the fitted stance knee does not yield (docs/validation.md): on the Dorschky fit, (1) the
    right-shank cost over the stance-knee spring's (k, rest) with every other variable at the fitted
    point; (2) the profile: at each (k, rest) every other variable refitted (`_local_fit`, 40
    evaluations, continued along rest from the last valid point); (3) the right shank's rate after
    heel strike, measured against the profile's cycles."""
    from dataclasses import replace as _replace

    import model.fit as F
    if not DORSCHKY_MCAP.is_file():
        return "(sample_data/dorschky_p01_walk.mcap missing)"
    if "k_knee_stance_nm_per_deg" not in F.DEFAULT_PARAMETERS:
        return "(the model has no yielding stance knee)"
    t_cpu = time.process_time()
    subject, target, fit = _dorschky_fit()
    names = F.DEFAULT_PARAMETERS
    base = MuscleParams()
    prob = F._Problem(subject, target, FitWeights(), names, base, 1e-6, 1)
    x0 = prob.point(fit.ic_values, [fit.params[n] for n in names], fit.toe_off_shift_s)
    ik, ir = prob.nic + names.index("k_knee_stance_nm_per_deg"), prob.nic + names.index("rest_knee_stance_deg")
    R0, _ = prob.simulate(x0[None])
    c_fit = prob.cost_terms(R0[0])
    ks = np.array([1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0])
    rs = np.array([-5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 30.0])
    X = np.tile(x0, (len(ks) * len(rs), 1))
    X[:, ik], X[:, ir] = np.repeat(ks, len(rs)), np.tile(rs, len(ks))
    Rg, vg = prob.simulate(X)
    out = [f"Fitted point: k {fit.params['k_knee_stance_nm_per_deg']:.2f} Nm/deg, rest {fit.params['rest_knee_stance_deg']:.2f}°, "
           f"cost {0.5 * float(R0[0] @ R0[0]):.2f} (right shank {c_fit['right_shank']:.2f}).", "",
           "(1) Right-shank cost, every other variable at the fitted point (× = not a valid gait):", "",
           "| k (Nm/deg) \\ rest (°) | " + " | ".join(f"{r:g}" for r in rs) + " |", "|" + "---|" * (len(rs) + 1)]
    for a, k in enumerate(ks):
        cells = []
        for b in range(len(rs)):
            q = a * len(rs) + b
            cells.append(f"{prob.cost_terms(Rg[q])['right_shank']:.2f}" if vg[q] else "×")
        out.append(f"| {k:g} | " + " | ".join(cells) + " |")
    others = tuple(n for n in names if n not in ("k_knee_stance_nm_per_deg", "rest_knee_stance_deg"))
    out += ["", "(2) Profile: at each (k, rest) the other variables refitted (the knee's own prior term left out; "
            "LR = heel strike to +150 ms):", "",
            "| k | rest | cost | right shank | left shank | valid | LR min shank rate (°/s) | LR peak knee (°) |", "|" + "---|" * 8]
    curves = {}
    for k in (3.0, 6.0, 10.0, 14.5):
        x = np.r_[fit.ic_values, [fit.params[n] for n in others], fit.toe_off_shift_s]
        for rest in (5.0, 7.5, 10.0, 12.5, 15.0, 20.0):
            pb = F._Problem(subject, target, FitWeights(), others,
                            _replace(base, stance_knee_stiffness_nm_per_deg=k, stance_knee_rest_deg=rest), 1e-6, 1)
            pb.penalty = 1e3
            xn, c, terms, v = _local_fit(pb, x)
            cyc = simulate_cycle(subject, InitialConditions.from_array(xn[:pb.nic]), params=pb.params_of(xn[pb.nic:pb.nic + pb.np_]))
            lr = kp = float("nan")
            if v and cyc.valid:
                x = xn
                keep = np.r_[True, np.diff(cyc.t) > 0]
                tt = cyc.t[keep]
                win = (tt >= cyc.swing_time_s) & (tt <= cyc.swing_time_s + 0.15)
                lr = float((cyc.dtheta[keep][win, 3] - cyc.dtheta[keep][win, 4]).min())
                kp = float(cyc.theta[keep][win, 4].max())
                curves[(k, rest)] = F.cycle_rates(cyc, target.pct, ("right_shank",), shift_s=float(xn[-1]))["right_shank"]
            ok = v and cyc.valid
            out.append(f"| {k:g} | {rest:g} | {c:.2f} | {terms['right_shank']:.2f} | {terms['left_shank']:.2f} | "
                       f"{'yes' if ok else 'no'} | {fmt(lr, '.0f')} | {fmt(kp, '.1f')} |")
            print(out[-1], file=sys.stderr)
    m = target.rates["right_shank"][0]
    sl = slice(int(np.searchsorted(target.pct, 28.0)), int(np.searchsorted(target.pct, 66.0)) + 1)
    out += ["", "(3) Right shank rate (°/s) from late swing through the loading response, % of the stride from the "
            "detected right toe-off:", "", "| | " + " | ".join(f"{p:.0f}" for p in target.pct[sl]) + " |",
            "|" + "---|" * (len(target.pct[sl]) + 1), "| measured | " + " | ".join(f"{v:.0f}" for v in m[sl]) + " |",
            "| fitted | " + " | ".join(f"{v:.0f}" for v in fit.predicted["right_shank"][sl]) + " |"]
    for key in ((3.0, 7.5), (6.0, 10.0), (14.5, 10.0), (14.5, 15.0)):
        if key in curves:
            out.append(f"| profile k {key[0]:g}, rest {key[1]:g} | " + " | ".join(f"{v:.0f}" for v in curves[key][sl]) + " |")
    out.append(f"\n{time.process_time() - t_cpu:.0f} CPU-s.")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--only", choices=["self", "dorschky", "marpino", "speed", "knee", "knee_level", "spread"])
    ap.add_argument("--fit-seeds", type=int, default=3, help="--only spread: fit seeds per recording")
    ap.add_argument("--repeat", type=int, default=3, help="--only speed: fits to time")
    ap.add_argument("--before", action="store_true", help="--only speed / spread: also the s7 settings, interleaved")
    ap.add_argument("--figure", default=None, help="write the Dorschky figure (PNG) here")
    a = ap.parse_args(argv)
    from model import WALKING_IC, simulate_lanes
    simulate_lanes(True, 1.70, 88.0, WALKING_IC.as_array8()[None])  # compile or load the engine
    if a.only == "knee":
        print("### Why the fitted stance knee does not yield (Dorschky P01)\n\n" + knee_analysis() + "\n")
        return 0
    if a.only == "spread":
        print("### The fit's cost over fit seeds, six recordings\n\n" + spread(a.fit_seeds, a.before) + "\n")
        return 0
    if a.only == "knee_level":
        print("### Why the fitted knee sits below the mocap knee (Dorschky P01)\n\n" + knee_level() + "\n")
        return 0
    if a.only == "speed":
        print("### Speed\n\n" + speed(a.repeat, a.before) + "\n")
        return 0
    if a.only in (None, "dorschky"):
        print("### Dorschky P01\n\n" + dorschky(a.figure) + "\n")
    if a.only in (None, "marpino"):
        print("### Marpino walks\n\n" + marpino() + "\n")
    if a.only in (None, "self"):
        text, _ = self_consistency(a.seeds)
        print("### Self-consistency\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
