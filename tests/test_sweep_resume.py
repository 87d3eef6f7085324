"""Chunked sweep: interruption and resume give the identical file, no duplicates, never a corrupt file."""
from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from model.grid import Subjects, ic_grid
from pipeline.sweep import Progress, SweepInputError, run_sweep

IC = ic_grid({"theta11": [15, 20], "theta21": [-15, -20], "theta22": [25, 30], "dtheta11": [-100],
              "dtheta21": [125], "dtheta22": [225]})
SUBJ = Subjects(np.array(["male", "female"], dtype=object), [1.70, 1.60], [88.0, 60.0])


def assert_same_rows(a, b):
    """Same columns and values (NaN equal to NaN), same order."""
    assert a.column_names == b.column_names and a.num_rows == b.num_rows
    for name in a.column_names:
        x, y = a.column(name).to_numpy(), b.column(name).to_numpy()
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x.tolist() == y.tolist(), name


class Stop(Exception):
    pass


def _stop_after(k):
    calls = []

    def hook(chunk):
        calls.append(chunk)
        if len(calls) == k:
            raise Stop
    return hook


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.parquet"
    run_sweep(out, IC, SUBJ, chunk_size=3, workers=1, progress=False, engine="reference")
    return pq.read_table(out)


def test_interrupt_and_resume(tmp_path, reference):
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    with pytest.raises(Stop):
        run_sweep(out, IC, SUBJ, chunk_size=3, workers=1, progress=False, engine="reference", on_chunk_done=_stop_after(2))
    assert not out.exists()  # nothing half-written at the target
    assert sorted(p.name for p in parts.glob("part-*.parquet")) == ["part-000000.parquet", "part-000001.parquet"]
    manifest = json.loads((parts / "manifest.json").read_text())
    assert manifest["n_combinations"] == 16 and manifest["n_chunks"] == 6
    assert not list(parts.glob(".*"))  # no temporary files left behind
    # A damaged part (e.g. a crash of the file system) is recomputed, not trusted.
    damaged = parts / "part-000001.parquet"
    damaged.write_bytes(damaged.read_bytes()[:40])
    done = []
    res = run_sweep(out, IC, SUBJ, chunk_size=3, workers=1, progress=False, engine="reference", on_chunk_done=done.append)
    assert done == [1, 2, 3, 4, 5] and res.chunks_resumed == 1
    table = pq.read_table(out)
    assert_same_rows(table, reference)
    comb = table.column("combination").to_pylist()
    assert comb == list(range(16)) and len(set(comb)) == 16
    assert not parts.exists()


@pytest.mark.slow  # a process pool
def test_pool_matches_in_process_and_stops_on_interrupt(tmp_path, reference):
    import multiprocessing
    out = tmp_path / "p.parquet"
    with pytest.raises(Stop):
        run_sweep(out, IC, SUBJ, chunk_size=3, workers=2, progress=False, engine="reference", on_chunk_done=_stop_after(1))
    assert not multiprocessing.active_children()  # the pool's workers were stopped, not left running
    assert not out.exists() and len(list((tmp_path / "p.parquet.parts").glob("part-*.parquet"))) == 1
    res = run_sweep(out, IC, SUBJ, chunk_size=3, workers=2, progress=False, engine="reference")
    assert res.n_combinations == 16 and res.workers == 2 and res.chunks_resumed == 1
    assert_same_rows(pq.read_table(out), reference)


def test_refuses_to_mix_inputs(tmp_path):
    out = tmp_path / "m.parquet"
    with pytest.raises(Stop):
        run_sweep(out, IC, SUBJ, chunk_size=3, workers=1, progress=False, engine="reference", on_chunk_done=_stop_after(1))
    with pytest.raises(SweepInputError, match="different inputs"):
        run_sweep(out, IC[:4], SUBJ, chunk_size=3, workers=1, progress=False, engine="reference")


def test_progress_bar_only_on_a_terminal():
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True
    s = Tty()
    bar = Progress(10, stream=s)
    bar.update(10)
    bar.close()
    assert "100.0%" in s.getvalue() and "10/10" in s.getvalue()
    plain = io.StringIO()
    bar = Progress(10, stream=plain)
    bar.update(10)
    bar.close()
    assert plain.getvalue() == ""
    quiet = Tty()
    Progress(10, stream=quiet, enabled=False).close()
    assert quiet.getvalue() == ""
