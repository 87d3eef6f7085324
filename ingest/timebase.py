"""Timestamps → a uniform grid, with every problem found on the way counted and described.

`regularize` is the one place where irregular sensor time stamps are cleaned: duplicates are
dropped (first sample kept), non-monotonic samples (a stamp earlier than the one before) are
dropped, gaps longer than 1.5 nominal periods are reported (and bridged by linear interpolation,
never extrapolated), saturated samples (a channel sitting at its extreme value for consecutive
samples) are counted, and the cleaned series is linearly resampled onto ``t0 + k / rate_hz``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import IngestError

GAP_FACTOR = 1.5
# Physically impossible IMU readings (issue 11 item 7): beyond the full scale of any body-worn MEMS
# sensor (gyros reach ±4000 deg/s, accelerometers ±16…±200 g; a shank at heel strike sees 10–20 g).
# A reading beyond these is a decoding or transmission error (e.g. 1e30), not motion.
IMPOSSIBLE_GYRO_DEG_S = 5000.0
IMPOSSIBLE_ACC_M_S2 = 1000.0
# Stamps within 1 µs of a uniform grid are used as they are (no resampling): float64 seconds of
# Unix time resolve 0.24 µs, so a round trip through an MCAP leaves sub-µs jitter on exact grids.
UNIFORM_ATOL_S = 1e-6


@dataclass
class TimebaseReport:
    """What `regularize` found; ``problems`` holds counts, ``warnings`` human-readable lines."""

    rate_hz: float
    nominal_rate_hz: float
    n_input: int
    n_output: int
    problems: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    resampled: bool = False


_RATE_BLOCK = 65536


def estimate_rate_hz(t: np.ndarray) -> float:
    """Nominal sampling rate: the median positive step, refined by a least-squares fit of the time
    stamps against their grid index (robust to jitter and to gaps, which skip indices).

    The fit is the closed form on centred sums, accumulated over blocks of `_RATE_BLOCK` stamps
    (a long log: no whole-recording arrays beside `t`; ``np.polyfit`` took ≈ 77 bytes a sample).
    The grid index is a cumulative sum of small whole numbers, exact in float64 in any order."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    pos = dt[dt > 0]
    del dt
    if pos.size == 0:
        return float("nan")
    r0 = 1.0 / np.median(pos)
    del pos
    n = t.size
    if n < 3:
        return float(r0)
    t0 = float(t[0])

    def blocks():
        """(k, y) over consecutive blocks: grid index and stamp − t[0]."""
        carry = 0.0
        for s0 in range(0, n, _RATE_BLOCK):
            s1 = min(n, s0 + _RATE_BLOCK)
            lo = max(s0 - 1, 0)
            steps = np.maximum(np.round(np.diff(t[lo:s1]) * r0), 0)  # periods per step: 1, or more across a gap
            k = np.empty(s1 - s0)
            if s0 == 0:
                k[0] = 0.0
                np.cumsum(steps, out=k[1:])
            else:
                np.cumsum(steps, out=k)
            k += carry
            carry = float(k[-1])
            yield k, t[s0:s1] - t0

    sum_k = sum_y = 0.0
    for k, y in blocks():
        sum_k += float(np.sum(k))
        sum_y += float(np.sum(y))
    k_mean, y_mean = sum_k / n, sum_y / n
    sxx = sxy = 0.0
    k_last = 0.0
    for k, y in blocks():
        k -= k_mean
        y -= y_mean
        sxx += float(np.dot(k, k))
        sxy += float(np.dot(k, y))
        k_last = float(k[-1]) + k_mean
    if k_last > 0 and sxx > 0:
        slope = sxy / sxx
        if slope > 0 and abs(slope * r0 - 1) < 0.25:
            return float(1.0 / slope)
    return float(r0)


