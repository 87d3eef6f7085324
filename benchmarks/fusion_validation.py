"""Computes the fusion tables of docs/validation.md from the real references in ../shared/data
(and the synthetic coverage check) and prints them as Markdown.

    python3 benchmarks/fusion_validation.py [--data ../shared/data]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fusion.events import GyroEventParams  # noqa: E402
from fusion.initial_conditions import ToeOffEstimator  # noqa: E402
from fusion.joint_angles import joint_angles  # noqa: E402
from fusion.keypoint_smoother import KeypointSmoother  # noqa: E402
from fusion.events import GyroEventDetector  # noqa: E402
from fusion.pressure import PressureEventParams  # noqa: E402
from fusion.shank_kf import ShankKalman  # noqa: E402
from fusion.validation import angle_errors, insole_events, marpino_event_errors, stride_mean_events  # noqa: E402
from model.state import IC_NAMES  # noqa: E402


def stats(e):
    a = np.abs(e)
    if a.size == 0:
        return "–", "–", "–", "–"
    return f"{np.median(a):.0f}", f"{np.percentile(a, 95):.0f}", f"{np.mean(e):+.0f}", f"{np.mean(a):.0f}"


def marpino_section(data: Path) -> str:
    from ingest.table import read_marpino_csv

    recs = {f.stem: read_marpino_csv(f) for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv"))}
    res = marpino_event_errors(recs)
    out = ["### Shank-gyro events against foot pressure (Marpino, real 100 Hz shank IMUs, both shanks)", "",
           "Reference: heel strike = rising edge of the heel insole sensor, toe-off = falling edge of the toe "
           "sensor, at 20 % of each channel's walking range (`fusion.pressure`). Error = gyro − pressure. "
           "Only events the detector marks valid are scored; a reference event without a valid gyro event "
           "within 250 ms is *missed* (mostly the turn in `Additional_LongDistance_7` and weak first/last steps, "
           "which the detector flags). *LOFO*: after subtracting the median error of the other files (a constant "
           "offset calibrated without the file's own data).", "",
           "| walks | event | n | missed | median \\|e\\| ms | p95 \\|e\\| ms | MAE ms | mean e ms | LOFO median \\|e\\| ms | LOFO p95 ms |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for group, label in (("young", "young (2 files)"), ("elderly", "elderly (2 files)"), ("other", "long corridor walk (1 file)"), (None, "**all 5**")):
        for name in ("heel_strike", "toe_off"):
            e = res.errors_ms(name, group)
            lofo = res.leave_one_file_out_ms(name, group)
            m, p, s, mae = stats(e)
            lm, lp, _, _ = stats(lofo)
            out.append(f"| {label} | {name.replace('_', ' ')} | {e.size} | {res.n_missed(name, group)} | {m} | {p} | {mae} | {s} | {lm} | {lp} |")
    # cross-data-set calibration: the heel-strike offset from the Dorschky stride mean (GRF reference), scored
    # here; the toe-off needs none there (its rising-flank fraction is calibrated on that force plate)
    cal = marpino_event_errors(recs, gyro_params=GyroEventParams(hs_offset_ms=-26.0))
    out += ["", "With the heel-strike offset calibrated on a *different* data set (the Dorschky stride mean below: −26 ms; "
            "its toe-off needs none, the rising-flank fraction is calibrated on that force plate), all 5 files:", "",
            "| event | n | median \\|e\\| ms | p95 \\|e\\| ms | MAE ms | mean e ms |", "|---|---|---|---|---|---|"]
    for name in ("heel_strike",):
        e = cal.errors_ms(name)
        m, p, s_, mae = stats(e)
        out.append(f"| {name.replace('_', ' ')} | {e.size} | {m} | {p} | {mae} | {s_} |")
    out += ["", "Sensitivity to the pressure threshold (all files; median |e| / mean e, ms; n matched):", "",
            "| threshold (% of range) | heel strike | toe-off |", "|---|---|---|"]
    for frac in (0.05, 0.10, 0.20, 0.30, 0.50):
        r = marpino_event_errors(recs, pressure_params=PressureEventParams(threshold_frac=frac))
        cells = []
        for name in ("heel_strike", "toe_off"):
            e = r.errors_ms(name)
            cells.append(f"{np.median(np.abs(e)):.0f} / {np.mean(e):+.0f} (n={e.size})" if e.size else "–")
        out.append(f"| {100 * frac:.0f} | {cells[0]} | {cells[1]} |")
    return "\n".join(out)


def toe_off_feature_section(data: Path) -> str:
    """Where toe-off sits on the shank rate's rising flank: the calibrations from independent GRF data,
    what each gives on the Marpino insoles, and the Marpino-internal leave-one-file-out choice."""
    from fusion.events import TO_RISE_FRAC, lowpass
    from fusion.validation import rise_frac_at_grf_toe_off
    from fusion._units import DEG_PER_RAD
    from ingest.table import read_marpino_csv

    d = np.genfromtxt(data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    w = np.genfromtxt(data / "winter_normative" / "winter_normal_cadence_2pct.csv", delimiter=",", names=True)
    shank_w = w["hip_flexion_deg"] - w["knee_flexion_deg"]
    rate_w = np.gradient(np.concatenate([shank_w[-1:], shank_w, shank_w[:1]]), 0.02 * 1.1396)[1:-1]
    bw20 = 20.0 / (73.0 * 9.81)  # Dorschky P01: 73 kg
    cal = []
    for label, thr in (("20 N (0.028 BW)", bw20), ("0.05 BW", 0.05), ("0.01 BW", 0.01)):
        fd, ld = rise_frac_at_grf_toe_off(d["stride_pct"], np.rad2deg(d["tibia_r_gyro_z_mean"]), d["GRF_GRF_y_r_mean"], thr, 1.214)
        fw, lw = rise_frac_at_grf_toe_off(w["gait_cycle_pct"], rate_w, w["grf_y_r_bw_mean"], thr, 1.1396)
        cal.append(f"| {label} | {fd:.2f} ({ld:.0f} ms) | {fw:.2f} ({lw:.0f} ms) |")
    recs = {f.stem: read_marpino_csv(f) for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv"))}
    fracs = [1.0, 0.97, 0.94, TO_RISE_FRAC, 0.88, 0.85, 0.82, 0.79, 0.76, 0.73, 0.70]
    res = {a: marpino_event_errors(recs, gyro_params=GyroEventParams(to_rise_frac=a)) for a in fracs}
    rows = ["### Which shank-gyro feature marks toe-off (Marpino insoles, Dorschky and Winter force plates)", "",
            "Toe-off on the rising flank of the shank rate's pre-swing minimum, where the rate has come back to "
            "`to_rise_frac` × the minimum (1 = the minimum itself, the detector before session 5). The fraction is set "
            "from data sets with a force plate, not from the Marpino walks it is scored on: the rate's fraction of its "
            "minimum where the stride-mean vertical GRF falls below the threshold (and the time after the minimum), "
            "`fusion.validation.rise_frac_at_grf_toe_off`:", "",
            "| GRF threshold | Dorschky P01 (real tibia gyro) | Winter ensemble (shank = hip − knee, 2 % steps) |",
            "|---|---|---|", *cal, "",
            f"Default: **{TO_RISE_FRAC}** (`fusion.events.TO_RISE_FRAC`), the Dorschky real gyro at the 20 N plate-contact "
            "threshold this project uses for the BMC plates. Scored on the Marpino walks (valid events inside the walking "
            "window, 20 % insole threshold, no shift), every fraction:", "",
            "| to_rise_frac | toe-off n | median \\|e\\| ms | p95 \\|e\\| ms | mean e ms | missed |", "|---|---|---|---|---|---|"]
    for a in fracs:
        e = res[a].errors_ms("toe_off")
        m, p95, mean, _ = stats(e)
        tag = " (default)" if a == TO_RISE_FRAC else " (the minimum)" if a == 1.0 else ""
        rows.append(f"| {a:.2f}{tag} | {e.size} | {m} | {p95} | {mean} | {res[a].n_missed('toe_off')} |")
    # leave one file out inside Marpino: the fraction with the smallest median |e| on the other four files
    files = sorted(recs)
    lofo, picks = [], []
    for f in files:
        others = {a: np.concatenate([r.errors_ms for r in res[a].select("toe_off", exclude_file=f)]) for a in fracs}
        best = min(fracs, key=lambda a: np.median(np.abs(others[a])))
        picks.append(f"{f} {best:.2f}")
        lofo.append(np.concatenate([r.errors_ms for r in res[best].select("toe_off") if r.file == f]))
    lofo = np.concatenate(lofo)
    rows += ["", f"Leave one file out inside Marpino (the fraction with the smallest median |e| on the other four files, "
             f"scored on the fifth): {'; '.join(picks)}; median |e| **{np.median(np.abs(lofo)):.0f} ms**, p95 "
             f"{np.percentile(np.abs(lofo), 95):.0f} ms."]
    # the foot IMU (rigid with the foot, used by nothing here) against the same insole edges: its push-off rate peak
    rows += ["", "What the rest is: per file and side, the mean error (ms) of the shank toe-off (default) and of the foot "
             "IMU's push-off peak (the |foot gyro| maximum within ±0.2 s of the shank toe-off, 15 Hz) against the same "
             "insole edges, and their difference:", "", "| file | side | shank − insole | foot − insole | shank − foot |",
             "|---|---|---|---|---|"]
    for f, rec in recs.items():
        for side in ("right", "left"):
            ev = GyroEventDetector().detect(rec.imu(side, "shank")).events_
            foot = rec.imu(side, "foot")
            _, pr = insole_events(rec, side, ev)
            ref = np.array([e.t_s for e in pr.events_ if e.name == "toe_off"])
            tf = foot.time_s
            fw = lowpass(np.linalg.norm(foot.gyro_rad_s, axis=1) * DEG_PER_RAD, 100.0, 15.0)
            es, ef = [], []
            for t0 in ev.toe_offs:
                r = ref[np.argmin(np.abs(ref - t0))] if ref.size else np.inf
                if abs(r - t0) > 0.25:
                    continue
                win = np.flatnonzero(np.abs(tf - t0) < 0.2)
                es.append(1000 * (t0 - r))
                ef.append(1000 * (tf[win[np.argmax(fw[win])]] - r))
            es, ef = np.array(es), np.array(ef)
            rows.append(f"| {f} | {side} | {es.mean():+.0f} | {ef.mean():+.0f} | {np.mean(es - ef):+.0f} ± {np.std(es - ef):.0f} |")
    return "\n".join(rows)


def toe_off_decomposition_section(data: Path) -> str:
    """Where the toe-off error lives: a bias per file and side against the spread about it, with two signals
    the detector and the insole do not use beside them (the foot IMU, the double support), and the BMC marker
    walk's plate toe-offs on its marker shank rate (a third force-plate calibration, per step, not averaged)."""
    from fusion.validation import toe_off_error_decomposition
    from ingest.table import read_marpino_csv

    recs = {f.stem: read_marpino_csv(f) for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv"))}
    dec = toe_off_error_decomposition(recs)
    rows = ["### Toe-off error: side bias against spread (Marpino, default detector, 20 % insole threshold)", "",
            "Per file and side: the valid toe-offs' mean error (*bias*) and the spread about it (SD, median |e − bias|); "
            "the foot IMU's push-off peak against the same insole edges; the terminal double support (other side's heel "
            "strike → this toe-off; median) that the gyro events and the insoles imply, ms and % of the stride.", "",
            "| file | side | n | bias ms | SD ms | median \\|e − bias\\| ms | foot − insole ms | double support gyro | double support insoles |",
            "|---|---|---|---|---|---|---|---|---|"]
    for d in dec:
        st = np.nanmedian(d.stride_s)
        ds = lambda x: f"{np.nanmedian(x):.0f} ms ({100 * np.nanmedian(x) / 1000 / st:.0f} %)" if np.isfinite(x).any() else "–"  # noqa: E731
        rows.append(f"| {d.file} | {d.side} | {d.errors_ms.size} | {d.bias_ms:+.0f} | {np.std(d.errors_ms, ddof=1):.0f} | "
                    f"{np.median(np.abs(d.within_ms)):.0f} | {np.mean(d.foot_errors_ms):+.0f} | {ds(d.gyro_double_support_ms)} | "
                    f"{ds(d.insole_double_support_ms)} |")
    e = np.concatenate([d.errors_ms for d in dec])
    w = np.concatenate([d.within_ms for d in dec])
    b = np.array([d.bias_ms for d in dec])
    agree = [d for d in dec if abs(np.mean(d.foot_errors_ms)) <= 20]
    ea = np.concatenate([d.errors_ms for d in agree])
    eo = np.concatenate([d.errors_ms for d in dec if d not in agree])
    rows += ["", f"All {e.size}: median |e| {np.median(np.abs(e)):.0f} ms, mean {np.mean(e):+.0f} ms, SD {np.std(e):.0f} ms; the side "
             f"biases spread with SD {np.std(b):.0f} ms (range {b.min():+.0f} … {b.max():+.0f}), the errors about their side's bias "
             f"with SD {np.std(w):.0f} ms (median |e − bias| {np.median(np.abs(w)):.0f} ms). Split by the foot IMU (diagnostic, "
             f"not a score): on the {len(agree)} sides where its push-off peak is within ±20 ms of the insole edge, {ea.size} "
             f"toe-offs, median |e| {np.median(np.abs(ea)):.0f} ms, mean {np.mean(ea):+.0f} ms; on the other {len(dec) - len(agree)}, "
             f"{eo.size} toe-offs, median |e| {np.median(np.abs(eo)):.0f} ms, mean {np.mean(eo):+.0f} ms."]
    st = np.concatenate([d.stride_s for d in dec])
    ok = np.isfinite(st)
    sw = np.concatenate([d.stride_s - np.nanmean(d.stride_s) if np.isfinite(d.stride_s).any() else d.stride_s for d in dec])
    side_st = [np.nanmedian(d.stride_s) for d in dec]
    r_side = np.corrcoef(b, side_st)[0, 1]
    rows[-1] += (f" Against the stride time (cadence; {ok.sum()} toe-offs inside a valid stride, {min(side_st):.2f}–"
                 f"{max(side_st):.2f} s median per side): "
                 f"r = {np.corrcoef(e[ok], st[ok])[0, 1]:.2f} over all, {np.corrcoef(w[ok], sw[ok])[0, 1]:.2f} within sides, "
                 f"{r_side:.2f} between the side biases and the sides' median strides: no speed trend to correct.")
    # BMC walk1: shank (tibial tuberosity → lateral malleolus) rate from 150 Hz markers, plates at 20 N
    from fusion.events import lowpass

    lines = (data / "bmc_demotu" / "walk1.trc").read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    arr = np.array([[float(x) if x else np.nan for x in ln.split("\t")[:2 + 3 * len(names)]] for ln in lines[5:] if ln.strip()])
    t = arr[:, 1]
    mk = lambda n: arr[:, 2 + 3 * names.index(n):5 + 3 * names.index(n)] / 1000.0  # noqa: E731
    f = np.genfromtxt(data / "bmc_demotu" / "walk1.forces", skip_header=4, names=True)
    tf = (f["Sample"] - 1) / 450.0
    cells = []
    for p in range(1, 8):
        on = f[f"FY{p}"] > 20.0
        off = np.flatnonzero(on[:-1] & ~on[1:])
        if not on.any() or not off.size:
            continue
        t_off = float(tf[off[0]] + 0.5 / 450)
        i_on = int(np.flatnonzero(on)[0])
        cop_x = float(np.median(f[f"X{p}"][on])) / 1000.0
        k = int(np.argmin(np.abs(t - tf[i_on])))
        side = min("RL", key=lambda s: abs(mk(f"{s}.Heel")[k, 0] - cop_x))
        top, ank = mk(f"{side}.TT"), mk(f"{side}.Ankle")
        rate = lowpass(np.gradient(np.degrees(np.unwrap(np.arctan2(ank[:, 0] - top[:, 0], top[:, 1] - ank[:, 1]))), t), 150.0, 15.0)
        win = np.flatnonzero((t > t_off - 0.3) & (t < t_off + 0.05))
        i = win[np.argmin(rate[win])]
        cells.append(f"{'right' if side == 'R' else 'left'} {t_off:.2f} s: {np.interp(t_off, t, rate) / rate[i]:.2f} × the minimum, "
                     f"{1000 * (t_off - t[i]):+.0f} ms after it")
    rows += ["", "BMC `walk1` (150 Hz markers, 450 Hz plates, the 20 N plate toe-off on the shank rate from the tibial "
             "tuberosity and lateral malleolus markers, 15 Hz): " + "; ".join(cells) + ". Per step and not averaged, but "
             "three steps of skin markers: it neither confirms nor replaces the Dorschky 0.91, and is not used."]
    return "\n".join(rows)


def honest_section(data: Path) -> str:
    """Issue 11 items 5 and 9: every reference event, misses by category, sensitivity, PPV, toe-off bias per file and side."""
    from fusion.validation import FOOT_REST_BEFORE_HS_S, FOOT_STILL_DEG_S, MISS_CATEGORIES, NOT_WALKING, honest_event_scores
    from ingest.table import read_marpino_csv

    recs = {f.stem: read_marpino_csv(f) for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv"))}
    sc = honest_event_scores(recs)
    weak = ", ".join(f"{x.file} {x.side} {x.name.replace('_', ' ')}" for x in sc if x.weak_reference) or "none"
    rows = ["### Every reference event scored (Marpino, issue 11 items 5 and 9)", "",
            "`fusion.validation.honest_event_scores`: the same foot-pressure reference (thresholds from the walking "
            "interval) but *all* its events over the whole recording. Each reference event takes the nearest detected gyro "
            "event within 250 ms, valid or flagged (`turning`, `weak_swing`: found, but kept out of the steady-walking "
            "strides); one with none is a miss: `standing` (no forward swing of that shank ≥ 50 deg/s within 1 s after the "
            "toe-off / before the heel strike: weight shifts, rising from and sitting down on a chair), `weak_reference` (a "
            "channel with fewer events in the walking interval than the side's swings minus one: "
            f"{weak}), `shank_at_rest` (a toe-off edge where that shank's own quasi-static gate — `ShankKalman`'s "
            "standing-calibration gate, |‖a‖ − g| < 0.5 m/s², ‖ω‖ < 30 deg/s, |dω/dt| < 150 deg/s² — is open: a foot "
            "does not leave the ground while its shank is at rest; a toe insole unloading in the weight shift before the "
            "first step), `foot_contradicts` (the foot's own IMU, used by neither detector nor reference, says the insole "
            f"edge is not the foot leaving or landing: |foot gyro| < {FOOT_STILL_DEG_S:.0f} deg/s throughout ±50 ms of a "
            f"toe-off edge, or for {1000 * FOOT_REST_BEFORE_HS_S:.0f} ms before a heel-strike edge), `first_last_step`, "
            f"`turn`, `other`. *Walking events* leave out {' and '.join(NOT_WALKING)}; *real* misses leave out "
            "`foot_contradicts` too; "
            "*steady walking*: between the side's first and last valid mid-swing, not in a turn (|mean axial shank rate| "
            "> 25 deg/s within ±0.6 s), weak channels left out. Found = matched by a valid or a flagged event; valid = "
            "by a valid one. False = detected events with no reference (none counted on a weak channel); PPV = share of "
            "the valid detected events with a reference. Errors: valid events only.", "",
            "| events | event | reference | found | found % | valid | valid % | " + " | ".join(MISS_CATEGORIES)
            + " | missed % | real missed % | valid detected | false (valid/flagged) | PPV | median \\|e\\| ms | p95 \\|e\\| ms |",
            "|---|---|---|---|---|---|---|" + "---|" * len(MISS_CATEGORIES) + "---|---|---|---|---|---|---|"]
    for label in ("all reference events", "walking events", "steady walking"):
        for name in ("heel_strike", "toe_off"):
            xs = [x for x in sc if x.name == name]
            if label == "steady walking":
                n_ref = sum(x.n_steady_reference for x in xs)
                e = np.concatenate([x.steady_errors_ms for x in xs])
                found, cats, missed = e.size, ["–"] * len(MISS_CATEGORIES), n_ref - e.size
                real = f"{100 * missed / n_ref:.1f} %"
            else:
                n_ref = sum(x.n_reference if label.startswith("all") else x.n_walking_reference for x in xs)
                e = np.concatenate([x.errors_ms for x in xs])
                found = sum(x.n_found for x in xs)
                cats = [("–" if (label != "all reference events" and c in NOT_WALKING) else str(sum(x.misses[c] for x in xs)))
                        for c in MISS_CATEGORIES]
                missed = n_ref - found
                real = f"{100 * sum(x.n_real_misses for x in xs) / n_ref:.1f} %" if label == "walking events" else "–"
            n_det = sum(x.n_detected_valid for x in xs)
            n_false = sum(x.n_false for x in xs)
            n_ff = sum(x.n_false_flagged for x in xs)
            rows.append(f"| {label} | {name.replace('_', ' ')} | {n_ref} | {found} | {100 * found / n_ref:.0f} % | {e.size} | "
                        f"{100 * e.size / n_ref:.0f} % | " + " | ".join(cats)
                        + f" | {100 * missed / n_ref:.1f} % | {real} | {n_det} | {n_false}/{n_ff} | {100 * (n_det - n_false) / n_det:.0f} % | "
                        f"{np.median(np.abs(e)):.0f} | {np.percentile(np.abs(e), 95):.0f} |")
    n_walk = sum(x.n_walking_reference for x in sc)
    n_walk_missed = sum(sum(v for c, v in x.misses.items() if c not in NOT_WALKING) for x in sc)
    n_real = sum(x.n_real_misses for x in sc)
    rows += ["", f"Walking events of both kinds: {n_walk}, missed {n_walk_missed} ({100 * n_walk_missed / n_walk:.1f} % against the "
             f"insoles; real misses {n_real}, {100 * n_real / n_walk:.1f} %)."]
    fl: dict[str, int] = {}
    for x in sc:
        for k, v in x.flagged.items():
            fl[k] = fl.get(k, 0) + v
    ferr = np.concatenate([x.flagged_errors_ms for x in sc])
    n_fc = sum(x.n_found_foot_contradicts for x in sc)
    n_rest = sum(x.n_found_shank_at_rest for x in sc)
    n_found_to = sum(x.n_found for x in sc if x.name == "toe_off")
    n_found = sum(x.n_found for x in sc)
    n_false = sum(x.n_false for x in sc)
    n_conf = sum(x.n_false_foot_confirms for x in sc)
    rows += ["", "Found by a flagged event: " + ", ".join(f"{k} {v}" for k, v in sorted(fl.items()))
             + f" (their median |e| {np.median(np.abs(ferr)):.0f} ms).", "",
             f"The foot-IMU witness checked on the events the detector and the reference agree on: it contradicts {n_fc} of "
             f"the {n_found} found reference events; of the {n_false} valid detections without a reference it contradicts "
             f"{n_false - n_conf}. The shank's rest gate (`shank_at_rest`, toe-offs only) marks {n_rest} of the "
             f"{n_found_to} toe-off edges the detector found.", "",
             "Toe-off bias (mean gyro − pressure, ms) per file and side (heel strike in brackets), valid events:", "",
             "| file | right | left |", "|---|---|---|"]
    for f in recs:
        cells = []
        for side in ("right", "left"):
            to = next(x for x in sc if x.file == f and x.side == side and x.name == "toe_off")
            hs = next(x for x in sc if x.file == f and x.side == side and x.name == "heel_strike")
            hs_txt = f"{np.mean(hs.errors_ms):+.0f}" if hs.errors_ms.size else "–"
            cells.append(f"{np.mean(to.errors_ms):+.0f} ({hs_txt}) n={to.errors_ms.size}" if to.errors_ms.size else "–")
        rows.append(f"| {f} | {cells[0]} | {cells[1]} |")
    return "\n".join(rows)


def dorschky_section(data: Path) -> str:
    path = data / "biomac_imu2d_dorschky" / "P01_normwalking.csv"
    d = np.genfromtxt(path, delimiter=",", names=True)
    stride_s = 1.214
    gyro = np.rad2deg(d["tibia_r_gyro_z_mean"])
    ev = stride_mean_events(gyro, stride_s)
    grf = d["GRF_GRF_y_r_mean"]
    pct = d["stride_pct"]
    rows = ["### Toe-off on the Dorschky stride means (real IMU, 1 subject, stride-averaged)", "",
            "Stride-mean `tibia_r_gyro_z` (100 samples per 1.214 s stride from right heel strike), tiled to a periodic "
            "signal and run through the same detector. Reference: right heel strike at 0 %, toe-off where the mean "
            "vertical GRF falls below 0.05 BW (also the 0.01 BW crossing).", "",
            "| event | reference % | detected % | error ms |", "|---|---|---|---|"]
    for thr in (0.05, 0.01):
        i = int(np.flatnonzero((pct > 30) & (grf < thr))[0])
        ref = float(np.interp(thr, [grf[i], grf[i - 1]], [pct[i], pct[i - 1]]))
        rows.append(f"| toe-off (GRF < {thr} BW) | {ref:.1f} | {ev['toe_off']:.1f} | {(ev['toe_off'] - ref) / 100 * stride_s * 1000:+.0f} |")
    hs = ev["heel_strike"]
    hs = hs - 100 if hs > 50 else hs
    rows.append(f"| heel strike | 0.0 | {hs:.1f} | {hs / 100 * stride_s * 1000:+.0f} |")
    # shank angle: the stride-mean tibia gyro integrated (periodic: its stride mean removed) against
    # the mocap shank inclination = pelvis tilt (integrated pelvis gyro) + hip flexion + knee angle (OpenSim signs)
    dt = stride_s / gyro.size

    def integrate(rate):
        r = rate - rate.mean()
        a = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * dt)])
        return a - a.mean()

    shank_imu = integrate(gyro)
    pelvis = integrate(np.rad2deg(d["pelvis_gyro_z_mean"]))
    shank_mocap = pelvis + np.rad2deg(d["angle_hip_flexion_r_mean"] + d["angle_knee_angle_r_mean"])
    shank_mocap = shank_mocap - shank_mocap.mean()
    a = angle_errors(shank_mocap, shank_imu)
    i_to = int(round(ev["toe_off"]))
    rows += ["", f"Shank inclination from the same stride-mean gyro (integrated, mean removed) against the mocap shank "
             f"(pelvis tilt from the integrated pelvis gyro + hip flexion + knee angle): RMSE {a['rmse_unbiased']:.1f}°, "
             f"r = {a['r']:.3f}, range {np.ptp(shank_imu):.0f}° vs {np.ptp(shank_mocap):.0f}°; at the detected toe-off "
             f"{shank_imu[i_to]:+.1f}° vs {shank_mocap[i_to]:+.1f}° (about the stride mean)."]
    return "\n".join(rows)


