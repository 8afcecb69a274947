"""Stitch-mesh and yarn-model files: round trip and validation of their fields."""

from __future__ import annotations

import copy

import h5py
import numpy as np
import pytest

from conftest import GENERATED, label_params
from stitchmesh.errors import SchemaError
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_STITCH, KIND_YARN, provenance
from stitchmesh.formats.vtk import faces_grid
from stitchmesh.numerics.mvc import mean_value_coordinates, polygon_plane_coordinates
from stitchmesh.stages.label.kernel import label_mesh


def stitch_file(with_yarns: bool = False) -> StageFile:
    """The labelled tube as its own 'stitch mesh': each vertex takes its first face as parent,
    with mean value coordinates computed there."""
    m = label_mesh(*GENERATED["tube"](), label_params()).mesh
    s = copy.deepcopy(m)
    s.face_stitch_type = (s.face_row % 2).astype(np.int16)
    s.stitch_type_names = ["k", "p"]
    s.face_parent = np.arange(s.n_faces)
    parent = np.full(s.n_vertices, -1)
    faces_of = s.slot_faces()
    for slot in range(len(s.face_vertices) - 1, -1, -1):
        parent[s.face_vertices[slot]] = faces_of[slot]
    weights = []
    for v, f in enumerate(parent):
        corners = s.face_vertices[s.face_offsets[f]:s.face_offsets[f + 1]]
        uv = polygon_plane_coordinates(s.vertices[corners])
        weights.append(mean_value_coordinates(uv, uv[list(corners).index(v)][None])[0])
    s.vertex_parent_face = parent
    s.vertex_parent_offsets = np.concatenate([[0], np.cumsum([len(w) for w in weights])])
    s.vertex_parent_weights = np.concatenate(weights)
    yarns = None
    attrs = provenance("test", {}, "t", "m")
    if with_yarns:                      # the yarns yarn-gen makes on it, embedding checked
        from stitchmesh.catalog import load_catalog
        from stitchmesh.stages.yarn_gen.kernel import face_models, generate

        models, face_model = face_models(s, load_catalog())
        yarns = generate(s, models, face_model, 0.01)
        attrs["yarn_embedding_exact"] = np.int32(1)
    kind = KIND_YARN if with_yarns else KIND_STITCH
    return StageFile(kind, s, attrs, input_mesh=m, yarns=yarns)


@pytest.mark.parametrize("with_yarns", [False, True])
def test_stitch_and_yarn_files_round_trip(tmp_path, with_yarns):
    sf = stitch_file(with_yarns)
    path = str(tmp_path / "s.h5")
    write_stage_file(path, sf)
    back = read_stage_file(path)
    assert back.kind == sf.kind
    assert back.mesh.stitch_type_names == ["k", "p"]
    for name, value in sf.mesh.array_items():
        assert np.array_equal(np.asarray(getattr(back.mesh, name)), np.asarray(value)), name
    assert np.array_equal(back.input_mesh.face_vertices, sf.input_mesh.face_vertices)
    if with_yarns:
        for name in ("point_position", "point_weights", "point_loop", "yarn_closed",
                     "yarn_kind"):
            assert np.array_equal(getattr(back.yarns, name), getattr(sf.yarns, name)), name
    from stitchmesh.info import summary

    info = summary(back)
    assert info["mesh"]["stitch_types"] == {"k": int((sf.mesh.face_row % 2 == 0).sum()),
                                            "p": int((sf.mesh.face_row % 2 == 1).sum())}
    assert "input_mesh" in info and ("yarns" in info) == with_yarns
    grid = faces_grid(back.mesh)
    assert grid.GetCellData().GetArray("stitch_type") is not None
    assert grid.GetFieldData().GetAbstractArray("stitch_type_names").GetValue(1) == "p"


@pytest.mark.parametrize("group, name, edit, message", [
    ("mesh", "vertex_parent_weights", lambda a: a * 1.5, "sum to"),
    ("mesh", "face_stitch_type", lambda a: a + 5, "has no name"),
    ("mesh", "face_parent", lambda a: a + 10**6, "not a face of /input_mesh"),
    ("yarns", "point_radius", lambda a: -a, "radii are positive"),
    ("yarns", "yarn_offsets", lambda a: a[::-1].copy(), "yarn_offsets"),
    ("yarns", "point_face", lambda a: a + 10**6, "outside -1"),
    ("yarns", "point_weights", lambda a: a * 1.5, "sum to"),
    ("yarns", "point_loop", lambda a: a[::-1].copy(), "split into"),
    ("yarns", "point_position", lambda a: a + 0.05, "where its face"),
    ("yarns", "point_offset", lambda a: a + np.nan, "normal offset"),
    ("yarns", "point_role", lambda a: np.zeros_like(a), "end tangent point"),
])
def test_stitch_and_yarn_fields_are_validated(tmp_path, group, name, edit, message):
    path = str(tmp_path / "s.h5")
    write_stage_file(path, stitch_file(with_yarns=True))
    with h5py.File(path, "r+") as fh:
        data = fh[group][name][()]
        del fh[group][name]
        fh[group][name] = edit(data)
    with pytest.raises(SchemaError, match=message):
        read_stage_file(path)


def test_stitch_file_without_input_mesh_is_refused(tmp_path):
    path = str(tmp_path / "s.h5")
    write_stage_file(path, stitch_file())
    with h5py.File(path, "r+") as fh:
        del fh["input_mesh"]
    with pytest.raises(SchemaError, match="/input_mesh"):
        read_stage_file(path)


def test_tessellate_fields_round_trip_and_are_checked(tmp_path):
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.tessellate.kernel import tessellate

    lm = label_mesh(*GENERATED["tube"](), label_params()).mesh
    res = tessellate(lm, (0.1, 0.1), stage_defaults("tessellate"))
    path = str(tmp_path / "t.h5")
    sf = StageFile(KIND_STITCH, res.mesh, provenance("tessellate", {}, "test", "m"), res.input_mesh)
    write_stage_file(path, sf)
    back = read_stage_file(path)
    for name, value in res.mesh.array_items():
        got = getattr(back.mesh, name)
        assert np.array_equal(np.asarray(got), np.asarray(value)), name
    assert np.array_equal(back.input_mesh.edge_tessellation, res.input_mesh.edge_tessellation)
    assert back.input_mesh.edge_tessellation.dtype == np.int32
    with h5py.File(path, "r+") as fh:
        n = fh["input_mesh/edge_tessellation"][()]
        n[3] += 1
        fh["input_mesh/edge_tessellation"][...] = n
    with pytest.raises(SchemaError, match="input edge 3 has tessellation value"):
        read_stage_file(path)
