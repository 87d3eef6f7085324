"""The sweep runner: many PPCLMP gait cycles in chunks, to one Parquet file, resumable.

Layout while a sweep runs (``<out>`` = e.g. ``results.parquet``):

    <out>.parts/manifest.json          what is being computed (inputs' fingerprint, sizes, settings)
    <out>.parts/part-000000.parquet    one file per finished chunk, each written atomically
    ...

Each chunk (default 2,000 combinations) is computed by a worker — a local process pool
(`workers`, default the machine's cores; 1 = in this process) or a Dask distributed cluster
(`scheduler`, e.g. ``tcp://10.0.0.5:8786``, or a `distributed.Client`) — and returned to this
process, which writes its part (so Dask workers need no shared file system). With the fast engine
(`model.engine`, numba-parallel over lanes) the local chunks run in this process on `workers`
threads instead of a process pool. A rerun with the same
inputs skips every chunk whose part exists and validates (row count, fingerprint and chunk number in
its metadata); a part that does not validate is computed again. When all parts are there they are
combined, in combination order, atomically into ``<out>`` and the parts folder is removed. A rerun
with different inputs refuses to mix them (remove the parts folder or choose another ``--out``).
"The same inputs" (the fingerprint in the manifest and in every part's metadata) means: the initial
conditions, subjects, lumped parameters, equations, resolved engine, f, chunk size and the source of
the `model` package, so parts computed by other model code are never combined with new ones.

Grid and subject files (`load_grid`, `load_subjects`):
- ``--grid paper``: Table 1's 19,440 initial conditions (`model.grid`);
- ``--grid FILE.csv``: one initial condition per row, columns theta11, theta21, theta22, dtheta11,
  dtheta21, dtheta22 (deg, deg/s; other columns are refused);
- ``--grid FILE.json``: ranges, one entry per initial condition, each ``[start, stop, step]``
  (Table 1's notation, stop inclusive), ``{"start": …, "stop": …, "step": …}``, ``{"values": […]}``
  or a single number; all combinations, θ11 fastest;
- ``--subjects paper``: Table 1's 18 subjects; ``--subjects FILE.csv``: columns sex (male/female or
  M/F), stature_m, mass_kg.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from model.batch import COLUMNS, DEFAULT_F, EPS_DTHETA_NAMES, EPS_THETA_NAMES, GAIT_NAMES, resolve_engine, simulate_batch
from model.errors import ModelInputError
from model.grid import Combinations, Subjects, ic_grid, paper_ic_grid, paper_subjects, range_values
from model.params import MuscleParams
from model.state import IC_NAMES

from .atomic import atomic_path
from .pools import spawn_pool

FORMAT = "ppclmp-sweep/1"
DEFAULT_CHUNK = 2000
FILE_COLUMNS = ("combination", *COLUMNS)
_FLOATS = (*IC_NAMES, "stature_m", "mass_kg", *EPS_THETA_NAMES, *EPS_DTHETA_NAMES, "E", *GAIT_NAMES)
SCHEMA = pa.schema([pa.field("combination", pa.int64())]
                   + [pa.field(n, pa.string() if n in ("sex", "reason") else pa.bool_() if n == "valid" else pa.float64())
                      for n in COLUMNS])


class SweepInputError(ValueError):
    """A grid/subject/results file or a sweep argument is not usable (names it)."""


# --------------------------------------------------------------------------------------------
# Input files
# --------------------------------------------------------------------------------------------

def _read_csv(path: Path, what: str) -> tuple[list[str], list[dict]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in (reader.fieldnames or [])]
            rows = [{(k or "").strip(): v for k, v in row.items()} for row in reader]
    except FileNotFoundError:
        raise SweepInputError(f"{what} {path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SweepInputError(f"{what} {path}: cannot read as CSV ({exc})") from None
    if not header:
        raise SweepInputError(f"{what} {path}: empty file, expected a header row")
    if not rows:
        raise SweepInputError(f"{what} {path}: no data rows")
    return header, rows


def _number(path, row_no, col, text) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise SweepInputError(f"{path}: row {row_no}, column {col!r}: expected a number, got {text!r}") from None
    if not np.isfinite(v):
        raise SweepInputError(f"{path}: row {row_no}, column {col!r}: expected a finite number, got {text!r}")
    return v


def _exactly_the_ics(path, names: list[str], expected: str) -> None:
    """SweepInputError unless `names` are exactly `IC_NAMES`, naming the missing and the unknown ones."""
    missing = [c for c in IC_NAMES if c not in names]
    extra = [c for c in names if c not in IC_NAMES]
    if missing or extra:
        raise SweepInputError(f"--grid {path}: expected {expected} {', '.join(IC_NAMES)}"
                              + (f"; missing {', '.join(missing)}" if missing else "")
                              + (f"; unknown {', '.join(extra)}" if extra else ""))


def load_grid(spec: str | os.PathLike) -> np.ndarray:
    """``paper``, a CSV of initial conditions or a JSON of ranges (module docstring) → (n, 6)."""
    if str(spec) == "paper":
        return paper_ic_grid()
    path = Path(spec)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        header, rows = _read_csv(path, "--grid")
        _exactly_the_ics(path, header, "exactly the columns")
        return np.array([[_number(path, i + 2, c, r[c]) for c in IC_NAMES] for i, r in enumerate(rows)])
    if suffix == ".json":
        try:
            spec_obj = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SweepInputError(f"--grid {path}: no such file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SweepInputError(f"--grid {path}: cannot read as JSON ({exc})") from None
        if not isinstance(spec_obj, dict):
            raise SweepInputError(f"--grid {path}: expected a JSON object with one range per initial condition {IC_NAMES}")
        _exactly_the_ics(path, list(spec_obj), "ranges for exactly")
        values = {}
        for name in IC_NAMES:
            r = spec_obj[name]
            try:
                if isinstance(r, (int, float)) and not isinstance(r, bool):
                    values[name] = np.array([float(r)])
                elif isinstance(r, list) and len(r) == 3:
                    values[name] = range_values(*r, name=name)
                elif isinstance(r, dict) and set(r) == {"start", "stop", "step"}:
                    values[name] = range_values(r["start"], r["stop"], r["step"], name=name)
                elif isinstance(r, dict) and set(r) == {"values"} and isinstance(r["values"], list) and r["values"]:
                    values[name] = np.array([float(v) for v in r["values"]])
                else:
                    raise SweepInputError(f"--grid {path}: {name}: expected [start, stop, step], "
                                          f'{{"start", "stop", "step"}}, {{"values": [...]}} or a number, got {r!r}')
            except (ModelInputError, TypeError, ValueError) as exc:
                if isinstance(exc, SweepInputError):
                    raise
                raise SweepInputError(f"--grid {path}: {name}: {exc}") from None
        return ic_grid(values)
    if not path.exists():
        raise SweepInputError(f"--grid {spec}: expected 'paper', a .csv of initial conditions or a .json of ranges")
    raise SweepInputError(f"--grid {path}: expected a .csv (initial conditions) or .json (ranges) file")


def load_subjects(spec: str | os.PathLike) -> Subjects:
    """``paper`` (Table 1's 18 subjects) or a CSV with columns sex, stature_m, mass_kg."""
    if str(spec) == "paper":
        return paper_subjects()
    path = Path(spec)
    if path.suffix.lower() != ".csv" and not path.exists():
        raise SweepInputError(f"--subjects {spec}: expected 'paper' or a CSV file with columns sex, stature_m, mass_kg")
    header, rows = _read_csv(path, "--subjects")
    need = ("sex", "stature_m", "mass_kg")
    missing = [c for c in need if c not in header]
    if missing:
        raise SweepInputError(f"--subjects {path}: missing column(s) {', '.join(missing)}; expected sex, stature_m, mass_kg")
    sex, st, ma = [], [], []
    for i, r in enumerate(rows):
        s = (r["sex"] or "").strip().lower()
        if s not in ("male", "m", "female", "f"):
            raise SweepInputError(f"{path}: row {i + 2}, column 'sex': expected male/female or M/F, got {r['sex']!r}")
        sex.append("male" if s in ("male", "m") else "female")
        st.append(_number(path, i + 2, "stature_m", r["stature_m"]))
        ma.append(_number(path, i + 2, "mass_kg", r["mass_kg"]))
    try:
        return Subjects(np.array(sex, dtype=object), np.array(st), np.array(ma))
    except ModelInputError as exc:
        raise SweepInputError(f"--subjects {path}: {exc}") from None


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------

class Progress:
    """A one-line bar on stderr; silent when disabled or stderr is not a terminal."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream=None, label: str = "sweep"):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.total, self.done, self.start_done, self.label = total, done, done, label
        self.t0 = time.monotonic()
        self._last = 0.0
        self.draw(force=True)

    def update(self, n: int) -> None:
        self.done += n
        self.draw()

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        frac = self.done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta_s = f"{int(eta // 60)}m{int(eta % 60):02d}s" if np.isfinite(eta) else "?"
        self.stream.write(f"\r{self.label} [{bar}] {frac:6.1%} {self.done:,}/{self.total:,}  {rate:,.0f}/s  ETA {eta_s} ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


# --------------------------------------------------------------------------------------------
# Chunks
# --------------------------------------------------------------------------------------------

_ENGINE_LOCK = threading.Lock()


def compute_chunk(rows: dict, params: MuscleParams, equations: str, engine: str, f: float, threads: int | None = None) -> dict:
    """Simulate one chunk's rows (from `Combinations.take`) → the file's columns (plain numpy).
    Runs here, in a worker process or on a Dask worker. The fast engine parallelises over lanes
    itself (numba threads), so concurrent calls from several threads of one process (a threaded
    Dask worker) take turns: not every numba threading layer allows concurrent launches."""
    if engine == "fast":
        with _ENGINE_LOCK:
            res = simulate_batch(rows["sex"], rows["stature_m"], rows["mass_kg"], rows["ic_deg"], params=params,
                                 equations=equations, engine=engine, f=f, threads=threads)
    else:
        res = simulate_batch(rows["sex"], rows["stature_m"], rows["mass_kg"], rows["ic_deg"], params=params,
                             equations=equations, engine=engine, f=f)
    return {"combination": np.asarray(rows["combination"], dtype=np.int64), **res.to_columns()}


def _table(cols: dict, meta: dict[str, str]) -> pa.Table:
    arrays = []
    for field in SCHEMA:
        v = cols[field.name]
        if field.name in ("sex", "reason"):
            arrays.append(pa.array([str(x) for x in v], type=pa.string()))
        else:
            arrays.append(pa.array(np.asarray(v), type=field.type))
    return pa.Table.from_arrays(arrays, schema=SCHEMA.with_metadata(meta))


def model_source_digest() -> str:
    """sha256 of the model package's source files: parts computed by other model code are not reused."""
    import model
    h = hashlib.sha256()
    for path in sorted(Path(model.__file__).parent.glob("*.py")):
        h.update(path.name.encode() + b"\x00" + path.read_bytes())
    return h.hexdigest()


def fingerprint(combos: Combinations, params: MuscleParams, equations: str, engine: str, f: float, chunk_size: int) -> str:
    """What a part file must have been computed from to be reused: inputs, settings, model code."""
    h = hashlib.sha256()
    h.update(model_source_digest().encode())
    h.update(np.ascontiguousarray(combos.ic_deg, dtype=np.float64).tobytes())
    h.update("\x00".join(combos.subjects.sex).encode())
    h.update(np.ascontiguousarray(combos.subjects.stature_m, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(combos.subjects.mass_kg, dtype=np.float64).tobytes())
    h.update(json.dumps({"params": params.to_dict(), "equations": equations, "engine": engine, "f": f,
                         "chunk": chunk_size, "format": FORMAT}, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _part_path(parts: Path, k: int) -> Path:
    return parts / f"part-{k:06d}.parquet"


def _part_ok(path: Path, k: int, n_rows: int, fp: str) -> bool:
    """The part exists, is a readable Parquet file with the expected rows and our metadata."""
    try:
        meta = pq.read_metadata(path)
        schema = pq.read_schema(path)
    except FileNotFoundError:
        return False
    except Exception:  # noqa: BLE001 - anything unreadable is simply recomputed
        return False
    md = schema.metadata or {}
    return (meta.num_rows == n_rows and md.get(b"ppclmp.fingerprint") == fp.encode()
            and md.get(b"ppclmp.chunk") == str(k).encode() and schema.names == SCHEMA.names)


@dataclass
class SweepResult:
    """What `run_sweep` did."""

    out: Path
    n_combinations: int
    n_valid: int
    n_chunks: int
    chunks_resumed: int
    wall_s: float
    engine: str
    workers: int | None
    scheduler: str | None
    up_to_date: bool = False

    def summary(self) -> dict:
        return {"out": str(self.out), "n_combinations": self.n_combinations, "n_valid": self.n_valid,
                "valid_fraction": self.n_valid / self.n_combinations if self.n_combinations else None,
                "n_chunks": self.n_chunks, "chunks_resumed": self.chunks_resumed, "wall_s": round(self.wall_s, 3),
                "engine": self.engine, "workers": self.workers, "scheduler": self.scheduler, "up_to_date": self.up_to_date}


def run_sweep(out: str | os.PathLike, ic_deg: np.ndarray, subjects: Subjects, params: MuscleParams | None = None,
              equations: str = "derived", engine: str = "auto", f: float = DEFAULT_F, chunk_size: int = DEFAULT_CHUNK,
              workers: int | None = None, scheduler=None, progress: bool = True, keep_parts: bool = False,
              sources: dict | None = None, on_chunk_done=None) -> SweepResult:
    """Run (or resume) the sweep of every subject × initial condition into the Parquet file `out`.

    on_chunk_done(k): called after part k is written (tests use it to simulate an interruption).
    """
    t_start = time.monotonic()
    out = Path(out)
    params = MuscleParams() if params is None else params
    if chunk_size < 1:
        raise SweepInputError(f"chunk_size={chunk_size}: expected a positive number of combinations")
    if workers is not None and workers < 1:
        raise SweepInputError(f"--workers {workers}: expected 1 or more")
    combos = Combinations(ic_deg, subjects)
    engine = resolve_engine(engine)
    n = len(combos)
    n_chunks = -(-n // chunk_size)
    fp = fingerprint(combos, params, equations, engine, f, chunk_size)
    sched_name = scheduler if isinstance(scheduler, str) or scheduler is None else str(getattr(scheduler, "scheduler", scheduler))
    file_meta = {"ppclmp.format": FORMAT, "ppclmp.fingerprint": fp, "ppclmp.f": repr(float(f)),
                 "ppclmp.equations": equations, "ppclmp.engine": engine, "ppclmp.n_combinations": str(n),
                 "ppclmp.params": json.dumps(params.to_dict(), sort_keys=True, default=str),
                 "ppclmp.sources": json.dumps(sources or {}, sort_keys=True)}

    # Already complete?
    if out.exists() and _final_ok(out, n, fp):
        n_valid = int(pq.read_table(out, columns=["valid"]).column("valid").to_numpy().sum())
        return SweepResult(out, n, n_valid, n_chunks, n_chunks, time.monotonic() - t_start, engine, workers, sched_name, True)

    client, own_client = (_connect(scheduler), True) if isinstance(scheduler, str) else (scheduler, False)
    try:
        return _sweep(out, combos, params, equations, engine, f, chunk_size, workers, client, sched_name, progress,
                      keep_parts, sources, on_chunk_done, fp, file_meta, n, n_chunks, t_start)
    finally:
        if own_client:
            client.close()


def _connect(address: str):
    try:
        from distributed import Client
    except ImportError:  # the [cluster] extra is not installed
        raise SweepInputError("--scheduler needs Dask's 'distributed' package, an optional extra: "
                              "pip install 'ppclmp[cluster]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepInputError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None


def _sweep(out, combos, params, equations, engine, f, chunk_size, workers, client, sched_name, progress, keep_parts,
           sources, on_chunk_done, fp, file_meta, n, n_chunks, t_start) -> SweepResult:
    subjects = combos.subjects
    parts = out.with_name(out.name + ".parts")
    manifest_path = parts / "manifest.json"
    manifest = {"format": FORMAT, "fingerprint": fp, "n_combinations": n, "chunk_size": chunk_size, "n_chunks": n_chunks,
                "equations": equations, "engine": engine, "f": float(f), "n_ic": len(combos.ic_deg),
                "n_subjects": len(subjects), "sources": sources or {}, "columns": list(SCHEMA.names)}
    old = None
    if manifest_path.exists():
        try:
            old = json.loads(manifest_path.read_text())
        except (OSError, json.JSONDecodeError):
            old = None
        if old is not None and old.get("fingerprint") != fp:
            raise SweepInputError(f"{parts} holds an unfinished sweep of different inputs; remove that folder "
                                  "or choose another --out")
    parts.mkdir(parents=True, exist_ok=True)
    if old is None:
        with atomic_path(manifest_path) as tmp:
            tmp.write_text(json.dumps(manifest, indent=1))

    def rows_of(k):
        return combos.take(k * chunk_size, (k + 1) * chunk_size)

    def n_rows(k):
        return min(chunk_size, n - k * chunk_size)

    todo = [k for k in range(n_chunks) if not _part_ok(_part_path(parts, k), k, n_rows(k), fp)]
    resumed = n_chunks - len(todo)
    bar = Progress(n, done=sum(n_rows(k) for k in range(n_chunks)) - sum(n_rows(k) for k in todo), enabled=progress)

    def write_part(k, cols):
        table = _table(cols, {**file_meta, "ppclmp.chunk": str(k)})
        with atomic_path(_part_path(parts, k)) as tmp:
            pq.write_table(table, tmp)
        bar.update(n_rows(k))
        if on_chunk_done is not None:
            on_chunk_done(k)

    try:
        if client is not None:
            _run_dask(client, todo, rows_of, params, equations, engine, f, write_part)
        elif engine == "fast" or (workers or os.cpu_count() or 1) == 1 or len(todo) <= 1:
            # The fast engine runs its lanes on `workers` threads itself; the reference one here serially.
            for k in todo:
                write_part(k, compute_chunk(rows_of(k), params, equations, engine, f, threads=workers))
        else:
            _run_pool(workers or os.cpu_count() or 1, todo, rows_of, params, equations, engine, f, write_part)
    finally:
        bar.close()

    # Combine, in order, atomically.
    n_valid = 0
    with atomic_path(out) as tmp:
        writer = pq.ParquetWriter(tmp, SCHEMA.with_metadata(file_meta))
        try:
            for k in range(n_chunks):
                t = pq.read_table(_part_path(parts, k)).replace_schema_metadata(file_meta)
                if t.num_rows != n_rows(k):
                    raise SweepInputError(f"{_part_path(parts, k)}: expected {n_rows(k)} rows, found {t.num_rows}")
                n_valid += int(t.column("valid").to_numpy().sum())
                writer.write_table(t)
        finally:
            writer.close()
    if not keep_parts:
        shutil.rmtree(parts, ignore_errors=True)
    return SweepResult(out, n, n_valid, n_chunks, resumed, time.monotonic() - t_start, engine,
                       None if client is not None else (workers or os.cpu_count()), sched_name)


def _final_ok(out: Path, n: int, fp: str) -> bool:
    try:
        meta = pq.read_metadata(out)
        md = pq.read_schema(out).metadata or {}
    except Exception:  # noqa: BLE001
        return False
    return meta.num_rows == n and md.get(b"ppclmp.fingerprint") == fp.encode()


def _chunk_task(task):
    """(k, args) → (k, compute_chunk(*args)) in a pool worker."""
    k, args = task
    return k, compute_chunk(*args)


def _batch_task(task):
    i, args = task
    return i, _batch_chunk(*args)


def _run_pool(workers, todo, rows_of, params, equations, engine, f, write_part):
    with spawn_pool(workers) as pool:  # Ctrl-C stops the workers mid-chunk; finished parts are on disk
        tasks = ((k, (rows_of(k), params, equations, engine, f)) for k in todo)
        for k, cols in pool.imap_unordered(_chunk_task, tasks):
            write_part(k, cols)


def _run_dask(client, todo, rows_of, params, equations, engine, f, write_part):
    """Submit at most a window of chunks at a time; write each part as its result arrives."""
    from .dask_window import run_windowed

    def submit(k):
        return client.submit(compute_chunk, rows_of(k), params, equations, engine, f, pure=False), k

    def finished(fut, k):
        cols = fut.result()
        fut.release()
        write_part(k, cols)

    run_windowed(client, todo, submit, finished, extra=2)


def read_results(path: str | os.PathLike, columns: list[str] | None = None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """A sweep's Parquet file → ({column: numpy array}, metadata). Clear error if unreadable."""
    path = Path(path)
    if not path.exists():
        raise SweepInputError(f"{path}: no such results file")
    try:
        table = pq.read_table(path, columns=columns)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for bad files
        raise SweepInputError(f"{path}: cannot read as a Parquet sweep results file ({str(exc).splitlines()[0]})") from None
    md = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    cols = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            cols[name] = np.array(col.to_pylist(), dtype=object)
        else:
            cols[name] = col.to_numpy()
    return cols, md


def _batch_chunk(sex, st, ma, ic, params, equations, engine, f, threads=None):
    return simulate_batch(sex, st, ma, ic, params=params, equations=equations, engine=engine, f=f, threads=threads)


def pooled_batch(sex, stature_m, mass_kg, ic_deg, params: MuscleParams | None = None, equations: str = "derived",
                 engine: str = "auto", f: float = DEFAULT_F, workers: int | None = None, chunk_size: int = 200,
                 progress: bool = True):
    """`simulate_batch` split into chunks over a local process pool; one `BatchResult` in input order."""
    from model.batch import BatchResult

    ic = np.asarray(ic_deg, dtype=float)
    n = len(ic)
    sex = np.asarray(sex, dtype=object)
    st, ma = np.asarray(stature_m, dtype=float), np.asarray(mass_kg, dtype=float)
    engine = resolve_engine(engine)
    bounds = [(a, min(a + chunk_size, n)) for a in range(0, n, chunk_size)]
    bar = Progress(n, enabled=progress, label="grid")
    parts = [None] * len(bounds)
    try:
        if engine == "fast" or (workers or os.cpu_count() or 1) == 1 or len(bounds) == 1:
            if engine == "fast":
                bounds = [(a, min(a + 10 * chunk_size, n)) for a in range(0, n, 10 * chunk_size)]
                parts = [None] * len(bounds)
            for i, (a, b) in enumerate(bounds):
                parts[i] = _batch_chunk(sex[a:b], st[a:b], ma[a:b], ic[a:b], params, equations, engine, f,
                                        threads=workers if engine == "fast" else None)
                bar.update(b - a)
        else:
            with spawn_pool(workers or os.cpu_count() or 1) as pool:
                tasks = ((i, (sex[a:b], st[a:b], ma[a:b], ic[a:b], params, equations, engine, f)) for i, (a, b) in enumerate(bounds))
                for i, res in pool.imap_unordered(_batch_task, tasks):
                    parts[i] = res
                    bar.update(bounds[i][1] - bounds[i][0])
    finally:
        bar.close()
    cat = {name: np.concatenate([getattr(p, name) for p in parts]) for name in
           ("sex", "stature_m", "mass_kg", "ic_deg", "valid", "reason_code", "error_theta", "error_dtheta", *GAIT_NAMES)}
    return BatchResult(**cat, f=float(f), engine=engine)
