"""Toe-off candidates from the shank and thigh gyros on every reference we have (session 7).

    python3 benchmarks/fusion_toe_off_candidates.py [--data ../shared/data]

Each candidate is a feature of the 15 Hz sagittal rates near the shank's pre-swing minimum plus a
constant, the constant taken from a force plate (Dorschky P01 stride mean at 20 N, the reference the
default 0.91 rising-flank fraction comes from), never from the Marpino insoles it is scored on:

* ``min``: the shank rate's pre-swing minimum (parabola-refined, the detector before session 5);
* ``flank 0.91``: the default detector (`fusion.events.TO_RISE_FRAC`);
* ``min + Δ``: the minimum plus the Dorschky delay to the 20 N toe-off;
* ``knee-rate max + Δ``: the maximum of the knee flexion rate (thigh rate − shank rate, the paper's
  θ̇_i1 − (θ̇_i1 − θ̇_i2) = θ̇_i2) within −50…+200 ms of the shank minimum (swing onset: the knee
  flexes fastest as the foot leaves), plus the Dorschky delay; needs a thigh IMU;
* ``thigh zero + Δ``: the thigh rate's last upward zero crossing before it (hip flexion onset);
* ``mean(flank, knee)``: the mean of the two force-plate-calibrated times.

References: Dorschky P01 (stride-mean tibia and femur gyros, vertical GRF < 20 N), Winter's ensemble
(shank = hip − knee angles, rates by central differences on 2 % steps), BMC ``walk1`` (150 Hz skin
markers, GTR–knee thigh and TT–ankle shank, plates at 20 N: three toe-offs), and the Marpino walks
(100 Hz shank and thigh IMUs, the toe insole's falling edge at 20 % of its walking range; the valid
toe-offs of the default detector inside the walking window, each candidate taken on the same
step). Prints Markdown (docs/validation.md, "Toe-off candidates").
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fusion._units import DEG_PER_RAD  # noqa: E402
from fusion.events import GyroEventDetector, GyroEventParams, TO_RISE_FRAC, lowpass  # noqa: E402
from fusion.validation import insole_events  # noqa: E402

THRESHOLD_N = 20.0
"""The plate-contact threshold (N) of every force-plate reference here (the project's, set before)."""
MARPINO_BIASED_SIDES = (("Elderly_20180605_2", "right"), ("Elderly_20180605_2", "left"), ("Young_20180713_2", "left"))
"""The three insole sides whose toe edge the foot's own IMU puts 43–74 ms early too (docs/validation.md)."""


def _crossing_after(x: np.ndarray, i: int, frac: float) -> float:
    """Fractional index where x rises from its minimum x[i] back to frac·x[i]."""
    level, j = frac * x[i], i + 1
    while x[j] < level:
        j += 1
    return j - 1 + (level - x[j - 1]) / (x[j] - x[j - 1])


def _parabolic(x: np.ndarray, j: int) -> float:
    a, b, c = x[j - 1], x[j], x[j + 1]
    den = a - 2 * b + c
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den != 0 else 0.0


def features(t: np.ndarray, shank: np.ndarray, thigh: np.ndarray, i_min: int) -> dict[str, float]:
    """Candidate feature times (s) around the shank minimum at sample `i_min` (uniform `t`)."""
    dt = float(np.median(np.diff(t)))
    at = lambda f: float(np.interp(f, np.arange(t.size), t))  # noqa: E731  (BMC's stamps are rounded to 1 ms)
    knee = thigh - shank
    a, b = i_min - int(round(0.05 / dt)), i_min + int(round(0.2 / dt))
    j = a + int(np.argmax(knee[a:b]))
    z = [q for q in range(i_min - int(round(0.2 / dt)), i_min + int(round(0.15 / dt))) if thigh[q - 1] < 0 <= thigh[q]]
    return {"min": at(i_min + _parabolic(shank, i_min)), "flank": at(_crossing_after(shank, i_min, TO_RISE_FRAC)),
            "knee_max": at(j + _parabolic(knee, j)), "thigh_zero": t[z[-1]] if z else np.nan}


def periodic_reference(pct, shank_deg_s, thigh_deg_s, grf, threshold, stride_s) -> dict[str, float]:
    """Feature times minus the GRF toe-off (ms) on a stride-mean curve, on 0.01 % steps."""
    pf = np.linspace(0.0, 100.0, 10001)
    per = lambda x: np.interp(pf, np.append(pct, 100.0), np.append(x, np.asarray(x)[0]))  # noqa: E731
    sh, th, g = per(shank_deg_s), per(thigh_deg_s), per(grf)
    i = int(np.argmin(np.where((pf > 40) & (pf < 75), sh, np.inf)))
    j = int(np.flatnonzero((pf > 40) & (g < threshold))[0])
    t = pf / 100 * stride_s
    return {k: 1000 * (v - t[j]) for k, v in features(t, sh, th, i).items()}


def bmc_walk1(data: Path) -> list[dict[str, float]]:
    """Feature times minus each plate toe-off (ms), BMC walk1 markers."""
    lines = (data / "bmc_demotu" / "walk1.trc").read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    arr = np.array([[float(x) if x else np.nan for x in ln.split("\t")[:2 + 3 * len(names)]] for ln in lines[5:] if ln.strip()])
    t = arr[:, 1]
    mk = lambda n: arr[:, 2 + 3 * names.index(n):5 + 3 * names.index(n)] / 1000.0  # noqa: E731
    incl = lambda top, bot: np.degrees(np.unwrap(np.arctan2(bot[:, 0] - top[:, 0], top[:, 1] - bot[:, 1])))  # noqa: E731
    f = np.genfromtxt(data / "bmc_demotu" / "walk1.forces", skip_header=4, names=True)
    tf = (f["Sample"] - 1) / 450.0
    out = []
    for p in range(1, 8):
        on = f[f"FY{p}"] > THRESHOLD_N
        off = np.flatnonzero(on[:-1] & ~on[1:])
        if not on.any() or not off.size:
            continue
        t_off = float(tf[off[0]] + 0.5 / 450)
        k = int(np.argmin(np.abs(t - tf[int(np.flatnonzero(on)[0])])))
        side = min("RL", key=lambda s: abs(mk(f"{s}.Heel")[k, 0] - float(np.median(f[f"X{p}"][on])) / 1000.0))
        sh = lowpass(np.gradient(incl(mk(f"{side}.TT"), mk(f"{side}.Ankle")), t), 150.0, 15.0)
        th = lowpass(np.gradient(incl(mk(f"{side}.GTR"), mk(f"{side}.Knee")), t), 150.0, 15.0)
        win = np.flatnonzero((t > t_off - 0.3) & (t < t_off + 0.05))
        i = int(win[np.argmin(sh[win])])
        out.append({k_: 1000 * (v - t_off) for k_, v in features(t, sh, th, i).items()})
    return out


def marpino(data: Path) -> list[tuple[str, str, dict[str, float]]]:
    """(file, side, feature time minus the insole toe edge in ms) for each valid default toe-off."""
    from ingest.table import read_marpino_csv

    rows = []
    for path in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv")):
        rec = read_marpino_csv(path)
        for side in ("right", "left"):
            sh_imu, th_imu = rec.imu(side, "shank"), rec.imu(side, "thigh")
            ev = GyroEventDetector().detect(sh_imu).events_
            at_min = GyroEventDetector(GyroEventParams(to_rise_frac=1.0)).detect(sh_imu).events_.times("toe_off")
            walking, pr = insole_events(rec, side, ev)
            ref = np.array([e.t_s for e in pr.events_ if e.name == "toe_off"])
            t = sh_imu.time_s
            fs = 1.0 / float(t[1] - t[0])
            sh = lowpass(sh_imu.sagittal_gyro_rad_s * DEG_PER_RAD, fs, 15.0)
            th = np.interp(t, th_imu.time_s, lowpass(th_imu.sagittal_gyro_rad_s * DEG_PER_RAD, fs, 15.0))
            for t_to in ev.toe_offs:
                if not walking[0] <= t_to <= walking[1] or not ref.size:
                    continue
                r = ref[np.argmin(np.abs(ref - t_to))]
                m = at_min[np.argmin(np.abs(at_min - t_to))]
                if abs(r - t_to) > 0.25 or not -0.2 < m - t_to <= 0:
                    continue
                i = int(np.argmin(sh[int(round(m * fs)) - 2:int(round(m * fs)) + 3])) + int(round(m * fs)) - 2
                rows.append((path.stem, side, {k: 1000 * (v - r) for k, v in features(t, sh, th, i).items()}))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    args = ap.parse_args(argv)
    d = np.genfromtxt(args.data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    w = np.genfromtxt(args.data / "winter_normative" / "winter_normal_cadence_2pct.csv", delimiter=",", names=True)
    dor = periodic_reference(d["stride_pct"], np.rad2deg(d["tibia_r_gyro_z_mean"]), np.rad2deg(d["femur_r_gyro_z_mean"]),
                             d["GRF_GRF_y_r_mean"], THRESHOLD_N / (73.0 * 9.81), 1.214)
    tw = 1.1396
    rate = lambda x: np.gradient(np.concatenate([x[-1:], x, x[:1]]), 0.02 * tw)[1:-1]  # noqa: E731
    win = periodic_reference(w["gait_cycle_pct"], rate(w["hip_flexion_deg"] - w["knee_flexion_deg"]), rate(w["hip_flexion_deg"]),
                             w["grf_y_r_bw_mean"], THRESHOLD_N / (73.0 * 9.81), tw)
    bmc, mar = bmc_walk1(args.data), marpino(args.data)
    # candidate = (label, feature, delay added in ms: from the Dorschky 20 N toe-off)
    cands = [("shank minimum", "min", 0.0), ("flank 0.91 (default)", "flank", 0.0), ("min + Dorschky delay", "min", -dor["min"]),
             ("knee-rate max + Dorschky delay", "knee_max", -dor["knee_max"]),
             ("knee-rate max + Winter delay", "knee_max", -win["knee_max"]),
             ("thigh zero + Dorschky delay", "thigh_zero", -dor["thigh_zero"]), ("mean(flank 0.91, knee-rate max + Dorschky delay)", None, 0.0)]

    def err(feat: dict, name, delay) -> float:
        if name is None:
            return 0.5 * (feat["flank"] + feat["knee_max"] - dor["knee_max"])
        return feat[name] + delay

    print("Feature times before (−) or after (+) the reference toe-off, ms, uncorrected: "
          + "; ".join(f"{lab} — " + ", ".join(f"{k} {v:+.0f}" for k, v in ref.items())
                      for lab, ref in (("Dorschky 20 N", dor), ("Winter 20 N", win))) + "\n")
    print("| candidate | delay ms | Dorschky | Winter | BMC walk1 (3) | Marpino median \\|e\\| (n) | mean e | p95 \\|e\\| | "
          "SD about side bias | 7 sides median \\|e\\| |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for lab, name, delay in cands:
        e = np.array([err(f, name, delay) for _, _, f in mar])
        sides = sorted({(a, b) for a, b, _ in mar})
        by = {s: e[[(a, b) == s for a, b, _ in mar]] for s in sides}
        within = np.concatenate([v - v.mean() for v in by.values()])
        good = np.concatenate([v for s, v in by.items() if s not in MARPINO_BIASED_SIDES])
        print(f"| {lab} | {delay:+.0f} | {err(dor, name, delay):+.0f} | {err(win, name, delay):+.0f} | "
              f"{', '.join(f'{err(b, name, delay):+.0f}' for b in bmc)} | {np.median(np.abs(e)):.0f} ({e.size}) | {e.mean():+.0f} | "
              f"{np.percentile(np.abs(e), 95):.0f} | {within.std():.0f} | {np.median(np.abs(good)):.0f} |")
    ef = np.array([err(f, "flank", 0.0) for _, _, f in mar])
    ek = np.array([err(f, "knee_max", -dor["knee_max"]) for _, _, f in mar])
    rng = np.random.default_rng(0)
    boot = [np.median(np.abs(ek[k])) - np.median(np.abs(ef[k])) for k in (rng.integers(0, ef.size, ef.size) for _ in range(4000))]
    lo, mid, hi = np.percentile(boot, [2.5, 50, 97.5])
    print(f"\nMarpino, knee-rate max + Dorschky delay minus flank 0.91, median |e| (bootstrap over the {ef.size} toe-offs, "
          f"4000 resamples): {mid:+.1f} ms, 95 % interval {lo:+.1f} … {hi:+.1f} ms.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
