"""One behaviour for damaged input in every command (issue 11 item 6): the data that could be
recovered are used, the damage is named on stderr (one line per damage, at most a few, then a
count), and the command exits 1 — as `ppclmp inspect` does. Damage = `Recording.damage`: what
ingest could not read (a truncated MCAP, corrupt chunks skipped) and, per sensor, readings
dropped as non-finite or physically impossible (`ingest.timebase.IMPOSSIBLE_*`). Repaired
irregularities (duplicate or out-of-order stamps, gaps bridged by interpolation) are not damage;
`ppclmp inspect` lists them.

    rec = open_recording(path, recover=True)
    ...                       # the work, on the recovered data
    return report_damage("events", rec)   # 0 intact, 1 damaged
"""
from __future__ import annotations

import sys

MAX_LINES = 5


def report_damage(command: str, rec, stream=None) -> int:
    """Name `rec.damage` on stderr as ``ppclmp COMMAND: warning: damaged input: ...`` lines;
    returns the exit status: 1 when damaged, else 0."""
    damage = list(getattr(rec, "damage", []) or [])
    if not damage:
        return 0
    stream = stream or sys.stderr
    for d in damage[:MAX_LINES]:
        print(f"ppclmp {command}: warning: damaged input: {d}", file=stream)
    if len(damage) > MAX_LINES:
        print(f"ppclmp {command}: warning: damaged input: {len(damage) - MAX_LINES} more (ppclmp inspect lists them)", file=stream)
    print(f"ppclmp {command}: the results above use the data that could be read; exit status 1", file=stream)
    return 1
