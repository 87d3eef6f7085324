"""`ppclmp batch`: the one-recording job (`pipeline.run.run_recording`) over a cohort, one folder
of outputs per patient and a cohort index.

Layout of ``--out DIR``::

    DIR/index.html            the cohort: sortable table, plots, patients that failed and why
    DIR/summary.csv           one row per patient (the index's table)
    DIR/study.json            the study configuration and the patients with their input hashes;
                              `ppclmp batch DIR/study.json --out DIR2` regenerates every report
    DIR/patients/<folder>/    report.html, run.json, run.rrd, [report.pdf], status.json

How it runs. The parent hashes each patient's input files (SHA-256) and forms the patient's key:
the hash of its manifest row, its input hashes and the study configuration (software version,
a digest of ppclmp's own source, Winter's curves, the outputs asked for). A patient whose
``status.json`` holds that key and whose outputs are all present with the hashes recorded there is
*complete and current* and is skipped (``--force`` redoes it). The rest run as tasks: in this
process (``--jobs 1``), on a local spawn-process pool (default: one worker per core), or on a Dask
distributed cluster (``--scheduler tcp://HOST:PORT``; the input files are shipped to the workers,
so they need not share a file system). A task never raises: a bad recording is a ``failed``
outcome with its reason (one line), a damaged one is ``damaged`` (its results use the readable
part). Each task renders its outputs into memory; the parent moves them into the patient's folder
with `pipeline.atomic.OutputSet` (all or none, Ctrl-C held), ``status.json`` last, so an
interrupted batch leaves no half-written report and the next run redoes only what is missing.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from .batch_manifest import STUDY_FORMAT, BatchInputError, Inputs, PatientSpec, sha256_file
from .pools import spawn_pool

STATUS = "status.json"
PATIENTS = "patients"
OUTPUT_FILES = ("report.html", "run.json", "run.rrd", "report.pdf")
STATUS_FORMAT = "ppclmp-batch-patient-1"


# ---------------------------------------------------------------------------------------------
# Configuration and keys
# ---------------------------------------------------------------------------------------------

def code_digest() -> str:
    """SHA-256 of ppclmp's own Python source (model, fusion, ingest, pipeline) and shipped data:
    a changed computation makes every report stale."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in ("model", "fusion", "ingest", "pipeline"):
        for p in sorted((root / pkg).rglob("*")):
            if p.is_file() and p.suffix in (".py", ".csv", ".json") and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(root)).encode() + b"\x00" + p.read_bytes())
    return h.hexdigest()


def study_config(*, pdf: bool = False, winter_csv: str | os.PathLike | None = None) -> dict:
    """The study configuration: everything besides a patient's own inputs that shapes its outputs."""
    from .options import generator

    w = None if winter_csv is None else {"name": Path(winter_csv).name, "sha256": sha256_file(winter_csv)}
    return {"software": generator(), "code_sha256": code_digest(), "winter": w, "pdf": bool(pdf),
            "outputs": [f for f in OUTPUT_FILES if f != "report.pdf" or pdf],
            "run": {"recover_damaged": True, "fit": "model.fit.fit_to_measurement defaults"}}


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def config_sha256(config: dict) -> str:
    return hashlib.sha256(_canonical(config).encode()).hexdigest()


def patient_key(spec: PatientSpec, hashes: dict, config: dict) -> str:
    """What a patient's outputs are computed from: its row (not its row number), input hashes, config."""
    row = {k: v for k, v in spec.to_dict().items() if k not in ("row", "refused")}
    return hashlib.sha256(_canonical({"patient": row, "inputs": hashes, "config": config}).encode()).hexdigest()


# ---------------------------------------------------------------------------------------------
# One patient (runs in a worker; never raises)
# ---------------------------------------------------------------------------------------------

def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


def _user_errors() -> tuple:
    from fusion.errors import FusionError
    from ingest.errors import IngestError
    from model.errors import ModelInputError

    from .errors import UsageError
    from .run import RunInputError

    return (UsageError, IngestError, ModelInputError, FusionError, RunInputError, OSError)


