"""A corruption suite for every kind of file the stages write: every dataset and root attribute
deleted, retyped, reshaped, set to NaN, inf and out of range (tests/test_corruption_attributes.py
adds every attribute in every shape and type). Each corrupted file is refused by
the reader every tool uses (SchemaError naming the dataset or attribute), and a sample of them
by every command-line tool that reads that kind, with exit 2 and that name."""

from __future__ import annotations

import os
import shutil

import h5py
import numpy as np
import pytest

from conftest import run_tool
from stitchmesh import registry
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import SchemaError
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import (KIND_LABELLED, KIND_STITCH, KIND_YARN, OPTIONAL_DATASETS,
                                     provenance)
from stitchmesh.numerics import generators
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.mesh_relax.kernel import relax
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.yarn_gen.kernel import face_models, generate

ROOT_VALUES = {"schema": "other", "schema_version": "9.0.0", "kind": "quilt",
               "stage_parameters": "{not json", "units": "furlongs"}


def build_files(folder) -> dict[str, str]:
    """A labelled mesh, a patterned stitch mesh with cables, a relaxed one, and the yarns of
    the patterned one."""
    v, o, c = generators.sheet(0.6, 0.5, columns=3, rows=2)
    lm = label_mesh(v, o, c, registry.stage_defaults("label")).mesh
    files = {"labelled": os.path.join(folder, "label.h5"),
             "stitch": os.path.join(folder, "pattern.h5"),
             "relaxed": os.path.join(folder, "mesh-relax.h5"),
             "yarn": os.path.join(folder, "yarn-gen.h5")}
    write_stage_file(files["labelled"], StageFile(KIND_LABELLED, lm,
                                                  provenance("label", {}, "gen", "m")))
    res = tessellate(lm, (0.05, 0.05), registry.stage_defaults("tessellate"))
    catalog = load_catalog()
    pat = run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "braid-cable",
                                                "tiling": "partial"}], catalog,
                    PatternLibrary(catalog))
    assert (pat.mesh.edge_cable_shift != 0).any()
    write_stage_file(files["stitch"], StageFile(KIND_STITCH, pat.mesh,
                                                provenance("pattern", {}, "t", "m"),
                                                pat.input_mesh))
    out = relax(pat.mesh, pat.input_mesh, dict(registry.stage_defaults("mesh-relax"), max_steps=3))
    relaxed = out.relaxed_mesh(pat.mesh)
    write_stage_file(files["relaxed"], StageFile(KIND_STITCH, relaxed, provenance(
        "mesh-relax", {}, "p", "m", vertices_exact=False), pat.input_mesh))
    models, face_model = face_models(pat.mesh, catalog)
    yarns = generate(pat.mesh, models, face_model, 0.004)
    attrs = dict(provenance("yarn-gen", {}, "p", "m"), yarn_embedding_exact=np.int32(1))
    write_stage_file(files["yarn"], StageFile(KIND_YARN, pat.mesh, attrs, pat.input_mesh, yarns))
    return files


def mutations(path: str) -> list[tuple]:
    """(name, how) for every applicable corruption of the file's datasets and attributes."""
    cases = []
    with h5py.File(path, "r") as fh:
        for key in fh.attrs:
            if key in ROOT_VALUES:
                cases.append((key, "value"))
            if key not in ("input_sha256", "scene", "vertex_parent_exact",
                           "yarn_embedding_exact"):   # optional
                cases.append((key, "delete"))
            cases.append((key, "retype"))    # (the flags too: text where 0 or 1 belongs)
        for group in ("mesh", "input_mesh", "yarns"):
            if group not in fh:
                continue
            for name, ds in fh[group].items():
                full = f"/{group}/{name}"
                if name not in OPTIONAL_DATASETS:
                    cases.append((full, "delete"))
                cases += [(full, "retype"), (full, "reshape")]
                if ds.dtype.kind == "f":
                    cases += [(full, "nan"), (full, "inf"), (full, "huge")]
                elif ds.dtype.kind in "iu" and ds.size and name != "stitch_type_colours":
                    cases += [(full, "huge")]          # (any uint8 is a colour)
                    if ds.dtype.kind == "i":
                        cases.append((full, "negative"))
    return cases


