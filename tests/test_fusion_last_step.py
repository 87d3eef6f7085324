"""The last heel strike into standing (issue 11 item 5): when no shank reversal follows the last
swing, the heel strike is where the swing's forward rotation settles into standing."""
from __future__ import annotations

import numpy as np
import pytest

from fusion.events import GyroEventDetector, GyroEventParams


def gyro_walk(last_reversal: bool, seed: int = 0):
    """Five strides of 1.1 s: toe-off dip, mid-swing peak 300 deg/s, heel-strike reversal −60 deg/s
    0.15 s after the peak; the last swing optionally without its reversal, then 3 s of standing."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 9.0, 0.01)
    g = np.zeros_like(t)
    peaks = 1.0 + 1.1 * np.arange(5)
    for j, c in enumerate(peaks):
        g += 300 * np.exp(-(((t - c) / 0.09) ** 2)) - 120 * np.exp(-(((t - c + 0.3) / 0.06) ** 2))
        if j < 4 or last_reversal:
            g -= 60 * np.exp(-(((t - c - 0.17) / 0.04) ** 2))
    return t, g + 2.0 * rng.standard_normal(t.size), peaks


def test_fallback_finds_the_last_heel_strike_into_standing():
    t, g, peaks = gyro_walk(last_reversal=False)
    off = GyroEventDetector(GyroEventParams(last_step_fallback=False)).detect_arrays(t, g)
    on = GyroEventDetector().detect_arrays(t, g)
    assert off.heel_strikes.size == 4 and on.heel_strikes.size == 5
    last = on.heel_strikes[-1]
    # where the 300 deg/s swing bump (σ 0.064 s) has decayed to the noise: 0.15–0.35 s after the peak
    assert 0.15 < last - peaks[-1] < 0.35
    assert np.allclose(on.heel_strikes[:4], off.heel_strikes)  # the others untouched
    assert [e.name for e in on.events] == [e.name for e in sorted(on.events, key=lambda e: e.t_s)]


def test_fallback_adds_nothing_where_the_reversal_is_there():
    t, g, _ = gyro_walk(last_reversal=True)
    off = GyroEventDetector(GyroEventParams(last_step_fallback=False)).detect_arrays(t, g).events
    on = GyroEventDetector().detect_arrays(t, g).events
    assert on == off and sum(e.name == "heel_strike" for e in on) == 5


def test_marpino_last_steps(shared_data):
    from ingest.table import read_marpino_csv

    files = sorted((shared_data / "marpino_walking_dataset" / "csv").glob("*.csv"))
    new = {}
    for f in files:
        rec = read_marpino_csv(f)
        for side in ("right", "left"):
            imu = rec.imu(side, "shank")
            a = GyroEventDetector(GyroEventParams(last_step_fallback=False)).detect(imu).events_.events
            b = GyroEventDetector().detect(imu).events_.events
            assert all(e in b for e in a)  # nothing the standard rule found changes
            extra = [e for e in b if e not in a]
            assert all(e.name == "heel_strike" for e in extra)
            if extra:
                new[(f.stem, side)] = (extra, rec)
    # 10 shanks: the standard rule already finds 8 last steps; the fallback adds Young_1's left one and
    # LongDistance_7's right one (its last swing ends in a turn: the foot lands toe first and pivots,
    # the shank keeps turning at 25-40 deg/s) and nothing else
    assert set(new) == {("Young_20180518_1", "left"), ("Additional_LongDistance_7", "right")}
    (ev,), rec = new[("Young_20180518_1", "left")]
    assert ev.valid
    # against the heel insole: the load starts rising (above its swing baseline + 10 %) within 30 ms
    th, heel = rec.channels["left_heel_pressure"]
    w = (th > ev.t_s - 0.3) & (th < ev.t_s + 0.3)
    base = np.median(heel[(th > ev.t_s - 0.3) & (th < ev.t_s - 0.1)])
    onset = th[w][np.argmax(heel[w] > 1.1 * base)]
    assert abs(onset - ev.t_s) < 0.03
    # LongDistance_7 right: toe-first contact (the toe insole rises at 18.56 s, the heel only at 19.15 s):
    # the fallback's heel strike is within 50 ms of the toe's rising edge at 20 % of its range; flagged turning
    (ev,), rec = new[("Additional_LongDistance_7", "right")]
    assert not ev.valid and "turning" in ev.reason
    tt, toe = rec.channels["right_toe_pressure"]
    w = (tt > ev.t_s - 0.3) & (tt < ev.t_s + 0.3)
    lo, hi = np.percentile(toe, [5, 95])
    rise = tt[w][np.argmax(toe[w] > lo + 0.2 * (hi - lo))]
    assert abs(rise - ev.t_s) < 0.05
