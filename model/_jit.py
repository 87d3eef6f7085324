"""The model's compile policy: ``njit`` as numba's, with one type specialisation per argument types.

Why (issue 12, the one-time compile; measured by benchmarks/compile_profile.py): numba compiles a
jitted function again for every distinct tuple of argument types it is called with from other
jitted code, and a constant at the call site (``solve_dense(A, x, 5)``, ``ds_solve_kernel(..., False,
...)``) is typed as ``Literal[int](5)`` / ``Literal[bool](False)``: each constant value got its own
full compile (type inference, lowering, LLVM), e.g. ``ds_solve_kernel`` 5 times (≈ 8 CPU-s each) and
``ss_rhs_kernel`` 4 times in a cold ``ppclmp run``. `njit` here types a call from compiled code with
the literal's plain type (``int64``, ``bool``), as a call from Python already is, so every function
is compiled once per (non-literal) argument types; an argument left at its default is typed as
the default's type (``sk=SK_OFF`` omitted and passed give one specialisation, not two). The compiled code computes the same: a literal
only let numba prune branches that are not taken and fold constants (no floating-point change: no
fastmath anywhere).

Use it as numba's: ``from ._jit import njit`` then ``@njit(cache=True)`` (every option is passed on).

The on-disk cache (``cache=True``): numba stamps a cached function with its OWN source file only
(modification time and size), but a cached caller holds the machine code of every jitted callee
(inlined or linked) and the compile-time values of the globals it reads, from other files too
(kernels.py, transitions.py, this policy). So a change in those files alone (a ``git pull``) left
e.g. engine.py's cached functions computing the old physics. Here each cached function's stamp is
numba's own stamp plus `closure_digest`: sha256 over its module's file and every module of its
package that the module imports, transitively (`import_closure`: the ``import`` statements parsed
with `ast`, anywhere in each file), this file and the numba/llvmlite versions. A jitted function
reaches globals only through its module's namespace: a callee, a constant or a module object
(``K.f``) bound there comes from a module it imports, so the closure holds all the code and values
it can compile in. A change in a module outside the closure (e.g. model/fit.py for the kernels)
leaves the function cached; a statement that binds the package object itself (``import model``,
``import model.x`` without ``as``: every loaded module is then reachable) or a dynamic import
(``importlib.import_module``, ``__import__``) makes the closure the whole package. Nothing else
changes (where numba caches, ``NUMBA_CACHE_DIR``, no cache, ``NUMBA_DISABLE_JIT``).
"""
from __future__ import annotations

import ast
import functools
import hashlib
import inspect
import os
import re
import sys

import llvmlite
import numba
from numba import njit as _numba_njit
from numba.core import types
from numba.core.caching import CompileResultCacheImpl, FunctionCache
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.registry import CPUDispatcher
from numba.core.typing.typeof import Purpose, typeof
from numba.core.untyped_passes import InlineInlinables

__all__ = ["njit", "closure_digest", "import_closure"]


class OneSpecDispatcher(CPUDispatcher):
    """A CPUDispatcher whose calls from compiled code are typed without literal argument types."""

    def get_call_template(self, args, kws):
        args = tuple(types.unliteral(a) for a in args)
        kws = {k: types.unliteral(v) for k, v in kws.items()}
        _, args = self._compiler.fold_argument_types(args, kws)  # keywords and defaults in place
        # an argument left at its default is typed as its value's type (not Omitted(default)): one
        # specialisation whether or not a caller passes it
        args = tuple(_plain(a) for a in args)
        return super().get_call_template(args, {})


def _plain(t):
    if isinstance(t, types.Omitted):
        try:
            v = typeof(t.value, Purpose.argument)
        except ValueError:
            return t
        return t if v is None or isinstance(v, types.PyObject) else types.unliteral(v)
    return t


