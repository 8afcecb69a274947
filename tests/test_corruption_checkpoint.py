"""The corruption suite of the yarn-relax checkpoint (formats/checkpoint.py), like
tests/test_corruption.py's of the stage files: every attribute and dataset deleted, retyped,
reshaped, set to NaN and inf, the version changed, the file truncated. The reader
(formats.checkpoint.read) refuses each with a SchemaError naming the file and the element, the
writer refuses a state that breaks the format before writing anything, and the command
(stitchmesh-yarn-relax --resume) refuses a sample with exit 2 naming both."""

from __future__ import annotations

import os
import shutil

import h5py
import numpy as np
import pytest

from conftest import run_tool, swatch_yarns
from stitchmesh.errors import SchemaError
from stitchmesh.formats import checkpoint

P, Q, K = 12, 20, 3                  # control points, contact samples, L-BFGS pairs
OPTIONAL = ("quiet_steps", "damping_scale")      # absent: 0 and 1


def state(rng: np.random.Generator) -> dict:
    """The arguments of checkpoint.write: a whole state with a contact list and L-BFGS pairs."""
    n = 3 * P
    return {"X": rng.normal(size=(P, 3)), "step": 4, "records": 4, "print_": "ab" * 32,
            "memory": {"s": rng.normal(size=(K, n)), "y": rng.normal(size=(K, n)),
                       "last_x": rng.normal(size=n), "last_g": rng.normal(size=n)},
            "quiet": 1, "neighbours": {"reference": rng.normal(size=(Q, 3)), "margin": 1.5},
            "damping_scale": 0.25}


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> str:
    path = str(tmp_path_factory.mktemp("checkpoint") / "run-checkpoint.h5")
    checkpoint.write(path, **state(np.random.default_rng(3)))
    return path


def test_the_written_checkpoint_reads_back_as_written(written):
    expect = state(np.random.default_rng(3))
    ck = checkpoint.read(written)
    assert (ck.step, ck.records, ck.quiet, ck.fingerprint) == (4, 4, 1, "ab" * 32)
    assert np.array_equal(ck.X, expect["X"]) and ck.damping_scale == 0.25
    assert np.array_equal(ck.neighbours["reference"], expect["neighbours"]["reference"])
    assert ck.neighbours["margin"] == 1.5
    for key, value in expect["memory"].items():
        assert np.array_equal(ck.lbfgs[key], value), key
    with h5py.File(written, "r") as fh:
        assert fh.attrs["schema"] == checkpoint.CHECKPOINT_SCHEMA
        assert fh.attrs["schema_version"] == checkpoint.CHECKPOINT_VERSION


def mutations(path: str) -> list[tuple[str, str]]:
    """(element, how) for every corruption of the checkpoint's attributes and datasets."""
    cases = []
    with h5py.File(path, "r") as fh:
        for name in fh.attrs:
            cases.append((f"attribute {name}", "retype"))
            if name not in OPTIONAL:
                cases.append((f"attribute {name}", "delete"))
            if isinstance(fh.attrs[name], (float, np.floating)):
                cases += [(f"attribute {name}", "nan"), (f"attribute {name}", "inf")]
        datasets = []
        fh.visititems(lambda name, obj: datasets.append(name)
                      if isinstance(obj, h5py.Dataset) else None)
        for name in datasets:
            cases += [(f"dataset {name}", how)
                      for how in ("delete", "retype", "integers", "reshape", "nan", "inf")]
    cases += [("attribute schema_version", "major 2"), ("attribute schema", "other")]
    return cases


