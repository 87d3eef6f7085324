"""What `ppclmp batch` runs: the patients of a manifest CSV, of a folder of recordings, or of a
saved study (``study.json`` of an earlier batch, to regenerate its reports exactly).

Manifest CSV: a header row with at least ``patient_id, recording, sex, stature_m, mass_kg``;
optional ``keypoints``, ``video`` (a keypoint track or video, used as the recording when
``recording`` is empty), ``sensor_map`` (a JSON sensor map, `ingest.sensors`), ``time_source``
(auto/header/log, MCAP only) and ``notes`` (free text, shown in the report). Relative paths are
relative to the manifest's folder. Empty ``sex``/``stature_m``/``mass_kg`` mean "from the
recording's metadata". A malformed manifest (a missing or unknown column, a bad number, a
duplicate id) is one `BatchInputError` naming file, row and column; a missing recording is not:
that patient fails and the rest run.

Patient ids name folders only after `folder_names`: an id that looks like a path (``/``, ``\\``,
``..``, control characters) is refused for that patient (reported, the rest run); any other id is
kept if it is a plain name, else sanitised to ``[A-Za-z0-9._-]`` plus a hash of the original, so
two ids that sanitise alike never share a folder (case-insensitively too).
"""
from __future__ import annotations

import csv
import hashlib
import json
import re
import unicodedata
from dataclasses import asdict, dataclass, field
from pathlib import Path


class BatchInputError(ValueError):
    """The batch's input (manifest, folder, study file) is unusable; names the file, row and column."""


REQUIRED = ("patient_id", "recording", "sex", "stature_m", "mass_kg")
OPTIONAL = ("keypoints", "video", "sensor_map", "time_source", "notes")
FILE_COLUMNS = ("recording", "keypoints", "video", "sensor_map")
RECORDING_SUFFIXES = (".mcap", ".csv", ".trc", ".mot", ".json", ".mp4", ".mov", ".avi", ".mkv")
_NOT_RECORDINGS = (".truth.csv", ".truth.json", "summary.csv", "manifest.csv", "study.json")
TIME_SOURCES = ("auto", "header", "log")
_SEX = {"male": "male", "m": "male", "female": "female", "f": "female"}
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")
MAX_NAME = 60


@dataclass
class PatientSpec:
    """One patient of the batch: the id, the input files (absolute paths), the subject (None:
    from the recording) and per-patient overrides; ``row`` is the manifest row (for messages)."""

    patient_id: str
    recording: str | None
    sex: str | None = None
    stature_m: float | None = None
    mass_kg: float | None = None
    keypoints: str | None = None
    video: str | None = None
    sensor_map: str | None = None
    time_source: str | None = None
    notes: str = ""
    row: int = 0
    folder: str = ""
    refused: str = ""  # why this id cannot name a folder (the patient is reported, not run)

    @property
    def input_path(self) -> str | None:
        """The file `run_recording` reads: the recording, else the keypoints, else the video."""
        return self.recording or self.keypoints or self.video

    def files(self) -> dict[str, str]:
        """{role: path} of every input file named for this patient."""
        return {k: getattr(self, k) for k in FILE_COLUMNS if getattr(self, k)}

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PatientSpec":
        known = {k: d.get(k) for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


def _number(path, row, col, text, lo, hi, unit) -> float | None:
    text = (text or "").strip()
    if not text:
        return None
    try:
        v = float(text)
    except ValueError:
        raise BatchInputError(f"{path}: row {row}, column {col}: {text!r} is not a number (expected {unit})") from None
    if not lo <= v <= hi:
        raise BatchInputError(f"{path}: row {row}, column {col}: {v:g} is outside {lo:g}–{hi:g} {unit}")
    return v


def _file(base: Path, text: str | None) -> str | None:
    text = (text or "").strip()
    if not text:
        return None
    p = Path(text).expanduser()
    return str(p if p.is_absolute() else (base / p))


def load_manifest(path: str | Path) -> list[PatientSpec]:
    """The patients of a manifest CSV (see the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise BatchInputError(f"{path}: not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise BatchInputError(f"{path}: cannot read the manifest ({exc.strerror or exc})") from None
    rows = list(csv.reader(text.splitlines()))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise BatchInputError(f"{path}: empty manifest (expected a header row: {', '.join(REQUIRED)})")
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise BatchInputError(f"{path}: row 1 (header): missing column(s) {', '.join(missing)} "
                              f"(expected at least {', '.join(REQUIRED)}; optional {', '.join(OPTIONAL)})")
    unknown = [h for h in header if h not in REQUIRED + OPTIONAL]
    if unknown:
        raise BatchInputError(f"{path}: row 1 (header): unknown column {unknown[0]!r} "
                              f"(known: {', '.join(REQUIRED + OPTIONAL)})")
    dup = [h for h in header if header.count(h) > 1]
    if dup:
        raise BatchInputError(f"{path}: row 1 (header): column {dup[0]!r} appears twice")
    base = path.parent
    out, seen = [], {}
    for n, r in enumerate(rows[1:], start=2):
        if len(r) > len(header):
            raise BatchInputError(f"{path}: row {n}: {len(r)} fields but the header has {len(header)} (a stray comma?)")
        d = dict(zip(header, [c.strip() for c in r] + [""] * (len(header) - len(r))))
        pid = d["patient_id"]
        if not pid:
            raise BatchInputError(f"{path}: row {n}, column patient_id: empty (every patient needs an id)")
        if pid in seen:
            raise BatchInputError(f"{path}: row {n}, column patient_id: {pid!r} also on row {seen[pid]} (ids must be unique)")
        seen[pid] = n
        sex = d["sex"].lower() or None
        if sex is not None and sex not in _SEX:
            raise BatchInputError(f"{path}: row {n}, column sex: {d['sex']!r} (expected male or female, or empty for the recording's own)")
        ts = d.get("time_source", "").lower() or None
        if ts is not None and ts not in TIME_SOURCES:
            raise BatchInputError(f"{path}: row {n}, column time_source: {d['time_source']!r} (expected {', '.join(TIME_SOURCES)})")
        spec = PatientSpec(
            patient_id=pid, recording=_file(base, d["recording"]), sex=_SEX.get(sex) if sex else None,
            stature_m=_number(path, n, "stature_m", d["stature_m"], 0.5, 2.5, "m"),
            mass_kg=_number(path, n, "mass_kg", d["mass_kg"], 10, 300, "kg"),
            keypoints=_file(base, d.get("keypoints")), video=_file(base, d.get("video")),
            sensor_map=_file(base, d.get("sensor_map")), time_source=ts, notes=d.get("notes", ""), row=n)
        if spec.input_path is None:
            raise BatchInputError(f"{path}: row {n}, column recording: empty (and no keypoints or video given)")
        out.append(spec)
    if not out:
        raise BatchInputError(f"{path}: the manifest has a header but no patients")
    return folder_names(out)


def scan_folder(path: str | Path) -> list[PatientSpec]:
    """Every recording in a folder (not recursive), one patient each, named after the file; the
    subject comes from each recording's metadata."""
    path = Path(path)
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES
                   and not p.name.lower().endswith(_NOT_RECORDINGS) and not p.name.startswith("."))
    if not files:
        raise BatchInputError(f"{path}: no recordings in this folder (expected files ending {', '.join(RECORDING_SUFFIXES)})")
    specs, seen = [], {}
    for k, f in enumerate(files, start=1):
        pid = f.stem
        if pid in seen:  # walk.mcap and walk.csv
            pid = f.name
        seen[pid] = k
        specs.append(PatientSpec(patient_id=pid, recording=str(f), row=k))
    return folder_names(specs)


