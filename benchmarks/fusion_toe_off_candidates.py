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
(shank = hip − knee angles, rates by central differences on 2 % steps), Winter's Table A.1 (his raw
≈ 70 Hz film markers, the right toe-off at frame 70; session 8), BMC ``walk1`` (150 Hz skin
markers, GTR–knee thigh and TT–ankle shank, plates at 20 N: three toe-offs), and the Marpino walks
(100 Hz shank and thigh IMUs, the toe insole's falling edge at 20 % of its walking range; the valid
toe-offs of the default detector inside the walking window, each candidate taken on the same
step). Session 8 adds the decision without Marpino (the knee rule against the flank on the five
toe-offs that set no constant; the refinement's 100 Hz quantisation error on band-limited stride
means; a thigh clock offset) and the foot IMU as a witness of the insole toe edge (its push-off
peak's delay from gaitmap's motion-capture toe-offs and the Dorschky plate). Prints Markdown
(docs/validation.md, "Toe-off candidates").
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
            "knee_max": at(j + _parabolic(knee, j)), "knee_max_sample": float(t[j]), "thigh_zero": t[z[-1]] if z else np.nan}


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


def winter_table_a1(data: Path) -> dict[str, float]:
    """Feature times minus the right toe-off at frame 70 (ms), Winter's Table A.1 film markers
    (≈ 70 Hz, raw digitised; frames 1 and 70 are successive right toe-offs as the BMC notebook
    states). Shank = knee → ankle marker, thigh = hip → knee (Winter's segment definitions), rates
    by central differences, then the detector's 15 Hz low-pass."""
    a = np.loadtxt(data / "bmc_demotu" / "WinterTableA1.txt", skiprows=2)
    t = a[:, 1]
    fs = (t.size - 1) / float(t[-1] - t[0])  # ≈ 69.9 Hz (the stamps are rounded to 1 ms)
    mk = lambda k: a[:, 2 + 2 * k:4 + 2 * k]  # noqa: E731  (0 rib cage, 1 hip, 2 knee, 3 fibula, 4 ankle, …)
    incl = lambda top, bot: np.degrees(np.unwrap(np.arctan2(bot[:, 0] - top[:, 0], top[:, 1] - bot[:, 1])))  # noqa: E731
    sh = lowpass(np.gradient(incl(mk(2), mk(4)), t), fs, 15.0)
    th = lowpass(np.gradient(incl(mk(1), mk(2)), t), fs, 15.0)
    t_off = float(t[69])
    win = np.flatnonzero((t > t_off - 0.3) & (t < t_off + 0.05))
    i = int(win[np.argmin(sh[win])])
    return {k: 1000 * (v - t_off) for k, v in features(t, sh, th, i).items()}


def _band_limited(x: np.ndarray, stride_s: float, n_out: int, max_hz: float = 15.0, shift: float = 0.0) -> np.ndarray:
    """A periodic stride-mean curve (len(x) samples per stride) as its Fourier series up to
    `max_hz`, evaluated at n_out points per stride starting `shift` (fraction of a sample of the
    output grid) late."""
    c = np.fft.rfft(np.asarray(x, dtype=float)) / x.size
    k = np.arange(c.size)
    c[k / stride_s > max_hz] = 0.0
    tt = (np.arange(n_out) + shift) / n_out
    out = np.real(c[0]) + 2 * np.real(np.exp(2j * np.pi * np.outer(tt, k[1:])) @ c[1:])
    return out


