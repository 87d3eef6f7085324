"""Pose-estimator and marker files → a sagittal `KeypointTrack` (metres, x forward, y up).

Readers (each returns a `Recording` whose ``keypoints`` is set):

* `read_trc` — OpenSim/Cortex ``.trc`` marker files (3-D, units from the header).
* `read_openpose` — OpenPose JSON, a folder of per-frame ``*_keypoints.json`` or one file
  (BODY_25 or COCO-18 layout, chosen by the number of points).
* `read_keypoint_json` — dispatches a single JSON file: OpenPose frame, COCO-style keypoint
  results (MMPose / RTMPose; COCO-17, COCO-WholeBody body+feet 23, Halpe-26, or named by
  ``categories[].keypoints``) or MediaPipe pose landmarks (33 points; see `write_mediapipe_json`
  for the layout).
* `read_dlc_csv` — DeepLabCut CSV (``scorer / bodyparts / coords`` header rows).

Every reader keeps confidences (1 where the source has none) and masks points below
``min_confidence`` (coordinates NaN, ``mask`` True) — nothing is dropped silently; the number of
masked points per keypoint is in the warnings. `to_sagittal` does the common part: choose the
walking direction (from the hip midpoint's travel; walking right-to-left is mirrored so x is
always forward, and ``walking_direction`` says "-x"), flip image y (down) to up, and scale to
metres from a given ``scale_m_per_unit`` or from ``stature_m`` (the median thigh + shank length
in the data against 0.491·stature, Winter's segment proportions).
"""
from __future__ import annotations

import csv
import functools
import io
import json
import os
import warnings as _pywarnings
import re
from pathlib import Path

import numpy as np

from .errors import IngestError
from .records import KeypointTrack, Recording

POINTS = ("hip", "knee", "ankle", "heel", "toe")
CANONICAL = [f"{s}_{p}" for s in ("left", "right") for p in POINTS]
LEG_LENGTH_PER_STATURE = 0.245 + 0.246  # Winter: thigh 0.245 H, shank 0.246 H

BODY_25 = ["Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip", "RKnee",
           "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe",
           "RSmallToe", "RHeel"]
OPENPOSE_COCO_18 = ["Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee", "RAnkle",
                    "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar"]
COCO_17 = ["nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder", "left_elbow",
           "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"]
COCO_WHOLEBODY_23 = COCO_17 + ["left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel"]
HALPE_26 = COCO_17 + ["head", "neck", "hip", "left_big_toe", "right_big_toe", "left_small_toe", "right_small_toe", "left_heel", "right_heel"]
MEDIAPIPE_33 = ["nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
                "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
                "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
                "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
                "left_heel", "right_heel", "left_foot_index", "right_foot_index"]

# alias (joined lower-case tokens without the side) -> canonical point, in order of preference
_ALIASES = [
    ("hip", "hip"), ("gtr", "hip"), ("trochanter", "hip"), ("greatertrochanter", "hip"),
    ("knee", "knee"), ("kneejoint", "knee"), ("latknee", "knee"), ("lateralknee", "knee"),
    ("ankle", "ankle"), ("latankle", "ankle"), ("malleolus", "ankle"), ("latmalleolus", "ankle"), ("lateralmalleolus", "ankle"),
    ("heel", "heel"), ("calc", "heel"), ("calcaneus", "heel"),
    ("bigtoe", "toe"), ("toe", "toe"), ("footindex", "toe"), ("toetip", "toe"), ("mt2", "toe"), ("mt1", "toe"), ("mtp", "toe"),
    ("mt5", "toe"), ("5meta", "toe"), ("smalltoe", "toe"),
]
_ALIAS_RANK = {a: i for i, (a, _) in enumerate(_ALIASES)}
_ALIAS_POINT = dict(_ALIASES)
_DROP = {"study", "marker", "pt", "point"}


def _tokens(name: str) -> list[str]:
    s = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    s = re.sub(r"^([LR])([A-Z])", r"\1 \2", s)
    return [t for t in re.split(r"[^A-Za-z0-9]+", s.lower()) if t]


