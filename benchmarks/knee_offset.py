"""The functional knee offset (fusion.knee_offset) checked on real recordings: docs/validation.md
"Functional knee offset".

1. Marpino (standing in every walk, so both calibrations exist): per side, the offset the population
   value asks for on the *uncalibrated* kinematics (`neutral_from_standing=False`) against the one the
   standing calibration applies; the per-sensor standing mounting offsets (the prior's SDs).
2. Dorschky P01 (sample_data/dorschky_p01_walk.mcap; stride k starts at right heel strike k·1.214 s):
   the IMU knee (thigh − shank Kalman angles) against the mocap knee before/after, θ22 at toe-off;
   the thigh and shank against the mocap segment angles anchored on the pelvis IMU's gravity.
3. Standing-calibrated recordings: the Marpino initial conditions equal the uncalibrated path's
   bit for bit; the sha256 of benchmarks/fusion_validation.py's output (compare across commits).

    PYTHONPATH=$PWD python benchmarks/knee_offset.py [--data ../shared/data] [--skip-validation-hash]
"""
from __future__ import annotations

import argparse
import hashlib
import io
import os
import sys
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fusion.events import GyroEventDetector  # noqa: E402
from fusion.knee_offset import KneeOffsetParams, calibrate_recording_knees, functional_knee_offset, terminal_extensions  # noqa: E402
from fusion.shank_kf import ShankKalman, ShankKalmanParams  # noqa: E402

DORSCHKY_STRIDE_S = 1.214
STRAIGHT = ("Young_20180518_1", "Young_20180713_2", "Elderly_20180417_10", "Elderly_20180605_2")


def marpino_section(data: Path) -> str:
    from ingest.table import read_marpino_csv

    raw = ShankKalmanParams(neutral_from_standing=False)
    rows = ["### Functional vs standing knee offset (Marpino, per side)", "",
            "Offsets are what is added to the knee (thigh − shank). *standing*: the standing calibration's "
            "(median terminal-swing extension calibrated minus uncalibrated); *y*: the population measurement "
            "alone (Winter 0.54° − the uncalibrated extension); *c*: the posterior the pipeline applies "
            "(prior thigh 4.7°, shank 7.0°).", "",
            "| walk | side | mount thigh / shank ° | extension uncal. / std-cal. ° | standing ° | y ° | c ± sd ° | y − standing | c − standing |",
            "|---|---|---|---|---|---|---|---|---|"]
    dy, dc, stand, mt, ms, ext_cal = [], [], [], [], [], []
    for name in STRAIGHT:
        rec = read_marpino_csv(data / "marpino_walking_dataset" / "csv" / f"{name}.csv")
        for side in ("right", "left"):
            si, ti = rec.imu(side, "shank"), rec.imu(side, "thigh")
            hs = GyroEventDetector().detect(si).events_.heel_strikes
            rt, rs = ShankKalman(raw).fit(ti, keep_filtered=False).result_, ShankKalman(raw).fit(si, keep_filtered=False).result_
            ct, cs = ShankKalman().fit(ti, keep_filtered=False).result_, ShankKalman().fit(si, keep_filtered=False).result_
            e_cal = float(np.median(terminal_extensions(ct, cs, hs)))
            c_stand = e_cal - float(np.median(terminal_extensions(rt, rs, hs)))
            o = functional_knee_offset(side, rt, rs, hs)
            dy.append(o.measurement_deg - c_stand)
            dc.append(o.offset_deg - c_stand)
            stand.append(c_stand)
            mt.append(ct.mounting_offset_deg)
            ms.append(cs.mounting_offset_deg)
            ext_cal.append(e_cal)
            rows.append(f"| {name} | {side} | {ct.mounting_offset_deg:+.1f} / {cs.mounting_offset_deg:+.1f} | "
                        f"{o.measured_extension_deg:+.1f} / {e_cal:+.1f} | {c_stand:+.1f} | {o.measurement_deg:+.1f} | "
                        f"{o.offset_deg:+.1f} ± {o.sd_deg:.1f} | {dy[-1]:+.1f} | {dc[-1]:+.1f} |")

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))
    dy, dc, stand = np.array(dy), np.array(dc), np.array(stand)
    rows += ["", f"Over the {dy.size} sides: y − standing mean {dy.mean():+.1f}°, SD {dy.std(ddof=1):.1f}°, RMS {rms(dy):.1f}° "
             f"(the assumption's SD: 3.28° Winter + stride scatter); c − standing mean {dc.mean():+.1f}°, RMS {rms(dc):.1f}°, "
             f"max |·| {np.abs(dc).max():.1f}°; no correction (0 − standing) RMS {rms(stand):.1f}°, max |·| {np.abs(stand).max():.1f}°. "
             f"The standing-calibrated terminal-swing extension itself: mean {np.mean(ext_cal):+.1f}°, SD {np.std(ext_cal, ddof=1):.1f}° "
             f"(Winter 0.54 ± 3.28°).",
             f"Prior SDs: RMS of the standing mounting offsets, thighs {rms(mt):.1f}° (mean {np.mean(mt):+.1f}), "
             f"shanks {rms(ms):.1f}° (mean {np.mean(ms):+.1f}); `KneeOffsetParams` uses 4.7° and 7.0°."]
    return "\n".join(rows)


