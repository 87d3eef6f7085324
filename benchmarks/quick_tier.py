"""The quick test tier's time, and what in it compiles: ``python benchmarks/quick_tier.py [--cold] [--top 15]``.

Runs ``python -m pytest -m "not slow"`` in a child process (its own ``--basetemp``), warm (the
numba cache as it is) or ``--cold`` (an empty ``NUMBA_CACHE_DIR``: what a fresh checkout pays), and
prints its wall time, its CPU time (user + sys of the child and its subprocesses), the load
average before and after, and, from a numba compile listener loaded into the run as a pytest
plugin (this file), the compile CPU-s per test that triggered it (outermost compiles only, so a
kernel compiled inside its caller counts once, for the caller) with the functions that took it.
A benchmark, not a test: the numbers depend on the machine and its load.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_OUT_ENV = "PPCLMP_QUICK_TIER_COMPILES"

# ---------------------------------------------------------------------------- the pytest plugin
_state = {"test": "<collection and imports>", "depth": 0, "cpu0": 0.0, "fn": "?"}
_per_test: dict[str, dict] = {}


def _on_compile(status_start: bool, dispatcher) -> None:
    if status_start:
        if _state["depth"] == 0:
            _state["cpu0"] = time.process_time()
            _state["fn"] = getattr(getattr(dispatcher, "py_func", None), "__qualname__", "?")
        _state["depth"] += 1
        return
    _state["depth"] -= 1
    if _state["depth"] == 0:
        cpu = time.process_time() - _state["cpu0"]
        row = _per_test.setdefault(_state["test"], {"cpu_s": 0.0, "compiles": 0, "functions": {}})
        row["cpu_s"] += cpu
        row["compiles"] += 1
        row["functions"][_state["fn"]] = row["functions"].get(_state["fn"], 0.0) + cpu


def pytest_configure(config) -> None:
    if not os.environ.get(_OUT_ENV):
        return
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev):
            _on_compile(True, (ev.data or {}).get("dispatcher"))

        def on_end(self, ev):
            _on_compile(False, None)

    event.register("numba:compile", _Listener())


def pytest_runtest_setup(item) -> None:
    _state["test"] = item.nodeid


def pytest_sessionfinish(session) -> None:
    out = os.environ.get(_OUT_ENV)
    if out:
        Path(out).write_text(json.dumps(_per_test))


# ---------------------------------------------------------------------------- the run
def _load() -> float:
    return os.getloadavg()[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="an empty numba cache (NUMBA_CACHE_DIR in a temporary folder)")
    ap.add_argument("--top", type=int, default=12, help="tests to list by compile time")
    a = ap.parse_args(argv)
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        # started in the background of a non-interactive shell: SIGINT ignored, which the child would
        # inherit, and the tests that deliver a Ctrl-C to themselves would fail for it
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with tempfile.TemporaryDirectory(prefix="ppclmp-quick-tier-") as d:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "benchmarks"), str(REPO), os.environ.get("PYTHONPATH", "")]))
        env[_OUT_ENV] = str(Path(d) / "compiles.json")
        if a.cold:
            env["NUMBA_CACHE_DIR"] = str(Path(d) / "numba-cache")
        cmd = [sys.executable, "-m", "pytest", "-m", "not slow", "-p", "quick_tier", "-p", "no:cacheprovider",
               f"--basetemp={Path(d) / 'basetemp'}"]
        load0, t0 = _load(), time.perf_counter()
        proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        load1 = _load()
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        per = json.loads(Path(env[_OUT_ENV]).read_text()) if Path(env[_OUT_ENV]).is_file() else {}
    tail = [ln for ln in proc.stdout.strip().splitlines() if ln.strip()][-1:] or ["(no output)"]
    total = sum(r["cpu_s"] for r in per.values())
    print(f"quick tier ({'cold: empty numba cache' if a.cold else 'warm'}): exit {proc.returncode}, {tail[0]}")
    print(f"wall {wall:.1f} s, CPU {ru.ru_utime + ru.ru_stime:.1f} s (user {ru.ru_utime:.1f} + sys {ru.ru_stime:.1f}), "
          f"load (1 min) {load0:.1f} -> {load1:.1f}; numba compiling {total:.1f} CPU-s in the pytest process")
    for test, r in sorted(per.items(), key=lambda kv: -kv[1]["cpu_s"])[:a.top]:
        fns = ", ".join(f"{k} {v:.1f}" for k, v in sorted(r["functions"].items(), key=lambda kv: -kv[1])[:4])
        print(f"{r['cpu_s']:7.1f} CPU-s  {test}  ({fns})")
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-2000:], file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
