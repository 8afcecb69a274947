"""The shared package names no stage (issue 30 item 4): what a stage reads, writes, draws and
reports comes from its declaration (StageSpec), so a stage can be swapped or added without
editing stitchmesh/*.py. Every string constant of stitchmesh/*.py, docstrings aside (comments
are not constants), is scanned for the installed stages' names and their underscore forms.
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

from stitchmesh import registry

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "stitchmesh"

# (file, constant): strings that are a stage's name but do not name the stage
NOT_A_STAGE = {
    ("sweeps.py", "pattern"),        # the key of a pattern edit ({ op = "pattern", pattern = ... })
}



def stage_words() -> set[str]:
    """Every installed stage's name and its underscore form (``mesh-relax``, ``mesh_relax``)."""
    names = set(registry.stages())
    return names | {n.replace("-", "_") for n in names}


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring constants of a module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                out.add(id(body[0].value))
    return out


def names_a_stage(text: str, words: set[str]) -> bool:
    """True where ``text`` is a stage word, or holds one as a word of its own (between
    characters that are not letters, digits, ``_`` or ``-``): ``"yarn-gen.h5"``, ``"(label)"``
    and ``"mesh_relax_steps"`` do, ``"labelled-mesh"`` and ``"a pattern file"`` do not (a
    one-word name such as ``pattern`` counts only as the whole constant, being an English word
    too)."""
    if text in words:
        return True
    several = [w for w in words if "-" in w or "_" in w]
    return any(re.search(rf"(?<![A-Za-z0-9]){re.escape(w)}(?![A-Za-z0-9-])", text)
               for w in several)


def stage_constants(path: pathlib.Path, words: set[str]) -> set[tuple[str, str]]:
    """(file name, constant) for every non-docstring string constant of ``path`` that names a
    stage (f-strings are scanned part by part)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    skip = _docstrings(tree)
    return {(path.name, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in skip and names_a_stage(node.value, words)}


def test_the_scan_sees_the_stage_names_it_must():
    words = stage_words()
    assert {"remesh", "label", "tessellate", "pattern", "mesh-relax", "yarn-gen",
            "yarn-relax"} <= words
    assert names_a_stage("yarn-gen.h5", words)
    assert names_a_stage("use a stage such as (yarn-relax)", words)
    assert names_a_stage("mesh_relax_steps", words)
    assert names_a_stage("label", words)
    assert not names_a_stage("labelled-mesh", words)
    assert not names_a_stage("a pattern file", words)
    assert not names_a_stage("yarn-model", words)


def test_docstrings_are_skipped_and_code_strings_are_not(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('"""mesh-relax writes a stitch mesh."""\n\n'
                      'def f():\n    """yarn-gen."""\n    return "yarn-relax"  # tessellate\n',
                      encoding="utf-8")
    assert stage_constants(module, stage_words()) == {("m.py", "yarn-relax")}


def test_the_shared_package_names_no_stage():
    words = stage_words()
    found = set()
    for path in sorted(PACKAGE.glob("*.py")):
        found |= stage_constants(path, words)
    named = found - NOT_A_STAGE
    assert not named, ("stitchmesh/*.py names stages; take it from the declarations "
                       f"(StageSpec): {sorted(named)}")


@pytest.mark.parametrize("entry", sorted(NOT_A_STAGE))
def test_every_allowance_is_still_needed(entry):
    name, constant = entry
    assert entry in stage_constants(PACKAGE / name, stage_words()), \
        f"{name} no longer holds {constant!r}: remove it from the allowances"