def _stride_mean(kin, t0s, pct):
    return np.mean([np.interp(t0 + pct / 100.0 * DORSCHKY_STRIDE_S, kin.time_s, kin.angle_deg) for t0 in t0s], axis=0)


def _pelvis_abs_deg(d) -> np.ndarray:
    """The pelvis IMU's inclination over the stride mean: integrated gyro, its constant from the
    stride-mean specific force being vertical (the same principle as `stride_gravity_updates`)."""
    dt = DORSCHKY_STRIDE_S / d.size
    w = d["pelvis_gyro_z_mean"]
    r = w - w.mean()
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * dt)])
    ax, ay = d["pelvis_acc_x_mean"], d["pelvis_acc_y_mean"]
    fx, fy = np.cos(psi) * ax - np.sin(psi) * ay, np.sin(psi) * ax + np.cos(psi) * ay
    return np.rad2deg(np.arctan2(fx.mean(), fy.mean()) + psi)


def dorschky_section(data: Path) -> str:
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.recording import detect_events, measured_toe_offs, segment_kinematics
    from ingest.open import open_recording

    d = np.genfromtxt(data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    pct = d["stride_pct"]
    knee_m = -np.rad2deg(d["angle_knee_angle_r_mean"])
    thigh_m = _pelvis_abs_deg(d) + np.rad2deg(d["angle_hip_flexion_r_mean"])
    shank_m = thigh_m - knee_m
    rec = open_recording(str(REPO / "sample_data" / "dorschky_p01_walk.mcap"), recover=True)
    ev = detect_events(rec)
    raw = segment_kinematics(rec)
    to = measured_toe_offs(rec, ev, raw)
    cal, offs = calibrate_recording_knees(rec, raw)
    t0 = max(k.time_s[0] for k in raw.values())  # the recording's first sample: right heel strike (log time, s)
    n = int((min(k.time_s[-1] for k in raw.values()) - t0) / DORSCHKY_STRIDE_S)
    starts = t0 + np.arange(1, n - 1) * DORSCHKY_STRIDE_S  # whole strides, the first and last left out
    i_to = int(np.argmin(np.abs(pct - 100.0 * np.median(np.mod(to - t0, DORSCHKY_STRIDE_S)) / DORSCHKY_STRIDE_S)))
    rows = ["### Dorschky P01: the IMU knee against the mocap knee, before/after the functional offset", "",
            "Offsets: " + "; ".join(o.summary_line() for o in offs.values()) + ".", "",
            f"Stride means over {starts.size} strides (stride k from right heel strike k·1.214 s). θ22 etc.: "
            "`ToeOffEstimator` at the detected right toe-offs. Mocap at the detected toe-off (stride "
            f"{pct[i_to]:.0f} %): knee {knee_m[i_to]:.1f}°.", "",
            "| | knee RMSE ° | knee mean error ° | knee r | knee min (mocap "
            f"{knee_m.min():.1f}) ° | θ22 at toe-off | θ21 | θ11 | thigh − mocap thigh ° | shank − mocap shank ° |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for label, k in (("before", raw), ("after", cal)):
        th, sh = _stride_mean(k["right_thigh"], starts, pct), _stride_mean(k["right"], starts, pct)
        knee = th - sh
        e = knee - knee_m
        est = ToeOffEstimator().estimate(to, **k).estimate_
        rows.append(f"| {label} | {np.sqrt(np.mean(e ** 2)):.1f} | {e.mean():+.1f} | {np.corrcoef(knee, knee_m)[0, 1]:.3f} | "
                    f"{knee.min():+.1f} | {est.mean[2]:.1f} ± {est.sd[2]:.1f} (share {est.data_share[2]:.2f}) | "
                    f"{est.mean[1]:.1f} ± {est.sd[1]:.1f} | {est.mean[0]:.1f} ± {est.sd[0]:.1f} | "
                    f"{np.mean(th - thigh_m):+.1f} | {np.mean(sh - shank_m):+.1f} |")
    rows += ["", "Mocap thigh = pelvis inclination (pelvis IMU, stride-mean gravity) + mocap hip flexion; mocap "
             "shank = mocap thigh − mocap knee. The mocap is used here only to check, never by the calibration."]
    return "\n".join(rows)


def unchanged_section(data: Path, validation_hash: bool) -> str:
    from fusion.initial_conditions import ToeOffEstimator
    from fusion.recording import estimate_initial_conditions, segment_kinematics
    from ingest.table import read_marpino_csv

    rows = ["### Standing-calibrated recordings unchanged", "",
            "| Marpino walk | knee offsets (right / left) | estimate equal to the uncalibrated path, bit for bit | sha256 of mean + covariance |",
            "|---|---|---|---|"]
    for f in sorted((data / "marpino_walking_dataset" / "csv").glob("*.csv")):
        rec = read_marpino_csv(f)
        r = estimate_initial_conditions(rec)
        to = GyroEventDetector().detect(rec.imu("right", "shank")).events_.toe_offs
        est = ToeOffEstimator()
        plain = est.estimate(to, **segment_kinematics(rec, at_times=to, window_s=est.reads_within_s())).estimate_
        same = np.array_equal(r.best.mean, plain.mean) and np.array_equal(r.best.covariance, plain.covariance)
        h = hashlib.sha256(r.best.mean.tobytes() + r.best.covariance.tobytes()).hexdigest()[:16]
        srcs = " / ".join(f"{o.source}" + (f" ({o.reason})" if o.source == "none" else "") for o in r.knee_offsets.values())
        rows.append(f"| {f.stem} | {srcs} | {'yes' if same else '**no**'} | `{h}` |")
    if validation_hash:
        sys.path.insert(0, str(REPO / "benchmarks"))
        import fusion_validation

        buf = io.StringIO()
        with redirect_stdout(buf):
            fusion_validation.main(["--data", str(data)])
        rows += ["", f"`benchmarks/fusion_validation.py` output sha256: `{hashlib.sha256(buf.getvalue().encode()).hexdigest()}`"]
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.environ.get("PPCLMP_SHARED_DATA", str(REPO.parent / "shared" / "data")))
    ap.add_argument("--skip-validation-hash", action="store_true")
    args = ap.parse_args(argv)
    data = Path(args.data)
    print(f"<!-- generated by: python3 benchmarks/knee_offset.py  (params: {KneeOffsetParams().to_json()}) -->\n")
    for section in (marpino_section(data), dorschky_section(data), unchanged_section(data, not args.skip_validation_hash)):
        print(section + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
