"""The evidence behind toe-off's rule (docs/validation.md, "Toe-off candidates on every reference";
benchmarks/fusion_toe_off_candidates.py): its closed-form pieces, and the numbers the decision not to
time toe-off from the knee rate rests on, on the references that set no constant."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "fusion_toe_off_candidates.py"
_spec = importlib.util.spec_from_file_location("fusion_toe_off_candidates", _PATH)
cand = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cand)

STRIDE_S = 1.2


def _curves(knee_amp: float, n: int = 200):
    """Shank rate −200·cos(2π(p − 0.63)) deg/s (its pre-swing minimum at 63 %) and a thigh rate
    that makes the knee rate (thigh − shank) knee_amp·cos(2π(p − 0.63)): its maximum at 63 % too."""
    p = np.arange(n) / n
    c = np.cos(2 * np.pi * (p - 0.63))
    return -200.0 * c, (knee_amp - 200.0) * c


def test_the_refined_knee_maximum_has_no_quantisation_error_at_100_hz():
    """Sampling at 100 Hz puts the maximum sample anywhere within ±5 ms of the true maximum, evenly
    over the 40 sampling phases: RMS 10 ms/√12 = 2.89 ms; the parabola through the maximum removes
    nearly all of it (a cosine is a parabola to 4th order)."""
    shank, thigh = _curves(300.0)
    r = cand.refinement_check(shank, thigh, STRIDE_S)
    assert r["rms_sample"] == pytest.approx(10.0 / np.sqrt(12.0), abs=0.1)
    assert r["max_sample"] <= 5.0 + 1e-6
    assert r["rms_refined"] < 0.3 and r["max_refined"] < 0.5


@pytest.mark.parametrize("knee_amp", [300.0, 400.0])
def test_a_thigh_clock_offset_moves_the_knee_maximum_by_its_closed_form(knee_amp):
    """With the thigh rate (K − 200)·cos φ read δ late and the shank −200·cos φ, the knee rate
    (K − 200)·cos(φ − ε) + 200·cos φ peaks at φ ≈ ε·(K − 200)/K: the maximum moves δ·(K − 200)/K."""
    shank, thigh = _curves(knee_amp)
    for delta in (10.0, -10.0):
        assert cand.clock_offset_shift_ms(shank, thigh, STRIDE_S, delta) == pytest.approx(
            delta * (knee_amp - 200.0) / knee_amp, abs=0.15)


def test_the_foot_push_off_peak_precedes_the_motion_capture_toe_off(shared_data):
    """gaitmap's 57 strides (foot IMUs at 204.8 Hz, toe-offs from motion capture): the |foot gyro|
    maximum sits 20 ms before the toe-off, SD 7 ms (the witness delay docs/validation.md uses)."""
    d = cand.foot_peak_delay_gaitmap(shared_data)
    assert d.size == 57
    assert -25.0 <= float(np.median(d)) <= -15.0
    assert float(np.std(d)) < 10.0


def test_neither_toe_off_rule_is_ahead_on_the_references_that_set_no_constant(shared_data):
    """The decision's inputs (no Marpino): each rule's delay from the Dorschky 20 N plate (the shank
    flank needs none there: `TO_RISE_FRAC` was set on it), then its error on Winter's ensemble,
    Winter's Table A.1 toe-off and the three BMC plate toe-offs. The knee rule is closer on 2 of 5,
    the flank on 3, and their mean |e| differ by less than 5 ms, while each rule's errors spread over
    more than 50 ms across these references."""
    d = np.genfromtxt(shared_data / "biomac_imu2d_dorschky" / "P01_normwalking.csv", delimiter=",", names=True)
    w = np.genfromtxt(shared_data / "winter_normative" / "winter_normal_cadence_2pct.csv", delimiter=",", names=True)
    thr = cand.THRESHOLD_N / (73.0 * 9.81)
    dor = cand.periodic_reference(d["stride_pct"], np.rad2deg(d["tibia_r_gyro_z_mean"]), np.rad2deg(d["femur_r_gyro_z_mean"]),
                                  d["GRF_GRF_y_r_mean"], thr, 1.214)
    assert dor["flank"] == pytest.approx(0.0, abs=1.0)
    tw = 1.1396
    rate = lambda x: np.gradient(np.concatenate([x[-1:], x, x[:1]]), 0.02 * tw)[1:-1]  # noqa: E731
    win = cand.periodic_reference(w["gait_cycle_pct"], rate(w["hip_flexion_deg"] - w["knee_flexion_deg"]), rate(w["hip_flexion_deg"]),
                                  w["grf_y_r_bw_mean"], thr, tw)
    refs = [win, cand.winter_table_a1(shared_data)] + cand.bmc_walk1(shared_data)
    assert len(refs) == 5
    flank = np.array([r["flank"] for r in refs])
    knee = np.array([r["knee_max"] - dor["knee_max"] for r in refs])
    closer = np.abs(knee) < np.abs(flank)
    assert int(closer.sum()) == 2
    assert abs(float(np.mean(np.abs(knee)) - np.mean(np.abs(flank)))) < 5.0
    assert np.ptp(flank) > 50.0 and np.ptp(knee) > 50.0
