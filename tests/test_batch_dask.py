"""`ppclmp batch --scheduler` on a real Dask LocalCluster on 127.0.0.1 (worker processes, no
dashboard): the same outputs as the local run, a bad patient reported, nothing mocked."""
from __future__ import annotations

import csv
import json
import os
import urllib.error
import urllib.request

import pytest

from pipeline.batch_synthetic import cohort
from pipeline.cli import main

pytestmark = pytest.mark.slow  # a Dask cluster, worker processes and a fit

distributed = pytest.importorskip("distributed", reason="the [cluster] extra (dask, distributed) is not installed: pip install -e '.[cluster]'")
# as tests/test_sweep_dask.py: no dashboard, and the scheduler's HTTP server on a free port
NO_DASHBOARD = {"dashboard_address": "127.0.0.1:0", "scheduler_kwargs": {"dashboard": False}}


def _rows(out):
    with open(out / "summary.csv", newline="") as fh:
        return {r["patient_id"]: r for r in csv.DictReader(fh)}


def test_batch_on_a_local_cluster_matches_the_local_run(tmp_path, capsys):
    m = cohort(tmp_path / "in", 1, seed=11)
    with open(m, "a") as fh:
        fh.write("gone,gone.mcap,male,1.7,70,\n")
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  **NO_DASHBOARD) as cluster:
        port = cluster.scheduler.http_server.port
        with pytest.raises(urllib.error.HTTPError) as exc:  # the scheduler serves no dashboard …
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
        assert exc.value.code == 404
        assert urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10).status == 200  # … on its own server
        rc = main(["batch", str(m), "--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address, "--quiet", "--json"])
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    assert rc == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode"] == "dask" and summary["ok"] == 1 and summary["failed"] == 1
    rows = _rows(tmp_path / "dask")
    assert rows["p001"]["status"] == "ok" and "gone.mcap" in rows["gone"]["reason"]
    st = json.loads((tmp_path / "dask" / "patients" / "p001" / "status.json").read_text())
    assert not st["worker"].endswith(f":{os.getpid()}")  # it ran in a worker process
    assert main(["batch", str(m), "--out", str(tmp_path / "local"), "--jobs", "1", "--quiet"]) == 1
    a, b = (json.loads((tmp_path / d / "patients" / "p001" / "run.json").read_text()) for d in ("dask", "local"))
    for d in (a, b):
        d["batch"].pop("generated_utc")
        d["fit"].pop("seconds")
    assert a == b  # the same numbers, the same input path (the worker read a shipped copy)
    assert rows["p001"] == {**_rows(tmp_path / "local")["p001"], "seconds": rows["p001"]["seconds"]}
