"""The cohort outputs of `ppclmp batch`: ``summary.csv`` (one row per patient) and ``index.html``
(a sortable table linking each report, cohort plots, and the patients that failed with their
reasons), written together (all or none) from the patients' ``status.json`` files."""
from __future__ import annotations

import base64
import csv
import html
import io
from pathlib import Path

from . import style
from .batch import PATIENTS, patient_dir, read_status
from .report import DISCLAIMER

# summary.csv's columns, in order (units in the names)
COLUMNS = ["patient_id", "status", "reason", "folder", "sex", "stature_m", "mass_kg",
           "right_strides_used", "right_strides_rejected", "left_strides_used", "left_strides_rejected",
           "right_stride_s", "right_stride_sd_s", "right_stride_cv_pct", "left_stride_s", "left_stride_sd_s", "left_stride_cv_pct",
           "right_stance_pct", "left_stance_pct", "right_cadence_steps_min", "left_cadence_steps_min", "ic_strides",
           "predicted_cycle_walks", "fit_converged", "fitted_cycle_walks", "speed_m_s", "step_length_m", "global_error_E",
           "right_shank_fit_rms_pct_of_range", "right_shank_fit_r", "right_shank_fit_agreement",
           "damaged", "n_warnings", "synthetic", "seconds", "recording_sha256", "report"]

# the index table's columns: (column, heading)
SHOWN = [("patient_id", "patient"), ("status", "result"), ("sex", "sex"), ("stature_m", "stature (m)"), ("mass_kg", "mass (kg)"),
         ("right_strides_used", "right strides used"), ("right_stride_s", "right stride time (s)"),
         ("right_stride_cv_pct", "stride time CV (%)"), ("right_cadence_steps_min", "cadence (steps/min)"),
         ("right_stance_pct", "right stance (% of stride)"), ("speed_m_s", "model speed (m/s)"),
         ("fitted_cycle_walks", "fitted model walks"), ("right_shank_fit_agreement", "fit agreement (right shank)"),
         ("global_error_E", "E (Eq. 17)")]

STATUS_WORDS = {"ok": "done", "damaged": "done, file damaged (readable part used)", "failed": "failed",
                "not run": "not run (batch interrupted)"}

JS = """document.querySelectorAll('table.sortable th').forEach(function(th,i){th.style.cursor='pointer';
th.title='click to sort';th.addEventListener('click',function(){var t=th.closest('table'),b=t.tBodies[0],
rows=Array.from(b.rows),asc=th.dataset.dir!=='asc';t.querySelectorAll('th').forEach(function(h){h.dataset.dir='';
h.classList.remove('asc','desc')});th.dataset.dir=asc?'asc':'desc';th.classList.add(asc?'asc':'desc');
rows.sort(function(a,c){var x=a.cells[i].dataset.v||a.cells[i].textContent,y=c.cells[i].dataset.v||c.cells[i].textContent,
nx=parseFloat(x),ny=parseFloat(y),r=(!isNaN(nx)&&!isNaN(ny))?nx-ny:x.localeCompare(y);return asc?r:-r});
rows.forEach(function(r){b.appendChild(r)})})});"""

CSS = """body{font-family:system-ui,sans-serif;max-width:75em;margin:1.5em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:.92em}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:right}
th{background:#f3f3f3;user-select:none}td:first-child,th:first-child,td.l{text-align:left}th.asc::after{content:" ▲"}th.desc::after{content:" ▼"}
.failed{color:#a40}.banner{border:2px solid #a40;padding:.5em .8em;background:#fff8f0}img{max-width:100%}
@media print{body{max-width:none}table,figure{break-inside:avoid}}"""


def _row(spec, out: Path, early: dict, study: dict) -> dict:
    hashes = next((p.get("input_sha256", {}) for p in study["patients"] if p["patient_id"] == spec.patient_id), {})
    row = {"patient_id": spec.patient_id, "folder": spec.folder, "recording_sha256": hashes.get("recording")
           or hashes.get("keypoints") or hashes.get("video") or "",
           "sex": spec.sex, "stature_m": spec.stature_m, "mass_kg": spec.mass_kg}  # the manifest's, until the run's replace them
    if spec.patient_id in early:
        o = early[spec.patient_id]
        row.update(status="failed", reason=o["reason"])
        return row
    st = read_status(patient_dir(out, spec))
    if st is None:
        row.update(status="not run", reason="the batch stopped before this patient finished")
        return row
    row.update(st.get("summary") or {})
    row.update(status=st["status"], reason=st.get("reason", ""), seconds=st.get("seconds"))
    if st["status"] != "failed" and "report.html" in (st.get("files") or {}):
        row["report"] = f"{PATIENTS}/{spec.folder}/report.html"
    return row


