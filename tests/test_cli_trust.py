"""A command line a new user can trust (issue 12): every --help, --version, start-up without a
writable compile cache, outputs checked before the work and never replacing FIFOs or devices,
several outputs all-or-nothing, Ctrl-C without a traceback, one spelling for the subject options."""
from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.commands import COMMANDS

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_data" / "synthetic_walk_ros2.mcap"
CSV = REPO / "sample_data" / "synthetic_walk_imu.csv"


def _cli(*argv, env=None, timeout=600):
    e = dict(os.environ, PYTHONPATH=str(REPO), **(env or {}))
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *map(str, argv)], cwd=REPO, env=e, capture_output=True,
                          text=True, timeout=timeout)


# ------------------------------------------------------------------------------------ help, version
@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_every_help_prints_and_exits_zero(command, capsys):
    argv = ["--help"] if command is None else [command, "--help"]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ppclmp" if command is None else f"usage: ppclmp {command}")
    if command is None:
        assert all(name in out for name in COMMANDS) and "% variation" in out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("ppclmp ")


def test_help_inspect_and_convert_import_no_numba_or_scipy_integrate(tmp_path):
    code = ("import sys\nfrom pipeline.cli import main\n"
            "for argv in (['--help'], ['inspect', sys.argv[1]], ['convert', sys.argv[2], sys.argv[3]]):\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            "bad = [m for m in ('numba', 'scipy.integrate') if m in sys.modules]\n"
            "print('heavy:', bad)\n")
    p = subprocess.run([sys.executable, "-c", code, str(SAMPLE), str(CSV), str(tmp_path / "o.mcap")], cwd=REPO,
                       env=dict(os.environ, PYTHONPATH=str(REPO)), capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "heavy: []" in p.stdout


def test_subject_options_have_one_spelling_and_keep_the_old_one(capsys):
    assert main(["simulate", "--json", "--stature-m", "1.80", "--mass-kg", "75"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--json", "--stature", "1.80", "--mass", "75"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a == b and a["generator"].startswith("ppclmp ")
    for cmd in ("simulate", "optimize", "run"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        out = capsys.readouterr().out
        assert "--stature-m" in out and "--mass-kg" in out and "-o FILE, --output FILE" in out and "--force" in out


def test_simulate_prints_the_invalid_reason_once_and_no_empty_events_line(capsys):
    assert main(["simulate", "--ic", "60,-8,25,-100,90,145"]) == 0
    out = capsys.readouterr().out
    first = out.splitlines()[0]
    assert first.startswith("invalid gait: ") and first.count(first.split(": ")[1].split(" ")[0]) == 1
    assert "events: \n" not in out + "\n" and not any(line.strip() == "events:" for line in out.splitlines())


# ------------------------------------------------------------------------- no writable compile cache
def _unwritable_env(tmp_path) -> dict:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    nowhere = str(blocker / "cache")  # nothing can be created below a regular file, not even by root
    # NUMBA_CACHE_LOCATOR_CLASSES without the in-tree locator: as an install whose package folder is read-only
    return {"NUMBA_CACHE_DIR": nowhere, "XDG_CACHE_HOME": nowhere, "HOME": str(blocker), "TMPDIR": nowhere,
            "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator,UserWideCacheLocator"}


def test_cache_plan(tmp_path):
    from model import _numba_cache as nc

    env = _unwritable_env(tmp_path)
    assert nc.plan(env) == ("off", None)
    ok = dict(env, TMPDIR=str(tmp_path))
    mode, folder = nc.plan(ok)
    assert mode == "tmp" and Path(folder).parent == tmp_path
    assert nc.plan(dict(env, NUMBA_CACHE_DIR=str(tmp_path / "c")))[0] == "numba"
    assert nc.plan({"PPCLMP_NUMBA_CACHE": "off"})[0] == "off"


def test_every_command_starts_without_a_writable_cache(tmp_path):
    env = _unwritable_env(tmp_path)
    # without the fallback this is numba's "cannot cache function ...: no locator available" at import
    p = _cli("--help", env=env)
    assert p.returncode == 0 and "usage: ppclmp" in p.stdout
    p = _cli("inspect", SAMPLE, env=env)
    assert p.returncode == 0 and "/imu/right_shank" in p.stdout, p.stderr
    p = _cli("events", CSV, "--json", env=env)
    assert p.returncode == 0 and json.loads(p.stdout)["events"], p.stderr
    p = _cli("simulate", "--json", env=env)  # compiles in memory (slower), no cache written anywhere
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["valid"] is True and "Traceback" not in p.stderr


# ------------------------------------------------------------------------------------ output checks
def _one_line_error(p, *words):
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_output_problems_are_one_line_before_any_work(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [
        (["events", CSV, "-o", tmp_path], "is a folder"),
        (["events", CSV, "-o", blocker / "sub" / "ev.txt"], "is not a folder"),
        (["events", CSV, "-o", "/proc/ppclmp-ev.txt"], "cannot write in /proc"),  # a read-only file system
        (["run", SAMPLE, "--report", "/proc/r.html"], "--report /proc/r.html"),
        (["run", SAMPLE, "--rerun", tmp_path], "--rerun"),
        (["simulate", "--trajectory-csv", tmp_path], "--trajectory-csv"),
        (["sensitivity", tmp_path / "none.parquet", "--md", tmp_path], "--md"),
        (["convert", CSV, tmp_path], "OUTPUT"),
    ]
    for argv, words in cases:
        t0 = time.perf_counter()
        p = _cli(*argv)
        assert time.perf_counter() - t0 < 5.0, argv  # checked before reading, filtering or compiling
        _one_line_error(p, words)


def test_existing_file_not_ours_needs_force(tmp_path, capsys):
    mine = tmp_path / "notes.txt"
    mine.write_text("my own notes\n")
    assert main(["events", str(CSV), "-o", str(mine)]) == 2
    assert "--force" in capsys.readouterr().err and mine.read_text() == "my own notes\n"
    assert main(["events", str(CSV), "-o", str(mine), "--force"]) == 0
    assert " events (" in mine.read_text()
    assert main(["events", str(CSV), "-o", str(mine), "--json"]) == 0  # now ours: replaced without --force
    assert json.loads(mine.read_text())["time_origin"]["source"] == "table"
    # never the input itself
    copy = tmp_path / "in.csv"
    copy.write_bytes(CSV.read_bytes())
    assert main(["convert", str(copy), str(copy)]) == 2
    assert "is the input" in capsys.readouterr().err and copy.read_bytes() == CSV.read_bytes()


def test_fifo_is_written_through_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = {}

    def reader():
        with open(fifo, "rb") as fh:
            got["data"] = fh.read()

    t = threading.Thread(target=reader)
    t.start()
    p = _cli("events", CSV, "--json", "-o", fifo, timeout=120)
    t.join(timeout=60)
    assert p.returncode == 0, p.stderr
    assert json.loads(got["data"])["events"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)  # still a FIFO
    assert not [f for f in tmp_path.iterdir() if f.name != "pipe"]  # no temporary left beside it


def test_full_device_is_an_error_and_stays_a_device():
    p = _cli("events", CSV, "-o", "/dev/full")
    _one_line_error(p, "/dev/full", "No space left on device")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


# ------------------------------------------------------------------- run: all outputs or none, Ctrl-C
def _run_outputs(d: Path):
    return [d / "out.json", d / "report.html", d / "walk.rrd"]


def test_run_outputs_all_or_none_on_an_error(tmp_path, monkeypatch, capsys):
    from pipeline import cmd_run

    def broken(path, res, args):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(cmd_run, "OUTPUTS", [cmd_run.OUTPUTS[0], cmd_run.OUTPUTS[1], ("rerun", "--rerun", broken)])
    j, h, r = _run_outputs(tmp_path)
    rc = main(["run", str(SAMPLE), "--quiet", "--json", "-o", str(j), "--report", str(h), "--rerun", str(r)])
    assert rc == 2 and "No space left" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # neither the JSON nor the report, and no temporaries
    monkeypatch.undo()
    assert main(["run", str(SAMPLE), "--quiet", "--json", "-o", str(j), "--report", str(h), "--rerun", str(r)]) == 0
    assert all(p.is_file() and p.stat().st_size > 0 for p in (j, h, r))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (j, h, r))


# What the `ppclmp` console script runs (pipeline._entry.main). The interpreter's own start and the
# few statements before pipeline._entry installs its handler are CPython's; from there on (all of
# the imports of pipeline.cli, the command, numba, scipy) Ctrl-C is ours. "ready" marks that point.
_CHILD = ("import sys\nimport pipeline._entry as entry\nsys.stderr.write('ready\\n'); sys.stderr.flush()\n"
          "sys.exit(entry.main())\n")


def test_ctrl_c_at_any_moment_leaves_all_or_none(tmp_path):
    e = dict(os.environ, PYTHONPATH=str(REPO))
    for k, delay in enumerate((0.0, 0.3, 1.0, 2.0, 3.5, 5.0)):  # imports, reading, filtering, the model, writing
        d = tmp_path / f"d{k}"
        d.mkdir()
        j, h, r = _run_outputs(d)
        p = subprocess.Popen([sys.executable, "-c", _CHILD, "run", str(SAMPLE), "--quiet", "--json", "-o", str(j),
                              "--report", str(h), "--rerun", str(r)], cwd=REPO, env=e, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        assert p.stderr.readline() == "ready\n"
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=300)
        present = [x.exists() for x in (j, h, r)]
        assert "Traceback" not in err, (delay, err)
        if p.returncode == 0:  # it had finished before the signal: everything is there
            assert all(present)
        else:
            assert p.returncode == 130 and err.strip().endswith("interrupted") and len(err.strip().splitlines()) == 1, (delay, err)
            assert present in ([True] * 3, [False] * 3), (delay, present)
        assert not [f for f in d.iterdir() if f.name.endswith(".part")]


_LATE_CHILD = ("import os, signal, sys\nimport pipeline._entry as entry\nsys.argv = ['ppclmp', 'inspect', sys.argv[1]]\n"
               "rc = entry.main()\nos.kill(os.getpid(), signal.SIGINT)  # a Ctrl-C after the command, as in shutdown\n"
               "sys.stderr.write('after\\n')\nsys.exit(rc)\n")


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks only")
def test_a_ctrl_c_after_the_command_leaves_its_exit_status():
    # seen in test_ctrl_c_at_any_moment_leaves_all_or_none once `run` got faster: the signal landed in the
    # interpreter's shutdown (Python restores the default action there) and the process died of SIGINT (-2)
    # although every output was in place; the console script now holds a late Ctrl-C pending
    p = subprocess.run([sys.executable, "-c", _LATE_CHILD, str(SAMPLE)], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                       capture_output=True, text=True, timeout=120)
    assert (p.returncode, p.stderr) == (0, "after\n"), p.stderr


def test_missing_subject_metadata_names_what_and_how(capsys):
    assert main(["run", str(CSV.with_name("no-such.csv")), "--quiet"]) == 2
    capsys.readouterr()
    from ingest.records import SubjectInfo
    from pipeline.run import RunInputError, _subject

    class Rec:
        path = "walk.csv"
        subject = SubjectInfo(sex="female")

    with pytest.raises(RunInputError) as e:
        _subject(Rec(), None, None, None)
    msg = str(e.value)
    assert "stature_m, mass_kg" in msg and "--stature-m M --mass-kg KG" in msg and "--sex" not in msg.split("give")[1].split("on the")[0]


# ------------------------------------------------------------------------------------ small things
def test_convert_warns_on_a_name_without_mcap(tmp_path, capsys):
    assert main(["convert", str(CSV), str(tmp_path / "walk.bin")]) == 0
    assert "does not end in .mcap" in capsys.readouterr().err


def test_sensitivity_warns_on_collinear_inputs():
    import numpy as np

    from pipeline.cmd_sensitivity import collinear_inputs

    n = 40
    rng = np.random.default_rng(0)
    two = np.repeat([0.0, 1.0], n // 2)
    inputs = {"theta11": rng.normal(size=n), "stature_m": 1.5 + 0.3 * two, "mass_kg": 50 + 40 * two, "sex": np.ones(n)}
    assert collinear_inputs(inputs, np.ones(n, bool)) == ["stature_m", "mass_kg"]
    inputs["mass_kg"] = rng.normal(size=n)
    assert collinear_inputs(inputs, np.ones(n, bool)) == []


def test_one_stride_summary_prints_no_nan(capsys):
    from fusion.strides import Stride, summarize
    from pipeline.cmd_events import format_text

    class Res:
        path, source, time_origin = "x.csv", "shank_gyro", {"t_s": "the table's time column", "start_ns": 0}
        events = []
        strides = [Stride(side="right", start_s=1.0, end_s=2.1, toe_off_s=1.7, valid=True)]
        summaries = {"right": summarize(strides, "right")}

    text = format_text(Res())
    assert "nan" not in text.lower(), text


def test_winter_data_is_inside_the_package(tmp_path):
    from pipeline.cmd_run import DEFAULT_WINTER
    from pipeline.winter import load_winter

    assert DEFAULT_WINTER.is_file() and Path(DEFAULT_WINTER).resolve().is_relative_to((REPO / "pipeline").resolve())
    pct, mean, sd = load_winter(DEFAULT_WINTER)
    assert pct.size == 50 and abs(mean[36, 1] - 64.9) < 0.1  # knee peak 64.9° at 72 %
    # a non-editable install (a wheel) carries it
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
                       capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        pytest.skip(f"cannot build a wheel here (no build backend available offline): {p.stderr.strip().splitlines()[-1:]}")
    import zipfile

    wheel = next(tmp_path.glob("ppclmp-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "pipeline/data/winter_normal_cadence_2pct.csv" in names and "pipeline/data/README.md" in names
    # installed from the wheel (no checkout on the path), the report's default finds it
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    code = ("import pipeline.cmd_run as c, pipeline.winter as w; assert '/site/' in c.__file__, c.__file__\n"
            "print(c.DEFAULT_WINTER.is_file(), w.load_winter(c.DEFAULT_WINTER)[0].size)")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(site)),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.split() == ["True", "50"], p.stderr


# ------------------------------------------------------------------------------ compile notices
def test_compile_notice_speaks_while_numba_compiles_and_only_then():
    import inspect
    import io

    from numba.core import event as ev

    from pipeline.compile_notice import compile_notice

    defaults = inspect.signature(compile_notice).parameters
    assert defaults["first_s"].default <= 5 and defaults["every_s"].default <= 15  # the bounds
    quiet = io.StringIO()
    with compile_notice("run", stream=quiet, first_s=0.1, every_s=0.3):
        time.sleep(0.5)  # no compile (a warm cache): nothing said
    assert quiet.getvalue() == ""
    out = io.StringIO()
    with compile_notice("run", stream=out, first_s=0.1, every_s=0.3):
        ev.start_event("numba:compile", data={"dispatcher": None, "args": (), "return_type": None})
        time.sleep(1.5)  # numba's own event, as a cache miss broadcasts it
        ev.end_event("numba:compile", data={"dispatcher": None, "args": (), "return_type": None})
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("ppclmp run: compiling the PPCLMP model") and "warmup" in lines[0]
    assert sum("still compiling" in x for x in lines) >= 2 and lines[-1].startswith("ppclmp run: compiled in")


def test_ctrl_c_inside_an_import_is_an_interrupt_not_a_traceback(monkeypatch, capsys):
    """A Ctrl-C that lands in a module's initialisation surfaces as ImportError('initialization
    failed') with the KeyboardInterrupt as its context (seen under load): one line, exit 130."""
    from pipeline import cmd_inspect

    def interrupted_import(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("initialization failed")

    monkeypatch.setattr(cmd_inspect, "run", interrupted_import)  # add_parser binds func=run when called
    assert main(["inspect", str(CSV)]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "ppclmp inspect: interrupted"
    # a real ImportError is still a bug, not an interrupt
    from pipeline.interrupt import caused_by_interrupt

    assert not caused_by_interrupt(ImportError("no module"))


def test_an_interrupt_python_cannot_raise_reaches_the_main_thread():
    """importlib's weakref callbacks cannot raise: the hook re-delivers the Ctrl-C to the main
    thread instead of printing 'Exception ignored in ...' and losing it."""
    import sys as _sys
    import types

    from pipeline.interrupt import hold_unraisable_interrupts

    old = _sys.unraisablehook
    try:
        hold_unraisable_interrupts()
        hold_unraisable_interrupts()  # idempotent
        assert getattr(_sys.unraisablehook, "_ppclmp", False)
        with pytest.raises(KeyboardInterrupt):
            _sys.unraisablehook(types.SimpleNamespace(exc_type=KeyboardInterrupt, exc_value=KeyboardInterrupt(),
                                                      exc_traceback=None, err_msg=None, object=None))
            for _ in range(10_000_000):  # the pending interrupt fires at the next bytecode check
                pass
    finally:
        _sys.unraisablehook = old


_WEAKREF_CHILD = r"""
import time, weakref
from pipeline.interrupt import hold_unraisable_interrupts
hold_unraisable_interrupts()
class A: pass
def callback(ref):
    raise KeyboardInterrupt  # as a Ctrl-C landing inside importlib's weakref callback
a = A()
r = weakref.ref(a, callback)
try:
    del a  # the callback runs from C: its exception goes to sys.unraisablehook
    t = time.monotonic()
    while time.monotonic() - t < 5.0:
        pass
    print("lost")
except KeyboardInterrupt:
    print("caught")
"""


def test_an_interrupt_inside_a_c_called_callback_is_raised_after_it_not_inside_the_hook():
    """Called from C (a weakref callback), the hook must not raise the re-delivered Ctrl-C inside
    itself (Python would print 'Exception ignored in sys.unraisablehook' and lose it): the main
    thread gets it in the interrupted code, once."""
    p = subprocess.run([sys.executable, "-c", _WEAKREF_CHILD], cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)),
                       capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "caught", (p.stdout, p.stderr)
    assert "Exception ignored" not in p.stderr and "Traceback" not in p.stderr, p.stderr
