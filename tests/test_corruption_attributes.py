"""Attributes in every shape and type (issue 27, item 8). The cases are made from the schema's
own tables (formats.schema ROOT_ATTRIBUTE_TYPES, YARN_ATTRIBUTE_TYPES, RECORDED_PARAMETERS), so
an attribute added there is corrupted here without a new line: each one, in every file kind,
stored as an array (one element, two, 2-D, empty), a scalar of another type, NaN, inf, a huge
number, a boolean, bytes that are not UTF-8, an empty dataspace; stage_parameters' keys that
readers use in every wrong type. Each is refused by the reader with one message naming the file
and the attribute; a sample by every tool that reads the kind (info, export, render, the checks,
yarn-relax) with exit 2 and nothing written. Stitch types are checked against the catalog and
the face shapes by every stitch-mesh reader."""

from __future__ import annotations

import json
import os
import shutil

import h5py
import numpy as np
import pytest

from stitchmesh import interrupt
from stitchmesh.errors import SchemaError
from stitchmesh.formats import read_stage_file
from stitchmesh.formats.schema import (RECORDED_PARAMETERS, ROOT_ATTRIBUTE_TYPES,
                                       YARN_ATTRIBUTE_TYPES)
from test_corruption import build_files

STRING = h5py.string_dtype("utf-8")
GOOD = {"flag": 1, "names": ["a"]}      # what an absent attribute's arrays repeat


def _strings(values, shape) -> np.ndarray:
    return np.array(values, dtype=object).reshape(shape)


def shape_and_type_cases(good, kind: str) -> dict[str, object]:
    """name -> a value of the wrong shape or type for an attribute of ``kind`` whose intact
    value is ``good`` (arrays repeat the intact value: the shape alone is wrong)."""
    cases = {
        "float": np.float64(3.5), "nan": np.float64(np.nan), "inf": np.float64(np.inf),
        "huge": np.float64(1e300), "bool": np.bool_(True), "empty": np.zeros(0),
        "numbers": np.arange(3.0), "empty dataspace": h5py.Empty("f8"),
    }
    if kind in ("text", "json"):
        cases.update({"int": np.int64(7), "big int": np.int64(2 ** 62),
                      "not utf-8": np.bytes_(b"\xff\xfe"),
                      "array (1,)": _strings([good], (1,)), "array (2,)": _strings([good] * 2, (2,)),
                      "array (1, 1)": _strings([good], (1, 1))})
    elif kind == "flag":
        cases.update({"text": "1", "float one": np.float64(1.0), "two": np.int64(2),
                      "minus one": np.int64(-1), "big int": np.int64(2 ** 62),
                      "array (1,)": np.array([good], np.int32),
                      "array (2,)": np.array([good, good], np.int32),
                      "array (1, 1)": np.array([[good]], np.int32)})
    elif kind == "names":
        cases.update({"one string": str(good[0]), "int": np.int64(7),
                      "array (1, n)": _strings(list(good), (1, len(good))),
                      "integers": np.arange(len(good))})
    return cases


def parameter_cases() -> dict[str, str]:
    """stage_parameters texts that are not a JSON object, or whose keys that readers use are
    of the wrong type (RECORDED_PARAMETERS)."""
    cases = {"not json": "{not json", "a list": "[1, 2]", "a string": '"text"', "null": "null",
             "nested too deep": "[" * 100000 + "]" * 100000, "empty": ""}
    for key, (kind, low, high) in RECORDED_PARAMETERS.items():
        if kind == "int":
            wrong = {"text": '"abc"', "null": "null", "1e999": "1e999", "NaN": "NaN",
                     "-Infinity": "-Infinity", "true": "true", "2.5": "2.5", "below": str(low - 1),
                     "above": str(high + 1), "huge": "1" + "0" * 40, "a list": "[4]",
                     "an object": '{"a": 1}'}
        else:
            wrong = {"text": '"abc"', "null": "null", "numbers": "[1]", "nested": '[["a"]]',
                     "an object": '{"a": "b"}', "a number": "7"}
        cases.update({f"{key} {name}": f'{{"{key}": {text}}}' for name, text in wrong.items()})
    return cases


def cases_for(path: str) -> list[tuple[str, str, str, object]]:
    """(group, attribute, case name, value) of every corruption of the schema's attributes in
    the file at ``path``: every root attribute (present or not: an optional one added in the
    wrong type), and the yarn group's where the file has one."""
    out = []
    with h5py.File(path, "r") as fh:
        tables = [("/", fh.attrs, ROOT_ATTRIBUTE_TYPES)]
        if "yarns" in fh:
            tables.append(("/yarns", fh["yarns"].attrs, YARN_ATTRIBUTE_TYPES))
        for group, attrs, table in tables:
            for name, (kind, _) in table.items():
                good = attrs[name] if name in attrs else GOOD.get(kind, "x")
                if isinstance(good, bytes):
                    good = good.decode()
                if isinstance(good, np.ndarray):
                    good = [g.decode() if isinstance(g, bytes) else g for g in good.tolist()]
                for case, value in shape_and_type_cases(good, kind).items():
                    out.append((group, name, case, value))
                if kind == "json":
                    out += [(group, name, case, text) for case, text in parameter_cases().items()]
    return out


