"""numba's on-disk cache across files (`model._jit`): a cached caller is rebuilt when only its
callee's file changes (directly or through a chain of imports), a warm run with nothing changed
still loads every function from the cache, and a change in a module that the function's module
does not import (transitively) leaves it cached.

numba stamps a cached function with its OWN source file only, so a caller compiled with (and
containing the machine code of) a callee in another file kept returning the old callee's result
after that file changed. Each run here is a fresh process (as after a ``git pull``), on a tiny
two-file package decorated with ``model._jit.njit`` and an empty ``NUMBA_CACHE_DIR``."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CALLEE = """\
from model._jit import njit


@njit(cache=True)
def leaf(x):
    return x + {value}


@njit(cache=True, inline="always")
def inlined_leaf(x):
    return x * {value}
"""

CALLER = """\
from model._jit import njit

from .callee import inlined_leaf, leaf


@njit(cache=True)
def top(x):
    return leaf(x) + 0.0


@njit(cache=True)
def top_inlined(x):
    return inlined_leaf(x) + 0.0
"""

UNRELATED = """\
from model._jit import njit

from .caller import top

NOTE = {note!r}


@njit(cache=True)
def user(x):
    return top(x) * 2.0
"""

CONSTS = "SCALE = {value!r}\n"  # a value compiled in through two module objects
MID = "from . import consts as C\n"
DEEP = """\
from model._jit import njit

from . import mid


@njit(cache=True)
def deep(x):
    return x * mid.C.SCALE
"""

RUN = textwrap.dedent("""\
    import json
    from jitpkg import caller, deep, unrelated
    fns = {"top": caller.top, "top_inlined": caller.top_inlined, "user": unrelated.user, "deep": deep.deep}
    out = {n: f(1.0) for n, f in fns.items()}
    out["hits"] = {n: sum(f.stats.cache_hits.values()) for n, f in fns.items()}
    out["misses"] = {n: sum(f.stats.cache_misses.values()) for n, f in fns.items()}
    print(json.dumps(out))