def apply(path: str, case: tuple) -> None:
    name, how = case
    with h5py.File(path, "r+") as fh:
        if name in fh.attrs:
            if how == "delete":
                del fh.attrs[name]
            elif how == "retype":
                fh.attrs[name] = np.float64(3.5) if isinstance(fh.attrs[name], (str, bytes)) \
                    else "three and a half"
            else:
                fh.attrs[name] = ROOT_VALUES[name]
            return
        data = fh[name][()]
        if how == "delete":
            del fh[name]
            return
        if how == "retype":
            new = (np.full(data.shape, b"x", dtype="S1") if data.dtype.kind != "O"
                   else np.zeros(data.shape, dtype=np.float64))
        elif how == "reshape":
            new = data[:-1] if len(data) > 1 else np.concatenate([data, data])
            if name.endswith("stitch_type_names"):
                new = np.array([b"k"], dtype=object)[:0]
        else:
            new = np.array(data)
            if how == "nan":
                new.flat[len(new.flat) // 2] = np.nan
            elif how == "inf":
                new.flat[len(new.flat) // 2] = np.inf
            elif how == "negative":
                new.flat[len(new.flat) // 2] = -7
            elif new.dtype.kind == "f":
                new.flat[len(new.flat) // 2] = 1e300
            else:
                new.flat[len(new.flat) // 2] = np.iinfo(new.dtype).max
        del fh[name]
        if new.dtype.kind == "O":
            fh.create_dataset(name, data=new, dtype=h5py.string_dtype())
        else:
            fh.create_dataset(name, data=new)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return build_files(str(tmp_path_factory.mktemp("corruption")))


def expected_fragment(case: tuple) -> str:
    """What the refusal must name: the attribute, the dataset (structural damage), or the
    group and element (a value out of range: ``/mesh vertex 7``, ``/input_mesh/vertices``)."""
    name, how = case
    if not name.startswith("/"):
        return f"attribute {name}"
    group, _, dataset = name[1:].partition("/")
    return f"/{group}/{dataset}" if how in ("delete", "retype") else f"/{group}"


def names_it(text: str, fragment: str) -> bool:
    import re

    return re.search(rf"(^|[\s:(]){re.escape(fragment)}([/ ,:)\[]|$)", text) is not None


@pytest.mark.parametrize("kind", ["labelled", "stitch", "relaxed", "yarn"])
def test_every_corruption_is_refused_naming_what_is_wrong(files, tmp_path, kind):
    path = files[kind]
    read_stage_file(path)                                  # the intact file reads
    cases = mutations(path)
    assert len(cases) > 60
    silent, unnamed = [], []
    for case in cases:
        bad = str(tmp_path / "bad.h5")
        shutil.copyfile(path, bad)
        apply(bad, case)
        try:
            read_stage_file(bad)
            silent.append(case)
        except SchemaError as err:
            if not names_it(str(err), expected_fragment(case)):
                unnamed.append((case, str(err).splitlines()[0]))
    print(f"{kind}: {len(cases)} corruptions, {len(cases) - len(silent)} refused")
    assert not silent, f"accepted: {silent}"
    assert not unnamed, unnamed


READERS = {"labelled": ["stitchmesh-info", "stitchmesh-export", "stitchmesh-tessellate"],
           "stitch": ["stitchmesh-info", "stitchmesh-export", "stitchmesh-pattern",
                      "stitchmesh-mesh-relax", "stitchmesh-render"],
           "relaxed": ["stitchmesh-info", "stitchmesh-mesh-relax"],
           "yarn": ["stitchmesh-info", "stitchmesh-export", "stitchmesh-render"]}
SAMPLE = {"labelled": [("/mesh/edge_label", "huge"), ("units", "value")],
          "stitch": [("/mesh/vertex_parent_weights", "nan"), ("stage_parameters", "value"),
                     ("/mesh/face_row", "delete")],
          "relaxed": [("/mesh/face_stretch_area", "inf")],
          "yarn": [("/yarns/point_position", "nan"), ("/yarns/point_loop", "huge")]}


@pytest.mark.parametrize("kind", sorted(SAMPLE))
def test_every_tool_that_reads_the_kind_exits_2_naming_the_damage(files, tmp_path, kind):
    for case in SAMPLE[kind]:
        bad = str(tmp_path / "bad.h5")
        shutil.copyfile(files[kind], bad)
        apply(bad, case)
        for tool in READERS[kind]:
            args = [bad]
            if tool == "stitchmesh-tessellate":
                args += ["--stitch-size", "0.05", "0.05"]
            if tool not in ("stitchmesh-info", "stitchmesh-export", "stitchmesh-render"):
                args += ["-o", str(tmp_path / "out.h5")]
            if tool == "stitchmesh-render":
                args += ["-o", str(tmp_path / "out.png")]
            res = run_tool(tool, *args)
            assert res.returncode == 2, (tool, case, res.stderr)
            assert bad in res.stderr and "Traceback" not in res.stderr, (tool, res.stderr)
            assert names_it(res.stderr, expected_fragment(case)), (tool, case, res.stderr)
            assert not os.path.exists(tmp_path / "out.h5") and not os.path.exists(tmp_path / "out.png")


@pytest.mark.parametrize("attribute", ["curve", "yarn_kind_names", "point_role_names"])
def test_damaged_yarn_group_attributes_are_refused(files, tmp_path, attribute):
    for how in ("delete", "retype"):
        bad = str(tmp_path / "bad.h5")
        shutil.copyfile(files["yarn"], bad)
        with h5py.File(bad, "r+") as fh:
            if how == "delete":
                del fh["yarns"].attrs[attribute]
            else:
                fh["yarns"].attrs[attribute] = np.float64(2.5)
        with pytest.raises(SchemaError, match=f"/yarns attribute {attribute}"):
            read_stage_file(bad)
