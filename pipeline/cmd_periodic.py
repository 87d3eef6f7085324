"""`ppclmp periodic`: the initial conditions (and optionally 1–3 lumped parameters) of a periodic
gait, θ_s(t4) = θ_s(t0) and θ̇_s(t4) = θ̇_s(t0) (Eqs. 9–10), by Gauss–Newton shooting
(`model.periodic.find_periodic_gait`)."""
from __future__ import annotations

import json
import sys

from model.state import IC_NAMES  # light: the model itself is imported by run()

from .commands import COMMANDS
from .errors import UsageError
from .options import add_output_options, add_subject_options

# The names of model.periodic.FREE_PARAMETERS, for --help without importing the model (checked by a test).
FREE_NAMES = ("swing_hip_k", "swing_hip_rest", "swing_knee_k", "swing_knee_rest", "ds_hip_k", "ds_hip_rest",
              "ds_knee_k", "ds_knee_rest", "push_off", "push_off_knee_fraction", "push_off_end", "swing_ankle_target")


def add_parser(sub) -> None:
    p = sub.add_parser("periodic", help=COMMANDS["periodic"],
                       description="Solve for the initial conditions at right toe-off whose gait cycle ends where it "
                                   "started (Eqs. 9-10 zero), by Gauss-Newton shooting on the fast engine, verified by "
                                   "the readable path; optionally free 1-3 lumped parameters to reach a target speed. "
                                   "Reports residuals, E (Eq. 17), the Floquet multipliers and the cycle. Exit status 1 "
                                   "if it does not converge.")
    add_subject_options(p, required=True)
    p.add_argument("--speed", type=float, default=None, metavar="M_S",
                   help="target walking speed (m/s); frees push_off, swing_ankle_target and swing_hip_rest unless --free names parameters")
    p.add_argument("--free", default="", metavar="NAMES",
                   help="comma-separated lumped parameters to solve for as well (at most 3): " + ", ".join(FREE_NAMES))
    p.add_argument("--seed-ic", default=None, metavar="IC",
                   help="start θ11,θ21,θ22,θ̇11,θ̇21,θ̇22 (deg, deg/s); default: the best points of Table 1's grid")
    p.add_argument("--rows", choices=["all", "free"], default="all",
                   help="residual to drive to zero: all twelve components of Eqs. 9-10 (default, least squares) or the "
                        "six free ones (square Newton); the reported residuals are always all twelve")
    p.add_argument("--equations", choices=["derived", "paper"], default="derived")
    p.add_argument("--params", choices=["default", "paper"], default="default")
    p.add_argument("--max-iterations", type=int, default=40, metavar="N", help="Gauss-Newton iterations per start (default 40)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    add_output_options(p)
    p.add_argument("--trajectory-csv", "--out", dest="trajectory_csv", metavar="FILE.csv",
                   help="write the periodic cycle's trajectory as CSV (the columns of `ppclmp simulate --trajectory-csv`)")
    p.add_argument("--rerun", metavar="FILE.rrd", help="save a Rerun recording of the periodic cycle (stick figure, joint angles, rates)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    from .rerun_sink import add_live_options

    add_live_options(p, what="the periodic cycle")
    p.set_defaults(func=run)


def _seed(text):
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--seed-ic {text!r}: expected six comma-separated numbers {','.join(IC_NAMES)}") from None
    if len(values) != 6:
        raise UsageError(f"--seed-ic {text!r}: expected 6 values, got {len(values)}")
    return values


def run(args) -> int:
    if not (args.stature_m > 0):
        raise UsageError(f"--stature-m {args.stature_m}: expected positive metres")
    if not (args.mass_kg > 0):
        raise UsageError(f"--mass-kg {args.mass_kg}: expected positive kilograms")
    if args.speed is not None and not (0.1 <= args.speed <= 3.0):
        raise UsageError(f"--speed {args.speed}: expected 0.1..3 m/s")
    if args.max_iterations < 1:
        raise UsageError(f"--max-iterations {args.max_iterations}: expected 1 or more")
    from model import MuscleParams, Subject
    from model.errors import ModelInputError
    from model.periodic import check_free_names, find_periodic_gait

    from .atomic import STDOUT, OutputSet
    from .cmd_simulate import format_summary, write_trajectory_csv
    from .options import generator

    names = [n.strip() for n in args.free.split(",") if n.strip()]
    try:
        free = check_free_names(names)
    except ModelInputError as exc:
        raise UsageError(f"--free {args.free!r}: {exc}") from None
    seed = _seed(args.seed_ic)
    from .rerun_sink import live_targets

    live = live_targets(args)
    outs = OutputSet(force=args.force)
    text_out = outs.add(args.output or STDOUT, "-o/--output")
    csv_out = outs.add(args.trajectory_csv, "--trajectory-csv")
    rrd_out = outs.add(args.rerun, "--rerun")
    subject = Subject(sex=args.sex, stature_m=args.stature_m, mass_kg=args.mass_kg)
    params = MuscleParams.paper() if args.params == "paper" else MuscleParams()

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"ppclmp periodic: {line}", file=sys.stderr, flush=True)

    res = find_periodic_gait(subject, params=params, seed_ic=seed, free=free, target_speed_m_s=args.speed,
                             equations=args.equations, max_iterations=args.max_iterations, rows=args.rows,
                             progress=progress)
    if csv_out is not None:
        if res.cycle is None or not res.cycle.valid:
            outs.items.remove(csv_out)
            print(f"ppclmp periodic: no valid cycle; --trajectory-csv {csv_out.path} not written", file=sys.stderr)
        else:
            csv_out.render = lambda path: write_trajectory_csv(res.cycle, path)
    if rrd_out is not None:
        if res.cycle is None or not len(res.cycle.t):
            outs.items.remove(rrd_out)
            print(f"ppclmp periodic: no cycle; --rerun {rrd_out.path} not written", file=sys.stderr)
        else:
            def _rrd(path):
                from .rerun_sink import emit
                from .rerun_view import log_model_cycle, model_blueprint

                emit(("save", path), model_blueprint(), lambda rec: log_model_cycle(rec, subject.body, res.cycle))
            rrd_out.render = _rrd
    s = res.summary()
    if args.json:
        lines = [json.dumps({"generator": generator(), **s})]
    else:
        lines = [f"{'periodic gait found' if res.converged else 'no periodic gait'}: {res.reason}"]
        if res.ic is not None:
            lines.append("  ic: " + ", ".join(f"{n} {v:.4f}" for n, v in zip(IC_NAMES, res.ic.as_array())))
        lines.append(f"  residuals (readable path): max |eps_theta| {res.residual_theta_deg:.3g} deg, "
                     f"max |eps_dtheta| {res.residual_dtheta_deg_s:.3g} deg/s, E {res.E:.4g}")
        if res.free:
            lines.append("  free: " + ", ".join(f"{k} {v:.5g}" for k, v in res.free.items()))
        lines.append("  Floquet multipliers |lambda|: " + ", ".join(f"{v:.4g}" for v in s["floquet_multipliers"])
                     + (" (stable)" if res.stable else " (unstable)") + f"; cond(DP - I) {res.jacobian_condition:.3g}")
        lines.append(f"  {res.evaluations} cycles simulated, {res.iterations} iterations, {res.seconds:.1f} s")
        if res.cycle is not None:
            lines.append(format_summary(res.cycle.summary(f=res.f)))
    text = "\n".join(lines) + "\n"
    text_out.render = lambda path: path.write_text(text)
    outs.commit()
    if live and res.cycle is not None and len(res.cycle.t):
        from .rerun_sink import emit_live
        from .rerun_view import log_model_cycle, model_blueprint

        emit_live(live, model_blueprint(), lambda rec: log_model_cycle(rec, subject.body, res.cycle), "periodic")
    return 0 if res.converged else 1