def refinement_check(shank_deg_s, thigh_deg_s, stride_s: float, rate_hz: float = 100.0, phases: int = 40) -> dict[str, float]:
    """The knee-rate maximum's quantisation error at `rate_hz` (the Marpino and MCAP rate) on a
    stride-mean curve: the curves' ≤ 15 Hz Fourier series sampled at `phases` sub-sample offsets,
    the maximum taken at the sample and parabola-refined, each against the maximum on a 0.1 ms grid
    (same window). Returns RMS and largest |error| in ms for both."""
    fine_n = int(round(stride_s * 10000))
    kf = _band_limited(thigh_deg_s, stride_s, fine_n) - _band_limited(shank_deg_s, stride_s, fine_n)
    sf = _band_limited(shank_deg_s, stride_s, fine_n)
    pf = np.arange(fine_n) / fine_n * 100
    i_min = int(np.argmin(np.where((pf > 40) & (pf < 75), sf, np.inf)))
    a, b = i_min - 500, i_min + 2000
    truth = (a + int(np.argmax(kf[a:b]))) / 10000.0
    n = int(round(stride_s * rate_hz))
    dt = stride_s / n
    err_s, err_r = [], []
    for ph in np.arange(phases) / phases:
        k = _band_limited(thigh_deg_s, stride_s, n, shift=ph) - _band_limited(shank_deg_s, stride_s, n, shift=ph)
        t = (np.arange(n) + ph) * dt
        w = np.flatnonzero((t > truth - 0.06) & (t < truth + 0.06))
        j = int(w[np.argmax(k[w])])
        err_s.append(1000 * (t[j] - truth))
        err_r.append(1000 * (t[j] + _parabolic(k, j) * dt - truth))
    es, er = np.array(err_s), np.array(err_r)
    return {"rms_sample": float(np.sqrt(np.mean(es ** 2))), "max_sample": float(np.max(np.abs(es))),
            "rms_refined": float(np.sqrt(np.mean(er ** 2))), "max_refined": float(np.max(np.abs(er)))}


def clock_offset_shift_ms(shank_deg_s, thigh_deg_s, stride_s: float, offset_ms: float) -> float:
    """How far (ms) the knee-rate maximum moves when the thigh IMU's clock runs `offset_ms` late
    against the shank's (the thigh's reading at t is its rate at t − offset), on a stride mean."""
    fine_n = int(round(stride_s * 10000))
    sf = _band_limited(shank_deg_s, stride_s, fine_n)
    pf = np.arange(fine_n) / fine_n * 100
    i_min = int(np.argmin(np.where((pf > 40) & (pf < 75), sf, np.inf)))
    a, b = i_min - 500, i_min + 2000
    at_max = lambda shift: (a + int(np.argmax((_band_limited(thigh_deg_s, stride_s, fine_n, shift=shift) - sf)[a:b]))) / 10.0  # noqa: E731
    return float(at_max(-offset_ms * 10.0) - at_max(0.0))


def foot_peak_delay_gaitmap(data: Path) -> np.ndarray:
    """The foot IMU's push-off peak (|gyro| maximum, 15 Hz, within ±0.2 s) minus each stride's
    motion-capture toe-off (`tc`), ms: gaitmap's example walk, both feet (204.8 Hz)."""
    d = data / "gaitmap_example_data"
    head = (d / "imu_sample.csv").read_text().splitlines()[:2]
    sensors, axes = head[0].split(","), head[1].split(",")
    raw = np.genfromtxt(d / "imu_sample.csv", delimiter=",", skip_header=2)
    ev = np.genfromtxt(d / "stride_events_sample.csv", delimiter=",", names=True, dtype=None, encoding=None)
    fs = 204.8
    out = []
    for foot in ("left", "right"):
        cols = [i for i in range(1, len(sensors)) if sensors[i] == f"{foot}_sensor" and axes[i].startswith("gyr")]
        w = lowpass(np.linalg.norm(raw[:, cols], axis=1), fs, 15.0)
        t = np.arange(w.size) / fs
        for tc in ev["tc"][ev["foot"] == foot] / fs:
            win = np.flatnonzero(np.abs(t - tc) < 0.2)
            out.append(1000 * (t[win[np.argmax(w[win])]] - tc))
    return np.array(out)


