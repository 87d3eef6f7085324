"""Per-stride temporal parameters from one side's heel strikes and toe-offs, and their variability.

A stride of side s runs from one heel strike of s to the next; its toe-off is the first toe-off of
s between them. Stance = toe-off − heel strike, swing = next heel strike − toe-off, cadence =
120 / stride time (steps/min, two steps per stride). A stride is valid when its three events are
valid and its duration lies in ``stride_time_range_s``; variability (SD, CV %) uses valid strides.
"""
from __future__ import annotations

import bisect

from dataclasses import asdict, dataclass

import numpy as np

from .events import STRIDE_TIME_RANGE_S, DetectedEvent


@dataclass(frozen=True)
class Stride:
    side: str
    start_s: float
    end_s: float
    toe_off_s: float | None
    valid: bool
    reason: str = ""

    @property
    def stride_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def stance_s(self) -> float | None:
        return None if self.toe_off_s is None else self.toe_off_s - self.start_s

    @property
    def swing_s(self) -> float | None:
        return None if self.toe_off_s is None else self.end_s - self.toe_off_s

    @property
    def cadence_steps_min(self) -> float:
        return 120.0 / self.stride_s

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(stride_s=self.stride_s, stance_s=self.stance_s, swing_s=self.swing_s,
                 stance_pct=None if self.stance_s is None else 100 * self.stance_s / self.stride_s,
                 cadence_steps_min=self.cadence_steps_min)
        return d


@dataclass(frozen=True)
class Variability:
    n: int
    mean: float
    sd: float
    cv_pct: float

    @classmethod
    def of(cls, values) -> "Variability":
        v = np.asarray([x for x in values if x is not None], dtype=float)
        if v.size == 0:
            return cls(0, float("nan"), float("nan"), float("nan"))
        sd = float(np.std(v, ddof=1)) if v.size > 1 else float("nan")
        return cls(int(v.size), float(np.mean(v)), sd, 100 * sd / float(np.mean(v)))


@dataclass(frozen=True)
class StrideSummary:
    side: str
    n_strides: int
    n_valid: int
    stride_s: Variability
    stance_s: Variability
    swing_s: Variability
    stance_pct: Variability
    cadence_steps_min: Variability

    def to_dict(self) -> dict:
        return asdict(self)


NOT_AN_EVENT = ("weak_peak",)
"""Reasons that say an extremum is no gait event at all (not just an unusable one): such events are
not stride boundaries (a spurious heel strike must not split a stride in two)."""


def strides_from_events(events: list[DetectedEvent], side: str, stride_time_range_s=STRIDE_TIME_RANGE_S) -> list[Stride]:
    events = [e for e in events if not any(r in NOT_AN_EVENT for r in e.reason.split("+"))]
    hs = [e for e in events if e.side == side and e.name == "heel_strike"]
    to = [e for e in events if e.side == side and e.name == "toe_off"]
    hs.sort(key=lambda e: e.t_s)
    to.sort(key=lambda e: e.t_s)
    to_t = [e.t_s for e in to]
    out = []
    for a, b in zip(hs[:-1], hs[1:]):
        i = bisect.bisect_right(to_t, a.t_s)  # the first toe-off after a (a long log: no scan of all toe-offs per stride)
        toe = to[i] if i < len(to) and to_t[i] < b.t_s else None
        why = []
        if not (a.valid and b.valid):
            why.append("invalid_heel_strike")
        if toe is None:
            why.append("no_toe_off")
        elif not toe.valid:
            why.append("invalid_toe_off")
        if not stride_time_range_s[0] <= b.t_s - a.t_s <= stride_time_range_s[1]:
            why.append("stride_time")
        out.append(Stride(side=side, start_s=a.t_s, end_s=b.t_s, toe_off_s=None if toe is None else toe.t_s,
                          valid=not why, reason="+".join(why)))
    return out


def summarize(strides: list[Stride], side: str) -> StrideSummary:
    ok = [s for s in strides if s.valid]
    return StrideSummary(
        side=side, n_strides=len(strides), n_valid=len(ok),
        stride_s=Variability.of(s.stride_s for s in ok), stance_s=Variability.of(s.stance_s for s in ok),
        swing_s=Variability.of(s.swing_s for s in ok),
        stance_pct=Variability.of(100 * s.stance_s / s.stride_s for s in ok if s.stance_s is not None),
        cadence_steps_min=Variability.of(s.cadence_steps_min for s in ok))
