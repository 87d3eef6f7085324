"""Subject metadata: parsed from string key/value records (MCAP metadata, CSV header comments),
overridable by the caller (the command line's ``--subject-id/--sex/--stature-m/--mass-kg``)."""
from __future__ import annotations

import dataclasses

from .errors import IngestError
from .records import SubjectInfo

# MCAP metadata record name the project writes and reads first; other names are searched too.
METADATA_NAME = "subject"
_ALIASES = {
    "subject_id": ("subject_id", "id", "subject", "participant", "participant_id", "name"),
    "sex": ("sex", "gender"),
    "stature_m": ("stature_m", "height_m", "stature", "height"),
    "mass_kg": ("mass_kg", "weight_kg", "mass", "weight", "body_mass_kg"),
}


def _parse_length_m(value: str, key: str, where: str) -> float:
    v = value.strip().lower()
    factor = 1.0
    for suffix, f in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
        if v.endswith(suffix):
            v, factor = v[: -len(suffix)].strip(), f
            break
    try:
        x = float(v) * factor
    except ValueError:
        raise IngestError(f"{where}: metadata {key}={value!r} is not a length (expected metres, e.g. 1.75)") from None
    if key.endswith("_m") is False and factor == 1.0 and x > 3.0:  # "175" under a unit-less key: centimetres
        x /= 100.0
    if not 0.5 <= x <= 2.6:
        raise IngestError(f"{where}: metadata {key}={value!r} gives stature {x:.3f} m (expected 0.5–2.6 m)")
    return x


def _parse_mass_kg(value: str, key: str, where: str) -> float:
    v = value.strip().lower().removesuffix("kg").strip()
    try:
        x = float(v)
    except ValueError:
        raise IngestError(f"{where}: metadata {key}={value!r} is not a mass (expected kilograms, e.g. 70)") from None
    if not 5.0 <= x <= 400.0:
        raise IngestError(f"{where}: metadata {key}={value!r} (expected 5–400 kg)")
    return x


def _parse_sex(value: str, key: str, where: str) -> str:
    v = value.strip().lower()
    if v in ("m", "male", "man"):
        return "male"
    if v in ("f", "female", "woman"):
        return "female"
    raise IngestError(f"{where}: metadata {key}={value!r} (expected 'male' or 'female')")


def subject_from_metadata(md: dict[str, str], where: str = "metadata") -> SubjectInfo:
    """SubjectInfo from a flat str→str mapping (keys case-insensitive, ``subject.`` prefix allowed)."""
    norm = {}
    for k, v in md.items():
        k2 = k.lower().strip()
        for prefix in ("subject.", "subject_", "participant."):
            if k2.startswith(prefix) and k2[len(prefix):] in sum(_ALIASES.values(), ()):
                k2 = k2[len(prefix):]
        norm.setdefault(k2, (k, str(v)))
    out: dict[str, object] = {}
    for fld, aliases in _ALIASES.items():
        for a in aliases:
            if a in norm and norm[a][1].strip() != "":
                key, val = norm[a]
                if fld == "subject_id":
                    out[fld] = val.strip()
                elif fld == "sex":
                    out[fld] = _parse_sex(val, key, where)
                elif fld == "stature_m":
                    out[fld] = _parse_length_m(val, key, where)
                else:
                    out[fld] = _parse_mass_kg(val, key, where)
                break
    return SubjectInfo(**out)  # type: ignore[arg-type]


def apply_overrides(subject: SubjectInfo, overrides: dict | SubjectInfo | None, where: str = "override") -> SubjectInfo:
    """Replace fields of `subject` by the non-None values in `overrides` (validated like metadata)."""
    if overrides is None:
        return subject
    if isinstance(overrides, SubjectInfo):
        overrides = dataclasses.asdict(overrides)
    vals = {k: v for k, v in dict(overrides).items() if v is not None}
    unknown = set(vals) - set(SubjectInfo.__dataclass_fields__)
    if unknown:
        raise IngestError(f"{where}: unknown subject field(s) {sorted(unknown)} (expected subject_id, sex, stature_m, mass_kg)")
    parsed = subject_from_metadata({k: str(v) for k, v in vals.items()}, where)
    return dataclasses.replace(subject, **{k: getattr(parsed, k) for k in vals})


def subject_to_metadata(subject: SubjectInfo) -> dict[str, str]:
    return {k: str(v) for k, v in dataclasses.asdict(subject).items() if v is not None}
