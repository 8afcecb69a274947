"""Schema v1: round trips, structure and semantic validation, version refusal."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from conftest import GENERATED, label_params, shared_file
from stitchmesh.errors import SchemaError
from stitchmesh.formats import KnitMesh, StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_LABELLED, KIND_STITCH, provenance
from stitchmesh.sources import read_mesh_file
from stitchmesh.stages.label.kernel import label_mesh


def labelled(name: str = "tube") -> KnitMesh:
    return label_mesh(*GENERATED[name](), label_params()).mesh


def stage_file(mesh: KnitMesh) -> StageFile:
    return StageFile(KIND_LABELLED, mesh, provenance("label", {"a": 1}, "test", "m", "t"))


def assert_same_mesh(a: KnitMesh, b: KnitMesh) -> None:
    da, db = dict(a.array_items()), dict(b.array_items())
    assert da.keys() == db.keys()
    for k in da:
        assert np.array_equal(np.asarray(da[k]), np.asarray(db[k])), k
        if isinstance(da[k], np.ndarray):
            assert np.asarray(db[k]).dtype == da[k].dtype or k == "stitch_type_names", k


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_labelled_mesh_round_trips_unchanged(tmp_path, name):
    mesh = labelled("sheet" if name == "sheet" else name)
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(mesh))
    back = read_stage_file(path)
    assert back.kind == KIND_LABELLED
    assert back.attrs["schema_version"].startswith("2.")
    assert back.stage_parameters == {"a": 1}
    assert_same_mesh(mesh, back.mesh)


def test_shared_mesh_round_trips(tmp_path):
    m = read_mesh_file(shared_file("arcsim-garments", "cylinderm.obj"))
    mesh = label_mesh(m.vertices, m.offsets, m.corners, label_params()).mesh
    path = str(tmp_path / "c.h5")
    write_stage_file(path, stage_file(mesh))
    assert_same_mesh(mesh, read_stage_file(path).mesh)


def test_written_file_opens_with_hdf5_1_8_layout(tmp_path):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with h5py.File(path, "r") as fh:
        assert fh.libver[0] == "earliest"
        assert fh.attrs["schema"] == "stitchmesh"
        assert set(fh["mesh"]) >= {"vertices", "face_offsets", "edge_label", "face_row"}


def test_truncated_file_is_refused(tmp_path):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    data = open(path, "rb").read()
    open(path, "wb").write(data[: len(data) // 2])
    with pytest.raises(SchemaError, match="truncated or corrupt"):
        read_stage_file(path)


def test_other_major_version_is_refused(tmp_path):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = "3.0.0"
    with pytest.raises(SchemaError, match="major version 3"):
        read_stage_file(path)


def test_older_major_version_stitch_files_are_read(tmp_path):
    """Schema 2.0 changed only the yarn group: 1.x labelled and stitch-mesh files still read."""
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = "1.4.0"
    assert read_stage_file(path).mesh.n_faces == labelled().n_faces


def test_newer_minor_version_is_accepted(tmp_path):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = "1.7.0"
    assert read_stage_file(path).mesh.n_faces == labelled().n_faces


def test_missing_file_and_foreign_hdf5(tmp_path):
    with pytest.raises(SchemaError, match="not found"):
        read_stage_file(str(tmp_path / "nope.h5"))
    path = str(tmp_path / "other.h5")
    with h5py.File(path, "w") as fh:
        fh["x"] = 1
    with pytest.raises(SchemaError, match="not a stitchmesh file"):
        read_stage_file(path)


@pytest.mark.parametrize("damage, message", [
    (lambda g: g.__delitem__("face_row"), "required dataset is missing"),
    (lambda g: (g.__delitem__("edge_label"), g.create_dataset("edge_label", data=np.zeros(3, np.int8))),
     "disagrees with other datasets"),
    (lambda g: g["edge_label"].__setitem__(0, 7), "neither wale"),
    (lambda g: g["face_vertices"].__setitem__(0, 10**6), "out of range"),
    (lambda g: g["face_bottom_count"].__setitem__(0, 2), "wale edges"),
    (lambda g: g["face_row"].__setitem__(slice(None), 3), "without gaps"),
    (lambda g: g["vertices"].__setitem__(0, [np.nan, 0, 0]), "NaN"),
    (lambda g: g["edge_flags"].__setitem__(0, 1), "mismatch bit"),
])
def test_semantic_damage_is_found_and_named(tmp_path, damage, message):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with h5py.File(path, "r+") as fh:
        damage(fh["mesh"])
    with pytest.raises(SchemaError, match=message) as info:
        read_stage_file(path)
    assert info.value.element and info.value.path == path


def test_wrong_kind_is_refused(tmp_path):
    path = str(tmp_path / "label.h5")
    write_stage_file(path, stage_file(labelled()))
    with pytest.raises(SchemaError, match="expected stitch-mesh"):
        read_stage_file(path, expect=(KIND_STITCH,))


def test_writer_validates_and_leaves_nothing_on_failure(tmp_path):
    mesh = labelled()
    mesh.face_row = mesh.face_row + 5
    path = tmp_path / "label.h5"
    with pytest.raises(SchemaError):
        write_stage_file(str(path), stage_file(mesh))
    assert list(tmp_path.iterdir()) == []