def corrupt(path: str, group: str, name: str, value) -> None:
    with h5py.File(path, "r+") as fh:
        attrs = fh[group].attrs
        if name in attrs:
            del attrs[name]
        if isinstance(value, np.ndarray) and value.dtype == object:
            attrs.create(name, value, dtype=STRING)
        else:
            attrs[name] = value


def element(group: str, name: str) -> str:
    return f"{group} attribute {name}"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return build_files(str(tmp_path_factory.mktemp("attributes")))


@pytest.mark.parametrize("kind", ["labelled", "stitch", "relaxed", "yarn"])
def test_every_schema_attribute_in_every_shape_and_type_is_one_refusal(files, tmp_path, kind):
    path = files[kind]
    read_stage_file(path)                                  # the intact file reads
    cases = cases_for(path)
    per_attribute = len(ROOT_ATTRIBUTE_TYPES) + (len(YARN_ATTRIBUTE_TYPES) if kind == "yarn" else 0)
    assert len({(g, n) for g, n, _, _ in cases}) == per_attribute
    accepted, unclear = [], []
    bad = str(tmp_path / "bad.h5")
    for group, name, case, value in cases:
        shutil.copyfile(path, bad)
        corrupt(bad, group, name, value)
        try:
            read_stage_file(bad)
            accepted.append((name, case))
        except SchemaError as err:
            lines = str(err).splitlines()
            if (not lines[0].startswith(f"{bad}: {element(group, name)}: ") or len(lines) != 2
                    or not lines[1].startswith("  fix: ")):
                unclear.append((name, case, str(err)))
    print(f"{kind}: {len(cases)} attribute corruptions, {len(cases) - len(accepted)} refused")
    assert not accepted, accepted
    assert not unclear, unclear[:5]


def test_the_cases_cover_every_type_the_tables_use():
    kinds = {k for k, _ in ROOT_ATTRIBUTE_TYPES.values()} | {k for k, _ in YARN_ATTRIBUTE_TYPES.values()}
    assert kinds == {"text", "json", "flag", "names"}
    for kind in kinds:
        assert len(shape_and_type_cases(GOOD.get(kind, "x"), kind)) >= 12
    assert {c.split()[0] for c in parameter_cases()} >= set(RECORDED_PARAMETERS)


def test_recorded_parameters_in_range_and_unknown_attributes_are_kept(files, tmp_path):
    """The refusals are of wrong types only: a samples value in range, a folder list, and an
    attribute the schema does not define (as an array: a writer's own) read, the last as a
    plain list a summary can print."""
    bad = str(tmp_path / "ok.h5")
    shutil.copyfile(files["yarn"], bad)
    corrupt(bad, "/", "stage_parameters", json.dumps({"samples": 64, "stitch_types": ["x"]}))
    corrupt(bad, "/", "comment", np.array([1.5, 2.5]))
    sf = read_stage_file(bad)
    assert sf.stage_parameters["samples"] == 64
    assert sf.attrs["comment"] == [1.5, 2.5]


# ---- every tool that reads the kind --------------------------------------------------------

def _tools(tmp_path) -> dict:
    """tool -> (main, arguments before the file, arguments after, what it would write)."""
    from stitchmesh import info, render
    from stitchmesh import export
    from stitchmesh.checks import __main__ as checks
    from stitchmesh.stages.yarn_relax import cli as yarn_relax

    out = str(tmp_path / "out")
    return {"stitchmesh-info": (info.main, [], []),
            "stitchmesh-export": (export.main, [], ["-o", out]),
            "stitchmesh-render": (render.main, [], ["-o", out + ".png", "--size", "32"]),
            "stitchmesh-checks": (checks.main, [], []),
            "stitchmesh-yarn-relax": (yarn_relax.main, [], ["-o", out + ".h5", "--set",
                                                            "max_steps=1", "--set", "history=false"])}


def run_main(main, args: list[str], capsys) -> tuple[int, str]:
    try:
        code = main(args)
    finally:
        interrupt.uninstall()
    return code, capsys.readouterr().err


def check_refused(tool: str, code: int, err: str, path: str, fragment: str, tmp_path) -> None:
    assert code == 2, (tool, code, err)
    assert "Traceback" not in err and "ambiguous" not in err, (tool, err)
    assert f"{path}: {fragment}" in err, (tool, fragment, err)
    assert sorted(os.listdir(tmp_path)) == ["scene"], (tool, os.listdir(tmp_path))


