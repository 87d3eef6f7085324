"""`ppclmp batch` inputs: manifest errors name file, row and column (exit 2, one line); patient ids
never escape the output folder nor share one; folders of recordings; the output folder check."""
from __future__ import annotations

import pytest

from pipeline.batch import check_out_dir, patient_key, study_config
from pipeline.batch_manifest import BatchInputError, folder_names, load_inputs, load_manifest, PatientSpec, scan_folder
from pipeline.cli import main

HEADER = "patient_id,recording,sex,stature_m,mass_kg\n"


def _manifest(tmp_path, body, header=HEADER):
    p = tmp_path / "m.csv"
    p.write_text(header + body)
    return p


@pytest.mark.parametrize("header, body, expected", [
    ("patient_id,recording,sex,mass_kg\n", "a,a.mcap,male,70\n", ["row 1", "stature_m"]),
    (HEADER.replace("mass_kg", "mass_kg,weight"), "a,a.mcap,male,1.7,70,70\n", ["row 1", "'weight'"]),
    (HEADER, "a,a.mcap,male,tall,70\n", ["row 2", "column stature_m", "'tall'"]),
    (HEADER, "a,a.mcap,male,1.7,70\nb,b.mcap,male,17,70\n", ["row 3", "column stature_m", "outside"]),
    (HEADER, "a,a.mcap,x,1.7,70\n", ["row 2", "column sex", "'x'"]),
    (HEADER, "a,a.mcap,male,1.7,70\na,b.mcap,male,1.7,70\n", ["row 3", "column patient_id", "row 2"]),
    (HEADER, ",a.mcap,male,1.7,70\n", ["row 2", "column patient_id", "empty"]),
    (HEADER, "a,,male,1.7,70\n", ["row 2", "column recording"]),
    (HEADER, "a,a.mcap,male,1.7,70,extra\n", ["row 2", "6 fields"]),
    (HEADER, "", ["no patients"]),
])
def test_bad_manifest_names_file_row_and_column(tmp_path, capsys, header, body, expected):
    m = _manifest(tmp_path, body, header)
    with pytest.raises(BatchInputError) as exc:
        load_manifest(m)
    assert str(m) in str(exc.value) and all(e in str(exc.value) for e in expected), str(exc.value)
    assert main(["batch", str(m), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ppclmp batch: error: ") and str(m) in err[0]
    assert not (tmp_path / "out").exists()  # nothing written before the manifest is known good


def test_manifest_values_paths_and_optional_columns(tmp_path):
    m = _manifest(tmp_path, "P1,rec/a.mcap,F,1.62,58.5,,,,log,first visit\nP2,/abs/b.csv,,,,,,,,\n",
                  HEADER.strip() + ",keypoints,video,sensor_map,time_source,notes\n")
    a, b = load_manifest(m)
    assert (a.sex, a.stature_m, a.mass_kg, a.time_source, a.notes) == ("female", 1.62, 58.5, "log", "first visit")
    assert a.recording == str(tmp_path / "rec" / "a.mcap")  # relative to the manifest's folder
    assert (b.recording, b.sex, b.stature_m, b.mass_kg) == ("/abs/b.csv", None, None, None)  # subject from the file


def test_path_like_ids_are_refused_and_sanitised_ids_never_collide():
    ids = ["../evil", "a/b", "..", "ok", "Smith, J.", "Smith_J", "smith_j", "Zoë", "x" * 200, "tab\there", ".hidden"]
    specs = folder_names([PatientSpec(p, f"{k}.mcap", row=k + 2) for k, p in enumerate(ids)])
    by = {s.patient_id: s for s in specs}
    for bad in ("../evil", "a/b", "..", "tab\there"):
        assert by[bad].refused and by[bad].folder == ""
    assert by["ok"].folder == "ok"  # a plain name is kept as it is
    folders = [s.folder for s in specs if s.folder]
    assert len({f.lower() for f in folders}) == len(folders)  # unique, even on a case-insensitive file system
    for s in specs:
        if s.folder:
            assert all(c.isalnum() or c in "._-" for c in s.folder) and not s.folder.startswith(".") and len(s.folder) <= 70
    # the three that sanitise alike each get their own folder, each a function of its own id only
    assert len({by["Smith, J."].folder, by["Smith_J"].folder, by["smith_j"].folder}) == 3
    again = folder_names([PatientSpec("Smith, J.", "x.mcap")])[0]
    assert again.folder == by["Smith, J."].folder


def test_folder_of_recordings(tmp_path):
    for name in ("b.mcap", "a.csv", "a.truth.csv", "notes.txt", ".hidden.mcap", "manifest.csv"):
        (tmp_path / name).write_text("x")
    specs = scan_folder(tmp_path)
    assert [s.patient_id for s in specs] == ["a", "b"] and all(s.sex is None for s in specs)
    with pytest.raises(BatchInputError, match="no recordings"):
        scan_folder(tmp_path / "empty") if (tmp_path / "empty").mkdir() is None else None
    assert load_inputs(tmp_path).kind == "folder"
    with pytest.raises(BatchInputError, match="no such manifest"):
        load_inputs(tmp_path / "missing.csv")


def test_out_dir_must_be_new_empty_or_an_earlier_batch(tmp_path, capsys):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "thesis.docx").write_text("mine")
    with pytest.raises(BatchInputError, match="not empty"):
        check_out_dir(tmp_path / "other")
    check_out_dir(tmp_path / "new")
    (tmp_path / "empty").mkdir()
    check_out_dir(tmp_path / "empty")
    m = _manifest(tmp_path, "a,a.mcap,male,1.7,70\n")
    assert main(["batch", str(m), "--out", str(tmp_path / "other"), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "other" / "thesis.docx").read_text() == "mine"


def test_key_changes_with_inputs_and_config_but_not_row_number():
    s = PatientSpec("p", "/x/a.mcap", "male", 1.7, 70.0, row=2, folder="p")
    cfg = study_config()
    k = patient_key(s, {"recording": "aa"}, cfg)
    assert k == patient_key(PatientSpec("p", "/x/a.mcap", "male", 1.7, 70.0, row=9, folder="p"), {"recording": "aa"}, cfg)
    assert k != patient_key(s, {"recording": "ab"}, cfg)
    assert k != patient_key(PatientSpec("p", "/x/a.mcap", "male", 1.7, 71.0, folder="p"), {"recording": "aa"}, cfg)
    assert k != patient_key(s, {"recording": "aa"}, study_config(pdf=True))


def test_cli_arguments(tmp_path, capsys):
    m = _manifest(tmp_path, "a,a.mcap,male,1.7,70\n")
    assert main(["batch", str(m), "--out", str(tmp_path / "o"), "--jobs", "0"]) == 2
    assert main(["batch", str(m), "--out", str(tmp_path / "o"), "--scheduler", "localhost:8786"]) == 2
    err = capsys.readouterr().err
    assert "--jobs 0" in err and "tcp://HOST:PORT" in err
    with pytest.raises(SystemExit):
        main(["batch", "--help"])
    assert "MANIFEST|FOLDER|STUDY.json" in capsys.readouterr().out