""")


def _write(path: Path, text: str) -> None:
    existed = path.exists()
    path.write_text(text)
    if existed:  # a later-looking file whatever the filesystem's timestamp precision
        st = path.stat()
        os.utime(path, (st.st_atime + 10.0, st.st_mtime + 10.0))


def _write_callee(pkg: Path, value: float) -> None:
    _write(pkg / "callee.py", CALLEE.format(value=repr(value)))


def _run(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    env.pop("NUMBA_CACHE_LOCATOR_CLASSES", None)
    env.pop("PPCLMP_NUMBA_CACHE", None)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(ROOT)])
    proc = subprocess.run([sys.executable, "-c", RUN], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture
def jitpkg(tmp_path: Path) -> Path:
    pkg = tmp_path / "jitpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    _write_callee(pkg, 1.0)
    _write(pkg / "unrelated.py", UNRELATED.format(note="first"))
    _write(pkg / "consts.py", CONSTS.format(value=3.0))
    _write(pkg / "mid.py", MID)
    _write(pkg / "deep.py", DEEP)
    return pkg


ALL = ("top", "top_inlined", "user", "deep")


def _counts(n: int, *names: str) -> dict:
    return {k: (n if k in names else 1 - n) for k in ALL}


def test_caller_recompiles_when_only_the_callee_file_changes(tmp_path, jitpkg):
    first = _run(tmp_path)  # cold: compiles and saves every function
    assert (first["top"], first["top_inlined"], first["user"], first["deep"]) == (2.0, 1.0, 4.0, 3.0)
    assert first["misses"] == {k: 1 for k in ALL}

    warm = _run(tmp_path)  # nothing changed: loaded from the cache, no compile
    assert warm["hits"] == {k: 1 for k in ALL}
    assert warm["misses"] == {k: 0 for k in ALL}

    _write_callee(jitpkg, 5.0)  # only callee.py changes (caller.py byte-identical, untouched)
    after = _run(tmp_path)
    assert after["top"] == 6.0, "the cached caller still runs the old callee's code"
    assert after["top_inlined"] == 5.0, "the cached caller still runs the old inlined callee"
    assert after["user"] == 12.0, "the caller's caller still runs the old callee"
    assert after["misses"] == _counts(1, "top", "top_inlined", "user")  # deep imports no callee: cached
    assert after["hits"]["deep"] == 1

    again = _run(tmp_path)  # the rebuilt callers are cached again
    assert again["top"] == 6.0 and again["top_inlined"] == 5.0
    assert again["misses"] == {k: 0 for k in ALL}


def test_a_value_read_through_a_chain_of_module_imports_recompiles(tmp_path, jitpkg):
    assert _run(tmp_path)["deep"] == 3.0
    _write(jitpkg / "consts.py", CONSTS.format(value=7.0))  # deep.py -> mid.py -> consts.py
    after = _run(tmp_path)
    assert after["deep"] == 7.0, "the cached function still holds the old constant"
    assert after["misses"] == _counts(1, "deep")
    assert after["hits"] == _counts(1, "top", "top_inlined", "user")


def test_an_edit_outside_the_import_closure_keeps_the_cache(tmp_path, jitpkg):
    """unrelated.py imports caller.py, not the other way round: editing it recompiles only its own
    function; a new module in the package recompiles nothing."""
    _run(tmp_path)
    _write(jitpkg / "unrelated.py", UNRELATED.format(note="second"))
    (jitpkg / "newmod.py").write_text("X = 1\n")
    after = _run(tmp_path)
    assert after["misses"] == _counts(1, "user")
    assert after["hits"] == _counts(1, "top", "top_inlined", "deep")
    assert after["user"] == 4.0


def test_model_functions_carry_their_import_closure_stamp():
    """Every cached model kernel's stamp is the digest of its module's import closure (no compile)."""
    from numba.core.dispatcher import Dispatcher

    from model import _jit, engine, fit, kernels, transitions

    seen = 0
    for mod in (kernels, transitions, engine, fit):
        digest = _jit.closure_digest(mod.__name__, os.path.abspath(mod.__file__))
        assert digest is not None and len(digest) == 64
        for name in dir(mod):
            disp = getattr(mod, name)
            if isinstance(disp, Dispatcher) and disp.__module__ == mod.__name__ and disp._cache.cache_path:
                stamp = disp._cache._cache_file._source_stamp
                assert isinstance(stamp, tuple) and stamp[-1] == digest, (mod.__name__, name, stamp)
                seen += 1
    assert seen > 30


def _closure(module: str) -> set[str]:
    import importlib

    from model import _jit

    mod = importlib.import_module(module)
    return {Path(p).name for p in _jit.import_closure(module, os.path.abspath(mod.__file__))}


def test_the_model_kernels_closure():
    """The phase kernels depend on what they import, not on the fit, the reference cycle or the
    optimiser; the engine imports the batch (its result type), hence the reference cycle."""
    kern = _closure("model.kernels")
    assert kern == {"kernels.py", "transitions.py", "anthropometry.py", "errors.py", "_jit.py"}
    assert _closure("model.transitions") == kern
    eng = _closure("model.engine")
    assert kern <= eng and "fit.py" not in eng and "optimize.py" not in eng and "periodic.py" not in eng
    assert "fit.py" in _closure("model.fit")


def _direct(tmp_path: Path, text: str) -> set[str] | str:
    from model import _jit

    pkg = tmp_path / "pk"
    (pkg / "sub").mkdir(parents=True, exist_ok=True)
    for name in ("__init__.py", "a.py", "b.py", "sub/__init__.py", "sub/c.py"):
        (pkg / name).touch()
    (pkg / "m.py").write_text(text)
    out = {}
    for fast in (True, False):
        _jit._direct_imports.cache_clear()
        got = _jit._direct_imports(str(pkg), "pk", str(pkg / "m.py"), fast)
        out[fast] = got if _jit.WHOLE in got else {os.path.relpath(p, pkg) for p in got}
    _jit._direct_imports.cache_clear()
    assert out[True] == out[False], out
    return "whole" if _jit.WHOLE in out[True] else out[True]


@pytest.mark.parametrize("text, expect", [
    ("from . import a\n", {"a.py"}),
    ("from .a import x\nfrom pk.b import y\n", {"a.py", "b.py"}),
    ("import pk.a as A\n", {"a.py"}),
    ("def f():\n    from . import (\n        b,  # later\n    )\n", {"b.py"}),
    ("if x: from .a import y\nz = 1; import pk.b as B\n", {"a.py", "b.py"}),
    ("from . \\\n   import a\n", {"a.py"}),
    ("from .sub import c\nfrom .sub.c import q\n", {"sub/c.py"}),
    ("from .sub import thing\n", {"sub/__init__.py"}),
    ("from . import NAME\n", {"__init__.py"}),  # a name of the package's namespace
    ("import numpy as np\nfrom numpy import pi\n", set()),
    ('"""from here on, import the\nimport of x"""\nfrom .a import (b,  # (\n c)\n', {"a.py"}),  # fast path falls back
    ("import pk\n", "whole"),  # the package object: every loaded module reachable
    ("import pk.a\n", "whole"),
    ("import importlib\nm = importlib.import_module('.a', 'pk')\n", "whole"),
    ("from .nosuch import x\n", "whole"),
])
def test_direct_imports(tmp_path, text, expect):
    assert _direct(tmp_path, text) == expect


def test_the_fast_import_scan_agrees_with_the_syntax_tree_on_every_repository_module():
    import ast
    from collections import Counter

    from model import _jit

    n = 0
    for pkg in ("model", "fusion", "ingest", "pipeline"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            src = path.read_bytes()
            fast = _jit._fast_import_nodes(src)
            if fast is None:  # it fell back to the syntax tree: nothing to compare
                continue
            full = _jit._full_import_nodes(src, str(path))
            # every real import found (a docstring's example may add one: a stricter stamp, never a missed one)
            missed = Counter(ast.dump(x) for x in full) - Counter(ast.dump(x) for x in fast)
            assert not missed, (path, missed)
            n += 1
    assert n > 40