def foot_peak_delay_periodic(pct, foot_gyro_xyz_deg_s, grf, threshold, stride_s) -> float:
    """The same on a stride-mean curve (|mean gyro vector|) against its GRF toe-off, ms."""
    pf = np.linspace(0.0, 100.0, 10001)
    per = lambda x: np.interp(pf, np.append(pct, 100.0), np.append(x, np.asarray(x)[0]))  # noqa: E731
    w = np.linalg.norm(np.stack([per(c) for c in foot_gyro_xyz_deg_s]), axis=0)
    j = int(np.flatnonzero((pf > 40) & (per(grf) < threshold))[0])
    t = pf / 100 * stride_s
    win = np.flatnonzero(np.abs(t - t[j]) < 0.2)
    return float(1000 * (t[win[np.argmax(w[win])]] - t[j]))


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
            foot = rec.imu(side, "foot")
            ft = np.asarray(foot.time_s, dtype=float)
            fw = lowpass(np.linalg.norm(np.nan_to_num(foot.gyro_rad_s), axis=1) * DEG_PER_RAD, fs, 15.0)
            for t_to in ev.toe_offs:
                if not walking[0] <= t_to <= walking[1] or not ref.size:
                    continue
                r = ref[np.argmin(np.abs(ref - t_to))]
                m = at_min[np.argmin(np.abs(at_min - t_to))]
                if abs(r - t_to) > 0.25 or not -0.2 < m - t_to <= 0:
                    continue
                i = int(np.argmin(sh[int(round(m * fs)) - 2:int(round(m * fs)) + 3])) + int(round(m * fs)) - 2
                feat = {k: 1000 * (v - r) for k, v in features(t, sh, th, i).items()}
                win = np.flatnonzero(np.abs(ft - r) < 0.2)  # the foot's push-off peak around the insole edge
                feat["foot_peak"] = 1000 * (ft[win[np.argmax(fw[win])]] - r)
                rows.append((path.stem, side, feat))
    return rows


