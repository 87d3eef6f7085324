"""`ppclmp batch` end to end on a small synthetic cohort: a missing file, a truncated MCAP, a
recording with no walking and a `../` patient id are reported and the others done; re-runs skip
what is complete and current; an interrupted batch leaves no half-written output and resumes; a
saved study regenerates the same numbers."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

from pipeline.batch import run_batch, sha256_file
from pipeline.batch_manifest import load_inputs
from pipeline.batch_synthetic import cohort, write_walk
from pipeline.cli import main

pytestmark = pytest.mark.slow  # the whole run (fit) per patient, a process pool


def _bad_cohort(folder: Path) -> Path:
    m = cohort(folder, 2, seed=3)
    write_walk(folder / "still.mcap", seed=5, standing_only=True)
    data = (folder / "p001.mcap").read_bytes()
    (folder / "trunc.mcap").write_bytes(data[: int(len(data) * 0.6)])
    with open(m, "a") as fh:
        fh.write("p_missing,nothere.mcap,male,1.7,70,\n"
                 "p_trunc,trunc.mcap,male,1.75,72,\n"
                 "p_still,still.mcap,female,1.6,60,\n"
                 "../escape,p002.mcap,male,1.8,80,\n")
    return m


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    base = tmp_path_factory.mktemp("batch")
    m = _bad_cohort(base / "in")
    out = base / "out"
    rc = main(["batch", str(m), "--out", str(out), "--jobs", "2", "--pdf", "--quiet"])
    return base, m, out, rc


def _rows(out):
    with open(out / "summary.csv", newline="") as fh:
        return {r["patient_id"]: r for r in csv.DictReader(fh)}


def test_bad_patients_are_reported_and_the_others_done(batch):
    base, m, out, rc = batch
    assert rc == 1  # something failed: reported, not fatal
    rows = _rows(out)
    assert list(rows) == ["p001", "p002", "p_missing", "p_trunc", "p_still", "../escape"]  # manifest order
    assert rows["p001"]["status"] == rows["p002"]["status"] == "ok"
    assert rows["p_missing"]["status"] == "failed" and "nothere.mcap" in rows["p_missing"]["reason"]
    assert rows["p_trunc"]["status"] == "damaged" and "truncated" in rows["p_trunc"]["reason"]
    assert rows["p_still"]["status"] == "failed" and "no walking" in rows["p_still"]["reason"]
    assert rows["../escape"]["status"] == "failed" and "folder name" in rows["../escape"]["reason"]
    for r in rows.values():
        assert "\n" not in r["reason"]
    # the done ones: measured numbers near the synthetic walks' truth (cadence from the stride time)
    for pid in ("p001", "p002"):
        st = float(rows[pid]["right_stride_s"])
        assert 0.9 < st < 1.5 and float(rows[pid]["right_cadence_steps_min"]) == pytest.approx(120 / st, rel=0.02)
        assert int(rows[pid]["right_strides_used"]) >= 4 and rows[pid]["synthetic"] == "true"
    # nothing outside DIR: the ../ id wrote nowhere, and no folder is named after it
    assert not (base / "escape").exists() and not (out / "escape").exists()
    assert sorted(p.name for p in (out / "patients").iterdir()) == ["p001", "p002", "p_missing", "p_still", "p_trunc"]
    # the index names every problem with its reason
    index = (out / "index.html").read_text()
    for pid in ("p_missing", "p_trunc", "p_still", "../escape"):
        assert pid.replace("'", "&#x27;") in index
    assert "no walking person found" in index and "class='sortable'" in index and "data:image/png;base64," in index


def test_each_done_patient_has_its_outputs(batch):
    _, m, out, _ = batch
    for pid in ("p001", "p002", "p_trunc"):
        d = out / "patients" / pid
        assert sorted(p.name for p in d.iterdir()) == ["report.html", "report.pdf", "run.json", "run.rrd", "status.json"]
        st = json.loads((d / "status.json").read_text())
        assert all(sha256_file(d / n) == h for n, h in st["files"].items())
        doc = json.loads((d / "run.json").read_text())
        assert doc["generator"].startswith("ppclmp") and doc["batch"]["patient_id"] == pid
        rec = Path(m).parent / ("trunc.mcap" if pid == "p_trunc" else f"{pid}.mcap")
        assert doc["batch"]["inputs"][0]["sha256"] == sha256_file(rec)
        html = (d / "report.html").read_text()
        assert sha256_file(rec) in html and "Research use only" in html
        # the synthetic mark is in the file's metadata, which the truncated copy lost with its summary section
        assert ("Synthetic data" in html) == (pid != "p_trunc")
        assert (d / "run.rrd").read_bytes()[:3] == b"RRF" and (d / "report.pdf").read_bytes()[:5] == b"%PDF-"
    assert not list(out.rglob("*.part")) and not list(out.rglob(".*.part"))
    study = json.loads((out / "study.json").read_text())
    assert study["config"]["software"].startswith("ppclmp") and study["config"]["pdf"] is True
    assert {p["patient_id"] for p in study["patients"]} == set(_rows(out))


def test_rerun_skips_complete_and_current_patients_and_force_redoes(batch, tmp_path):
    _, m, out, _ = batch
    before = {p: (out / "patients" / p / "report.html").stat().st_mtime_ns for p in ("p001", "p002")}
    res = run_batch(load_inputs(m), out, pdf=True, jobs=1, progress=False)
    assert res.skipped == 3 and res.ran == 1  # p_still failed (no outputs): tried again; missing/../ not run at all
    assert all((out / "patients" / p / "report.html").stat().st_mtime_ns == t for p, t in before.items())
    # a changed input is not current any more
    (out / "patients" / "p001" / "run.json").write_text("{}")  # a damaged output: not complete
    res = run_batch(load_inputs(m), out, pdf=True, jobs=1, progress=False)
    assert res.ran == 2 and res.skipped == 2


def test_interrupted_batch_leaves_whole_patients_and_resumes(tmp_path):
    m = cohort(tmp_path / "in", 2, seed=7)
    out = tmp_path / "out"

    def stop(outcome):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(load_inputs(m), out, jobs=1, progress=False, on_done=stop)
    done = [p for p in (out / "patients").iterdir() if (p / "status.json").exists()]
    assert len(done) == 1 and sorted(x.name for x in done[0].iterdir()) == ["report.html", "run.json", "run.rrd", "status.json"]
    assert not list(out.rglob("*.part"))
    rows = _rows(out)
    assert sorted(r["status"] for r in rows.values()) == ["not run", "ok"]
    assert "interrupted" in (out / "index.html").read_text()
    res = run_batch(load_inputs(m), out, jobs=1, progress=False)
    assert res.ran == 1 and res.skipped == 1 and res.counts["ok"] == 2

    # the saved study regenerates the same numbers (only the date differs)
    out2 = tmp_path / "again"
    assert main(["batch", str(out / "study.json"), "--out", str(out2), "--quiet", "--jobs", "2"]) == 0
    for pid in ("p001", "p002"):
        a = json.loads((out / "patients" / pid / "run.json").read_text())
        b = json.loads((out2 / "patients" / pid / "run.json").read_text())
        for d in (a, b):
            d["batch"].pop("generated_utc")
            d["batch"].pop("study")  # manifest.csv, then study.json
            d["fit"].pop("seconds")
        assert a["batch"] == b["batch"], (a["batch"], b["batch"])
        assert a == b
    # a changed input is refused when regenerating from the study (its hash was saved)
    rec = Path(m).parent / "p001.mcap"
    rec.write_bytes(rec.read_bytes()[:-10])
    out3 = tmp_path / "changed"
    assert main(["batch", str(out / "study.json"), "--out", str(out3), "--quiet", "--jobs", "1"]) == 1
    assert "changed since the study was saved" in _rows(out3)["p001"]["reason"]
    os.sync()