def _package_root(module: str, path: str) -> tuple[str, str] | None:
    """(top package name, its folder) of the module `module` whose file is `path`; None where the
    module is not in a package on disk (a script, ``__main__``, a zip import)."""
    parts = module.split(".")
    is_pkg = os.path.basename(path) == "__init__.py"
    if (len(parts) < 2 and not is_pkg) or not os.path.isfile(path):
        return None
    folder = os.path.dirname(os.path.abspath(path))
    for _ in range(len(parts) - (1 if is_pkg else 2)):  # model/a/b.py -> model/
        folder = os.path.dirname(folder)
    if os.path.basename(folder) != parts[0] or not os.path.isfile(os.path.join(folder, "__init__.py")):
        return None
    return parts[0], folder


def _module_file(root: str, dotted: list[str]) -> str | None:
    """The file of package module ``top.<dotted>`` (a ``.py`` or a subpackage's ``__init__.py``)."""
    base = os.path.join(root, *dotted)
    for cand in (base + ".py", os.path.join(base, "__init__.py")):
        if os.path.isfile(cand):
            return cand
    return None


WHOLE = "*"  # an import this parser cannot resolve to files: the whole package is depended on

# Every import statement starts a logical line (so a physical line, after indentation) or follows a
# ``;`` or a compound statement's ``:`` on its line, and between ``from`` and ``import`` there are
# only dots, names, blanks and backslash continuations: this finds a superset of them in the bytes.
_CANDIDATE = re.compile(rb"(?:^[ \t]*|[:;][ \t]*)(from\b(?:[ \t.\w\x80-\xff]|\\\r?\n)*?\bimport\b|import\b)", re.M)
_DYNAMIC = (b"import_module", b"__import__")


def _fast_import_nodes(src: bytes) -> list | None:
    """The import statements of module source `src` without parsing all of it (a full `ast.parse`
    of the package's 8,000 lines costs ≈ 0.2 CPU-s per process): each candidate (`_CANDIDATE`) is
    cut to the end of its logical line (brackets counted, backslash continuations followed) and
    parsed alone. A candidate that does not parse (prose in a docstring, a bracket in a comment),
    or a dynamic import in the text, gives None: the caller parses the whole file. A candidate in
    a string that happens to parse as an import can only add a module (a stamp that is stricter
    than needed, never one that misses a dependency)."""
    if any(d in src for d in _DYNAMIC):
        return None
    nodes = []
    for m in _CANDIDATE.finditer(src):
        start = m.start(1)
        end, depth = start, 0
        while True:
            nl = src.find(b"\n", end)
            line = src[end:] if nl < 0 else src[end:nl]
            depth += line.count(b"(") - line.count(b")")
            end = len(src) if nl < 0 else nl + 1
            if nl < 0 or (depth <= 0 and not line.rstrip(b"\r").endswith(b"\\")):
                break
        try:
            tree = ast.parse(src[start:end])
        except SyntaxError:
            return None
        if tree.body and isinstance(tree.body[0], (ast.Import, ast.ImportFrom)):
            nodes.append(tree.body[0])
        else:
            return None  # `import`/`from` starting a statement that is no import: prose, parse it all
    return nodes