def opencap_section(data: Path) -> str:
    from ingest.open import open_recording

    rec = open_recording(data / "opencap_walk" / "walk.trc")
    kp = KeypointSmoother().fit(rec.keypoints).result_
    ja = joint_angles(kp)
    mot = np.genfromtxt(data / "opencap_walk" / "walk.mot", skip_header=10, names=True)
    rows = ["### Joint angles from the OpenCap keypoints against OpenCap's IK angles (real video, 60 Hz)", "",
            "The 20 triangulated OpenPose keypoints of `walk.trc` (projected on the sagittal X–Y plane by ingest), "
            "smoothed by `KeypointSmoother` (default parameters), angles by `fusion.joint_angles` (thigh from vertical "
            "for the hip: no pelvis segment), against `walk.mot` (OpenSim IK of the same session: a model-based estimate "
            "from the same video, not an independent ground truth). *late*: t ≥ 0.8 s, after the start where the IK "
            "knee sits clamped at 0°.", "",
            "| angle | RMSE ° | bias ° | RMSE − bias ° | r | RMSE late ° | r late |", "|---|---|---|---|---|---|---|"]
    late = kp.time_s >= 0.8
    for side, s in (("left", "l"), ("right", "r")):
        for joint, col in (("hip", "hip_flexion"), ("knee", "knee_angle"), ("ankle", "ankle_angle")):
            ref = np.interp(kp.time_s, mot["time"], mot[f"{col}_{s}"])
            est = ja.angle_deg[f"{side}_{joint}"]
            a = angle_errors(ref, est)
            b = angle_errors(ref[late], est[late])
            rows.append(f"| {side} {joint} | {a['rmse']:.1f} | {a['bias']:+.1f} | {a['rmse_unbiased']:.1f} | {a['r']:.2f} | {b['rmse']:.1f} | {b['r']:.2f} |")
    # all six initial conditions from keypoints at each right toe-off (keypoint events), against IK
    from fusion.initial_conditions import estimate_from_angles
    from fusion.keypoint_events import KeypointEventDetector

    ev = KeypointEventDetector().detect(kp).events_
    tos = [e.t_s for e in ev if e.side == "right" and e.name == "toe_off" and e.valid and e.t_s >= 0.8]
    ik = {"left_hip": mot["hip_flexion_l"], "right_hip": mot["hip_flexion_r"], "right_knee": mot["knee_angle_r"]}
    rows += ["", "Initial conditions from the keypoints alone (all six measured, `estimate_from_angles`, 20 ms toe-off "
             "timing SD) at each right toe-off found by the keypoint detector after 0.8 s, against the IK angles "
             "(rates: IK differentiated) at the same instant; estimate ± SD / IK:", "",
             "| t0 s | " + " | ".join(IC_NAMES) + " |", "|---|" + "---|" * 6]
    for t0 in tos:
        est = estimate_from_angles(t0, ja.time_s, ja.angle_deg, ja.sd_deg, ja.rate_deg_s, ja.rate_sd_deg_s)
        ref = [np.interp(t0, mot["time"], ik[k]) for k in ("left_hip", "right_hip", "right_knee")]
        ref += [np.interp(t0, mot["time"], np.gradient(ik[k], mot["time"])) for k in ("left_hip", "right_hip", "right_knee")]
        rows.append(f"| {t0:.3f} | " + " | ".join(f"{m:.0f} ± {sd:.0f} / {r:.0f}" for m, sd, r in zip(est.mean, est.sd, ref)) + " |")
    return "\n".join(rows)


