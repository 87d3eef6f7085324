"""Can the paper's swing (Eqs. 5–6: a double pendulum from a fixed hip with a hip and a knee
spring) reproduce a physiological swing at all? Fit k_i13, θ⁰_i13, k_i23, θ⁰_i23 and the hip and
knee damping by forward simulation: start the model's own swing equations (`model.phases.StanceSwing`,
knee free, ankle locked) from Winter's state at toe-off and least-squares the predicted hip and
knee angles against Winter's normative swing (../shared/data/winter_normative).

This is a trajectory fit, not the torque-against-angle regression of `fit_lumped_params.py`: the
swing hip torque is not a function of hip angle (Winter's hip moment swings from +25 to −45 Nm
while the thigh stays near 21° in terminal swing), so a regression fits it poorly (r² 0.5), while a
spring-damper found by simulation reproduces the kinematics. Prints the fit, the RMS per joint, the
peak shank rate and the thigh's rate at the end of swing (docs/equations.md §7).

    python benchmarks/fit_swing_to_winter.py [--cycle-s 1.1] [--toe-off-pct 60]
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from model import MuscleParams, Subject
from model.phases import StanceSwing

WINTER = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "winter_normative" / "winter_normal_cadence_2pct.csv"
NAMES = ("k13 (Nm/deg)", "rest13 (deg)", "damping hip (Nm·s/deg)", "k23 (Nm/deg)", "rest23 (deg)", "damping knee (Nm·s/deg)")


def periodic_rate(x: np.ndarray, dt: float) -> np.ndarray:
    """dx/dt of one periodic gait cycle sampled every dt (spectral derivative)."""
    k = np.fft.rfftfreq(len(x), dt) * 2 * np.pi
    return np.fft.irfft(1j * k * np.fft.rfft(x), len(x))


def params_from(x) -> MuscleParams:
    k13, r13, c1, k23, r23, c2 = (float(v) for v in x)
    p = MuscleParams()
    for side in (1, 2):
        p = p.with_stiffness(side, 1, 3, k13, r13).with_stiffness(side, 2, 3, k23, r23)
    return dataclasses.replace(p, damping_nms_per_deg={"11": c1, "21": c1, "12": c2, "22": c2})


def simulate_swing(subject: Subject, x, y0_rad, t_s):
    """Hip and knee (deg) and shank and thigh rates (deg/s) of the swing leg at t_s."""
    sys = StanceSwing(subject.body, params_from(x), stance_side=1, stance_ankle_xy=np.array([0.0, subject.body.L3]))

    def rhs(_t, y):
        a1, a2 = sys.swing_accel_free(y[0], y[1], y[2], y[3])
        return [y[2], y[3], a1, a2]

    sol = solve_ivp(rhs, (0.0, t_s[-1]), y0_rad, t_eval=t_s, rtol=1e-9, atol=1e-11)
    if sol.status != 0 or sol.y.shape[1] != len(t_s):
        return None
    th1, th2, d1, d2 = np.degrees(sol.y)
    return th1, th2, d1 - d2, d1


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--winter", default=str(WINTER))
    ap.add_argument("--cycle-s", type=float, default=1.1, help="Winter's cycle time at natural cadence")
    ap.add_argument("--toe-off-pct", type=float, default=60.0)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.winter)))
    pct = np.array([float(r["gait_cycle_pct"]) for r in rows])
    hip = np.array([float(r["hip_flexion_deg"]) for r in rows])
    knee = np.array([float(r["knee_flexion_deg"]) for r in rows])
    dt = args.cycle_s * (pct[1] - pct[0]) / 100
    dhip, dknee = periodic_rate(hip, dt), periodic_rate(knee, dt)
    i0 = int(np.argmin(abs(pct - args.toe_off_pct)))
    t_s = (pct[i0:] - pct[i0]) / 100 * args.cycle_s
    y0 = np.radians([hip[i0], knee[i0], dhip[i0], dknee[i0]])
    subject = Subject("male", 1.70, 88.0)
    print(f"Winter swing from {pct[i0]:.0f} % (hip {hip[i0]:.1f}°, knee {knee[i0]:.1f}°, rates {dhip[i0]:.0f}, "
          f"{dknee[i0]:.0f} °/s), {t_s[-1]:.2f} s, 1.70 m 88 kg male")
    w_shank = dhip - dknee
    print(f"Winter: peak shank {np.abs(w_shank[i0:]).max():.0f} °/s, thigh rate at heel strike {dhip[0]:.0f} °/s")

    def resid(x):
        out = simulate_swing(subject, x, y0, t_s)
        if out is None:
            return np.full(2 * len(t_s), 1e3)
        return np.concatenate([out[0] - hip[i0:], out[1] - knee[i0:]])

    lo, hi = [0, -20, 0, 0, 0, 0], [6, 60, 0.2, 3, 90, 0.2]
    fit = least_squares(resid, [2.0, 15.0, 0.01, 0.5, 50.0, 0.01], bounds=(lo, hi), diff_step=1e-3)
    th1, th2, shank, thigh = simulate_swing(subject, fit.x, y0, t_s)
    r = resid(fit.x)
    for name, v in zip(NAMES, fit.x):
        print(f"  {name:26s} {v:8.3f}")
    print(f"RMS hip {np.sqrt(np.mean(r[:len(t_s)] ** 2)):.2f}°, knee {np.sqrt(np.mean(r[len(t_s):] ** 2)):.2f}°; "
          f"peak knee {th2.max():.0f}° (Winter {knee[i0:].max():.0f}°); peak shank {np.abs(shank).max():.0f} °/s; "
          f"thigh rate at the end {thigh[-1]:.0f} °/s")


if __name__ == "__main__":
    main()
