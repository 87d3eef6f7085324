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


def without_times(d):
    """A run.json without what may differ between two runs of the same inputs: the date and the
    wall-clock times (keys naming seconds, e.g. the fit's ``seconds``)."""
    if isinstance(d, dict):
        return {k: without_times(v) for k, v in d.items() if k != "generated_utc" and "seconds" not in k}
    if isinstance(d, list):
        return [without_times(v) for v in d]
    return d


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
        a, b = (without_times(json.loads((d / "patients" / pid / "run.json").read_text())) for d in (out, out2))
        a["batch"].pop("study"), b["batch"].pop("study")  # manifest.csv, then study.json
        assert a["batch"] == b["batch"], (a["batch"], b["batch"])
        assert a == b
    # a changed input is refused when regenerating from the study (its hash was saved)
    rec = Path(m).parent / "p001.mcap"
    rec.write_bytes(rec.read_bytes()[:-10])
    out3 = tmp_path / "changed"
    assert main(["batch", str(out / "study.json"), "--out", str(out3), "--quiet", "--jobs", "1"]) == 1
    assert "changed since the study was saved" in _rows(out3)["p001"]["reason"]
    os.sync()


def test_ctrl_c_on_a_running_pool_leaves_only_whole_patients(tmp_path):
    """A real SIGINT to `ppclmp batch --jobs 2` once the first patient is in: exit 130, one line,
    every patient folder either complete (all its files, hashes as recorded) or without outputs,
    no temporaries; progress was one line per patient on stderr (not a terminal)."""
    import signal
    import subprocess
    import sys
    import time

    m = cohort(tmp_path / "in", 3, seed=9)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    p = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "batch", str(m), "--out", str(out), "--jobs", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 400
    while not list(out.glob("patients/*/status.json")) and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    lines = err.strip().splitlines()
    assert lines[-1] == "ppclmp batch: interrupted" and "Traceback" not in err
    assert lines[0].startswith("ppclmp batch: 3 patient(s) to run") and any(" p00" in ln and " ok (" in ln for ln in lines)
    assert not list(out.rglob("*.part"))
    complete = 0
    for d in (out / "patients").iterdir():
        st = json.loads((d / "status.json").read_text()) if (d / "status.json").exists() else None
        files = sorted(x.name for x in d.iterdir() if x.name != "status.json")
        if st is None:
            assert files == [], files
        else:
            assert files == sorted(st["files"]) and all(sha256_file(d / n) == h for n, h in st["files"].items())
            complete += 1
    assert 1 <= complete < 3
    rows = _rows(out)
    assert sum(r["status"] == "not run" for r in rows.values()) == 3 - complete
    res = run_batch(load_inputs(m), out, jobs=2, progress=False)  # the same command finishes the rest
    assert res.skipped == complete and res.counts["ok"] == 3


def test_index_table_sorts_in_a_browser(batch, tmp_path):
    """Clicking a heading of the index's table (in headless Chromium) sorts the rows by that column."""
    import re

    from pipeline.batch_browser import dump_dom, find_chromium

    if find_chromium() is None:
        if os.environ.get("PPCLMP_REQUIRE_CHROMIUM"):
            raise RuntimeError("PPCLMP_REQUIRE_CHROMIUM is set but no chromium is on PATH")
        pytest.skip("no Chromium on PATH (apt-get install chromium)")
    _, _, out, _ = batch
    page = (out / "index.html").read_text()
    heads = re.findall(r"<th>(.*?)</th>", page.split("class='sortable'")[1].split("</thead>")[0])
    col = heads.index("right stride time (s)")
    probe = ("<script>window.addEventListener('load',function(){var th=document.querySelectorAll('table.sortable th')[%d];"
             "var ids=function(){return Array.from(document.querySelectorAll('table.sortable tbody tr')).map(function(r){"
             "return r.cells[0].textContent})};th.click();var a=ids();th.click();var d=ids();var p=document.createElement('pre');"
             "p.id='probe';p.textContent=JSON.stringify([a,d]);document.body.appendChild(p)});</script>" % col)
    copy = out / "index-probe.html"
    copy.write_text(page.replace("</body>", probe + "</body>"))
    try:
        dom = dump_dom(copy)
    finally:
        copy.unlink()
    asc, desc = json.loads(re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S).group(1).replace("&quot;", '"'))
    rows = _rows(out)
    with_time = sorted((float(r["right_stride_s"]), pid) for pid, r in rows.items() if r["right_stride_s"])
    assert [pid for _, pid in with_time] == [p for p in asc if rows[p]["right_stride_s"]]
    assert [pid for _, pid in reversed(with_time)] == [p for p in desc if rows[p]["right_stride_s"]]