def canonical_name(name: str, default_side: str | None = None) -> tuple[str, str, int] | None:
    """(side, point, preference rank) for a source keypoint/marker name, or None.

    ``"RKnee"`` → right knee, ``"L.Heel"`` → left heel, ``"right_foot_index"`` → right toe,
    ``"R.GTR"`` → right hip; medial markers (``"mknee"``, ``"Knee.Medial"``) are not matched."""
    toks = _tokens(name)
    if not toks:
        return None
    side = None
    if toks[0] in ("l", "left"):
        side, toks = "left", toks[1:]
    elif toks[0] in ("r", "right"):
        side, toks = "right", toks[1:]
    elif toks[-1] in ("l", "left"):
        side, toks = "left", toks[:-1]
    elif toks[-1] in ("r", "right"):
        side, toks = "right", toks[:-1]
    if "medial" in toks or "med" in toks:
        return None
    side = side or default_side
    key = "".join(t for t in toks if t not in _DROP)
    if side is None or key not in _ALIAS_POINT:
        return None
    return side, _ALIAS_POINT[key], _ALIAS_RANK[key]


def map_names(names: list[str], default_side: str | None = None) -> dict[str, int]:
    """canonical "<side>_<point>" → index of the best-matching source column."""
    best: dict[str, tuple[int, int]] = {}
    for i, n in enumerate(names):
        c = canonical_name(n, default_side)
        if c is None:
            continue
        key = f"{c[0]}_{c[1]}"
        if key not in best or c[2] < best[key][0]:
            best[key] = (c[2], i)
    return {k: v[1] for k, v in best.items()}


def to_sagittal(
    time_s: np.ndarray,
    names: list[str],
    pts: np.ndarray,
    confidence: np.ndarray | None,
    *,
    source: str,
    image_coords: bool,
    vertical_axis: int = 1,
    forward_axis: int | None = None,
    unit_to_m: float | None = None,
    stature_m: float | None = None,
    scale_m_per_unit: float | None = None,
    min_confidence: float = 0.3,
    direction: str = "auto",
    default_side: str | None = None,
) -> KeypointTrack:
    """Source keypoints (n_frames, n_points, 2 or 3) → sagittal KeypointTrack (see module doc).

    `image_coords`: 2-D pixels with y down (pose estimators) vs. lab coordinates with
    `vertical_axis` up (markers). `unit_to_m`: known unit factor (TRC header); else
    `scale_m_per_unit`, else `stature_m`. `direction`: "auto", "+x" or "-x"."""
    where = source
    pts = np.asarray(pts, dtype=float)
    n, k, dim = pts.shape
    conf = np.ones((n, k)) if confidence is None else np.asarray(confidence, dtype=float)
    idx = map_names(names, default_side)
    if not idx:
        raise IngestError(f"{where}: no leg keypoints found (names {', '.join(names[:12])}{'...' if len(names) > 12 else ''}); "
                          f"expected hip/knee/ankle/heel/toe with a side, e.g. RKnee, left_knee, R.Heel")
    warnings: list[str] = []
    out_names = [c for c in CANONICAL if c in idx]
    sel = np.array([idx[c] for c in out_names])
    p = pts[:, sel, :]
    c = conf[:, sel]
    if image_coords:
        horiz, vert = p[..., 0], -p[..., 1]
    else:
        if forward_axis is None:
            cand = [a for a in range(dim) if a != vertical_axis]
            hips = [i for i, nm in enumerate(out_names) if nm.endswith("_hip")] or list(range(len(out_names)))
            with _pywarnings.catch_warnings():
                _pywarnings.simplefilter("ignore", RuntimeWarning)  # frames with every hip masked: NaN
                mid = np.nanmean(p[:, hips, :], axis=1)
            travel = [abs(np.nanmax(mid[:, a]) - np.nanmin(mid[:, a])) if np.isfinite(mid[:, a]).any() else 0 for a in cand]
            forward_axis = cand[int(np.argmax(travel))]
        horiz, vert = p[..., forward_axis], p[..., vertical_axis]
    bad = ~np.isfinite(horiz) | ~np.isfinite(vert) | (c < min_confidence)
    horiz, vert = np.where(bad, np.nan, horiz), np.where(bad, np.nan, vert)
    for j, nm in enumerate(out_names):
        nb = int(bad[:, j].sum())
        if nb:
            warnings.append(f"{where}: keypoint {nm}: {nb} of {n} frame(s) masked (missing or confidence < {min_confidence})")
    hips = [i for i, nm in enumerate(out_names) if nm.endswith("_hip")] or list(range(len(out_names)))
    with np.errstate(all="ignore"), _pywarnings.catch_warnings():
        _pywarnings.simplefilter("ignore", RuntimeWarning)  # frames with every hip masked give NaN, reported above
        mid_x = np.nanmean(horiz[:, hips], axis=1)
    ok = np.isfinite(mid_x)
    if direction == "auto":
        if ok.sum() >= 2:
            fit = np.polyfit(np.asarray(time_s, dtype=float)[ok], mid_x[ok], 1)[0]
            direction = "+x" if fit >= 0 else "-x"
        else:
            direction = "+x"
            warnings.append(f"{where}: walking direction unknown (hips missing); assumed +x")
    if direction not in ("+x", "-x"):
        raise IngestError(f"{where}: direction {direction!r} (expected 'auto', '+x' or '-x')")
    if direction == "-x":
        horiz = -horiz
    if unit_to_m is not None:
        scale, how = unit_to_m, "file units"
    elif scale_m_per_unit is not None:
        scale, how = float(scale_m_per_unit), "given scale"
    elif stature_m is not None:
        legs = []
        for s in ("left", "right"):
            if all(f"{s}_{q}" in out_names for q in ("hip", "knee", "ankle")):
                h, kn, a = (out_names.index(f"{s}_{q}") for q in ("hip", "knee", "ankle"))
                th = np.hypot(horiz[:, h] - horiz[:, kn], vert[:, h] - vert[:, kn])
                sh = np.hypot(horiz[:, kn] - horiz[:, a], vert[:, kn] - vert[:, a])
                legs.append(th + sh)
        leg = np.concatenate(legs) if legs else np.array([])
        leg = leg[np.isfinite(leg)]
        if leg.size == 0:
            raise IngestError(f"{where}: cannot scale from stature: no frame with hip, knee and ankle of one side visible; give a scale (m per unit)")
        scale, how = float(LEG_LENGTH_PER_STATURE * stature_m / np.median(leg)), f"stature {stature_m} m (median thigh+shank = 0.491 stature)"
    else:
        scale, how = 1.0, "none"
        warnings.append(f"{where}: no scale given (stature or m per unit); coordinates are in source units, not metres")
    xy = np.stack([horiz * scale, vert * scale], axis=-1)
    track = KeypointTrack(time_s=np.asarray(time_s, dtype=float), names=out_names, xy_m=xy, confidence=np.clip(c, 0, 1),
                          mask=bad, source=source, walking_direction=direction, scale_m_per_unit=scale, warnings=warnings)
    track.warnings.append(f"{where}: scale {scale:.6g} m per source unit ({how}); walking direction {direction}")
    return track


