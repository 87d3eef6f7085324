"""The time contract (issue 11 item 1, DESIGN.md): every time a command prints is seconds of MCAP
log time (log_time / 1e9), whichever time base timed the samples, with the origin stated in the
JSON of `events`, `inspect` and `run`."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ingest import open_recording
from ingest.mcap_io import write_imu_mcap
from ingest.synthetic import synthesize_walk
from pipeline.cli import main

T0_NS = 1_718_000_000_123_456_789  # 2024-06-10T06:13:20.123456789Z: a real Unix time, not a round number
LAG_NS = 250_000_000  # header stamps 250 ms behind log time


@pytest.fixture(scope="module")
def walk():
    return synthesize_walk(n_strides=6, rate_hz=200.0, seed=4)


@pytest.fixture(scope="module")
def logs(walk, tmp_path_factory):
    d = tmp_path_factory.mktemp("clock")
    plain, lagged = d / "plain.mcap", d / "lagged.mcap"
    write_imu_mcap(plain, walk.recording, start_time_ns=T0_NS)
    write_imu_mcap(lagged, walk.recording, start_time_ns=T0_NS, stamp_offset_ns=-LAG_NS)
    return plain, lagged


def _json(capsys, *argv):
    assert main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_samples_are_on_the_log_clock_whatever_times_them(logs):
    plain, lagged = logs
    for path in (plain, lagged):
        for source in ("auto", "header", "log"):
            rec = open_recording(path, time_source=source)
            assert rec.time_origin.source == "mcap_log_time" and rec.time_origin.start_ns == T0_NS
            for imu in rec.imus:  # the first sample is the first message's log time, to well under 1 ms
                assert abs(imu.time_s[0] - T0_NS / 1e9) < 1e-6, (path.name, source)
    lag = open_recording(lagged)  # auto: header stamps, moved onto the log clock by their median lag
    assert lag.imus[0].time_source == "header" and lag.time_origin.header_offset_ns == LAG_NS


def test_event_times_are_log_time_and_ignore_the_header_lag(capsys, logs, walk):
    plain, lagged = logs
    a = _json(capsys, "events", str(plain), "--json")
    b = _json(capsys, "events", str(lagged), "--json")
    for out in (a, b):
        o = out["time_origin"]
        assert o["source"] == "mcap_log_time" and o["start_ns"] == T0_NS and o["start_utc"] == "2024-06-10T06:13:20.123456789Z"
    ta = np.array([e["t_s"] for e in a["events"]])
    tb = np.array([e["t_s"] for e in b["events"]])
    assert ta.size >= 20 and ta.size == tb.size
    np.testing.assert_allclose(tb, ta, atol=1e-3, rtol=0)  # the lag does not move the events
    # and they are the walk's true events on the log clock (the detector's own synthetic offsets < 60 ms)
    for x in walk.truth_events:  # every true event has its detection beside it on the log clock
        det = [e["t_s"] for e in a["events"] if e["side"] == x["side"] and e["name"] == x["name"]]
        assert min(abs(t - (T0_NS / 1e9 + x["t_s"])) for t in det) < 0.06
    # a time source chosen by hand changes nothing either
    from fusion.recording import detect_events

    c = detect_events(open_recording(lagged, time_source="log")).to_dict()
    np.testing.assert_allclose([e["t_s"] for e in c["events"]], tb, atol=1e-3, rtol=0)


def test_inspect_states_the_origin(capsys, logs):
    rep = _json(capsys, "inspect", str(logs[1]), "--json")
    assert rep["time_origin"]["start_ns"] == T0_NS and rep["time_origin"]["header_offset_ns"] == LAG_NS
    assert all(abs(s["start_s"] - T0_NS / 1e9) < 1e-6 for s in rep["sensors"])


def test_log_starting_at_one_second(capsys, walk, tmp_path):
    """Log time starting at 1.0 s: every event 1 s later than on a log starting at 0."""
    p0, p1 = tmp_path / "t0.mcap", tmp_path / "t1.mcap"
    write_imu_mcap(p0, walk.recording, start_time_ns=0)
    write_imu_mcap(p1, walk.recording, start_time_ns=1_000_000_000)
    e0 = np.array([e["t_s"] for e in _json(capsys, "events", str(p0), "--json")["events"]])
    e1 = np.array([e["t_s"] for e in _json(capsys, "events", str(p1), "--json")["events"]])
    np.testing.assert_allclose(e1 - e0, 1.0, atol=1e-6)


def test_csv_table_keeps_its_own_time_column(capsys, tmp_path, walk):
    from ingest.table import write_imu_csv

    p = tmp_path / "w.csv"
    write_imu_csv(p, walk.recording)
    out = _json(capsys, "events", str(p), "--json")
    assert out["time_origin"]["source"] == "table" and out["time_origin"]["start_ns"] == 0
    for x in walk.truth_events:
        det = [e["t_s"] for e in out["events"] if e["side"] == x["side"] and e["name"] == x["name"]]
        assert min(abs(t - x["t_s"]) for t in det) < 0.06

def test_convert_round_trip_keeps_the_clock(capsys, logs, tmp_path):
    out = tmp_path / "again.mcap"
    assert main(["convert", str(logs[1]), str(out)]) == 0
    capsys.readouterr()
    a, b = open_recording(logs[1]), open_recording(out)
    assert b.time_origin.start_ns == a.time_origin.start_ns == T0_NS
    for x, y in zip(a.imus, b.imus):
        np.testing.assert_allclose(y.time_s, x.time_s, atol=1e-6, rtol=0)
