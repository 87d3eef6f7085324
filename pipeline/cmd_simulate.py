"""`ppclmp simulate`: one PPCLMP gait cycle from the initial conditions at right toe-off."""
from __future__ import annotations

from .commands import COMMANDS

import argparse
import csv
import json

from model import WALKING_IC_DEG, InitialConditions, MuscleParams, Subject, simulate_cycle
from model.state import RATE_NAMES, STATE_NAMES

from .atomic import atomic_path


def _ic(text: str) -> InitialConditions:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--ic {text!r}: expected six comma-separated numbers "
                                         "θ11,θ21,θ22,θ̇11,θ̇21,θ̇22 in deg and deg/s") from None
    if len(values) != 6:
        raise argparse.ArgumentTypeError(f"--ic {text!r}: expected 6 values, got {len(values)}")
    return InitialConditions.from_array(values)


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help=COMMANDS["simulate"],
                       description="Predict one PPCLMP gait cycle (right toe-off to right toe-off).")
    p.add_argument("--sex", choices=["male", "female"], default="male")
    p.add_argument("--stature", type=float, default=1.70, metavar="M", help="stature in metres (default 1.70)")
    p.add_argument("--mass", type=float, default=88.0, metavar="KG", help="body mass in kg (default 88)")
    p.add_argument("--ic", type=_ic, default=_ic(",".join(f"{v:g}" for v in WALKING_IC_DEG)),
                   help="θ11,θ21,θ22,θ̇11,θ̇21,θ̇22 at right toe-off, deg and deg/s (default: model.WALKING_IC_DEG, 16,-8,25,-100,90,145)")
    p.add_argument("--equations", choices=["derived", "paper"], default="derived",
                   help="phase equations: derived from first principles (default) or as printed")
    p.add_argument("--params", choices=["default", "paper"], default="default",
                   help="lumped muscle parameters: the walking default set or Table 1 as printed")
    p.add_argument("--f", type=float, default=0.1, help="weight f of the rate error in E (Eq. 17), default 0.1")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", metavar="FILE.csv", help="write the trajectory (t, θ, θ̇, θ̈, hip) as CSV")
    p.add_argument("--rerun", metavar="FILE.rrd", help="save a Rerun recording (stick figure + joint angles); open with `rerun FILE.rrd`")
    p.set_defaults(func=run)


def run(args) -> int:
    subject = Subject(sex=args.sex, stature_m=args.stature, mass_kg=args.mass)
    params = MuscleParams.paper() if args.params == "paper" else MuscleParams()
    cycle = simulate_cycle(subject, args.ic, params=params, equations=args.equations)
    if args.out:
        write_trajectory_csv(cycle, args.out)
    if args.rerun:
        from .rerun_view import save_cycle_rrd  # rerun-sdk loads slowly; only when asked
        save_cycle_rrd(args.rerun, subject.body, cycle)
    summary = cycle.summary(f=args.f)
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
    return 0


def write_trajectory_csv(cycle, path) -> None:
    header = ["t_s", *[f"{n}_deg" for n in STATE_NAMES], *[f"{n}_deg_s" for n in RATE_NAMES],
              *[f"dd{n}_deg_s2" for n in STATE_NAMES], "hip_x_m", "hip_y_m", "phase"]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(cycle.t)):
            w.writerow([f"{cycle.t[i]:.6f}", *[f"{v:.6f}" for v in cycle.theta[i]], *[f"{v:.6f}" for v in cycle.dtheta[i]],
                        *[f"{v:.4f}" for v in cycle.ddtheta[i]], f"{cycle.hip_xy_m[i, 0]:.6f}", f"{cycle.hip_xy_m[i, 1]:.6f}",
                        cycle.phase[i]])


def format_summary(s: dict) -> str:
    if not s["valid"]:
        lines = [f"invalid gait: {s['reason']} — {s['detail']}"]
    else:
        lines = [f"valid gait cycle ({s['equations']} equations)",
                 f"  speed {s['speed_m_s']:.3f} m/s, step length {s['step_length_m']:.3f} m",
                 f"  swing {s['swing_time_s']:.3f} s, stance {s['stance_time_s']:.3f} s, cycle {s['cycle_time_s']:.3f} s",
                 f"  ε_θ (deg)   {s['error_theta_deg']}",
                 f"  ε_θ̇ (deg/s) {s['error_dtheta_deg_s']}",
                 f"  E (f={s['f']}) = {s['global_error']:.3f}",
                 f"  swing shank peak {s['swing_shank_peak_deg_s']:.0f} deg/s; swing thigh rate at heel strike "
                 f"right {s['thigh_rate_at_hs_deg_s'][0]:.1f}, left {s['thigh_rate_at_hs_deg_s'][1]:.1f} deg/s"]
    lines += ["  events: " + ", ".join(f"{e['side']} {e['name']} {e['t_s']:.4f} s" for e in s["events"])]
    return "\n".join(lines)
