"""Regenerate ``sample_data/``: ``python -m ingest.make_sample_data [--out sample_data] [--shared ../shared/data]``.

Synthetic files are made by `ingest.synthetic.synthesize_walk` with fixed seeds (byte-identical
MCAP content on every run, except the writer's library string if mcap changes). Real files are
converted from ../shared/data only where the source's licence allows redistribution (OpenCap:
Apache-2.0). The Marpino data set has no licence and is therefore *not* redistributed. Dorschky /
BioMAC (Apache-2.0) is a stride-averaged recording: `dorschky_walk` repeats its measured mean stride
(shank and thigh IMUs of both sides) as a steady walk, ``dorschky_p01_walk.mcap``.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from .keypoints import read_trc_raw, write_trc
from .mcap_write import DEFAULT_START_NS, write_imu_mcap
from .synthetic import synthesize_walk
from .table import write_imu_csv

REPO = Path(__file__).resolve().parents[1]
LEG_MARKERS = ["RHip", "RKnee", "RAnkle", "RHeel", "RBigToe", "LHip", "LKnee", "LAnkle", "LHeel", "LBigToe", "midHip"]
IK_COLUMNS = ["time", "hip_flexion_r", "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l"]

SYNTHETIC = {
    # file stem: (encoding, synthesize_walk kwargs, writer kwargs)
    "synthetic_walk_ros2": ("ros2", dict(n_strides=12, rate_hz=200.0, seed=0), {}),
    "synthetic_walk_json": ("json", dict(n_strides=6, rate_hz=100.0, seed=1, speed_m_s=1.1, stature_m=1.62, mass_kg=58.0, sex="female"),
                            dict(gyro_units="deg/s", acc_units="g")),
    "synthetic_walk_protobuf": ("protobuf", dict(n_strides=6, rate_hz=100.0, seed=2, speed_m_s=1.5), {}),
    "synthetic_walk_imu": ("csv", dict(n_strides=4, rate_hz=100.0, seed=3), {}),
}


def _time_origin(enc: str) -> dict:
    """How the truth's times map onto the recording's clock (MCAP: log time / 1e9 from 1.7e9 s)."""
    start = 0 if enc == "csv" else DEFAULT_START_NS
    return {"t_s": "seconds from the synthetic walk's start", "recording_start_ns": start,
            "recording_t_s": "truth t_s + recording_start_ns / 1e9" + (" (MCAP log time / 1e9)" if start else " (the table's time_s)")}


def _truth_files(out: Path, stem: str, walk, kwargs, enc: str = "ros2") -> None:
    truth = {
        "label": "synthetic",
        "generator": "ingest.synthetic.synthesize_walk",
        "time_origin": _time_origin(enc),
        "parameters": walk.parameters,
        "walking_interval_s": list(walk.walking_interval_s),
        "events": walk.truth_events,
        "initial_conditions": [{"t_s": ic["t_s"], "x": [float(v) for v in ic["x"]]} for ic in walk.truth_initial_conditions],
        "initial_conditions_order": ["theta11_deg", "theta21_deg", "theta22_deg", "theta11_dot_deg_s", "theta21_dot_deg_s", "theta22_dot_deg_s"],
        "gyro_bias_rad_s": {k: [float(x) for x in v] for k, v in walk.truth_gyro_bias_rad_s.items()},
        "misalignment_deg": walk.truth_misalignment_deg,
    }
    (out / f"{stem}.truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    cols = np.column_stack([walk.truth_time_s, walk.truth_theta_deg, walk.truth_shank_angle_deg["left"], walk.truth_shank_angle_deg["right"]])
    header = "time_s,theta11_deg,theta12_deg,theta13_deg,theta21_deg,theta22_deg,theta23_deg,left_shank_angle_deg,right_shank_angle_deg"
    np.savetxt(out / f"{stem}.truth.csv", cols, delimiter=",", header=header, comments="", fmt="%.6f")


DORSCHKY_SEGMENTS = {("right", "shank"): "tibia_r", ("left", "shank"): "tibia_l",
                     ("right", "thigh"): "femur_r", ("left", "thigh"): "femur_l"}


def dorschky_walk(csv_path, n_strides: int = 12, rate_hz: float = 100.0, stride_s: float = 1.214,
                  gyro_noise_rad_s: float = 0.005, seed: int = 4):
    """A steady walk of Dorschky et al.'s participant P01 (male, 1.73 m, 73 kg): the measured
    stride-mean IMU signals (100 samples per stride from right heel strike, segment frames: x
    anterior, y proximal, z medio-lateral, z-rotation forward) of both shanks and thighs, as a
    periodic cubic spline repeated ``n_strides`` times at ``rate_hz``, plus white gyro noise (the
    stride mean has averaged the sensor noise out). Returns a `Recording`; stride k starts at right
    heel strike, t = k·stride_s."""
    from scipy.interpolate import CubicSpline

    from .records import ImuRecording, Recording, SubjectInfo

    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    rng = np.random.default_rng(seed)
    u = np.arange(101) / 100.0
    t = np.arange(int(round(n_strides * stride_s * rate_hz))) / rate_hz
    phase = (t / stride_s) % 1.0
    imus = []
    for (side, segment), seg in DORSCHKY_SEGMENTS.items():
        cols = {}
        for kind in ("gyro", "acc"):
            v = np.stack([data[f"{seg}_{kind}_{ax}_mean"] for ax in "xyz"], axis=1)
            v = np.vstack([v, v[:1]])  # close the period: sample 101 is the next right heel strike
            cols[kind] = CubicSpline(u, v, bc_type="periodic")(phase)
        gyro = cols["gyro"] + gyro_noise_rad_s * rng.standard_normal(cols["gyro"].shape)
        imus.append(ImuRecording(topic=f"/imu/{side}_{segment}", side=side, segment=segment, time_s=t, gyro_rad_s=gyro,
                                 acc_m_s2=cols["acc"], ml_axis=2, ml_sign=1.0, long_axis=1, long_sign=1.0,
                                 frame_id=f"{seg}_imu", source="Dorschky et al. 2019, P01 normal walking (stride mean)",
                                 time_source="synthetic", axis_source="declared"))
    return Recording(path=str(csv_path), imus=imus,
                     subject=SubjectInfo(subject_id="P01", sex="male", stature_m=1.73, mass_kg=73.0))


def make(out: Path, shared: Path | None) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, (enc, kw, wkw) in SYNTHETIC.items():
        walk = synthesize_walk(**kw)
        md = {"provenance": {"label": "synthetic", "generator": "python -m ingest.make_sample_data",
                             "parameters": json.dumps(walk.parameters)}}
        if enc == "csv":
            path = out / f"{stem}.csv"
            write_imu_csv(path, walk.recording, metadata={"label": "synthetic", "generator": "python -m ingest.make_sample_data"})
        else:
            path = out / f"{stem}.mcap"
            write_imu_mcap(path, walk.recording, encoding=enc, metadata=md, **wkw)
        _truth_files(out, stem, walk, kw, enc)
        written += [path.name, f"{stem}.truth.json", f"{stem}.truth.csv"]
    if shared is not None and (shared / "opencap_walk" / "walk.trc").is_file():
        header, t, names, xyz = read_trc_raw(str(shared / "opencap_walk" / "walk.trc"))
        sel = [names.index(n) for n in LEG_MARKERS]
        write_trc(out / "opencap_walk_legs.trc", t, LEG_MARKERS, xyz[:, sel, :], units=header.get("Units", "m"))
        lines = (shared / "opencap_walk" / "walk.mot").read_text().splitlines()
        i = next(k for k, ln in enumerate(lines) if ln.strip() == "endheader") + 1
        cols = lines[i].split("\t")
        idx = [cols.index(c) for c in IK_COLUMNS]
        rows = [[ln.split("\t")[j].strip() for j in idx] for ln in lines[i + 1 :] if ln.strip()]
        text = ("time_s,hip_flexion_r_deg,knee_angle_r_deg,ankle_angle_r_deg,hip_flexion_l_deg,knee_angle_l_deg,ankle_angle_l_deg\n"
                + "\n".join(",".join(r) for r in rows) + "\n")
        (out / "opencap_walk_ik_angles.csv").write_text(text)
        written += ["opencap_walk_legs.trc", "opencap_walk_ik_angles.csv"]
    dorschky = None if shared is None else shared / "biomac_imu2d_dorschky" / "P01_normwalking.csv"
    if dorschky is not None and dorschky.is_file():
        rec = dorschky_walk(dorschky)
        md = {"provenance": {"label": "real (stride mean, repeated)", "generator": "python -m ingest.make_sample_data",
                             "source": "mad-lab-fau/BioMAC-Sim-Toolbox data/IMU2D/P01_normwalking.mat (Apache-2.0), "
                                       "Dorschky et al. 2019 J Biomech 95:109278",
                             "stride_s": "1.214", "speed_m_s": "1.292", "stride_start": "right heel strike"}}
        write_imu_mcap(out / "dorschky_p01_walk.mcap", rec, encoding="ros2", metadata=md)
        written.append("dorschky_p01_walk.mcap")
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ingest.make_sample_data", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "sample_data"))
    ap.add_argument("--shared", default=os.environ.get("PPCLMP_SHARED_DATA", str(REPO.parent / "shared" / "data")))
    a = ap.parse_args(argv)
    shared = Path(a.shared) if Path(a.shared).is_dir() else None
    for name in make(Path(a.out), shared):
        print(f"wrote {Path(a.out) / name}")
    if shared is None:
        print(f"note: {a.shared} not found; real (OpenCap) files not regenerated")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