def output_rate_hz(nominal: float) -> float:
    """The grid rate used for resampling: the nominal rate, rounded to a whole number of Hz when it
    is within 1 % of one (device clocks are quoted as 100 or 200 Hz; a 0.3 % clock error does not
    distort anything, since interpolation follows the stamps)."""
    if np.isfinite(nominal) and nominal >= 1 and abs(nominal - round(nominal)) <= 0.01 * nominal:
        return float(round(nominal))
    return float(nominal)


def count_saturated(values: np.ndarray, *, min_run: int = 3) -> int:
    """Samples that sit at a channel's extreme value in runs of at least `min_run` samples.

    A clipped sensor repeats its full-scale value; a real signal does not stay exactly at its
    maximum for several samples. Only extremes that are far from zero count (|v| > 0)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    total = 0
    for col in values.T:
        if col.size < min_run:
            continue
        hi, lo = np.nanmax(col), np.nanmin(col)  # once each (a long log's strided column: ≈ 20 ms apiece)
        if hi == lo:  # a constant channel is not clipping
            continue
        for extreme in (hi, lo):
            if not np.isfinite(extreme) or extreme == 0:
                continue
            pos = np.flatnonzero(col == extreme)
            if pos.size < min_run:
                continue
            # run lengths of consecutive positions (no whole-length temporaries on a long log)
            cut = np.flatnonzero(np.diff(pos) != 1) + 1
            runs = np.diff(np.concatenate(([0], cut, [pos.size])))
            total += int(runs[runs >= min_run].sum())
    return total


def _drop_bad_samples(t: np.ndarray, values: dict[str, np.ndarray], where: str, problems: dict, warnings: list,
                      limits: dict[str, float] | None = None):
    """Drop samples with a non-finite time or value, a value beyond its physical limit
    (`limits`: key → largest possible |v|), duplicate stamps and non-monotonic stamps
    (counted in `problems`, reported in `warnings`); returns the kept times and values
    (the input arrays themselves when nothing is dropped)."""
    n_in = int(t.size)
    keep = np.isfinite(t)
    impossible = np.zeros(n_in, dtype=bool)
    worst: dict[str, float] = {}
    for k, v in values.items():
        v = np.asarray(v, dtype=float).reshape(len(t), -1)
        fin = np.all(np.isfinite(v), axis=1)
        keep &= fin
        if limits and limits.get(k):
            beyond = np.zeros(n_in, dtype=bool)
            for j in range(v.shape[1]):  # column by column: no (n, 3) temporaries on a long log
                beyond |= np.abs(v[:, j]) > limits[k]
            bad = fin & beyond
            del beyond
            if bad.any():
                impossible |= bad
                worst[k] = float(np.max(np.abs(v[bad])))
    problems["non_finite"] = int(n_in - keep.sum())
    if problems["non_finite"]:
        warnings.append(f"{where}{problems['non_finite']} sample(s) with non-finite time or value dropped")
    impossible &= keep
    problems["implausible"] = int(impossible.sum())
    if problems["implausible"]:
        keep &= ~impossible
        what = ", ".join(f"{k} up to {w:.3g} (limit {limits[k]:.4g})" for k, w in worst.items())
        warnings.append(f"{where}{problems['implausible']} sample(s) with physically impossible values dropped ({what}, SI units)")

    # Non-monotonic: a stamp not later than the running maximum of the stamps before it.
    all_kept = bool(keep.all())
    idx = None if all_kept else np.flatnonzero(keep)
    tk = t if all_kept else t[idx]
    running_max = np.maximum.accumulate(tk)
    dup = np.zeros(tk.size, dtype=bool)
    back = np.zeros(tk.size, dtype=bool)
    dup[1:] = tk[1:] == running_max[:-1]  # the first sample follows -inf: neither
    back[1:] = tk[1:] < running_max[:-1]
    del running_max
    problems["duplicates"] = int(dup.sum())
    problems["non_monotonic"] = int(back.sum())
    if problems["duplicates"]:
        warnings.append(f"{where}{problems['duplicates']} duplicate time stamp(s) dropped (first sample kept)")
    if problems["non_monotonic"]:
        warnings.append(f"{where}{problems['non_monotonic']} non-monotonic time stamp(s) (earlier than the sample before) dropped")
    drop = dup | back
    del dup, back
    if all_kept and not drop.any():  # nothing dropped: no copy (the stamps and values themselves)
        return t, {k: np.asarray(v, dtype=float) for k, v in values.items()}
    idx = (np.arange(n_in) if all_kept else idx)[~drop]
    tc = t[idx]
    clean = {k: np.asarray(v, dtype=float)[idx] for k, v in values.items()}
    return tc, clean


def regularize(
    t: np.ndarray,
    values: dict[str, np.ndarray],
    *,
    rate_hz: float | None = None,
    label: str = "",
    saturation: dict[str, float] | None = None,
    limits: dict[str, float] | None = None,
    overwrite: bool = False,
) -> tuple[np.ndarray, dict[str, np.ndarray], TimebaseReport]:
    """Clean time stamps `t` (s) and resample every array in `values` ((n, ...) each) onto a grid.

    `rate_hz` forces the output rate (default: the nominal rate of the input). `saturation` maps a
    key of `values` to a known full-scale magnitude (samples with |v| >= it count as saturated);
    without it, saturation is detected as repeated extreme values. `limits` maps a key to the
    largest physically possible |v| (beyond it a sample is dropped as ``implausible``). Returns ``(grid, resampled,
    report)``; when nothing needs dropping or resampling, the input arrays themselves are returned
    (no copy). `overwrite`: the arrays of `values` are the caller's to reuse — resampled values
    are written into their leading rows, column by column, where the grid has no more points than
    samples (a long log: no second copy; the same numbers), and views of them are returned.
    """
    t = np.asarray(t, dtype=float)
    n_in = int(t.size)
    where = f"{label}: " if label else ""
    problems = {"gaps": 0, "duplicates": 0, "non_monotonic": 0, "saturated": 0, "non_finite": 0, "implausible": 0}
    warnings: list[str] = []
    if n_in < 2:
        rep = TimebaseReport(float("nan"), float("nan"), n_in, n_in, problems, [f"{where}only {n_in} sample(s)"])
        return t, {k: np.asarray(v, dtype=float) for k, v in values.items()}, rep

    tc, clean = _drop_bad_samples(t, values, where, problems, warnings, limits)

    nominal = estimate_rate_hz(tc)
    out_rate = float(rate_hz) if rate_hz else output_rate_hz(nominal)
    if not np.isfinite(out_rate) or tc.size < 2:
        rep = TimebaseReport(float("nan"), nominal, n_in, int(tc.size), problems, warnings + [f"{where}fewer than 2 usable samples"])
        return tc, clean, rep

    _note_gaps(tc, nominal, where, problems, warnings)
    _note_saturation(clean, saturation, where, problems, warnings)
    n_out = _grid_size(tc, out_rate, where)
    jitter = _max_jitter_periods(tc, nominal)
    if _is_uniform(tc, n_out, out_rate, nominal):
        grid = tc
        out = clean
        resampled = False
    else:
        grid = tc[0] + np.arange(n_out) / out_rate
        out = _resample(clean, tc, grid, overwrite)
        resampled = True
        if jitter > 0.05:
            warnings.append(f"{where}irregular sampling (stamps up to {jitter:.2f} periods off a {nominal:.6g} Hz grid); resampled onto a uniform grid")
    rep = TimebaseReport(out_rate, nominal, n_in, n_out, problems, warnings, resampled)
    return grid, out, rep


def _note_gaps(tc, nominal, where, problems, warnings) -> None:
    """Count the gaps (a step over GAP_FACTOR periods) into `problems` and describe them in `warnings`."""
    dt = np.diff(tc)
    gap_mask = dt > GAP_FACTOR / nominal
    problems["gaps"] = int(gap_mask.sum())
    if problems["gaps"]:
        lost = float(np.sum(dt[gap_mask]) - gap_mask.sum() / nominal)
        longest = float(dt[gap_mask].max())
        first = float(tc[:-1][gap_mask][0] - tc[0])
        warnings.append(
            f"{where}{problems['gaps']} gap(s) in the time stamps (longest {longest:.3f} s, first at "
            f"{first:.3f} s from the start; about {lost * nominal:.0f} sample(s) missing), bridged by linear interpolation"
        )


def _note_saturation(clean, saturation, where, problems, warnings) -> None:
    """Count the saturated samples (at a known full scale, else repeated extremes) into `problems`."""
    sat = 0
    for k, v in clean.items():
        if saturation and k in saturation and saturation[k]:
            sat += int(np.sum(np.any(np.abs(v.reshape(v.shape[0], -1)) >= saturation[k], axis=1)))
        else:
            sat += count_saturated(v.reshape(v.shape[0], -1))
    problems["saturated"] = sat
    if sat:
        warnings.append(f"{where}{sat} saturated sample value(s) (sensor at full scale); those values are clipped, not true readings")


def _grid_size(tc, out_rate, where) -> int:
    """Points of the output grid over the span of `tc`; IngestError where the stamps are implausible."""
    span = float(tc[-1] - tc[0])
    n_est = span * out_rate + 1
    if not np.isfinite(n_est) or n_est > 20 * tc.size + 1000:
        raise IngestError(
            f"{where}{tc.size} samples spread over {span:.6g} s at a nominal {out_rate:.6g} Hz would need {n_est:.3g} grid points: "
            f"the time stamps are implausible (expected roughly uniform sampling, gaps covering less than 95 % of the span)")
    return int(np.floor(span * out_rate + 1e-3)) + 1  # stamps rounded to whole ns (or µs) keep their last sample


def _max_jitter_periods(tc, nominal) -> float:
    """The largest distance of a stamp from the nominal grid, in periods (block by block: a long log
    makes no whole-recording temporaries; the same numbers element by element)."""
    jitter = 0.0
    for s0 in range(0, tc.size, _RATE_BLOCK):
        x = (tc[s0:s0 + _RATE_BLOCK] - tc[0]) * nominal
        jitter = max(jitter, float(np.max(np.abs(x - np.round(x)))))
    return jitter


def _is_uniform(tc, n_out, out_rate, nominal) -> bool:
    """True where `tc` already is the output grid (same count and rate, every stamp within UNIFORM_ATOL_S)."""
    if not (n_out == tc.size and abs(out_rate - nominal) <= 1e-9 * nominal):
        return False
    atol = UNIFORM_ATOL_S + 4 * np.spacing(max(abs(tc[0]), abs(tc[-1])))
    for s0 in range(0, n_out, _RATE_BLOCK):
        s1 = min(n_out, s0 + _RATE_BLOCK)
        if not np.allclose(tc[s0:s1], tc[0] + np.arange(s0, s1) / out_rate, rtol=0, atol=atol):
            return False
    return True


def _resample(clean, tc, grid, overwrite) -> dict[str, np.ndarray]:
    """Every array of `clean` linearly interpolated onto `grid`, column by column; with `overwrite`
    into the leading rows of the caller's own array where the grid has no more points than samples."""
    n_out = grid.size
    out = {}
    for k, v in clean.items():
        flat = v.reshape(v.shape[0], -1)
        if overwrite and n_out <= flat.shape[0] and flat.flags.writeable and np.shares_memory(flat, v):
            for j in range(flat.shape[1]):  # each column read whole before it is written
                flat[:n_out, j] = np.interp(grid, tc, flat[:, j])
            out[k] = v[:n_out]
            continue
        res = np.empty((n_out, flat.shape[1]))
        for j in range(flat.shape[1]):
            res[:, j] = np.interp(grid, tc, flat[:, j])
        out[k] = res.reshape((n_out,) + v.shape[1:])
    return out