def _bootstrap(ea: np.ndarray, eb: np.ndarray, n: int = 4000) -> tuple[float, float, float]:
    """Median |ea| − median |eb| over paired resamples: (2.5 %, 50 %, 97.5 %)."""
    rng = np.random.default_rng(0)
    boot = [np.median(np.abs(ea[k])) - np.median(np.abs(eb[k])) for k in (rng.integers(0, ea.size, ea.size) for _ in range(n))]
    lo, mid, hi = np.percentile(boot, [2.5, 50, 97.5])
    return float(lo), float(mid), float(hi)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    args = ap.parse_args(argv)
    d = np.genfromtxt(args.data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    w = np.genfromtxt(args.data / "winter_normative" / "winter_normal_cadence_2pct.csv", delimiter=",", names=True)
    d_shank, d_thigh = np.rad2deg(d["tibia_r_gyro_z_mean"]), np.rad2deg(d["femur_r_gyro_z_mean"])
    dor = periodic_reference(d["stride_pct"], d_shank, d_thigh, d["GRF_GRF_y_r_mean"], THRESHOLD_N / (73.0 * 9.81), 1.214)
    tw = 1.1396
    rate = lambda x: np.gradient(np.concatenate([x[-1:], x, x[:1]]), 0.02 * tw)[1:-1]  # noqa: E731
    w_shank, w_thigh = rate(w["hip_flexion_deg"] - w["knee_flexion_deg"]), rate(w["hip_flexion_deg"])
    win = periodic_reference(w["gait_cycle_pct"], w_shank, w_thigh, w["grf_y_r_bw_mean"], THRESHOLD_N / (73.0 * 9.81), tw)
    a1 = winter_table_a1(args.data)
    bmc, mar = bmc_walk1(args.data), marpino(args.data)
    # candidate = (label, feature, delay added in ms: from the Dorschky 20 N toe-off)
    cands = [("shank minimum", "min", 0.0), ("flank 0.91 (default)", "flank", 0.0), ("min + Dorschky delay", "min", -dor["min"]),
             ("knee-rate max + Dorschky delay", "knee_max", -dor["knee_max"]),
             ("knee-rate max at the sample (unrefined) + Dorschky delay", "knee_max_sample", -dor["knee_max_sample"]),
             ("knee-rate max + Winter delay", "knee_max", -win["knee_max"]),
             ("thigh zero + Dorschky delay", "thigh_zero", -dor["thigh_zero"]), ("mean(flank 0.91, knee-rate max + Dorschky delay)", None, 0.0)]

    def err(feat: dict, name, delay) -> float:
        if name is None:
            return 0.5 * (feat["flank"] + feat["knee_max"] - dor["knee_max"])
        return feat[name] + delay

    print("Feature times before (−) or after (+) the reference toe-off, ms, uncorrected: "
          + "; ".join(f"{lab} — " + ", ".join(f"{k} {v:+.0f}" for k, v in ref.items() if k != "knee_max_sample")
                      for lab, ref in (("Dorschky 20 N", dor), ("Winter 20 N", win), ("Winter Table A.1 frame 70", a1))) + "\n")
    print("| candidate | delay ms | Dorschky | Winter | Winter A.1 | BMC walk1 (3) | Marpino median \\|e\\| (n) | mean e | p95 \\|e\\| | "
          "SD about side bias | 7 sides median \\|e\\| |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for lab, name, delay in cands:
        e = np.array([err(f, name, delay) for _, _, f in mar])
        sides = sorted({(a, b) for a, b, _ in mar})
        by = {s: e[[(a, b) == s for a, b, _ in mar]] for s in sides}
        within = np.concatenate([v - v.mean() for v in by.values()])
        good = np.concatenate([v for s, v in by.items() if s not in MARPINO_BIASED_SIDES])
        print(f"| {lab} | {delay:+.0f} | {err(dor, name, delay):+.0f} | {err(win, name, delay):+.0f} | {err(a1, name, delay):+.0f} | "
              f"{', '.join(f'{err(b, name, delay):+.0f}' for b in bmc)} | {np.median(np.abs(e)):.0f} ({e.size}) | {e.mean():+.0f} | "
              f"{np.percentile(np.abs(e), 95):.0f} | {within.std():.0f} | {np.median(np.abs(good)):.0f} |")
    ef = np.array([err(f, "flank", 0.0) for _, _, f in mar])
    ek = np.array([err(f, "knee_max", -dor["knee_max"]) for _, _, f in mar])
    lo, mid, hi = _bootstrap(ek, ef)
    print(f"\nMarpino, knee-rate max + Dorschky delay minus flank 0.91, median |e| (bootstrap over the {ef.size} toe-offs, "
          f"4000 resamples): {mid:+.1f} ms, 95 % interval {lo:+.1f} … {hi:+.1f} ms.")

    # --- the decision without Marpino: the five toe-offs that set nothing (Dorschky set both delays)
    indep = [("Winter", win), ("Winter A.1", a1)] + [(f"BMC {k + 1}", b) for k, b in enumerate(bmc)]
    print("\n#### Knee rate or shank flank, decided without Marpino\n")
    print("Error (ms) of each rule on the toe-offs that set no constant (the Dorschky plate set both delays), "
          "the paired difference of |e| (knee − flank; negative: the knee rule is closer), and the delay each rule "
          "would take from all six force-plate/film toe-offs (the median of −feature over Dorschky, Winter, Winter A.1, BMC ×3) "
          "instead of Dorschky alone:\n")
    print("| rule | " + " | ".join(n for n, _ in indep) + " | median \\|e\\| | mean \\|e\\| | delay, Dorschky | delay, all six |")
    print("|---|" + "---|" * (len(indep) + 4))
    rules = (("flank 0.91", "flank"), ("knee-rate max, refined", "knee_max"), ("knee-rate max, at the sample", "knee_max_sample"))
    res = {}
    for lab, f in rules:
        delay = 0.0 if f == "flank" else -dor[f]
        e = np.array([r[f] + delay for _, r in indep])
        res[f] = e
        six = float(np.median([-r[f] for _, r in [("Dorschky", dor)] + indep]))
        print(f"| {lab} | " + " | ".join(f"{x:+.0f}" for x in e)
              + f" | {np.median(np.abs(e)):.0f} | {np.mean(np.abs(e)):.0f} | {delay:+.0f} | {six:+.0f} |")
    dk = np.abs(res["knee_max"]) - np.abs(res["flank"])
    print("| \\|knee\\| − \\|flank\\| | " + " | ".join(f"{x:+.0f}" for x in dk) + f" | {np.median(dk):+.0f} | {np.mean(dk):+.0f} | | |")
    n_better = int(np.sum(dk < 0))
    print(f"\nThe knee rule is closer on {n_better} of {dk.size}, the flank on {dk.size - n_better}; with {dk.size} paired values "
          f"no sign or rank test can reach p < 0.05 (the smallest two-sided p of a sign test on 5 is 0.0625).")
    for lab, (shank, thigh, stride) in (("Dorschky", (d_shank, d_thigh, 1.214)), ("Winter", (w_shank, w_thigh, tw))):
        r = refinement_check(shank, thigh, stride)
        print(f"\nRefinement at 100 Hz, {lab} stride mean (≤ 15 Hz Fourier series sampled at 40 sub-sample phases): knee-rate "
              f"maximum at the sample RMS {r['rms_sample']:.1f} ms (largest {r['max_sample']:.1f}), parabola-refined RMS "
              f"{r['rms_refined']:.1f} ms (largest {r['max_refined']:.1f}). A thigh clock 10 ms late (early) against the shank's "
              f"moves the knee-rate maximum by {clock_offset_shift_ms(shank, thigh, stride, 10.0):+.1f} "
              f"({clock_offset_shift_ms(shank, thigh, stride, -10.0):+.1f}) ms.")

    # --- can the foot IMU vouch for an insole side? its own delay from references other than Marpino
    gm = foot_peak_delay_gaitmap(args.data)
    dfoot = foot_peak_delay_periodic(d["stride_pct"], [np.rad2deg(d[f"foot_r_gyro_{c}_mean"]) for c in "xyz"],
                                     d["GRF_GRF_y_r_mean"], THRESHOLD_N / (73.0 * 9.81), 1.214)
    print("\n#### The foot IMU as a witness of the insole toe edge\n")
    print(f"The foot's push-off peak (|foot gyro| maximum, 15 Hz, within ±0.2 s) precedes toe-off by {-np.median(gm):.0f} ms on "
          f"gaitmap's motion-capture toe-offs ({gm.size} strides, SD {gm.std():.0f} ms, range {gm.min():+.0f} … {gm.max():+.0f}) "
          f"and by {-dfoot:.0f} ms on the Dorschky 20 N plate (stride mean). On Marpino, per side (medians over the scored toe-offs, ms; "
          f"the foot peak searched around the insole edge): the peak against the insole edge, the toe-off it implies with each "
          f"independent delay against the insole edge, and the shank flank against the foot-implied toe-off:\n")
    print("| file | side | n | shank flank − insole | foot peak − insole | foot-implied − insole (gaitmap / Dorschky delay) | shank flank − foot-implied (gaitmap / Dorschky) |")
    print("|---|---|---|---|---|---|---|")
    gmd = float(np.median(gm))
    imp_all, sh_ins, ft_ins, labels = [], [], [], []
    for s_ in sorted({(a, b) for a, b, _ in mar}):
        fs_ = [f for a, b, f in mar if (a, b) == s_]
        fp = float(np.median([f["foot_peak"] for f in fs_]))
        fl = float(np.median([f["flank"] for f in fs_]))
        imp_all.append(fp - gmd)
        sh_ins.append(fl)
        ft_ins.append(fp)
        labels.append(s_)
        print(f"| {s_[0]} | {s_[1]} | {len(fs_)} | {fl:+.0f} | {fp:+.0f} | {fp - gmd:+.0f} / {fp - dfoot:+.0f} | "
              f"{fl - fp + gmd:+.0f} / {fl - fp + dfoot:+.0f} |")
    imp_all, sh_ins, ft_ins = map(np.array, (imp_all, sh_ins, ft_ins))
    print(f"\nAcross the 10 sides (SD of the per-side medians): shank flank − insole {sh_ins.std():.0f} ms, foot peak − insole "
          f"{ft_ins.std():.0f} ms, shank flank − foot peak {(sh_ins - ft_ins).std():.0f} ms (mean {np.mean(sh_ins - ft_ins):+.0f}).")
    biased = np.array([lab in MARPINO_BIASED_SIDES for lab in labels])
    for tol_lab, tol in (("twice gaitmap's per-stride SD", 2 * gm.std()), ("30 ms", 30.0)):
        for d_lab, dd in (("gaitmap", gmd), ("Dorschky", dfoot)):
            flag = np.abs(ft_ins - dd) > tol
            print(f"A flag |foot-implied − insole| > {tol_lab} ({tol:.0f} ms), {d_lab} delay: flags {int(flag.sum())} of 10 sides, "
                  f"{int((flag & biased).sum())} of the 3 sides 62–90 ms early and {int((flag & ~biased).sum())} of the other 7.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