def apply(path: str, case: tuple[str, str]) -> None:
    element, how = case
    kind, name = element.split(" ", 1)
    with h5py.File(path, "r+") as fh:
        if kind == "attribute":
            value = fh.attrs[name]
            if how == "delete":
                del fh.attrs[name]
            elif how == "retype":
                fh.attrs[name] = np.float64(3.5) if isinstance(value, str) else "three"
            elif how in ("nan", "inf"):
                fh.attrs[name] = np.nan if how == "nan" else np.inf
            else:
                fh.attrs[name] = "2.0.0" if how == "major 2" else "stitchmesh"
            return
        data = fh[name][()]
        del fh[name]
        if how == "delete":
            return
        if how == "retype":
            new = np.full(data.shape, b"x", dtype="S1")
        elif how == "integers":
            new = data.astype(np.int32)
        elif how == "reshape":
            new = data[..., :-1] if data.ndim == 2 else data[:, None]
        else:
            new = np.array(data)
            new.flat[new.size // 2] = np.nan if how == "nan" else np.inf
        fh.create_dataset(name, data=new)


def names_it(text: str, path: str, element: str) -> bool:
    """The refusal starts with the file and names the element: as its element, or (the
    L-BFGS arrays, refused as a pair: ``dataset lbfgs/s: has shape (3, 35) and lbfgs/y
    (3, 36)``) in its message."""
    first = text.splitlines()[0]
    name = element.split(" ", 1)[1]
    return first.startswith(f"{path}: {element}: ") or (
        first.startswith(f"{path}: dataset lbfgs/") and f" {name} " in first)


def test_every_corruption_is_refused_naming_the_file_and_the_element(written, tmp_path):
    cases = mutations(written)
    assert len(cases) > 40
    silent, unnamed = [], []
    for case in cases:
        bad = str(tmp_path / "bad-checkpoint.h5")
        shutil.copyfile(written, bad)
        apply(bad, case)
        try:
            checkpoint.read(bad)
            silent.append(case)
        except SchemaError as err:
            if not names_it(str(err), bad, case[0]):
                unnamed.append((case, str(err).splitlines()[0]))
    assert not silent, f"accepted: {silent}"
    assert not unnamed, unnamed


@pytest.mark.parametrize("case, phrase", [
    (("attribute schema_version", "major 2"), "this reader reads version 1.x"),
    (("dataset positions", "delete"), "is missing"),
    (("dataset positions", "reshape"), "not (rows, 3)"),
    (("dataset contact_reference", "integers"), "not floating-point"),
    (("dataset lbfgs/last_g", "reshape"), "not 1 axes"),
    (("dataset lbfgs/s", "nan"), "NaN"),
    (("attribute damping_scale", "inf"), "not a finite positive number"),
])
def test_the_refusal_says_what_is_wrong(written, tmp_path, case, phrase):
    bad = str(tmp_path / "bad-checkpoint.h5")
    shutil.copyfile(written, bad)
    apply(bad, case)
    with pytest.raises(SchemaError) as err:
        checkpoint.read(bad)
    assert phrase in str(err.value), str(err.value)


def test_a_truncated_checkpoint_is_refused_naming_the_file(written, tmp_path):
    raw = open(written, "rb").read()
    bad = str(tmp_path / "bad-checkpoint.h5")
    for size in (0, 8, 512, len(raw) // 2, len(raw) - 1):
        with open(bad, "wb") as fh:
            fh.write(raw[:size])
        with pytest.raises(SchemaError) as err:
            checkpoint.read(bad)
        assert str(err.value).startswith(f"{bad}: "), (size, str(err.value))


@pytest.mark.parametrize("change, element", [
    (lambda s: s.update(X=s["X"][:, :2]), "dataset positions"),
    (lambda s: s.update(X=s["X"].astype(np.int64)), "dataset positions"),
    (lambda s: s["X"].__setitem__((3, 1), np.nan), "dataset positions"),
    (lambda s: s.update(step=2.5), "attribute step"),
    (lambda s: s.update(print_=7), "attribute fingerprint"),
    (lambda s: s["memory"].update(last_x=np.full(3 * P, np.inf)), "dataset lbfgs/last_x"),
    (lambda s: s["memory"].pop("y"), "group lbfgs"),
    (lambda s: s["neighbours"].update(reference=np.zeros(Q)), "dataset contact_reference"),
    (lambda s: s["neighbours"].update(margin=np.nan), "attribute contact_margin"),
    (lambda s: s.update(damping_scale=-1.0), "attribute damping_scale"),
])
def test_the_writer_refuses_a_state_that_breaks_the_format(tmp_path, change, element):
    path = str(tmp_path / "run-checkpoint.h5")
    bad = state(np.random.default_rng(5))
    change(bad)
    with pytest.raises(SchemaError) as err:
        checkpoint.write(path, **bad)
    assert str(err.value).startswith(f"{path}: {element}: "), str(err.value)
    assert os.listdir(tmp_path) == []


SAMPLE = [("dataset positions", "nan"), ("attribute schema_version", "major 2"),
          ("dataset lbfgs/y", "delete")]


def test_resume_exits_2_naming_the_file_and_the_element(tmp_path):
    _, source = swatch_yarns(tmp_path)
    out = str(tmp_path / "r.h5")
    ck = str(tmp_path / "r-checkpoint.h5")
    n = 3 * 560
    rng = np.random.default_rng(9)
    good = {"s": rng.normal(size=(2, n)), "y": rng.normal(size=(2, n)),
            "last_x": rng.normal(size=n), "last_g": rng.normal(size=n)}
    for case in SAMPLE:
        checkpoint.write(ck, rng.normal(size=(560, 3)), 2, 0, "other", good)
        apply(ck, case)
        res = run_tool("stitchmesh-yarn-relax", source, "-o", out, "--resume")
        assert res.returncode == 2, (case, res.stderr)
        assert f"{ck}: {case[0]}: " in res.stderr and "Traceback" not in res.stderr, res.stderr
        assert not os.path.exists(out)
