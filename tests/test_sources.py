"""Input meshes: OBJ and OFF keep face order and mixed polygon sizes; meshio formats load."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from conftest import label_params
from label_checks import assert_valid_labels
from stitchmesh.errors import MeshError
from stitchmesh.sources import read_mesh_file
from stitchmesh.stages.label.kernel import label_mesh

# a strip: quad, pentagon (two bottom course edges), quad
V = np.array([[0, 0, 0], [1, 0, 0], [1.5, 0, 0], [2, 0, 0], [3, 0, 0],
              [0, 1, 0], [1, 1, 0], [2, 1, 0], [3, 1, 0]], float)
FACES = [[0, 1, 6, 5], [1, 2, 3, 7, 6], [3, 4, 8, 7]]


def test_obj_keeps_order_and_mixed_sizes(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V)
                 + "".join("f " + " ".join(f"{i + 1}/{i + 1}" for i in f) + "\n" for f in FACES))
    m = read_mesh_file(str(p))
    assert np.diff(m.offsets).tolist() == [4, 5, 4]
    assert m.corners.tolist() == sum(FACES, [])
    res = label_mesh(m.vertices, m.offsets, m.corners, label_params())
    assert_valid_labels(res.mesh)
    assert res.mesh.face_bottom_count.tolist() == [1, 2, 1]  # the pentagon has two bottom edges


def test_off_and_meshio_formats(tmp_path):
    off = tmp_path / "m.off"
    off.write_text(f"OFF\n{len(V)} {len(FACES)} 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in V)
                   + "".join(f"{len(f)} " + " ".join(map(str, f)) + "\n" for f in FACES))
    m = read_mesh_file(str(off))
    assert m.corners.tolist() == sum(FACES, [])
    quads = np.array([FACES[0], FACES[2]])
    for ext in ("ply", "vtu"):
        path = str(tmp_path / f"m.{ext}")
        meshio.write(path, meshio.Mesh(V, [("quad", quads)]))
        got = read_mesh_file(path)
        assert len(got.offsets) == 3 and np.allclose(got.vertices, V)


def test_malformed_obj_names_line_and_column(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 x\n")
    with pytest.raises(MeshError) as info:
        read_mesh_file(str(p))
    assert info.value.element == "line 4, column 7" and info.value.path == str(p)


def test_truncated_off_is_refused(tmp_path):
    p = tmp_path / "cut.off"
    p.write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n")
    with pytest.raises(MeshError, match="truncated|malformed"):
        read_mesh_file(str(p))
