"""A self-contained HTML report of one `ppclmp run` (figures embedded), for a clinician's file.

Sections: subject and recording; strides (time, stance, swing, cadence, variability); the initial
conditions at right toe-off with their uncertainty and source; the predicted cycle(s); the model
fitted to the recording (initial conditions, lumped parameters, per-signal RMS and correlation) and
its segment angular velocities against the measured strides; the joint angles beside Winter's
normative curves when those are at hand; warnings.
"""
from __future__ import annotations

import base64
import html
import io
from pathlib import Path


from model import IC_NAMES

from .atomic import write_text_atomic
from .run import RunResult, shown_cycle

CSS = """body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.2em .6em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}.warn{color:#a40}img{max-width:100%}"""


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return f'<img alt="figure" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _table(header, rows) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _fit_figure(res: RunResult) -> str | None:
    """The fitted cycle's segment rates against the measured stride mean ± SD, one panel per signal."""
    fit = res.fit
    if fit is None or not fit.predicted:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(fit.measured)
    ncol = 2 if len(names) > 1 else 1
    nrow = (len(names) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(10, 3.0 * nrow), constrained_layout=True, squeeze=False)
    color = {"right": "tab:green", "left": "tab:red"}
    for ax, name in zip(axes.ravel(), names):
        m, sd = fit.measured[name]
        ax.fill_between(fit.pct, m - sd, m + sd, color="0.85", label="measured ± SD")
        ax.plot(fit.pct, m, color="0.3", label="measured mean")
        if name in fit.predicted:
            ax.plot(fit.pct, fit.predicted[name], color=color[name.split("_")[0]],
                    label=f"fitted (RMS {fit.rms_deg_s[name]:.0f} deg/s, r {fit.correlation[name]:.3f})")
        ax.set_title(f"{name.replace('_', ' ')} angular velocity (deg/s)", fontsize=9)
        ax.set_xlabel("% stride from right toe-off")
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(names):]:
        ax.set_visible(False)
    return _png(fig)


def _shank_figure(res: RunResult) -> str | None:
    cmp = res.comparison
    if cmp is None:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 3.2), constrained_layout=True)
    ax.fill_between(cmp.pct, cmp.measured_mean_deg_s - cmp.measured_sd_deg_s, cmp.measured_mean_deg_s + cmp.measured_sd_deg_s,
                    color="0.85", label="measured ± SD")
    ax.plot(cmp.pct, cmp.measured_mean_deg_s, color="0.3", label=f"measured mean ({cmp.n_strides} strides)")
    ax.plot(cmp.pct, cmp.predicted_deg_s, color="tab:green", label=f"PPCLMP from the measured ICs (RMS {cmp.rms_deg_s:.0f} deg/s)")
    ax.set_xlabel("% stride from right toe-off")
    ax.set_ylabel("right shank angular velocity (deg/s)")
    ax.legend(fontsize=8)
    return _png(fig)


def _angles_figure(res: RunResult, winter_csv: Path | None) -> str | None:
    cyc = shown_cycle(res)
    if not cyc.valid:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if winter_csv is not None and winter_csv.is_file():
        from .winter import compare_with_winter, plot_comparison
        tmp = io.BytesIO()
        cmpw = compare_with_winter(cyc, winter_csv)
        plot_comparison(cmpw, tmp, title="predicted right-leg angles beside Winter's normative curves")
        return f'<img alt="angles" src="data:image/png;base64,{base64.b64encode(tmp.getvalue()).decode()}">'
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    for ax, j, name in zip(axes, (3, 4, 5), ("hip θ21", "knee θ22", "ankle θ23")):
        ax.plot(cyc.t, cyc.theta[:, j], color="tab:green")
        ax.set_title(name)
        ax.set_xlabel("s from right toe-off")
    return _png(fig)