def _full_import_nodes(src: bytes, path: str) -> list:
    """Every import statement and dynamic-import call (``importlib.import_module``, ``__import__``)
    of module source `src`, from its whole syntax tree."""
    out = []
    for node in ast.walk(ast.parse(src, filename=path)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        elif isinstance(node, ast.Call):
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else fn.id if isinstance(fn, ast.Name) else None
            if name in ("import_module", "__import__"):
                out.append(node)
    return out


@functools.lru_cache(maxsize=None)
def _direct_imports(root: str, top: str, path: str, fast: bool = True) -> frozenset[str]:
    """The package modules (files) that module file `path` imports anywhere in its text (module
    level, functions, ``if``/``try`` blocks alike: every ``import`` and ``from ... import``), or
    {WHOLE} where it binds the package itself (``import top``, ``import top.x`` without ``as``:
    every loaded module is reachable as ``top.<name>``) or imports dynamically
    (``importlib.import_module``, ``__import__``). `fast`: `_fast_import_nodes` where it can."""
    rel = os.path.relpath(path, root)[:-3].split(os.sep)  # model/a/b.py -> ["a", "b"]
    pkg_parts = rel[:-1]  # the package that this module's relative imports start from
    with open(path, "rb") as f:
        src = f.read()
    nodes = _fast_import_nodes(src) if fast else None
    if nodes is None:
        nodes = _full_import_nodes(src, path)
    found: set[str] = set()

    def add(dotted: list[str], names=()) -> None:
        target = _module_file(root, dotted) if dotted else os.path.join(root, "__init__.py")
        if target is None:
            found.add(WHOLE)
            return
        bare = []  # names that are not submodules come from the target's namespace
        for n in names:
            sub = _module_file(root, dotted + [n]) if n != "*" else None
            if sub is not None:
                found.add(sub)
            else:
                bare.append(n)
        if bare or not names:
            found.add(target)

    for node in nodes:
        if isinstance(node, ast.Import):
            for a in node.names:
                mod = a.name.split(".")
                if mod[0] != top:
                    continue
                if a.asname is None or len(mod) == 1:
                    found.add(WHOLE)  # `import top[.x]` binds the package object
                else:
                    add(mod[1:])
        elif isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names]
            if node.level:
                if node.level - 1 > len(pkg_parts):
                    found.add(WHOLE)
                    continue
                base = pkg_parts[:len(pkg_parts) - (node.level - 1)]
            elif node.module and node.module.split(".")[0] == top:
                base = []
            else:
                continue
            mod = node.module.split(".") if node.module else []
            if not node.level:
                mod = mod[1:]
            add(base + mod, names)
        else:  # a dynamic import
            found.add(WHOLE)
    found.discard(path)
    return frozenset(found)


def _package_files(root: str) -> list[str]:
    out = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if os.path.isfile(os.path.join(folder, d, "__init__.py")))
        out += [os.path.join(folder, n) for n in files if n.endswith(".py")]
    return out


def import_closure(module: str, path: str) -> list[str] | None:
    """The files of module `module` (file `path`) and of every module of its package that it
    imports, transitively (`_direct_imports`), sorted; the whole package's ``*.py`` where one of
    them binds the package or imports dynamically. None where `module` is not in a package on disk."""
    where = _package_root(module, path)
    if where is None:
        return None
    top, root = where
    path = os.path.abspath(path)
    seen, todo = {path}, [path]
    while todo:
        deps = _direct_imports(root, top, todo.pop())
        if WHOLE in deps:
            return sorted(_package_files(root))
        for d in deps - seen:
            seen.add(d)
            todo.append(d)
    return sorted(seen)


@functools.lru_cache(maxsize=None)
def closure_digest(module: str, path: str) -> str | None:
    """sha256 (hex) over the relative names and bytes of `import_closure(module, path)`, of this
    file and of the numba and llvmlite versions; once per module and process. None where the
    module is not a file in a package on disk or a file cannot be read (a zip import, a frozen
    executable): numba's own stamp is used alone there."""
    h = hashlib.sha256(f"numba {numba.__version__} llvmlite {llvmlite.__version__}\n".encode())
    try:
        files = import_closure(module, path)
        if files is None:
            return None
        root = _package_root(module, path)[1]
        for name in files:
            with open(name, "rb") as f:
                data = f.read()
            h.update(f"{os.path.relpath(name, root)} {len(data)}\n".encode())
            h.update(data)
        with open(__file__, "rb") as f:  # the policy, also for another package's functions
            h.update(f.read())
    except (OSError, SyntaxError, ValueError):
        return None
    return h.hexdigest()


