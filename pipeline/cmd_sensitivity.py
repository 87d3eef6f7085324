"""`ppclmp sensitivity`: the paper's Table 3 from a sweep's Parquet file."""
from __future__ import annotations

import csv
import json
import math

import numpy as np

from model.sensitivity import CODINGS, PAPER_N_VALID, SS_KINDS, paper_comparison_markdown, sensitivity_table
from model.state import IC_NAMES

from .commands import COMMANDS
from .errors import UsageError
from .options import add_output_options

INPUTS = (*IC_NAMES, "sex", "stature_m", "mass_kg")
# model.batch's EPS_THETA_NAMES, EPS_DTHETA_NAMES (spelled out: importing model.batch loads the
# numba model, which `ppclmp sensitivity` does not need; tests/test_sweep_sensitivity checks they agree)
OUTPUTS = (*(f"eps_theta{i}{j}" for i in (1, 2) for j in (1, 2, 3)), *(f"eps_dtheta{i}{j}" for i in (1, 2) for j in (1, 2, 3)),
           "step_length_m", "swing_time_s", "stance_time_s")
EXTRA_OUTPUTS = ("cycle_time_s", "speed_m_s", "E")
LABELS = {**{f"eps_theta{i}{j}": f"ε{i}{j} (deg)" for i in (1, 2) for j in (1, 2, 3)},
          **{f"eps_dtheta{i}{j}": f"ε̇{i}{j} (deg/s)" for i in (1, 2) for j in (1, 2, 3)},
          "step_length_m": "S_L (m)", "swing_time_s": "T_SW (s)", "stance_time_s": "T_ST (s)",
          "cycle_time_s": "T_cycle (s)", "speed_m_s": "speed (m/s)", "E": "E",
          "theta11": "θ11(t0)", "theta21": "θ21(t0)", "theta22": "θ22(t0)", "dtheta11": "θ̇11(t0)",
          "dtheta21": "θ̇21(t0)", "dtheta22": "θ̇22(t0)", "sex": "gender", "stature_m": "L0", "mass_kg": "M0"}


def add_parser(sub) -> None:
    p = sub.add_parser("sensitivity", help=COMMANDS["sensitivity"],
                       description="The paper's Table 3 from `ppclmp sweep` results: per output (ε, step length, swing and "
                                   "stance time) its mean, SD, min, max over the valid combinations and the percentage of "
                                   "its variation explained by each input (regression sums of squares, see "
                                   "model/sensitivity.py), plus the failed combinations counted by reason.")
    p.add_argument("results", metavar="results.parquet")
    p.add_argument("--ss", choices=SS_KINDS, default="type2",
                   help="sums of squares: type2 (default; drop-one-input), sequential (type I, in input order) or "
                        "simple (each input alone)")
    p.add_argument("--coding", choices=CODINGS, default="linear",
                   help="inputs as numeric regressors (linear, default) or as categorical ANOVA factors (factor)")
    p.add_argument("--md", metavar="FILE.md", help="write the Markdown report here")
    p.add_argument("--csv", metavar="FILE.csv", help="write the table as CSV here (rows: statistics, columns: outputs)")
    p.add_argument("--paper", action="store_true",
                   help="add the paper's Table 3 beside ours (statistics; %% explained by ours and by single-input "
                        "regressions, as the paper's 'series of regressions')")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object instead of Markdown")
    add_output_options(p, "the Markdown (or --json) output")
    p.set_defaults(func=run)


def compute(path, ss="type2", coding="linear"):
    from .sweep import SweepInputError, read_results

    need = [*INPUTS, "valid", "reason", *OUTPUTS, *EXTRA_OUTPUTS]
    try:
        cols, meta = read_results(path)
    except SweepInputError as exc:
        raise UsageError(str(exc)) from None
    missing = [c for c in need if c not in cols]
    if missing:
        raise UsageError(f"{path}: not a ppclmp sweep results file: missing column(s) {', '.join(missing)}")
    inputs = {n: np.asarray(cols[n], dtype=float) for n in IC_NAMES}
    inputs["sex"] = (np.asarray(cols["sex"], dtype=object) == "male").astype(float)
    inputs["stature_m"] = np.asarray(cols["stature_m"], dtype=float)
    inputs["mass_kg"] = np.asarray(cols["mass_kg"], dtype=float)
    outputs = {n: np.asarray(cols[n], dtype=float) for n in (*OUTPUTS, *EXTRA_OUTPUTS)}
    table = sensitivity_table(inputs, outputs, cols["valid"], cols["reason"], ss=ss, coding=coding)
    table.collinear = collinear_inputs(inputs, np.asarray(cols["valid"], dtype=bool))
    return table, meta


def collinear_inputs(inputs: dict, valid: np.ndarray, tol: float = 1e-9) -> list[str]:
    """Inputs that vary but are an exact linear function of the other inputs over the valid rows
    (e.g. stature and mass with only two subjects): their drop-one (type2) share is 0 by
    construction, not because they do not matter."""
    names = [k for k, v in inputs.items() if np.ptp(np.asarray(v, float)[valid]) > 0] if valid.any() else []
    if len(names) < 2:
        return []
    X = np.column_stack([np.asarray(inputs[k], float)[valid] for k in names])
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    out = []
    for j, name in enumerate(names):
        others = np.column_stack([np.ones(len(X)), np.delete(X, j, axis=1)])
        coef, *_ = np.linalg.lstsq(others, X[:, j], rcond=None)
        if np.sum((X[:, j] - others @ coef) ** 2) <= tol * len(X):
            out.append(name)
    return out


