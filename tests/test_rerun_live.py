"""Rerun's live modes and the model-only views (issue 13): `--rerun-serve` listens on 127.0.0.1 only
(the process tree's listening sockets read from /proc), `--rerun-connect` streams what `--rerun`
saves, `--rerun-spawn` starts the viewer bound to 127.0.0.1, `simulate/periodic --rerun` hold the
cycle they print. Nothing here leaves the machine: every server is on 127.0.0.1, analytics are off."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
LINUX = sys.platform.startswith("linux") and Path("/proc/net/tcp").exists()


@pytest.fixture(scope="module", autouse=True)
def _offline(offline_rerun):  # tests/conftest.py: analytics off, private config
    return offline_rerun


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def descendants(pid: int) -> list[int]:
    """`pid` and every process below it (from /proc/*/stat)."""
    parent = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += [c for c, pp in parent.items() if pp == p]
    return out


def listening(pids) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state held by `pids` (IPv4 and IPv6)."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                try:
                    link = os.readlink(fd)
                except OSError:
                    continue
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            continue
    out = []
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] != "0A" or f[9] not in inodes:
                continue
            addr_hex, port_hex = f[1].split(":")
            raw = bytes.fromhex(addr_hex)
            if v6:
                addr = socket.inet_ntop(socket.AF_INET6, b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))
            else:
                addr = socket.inet_ntop(socket.AF_INET, raw[::-1])
            out.append((addr, int(port_hex, 16)))
    return out


def _env():
    return {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.mark.skipif(not LINUX, reason="reads the listening sockets from /proc/net/tcp (Linux)")
def test_serve_listens_on_127_0_0_1_only():
    grpc, web = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "simulate", "--quiet", "-o", os.devnull, "--force",
                             "--rerun-serve", "--rerun-port", str(grpc), "--rerun-web-port", str(web)],
                            cwd=REPO, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        line, t_end = "", time.monotonic() + 120
        while "Rerun web viewer at" not in line and time.monotonic() < t_end and proc.poll() is None:
            line = proc.stderr.readline()
        assert "Rerun web viewer at" in line, (line, proc.poll())
        url = line.split(" at ", 1)[1].split(" ", 1)[0]
        assert url == f"http://127.0.0.1:{web}/?url=rerun+http://127.0.0.1:{grpc}/proxy"
        tree = descendants(proc.pid)
        socks = listening(tree)
        ports = {p for _a, p in socks}
        assert {grpc, web} <= ports, socks
        assert socks and all(a == "127.0.0.1" for a, _p in socks), socks  # nothing on 0.0.0.0, ::, or another interface
        # it answers on 127.0.0.1: the web viewer's page and the gRPC port
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read(4096).lower()
        with socket.create_connection(("127.0.0.1", grpc), timeout=5):
            pass
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait()
    assert rc == 0
    time.sleep(0.5)
    assert not [p for p in tree[1:] if Path(f"/proc/{p}").exists() and "Z" not in Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]]


def _save_server(tmp_path: Path, port: int, name: str):
    from pipeline.rerun_sink import viewer_executable, wait_for_port

    out = tmp_path / name
    proc = subprocess.Popen([viewer_executable(), "--bind", "127.0.0.1", "--port", str(port), "--save", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_port(port, proc)
    return proc, out


def _stop(proc):
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _read(path):
    from pipeline.rerun_read import read_rrd

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a streamed .rrd has no footer: read by a whole-file scan
        return read_rrd(path)


def test_connect_streams_what_save_writes(tmp_path, capsys):
    from pipeline.cli import main

    port = free_port()
    server, streamed = _save_server(tmp_path, port, "streamed.rrd")
    try:
        assert main(["simulate", "--quiet", "--rerun-connect", f"rerun+http://127.0.0.1:{port}/proxy", "--rerun", str(tmp_path / "saved.rrd")]) == 0
        time.sleep(1.0)
    finally:
        _stop(server)
    capsys.readouterr()
    a, b = _read(tmp_path / "saved.rrd"), _read(streamed)
    assert set(a) == set(b) and "/model/knee/right" in a
    for p in ("/model/knee/right", "/model/right_shank/rate"):
        ta, va = a[p].scalars("cycle_time")
        tb, vb = b[p].scalars("cycle_time")
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(va, vb)


@pytest.mark.skipif(not LINUX, reason="reads the listening sockets from /proc/net/tcp (Linux)")
def test_spawn_starts_the_viewer_bound_to_127_0_0_1(tmp_path, monkeypatch, capsys):
    """--rerun-spawn with the viewer replaced by the same executable saving what it receives (no
    display here): it is started bound to 127.0.0.1 on --rerun-port and gets the cycle."""
    from pipeline.cli import main
    from pipeline.rerun_sink import viewer_executable

    out, pidfile = tmp_path / "spawned.rrd", tmp_path / "viewer.pid"
    wrapper = tmp_path / "viewer.sh"
    wrapper.write_text(f"#!/bin/sh\necho $$ > '{pidfile}'\nexec '{viewer_executable()}' --save '{out}' \"$@\"\n")
    wrapper.chmod(0o755)
    monkeypatch.setenv("PPCLMP_RERUN_EXECUTABLE", str(wrapper))
    port = free_port()
    assert main(["simulate", "--quiet", "--rerun-spawn", "--rerun-port", str(port)]) == 0
    capsys.readouterr()
    pid = int(pidfile.read_text())
    try:
        socks = listening([pid])
        assert socks == [("127.0.0.1", port)], socks
        time.sleep(1.0)
    finally:
        os.kill(pid, signal.SIGTERM)
        for _ in range(100):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
    assert "/model/knee/right" in _read(out)


def test_bad_live_options_are_one_line_exit_2(capsys):
    from pipeline.cli import main

    for argv, word in ((["--rerun-connect", "http://127.0.0.1:9876"], "--rerun-connect"),
                       (["--rerun-serve", "--rerun-port", "0"], "--rerun-port"),
                       (["--rerun-serve", "--rerun-port", "9999", "--rerun-web-port", "9999"], "--rerun-web-port"),
                       (["--rerun-connect", f"rerun+http://127.0.0.1:{free_port()}/proxy"], "no Rerun viewer listening")):
        assert main(["simulate", "--quiet", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0], err


def test_simulate_rerun_holds_the_cycle_it_prints(tmp_path, capsys):
    from model import WALKING_IC, Subject, simulate_cycle
    from model.kinematics import leg_points
    from model.params import WALKING_KNEE_IC_DEG
    from pipeline.cli import main

    out = tmp_path / "cycle.rrd"
    assert main(["simulate", "--json", "--rerun", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    subject = Subject("male", 1.70, 88.0)
    cyc = simulate_cycle(subject, WALKING_IC)
    rrd = _read(out)
    keep = np.r_[True, np.diff(cyc.t) > 0]
    for side, off in (("left", 0), ("right", 3)):
        for j, name in enumerate(("hip", "knee", "ankle")):
            t, v = rrd[f"/model/{name}/{side}"].scalars("cycle_time")
            np.testing.assert_allclose(t / 1e9, cyc.t[keep], atol=1e-9)
            np.testing.assert_allclose(v, cyc.theta[keep][:, off + j])
    t, v = rrd["/model/right_shank/rate"].scalars("cycle_time")
    np.testing.assert_allclose(v, (cyc.dtheta[:, 3] - cyc.dtheta[:, 4])[keep])
    assert t[-1] / 1e9 == pytest.approx(summary["cycle_time_s"], abs=1e-3)
    _t, logs = rrd["/recording/log"].rows("cycle_time", "TextLog:text")
    assert len(logs) == 1 + len(summary["events"])
    # the stick figure at t0: the right toe on the ground (y = 0), segment lengths kept
    _t, strips = rrd["/figure/model"].rows("cycle_time", "LineStrips2D:strips")
    pts = leg_points(subject.body, cyc.theta[:1], cyc.hip_xy_m[:1])
    right = np.array(strips[0][1])
    assert right[4, 1] == pytest.approx(0.0, abs=1e-5)
    assert right[4, 1] == pytest.approx(-pts["right_toe"][0, 1], abs=1e-5)
    assert np.linalg.norm(right[1] - right[0]) == pytest.approx(subject.body.L1, abs=1e-5)
    assert len(strips) == int(np.floor(cyc.t[-1] / 0.01 + 1e-9)) + 1


@pytest.mark.slow
def test_periodic_rerun(tmp_path, capsys):
    from pipeline.cli import main

    out = tmp_path / "periodic.rrd"
    rc = main(["periodic", "--sex", "male", "--stature-m", "1.7", "--mass-kg", "70", "--quiet", "--json", "--rerun", str(out)])
    summary = json.loads(capsys.readouterr().out)
    assert rc in (0, 1)
    if summary.get("cycle") is None and not out.exists():
        pytest.skip("no cycle to show")
    rrd = _read(out)
    assert {"/model/hip/right", "/figure/model", "/recording/log"} <= set(rrd)
    t, _v = rrd["/model/knee/right"].scalars("cycle_time")
    assert t.size > 100


def test_help_names_every_rerun_option(capsys):
    from pipeline.cli import main

    for cmd in ("run", "simulate", "periodic"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0
        text = capsys.readouterr().out
        for opt in ("--rerun ", "--rerun-spawn", "--rerun-connect", "--rerun-serve", "--rerun-port", "--rerun-web-port"):
            assert opt in text, (cmd, opt)
        assert "127.0.0.1" in text
