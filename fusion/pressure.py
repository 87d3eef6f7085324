"""Reference gait events from foot-pressure (insole / footswitch) channels: heel strike at the
rising edge of the heel sensor, toe-off at the falling edge of the toe sensor.

Thresholds are set per channel from its own range during walking: ``unloaded`` = the
``low_percentile`` and ``loaded`` = the ``high_percentile`` of the samples inside the walking
interval; the threshold is ``unloaded + threshold_frac·(loaded − unloaded)`` (the quiet-standing
level sits between the two and is not used: on the Marpino insoles it is half-loaded, and differs
per file). A crossing counts only if the signal stayed on the other side for ``min_dwell_ms``
before it and stays on the new side for ``min_dwell_ms`` after it (debounce both ways). Times are linearly interpolated between samples. A channel whose range is below
``min_range`` counts is rejected (no events, a reason in ``rejected_``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._params import ParamsMixin
from .events import DetectedEvent


@dataclass(frozen=True)
class PressureEventParams(ParamsMixin):
    low_percentile: float = 5.0
    high_percentile: float = 95.0
    threshold_frac: float = 0.20
    min_dwell_ms: float = 150.0
    min_range: float = 150.0


def crossings(t: np.ndarray, x: np.ndarray, threshold: float, rising: bool, min_dwell_s: float) -> np.ndarray:
    """Times where x crosses `threshold` (upward if `rising`), with ≥ min_dwell_s on each side of the crossing."""
    above = x > threshold
    if not rising:
        above = ~above
    idx = np.flatnonzero(~above[:-1] & above[1:]) + 1
    out = []
    dt = float(np.median(np.diff(t)))
    dwell = max(1, int(round(min_dwell_s / dt)))
    for i in idx:
        if i - dwell < 0 or above[i - dwell:i].any() or not above[i:i + dwell].all():
            continue
        x0, x1 = x[i - 1], x[i]
        w = (threshold - x0) / (x1 - x0) if x1 != x0 else 0.0
        out.append(t[i - 1] + w * (t[i] - t[i - 1]))
    return np.array(out)


class PressureEventDetector:
    """``detect(side, t_heel, heel, t_toe, toe, walking=(t0, t1))`` sets ``events_``, ``thresholds_``, ``rejected_``."""

    def __init__(self, params: PressureEventParams | None = None):
        self.params = params or PressureEventParams()

    def detect(self, side: str, t_heel, heel, t_toe, toe, walking: tuple[float, float] | None = None,
               events_everywhere: bool = False) -> "PressureEventDetector":
        """Thresholds from the samples inside `walking` (all when None); events inside it too, or
        over the whole recording with `events_everywhere` (the honest scoring of every event)."""
        p = self.params
        self.events_: list[DetectedEvent] = []
        self.thresholds_: dict[str, float] = {}
        self.rejected_: dict[str, str] = {}
        for name, t, x, rising in (("heel_strike", t_heel, heel, True), ("toe_off", t_toe, toe, False)):
            t = np.asarray(t, dtype=float)
            x = np.asarray(x, dtype=float)
            ok = np.isfinite(x)
            if walking is not None:
                ok &= (t >= walking[0]) & (t <= walking[1])
            if ok.sum() < 10:
                self.rejected_[name] = "no samples in the walking interval"
                continue
            lo, hi = np.percentile(x[ok], [p.low_percentile, p.high_percentile])
            if not (hi - lo >= p.min_range) or not math.isfinite(hi - lo):
                self.rejected_[name] = f"range {hi - lo:.0f} counts < {p.min_range:.0f}"
                continue
            thr = float(lo + p.threshold_frac * (hi - lo))
            self.thresholds_[name] = thr
            xs = np.where(np.isfinite(x), x, lo)
            for ts in crossings(t, xs, thr, rising, p.min_dwell_ms / 1000):
                if walking is None or events_everywhere or walking[0] <= ts <= walking[1]:
                    self.events_.append(DetectedEvent(side=side, name=name, t_s=float(ts), valid=True, source="foot_pressure"))
        self.events_.sort(key=lambda e: e.t_s)
        return self


def match_events(detected: np.ndarray, reference: np.ndarray, tolerance_s: float = 0.25) -> tuple[np.ndarray, int, int]:
    """Signed errors detected − reference for each reference event with a detected event within
    `tolerance_s` (nearest; each detected event used once). Returns (errors_s, n_missed, n_extra)."""
    detected = np.sort(np.asarray(detected, dtype=float))
    used = np.zeros(detected.size, dtype=bool)
    errors, missed = [], 0
    for r in np.sort(np.asarray(reference, dtype=float)):
        if detected.size == 0:
            missed += 1
            continue
        d = np.abs(detected - r)
        d[used] = np.inf
        i = int(np.argmin(d))
        if d[i] <= tolerance_s:
            used[i] = True
            errors.append(detected[i] - r)
        else:
            missed += 1
    return np.array(errors), missed, int((~used).sum())