def summary_row(res, spec: PatientSpec) -> dict:
    """The cohort table's numbers for one patient (units in the names)."""
    import numpy as np

    from .report import agreement, is_synthetic

    def num(x, nd=4):
        return None if x is None or not np.isfinite(x) else round(float(x), nd)

    row: dict = {"sex": res.subject.sex, "stature_m": res.subject.stature_m, "mass_kg": res.subject.mass_kg}
    for side in ("right", "left"):
        s = res.events.summaries.get(side)
        strides = [x for x in res.events.strides if x.side == side]
        row[f"{side}_strides_used"] = sum(x.valid for x in strides)
        row[f"{side}_strides_rejected"] = len(strides) - sum(x.valid for x in strides)
        row[f"{side}_stride_s"] = num(s.stride_s.mean) if s else None
        row[f"{side}_stride_sd_s"] = num(s.stride_s.sd) if s else None
        row[f"{side}_stride_cv_pct"] = num(s.stride_s.cv_pct, 2) if s else None
        row[f"{side}_stance_pct"] = num(s.stance_pct.mean, 2) if s else None
        row[f"{side}_cadence_steps_min"] = num(s.cadence_steps_min.mean, 2) if s else None
    row["ic_strides"] = res.initial_conditions.n_strides
    row["predicted_cycle_walks"] = bool(res.cycle.valid)
    fit = res.fit
    row["fit_converged"] = None if fit is None else bool(fit.converged)
    row["fitted_cycle_walks"] = None if fit is None else bool(fit.cycle.valid)
    cyc = (fit.cycle if fit is not None else res.cycle)
    row["speed_m_s"] = num(cyc.speed_m_s) if cyc.valid else None
    row["step_length_m"] = num(cyc.step_length_m) if cyc.valid else None
    row["global_error_E"] = num(cyc.global_error()) if cyc.valid else None
    if fit is not None and "right_shank" in fit.rms_deg_s:
        pct = 100 * fit.rms_deg_s["right_shank"] / fit.range_deg_s["right_shank"]
        row["right_shank_fit_rms_pct_of_range"] = num(pct, 2)
        row["right_shank_fit_r"] = num(fit.correlation["right_shank"])
        row["right_shank_fit_agreement"] = agreement(pct, fit.correlation["right_shank"])
    else:
        row["right_shank_fit_rms_pct_of_range"] = row["right_shank_fit_r"] = row["right_shank_fit_agreement"] = None
    row["damaged"] = bool(res.recording.damage)
    row["n_warnings"] = len(res.warnings)
    row["synthetic"] = is_synthetic(res.recording)
    return row


def _render(res, spec: PatientSpec, config: dict, prov: dict, tmp: Path) -> dict[str, bytes]:
    """The patient's output files, rendered in `tmp`, as {name: bytes}."""
    from .cli import build_parser
    from .cmd_run import OUTPUTS
    from .options import generator
    from .report import render_html

    winter = None
    if config.get("winter"):
        from .cmd_run import DEFAULT_WINTER

        winter = prov.get("winter_path") or DEFAULT_WINTER
    files: dict[str, bytes] = {}
    html_text = render_html(res, Path(winter) if winter else None, provenance=prov)
    files["report.html"] = html_text.encode()
    doc = {"generator": generator(), "batch": {k: v for k, v in prov.items() if k not in ("config", "winter_path")},
           **res.to_dict()}
    files["run.json"] = (json.dumps(doc, indent=1, allow_nan=False, default=str) + "\n").encode()
    # the .rrd: `ppclmp run --rerun`'s own renderer, with that command's defaults for its other options
    rrd = tmp / "run.rrd"
    run_args = build_parser(["run", "recording"]).parse_args(["run", str(res.path), "--rerun", str(rrd)])
    dict((dest, render) for dest, _, render in OUTPUTS)["rerun"](rrd, res, run_args)
    files["run.rrd"] = rrd.read_bytes()
    if config.get("pdf"):
        from .batch_browser import html_to_pdf

        page = tmp / "report.html"
        page.write_bytes(files["report.html"])
        html_to_pdf(page, tmp / "report.pdf")
        files["report.pdf"] = (tmp / "report.pdf").read_bytes()
    return files