def collinear_warning(table) -> str | None:
    names = getattr(table, "collinear", [])
    if not names:
        return None
    return (f"inputs {', '.join(names)} are collinear over the valid combinations (each a linear function of the others): "
            f"their {table.ss} % explained is shared, not attributable (0 % for type2 by construction); vary them "
            "independently in the sweep, or compare with --ss simple")


def paper_section(path, ss, coding, table) -> str:
    simple = table if ss == "simple" else compute(path, ss="simple", coding=coding)[0]
    labels = {k: v.split(" (")[0].replace("(t0)", "") for k, v in LABELS.items()}
    return "\n".join(["", "## Beside the paper's Table 3", "",
                      f"Paper: {PAPER_N_VALID:,} valid combinations (Table 3's caption). '-' in a paper row: the paper's own "
                      "dash or a value missing from the available text of its table.", "",
                      paper_comparison_markdown(table, simple if ss != "simple" else None, labels=labels), ""])


def markdown(table, meta, path) -> str:
    f = meta.get("ppclmp.f", "?")
    lines = [f"# Sensitivity analysis (Table 3) of `{path}`", "",
             f"{table.n_valid:,} valid of {table.n_total:,} combinations ({table.valid_fraction:.2%}); "
             f"equations {meta.get('ppclmp.equations', '?')}, engine {meta.get('ppclmp.engine', '?')}, E with f = {f}.",
             f"% explained: {table.ss} sums of squares of a least-squares regression on all inputs "
             f"({table.coding} coding; gender 1 = male), as % of the output's total sum of squares; "
             "'-' = the output does not vary.", "",
             table.to_markdown(labels=LABELS), "", "## Failed combinations by reason", "",
             "| reason | count | % of all |", "|---|---:|---:|"]
    for r, c in table.reasons.items():
        lines.append(f"| {r} | {c:,} | {100 * c / table.n_total:.2f} |")
    warn = collinear_warning(table)
    if warn:
        lines += ["", f"**Warning:** {warn}."]
    if table.valid_by_level:
        lines += ["", "## Valid fraction by input level", "", "| input | level: % valid |", "|---|---|"]
        for name, levels in table.valid_by_level.items():
            lines.append(f"| {LABELS.get(name, name)} | "
                         + ", ".join(f"{_level(name, lv)}: {100 * fr:.1f}" for lv, fr in levels.items()) + " |")
    return "\n".join(lines) + "\n"


def _level(name, lv) -> str:
    if name == "sex":
        return "M" if lv == 1.0 else "F"
    return f"{lv:g}"


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def as_json(table, meta) -> dict:
    return {"n_total": table.n_total, "n_valid": table.n_valid, "valid_fraction": table.valid_fraction,
            "ss": table.ss, "coding": table.coding, "f": meta.get("ppclmp.f"),
            "stats": {o: {k: _num(v) for k, v in s.items()} for o, s in table.stats.items()},
            "percent": {o: {i: _num(v) for i, v in p.items()} for o, p in table.percent.items()},
            "r2_percent": {o: _num(v) for o, v in table.r2_percent.items()}, "reasons": table.reasons,
            "valid_by_level": {i: {f"{lv:g}": fr for lv, fr in lv_map.items()} for i, lv_map in table.valid_by_level.items()},
            "collinear_inputs": list(getattr(table, "collinear", []))}


def _write_csv_rows(table, fh) -> None:
    w = csv.writer(fh)
    w.writerow(["quantity", *table.outputs])
    for q in ("n", "mean", "sd", "min", "max"):
        w.writerow([q, *[_fmt(table.stats[o][q]) for o in table.outputs]])
    for i in table.inputs:
        w.writerow([f"pct_{i}", *[_fmt(table.percent[o][i]) for o in table.outputs]])
    w.writerow(["r2_percent", *[_fmt(table.r2_percent[o]) for o in table.outputs]])


def _fmt(v) -> str:
    return "" if v is None or not math.isfinite(v) else repr(float(v)) if not float(v).is_integer() else str(int(v))


def run(args) -> int:
    import sys

    from .atomic import STDOUT, OutputSet
    from .options import generator

    outs = OutputSet(force=args.force, inputs=[args.results])
    text_out = outs.add(args.output or STDOUT, "-o/--output")
    md_out = outs.add(args.md, "--md")
    csv_out = outs.add(args.csv, "--csv")
    table, meta = compute(args.results, ss=args.ss, coding=args.coding)
    md = markdown(table, meta, args.results)
    if args.paper:
        md += paper_section(args.results, args.ss, args.coding, table)
    warn = collinear_warning(table)
    if warn:
        print(f"ppclmp sensitivity: warning: {warn}", file=sys.stderr)
    if md_out:
        md_out.render = lambda path: path.write_text(md)
    if csv_out:
        def _csv(path):
            with open(path, "w", newline="") as fh:
                _write_csv_rows(table, fh)
        csv_out.render = _csv
    text = json.dumps({"generator": generator(), **as_json(table, meta)}) + "\n" if args.json else md
    text_out.render = lambda path: path.write_text(text)
    outs.commit()
    return 0