def marpino_ic_section(data: Path) -> str:
    """Plausibility only (no ground truth): what the shanks measure at right toe-off on real walks."""
    from fusion.recording import initial_conditions
    from ingest.table import read_marpino_csv

    rows = ["### Toe-off initial conditions on the real Marpino walks (plausibility, no ground truth)", "",
            "Median over each walk's right toe-offs of what the shanks measure (shank inclination = θ_i1 − θ_i2, "
            "deg and deg/s), and the recording estimate (`fusion.recording.initial_conditions`, both shanks + Winter "
            "prior) ± SD. Winter's normative values at right toe-off: trailing (right) shank −49.8°, −173 deg/s; "
            "leading (left) shank −5.6°, −106 deg/s.", "",
            "| walk | strides | right shank ° | right rate °/s | left shank ° | left rate °/s | θ11 | θ21 | θ22 | θ̇11 | θ̇21 | θ̇22 |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv")):
        r = initial_conditions(read_marpino_csv(f))
        z = np.median(r.imu.measurements_, axis=0)  # [right angle, right rate, left angle, left rate]
        b = r.best
        rows.append(f"| {f.stem} | {len(r.imu.measurements_)} | {z[0]:.0f} | {z[1]:.0f} | {z[2]:.0f} | {z[3]:.0f} | "
                    + " | ".join(f"{m:.0f} ± {sd:.0f}" for m, sd in zip(b.mean, b.sd)) + " |")
    return "\n".join(rows)