def _guard(what: str):
    """Turn structural surprises in a file (a list where an object was expected, a missing key)
    into one IngestError line naming the file and the expected format."""
    def deco(fn):
        @functools.wraps(fn)
        def wrapper(path, *args, **kwargs):
            try:
                return fn(path, *args, **kwargs)
            except IngestError:
                raise
            except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
                why = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
                raise IngestError(f"{os.fspath(path)}: malformed {what} ({why}); see docs/ingest.md for the expected layout") from None
        return wrapper
    return deco


def _rec(path, track: KeypointTrack, fmt: str, metadata=None) -> Recording:
    r = Recording(path=path, keypoints=track, metadata={"format": fmt, **(metadata or {})})
    r.warnings.extend(track.warnings)
    return r


# ------------------------------------------------------------------------------------------ TRC
_TRC_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "meters": 1.0, "millimeters": 1e-3}


def read_trc_raw(path: str) -> tuple[dict[str, str], np.ndarray, list[str], np.ndarray]:
    """(header dict, time_s, marker names, xyz (n_frames, n_markers, 3) in file units)."""
    try:
        lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise IngestError(f"{path}: cannot open ({exc.strerror})") from None
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise IngestError(f"{path}: not a TRC marker file (expected 'PathFileType' on line 1 and 5 header lines)")
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    header = {k.strip(): v.strip() for k, v in zip(keys, vals)}
    cols = lines[3].split("\t")
    if len(cols) < 3 or cols[0].strip() != "Frame#":
        raise IngestError(f"{path}: TRC line 4 must start with 'Frame#' and 'Time' (got {lines[3][:40]!r})")
    names = [c.strip() for c in cols[2:] if c.strip()]
    rows = []
    for ln, line in enumerate(lines[5:], 6):
        if not line.strip():
            continue
        parts = line.split("\t")
        try:
            rows.append([float(x) if x.strip() else np.nan for x in parts[: 2 + 3 * len(names)]])
        except ValueError:
            raise IngestError(f"{path}: line {ln}: non-numeric TRC value; expected Frame#, Time and X/Y/Z per marker") from None
    if not rows:
        raise IngestError(f"{path}: TRC has a header but no frames")
    width = 2 + 3 * len(names)
    data = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        data[i, : len(r)] = r
    return header, data[:, 1], names, data[:, 2:].reshape(len(rows), len(names), 3)


