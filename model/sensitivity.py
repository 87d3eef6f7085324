"""The sensitivity analysis of §2.7 / Table 3 on numpy arrays.

For each output (ε_ij of Eq. 9, ε̇_ij of Eq. 10, step length, swing and stance time) over the valid
combinations: mean, SD (sample, ddof=1), min, max, and the percentage of the output's variation
explained by each input.

What "explained" means here, exactly (`variance_explained`): an ordinary least-squares regression
of the output on all inputs together (the six initial conditions θ11, θ21, θ22, θ̇11, θ̇21, θ̇22, sex
coded 1 = male / 0 = female, stature L0 and mass M0, plus an intercept). For input j,

    % explained_j = 100 · SS_j / SS_total,     SS_total = Σ (y − ȳ)²

with SS_j one of
- ``"type2"`` (default): RSS(model without j) − RSS(full model) — the ANOVA type-II sum of squares
  (main effects only, so type II = type III); independent of the input order;
- ``"sequential"``: RSS(inputs before j) − RSS(inputs up to j) in the given order (type I); the
  shares then add up to the full model's R²;
- ``"simple"``: the regression of y on input j alone, SS_j = R²_j · SS_total — the paper's
  "series of regressions … with the initial conditions as the predictor" read literally; in an
  unbalanced (valid-only) subset these can add up to more than 100 % (as the paper's step-length
  column does: 62 + 16 + 6 + 6.3 + 7 + 12 + 3 = 112 %).

``coding="linear"`` (default) enters each input as one numeric column (the regression above);
``coding="factor"`` enters each input as a categorical factor (one dummy column per level but the
first) — the main-effects ANOVA, which also captures effects that are not linear in the input.
On the complete balanced grid all three SS kinds coincide; on the valid subset they differ.
An output that is constant (e.g. ε12, which Eq. 12 fixes at 0) has no variation to explain: NaN.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .errors import ModelInputError

SS_KINDS = ("type2", "sequential", "simple")
CODINGS = ("linear", "factor")


def describe(y) -> dict[str, float]:
    """n, mean, SD (ddof=1), min, max of the finite values of y."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return {"n": 0, "mean": np.nan, "sd": np.nan, "min": np.nan, "max": np.nan}
    return {"n": int(y.size), "mean": float(y.mean()), "sd": float(y.std(ddof=1)) if y.size > 1 else 0.0,
            "min": float(y.min()), "max": float(y.max())}


def _design(columns: list[np.ndarray], coding: str) -> list[np.ndarray]:
    """Per input, its block of design columns (centred; empty when the input is constant)."""
    blocks = []
    for x in columns:
        x = np.asarray(x, dtype=float)
        if coding == "linear":
            b = (x - x.mean())[:, None] if np.ptp(x) > 0 else np.empty((len(x), 0))
        else:
            levels = np.unique(x)
            b = np.stack([(x == lv).astype(float) for lv in levels[1:]], axis=1) if len(levels) > 1 else np.empty((len(x), 0))
            b = b - b.mean(axis=0)
        blocks.append(b)
    return blocks


def _rss(y: np.ndarray, blocks: list[np.ndarray]) -> float:
    """Residual sum of squares of centred y on the given (centred) blocks; intercept implicit."""
    if not blocks or sum(b.shape[1] for b in blocks) == 0:
        return float(y @ y)
    X = np.concatenate(blocks, axis=1)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ beta
    return float(r @ r)