def _cell(v) -> str:
    if v is None or v == "":
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def _plots(rows: list[dict]) -> str:
    ok = [r for r in rows if r["status"] in ("ok", "damaged")]
    if not ok:
        return "<p>No patient finished, so there is nothing to plot.</p>"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    ids = [r["patient_id"] for r in ok]
    x = range(len(ok))
    for side, dx in (("right", -0.15), ("left", 0.15)):
        m = [r.get(f"{side}_stride_s") for r in ok]
        sd = [r.get(f"{side}_stride_sd_s") or 0.0 for r in ok]
        xs = [i + dx for i, v in zip(x, m) if v is not None]
        axes[0].errorbar(xs, [v for v in m if v is not None], yerr=[s for v, s in zip(m, sd) if v is not None], fmt="o",
                         color=style.side_color(side), label=f"{side} (mean ± SD)", ms=4, capsize=2)
    axes[0].set_xticks(list(x), ids, rotation=90, fontsize=7)
    axes[0].set_ylabel("stride time (s)")
    axes[0].set_title("Stride time per patient (measured)", fontsize=9)
    axes[0].legend(fontsize=7)
    pts = [(r.get("right_cadence_steps_min"), r.get("speed_m_s")) for r in ok]
    pts = [(a, b) for a, b in pts if a is not None and b is not None]
    if pts:
        axes[1].plot([a for a, _ in pts], [b for _, b in pts], "o", color=style.side_color("right"))
    axes[1].set_xlabel("cadence (steps/min, measured)")
    axes[1].set_ylabel("walking speed (m/s, model)")
    axes[1].set_title("Speed (fitted model) against cadence (measured)", fontsize=9)
    q = [r.get("right_shank_fit_rms_pct_of_range") for r in ok]
    axes[2].bar([i for i, v in zip(x, q) if v is not None], [v for v in q if v is not None], color=style.side_color("right"))
    axes[2].axhline(15, color=style.MEASURED, lw=0.8, ls="--")
    axes[2].set_xticks(list(x), ids, rotation=90, fontsize=7)
    axes[2].set_ylabel("RMS difference (% of the measured range)")
    axes[2].set_title("Fit of the right shank (dashed: 15 %, 'good' limit)", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    alt = (f"Three cohort plots over {len(ok)} patients: stride time per patient with left and right means and SDs; "
           "model walking speed against measured cadence; and the right-shank fit error per patient.")
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'
            "<figcaption>Per patient: measured stride time (left), the fitted model's speed against cadence (middle), "
            "how closely the model follows the measured right shank (right).</figcaption></figure>")


def render_index(rows: list[dict], study: dict, interrupted: bool = False) -> str:
    cfg = study["config"]
    n = {k: sum(r["status"] == k for r in rows) for k in STATUS_WORDS}
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h in SHOWN) + "<th>report</th>"
    body = []
    for r in rows:
        cells = []
        for col, _ in SHOWN:
            v = r.get(col)
            text = STATUS_WORDS.get(v, v) if col == "status" else _cell(v)
            num = f' data-v="{v}"' if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
            cls = (' class="l failed"' if r["status"] in ("failed", "not run") else ' class="l"') if col in ("status", "sex") else ""
            cells.append(f"<td{num}{cls}>{html.escape(str(text))}</td>")
        link = f'<a href="{html.escape(r["report"])}">report</a>' if r.get("report") else ""
        body.append("<tr>" + "".join(cells) + f"<td>{link}</td></tr>")
    bad = [r for r in rows if r["status"] != "ok"]
    problems = "".join(f"<tr><td class='l'>{html.escape(r['patient_id'])}</td><td class='l'>{html.escape(STATUS_WORDS.get(r['status'], r['status']))}</td>"
                       f"<td class='l'>{html.escape(r.get('reason') or '')}</td></tr>" for r in bad)
    parts = ["<!doctype html><html lang='en'><head><meta charset='utf-8'><title>ppclmp report: cohort index</title>",
             f"<meta name='viewport' content='width=device-width'><style>{CSS}</style></head><body>",
             "<h1>Gait study: cohort index</h1>", f"<div class='banner'><strong>{html.escape(DISCLAIMER)}</strong></div>",
             f"<p>{len(rows)} patients: {n['ok']} done, {n['damaged']} done from a damaged file, {n['failed']} failed"
             + (f", {n['not run']} not run (the batch was interrupted; run the same command again to finish)" if n["not run"] else "")
             + f". Generated {html.escape(study['created_utc'])} by {html.escape(cfg['software'])} from "
             f"{html.escape(Path(study['source']['path']).name)} ({html.escape(study['source']['kind'])}); study configuration "
             f"SHA-256 {html.escape(cfg['sha256'][:16])}… (study.json; regenerate with <code>{html.escape(study['regenerate'])}</code>).</p>",
             "<h2>Patients</h2><p>Click a column heading to sort. Measured values come from the gait events; model values "
             "(speed, E) from the PPCLMP model fitted to each recording. CV: stride-to-stride coefficient of variation. "
             "E (Eq. 17): the model cycle's global error, 0 for a perfectly repeating gait.</p>",
             f"<table class='sortable'><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>",
             "<h2>Patients not done, or with problems</h2>",
             (f"<table><thead><tr><th>patient</th><th>result</th><th>reason</th></tr></thead><tbody>{problems}</tbody></table>"
              if bad else "<p>None: every patient finished from an intact file.</p>"),
             "<h2>Cohort plots</h2>", _plots(rows),
             "<p>The same table as CSV: <a href='summary.csv'>summary.csv</a>.</p>",
             f"<script>{JS}</script></body></html>"]
    return "\n".join(parts)


def write_index(out: Path, specs, early: dict, study: dict, interrupted: bool = False) -> list[dict]:
    """summary.csv and index.html from the patients' status files, together (all or none)."""
    from .atomic import OutputSet

    rows = [_row(s, out, early, study) for s in specs]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv(r.get(k)) for k in COLUMNS})
    text = buf.getvalue()
    page = render_index(rows, study, interrupted)
    outs = OutputSet(force=True)
    outs.add(out / "summary.csv", "summary.csv", lambda p: Path(p).write_text(text))
    outs.add(out / "index.html", "index.html", lambda p: Path(p).write_text(page))
    outs.commit()
    return rows


def _csv(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return v