class _PackageStampLocator:
    """numba's cache locator for a function (where its cache lives: unchanged), whose source stamp
    also holds its module's `closure_digest`."""

    def __init__(self, locator, digest: str):
        self._locator, self._digest = locator, digest

    def get_source_stamp(self):
        return (self._locator.get_source_stamp(), self._digest)

    def __getattr__(self, name):
        return getattr(self._locator, name)


class _PackageCacheImpl(CompileResultCacheImpl):
    def __init__(self, py_func):
        super().__init__(py_func)  # numba's locator chain; raises as numba does when none fits
        digest = None if getattr(sys, "frozen", False) else closure_digest(
            py_func.__module__, os.path.abspath(inspect.getfile(py_func)))
        if digest is not None and hasattr(self._locator, "_py_file"):  # a file-backed locator
            self._locator = _PackageStampLocator(self._locator, digest)


class PackageFunctionCache(FunctionCache):
    """numba's FunctionCache, invalidated by any change in the function's module or in a module of
    its package that it imports, transitively (`closure_digest`)."""

    _impl_class = _PackageCacheImpl


def _one_spec(disp):
    if type(disp) is CPUDispatcher:  # NUMBA_DISABLE_JIT gives the plain function back
        disp.__class__ = OneSpecDispatcher
        if type(disp._cache) is FunctionCache:  # cache=True with a cache folder (not NullCache: no cache)
            disp._cache = PackageFunctionCache(disp.py_func)
    return disp


# Callers run once per phase transition (impacts, foot slap, lock events, phase starts), not per
# right-hand side or step: an ``inline='always'`` callee is called there, not inlined (numba then
# compiles it once on its own instead of typing and lowering its body again at every such call site).
COLD_CALLERS = frozenset({
    "ds_impact_kernel", "ds_impact_knee_kernel", "ds_foot_slap_kernel", "ds_foot_slap_knee_kernel",
    "hs_impact_kernel", "swing_knee_impact_kernel", "stance_knee_lock_kernel", "toe_off_kernel",
    "_cycle_start", "_record_t4",
    # the phase starts and event effects (once per event; transitions.py since the effects-once refactor)
    "ss_start", "ss_effect", "heel_strike_effect", "ds_start", "ds_effect",
})


class CallNotInlineCompiler(CompilerBase):
    """numba's nopython pipeline without its ``inline='always'`` pass (`InlineInlinables`): the
    pipeline of `COLD_CALLERS`, whose calls of ``inline='always'`` functions stay calls (numba
    compiles such a callee once on its own, as for any jitted callee)."""

    def define_pipelines(self):
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.passes = [(p, d) for p, d in pm.passes if p is not InlineInlinables]
        pm.finalize()
        return [pm]


def _options(f, kws: dict) -> dict:
    if getattr(f, "__name__", None) in COLD_CALLERS and "pipeline_class" not in kws:
        return {**kws, "pipeline_class": CallNotInlineCompiler}
    return kws


def njit(*args, **kws):
    """numba.njit (same arguments), returning a `OneSpecDispatcher`; a function named in
    `COLD_CALLERS` is compiled with `CallNotInlineCompiler` (its ``inline='always'`` callees called,
    not inlined; everywhere else they are inlined as numba does).

    Why not numba's inline cost model (a callable ``inline=``, session 6): numba then runs the
    callee's front end (bytecode to IR) at every call site only to ask the model, before it inlines
    (which runs it once more), for a decision that depends on the caller's name alone. The gain is
    small: the ``inline_inlinables`` pass of a cold ``ppclmp run`` 11.0 vs 11.6 CPU-s (one run
    each, load 4-6; benchmarks/compile_profile.py --passes)."""
    if args and callable(args[0]):  # njit(f) or njit(f, **options)
        f = args[0]
        return _one_spec(_numba_njit(*args[1:], **_options(f, kws))(f))
    # njit(**options) or njit(signature(s), **options): a decorator
    return lambda f: _one_spec(_numba_njit(*args, **_options(f, kws))(f))
