"""Shared numerics of mesh-relax, on their own: Catmull-Clark subdivision with borders and any
polygons, the map of face points onto the subdivided surface, closest points on triangles, and
the modified conjugate gradient method."""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics import generators
from stitchmesh.numerics.subdivision import folded_faces, locate, subdivide, surface_area
from stitchmesh.numerics.surface_walk import TriangleSurface, border_edges, closest_on_triangle


def cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    faces = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]]
    return v, np.arange(0, 25, 4), np.concatenate(faces)


def test_counts_and_closed_surface_convergence():
    v, o, c = cube()
    areas = []
    for level in (1, 2, 3, 4):
        s = subdivide(v, o, c, level)
        assert len(s.triangles) == 2 * 24 * 4 ** (level - 1)
        assert len(border_edges(s.triangles)) == 0          # closed stays closed
        areas.append(surface_area(s.vertices, s.triangles))
    d = np.abs(np.diff(areas))
    assert d[1] < 0.5 * d[0] and d[2] < 0.5 * d[1]           # the area converges
    assert 2.0 < areas[-1] < 6.0        # a rounded body inside the unit cube


def test_flat_sheet_stays_flat_and_keeps_its_corners():
    v, o, c = generators.sheet(2.0, 1.0, 4, 2)
    s = subdivide(v, o, c, 3)
    assert np.abs(s.vertices[:, 2]).max() < 1e-12
    for corner in ([0, 0], [2, 0], [0, 1], [2, 1]):
        assert np.linalg.norm(s.vertices[:, :2] - corner, axis=1).min() < 1e-12
    # border vertices lie on the rectangle's border (cubic B-spline of a straight line)
    b = np.unique(border_edges(s.triangles))
    x, y = s.vertices[b, 0], s.vertices[b, 1]
    on = np.isclose(x, 0) | np.isclose(x, 2) | np.isclose(y, 0) | np.isclose(y, 1)
    assert on.all()
    assert abs(surface_area(s.vertices, s.triangles) - 2.0) < 1e-12


def test_triangles_and_pentagons_become_quads():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0],
                  [0.5, 2, 0.3], [1.5, 2, 0.3], [1, 3, 0]], float)
    faces = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 5, 7, 6], [6, 7, 8]]   # quads, a pentagon, a triangle
    o = np.cumsum([0] + [len(f) for f in faces])
    s = subdivide(v, o, np.concatenate(faces), 2)
    assert len(s.grids) == 4 + 4 + 5 + 3 and s.m == 2
    assert sorted(np.bincount(s.quad_face).tolist()) == [3, 4, 4, 5]
    assert np.isfinite(s.vertices).all() and surface_area(s.vertices, s.triangles) > 0


def test_points_on_a_shared_edge_map_to_one_surface_point():
    v, o, c = generators.tube(1.0, 1.0, 6, 2)
    s = subdivide(v, o, c, 3)
    # the midpoint of an inner edge (between the tube's two rings of faces), as weights over
    # each of the two faces that share it
    a, b = 6, 7
    faces = [f for f in range(len(o) - 1) if {a, b} <= set(c[o[f]:o[f + 1]].tolist())]
    pts = []
    for f in faces:
        corners = c[o[f]:o[f + 1]].tolist()
        w = np.zeros(len(corners))
        w[corners.index(a)] = w[corners.index(b)] = 0.5
        tri, bary = locate(s, o, c, v, np.array([f]), np.array([0, len(w)]), w)
        pts.append(bary[0] @ s.vertices[s.triangles[tri[0]]])
    assert len(faces) == 2                       # an inner edge of the test mesh
    assert np.linalg.norm(pts[0] - pts[1]) < 1e-12
    # and a face centre maps to the face point
    f = 0
    n = o[1] - o[0]
    tri, bary = locate(s, o, c, v, np.array([f]), np.array([0, n]), np.full(n, 1.0 / n))
    p = bary[0] @ s.vertices[s.triangles[tri[0]]]
    assert np.linalg.norm(s.vertices[s.grids[0, -1, -1]] - p) < 1e-9


def test_folded_faces_finds_nothing_on_smooth_or_creased_meshes():
    v, o, c = generators.hat(1.0, 8, 3)
    assert len(folded_faces(subdivide(v, o, c, 3))[0]) == 0
    # a right-angle crease (two quads at 90 degrees) is a garment's crease, not a fold
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1], [1, 1, 1]], float)
    o, c = np.array([0, 4, 8]), np.array([0, 1, 2, 3, 3, 2, 5, 4])
    assert len(folded_faces(subdivide(v, o, c, 3))[0]) == 0


def test_closest_point_and_walk_agree_with_brute_force():
    v, o, c = generators.hat(1.0, 8, 3)
    s = subdivide(v, o, c, 2)
    from stitchmesh.numerics.subdivision import vertex_normals

    surf = TriangleSurface(s.vertices, s.triangles, vertex_normals(s.vertices, s.triangles),
                           border_edges(s.triangles))
    rng = np.random.default_rng(0)
    start = rng.integers(0, len(s.triangles), 50)
    centre = s.vertices[s.triangles[start]].mean(axis=1)
    points = centre + 0.02 * rng.standard_normal(centre.shape)
    tri = start.copy()
    pos, bary = surf.project(points, tri)
    for p, q in zip(points, pos):
        brute = min(closest_on_triangle(p, s.vertices, s.triangles, t)[0] for t in range(len(s.triangles)))
        assert abs(np.sum((p - q) ** 2) - brute) < 1e-12
    assert np.allclose(bary.sum(axis=1), 1) and (bary >= -1e-12).all()