def thigh_section(data: Path) -> str:
    """Issue 11 item 2: per-stride estimates against the thigh/shank readings, shanks only vs with thighs."""
    from fusion.initial_conditions import ToeOffParams
    from fusion.validation import toe_off_direct_agreement
    from ingest.table import read_marpino_csv

    names = ("Young_20180518_1", "Young_20180713_2", "Elderly_20180417_10", "Elderly_20180605_2")
    recs = {n: read_marpino_csv(data / "marpino_walking_dataset" / "csv" / f"{n}.csv") for n in names}
    runs = (("shanks only, timing in the update (before)", False, ToeOffParams(timing_in_update=True)),
            ("shanks only, timing as consider term", False, ToeOffParams()),
            ("shanks + thighs, timing in the update", True, ToeOffParams(timing_in_update=True)),
            ("**shanks + thighs, timing as consider term (default)**", True, ToeOffParams()))
    res = [(label, toe_off_direct_agreement(recs, thighs=t, params=p)) for label, t, p in runs]
    rows = ["### Toe-off estimates against the thigh and shank readings (four straight Marpino walks)", "",
            f"Per right toe-off ({res[0][1]['n']} strides over {', '.join(names)}): the estimate "
            "(`ToeOffEstimator`, Winter prior) against what the segments' gyros say directly at the same instant "
            "(left thigh → θ11, right thigh → θ21, right thigh − right shank → θ22, and their rates, from each IMU's "
            "`ShankKalman` kinematics). Cell: OLS slope of estimate on reading / r / share of readings inside "
            "estimate ± 1.96 SD / median data share (1 − posterior var / prior var of the update). Goal: slope ≥ 0.8.", "",
            "| estimator | " + " | ".join(IC_NAMES) + " |", "|---|" + "---|" * 6]
    for label, r in res:
        rows.append(f"| {label} | " + " | ".join(
            f"{r[n]['slope']:.2f} / {r[n]['r']:.2f} / {100 * r[n]['coverage']:.0f} % / {r[n]['data_share']:.2f}" for n in IC_NAMES) + " |")
    return "\n".join(rows)