def run_patient(task: dict, payload: dict | None = None) -> dict:
    """One patient end to end → its outcome (a plain dict; never raises but for Ctrl-C).
    `payload` {role: bytes}: the input files themselves (a Dask worker without the parent's disk)."""
    spec = PatientSpec.from_dict(task["spec"])
    config = task["config"]
    t0 = time.monotonic()
    out = {"patient_id": spec.patient_id, "folder": spec.folder, "key": task["key"], "status": "failed", "reason": "",
           "warnings": [], "summary": {}, "files": {}, "worker": f"{os.uname().nodename}:{os.getpid()}"}
    try:
        with tempfile.TemporaryDirectory(prefix="ppclmp-batch-") as tmpd:
            tmp = Path(tmpd)
            paths = spec.files()
            if payload:  # shipped inputs: same file names, in a private folder
                for role, data in payload.items():
                    d = tmp / "in" / role
                    d.mkdir(parents=True)
                    (d / Path(paths[role]).name).write_bytes(data)
                    paths[role] = str(d / Path(paths[role]).name)
            main = paths.get("recording") or paths.get("keypoints") or paths.get("video")
            opts = {}
            if spec.sensor_map:
                opts["sensor_map"] = paths["sensor_map"]
            if spec.time_source:
                opts["time_source"] = spec.time_source
            from .run import run_recording

            res = run_recording(main, sex=spec.sex, stature_m=spec.stature_m, mass_kg=spec.mass_kg, open_options=opts)
            res.path = spec.input_path  # the patient's own path, not the shipped copy's
            res.events.path = spec.input_path
            prov = dict(task["provenance"])
            notes = {"subject from": "manifest" if any(v is not None for v in (spec.sex, spec.stature_m, spec.mass_kg))
                     else "the recording's metadata"}
            if spec.notes:
                notes["notes"] = spec.notes
            unused = [r for r in ("keypoints", "video") if getattr(spec, r) and getattr(spec, r) != spec.input_path]
            if unused:
                notes["also supplied"] = ", ".join(f"{r} {Path(getattr(spec, r)).name} (not used: the IMU recording is)"
                                                   for r in unused)
            prov["subject_notes"] = notes
            out["files"] = _render(res, spec, config, prov, tmp)
            out["summary"] = summary_row(res, spec)
            out["warnings"] = list(res.warnings)
            if res.recording.damage:
                out["status"] = "damaged"
                out["reason"] = "damaged file; results from the readable part: " + "; ".join(res.recording.damage[:2])
            else:
                out["status"] = "ok"
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001  one bad recording never stops the batch
        try:
            user = isinstance(exc, _user_errors())
        except Exception:  # noqa: BLE001
            user = False
        out["reason"] = _describe(exc) if user else f"internal error ({type(exc).__name__}: {_describe(exc)})"
        if not user:
            out["traceback"] = traceback.format_exc(limit=8)
        out["files"] = {}
    out["seconds"] = round(time.monotonic() - t0, 2)
    return out


# ---------------------------------------------------------------------------------------------
# The parent: skip, run, commit
# ---------------------------------------------------------------------------------------------

def patient_dir(out: Path, spec: PatientSpec) -> Path:
    return out / PATIENTS / spec.folder


def read_status(folder: Path) -> dict | None:
    try:
        st = json.loads((folder / STATUS).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return st if isinstance(st, dict) and st.get("format") == STATUS_FORMAT else None


def is_current(folder: Path, key: str) -> bool:
    """The patient's outputs are complete (every file named in status.json, with its hash) and
    current (computed from the same key)."""
    st = read_status(folder)
    if st is None or st.get("key") != key or st.get("status") not in ("ok", "damaged"):
        return False
    files = st.get("files") or {}
    return bool(files) and all(sha256_file(folder / name) == h for name, h in files.items())


def commit_outcome(out: Path, spec: PatientSpec, outcome: dict) -> None:
    """Move the outcome's files into the patient's folder, all or none, status.json last; then drop
    outputs of an earlier run that this one did not produce (so the folder never mixes runs)."""
    from .atomic import OutputSet

    folder = patient_dir(out, spec)
    files = outcome.get("files") or {}
    status = {k: v for k, v in outcome.items() if k != "files"}
    status.update(format=STATUS_FORMAT, files={n: hashlib.sha256(b).hexdigest() for n, b in files.items()},
                  finished_utc=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))
    outs = OutputSet(force=True)
    for name, data in files.items():
        outs.add(folder / name, name, lambda p, data=data: Path(p).write_bytes(data))
    text = json.dumps(status, indent=1, default=str) + "\n"
    outs.add(folder / STATUS, STATUS, lambda p: Path(p).write_text(text))
    outs.commit()
    for name in OUTPUT_FILES:
        if name not in files:
            with contextlib.suppress(FileNotFoundError):
                (folder / name).unlink()


