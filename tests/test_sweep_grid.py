"""Table 1 grid: size, order (θ11 fastest; subjects outer), and the grid/subject file readers."""
from __future__ import annotations

import json

import numpy as np
import pytest

from model.errors import ModelInputError
from model.grid import (Combinations, Subjects, ic_grid, paper_combinations, paper_ic_grid, paper_subjects,
                        range_values)
from model.state import IC_NAMES
from pipeline.sweep import SweepInputError, load_grid, load_subjects


def test_paper_grid_size_and_order():
    ic = paper_ic_grid()
    assert ic.shape == (19440, 6)
    np.testing.assert_array_equal(ic[0], [5, -5, 20, -100, 25, 75])
    np.testing.assert_array_equal(ic[1], [10, -5, 20, -100, 25, 75])  # θ11 varies fastest (§2.7.1)
    np.testing.assert_array_equal(ic[6], [5, -10, 20, -100, 25, 75])  # then θ21
    np.testing.assert_array_equal(ic[-1], [30, -30, 45, -200, 275, 275])
    assert len(np.unique(ic, axis=0)) == 19440
    for k, n in enumerate(IC_NAMES):
        assert len(np.unique(ic[:, k])) == (6, 6, 6, 3, 6, 5)[k], n


def test_paper_combinations():
    combos = paper_combinations()
    assert len(combos) == 349_920
    subj = paper_subjects()
    assert len(subj) == 18
    assert (subj.sex[0], subj.stature_m[0], subj.mass_kg[0]) == ("male", 1.51, 51.0)
    assert (subj.sex[1], subj.mass_kg[1]) == ("male", 88.0)  # mass fastest
    assert (subj.sex[-1], subj.stature_m[-1], subj.mass_kg[-1]) == ("female", 1.88, 125.0)
    first = combos.take(0, 2)
    assert first["combination"].tolist() == [0, 1]
    np.testing.assert_array_equal(first["ic_deg"][0], [5, -5, 20, -100, 25, 75])
    assert first["sex"][0] == "male" and first["stature_m"][0] == 1.51 and first["mass_kg"][0] == 51
    last = combos.take(349_919, 400_000)
    assert last["combination"].tolist() == [349_919]
    np.testing.assert_array_equal(last["ic_deg"][0], [30, -30, 45, -200, 275, 275])
    assert (last["sex"][0], last["stature_m"][0], last["mass_kg"][0]) == ("female", 1.88, 125.0)
    across = combos.take(19439, 19441)  # the subject boundary
    assert across["mass_kg"].tolist() == [51.0, 88.0]
    np.testing.assert_array_equal(across["ic_deg"][1], [5, -5, 20, -100, 25, 75])


def test_ranges_and_errors():
    np.testing.assert_array_equal(range_values(-5, -30, -5), [-5, -10, -15, -20, -25, -30])
    np.testing.assert_array_equal(range_values(75, 275, 50), [75, 125, 175, 225, 275])
    with pytest.raises(ModelInputError, match="does not lead"):
        range_values(5, 30, -5)
    with pytest.raises(ModelInputError, match="missing"):
        ic_grid({"theta11": [1]})
    with pytest.raises(ModelInputError, match="sex"):
        Subjects(np.array(["x"]), [1.7], [70])
    with pytest.raises(ModelInputError, match="ic_deg"):
        Combinations(np.zeros((3, 5)), paper_subjects())


def test_grid_files(tmp_path):
    csv_path = tmp_path / "g.csv"
    csv_path.write_text(",".join(IC_NAMES) + "\n20,-10,35,-150,125,175\n15,-5,30,-100,75,125\n")
    np.testing.assert_array_equal(load_grid(csv_path), [[20, -10, 35, -150, 125, 175], [15, -5, 30, -100, 75, 125]])
    js = tmp_path / "g.json"
    js.write_text(json.dumps({"theta11": [5, 10, 5], "theta21": {"start": -5, "stop": -10, "step": -5}, "theta22": 30,
                              "dtheta11": {"values": [-100]}, "dtheta21": [75, 125, 50], "dtheta22": 175}))
    g = load_grid(js)
    assert g.shape == (8, 6)
    np.testing.assert_array_equal(g[:2, 0], [5, 10])
    assert load_grid("paper").shape == (19440, 6)

    bad = tmp_path / "bad.csv"
    bad.write_text("theta11,theta21\n1,2\n")
    with pytest.raises(SweepInputError, match=r"bad\.csv.*missing theta22"):
        load_grid(bad)
    badnum = tmp_path / "badnum.csv"
    badnum.write_text(",".join(IC_NAMES) + "\n20,-10,x,-150,125,175\n")
    with pytest.raises(SweepInputError, match=r"row 2, column 'theta22'"):
        load_grid(badnum)
    with pytest.raises(SweepInputError, match="expected 'paper'"):
        load_grid("papr")
    badjs = tmp_path / "bad.json"
    badjs.write_text("{not json")
    with pytest.raises(SweepInputError, match="cannot read as JSON"):
        load_grid(badjs)


def test_subject_files(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("sex,stature_m,mass_kg\nM,1.70,88\nfemale,1.6,60\n")
    s = load_subjects(p)
    assert s.sex.tolist() == ["male", "female"] and s.stature_m.tolist() == [1.7, 1.6]
    assert len(load_subjects("paper")) == 18
    q = tmp_path / "q.csv"
    q.write_text("sex,height\nM,1.7\n")
    with pytest.raises(SweepInputError, match=r"q\.csv: missing column\(s\) stature_m, mass_kg"):
        load_subjects(q)
    r = tmp_path / "r.csv"
    r.write_text("sex,stature_m,mass_kg\nX,1.7,80\n")
    with pytest.raises(SweepInputError, match="column 'sex'"):
        load_subjects(r)
    with pytest.raises(SweepInputError, match="no such file"):
        load_subjects(tmp_path / "none.csv")
