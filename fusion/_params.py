"""Parameters are data: frozen dataclasses that print, serialise to plain dicts/JSON and load back."""
from __future__ import annotations

import json
from dataclasses import asdict, fields


class ParamsMixin:
    """Mixed into every ``*Params`` dataclass of `fusion/`."""

    def to_dict(self) -> dict:
        return asdict(self)  # type: ignore[arg-type]

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, values: dict):
        from .errors import FusionError

        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(values) - known)
        if unknown:
            raise FusionError(f"{cls.__name__}: unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(sorted(known))}")
        return cls(**values)