def load_study(path: str | Path) -> tuple[list[PatientSpec], dict]:
    """The patients and configuration of a saved study (`study.json` of an earlier batch)."""
    path = Path(path)
    try:
        study = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BatchInputError(f"{path}: not a readable study file ({exc})") from None
    if not isinstance(study, dict) or study.get("format") != STUDY_FORMAT or "patients" not in study:
        raise BatchInputError(f"{path}: not a ppclmp batch study file (expected \"format\": \"{STUDY_FORMAT}\")")
    specs = [PatientSpec.from_dict(p) for p in study["patients"]]
    return folder_names(specs), study.get("config", {})


STUDY_FORMAT = "ppclmp-batch-study-1"


def looks_like_path(pid: str) -> str:
    """Why `pid` cannot name a folder at all ('' when it can be used or sanitised)."""
    if "/" in pid or "\\" in pid:
        return f"patient_id {pid!r} contains a path separator ('/' or '\\'); refusing to use it as a folder name"
    if pid.strip() in (".", "..") or pid.startswith(".."):
        return f"patient_id {pid!r} looks like a parent-folder reference ('..'); refusing to use it as a folder name"
    if any(unicodedata.category(c) == "Cc" for c in pid):
        return f"patient_id {pid!r} contains control characters; refusing to use it as a folder name"
    return ""


def _sanitised(pid: str) -> str:
    s = unicodedata.normalize("NFKD", pid).encode("ascii", "ignore").decode()
    s = _SAFE.sub("_", s).strip("._-")
    return s[:MAX_NAME] or "patient"


def _digest(pid: str) -> str:
    return hashlib.sha256(pid.encode()).hexdigest()[:8]


def folder_names(specs: list[PatientSpec]) -> list[PatientSpec]:
    """Give each patient a folder name (see the module docstring); unique, case-insensitively."""
    for s in specs:
        s.refused = looks_like_path(s.patient_id)
        s.folder = "" if s.refused else _sanitised(s.patient_id)
    lower: dict[str, int] = {}
    for s in specs:
        if s.folder:
            lower[s.folder.lower()] = lower.get(s.folder.lower(), 0) + 1
    for s in specs:
        if s.folder and (s.folder != s.patient_id or lower[s.folder.lower()] > 1):
            s.folder = f"{s.folder[:MAX_NAME]}-{_digest(s.patient_id)}"
    used: set[str] = set()
    for s in specs:  # an id that happens to spell another's hashed name: the later one gets its row number
        if s.folder and s.folder.lower() in used:
            s.folder = f"{s.folder}-row{s.row}"
        if s.folder:
            used.add(s.folder.lower())
    return specs


@dataclass
class Inputs:
    """The patients and where they came from (for the study file and messages)."""

    specs: list[PatientSpec]
    source: str
    kind: str  # "manifest" | "folder" | "study"
    config: dict = field(default_factory=dict)


def load_inputs(path: str | Path) -> Inputs:
    """MANIFEST.csv, a FOLDER of recordings, or a saved study.json → `Inputs`."""
    p = Path(path)
    if p.is_dir():
        return Inputs(scan_folder(p), str(p), "folder")
    if not p.exists():
        raise BatchInputError(f"{p}: no such manifest, folder or study file")
    if p.suffix.lower() == ".json":
        specs, config = load_study(p)
        return Inputs(specs, str(p), "study", config)
    return Inputs(load_manifest(p), str(p), "manifest")
