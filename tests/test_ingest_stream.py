"""`ingest.iter_imu_recordings`: `open_recording` one IMU at a time (issue 12: a 60-minute log
through events and filtering under 150 MB). An MCAP is decoded once per IMU with only that
sensor's samples kept; every IMU, the time base and the recording's metadata must be those of
the whole read, bit for bit, and the previous sensor must be gone when the next one is read."""
from __future__ import annotations

import dataclasses
import gc
import weakref
from pathlib import Path

import numpy as np
import pytest

from fusion.recording import detect_events
from ingest import IngestError, iter_imu_recordings, open_recording, read_mcap

SAMPLES = Path(__file__).resolve().parents[1] / "sample_data"
MCAPS = sorted(SAMPLES.glob("*.mcap"))


def _same_imu(a, b) -> list[str]:
    bad = []
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        same = np.array_equal(x, y, equal_nan=True) if isinstance(x, np.ndarray) else x == y
        if not same:
            bad.append(f.name)
    return bad


@pytest.mark.parametrize("time_source", ["auto", "log"])
@pytest.mark.parametrize("path", MCAPS, ids=lambda p: p.name)
def test_each_imu_is_the_whole_reads_bit_for_bit(path, time_source):
    full = open_recording(path, time_source=time_source)
    parts = list(iter_imu_recordings(path, time_source=time_source))
    assert len(full.imus) >= 2 and len(parts) == len(full.imus)
    for rec, imu in zip(parts, full.imus):
        assert len(rec.imus) == 1
        assert _same_imu(imu, rec.imus[0]) == [], imu.topic
        assert rec.time_origin == full.time_origin and rec.subject == full.subject and rec.damage == full.damage
        own = {k: v for k, v in rec.metadata.items() if not k.startswith("latency_ms.")}
        assert own == {k: v for k, v in full.metadata.items() if not k.startswith("latency_ms.")}
        assert all(full.metadata[k] == v for k, v in rec.metadata.items())  # its own latency line, the same
        assert set(rec.channels) == set(full.channels)


def test_chosen_sensors_and_a_clear_error_for_one_that_is_not_there():
    path = SAMPLES / "dorschky_p01_walk.mcap"
    full = open_recording(path)
    got = [r.imus[0] for r in iter_imu_recordings(path, sensors=[3, 1])]
    assert [g.topic for g in got] == [full.imus[3].topic, full.imus[1].topic]
    assert _same_imu(full.imus[3], got[0]) == []
    assert [i.topic for i in read_mcap(path, sensors=[2]).imus] == [full.imus[2].topic]
    with pytest.raises(IngestError, match=r"sensors=\[4\].*4 IMU"):
        list(iter_imu_recordings(path, sensors=[4]))


def test_the_previous_sensor_is_freed_before_the_next_is_decoded():
    it = iter_imu_recordings(SAMPLES / "synthetic_walk_ros2.mcap")
    rec = next(it)
    gone = weakref.ref(rec.imus[0])
    del rec
    nxt = next(it)
    gc.collect()
    assert gone() is None and nxt.imus[0].n_samples > 0


def test_events_sensor_by_sensor_are_the_whole_recordings():
    path = SAMPLES / "synthetic_walk_ros2.mcap"
    whole = detect_events(open_recording(path))
    events = []
    for rec in iter_imu_recordings(path):
        events += detect_events(rec).events
    events.sort(key=lambda e: e.t_s)
    assert events == whole.events and len(events) > 20


def test_other_formats_are_read_once_and_split():
    path = SAMPLES / "synthetic_walk_imu.csv"
    full = open_recording(path)
    parts = list(iter_imu_recordings(path))
    assert len(parts) == len(full.imus) >= 2
    assert all(_same_imu(i, r.imus[0]) == [] for i, r in zip(full.imus, parts))


def test_a_pass_holds_one_sensor_not_the_recording(tmp_path):
    """tracemalloc: the most a pass of `iter_imu_recordings` allocates (one sensor kept, the previous
    one dropped before the next is decoded; later passes reserved from the first pass's counts) is
    well under what `open_recording` of the same two-shank 10-minute log allocates."""
    import tracemalloc

    from ingest import write_imu_mcap
    from ingest.synthetic import tiled_walk_recording

    path = tmp_path / "walk.mcap"
    write_imu_mcap(path, tiled_walk_recording(10.0, 200.0, path=str(path)))
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        full = open_recording(path)
        whole_peak = tracemalloc.get_traced_memory()[1] - base
        one_sensor = sum(a.nbytes for a in (full.imus[0].time_s, full.imus[0].gyro_rad_s, full.imus[0].acc_m_s2))
        del full
        base = tracemalloc.get_traced_memory()[0]
        peaks = []
        it = iter_imu_recordings(path)
        while True:
            tracemalloc.reset_peak()
            rec = next(it, None)
            if rec is None:
                break
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
            del rec
    finally:
        tracemalloc.stop()
    assert len(peaks) == 2
    assert max(peaks) < 0.7 * whole_peak, (peaks, whole_peak)
    # one sensor's message rows (64 bytes a sample, 8/7 of its arrays) and their conversion; two
    # sensors' rows kept would be ≥ 2.3× one sensor's arrays
    assert max(peaks) < 2.2 * one_sensor, (peaks, one_sensor)
