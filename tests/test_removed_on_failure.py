"""formats.atomic.removed_on_failure, the one "a failed run leaves no output" block of the
seven stage commands (issue 30 item 3)."""

from __future__ import annotations

import os

import pytest

from stitchmesh import interrupt
from stitchmesh.errors import SchemaError, StitchMeshError
from stitchmesh.formats.atomic import remove_files, removed_on_failure


def made(folder, *names) -> list[str]:
    paths = [str(folder / n) for n in names]
    for p in paths:
        with open(p, "w") as fh:
            fh.write("x")
    return paths


@pytest.mark.parametrize("exc", [RuntimeError("boom"), SchemaError("bad", path="in.h5"),
                                 KeyboardInterrupt(), interrupt.Interrupted(15)])
def test_any_failure_inside_removes_the_listed_paths(tmp_path, exc):
    out, side = made(tmp_path, "out.h5", "out.bcc")
    other, = made(tmp_path, "other.h5")
    with pytest.raises(type(exc)) as caught:
        with removed_on_failure(out, side, str(tmp_path / "never-made.obj")):
            raise exc
    assert caught.value is exc                         # raised again, unchanged
    assert os.listdir(tmp_path) == ["other.h5"] and os.path.exists(other)


def test_success_keeps_the_paths(tmp_path):
    out, = made(tmp_path, "out.h5")
    with removed_on_failure(out, str(tmp_path / "never-made.h5")):
        pass
    assert os.listdir(tmp_path) == ["out.h5"]


def test_a_path_never_made_is_fine(tmp_path):
    with pytest.raises(ValueError):
        with removed_on_failure(str(tmp_path / "a.h5"), str(tmp_path / "sub" / "b.h5")):
            raise ValueError("no output made yet")
    remove_files(str(tmp_path / "c.h5"))
    assert os.listdir(tmp_path) == []


def test_on_and_unless_choose_the_failures_that_remove(tmp_path):
    """yarn-relax: the output goes on any failure but an interruption; the checkpoint only on
    a refusal (a StitchMeshError)."""
    def run(exc):
        out, ck = made(tmp_path, "r.h5", "r-checkpoint.h5")
        with pytest.raises(type(exc)):
            with removed_on_failure(out, unless=(interrupt.Interrupted,)), \
                    removed_on_failure(ck, on=(StitchMeshError,)):
                raise exc
        return sorted(os.listdir(tmp_path))

    assert run(interrupt.Interrupted(2)) == ["r-checkpoint.h5", "r.h5"]
    assert run(SchemaError("diverges")) == []
    assert run(MemoryError()) == ["r-checkpoint.h5"]
