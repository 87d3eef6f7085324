"""The same sweep on a real Dask distributed cluster (a LocalCluster on 127.0.0.1) via --scheduler."""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from model.grid import Subjects, ic_grid
from pipeline.cli import main
from pipeline.sweep import run_sweep
from test_sweep_resume import assert_same_rows

pytestmark = pytest.mark.slow  # a Dask cluster and worker processes

distributed = pytest.importorskip("distributed", reason="the [cluster] extra (dask, distributed) is not installed: pip install -e '.[cluster]'")
# no dashboard and no fixed port: the scheduler's HTTP server (it starts one even without a
# dashboard) on a free port, so a busy 8787 is neither used nor logged
NO_DASHBOARD = {"dashboard_address": "127.0.0.1:0", "scheduler_kwargs": {"dashboard": False}}

GRID = {"theta11": [15, 20, 5], "theta21": -20, "theta22": [25, 30, 5], "dtheta11": -100, "dtheta21": 125,
        "dtheta22": [125, 225, 100]}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(host="127.0.0.1", n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp://", **NO_DASHBOARD) as c:
        yield c


def test_dask_sweep_matches_local(tmp_path, cluster, capsys):
    (tmp_path / "grid.json").write_text(json.dumps(GRID))
    (tmp_path / "s.csv").write_text("sex,stature_m,mass_kg\nF,1.60,60\nM,1.88,125\n")
    args = ["sweep", "--grid", str(tmp_path / "grid.json"), "--subjects", str(tmp_path / "s.csv"), "--chunk-size", "3",
            "--engine", "reference", "--quiet", "--json"]
    assert main([*args, "--out", str(tmp_path / "dask.parquet"), "--scheduler", cluster.scheduler_address]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scheduler"] == cluster.scheduler_address and summary["n_combinations"] == 16
    assert main([*args, "--out", str(tmp_path / "local.parquet"), "--workers", "1"]) == 0
    a = pq.read_table(tmp_path / "dask.parquet")
    b = pq.read_table(tmp_path / "local.parquet")
    assert a.column("combination").to_pylist() == list(range(16))
    assert_same_rows(a, b)


def test_dask_resume_with_client(tmp_path, cluster):
    ic = ic_grid({"theta11": [15, 20], "theta21": [-20], "theta22": [25], "dtheta11": [-100], "dtheta21": [125],
                  "dtheta22": [125, 225]})
    subj = Subjects(np.array(["male"], dtype=object), [1.7], [88.0])
    out = tmp_path / "c.parquet"

    def stop(k):
        raise KeyboardInterrupt

    with distributed.Client(cluster) as client:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(out, ic, subj, chunk_size=1, scheduler=client, progress=False, engine="reference", on_chunk_done=stop)
        assert not out.exists() and len(list((tmp_path / "c.parquet.parts").glob("part-*"))) == 1
        res = run_sweep(out, ic, subj, chunk_size=1, scheduler=client, progress=False, engine="reference")
    assert res.chunks_resumed == 1 and pq.read_table(out).column("combination").to_pylist() == [0, 1, 2, 3]


def test_dask_worker_processes_default_engine(tmp_path):
    """Worker *processes* (inputs and results pickled across, as on a real cluster), default engine."""
    ic = ic_grid({"theta11": [15, 20], "theta21": [-20], "theta22": [25, 30], "dtheta11": [-100], "dtheta21": [125],
                  "dtheta22": [225]})
    subj = Subjects(np.array(["male", "female"], dtype=object), [1.7, 1.6], [88.0, 60.0])
    with distributed.LocalCluster(host="127.0.0.1", n_workers=1, threads_per_worker=1, processes=True,
                                  **NO_DASHBOARD) as c:
        res = run_sweep(tmp_path / "d.parquet", ic, subj, chunk_size=3, scheduler=c.scheduler_address, progress=False)
    local = run_sweep(tmp_path / "l.parquet", ic, subj, chunk_size=3, workers=1, progress=False)
    assert res.engine == local.engine and res.n_combinations == 8
    assert_same_rows(pq.read_table(tmp_path / "d.parquet"), pq.read_table(tmp_path / "l.parquet"))
