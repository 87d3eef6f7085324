"""`ppclmp simulate`: one PPCLMP gait cycle from the initial conditions at right toe-off."""
from __future__ import annotations

import argparse
import csv
import json

from model.params import WALKING_IC_DEG, WALKING_KNEE_IC_DEG
from model.state import RATE_NAMES, STATE_NAMES, InitialConditions  # light: the model itself is imported by run()

from .commands import COMMANDS
from .atomic import atomic_path
from .options import add_output_options, add_subject_options


def _ic(text: str) -> InitialConditions:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--ic {text!r}: expected six comma-separated numbers "
                                         "θ11,θ21,θ22,θ̇11,θ̇21,θ̇22 in deg and deg/s") from None
    if len(values) not in (6, 8):
        raise argparse.ArgumentTypeError(f"--ic {text!r}: expected 6 values (or 8 with θ12,θ̇12), got {len(values)}")
    return InitialConditions.from_array(values)


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help=COMMANDS["simulate"],
                       description="Predict one PPCLMP gait cycle (right toe-off to right toe-off).")
    add_subject_options(p, defaults={"sex": "male", "stature_m": 1.70, "mass_kg": 88.0})
    p.add_argument("--ic", type=_ic, default=_ic(",".join(repr(float(v)) for v in WALKING_IC_DEG + WALKING_KNEE_IC_DEG)),
                   help="θ11,θ21,θ22,θ̇11,θ̇21,θ̇22 at right toe-off, deg and deg/s, optionally followed by the front "
                        "knee θ12,θ̇12 (the yielding stance knee; default: model.WALKING_IC_DEG and "
                        "model.params.WALKING_KNEE_IC_DEG, the default set's periodic gait)")
    p.add_argument("--equations", choices=["derived", "paper"], default="derived",
                   help="phase equations: derived from first principles (default) or as printed")
    p.add_argument("--params", choices=["default", "paper"], default="default",
                   help="lumped muscle parameters: the walking default set or Table 1 as printed")
    p.add_argument("--f", type=float, default=None, help="weight f of the rate error in E (Eq. 17), default model.DEFAULT_F (0.1)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    add_output_options(p)
    p.add_argument("--trajectory-csv", "--out", dest="trajectory_csv", metavar="FILE.csv",
                   help="write the trajectory (t, θ, θ̇, θ̈, hip) as CSV (--out: the old spelling)")
    p.add_argument("--rerun", metavar="FILE.rrd", help="save a Rerun recording (stick figure + joint angles); open with `rerun FILE.rrd`")
    p.add_argument("--quiet", action="store_true", help="no compile notices")
    from .rerun_sink import add_live_options

    add_live_options(p, what="the cycle")
    p.set_defaults(func=run)


def run(args) -> int:
    from .atomic import STDOUT, OutputSet
    from .options import generator

    from .rerun_sink import live_targets

    live = live_targets(args)
    outs = OutputSet(force=args.force)  # before any work
    text_out = outs.add(args.output or STDOUT, "-o/--output")
    csv_out = outs.add(args.trajectory_csv, "--trajectory-csv")
    rrd_out = outs.add(args.rerun, "--rerun")

    from model import DEFAULT_F, MuscleParams, Subject, simulate_cycle
    subject = Subject(sex=args.sex, stature_m=args.stature_m, mass_kg=args.mass_kg)
    params = MuscleParams.paper() if args.params == "paper" else MuscleParams()
    cycle = simulate_cycle(subject, args.ic, params=params, equations=args.equations)
    if csv_out:
        csv_out.render = lambda path: write_trajectory_csv(cycle, path)
    if rrd_out:
        def _rrd(path):
            from .rerun_sink import emit  # rerun-sdk loads slowly; only when asked
            from .rerun_view import log_model_cycle, model_blueprint

            emit(("save", path), model_blueprint(), lambda rec: log_model_cycle(rec, subject.body, cycle))
        rrd_out.render = _rrd
    summary = cycle.summary(f=DEFAULT_F if args.f is None else args.f)
    text = json.dumps({"generator": generator(), **summary}) if args.json else format_summary(summary)
    text_out.render = lambda path: path.write_text(text + "\n")
    outs.commit()
    if live:
        from .rerun_sink import emit_live
        from .rerun_view import log_model_cycle, model_blueprint

        emit_live(live, model_blueprint(), lambda rec: log_model_cycle(rec, subject.body, cycle), "simulate")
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
        reason, detail = str(s["reason"]), s.get("detail") or ""
        if detail.startswith(reason):  # the detail often restates the reason: print it once
            detail = detail[len(reason):].lstrip(" :—-")
        lines = [f"invalid gait: {reason}" + (f" — {detail}" if detail else "")]
    else:
        lines = [f"valid gait cycle ({s['equations']} equations)",
                 f"  speed {s['speed_m_s']:.3f} m/s, step length {s['step_length_m']:.3f} m",
                 f"  swing {s['swing_time_s']:.3f} s, stance {s['stance_time_s']:.3f} s, cycle {s['cycle_time_s']:.3f} s",
                 f"  ε_θ (deg)   {s['error_theta_deg']}",
                 f"  ε_θ̇ (deg/s) {s['error_dtheta_deg_s']}",
                 f"  E (f={s['f']}) = {s['global_error']:.3f}",
                 f"  swing shank peak {s['swing_shank_peak_deg_s']:.0f} deg/s; swing thigh rate at heel strike "
                 f"right {s['thigh_rate_at_hs_deg_s'][0]:.1f}, left {s['thigh_rate_at_hs_deg_s'][1]:.1f} deg/s"]
    if s["events"]:
        lines += ["  events: " + ", ".join(f"{e['side']} {e['name']} {e['t_s']:.4f} s" for e in s["events"])]
    return "\n".join(lines)