@_guard("TRC marker file")
def read_trc(path, *, stature_m=None, scale_m_per_unit=None, min_confidence=0.3, direction="auto", vertical_axis=1, **_):
    """Read a ``.trc`` marker file; units from its header (``Units`` m / mm / cm), Y up by default."""
    path = os.fspath(path)
    header, t, names, xyz = read_trc_raw(path)
    units = header.get("Units", "m").lower()
    if units not in _TRC_UNITS:
        raise IngestError(f"{path}: TRC Units {units!r} (expected m, mm or cm)")
    track = to_sagittal(t, names, xyz, None, source=path, image_coords=False, vertical_axis=vertical_axis,
                        unit_to_m=_TRC_UNITS[units], min_confidence=min_confidence, direction=direction)
    rec = _rec(path, track, "trc", {"trc.DataRate": header.get("DataRate", ""), "trc.Units": units})
    session = _opencap_session(path)
    if session:
        from .subject import subject_from_metadata

        rec.subject = subject_from_metadata(session, f"{path}: sessionMetadata.yaml")
        rec.metadata.update({f"opencap.{k}": v for k, v in session.items()})
    return rec


def _opencap_session(trc_path: str) -> dict[str, str]:
    """Subject fields from an OpenCap ``sessionMetadata.yaml`` beside the TRC file, or in the
    session folder two levels up (OpenCap's ``MarkerData/`` layout). Only top-level
    ``key: value`` lines are read (no YAML library needed)."""
    here = Path(trc_path).resolve().parent
    for folder in (here, here.parent, here.parent.parent):
        f = folder / "sessionMetadata.yaml"
        if f.is_file():
            out = {}
            for line in f.read_text(errors="replace").splitlines():
                if line and not line[0].isspace() and ":" in line:
                    k, v = line.split(":", 1)
                    v = v.strip().strip("'\"")
                    if v:
                        out[k.strip()] = v
            keys = {"subjectID": "subject_id", "gender_mf": "sex", "height_m": "stature_m", "mass_kg": "mass_kg"}
            return {keys[k]: v for k, v in out.items() if k in keys}
    return {}


