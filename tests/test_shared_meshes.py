"""The garments of ../shared/data/arcsim-garments: labelled, or refused with a precise reason."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import label_params, shared_file
from label_checks import assert_valid_labels
from stitchmesh.errors import LabelError
from stitchmesh.sources import read_mesh_file
from stitchmesh.stages.label.kernel import label_mesh


def load(name: str):
    m = read_mesh_file(shared_file("arcsim-garments", f"{name}.obj"))
    return m.vertices, m.offsets, m.corners


@pytest.mark.parametrize("name, seeds, rows, faces", [
    ("sleevem", [{"lowest": "y"}], 4, 16),          # flat quad pattern piece, 4 x 4
    ("cylinderm", [{"lowest": "y"}], 10, 400),      # flat quad sheet, 40 x 10
    ("cylinder", [{"lowest": "z"}], 10, 400),       # 800 triangles paired into a 40 x 10 tube
])
def test_shared_mesh_is_labelled(name, seeds, rows, faces):
    res = label_mesh(*load(name), label_params(seeds=seeds))
    m = res.mesh
    assert_valid_labels(m)
    assert m.n_rows() == rows and m.n_faces == faces
    assert (m.face_sizes() == 4).all()


def test_cylinder_triangles_pair_into_quads_exactly():
    v, o, c = load("cylinder")
    res = label_mesh(v, o, c, label_params(seeds=[{"lowest": "z"}]))
    assert any("paired 800 of 800 triangles" in n for n in res.notes)
    # wale edges run along the axis (z), course edges around it
    d = v[res.mesh.edges[:, 1]] - v[res.mesh.edges[:, 0]]
    along = np.abs(d[:, 2]) > np.linalg.norm(d[:, :2], axis=1)
    assert np.array_equal(along, res.mesh.edge_label == 1)


def test_cylinder_unpaired_is_refused_precisely():
    with pytest.raises(LabelError, match="no top course edge") as info:
        label_mesh(*load("cylinder"), label_params(seeds=[{"lowest": "z"}], pair_triangles=False))
    assert "triangles" in str(info.value) and info.value.faces


@pytest.mark.parametrize("seed", [{"lowest": "z", "extent": "loop"}, {"lowest": "-z", "extent": "loop"}])
def test_pants_are_refused_with_the_faces_that_end_rows(seed):
    v, o, c = load("pants3")
    with pytest.raises(LabelError) as info:
        label_mesh(v, o, c, label_params(seeds=[seed]))
    err = info.value
    assert "no top course edge" in str(err) and "triangles" in str(err)
    reason = err.reason
    n_faces = len(err.prepared.offsets) - 1  # after pairing 56 of the 188 triangles
    assert n_faces == 160 and reason.shape == (n_faces,)
    assert (reason[err.faces] > 0).all() and (np.asarray(err.faces) < n_faces).all()


@pytest.mark.parametrize("name, seeds, stitch, faces", [
    ("sleevem", [{"lowest": "y"}], (0.08, 0.07), 16 * 3 * 4),
    ("cylinderm", [{"lowest": "y"}], (0.0025, 0.002), None),
    ("cylinder", [{"lowest": "z"}], (0.0025, 0.002), None),
])
def test_shared_mesh_tessellates_with_every_invariant(name, seeds, stitch, faces):
    from stitch_checks import assert_valid_stitch_mesh, row_stitch_counts
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.tessellate.kernel import tessellate

    lm = label_mesh(*load(name), label_params(seeds=seeds)).mesh
    res = tessellate(lm, stitch, stage_defaults("tessellate"))
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    bottom, top = row_stitch_counts(res.mesh)
    assert np.array_equal(top[:-1], bottom[1:])
    if faces is not None:
        assert res.mesh.n_faces == faces


@pytest.mark.parametrize("name, seeds, stitch", [
    ("sleevem", [{"lowest": "y"}], (0.08, 0.07)),
    ("cylinderm", [{"lowest": "y"}], (0.0025, 0.002)),
    ("cylinder", [{"lowest": "z"}], (0.0025, 0.002)),
])
def test_shared_mesh_relaxes_on_its_surface(name, seeds, stitch):
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.mesh_relax.kernel import relax
    from stitchmesh.stages.tessellate.kernel import tessellate

    lm = label_mesh(*load(name), label_params(seeds=seeds)).mesh
    res = tessellate(lm, stitch, stage_defaults("tessellate"))
    out = relax(res.mesh, res.input_mesh, stage_defaults("mesh-relax"))
    assert out.converged and np.isfinite(out.positions).all()
    energy = out.history["energy"]
    assert energy[-1] <= energy[0] * (1 + 1e-9)          # relaxing never ends above its start
    assert (out.history["inverted_faces"] == 0).all()