def variance_explained(inputs: dict[str, np.ndarray], y, ss: str = "type2", coding: str = "linear") -> dict:
    """Percent of the variation of y explained by each input (see the module docstring).

    inputs: name → (n,) numeric array (in order, which matters only for ss="sequential").
    Rows where y or any input is not finite are dropped. Returns {"percent": {name: %},
    "r2_percent": full-model R² in %, "n": rows used}.
    """
    if ss not in SS_KINDS:
        raise ModelInputError(f"ss={ss!r}: expected one of {SS_KINDS}")
    if coding not in CODINGS:
        raise ModelInputError(f"coding={coding!r}: expected one of {CODINGS}")
    names = list(inputs)
    y = np.asarray(y, dtype=float).ravel()
    cols = [np.asarray(inputs[n], dtype=float).ravel() for n in names]
    for n, c in zip(names, cols):
        if c.shape != y.shape:
            raise ModelInputError(f"input {n!r}: expected {y.shape[0]} values like the output, got {c.shape[0]}")
    keep = np.isfinite(y)
    for c in cols:
        keep &= np.isfinite(c)
    y = y[keep]
    cols = [c[keep] for c in cols]
    n = int(y.size)
    nan = {"percent": {k: np.nan for k in names}, "r2_percent": np.nan, "n": n}
    if n < 2:
        return nan
    yc = y - y.mean()
    sst = float(yc @ yc)
    if not sst > 1e-300 * max(1.0, n) or np.ptp(y) <= 1e-12 * max(1.0, np.abs(y).max()):
        return nan
    blocks = _design(cols, coding)
    rss_full = _rss(yc, blocks)
    pct = {}
    if ss == "type2":
        for j, name in enumerate(names):
            pct[name] = 100.0 * max(0.0, _rss(yc, blocks[:j] + blocks[j + 1:]) - rss_full) / sst
    elif ss == "sequential":
        prev = sst
        for j, name in enumerate(names):
            cur = _rss(yc, blocks[:j + 1])
            pct[name] = 100.0 * max(0.0, prev - cur) / sst
            prev = cur
    else:
        for j, name in enumerate(names):
            pct[name] = 100.0 * max(0.0, sst - _rss(yc, [blocks[j]])) / sst
    return {"percent": pct, "r2_percent": 100.0 * (1.0 - rss_full / sst), "n": n}


@dataclass
class SensitivityTable:
    """Table 3: per output its statistics and the % of its variation explained by each input."""

    outputs: list[str]
    inputs: list[str]
    stats: dict[str, dict[str, float]]  # output → {n, mean, sd, min, max}
    percent: dict[str, dict[str, float]]  # output → input → %
    r2_percent: dict[str, float]
    n_total: int
    n_valid: int
    reasons: dict[str, int] = field(default_factory=dict)  # failure reason → count (invalid rows)
    ss: str = "type2"
    coding: str = "linear"
    valid_by_level: dict[str, dict[float, float]] = field(default_factory=dict)  # input → level → valid fraction

    @property
    def valid_fraction(self) -> float:
        return self.n_valid / self.n_total if self.n_total else float("nan")

    def rows(self) -> list[dict]:
        """Long form: one row per (output, quantity) for CSV: quantity ∈ mean, sd, min, max,
        r2_percent, pct_<input>."""
        out = []
        for o in self.outputs:
            for q in ("mean", "sd", "min", "max"):
                out.append({"output": o, "quantity": q, "value": self.stats[o][q]})
            out.append({"output": o, "quantity": "r2_percent", "value": self.r2_percent[o]})
            for i in self.inputs:
                out.append({"output": o, "quantity": f"pct_{i}", "value": self.percent[o][i]})
        return out

    def to_markdown(self, labels: dict[str, str] | None = None, digits: int = 3) -> str:
        """Table 3 layout: outputs as columns; mean, SD, min, max, then % explained per input."""
        labels = labels or {}

        def fmt(v, pct=False):
            return _fmt_cell(v, pct, digits)

        head = "| | " + " | ".join(labels.get(o, o) for o in self.outputs) + " |"
        sep = "|---|" + "---:|" * len(self.outputs)
        lines = [head, sep]
        for q, label in (("mean", "Mean"), ("sd", "SD"), ("min", "Min"), ("max", "Max")):
            lines.append(f"| {label} | " + " | ".join(fmt(self.stats[o][q]) for o in self.outputs) + " |")
        for i in self.inputs:
            lines.append(f"| % {labels.get(i, i)} | " + " | ".join(fmt(self.percent[o][i], True) for o in self.outputs) + " |")
        lines.append("| % all (R²) | " + " | ".join(fmt(self.r2_percent[o], True) for o in self.outputs) + " |")
        return "\n".join(lines)