def write_trc(path, time_s, names, xyz, *, units="m"):
    """Write markers (n_frames, n_markers, 3) as a TRC file (tab-separated, OpenSim layout)."""
    xyz = np.asarray(xyz, dtype=float)
    n, k, _ = xyz.shape
    rate = (n - 1) / (time_s[-1] - time_s[0]) if n > 1 else 0.0
    out = io.StringIO()
    out.write(f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}\n")
    out.write("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n")
    out.write(f"{rate:.6g}\t{rate:.6g}\t{n}\t{k}\t{units}\t{rate:.6g}\t1\t{n}\n")
    out.write("Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t\n")
    out.write("\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(k)) + "\n\n")
    for i in range(n):
        vals = "\t".join("" if not np.isfinite(v) else repr(float(v)) for v in xyz[i].ravel())
        out.write(f"{i + 1}\t{float(time_s[i])!r}\t{vals}\n")
    Path(path).write_text(out.getvalue())


# ------------------------------------------------------------------------------------- OpenPose
def _openpose_people(doc, where):
    if not isinstance(doc, dict) or "people" not in doc:
        raise IngestError(f"{where}: not an OpenPose frame (expected an object with 'people')")
    return doc["people"]


def _pick_person(people, prev_mid):
    """The person to follow: the one closest to the previous frame's (largest on the first frame)."""
    best, best_score = None, None
    for person in people:
        kp = np.asarray(person.get("pose_keypoints_2d", []), dtype=float).reshape(-1, 3)
        vis = kp[kp[:, 2] > 0]
        if vis.size == 0:
            continue
        mid = vis[:, :2].mean(axis=0)
        score = -np.ptp(vis[:, 1]) if prev_mid is None else float(np.hypot(*(mid - prev_mid)))
        if best_score is None or score < best_score:
            best, best_score = kp, score
    return best


@_guard("OpenPose JSON")
def read_openpose(path, *, fps=None, stature_m=None, scale_m_per_unit=None, min_confidence=0.3, direction="auto", **_):
    """OpenPose JSON: a folder of per-frame ``*_keypoints.json`` (sorted by name) or one frame
    file. BODY_25 (25 points) or COCO (18) from the point count; the person followed is the
    tallest on the first frame, then the nearest to the previous frame. `fps` gives time (default
    30 with a warning)."""
    path = os.fspath(path)
    p = Path(path)
    files = sorted(p.glob("*.json")) if p.is_dir() else [p]
    if not files:
        raise IngestError(f"{path}: no OpenPose *_keypoints.json frames")
    frames = []
    prev = None
    layout = None
    for f in files:
        try:
            doc = json.loads(f.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise IngestError(f"{f}: not valid JSON ({exc})") from None
        kp = _pick_person(_openpose_people(doc, str(f)), prev)
        if kp is not None:
            if layout is None:
                layout = {25: BODY_25, 18: OPENPOSE_COCO_18}.get(kp.shape[0])
                if layout is None:
                    raise IngestError(f"{f}: OpenPose pose_keypoints_2d has {kp.shape[0]} points (expected 25 for BODY_25 or 18 for COCO)")
            if kp.shape[0] != len(layout):
                raise IngestError(f"{f}: {kp.shape[0]} points, earlier frames had {len(layout)}")
            vis = kp[kp[:, 2] > 0]
            prev = vis[:, :2].mean(axis=0) if vis.size else prev
        frames.append(kp)
    if layout is None:
        raise IngestError(f"{path}: no person detected in any of {len(files)} frame(s)")
    n = len(frames)
    pts = np.full((n, len(layout), 2), np.nan)
    conf = np.zeros((n, len(layout)))
    for i, kp in enumerate(frames):
        if kp is not None:
            pts[i] = kp[:, :2]
            conf[i] = kp[:, 2]
    pts[conf <= 0] = np.nan
    warn = []
    if fps is None:
        fps = 30.0
        warn.append(f"{path}: frame rate not given; assumed 30 fps (pass fps=)")
    track = to_sagittal(np.arange(n) / fps, layout, pts, conf, source=path, image_coords=True, stature_m=stature_m,
                        scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction)
    track.warnings[:0] = warn
    return _rec(path, track, "openpose_body25" if layout is BODY_25 else "openpose_coco18")


def write_openpose_dir(folder, pixels_xy, conf, layout=BODY_25):
    """Write (n_frames, n_points, 2) pixel coordinates as OpenPose per-frame JSON files."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(pixels_xy.shape[0]):
        kp = np.column_stack([np.nan_to_num(pixels_xy[i]), conf[i]]).ravel().tolist()
        doc = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": kp}]}
        (folder / f"video_{i:012d}_keypoints.json").write_text(json.dumps(doc))


# ------------------------------------------------------------------------- COCO / MediaPipe JSON
@_guard("keypoint JSON")
def read_keypoint_json(path, *, fps=None, stature_m=None, scale_m_per_unit=None, min_confidence=0.3, direction="auto", **_):
    """One JSON file: OpenPose frame, COCO-style results (list of {image_id, keypoints, score} or a
    dataset with ``annotations``) or MediaPipe landmarks (``{"frames": [{"landmarks": [...]}]}``)."""
    path = os.fspath(path)
    try:
        doc = json.loads(Path(path).read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise IngestError(f"{path}: not valid JSON ({exc})") from None
    if isinstance(doc, dict) and "people" in doc:
        return read_openpose(path, fps=fps, stature_m=stature_m, scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction)
    if isinstance(doc, dict) and "frames" in doc and doc.get("format", "mediapipe_pose") == "mediapipe_pose":
        return _read_mediapipe(path, doc, fps, stature_m, scale_m_per_unit, min_confidence, direction)
    anns = doc.get("annotations") if isinstance(doc, dict) else doc
    if isinstance(anns, list) and (not anns or isinstance(anns[0], dict) and "keypoints" in anns[0]):
        return _read_coco(path, doc, anns, fps, stature_m, scale_m_per_unit, min_confidence, direction)
    raise IngestError(f"{path}: unrecognised keypoint JSON (expected OpenPose 'people', COCO-style 'keypoints' results or MediaPipe 'frames')")


def _read_coco(path, doc, anns, fps, stature_m, scale, min_conf, direction):
    if not anns:
        raise IngestError(f"{path}: COCO keypoint file has no annotations")
    names = None
    if isinstance(doc, dict):
        for cat in doc.get("categories", []):
            if cat.get("keypoints"):
                names = list(cat["keypoints"])
    nk = len(anns[0]["keypoints"]) // 3
    if names is None:
        names = {17: COCO_17, 23: COCO_WHOLEBODY_23, 26: HALPE_26, 133: COCO_WHOLEBODY_23 + ["_"] * 110}.get(nk)
        if names is None:
            raise IngestError(f"{path}: {nk} keypoints per person and no 'categories' naming them (expected 17, 23, 26 or 133)")
    by_img: dict = {}
    for a in anns:
        kp = np.asarray(a["keypoints"], dtype=float).reshape(-1, 3)
        if kp.shape[0] != nk:
            raise IngestError(f"{path}: annotation for image {a.get('image_id')} has {kp.shape[0]} points, expected {nk}")
        score = float(a.get("score", 1.0))
        cur = by_img.get(a.get("image_id"))
        if cur is None or score > cur[0]:
            by_img[a.get("image_id")] = (score, kp)
    ids = sorted(by_img, key=lambda x: (str(type(x)), x))
    pts = np.stack([by_img[i][1][:, :2] for i in ids])
    v = np.stack([by_img[i][1][:, 2] for i in ids])
    # COCO ground truth uses visibility flags 0/1/2; results use scores in [0, 1]
    conf = np.where(v > 1, 1.0, v) if np.all(np.isin(v, (0, 1, 2))) and v.max() > 1 else v
    pts[conf <= 0] = np.nan
    warn = []
    if fps is None:
        fps = 30.0
        warn.append(f"{path}: frame rate not given; assumed 30 fps (pass fps=)")
    track = to_sagittal(np.arange(len(ids)) / fps, names[: nk], pts, conf, source=path, image_coords=True,
                        stature_m=stature_m, scale_m_per_unit=scale, min_confidence=min_conf, direction=direction)
    track.warnings[:0] = warn
    return _rec(path, track, "coco_keypoints")


def write_coco_json(path, pixels_xy, conf, names=COCO_17):
    """COCO-style keypoint results, one annotation per frame (image_id = frame index)."""
    anns = [{"image_id": i, "category_id": 1, "score": 1.0,
             "keypoints": np.column_stack([np.nan_to_num(pixels_xy[i]), conf[i]]).ravel().tolist()} for i in range(pixels_xy.shape[0])]
    Path(path).write_text(json.dumps({"categories": [{"id": 1, "name": "person", "keypoints": list(names)}], "annotations": anns}))


def _read_mediapipe(path, doc, fps, stature_m, scale, min_conf, direction):
    frames = doc["frames"]
    if not frames:
        raise IngestError(f"{path}: MediaPipe file has no frames")
    w, h = float(doc.get("image_width", 1.0)), float(doc.get("image_height", 1.0))
    n = len(frames)
    pts = np.full((n, 33, 2), np.nan)
    conf = np.zeros((n, 33))
    t = np.full(n, np.nan)
    for i, fr in enumerate(frames):
        lm = fr.get("landmarks") or []
        if lm and len(lm) != 33:
            raise IngestError(f"{path}: frame {i} has {len(lm)} landmarks (expected 33 MediaPipe pose landmarks)")
        for j, p in enumerate(lm):
            pts[i, j] = (float(p["x"]) * w, float(p["y"]) * h)
            conf[i, j] = float(p.get("visibility", 1.0))
        if "timestamp_ms" in fr:
            t[i] = float(fr["timestamp_ms"]) / 1000.0
    warn = []
    if np.isnan(t).any():
        fps = fps or doc.get("fps")
        if fps is None:
            fps = 30.0
            warn.append(f"{path}: neither timestamps nor fps; assumed 30 fps")
        t = np.arange(n) / float(fps)
    if "image_width" not in doc:
        warn.append(f"{path}: image_width/height missing; normalised landmark coordinates kept (x and y scaled alike only if the image is square)")
    track = to_sagittal(t, MEDIAPIPE_33, pts, conf, source=path, image_coords=True, stature_m=stature_m,
                        scale_m_per_unit=scale, min_confidence=min_conf, direction=direction)
    track.warnings[:0] = warn
    return _rec(path, track, "mediapipe_pose")


def write_mediapipe_json(path, pixels_xy, visibility, *, image_width, image_height, fps):
    """The MediaPipe layout this project reads: ``{"format": "mediapipe_pose", "image_width",
    "image_height", "fps", "frames": [{"timestamp_ms", "landmarks": [{"x", "y", "z",
    "visibility"} × 33]}]}`` with x, y normalised to [0, 1] as MediaPipe gives them."""
    frames = []
    for i in range(pixels_xy.shape[0]):
        lm = [{"x": float(np.nan_to_num(pixels_xy[i, j, 0]) / image_width), "y": float(np.nan_to_num(pixels_xy[i, j, 1]) / image_height),
               "z": 0.0, "visibility": float(visibility[i, j])} for j in range(33)]
        frames.append({"timestamp_ms": 1000.0 * i / fps, "landmarks": lm})
    Path(path).write_text(json.dumps({"format": "mediapipe_pose", "image_width": image_width, "image_height": image_height,
                                      "fps": fps, "frames": frames}))


# ---------------------------------------------------------------------------------- DeepLabCut
@_guard("DeepLabCut CSV")
def read_dlc_csv(path, *, fps=None, stature_m=None, scale_m_per_unit=None, min_confidence=0.3, direction="auto",
                 default_side="right", **_):
    """DeepLabCut CSV (rows ``scorer``, ``bodyparts``, ``coords`` then frames; multi-animal files
    with an ``individuals`` row use the first individual). Body parts without a side (``knee``)
    are taken as `default_side`."""
    path = os.fspath(path)
    try:
        rows = list(csv.reader(io.StringIO(Path(path).read_text())))
    except (OSError, UnicodeDecodeError) as exc:
        raise IngestError(f"{path}: cannot read as CSV ({exc})") from None
    if len(rows) < 4 or rows[0][0].lower() != "scorer":
        raise IngestError(f"{path}: not a DeepLabCut CSV (expected header rows scorer, bodyparts, coords)")
    hdr = {r[0].lower(): r for r in rows[:4]}
    nh = 4 if "individuals" in hdr else 3
    parts, coords = hdr["bodyparts"], hdr["coords"]
    indiv = hdr.get("individuals")
    bp_names, cols = [], {}
    for j in range(1, len(parts)):
        if indiv is not None and indiv[j] != indiv[1]:
            continue
        bp = parts[j]
        if bp not in cols:
            cols[bp] = {}
            bp_names.append(bp)
        cols[bp][coords[j]] = j
    try:
        data = np.array([[float(x) if x.strip() else np.nan for x in r] for r in rows[nh:] if r], dtype=float)
    except ValueError:
        raise IngestError(f"{path}: non-numeric DeepLabCut value") from None
    if data.size == 0:
        raise IngestError(f"{path}: DeepLabCut CSV has no frames")
    n = data.shape[0]
    pts = np.full((n, len(bp_names), 2), np.nan)
    conf = np.ones((n, len(bp_names)))
    for k, bp in enumerate(bp_names):
        c = cols[bp]
        if "x" not in c or "y" not in c:
            raise IngestError(f"{path}: body part {bp!r} lacks x/y columns")
        pts[:, k, 0], pts[:, k, 1] = data[:, c["x"]], data[:, c["y"]]
        if "likelihood" in c:
            conf[:, k] = data[:, c["likelihood"]]
    warn = []
    if fps is None:
        fps = 30.0
        warn.append(f"{path}: frame rate not given; assumed 30 fps (pass fps=)")
    track = to_sagittal(np.arange(n) / fps, bp_names, pts, conf, source=path, image_coords=True, stature_m=stature_m,
                        scale_m_per_unit=scale_m_per_unit, min_confidence=min_confidence, direction=direction, default_side=default_side)
    track.warnings[:0] = warn
    return _rec(path, track, "deeplabcut_csv")


def write_dlc_csv(path, pixels_xy, likelihood, bodyparts, scorer="DLC_synthetic"):
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    k = len(bodyparts)
    w.writerow(["scorer"] + [scorer] * 3 * k)
    w.writerow(["bodyparts"] + [b for b in bodyparts for _ in range(3)])
    w.writerow(["coords"] + ["x", "y", "likelihood"] * k)
    for i in range(pixels_xy.shape[0]):
        w.writerow([i] + [repr(float(v)) for j in range(k) for v in (pixels_xy[i, j, 0], pixels_xy[i, j, 1], likelihood[i, j])])
    Path(path).write_text(out.getvalue())
