"""bench/garment_suite_bench.py's measures on known cases, and the garment shapes that go
through remesh, tessellate and mesh-relax today (the capped cylinder from its flat cap, the
two flat sheets from their bottom sides) keep going through at a coarse stitch size with no
inverted face, counted by mesh-relax and independently against the input surface. The shapes
that do not go through yet are recorded by the bench, not asserted here."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench"))
import garment_suite_bench as gb  # noqa: E402

from stitchmesh.formats.schema import EDGE_COURSE  # noqa: E402
from stitchmesh.numerics import garment_shapes, generators  # noqa: E402

PASSING = ["capped_cylinder", "two_flat_sheets"]


def test_stitch_size_gives_the_faces_asked_for():
    v, o, c = generators.sheet(0.3, 0.2, 4, 4)
    w, h = gb.stitch_size(v, o, c, 1000)
    assert abs(w / h - gb.ASPECT) < 0.01
    assert abs(0.06 / (w * h) - 1000) < 15                  # 0.06 m^2 over a stitch's area


def test_inverted_count_finds_a_flipped_face_and_only_it():
    from stitchmesh.numerics.topology import flip_faces

    v, o, c = generators.tube(0.05, 0.1, segments=24, rings=6)
    mesh = _as_faces(o, c)
    assert gb.inverted_against_input(v, o, c, v, mesh) == 0
    flip = np.zeros(len(o) - 1, bool)
    flip[[3, 40]] = True
    assert gb.inverted_against_input(v, o, c, v, _as_faces(o, flip_faces(o, c, flip))) == 2


def test_sleeve_angles_of_rings_round_a_tube_are_perpendicular():
    """Course edges round a tube along x are 0 degrees off perpendicular to the x axis;
    edges along it 90."""
    from types import SimpleNamespace

    theta = np.linspace(0, 2 * np.pi, 13)[:-1]
    ring = np.stack([np.zeros(12), np.cos(theta), np.sin(theta)], 1) * 0.05
    X = np.vstack([ring + [x, 0, 0] for x in (0.1, 0.2, 0.3)])
    round_ = np.array([[k * 12 + j, k * 12 + (j + 1) % 12] for k in range(3) for j in range(12)])
    along = np.array([[j, 12 + j] for j in range(12)])
    axes = np.array([[[0.0, 0, 0], [0.3, 0, 0]]] * 2)
    for edges, expect in ((round_, 0.0), (along, 90.0)):
        sm = SimpleNamespace(edges=edges, edge_label=np.full(len(edges), EDGE_COURSE))
        got = gb.sleeve_row_angles(X, sm, axes, 0.08)
        assert got["edges"] > 0 and abs(got["median"] - expect) < 1e-6


def _as_faces(o, c):
    from types import SimpleNamespace

    return SimpleNamespace(face_offsets=o, face_vertices=c)


@pytest.mark.parametrize("name", PASSING)
def test_shape_goes_through_mesh_relax_with_no_inverted_face(name, tmp_path):
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.mesh_relax.kernel import relax
    from stitchmesh.stages.remesh.kernel import remesh
    from stitchmesh.stages.tessellate.kernel import tessellate

    v, o, c = garment_shapes.GENERATORS[name]()
    size = gb.stitch_size(v, o, c, 500)
    seeds = gb.SHAPES[name][0][0]
    r = remesh(v, o, c, dict(stage_defaults("remesh"), seeds=seeds), size)
    res = tessellate(r.mesh, size, stage_defaults("tessellate"))
    assert 300 < res.mesh.n_faces < 1000
    rr = relax(res.mesh, res.input_mesh, dict(stage_defaults("mesh-relax"), max_steps=100))
    relaxed = rr.relaxed_mesh(res.mesh)
    assert len(rr.inverted) == 0
    assert gb.inverted_against_input(v, o, c, relaxed.vertices, relaxed) == 0
    assert gb.far_vertices(v, o, c, res.mesh.vertices, size[0]) == 0