def reason_counts(valid, reason) -> dict[str, int]:
    """Invalid combinations counted by reason, most frequent first."""
    valid = np.asarray(valid, dtype=bool)
    reason = np.asarray(reason, dtype=object)
    c = Counter(str(r) if r not in (None, "") else "unknown" for r in reason[~valid])
    return dict(c.most_common())


def sensitivity_table(inputs: dict[str, np.ndarray], outputs: dict[str, np.ndarray], valid,
                      reason=None, ss: str = "type2", coding: str = "linear") -> SensitivityTable:
    """Table 3 over the rows where `valid` is True."""
    valid = np.asarray(valid, dtype=bool).ravel()
    n = len(valid)
    for name, arr in {**inputs, **outputs}.items():
        if np.asarray(arr).shape[0] != n:
            raise ModelInputError(f"column {name!r}: expected {n} rows like 'valid', got {np.asarray(arr).shape[0]}")
    ins = {k: np.asarray(v, dtype=float)[valid] for k, v in inputs.items()}
    stats, pct, r2 = {}, {}, {}
    for o, y in outputs.items():
        yv = np.asarray(y, dtype=float)[valid]
        stats[o] = describe(yv)
        res = variance_explained(ins, yv, ss=ss, coding=coding)
        pct[o], r2[o] = res["percent"], res["r2_percent"]
    reasons = reason_counts(valid, reason) if reason is not None else {}
    return SensitivityTable(outputs=list(outputs), inputs=list(inputs), stats=stats, percent=pct, r2_percent=r2,
                            n_total=n, n_valid=int(valid.sum()), reasons=reasons, ss=ss, coding=coding,
                            valid_by_level=valid_fraction_by_level(inputs, valid))


def valid_fraction_by_level(inputs: dict[str, np.ndarray], valid, max_levels: int = 12) -> dict[str, dict[float, float]]:
    """For each input with at most `max_levels` distinct values: the fraction of valid rows per value."""
    valid = np.asarray(valid, dtype=bool).ravel()
    out = {}
    for name, x in inputs.items():
        x = np.asarray(x, dtype=float).ravel()
        levels = np.unique(x[np.isfinite(x)])
        if 0 < len(levels) <= max_levels:
            out[name] = {float(lv): float(valid[x == lv].mean()) for lv in levels}
    return out


# The paper's Table 3 as printed (Gait & Posture 2021), for side-by-side reports. None: the paper's
# "-" (ε12, ε̇12, fixed by Eq. 12) or a value missing from the available text of the table (its Mean
# row stops after ε̇22; its contribution rows carry 14 values for 15 columns, the missing one taken
# to be T_ST). Output order: ε11…ε23, ε̇11…ε̇23, step length, swing time, stance time.
PAPER_OUTPUTS = (*(f"eps_theta{i}{j}" for i in (1, 2) for j in (1, 2, 3)),
                 *(f"eps_dtheta{i}{j}" for i in (1, 2) for j in (1, 2, 3)),
                 "step_length_m", "swing_time_s", "stance_time_s")
