"""Issue 15's room sizes, kept: no function in `model/` or `ingest/` longer than 100 lines and none
in the engine (`model/engine.py`) longer than 60, counted from its ``def`` line to its last line
(docstring included, decorators not), nested functions counted inside their parent and on their own."""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LIMITS = {"model": 100, "ingest": 100}
ENGINE_LIMIT = 60
# Functions over the limit while they are being split, with their size then, which may not grow
# (empty since session 7: every split is in).
KNOWN_OVER: dict[str, int] = {}


def function_sizes(package: str) -> dict[str, int]:
    """'path::name' → lines of every function (and method) of the package's modules."""
    out = {}
    for path in sorted((REPO / package).rglob("*.py")):
        rel = path.relative_to(REPO).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                key = f"{rel}::{node.name}"
                out[key] = max(out.get(key, 0), node.end_lineno - node.lineno + 1)
    return out


def test_no_function_in_model_or_ingest_over_100_lines():
    over = {}
    for package, limit in LIMITS.items():
        for key, n in function_sizes(package).items():
            allowed = KNOWN_OVER.get(key, limit)
            if n > allowed:
                over[key] = n
    assert not over, f"functions over the limit (split them): {over}"


def test_no_engine_function_over_60_lines():
    sizes = {k: n for k, n in function_sizes("model").items() if k.startswith("model/engine.py::")}
    assert sizes, "model/engine.py not found"
    over = {k: n for k, n in sizes.items() if n > ENGINE_LIMIT}
    assert not over, f"engine functions over {ENGINE_LIMIT} lines: {over}"


def test_the_counter_counts_def_line_to_last_line():
    """Hand count: the engine test above is 5 lines (its def line and four statements)."""
    me = function_sizes("tests")
    assert me["tests/test_house_function_sizes.py::test_no_engine_function_over_60_lines"] == 5
