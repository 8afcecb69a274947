"""stitchmesh.numerics: topology, orientation, manifold checks, border loops, triangle pairing."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.errors import MeshError
from stitchmesh.numerics import generators
from stitchmesh.numerics.quads import pair_triangles
from stitchmesh.numerics.topology import (boundary_loops, build_edges, check_faces, flip_faces,
                                          misoriented_edges, non_manifold_vertices, orient_consistently)


def euler(v, o, c):
    t = build_edges(o, c, len(v))
    return len(v) - len(t.edges) + len(o) - 1


@pytest.mark.parametrize("mesh, chi, n_loops", [
    (generators.sheet(columns=4, rows=3), 1, 1),
    (generators.tube(segments=7, rings=3), 0, 2),
    (generators.tapered_tube(1.0, 0.5, segments=5, rings=2), 0, 2),
    (generators.hat(segments=9, rings=4), 1, 1),
])
def test_generators_are_manifold_oriented_with_expected_topology(mesh, chi, n_loops):
    v, o, c = mesh
    t = build_edges(o, c, len(v))
    assert euler(v, o, c) == chi
    assert misoriented_edges(o, c, t).size == 0
    assert non_manifold_vertices(o, c, t, len(v)).size == 0
    assert len(boundary_loops(o, c, t)) == n_loops
    # every edge has one or two faces, and the border count matches the loops
    border = np.count_nonzero(t.edge_faces[:, 1] < 0)
    assert border == sum(len(es) for _, es in boundary_loops(o, c, t))


def test_outward_normals_on_tube_and_hat():
    # the tube's normals are horizontal and the hat is a sphere about the origin, so the face
    # centre itself points outwards in both
    for v, o, c in (generators.tube(segments=8, rings=2), generators.hat(segments=8, rings=3)):
        for f in range(len(o) - 1):
            p = v[c[o[f]:o[f + 1]]]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            assert np.dot(n, p.mean(axis=0)) > 0


def test_orientation_is_repaired_and_moebius_refused():
    v, o, c = generators.tube(segments=6, rings=2)
    flip = np.zeros(len(o) - 1, bool)
    flip[[1, 4, 7]] = True
    bad = flip_faces(o, c, flip)
    assert misoriented_edges(o, bad, build_edges(o, bad, len(v))).size > 0
    fixed, n = orient_consistently(o, bad, len(v))
    assert n in (3, len(o) - 1 - 3)
    assert misoriented_edges(o, fixed, build_edges(o, fixed, len(v))).size == 0
    # a Moebius band: a strip of 6 quads whose ends are glued with a half twist
    n_seg = 6
    top = np.arange(n_seg)
    bottom = np.arange(n_seg) + n_seg
    quads = []
    for i in range(n_seg - 1):
        quads.append([bottom[i], bottom[i + 1], top[i + 1], top[i]])
    quads.append([bottom[-1], top[0], bottom[0], top[-1]])
    vv = np.random.default_rng(0).random((2 * n_seg, 3))
    oo = np.arange(0, 4 * n_seg + 1, 4)
    with pytest.raises(MeshError, match="not orientable"):
        orient_consistently(oo, np.array(quads).ravel(), len(vv))


def test_non_manifold_edge_and_vertex_and_degenerate_faces():
    with pytest.raises(MeshError, match="non-manifold edge"):
        build_edges(np.array([0, 3, 6, 9]), np.array([0, 1, 2, 1, 0, 3, 0, 1, 4]), 6)
    # two triangles sharing only vertex 0 (a bow tie)
    o = np.array([0, 3, 6])
    c = np.array([0, 1, 2, 0, 3, 4])
    t = build_edges(o, c, 5)
    assert non_manifold_vertices(o, c, t, 5).tolist() == [0]
    with pytest.raises(MeshError, match="twice"):
        check_faces(np.array([0, 4]), np.array([0, 1, 0, 2]), 3)
    with pytest.raises(MeshError, match="at least 3"):
        check_faces(np.array([0, 2]), np.array([0, 1]), 3)


def test_pair_triangles_recovers_a_triangulated_grid():
    v, o, c = generators.sheet(columns=4, rows=3)
    quads = c.reshape(-1, 4)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    ot = np.arange(0, 3 * len(tris) + 1, 3)
    t = build_edges(ot, tris.ravel(), len(v))
    o2, c2, n = pair_triangles(v, ot, tris.ravel(), t)
    assert n == 12 and (np.diff(o2) == 4).all()
    t2 = build_edges(o2, c2, len(v))
    assert misoriented_edges(o2, c2, t2).size == 0
    assert {tuple(sorted(q)) for q in c2.reshape(-1, 4).tolist()} == {tuple(sorted(q)) for q in quads.tolist()}
