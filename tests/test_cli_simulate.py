"""`ppclmp simulate` end to end, in-process."""
from __future__ import annotations

import csv
import json

import pytest

from model import WALKING_IC, WALKING_IC_DEG
from pipeline.cli import main

# the walking default (a cycle of the default set; the pre-rocker 16,-8,25,-100,90,145 no longer walks
# with the yielding stance knee)
WALK = ",".join(repr(float(v)) for v in WALKING_IC.as_array8())


def test_simulate_json_has_the_documented_keys(capsys):
    assert main(["simulate", "--ic", WALK, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("valid", "reason", "speed_m_s", "step_length_m", "swing_time_s", "stance_time_s", "cycle_time_s",
                "error_theta_deg", "error_dtheta_deg_s", "global_error", "events"):
        assert key in out
    assert out["valid"] is True and len(out["error_theta_deg"]) == 6 and len(out["error_dtheta_deg_s"]) == 6
    assert {"name", "side", "t_s"} <= set(out["events"][0])
    assert 0.83 <= out["speed_m_s"] <= 1.36  # Table 2's speed range
    for key in ("double_stance_s", "double_stance_pct", "contralateral_toe_off_pct", "toe_off_knee_deg", "toe_off_ankle_deg"):
        assert len(out[key]) == 2 and all(v is not None for v in out[key])


def test_simulate_writes_trajectory_csv(tmp_path, capsys):
    out = tmp_path / "cycle.csv"
    assert main(["simulate", "--ic", WALK, "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    # one row per millisecond of the ~0.9 s cycle (plus the duplicated instants of each transition)
    assert len(rows) > 850 and float(rows[0]["theta11_deg"]) == pytest.approx(WALKING_IC_DEG[0], abs=1e-6)
    assert not list(tmp_path.glob("*.part"))


def test_simulate_paper_equations_report_invalid_not_crash(capsys):
    assert main(["simulate", "--equations", "paper", "--params", "paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] is False and out["reason"] == "eq11_no_solution"


def test_simulate_bad_argument_is_one_line_and_exit_2(capsys):
    assert main(["simulate", "--mass", "-3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mass_kg" in err[0]


def test_outputs_get_ordinary_file_permissions(tmp_path, capsys):
    import os
    out = tmp_path / "cycle.csv"
    assert main(["simulate", "--out", str(out)]) == 0
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask


@pytest.mark.slow  # a subprocess
def test_python_m_entry_point_gives_one_line_errors_too():
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "pipeline.cli", "simulate", "--mass", "-3"], capture_output=True, text=True)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "mass_kg" in p.stderr