def real_ranges_section(data: Path) -> str:
    """Issue 11 item 8: the toe-off states of real walks beside Table 1's ranges."""
    from fusion.recording import estimate_initial_conditions
    from ingest.table import read_marpino_csv
    from model.grid import PAPER_IC_RANGES

    rng = {n: (min(PAPER_IC_RANGES[n][:2]), max(PAPER_IC_RANGES[n][:2])) for n in IC_NAMES}
    rows = ["### Measured toe-off states beside Table 1's ranges", "",
            "Table 1's grid (the ranges the paper studied the model on) against the real walks: Marpino's four straight "
            "walks (both shanks and thighs; recording estimate ± SD and the per-stride range), and the Dorschky mocap "
            "stride mean (right side only: θ21, θ22 at the GRF toe-off (< 0.05 BW), θ11 = the right hip half a stride "
            "later, i.e. symmetric gait assumed; hip relative to the pelvis, rates differentiated over the 1.214 s "
            "stride). **Bold**: outside Table 1 (`ToeOffEstimate.outside_table1()`).", "",
            "| source | " + " | ".join(IC_NAMES) + " |", "|---|" + "---|" * 6,
            "| Table 1 | " + " | ".join(f"{lo:g} … {hi:g}" for lo, hi in rng.values()) + " |"]

    def cell(name, v, extra=""):
        txt = f"{v:.0f}{extra}"
        return f"**{txt}**" if not rng[name][0] <= v <= rng[name][1] else txt

    for n in ("Young_20180518_1", "Young_20180713_2", "Elderly_20180417_10", "Elderly_20180605_2"):
        r = estimate_initial_conditions(read_marpino_csv(data / "marpino_walking_dataset" / "csv" / f"{n}.csv"))
        per = np.array([e.mean for e in r.imu.per_stride_])
        rows.append(f"| {n} | " + " | ".join(cell(nm, m, f" ± {sd:.0f} ({lo:.0f} … {hi:.0f})")
                                            for nm, m, sd, lo, hi in zip(IC_NAMES, r.best.mean, r.best.sd, per.min(0), per.max(0))) + " |")
    d = np.genfromtxt(data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    pct, grf = d["stride_pct"], d["GRF_GRF_y_r_mean"]
    i = int(np.flatnonzero((pct > 30) & (grf < 0.05))[0])
    to = float(np.interp(0.05, [grf[i], grf[i - 1]], [pct[i], pct[i - 1]]))
    stride_s = 1.214
    hip, knee = np.rad2deg(d["angle_hip_flexion_r_mean"]), -np.rad2deg(d["angle_knee_angle_r_mean"])

    def at(x, p):
        return float(np.interp(p % 100, pct, x, period=100))

    def rate(x, p):
        return (at(x, p + 0.5) - at(x, p - 0.5)) / (0.01 * stride_s)

    vals = [at(hip, to + 50), at(hip, to), at(knee, to), rate(hip, to + 50), rate(hip, to), rate(knee, to)]
    rows.append("| Dorschky P01 mocap (stride mean) | " + " | ".join(cell(nm, v) for nm, v in zip(IC_NAMES, vals)) + " |")
    return "\n".join(rows)


def force_plate_section(data: Path) -> str:
    """Keypoint (Zeni) events from the BMC 150 Hz marker walk against its force plates."""
    from fusion.keypoint_events import KeypointEventDetector
    from fusion.pressure import match_events
    from ingest.open import open_recording

    rec = open_recording(data / "bmc_demotu" / "walk1.trc")
    kp_ev = KeypointEventDetector().detect(rec.keypoints).events_
    f = np.genfromtxt(data / "bmc_demotu" / "walk1.forces", skip_header=4, names=True)
    tf = (f["Sample"] - 1) / 450.0
    track = rec.keypoints
    ref = {("left", "heel_strike"): [], ("left", "toe_off"): [], ("right", "heel_strike"): [], ("right", "toe_off"): []}
    for p in range(1, 8):
        on = f[f"FY{p}"] > 20.0  # N
        idx = np.flatnonzero(np.diff(on.astype(int)))
        if not on.any():
            continue
        i0 = int(np.flatnonzero(on)[0])
        cop_x = float(np.median(f[f"X{p}"][on])) / 1000.0
        # the foot on the plate: the heel marker nearest the centre of pressure at mid-contact
        k = int(np.argmin(np.abs(track.time_s - tf[i0])))
        side = min(("left", "right"), key=lambda s: abs(track.point(f"{s}_heel")[k, 0] - cop_x))
        for i in idx:
            name = "heel_strike" if on[i + 1] else "toe_off"
            ref[(side, name)].append(float(tf[i] + 0.5 / 450))
    rows = ["### Keypoint events against force plates (BMC `walk1`, real 150 Hz marker walk, 450 Hz plates)", "",
            "Markers read by ingest (GTR/knee/ankle/heel/MT markers as keypoints), `KeypointEventDetector` (Zeni: "
            "heel most forward / toe most backward relative to the hips). Reference: plate vertical force crossing "
            "20 N, the foot assigned by the nearest heel marker. One walk: only the plate contacts inside the "
            "2.4 s recording.", "", "| event | n | errors ms (keypoints − plate) |", "|---|---|---|"]
    for name in ("heel_strike", "toe_off"):
        errs = []
        for side in ("left", "right"):
            det = np.array([e.t_s for e in kp_ev if e.side == side and e.name == name])
            e, _, _ = match_events(det, np.array(ref[(side, name)]), 0.15)
            errs += list(1000 * e)
        rows.append(f"| {name.replace('_', ' ')} | {len(errs)} | {', '.join(f'{x:+.0f}' for x in errs)} |")
    return "\n".join(rows)


def synthetic_section() -> str:
    from fusion.events import GyroEventDetector
    from fusion.initial_conditions import Prior
    from ingest.synthetic import synthesize_walk

    p0 = Prior()
    priors = {"Winter prior": p0,
              "prior shifted +1 SD": Prior(mean=tuple(np.array(p0.mean) + np.array(p0.sd)), sd=p0.sd)}
    z = {k: [] for k in priors}
    sds = {k: [] for k in priors}
    angle_err, shank_z = [], []
    for seed in range(20):
        w = synthesize_walk(n_strides=20, rate_hz=100.0, seed=100 + seed)
        kins = {s: ShankKalman().fit(w.recording.imu(s)).result_ for s in ("left", "right")}
        for s in kins:
            angle_err.append(kins[s].angle_deg - w.truth_shank_angle_deg[s])
        to = GyroEventDetector().detect(w.recording.imu("right")).events_.toe_offs
        tt = np.array([ic["t_s"] for ic in w.truth_initial_conditions])
        X = w.truth_initial_conditions_array
        for label, prior in priors.items():
            est = ToeOffEstimator(prior=prior).estimate(to, right=kins["right"], left=kins["left"])
            for e in est.per_stride_:
                j = int(np.argmin(np.abs(tt - e.t_s)))
                if abs(tt[j] - e.t_s) < 0.15:
                    z[label].append((e.mean - X[j]) / e.sd)
                    sds[label].append(e.sd)
                    if label == "Winter prior":
                        h = np.array([0, 1, -1, 0, 0, 0.0])
                        shank_z.append(h @ (e.mean - X[j]) / np.sqrt(h @ e.covariance @ h))
    err = np.concatenate(angle_err)
    n = len(z["Winter prior"])
    rows = ["### Initial conditions on synthetic walks with known truth (`ingest.synthetic`, 20 walks × 20 strides, 100 Hz)", "",
            f"Shank-angle RMSE of the smoothed Kalman filter over all samples: {np.sqrt(np.mean(err ** 2)):.2f}°. "
            f"Per-stride toe-off estimates from both shanks: {n} strides. Coverage = share of strides whose truth lies "
            f"within ±1.96 reported SD (nominal 95 %); RMS z = RMS of error/SD (1 = SDs exactly right, < 1 = conservative). "
            f"The measured right-shank angle θ21 − θ22 alone: coverage {100 * np.mean(np.abs(np.array(shank_z)) < 1.96):.0f} %, "
            f"RMS z {np.sqrt(np.mean(np.array(shank_z) ** 2)):.2f}.", "",
            "| component | source | " + " | ".join(f"{k}: median SD / coverage / RMS z" for k in priors) + " |",
            "|---|---|" + "---|" * len(priors)]
    src = ("measured", "partial", "partial", "measured", "partial", "partial")
    for i, name in enumerate(IC_NAMES):
        cells = []
        for k in priors:
            zz, ss = np.array(z[k]), np.array(sds[k])
            cells.append(f"{np.median(ss[:, i]):.1f} / {100 * np.mean(np.abs(zz[:, i]) < 1.96):.0f} % / {np.sqrt(np.mean(zz[:, i] ** 2)):.2f}")
        rows.append(f"| {name} | {src[i]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.environ.get("PPCLMP_SHARED_DATA", str(REPO.parent / "shared" / "data")))
    args = ap.parse_args(argv)
    data = Path(args.data)
    print(f"<!-- generated by: python3 benchmarks/fusion_validation.py  (gyro params: {GyroEventParams().to_json()}) -->\n")
    for section in (marpino_section(data), toe_off_feature_section(data), toe_off_decomposition_section(data), honest_section(data), dorschky_section(data), opencap_section(data), force_plate_section(data),
                    synthetic_section(), marpino_ic_section(data), thigh_section(data), real_ranges_section(data)):
        print(section + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