ARRAY_CASES = [("/", "schema", _strings(["stitchmesh"], (1,))),
               ("/", "vertex_parent_exact", np.array([1], np.int32)),
               ("/", "yarn_embedding_exact", np.array([1, 1], np.int32)),
               ("/yarns", "curve", _strings(["catmull-rom-uniform"], (1,))),
               ("/", "stage_parameters", '{"samples": "abc"}'),
               ("/", "stage_parameters", '{"samples": null}'),
               ("/", "stage_parameters", '{"samples": 1e999}')]


@pytest.mark.parametrize("group, name, value", ARRAY_CASES,
                         ids=[f"{n}-{i}" for i, (_, n, _) in enumerate(ARRAY_CASES)])
def test_every_reader_refuses_the_issues_attributes_before_writing(files, tmp_path, capsys,
                                                                   group, name, value):
    scene = tmp_path / "scene"
    scene.mkdir()
    bad = str(scene / "yarn-gen.h5")
    shutil.copyfile(files["yarn"], bad)
    corrupt(bad, group, name, value)
    for tool, (main, before, after) in _tools(tmp_path).items():
        target = str(scene) if tool == "stitchmesh-checks" else bad
        code, err = run_main(main, [*before, target, *after], capsys)
        check_refused(tool, code, err, bad, element(group, name), tmp_path)
        assert sorted(os.listdir(scene)) == ["yarn-gen.h5"], (tool, os.listdir(scene))


def _retype(path: str, face_names: dict[int, str] | None = None, every: str | None = None) -> None:
    """Give faces other stitch-type names: ``every`` renames the type of every face (a name the
    catalog lacks), ``face_names`` gives single faces a new type."""
    with h5py.File(path, "r+") as fh:
        g = fh["mesh"]
        names = [n.decode() if isinstance(n, bytes) else n for n in g["stitch_type_names"][()]]
        types = g["face_stitch_type"][()]
        if every is not None:
            names = [every] + [f"{every}{i}" for i in range(1, len(names))]
            types[:] = 0
        for face, name in (face_names or {}).items():
            if name not in names:
                names.append(name)
            types[face] = names.index(name)
        for key in ("stitch_type_names", "stitch_type_colours", "face_stitch_type"):
            if key in g:
                del g[key]
        g.create_dataset("stitch_type_names", data=np.array(names, dtype=object), dtype=STRING)
        g.create_dataset("face_stitch_type", data=types.astype(np.int16))


def _plain_face(path: str) -> int:
    sf = read_stage_file(path)
    shapes = np.flatnonzero((sf.mesh.face_bottom_count == 1) & (sf.mesh.face_top_count() == 1))
    return int(shapes[0])


@pytest.mark.parametrize("how", ["zzz on every face", "d12k on a 1-1 face"])
def test_every_stitch_mesh_reader_checks_types_against_the_catalog(files, tmp_path, capsys, how):
    scene = tmp_path / "scene"
    scene.mkdir()
    bad = str(scene / "yarn-gen.h5")
    shutil.copyfile(files["yarn"], bad)
    if how.startswith("zzz"):
        _retype(bad, every="zzz")
        face, fragment = 0, "/mesh face 0: stitch type 'zzz' of face 0 is not in the stitch-type"
    else:
        face = _plain_face(bad)
        _retype(bad, {face: "d12k"})
        fragment = f"/mesh face {face}: stitch type 'd12k' does not fit face {face}, which is 1-1"
    read_stage_file(bad)                        # the schema itself holds: only the catalog refuses
    for tool, (main, before, after) in _tools(tmp_path).items():
        target = str(scene) if tool == "stitchmesh-checks" else bad
        code, err = run_main(main, [*before, target, *after], capsys)
        check_refused(tool, code, err, bad, fragment, tmp_path)
        assert sorted(os.listdir(scene)) == ["yarn-gen.h5"], (tool, os.listdir(scene))


def test_a_type_from_a_folder_the_file_records_is_known_where_the_folder_is(files, tmp_path,
                                                                            capsys, monkeypatch):
    """A stitch type from the pattern stage's own stitch_types folder (recorded in the file,
    relative to pipeline.toml, where make runs) reads there; from elsewhere the refusal names
    the folder it could not find."""
    from stitchmesh import info

    (tmp_path / "types").mkdir()
    (tmp_path / "types" / "mine.toml").write_text(
        '[[stitch]]\nname = "bobble"\nbottom = 1\ntop = 1\ncolour = "#ff00ff"\n')
    bad = str(tmp_path / "pattern.h5")
    shutil.copyfile(files["stitch"], bad)
    face = _plain_face(bad)
    _retype(bad, {face: "bobble"})
    corrupt(bad, "/", "stage_parameters", json.dumps({"stitch_types": ["types"]}))
    monkeypatch.chdir(tmp_path)
    assert run_main(info.main, [bad], capsys)[0] == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    code, err = run_main(info.main, [bad], capsys)
    assert code == 2
    assert f"{bad}: /mesh face {face}: stitch type 'bobble'" in err
    assert "stitch-type folders not found from here (types)" in err
