"""Read an .rrd file back (rerun-sdk 0.41: `rerun.chunk.RrdReader`, each chunk an Arrow record
batch): per entity path its timelines and component values, for tests and for checking what a view
holds without a viewer.

    from pipeline.rerun_read import read_rrd
    rrd = read_rrd("walk.rrd")
    t_ns, v = rrd["/recording/right_shank/rate/measured"].series("recording_time")  # columns: raw, filtered
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Chunk:
    static: bool
    times: dict  # timeline -> int64 array (ns for duration/timestamp timelines, the number for sequences)
    kinds: dict  # timeline -> "timestamp" | "duration" | "sequence"
    columns: dict  # component ("Scalars:scalars", "LineStrips2D:strips", …) -> list of per-row values


@dataclass
class Entity:
    path: str
    chunks: list = field(default_factory=list)

    @property
    def timelines(self) -> dict:
        out = {}
        for c in self.chunks:
            out.update(c.kinds)
        return out

    @property
    def components(self) -> set:
        return {k for c in self.chunks for k in c.columns}

    def rows(self, timeline: str, component: str):
        """(times int64 (n,), values list (n,)) of the rows on `timeline` carrying `component`, sorted by time."""
        ts, vs = [], []
        for c in self.chunks:
            if timeline in c.times and component in c.columns:
                ts.append(c.times[timeline])
                vs += c.columns[component]
        if not ts:
            return np.zeros(0, np.int64), []
        t = np.concatenate(ts)
        order = np.argsort(t, kind="stable")
        return t[order], [vs[i] for i in order]

    def scalars(self, timeline: str):
        """(times int64, values float) of a Scalars entity on `timeline` (one scalar per row)."""
        t, v = self.rows(timeline, "Scalars:scalars")
        return t, np.array([np.nan if x is None or not len(x) else x[0] for x in v], dtype=float)

    def series(self, timeline: str):
        """(times int64 (n,), values (n, k)) of a Scalars entity holding k series per row."""
        t, v = self.rows(timeline, "Scalars:scalars")
        k = max((len(x) for x in v if x is not None), default=0)
        out = np.full((len(v), k), np.nan)
        for i, x in enumerate(v):
            if x:
                out[i, :len(x)] = x
        return t, out

    def static_value(self, component: str):
        for c in self.chunks:
            if c.static and component in c.columns:
                return c.columns[component][-1]
        return None


def _index_kind(t) -> str:
    import pyarrow as pa

    if pa.types.is_timestamp(t):
        return "timestamp"
    if pa.types.is_duration(t):
        return "duration"
    return "sequence"


def read_rrd(path: str | Path, *, blueprint: bool = False) -> dict[str, Entity]:
    """{entity path: Entity} of the first recording store in `path` (``blueprint``: of its blueprint
    store instead; see `blueprint_views`)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    store = None
    if blueprint:
        stores = reader.blueprints()
        if not stores:
            return {}
        store = stores[0]
    out: dict[str, Entity] = {}
    for ch in reader.stream(store=store):
        b = ch.to_record_batch()
        times, kinds, cols = {}, {}, {}
        for i, f in enumerate(b.schema):
            meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
            kind = meta.get("rerun:kind")
            if kind == "index":
                kinds[f.name] = _index_kind(f.type)
                times[f.name] = b.column(i).cast(pa.int64()).to_numpy(zero_copy_only=False)
            elif kind == "data":
                cols[f.name] = b.column(i).to_pylist()
        e = out.setdefault(ch.entity_path, Entity(ch.entity_path))
        e.chunks.append(Chunk(ch.is_static, times, kinds, cols))
    return out


def has_blueprint(path: str | Path) -> bool:
    from rerun.chunk import RrdReader

    return bool(RrdReader(str(path)).blueprints())


def blueprint_views(path: str | Path) -> list[dict]:
    """The views of the file's default blueprint: [{"kind": "TimeSeries"/"2D"/"TextLog"/…, "name", "origin"}]."""
    views = []
    for p, e in read_rrd(path, blueprint=True).items():
        if not p.startswith("/view/") or p.count("/") != 2:
            continue
        def last(c):
            v = e.static_value(c)
            if v is None:
                for ch in e.chunks:
                    if c in ch.columns and ch.columns[c]:
                        v = ch.columns[c][-1]
            return v[0] if isinstance(v, list) and v else v
        views.append({"kind": last("ViewBlueprint:class_identifier"), "name": last("ViewBlueprint:display_name"),
                      "origin": last("ViewBlueprint:space_origin")})
    return views