_N = None
PAPER_TABLE3_STATS = {
    "mean": (0.62, _N, 0.62, 0.75, 0.46, 0.49, 11, _N, 11, 37, 35, _N, _N, _N, _N),
    "sd": (0.41, _N, 0.41, 0.60, 0.40, 0.58, 18, _N, 18, 62, 62, 19, 0.13, 0.17, 0.27),
    "min": (0.06, _N, 0.06, 0, 0, 0, 0, _N, 0, 0.3, 0.2, 0, 0.35, 0.10, 0.21),
    "max": (2.2, _N, 2.2, 6.2, 5.6, 2.8, 245, _N, 245, 135, 970, 289, 0.76, 0.56, 1.1),
}
PAPER_TABLE3_PERCENT = {
    "theta11": (0.3, _N, 0.3, 2.6, 3.8, 0.1, 0.5, _N, 0.5, 7.7, 3.5, 0.1, 62, 2.3, _N),
    "theta21": (7.0, _N, 7.0, 14, 11, 4.0, 1.8, _N, 1.8, 5.0, 2.2, 0.4, 16, 0, _N),
    "theta22": (0, _N, 0, 0.1, 0.5, 0, 0, _N, 0, 0.5, 0.6, 0, 6, 1.3, _N),
    "dtheta11": (0, _N, 0, 0, 0.1, 0.1, 0, _N, 0, 0.1, 0, 0.1, 0, 13, _N),
    "dtheta21": (0, _N, 0, 0, 0, 0, 0, _N, 0, 0, 0, 0, 6.3, 6.2, _N),
    "dtheta22": (0, _N, 0, 0, 0, 0, 0, _N, 0, 0, 0, 0, 7.0, 6.8, _N),
    "sex": (0, _N, 0, 0, 0, 0, 0, _N, 0, 0, 0, 0, 0, 0, _N),
    "stature_m": (0, _N, 0, 0, 0, 0, 0, _N, 0, 0, 0, 0, 12, 1, _N),
    "mass_kg": (0, _N, 0, 0, 0, 0, 0, _N, 0, 0, 0, 0, 3, 2, _N),
}
PAPER_N_VALID = 49_572  # Table 3's caption; §2.7.2 says 116,640 (see docs/paper-comparison.md)


def _fmt_cell(v, pct: bool, digits: int = 3) -> str:
    """A table cell: '-' where missing; `digits` significant digits, or a percentage (0 below 0.05)."""
    if v is None or not np.isfinite(v):
        return "-"
    if not pct:
        return f"{v:.{digits}g}"
    if abs(v) < 0.05:
        return "0"
    return f"{v:.1f}" if abs(v) < 10 else f"{v:.0f}"


def paper_comparison_markdown(ours: SensitivityTable, simple: SensitivityTable | None = None,
                              labels: dict[str, str] | None = None) -> str:
    """Our Table 3 beside the paper's: statistics, then % explained per input (ours type II /
    simple if given / paper)."""
    labels = labels or {}
    kind = {"type2": "type II", "sequential": "sequential", "simple": "simple"}
    outs = [o for o in PAPER_OUTPUTS if o in ours.outputs]
    idx = {o: PAPER_OUTPUTS.index(o) for o in outs}
    head = "| | " + " | ".join(labels.get(o, o) for o in outs) + " |"
    sep = "|---|" + "---:|" * len(outs)
    lines = [head, sep]
    for q, name in (("mean", "Mean"), ("sd", "SD"), ("min", "Min"), ("max", "Max")):
        lines.append(f"| {name}, ours | " + " | ".join(_fmt_cell(ours.stats[o][q], False) for o in outs) + " |")
        lines.append(f"| {name}, paper | " + " | ".join(_fmt_cell(PAPER_TABLE3_STATS[q][idx[o]], False) for o in outs) + " |")
    lines += ["", "| % explained | " + " | ".join(labels.get(o, o) for o in outs) + " |", sep]
    for i in PAPER_TABLE3_PERCENT:
        if i not in ours.inputs:
            continue
        lab = labels.get(i, i)
        lines.append(f"| {lab}, ours {kind[ours.ss]} | " + " | ".join(_fmt_cell(ours.percent[o][i], True) for o in outs) + " |")
        if simple is not None:
            lines.append(f"| {lab}, ours {kind[simple.ss]} | " + " | ".join(_fmt_cell(simple.percent[o][i], True) for o in outs) + " |")
        lines.append(f"| {lab}, paper | " + " | ".join(_fmt_cell(PAPER_TABLE3_PERCENT[i][idx[o]], True) for o in outs) + " |")
    lines.append("| all inputs (R²), ours | " + " | ".join(_fmt_cell(ours.r2_percent[o], True) for o in outs) + " |")
    return "\n".join(lines)
