"""Function length ceiling (issue 30 item 5): no function in stitchmesh's packages is longer
than MAX_LINES, except the few named in ALLOWED, each with the reason it is not split yet.

A function's length is ``end_lineno - lineno`` of its ``def`` node (decorators and the
docstring are counted, nested functions count towards their parent as well as themselves).
Run this file as a script to list every function over a limit::

    python tests/test_function_length.py [LIMIT]
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# The folders setup.py maps into the stitchmesh package.
PACKAGE_FOLDERS = ("stitchmesh", "formats", "numerics", "stages", "stitch_types", "patterns")

MAX_LINES = 100

# "path::qualified name" -> why it is still over MAX_LINES. Only remove entries: the count of
# long functions may only go down.
ALLOWED: dict[str, str] = {
}


def function_lengths(path: Path) -> list[tuple[str, int, int]]:
    """Every function and method in one file as (qualified name, first line, length in lines)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[str, int, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                found.append((name, child.lineno, child.end_lineno - child.lineno))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return found


def long_functions(limit: int, folders: tuple[str, ...] = PACKAGE_FOLDERS) -> dict[str, int]:
    """"path::name" -> length for every function longer than ``limit`` lines under ``folders``."""
    out: dict[str, int] = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            if any(part.startswith(".") or part == "__pycache__" for part in path.parts):
                continue
            rel = path.relative_to(ROOT).as_posix()
            for name, _, length in function_lengths(path):
                if length > limit:
                    out[f"{rel}::{name}"] = length
    return out


def test_no_function_over_the_ceiling() -> None:
    """Every function over MAX_LINES lines is named in ALLOWED."""
    over = long_functions(MAX_LINES)
    unexpected = {key: n for key, n in over.items() if key not in ALLOWED}
    assert not unexpected, f"functions over {MAX_LINES} lines: {unexpected}"


def test_allowlist_is_current() -> None:
    """Every ALLOWED entry still names a function over MAX_LINES (remove split ones)."""
    over = long_functions(MAX_LINES)
    stale = sorted(key for key in ALLOWED if key not in over)
    assert not stale, f"no longer over {MAX_LINES} lines, remove from ALLOWED: {stale}"


@pytest.mark.parametrize("source, expected", [
    ("def f():\n    return 1\n", [("f", 1, 1)]),
    ("class A:\n    def m(self):\n        x = 1\n        return x\n", [("A.m", 2, 2)]),
    ("def f():\n    def g():\n        pass\n    return g\n", [("f", 1, 3), ("f.g", 2, 1)]),
])
def test_function_lengths_counts_def_to_last_line(tmp_path: Path, source: str,
                                                  expected: list[tuple[str, int, int]]) -> None:
    """Length is end_lineno - lineno, methods and nested functions get qualified names."""
    path = tmp_path / "m.py"
    path.write_text(source, encoding="utf-8")
    assert function_lengths(path) == expected


if __name__ == "__main__":
    limit = int(sys.argv[1]) if len(sys.argv) > 1 else MAX_LINES
    everything = long_functions(limit, tuple(p.name for p in ROOT.iterdir()
                                             if p.is_dir() and not p.name.startswith(".")
                                             and p.name not in ("build", "stitchmesh.egg-info")))
    for key, length in sorted(everything.items(), key=lambda kv: -kv[1]):
        print(f"{length:5d}  {key}")
    print(f"{len(everything)} functions over {limit} lines")