def render_html(res: RunResult, winter_csv: Path | None = None) -> str:
    s = res.subject
    parts = [f"<!doctype html><meta charset='utf-8'><title>ppclmp report: {html.escape(Path(res.path).name)}</title>",
             f"<style>{CSS}</style><h1>Gait report: {html.escape(Path(res.path).name)}</h1>",
             f"<p>Subject: {s.sex}, {s.stature_m:.2f} m, {s.mass_kg:.0f} kg. "
             f"Events: {len(res.events.events)} ({sum(e.valid for e in res.events.events)} valid) from {res.events.source}.</p>"]
    rows = []
    for side, m in res.events.summaries.items():
        rows.append([side, f"{m.n_valid}/{m.n_strides}", f"{m.stride_s.mean:.3f} ± {m.stride_s.sd:.3f}",
                     f"{m.stance_pct.mean:.1f} ± {m.stance_pct.sd:.1f}", f"{m.cadence_steps_min.mean:.1f} ± {m.cadence_steps_min.sd:.1f}"])
    parts += ["<h2>Strides</h2>", _table(["side", "valid", "stride (s)", "stance (%)", "cadence (steps/min)"], rows)]
    ic = res.initial_conditions
    parts += ["<h2>Initial conditions at right toe-off</h2>",
              f"<p>Recording mean over {ic.n_strides} strides; θ_ij: side 1 left, 2 right; joint 1 hip, 2 knee; flexion positive.</p>",
              _table(["", "mean", "SD", "source", "data share"],
                     [[n, f"{m:.1f}", f"{sd:.1f}", src, f"{sh:.2f}" + (" PRIOR-DOMINATED" if pd else "")]
                      for n, m, sd, src, sh, pd in zip(IC_NAMES, ic.mean, ic.sd, ic.source, ic.data_share, ic.prior_dominated)])]
    parts += [f"<p class='warn'>{html.escape(o['name'])} = {o['value']:.1f} is outside Table 1's range "
              f"{o['range'][0]:g}…{o['range'][1]:g} ({o['beyond']:+.1f} SD past it)</p>" for o in ic.outside_table1()]
    rows = []
    for label, cyc in (("from the measured initial conditions", res.cycle),
                       ("fitted to the recording", None if res.fit is None else res.fit.cycle)):
        if cyc is None:
            continue
        d = cyc.summary()
        if d["valid"]:
            rows.append([label, "yes", f"{d['speed_m_s']:.2f}", f"{d['step_length_m']:.2f}", f"{d['swing_time_s']:.2f}",
                         f"{d['stance_time_s']:.2f}", f"{d['global_error']:.1f}"])
        else:
            rows.append([label, f"no: {d['reason']}", "", "", "", "", ""])
    parts += ["<h2>Predicted gait cycle (PPCLMP)</h2>",
              _table(["cycle", "valid", "speed (m/s)", "step (m)", "swing (s)", "stance (s)", "E (Eq. 17)"], rows)]
    fit = res.fit
    if fit is not None:
        parts += ["<h2>Model fitted to the recording</h2>",
                  f"<p>{'Converged' if fit.converged else 'Not converged'}: {html.escape(fit.reason)} "
                  f"({fit.evaluations} cycles simulated, {fit.seconds:.1f} s; SD from the Jacobian at the optimum).</p>",
                  _table(["variable", "fitted", "SD"],
                         [[n, f"{v:.2f}", f"{sd:.2f}"] for n, v, sd in zip(IC_NAMES, fit.ic.as_array(), fit.ic_sd)]
                         + [[n, f"{v:.4g}", f"{fit.params_sd[n]:.2g}"] for n, v in fit.params.items()]
                         + [["toe-off offset (ms, model t0 after the detected toe-off)", f"{1e3 * fit.toe_off_shift_s:+.0f}",
                             f"{1e3 * fit.toe_off_shift_sd_s:.0f}"]]),
                  _table(["signal", "RMS (deg/s)", "RMS (% of range)", "correlation"],
                         [[n.replace("_", " "), f"{fit.rms_deg_s[n]:.1f}", f"{100 * fit.rms_deg_s[n] / fit.range_deg_s[n]:.1f}",
                           f"{fit.correlation[n]:.3f}"] for n in fit.measured if n in fit.rms_deg_s])]
    for fig in (_fit_figure(res), _shank_figure(res), _angles_figure(res, winter_csv)):
        if fig:
            parts.append(fig)
    if res.warnings:
        parts += ["<h2>Warnings</h2>"] + [f"<p class='warn'>{html.escape(w)}</p>" for w in res.warnings]
    parts.append("<p><small>ppclmp; the model and its limits: docs/equations.md, docs/validation.md.</small></p>")
    return "\n".join(parts)


def write_report(res: RunResult, path, winter_csv: Path | None = None) -> None:
    write_text_atomic(path, render_html(res, winter_csv))


__all__ = ["render_html", "write_report"]
