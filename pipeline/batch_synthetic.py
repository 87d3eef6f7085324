"""A synthetic cohort for `ppclmp batch` (tests, benchmarks/batch.py, trying the command out):
``python -m pipeline.batch_synthetic DIR --patients 50`` writes DIR/pNNN.mcap (synthetic
two-shank IMU walks, `ingest.synthetic.synthesize_walk`, marked synthetic in their metadata) and
DIR/manifest.csv. Subjects, walking speeds and seeds vary per patient; same arguments, same files.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def write_walk(path: Path, *, seed: int, n_strides: int = 6, rate_hz: float = 100.0, speed_m_s: float = 1.2,
               stature_m: float = 1.7, mass_kg: float = 70.0, sex: str = "male", standing_only: bool = False) -> Path:
    """One synthetic walk as an MCAP; `standing_only`: the same sensors, but the person never walks."""
    from ingest.mcap_write import write_imu_mcap
    from ingest.synthetic import synthesize_walk

    walk = synthesize_walk(n_strides=n_strides, rate_hz=rate_hz, seed=seed, speed_m_s=speed_m_s, stature_m=stature_m,
                           mass_kg=mass_kg, sex=sex)
    rec = walk.recording
    if standing_only:  # quiet standing: gyro noise and bias only, gravity along the shank
        rng = np.random.default_rng(seed)
        for imu in rec.imus:
            n = imu.n_samples
            imu.gyro_rad_s = 0.01 * rng.standard_normal((n, 3)) + 0.02
            acc = np.zeros((n, 3))
            acc[:, imu.long_axis] = 9.80665
            imu.acc_m_s2 = acc + 0.05 * rng.standard_normal((n, 3))
    md = {"provenance": {"label": "synthetic", "generator": "python -m pipeline.batch_synthetic",
                         "parameters": json.dumps({**walk.parameters, "standing_only": standing_only})}}
    write_imu_mcap(path, rec, encoding="ros2", metadata=md)
    return path


def cohort(folder: str | Path, n: int = 50, *, seed: int = 0, n_strides: int = 6) -> Path:
    """`n` synthetic patients in `folder` and their manifest (subject in the manifest); → manifest path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    lines = ["patient_id,recording,sex,stature_m,mass_kg,notes"]
    for k in range(n):
        sex = "female" if k % 2 else "male"
        stature = float(np.round(rng.uniform(1.55, 1.70) if sex == "female" else rng.uniform(1.65, 1.90), 2))
        mass = float(np.round(22.0 * stature ** 2 * rng.uniform(0.85, 1.2), 1))
        speed = float(np.round(rng.uniform(1.0, 1.45), 2))
        name = f"p{k + 1:03d}"
        write_walk(folder / f"{name}.mcap", seed=seed * 1000 + k, n_strides=n_strides, speed_m_s=speed, stature_m=stature,
                   mass_kg=mass, sex=sex)
        lines.append(f"{name},{name}.mcap,{sex},{stature},{mass},synthetic walk at {speed} m/s")
    manifest = folder / "manifest.csv"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipeline.batch_synthetic", description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--patients", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--strides", type=int, default=6)
    a = ap.parse_args(argv)
    print(cohort(a.folder, a.patients, seed=a.seed, n_strides=a.strides))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