class BatchProgress:
    """Progress on stderr: a one-line bar on a terminal, else one line per finished patient."""

    def __init__(self, total: int, skipped: int, enabled: bool = True, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total, self.done, self.failed, self.skipped = total, 0, 0, skipped
        self.t0 = time.monotonic()
        if enabled and not self.tty:
            print(f"ppclmp batch: {total} patient(s) to run, {skipped} complete and current (skipped)", file=self.stream, flush=True)
        self.draw()

    def update(self, outcome: dict) -> None:
        self.done += 1
        self.failed += outcome["status"] == "failed"
        if self.enabled and not self.tty:
            extra = f": {outcome['reason']}" if outcome["status"] != "ok" else ""
            print(f"ppclmp batch: {self.done}/{self.total} {outcome['patient_id']} {outcome['status']} "
                  f"({outcome.get('seconds', 0):.0f} s){extra}", file=self.stream, flush=True)
        self.draw()

    def draw(self) -> None:
        if not self.tty:
            return
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(frac * 30) + "-" * (30 - int(frac * 30))
        el = time.monotonic() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else float("nan")
        eta_s = f"{int(eta // 60)}m{int(eta % 60):02d}s" if eta == eta else "?"
        self.stream.write(f"\rbatch [{bar}] {self.done}/{self.total} patients, {self.failed} failed, "
                          f"{self.skipped} skipped  ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class StudyRun:
    """What `run_batch` did: the output folder, patients in the study, run and skipped (current),
    the count per status, wall time, the mode ('sequential', 'pool', 'dask') and the index rows.
    (Not `model.BatchResult`, the simulated cycles of many lanes.)"""

    out: Path
    n_patients: int
    ran: int
    skipped: int
    counts: dict
    wall_s: float
    mode: str
    rows: list = field(default_factory=list)

    def summary(self) -> dict:
        return {"out": str(self.out), "index": str(self.out / "index.html"), "n_patients": self.n_patients,
                "ran": self.ran, "skipped": self.skipped, **self.counts, "wall_s": round(self.wall_s, 2), "mode": self.mode}


def check_out_dir(out: Path) -> None:
    """--out must be a new or empty folder, or one an earlier batch wrote (it has study.json)."""
    if out.exists() and not out.is_dir():
        raise BatchInputError(f"--out {out}: is a file; expected a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "study.json").is_file():
        raise BatchInputError(f"--out {out}: the folder is not empty and holds no ppclmp batch (no study.json); "
                              "choose a new or empty folder")


def warm_model(progress: bool = True) -> None:
    """Compile (or load from numba's cache) the model here, with the compile notice on stderr,
    before workers start: on a fresh install the pool's workers then load the cache instead of
    each compiling for minutes in silence. Warm: about a second."""
    from .compile_notice import compile_notice

    with compile_notice("batch", quiet=not progress):
        import numpy as np

        from model import WALKING_IC, Subject, simulate_cycle
        from model.batch import simulate_batch

        subject = Subject(sex="male", stature_m=1.70, mass_kg=88.0)
        simulate_cycle(subject, WALKING_IC)  # the readable path
        ic = np.tile(WALKING_IC.as_array8(), (2, 1))
        simulate_batch(np.full(2, "male"), np.full(2, 1.70), np.full(2, 88.0), ic)  # the fast engine (the fit)


def _pool_task(args):
    task, payload = args
    return run_patient(task, payload)


def _run_local(tasks, jobs, on_done):
    if jobs <= 1 or len(tasks) <= 1:
        for t in tasks:
            on_done(run_patient(t))
        return
    with spawn_pool(min(jobs, len(tasks))) as pool:
        for outcome in pool.imap_unordered(_pool_task, ((t, None) for t in tasks)):
            on_done(outcome)


def connect(address):
    """A `distributed.Client` for `address` (a string) or the given client/cluster itself."""
    try:
        from distributed import Client
    except ImportError:
        raise BatchInputError("--scheduler needs Dask's 'distributed' package, an optional extra: pip install 'ppclmp[cluster]'") from None
    if not isinstance(address, str):
        return (address, False) if isinstance(address, Client) else (Client(address), True)
    try:
        return Client(address, timeout="10s"), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise BatchInputError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None


def _run_dask(client, tasks, on_done):
    """At most a window of patients in flight; each input file shipped (scattered) with its task."""
    from .dask_window import run_windowed

    def submit(t):
        spec = PatientSpec.from_dict(t["spec"])
        payload = {}
        for role, p in spec.files().items():
            with open(p, "rb") as fh:
                payload[role] = fh.read()
        data = client.scatter([payload], hash=False)[0] if payload else None  # one future for the whole dict
        fut = client.submit(run_patient, t, data, pure=False, key=f"ppclmp-batch-{t['key'][:16]}-{time.monotonic_ns()}")
        return fut, (data, t)

    def finished(fut, context):
        data, t = context
        try:
            outcome = fut.result()
        except Exception as exc:  # noqa: BLE001  a worker died: that patient fails, the rest go on
            outcome = {"patient_id": t["spec"]["patient_id"], "folder": t["spec"]["folder"], "key": t["key"],
                       "status": "failed", "reason": f"the Dask worker failed ({type(exc).__name__}: {exc})",
                       "warnings": [], "summary": {}, "files": {}, "seconds": 0.0}
        fut.release()
        if data is not None:
            data.release()
        on_done(outcome)

    run_windowed(client, tasks, submit, finished, extra=1)


def _refused_outcome(spec: PatientSpec, reason: str) -> dict:
    return {"patient_id": spec.patient_id, "folder": spec.folder, "status": "failed", "reason": reason,
            "warnings": [], "summary": {}, "seconds": 0.0}


def run_batch(inputs: Inputs, out: str | os.PathLike, *, pdf: bool = False, jobs: int | None = None, scheduler=None,
              force: bool = False, progress: bool = True, winter_csv: str | os.PathLike | None = None,
              on_done=None) -> StudyRun:
    """Run every patient of `inputs` into `out` (see the module docstring); `on_done(outcome)`
    after each patient is committed (the tests interrupt a batch with it). `winter_csv` None:
    the normative curves shipped with ppclmp."""
    from .batch_index import write_index

    t_start = time.monotonic()
    out = Path(out)
    winter_csv = _checked_options(out, pdf, scheduler, winter_csv)
    config = study_config(pdf=pdf, winter_csv=winter_csv)
    if progress:
        _note_other_software(inputs, config)
    cfg_hash = config_sha256(config)
    generated = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    specs = inputs.specs
    hashes, keys, early = _check_inputs(inputs, config)
    out.mkdir(parents=True, exist_ok=True)
    study = _write_study(out, inputs, config, cfg_hash, hashes, generated, pdf)
    todo, skipped = [], []
    for s in specs:
        if s.patient_id in early:
            continue
        if not force and is_current(patient_dir(out, s), keys[s.patient_id]):
            skipped.append(s.patient_id)
            continue
        prov = _provenance(s, inputs, config, cfg_hash, hashes[s.patient_id], generated, winter_csv)
        todo.append({"spec": s.to_dict(), "config": config, "key": keys[s.patient_id], "provenance": prov})

    by_id = {s.patient_id: s for s in specs}
    for pid, o in early.items():  # recorded in the patient's folder when it has one (no stale report stays linked)
        if by_id[pid].folder:
            commit_outcome(out, by_id[pid], {**o, "key": None, "files": {}})
    bar = BatchProgress(len(todo), len(skipped), enabled=progress)

    def done(outcome):
        commit_outcome(out, by_id[outcome["patient_id"]], outcome)
        bar.update(outcome)
        if on_done is not None:
            on_done(outcome)

    interrupted = False
    try:
        mode = _execute(todo, jobs, scheduler, progress, done)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        rows = write_index(out, specs, early, study, interrupted=interrupted)
    counts = {"ok": 0, "damaged": 0, "failed": 0}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return StudyRun(out, len(specs), len(todo), len(skipped), counts, time.monotonic() - t_start, mode, rows)


def _checked_options(out: Path, pdf: bool, scheduler, winter_csv):
    """--out checked (`check_out_dir`), --pdf's Chromium found (locally); the Winter curves to use."""
    check_out_dir(out)
    if winter_csv is None:  # the copy shipped with ppclmp (as `ppclmp run --report`)
        from .cmd_run import DEFAULT_WINTER

        winter_csv = DEFAULT_WINTER if DEFAULT_WINTER.is_file() else None
    if pdf:
        from .batch_browser import find_chromium

        if scheduler is None and find_chromium() is None:
            raise BatchInputError("--pdf: no Chromium found (install it: apt-get install chromium, or set PPCLMP_CHROMIUM)")
    return winter_csv


def _note_other_software(inputs: Inputs, config: dict) -> None:
    """A note on stderr where a saved study was written by another version of ppclmp or its code."""
    if inputs.kind == "study" and inputs.config:
        old = {k: inputs.config.get(k) for k in ("software", "code_sha256")}
        now = {k: config.get(k) for k in ("software", "code_sha256")}
        if old != now:
            print(f"ppclmp batch: note: the study was saved by {old['software']} (code {str(old['code_sha256'])[:12]}…); "
                  f"this is {now['software']} (code {now['code_sha256'][:12]}…): the reports may differ", file=sys.stderr)


def _check_inputs(inputs: Inputs, config: dict) -> tuple[dict, dict, dict]:
    """Each patient's input files hashed: (hashes, result keys, early outcomes), a patient refused
    by the manifest, with a missing file or with inputs changed since a saved study has an early
    (failed) outcome and no key."""
    saved = inputs.config.get("_hashes", {}) if inputs.kind == "study" else {}
    hashes, keys, early = {}, {}, {}
    for s in inputs.specs:
        if s.refused:
            early[s.patient_id] = _refused_outcome(s, s.refused)
            continue
        hashes[s.patient_id] = {role: sha256_file(p) for role, p in s.files().items()}
        missing = [f"{role} {p}" for role, p in s.files().items() if hashes[s.patient_id][role] is None]
        if missing:
            early[s.patient_id] = _refused_outcome(s, f"input file not found or not readable: {', '.join(missing)}")
            continue
        want = saved.get(s.patient_id)
        if want and want != hashes[s.patient_id]:
            changed = [r for r in want if want.get(r) != hashes[s.patient_id].get(r)]
            early[s.patient_id] = _refused_outcome(s, f"input changed since the study was saved ({', '.join(changed)}: SHA-256 differs)")
            continue
        keys[s.patient_id] = patient_key(s, hashes[s.patient_id], config)
    return hashes, keys, early


def _write_study(out: Path, inputs: Inputs, config: dict, cfg_hash: str, hashes: dict, generated: str, pdf: bool) -> dict:
    """`out`/study.json (atomically): the inputs, their hashes and the configuration, to regenerate the batch."""
    from .atomic import write_text_atomic

    study = {"format": STUDY_FORMAT, "created_utc": generated, "source": {"kind": inputs.kind, "path": inputs.source},
             "config": {**config, "sha256": cfg_hash, "_hashes": hashes},
             "patients": [{**s.to_dict(), "input_sha256": hashes.get(s.patient_id, {})} for s in inputs.specs],
             "regenerate": f"ppclmp batch {out / 'study.json'} --out NEW_DIR" + (" --pdf" if pdf else "")}
    write_text_atomic(out / "study.json", json.dumps(study, indent=1, default=str) + "\n")
    return study


def _provenance(s: PatientSpec, inputs: Inputs, config: dict, cfg_hash: str, hashes: dict, generated: str, winter_csv) -> dict:
    """What a patient's run.json records of where it came from (inputs with their SHA-256, the configuration)."""
    prov = {"generated_utc": generated, "software": config["software"], "patient_id": s.patient_id,
            "study": Path(inputs.source).name, "config_sha256": cfg_hash,
            "config": {k: v for k, v in config.items()},
            "inputs": [{"role": r, "name": Path(p).name, "sha256": hashes[r]} for r, p in s.files().items()]}
    if winter_csv is not None:
        prov["winter_path"] = str(winter_csv)
    return prov


def _execute(todo: list, jobs: int | None, scheduler, progress: bool, done) -> str:
    """Run the patients of `todo` (on Dask, a local process pool or in this process), `done(outcome)`
    after each; the mode it ran in: 'dask', 'pool' or 'sequential'."""
    if scheduler is not None:
        client, own = connect(scheduler)
        try:
            _run_dask(client, todo, done)
        finally:
            if own:
                client.close()
        return "dask"
    if todo:
        warm_model(progress)
    _run_local(todo, jobs or os.cpu_count() or 1, done)
    return "sequential" if jobs == 1 or len(todo) <= 1 else "pool"
