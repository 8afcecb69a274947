"""garment_fit: exact yarn-to-surface distances and 2x2 rib wale spacing (issue 28 item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh import garment_fit as gf
from stitchmesh.formats.hdf5 import KIND_YARN, StageFile, provenance
from swatch_builder import yarn_swatch

SHEET = dict(width=0.06, height=0.048, columns=2, rows=2)      # 12 x 12 stitches of 5 x 4 mm


@pytest.fixture(scope="module")
def sheet():
    return yarn_swatch("sheet", SHEET)


def _inside(X: np.ndarray, mesh) -> np.ndarray:
    """(P,) the points whose projection on the flat sheet (z = 0) falls inside it."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    return np.all((X[:, :2] > lo[:2]) & (X[:, :2] < hi[:2]), axis=1)


def test_flat_sheet_yarns_lie_within_two_radii_of_their_surface(sheet):
    y, mesh = sheet
    assert np.ptp(mesh.vertices[:, 2]) == 0.0            # the sheet is the plane z = 0
    X = y.point_position
    r = float(np.median(y.point_radius))
    d = gf.surface_distance(X, mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    inside = _inside(X, mesh)
    assert inside.mean() > 0.9
    np.testing.assert_allclose(d[inside], np.abs(X[inside, 2]), rtol=0, atol=1e-12)
    assert np.percentile(d / r, 95) < 2.0                # yarn-gen's offsets: about +-2 radii
    assert d[inside].max() / r < 2.6
    assert np.all(d >= np.abs(X[:, 2]) - 1e-12)          # never nearer than the plane


def test_yarns_moved_three_diameters_off_the_sheet_are_three_diameters_away(sheet):
    y, mesh = sheet
    d = 2.0 * float(np.median(y.point_radius))
    X = y.point_position.copy()
    inside = _inside(X, mesh)
    X[:, 2] = 3.0 * d                                    # 3 d along the normal (+z)
    dist = gf.surface_distance(X[inside], mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    np.testing.assert_allclose(dist, 3.0 * d, rtol=0.01)
    moved = y.point_position + np.array([0.0, 0.0, 3.0 * d])
    dm = gf.surface_distance(moved[inside], mesh.vertices, mesh.face_offsets,
                             mesh.face_vertices)
    np.testing.assert_allclose(dm, np.abs(y.point_position[inside, 2] + 3.0 * d), rtol=0.01)


def test_point_triangle_distance_known_cases():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    cases = {(0.2, 0.2, 0.5): 0.5,                        # above the face
             (-1.0, -1.0, 0.0): np.sqrt(2.0),             # beyond corner a
             (0.5, -2.0, 1.0): np.sqrt(5.0),              # beyond edge ab
             (1.0, 1.0, 0.0): np.sqrt(0.5),               # beyond edge bc
             (3.0, 0.0, 4.0): np.sqrt(4.0 + 16.0)}        # beyond corner b
    for p, want in cases.items():
        got = gf.point_triangle_distance(np.array([p]), a, b, c)[0]
        assert got == pytest.approx(want, rel=1e-12)


def test_surface_distance_matches_brute_force_on_random_triangles():
    rng = np.random.default_rng(7)
    V = rng.normal(size=(60, 3))
    tri = rng.integers(0, 60, size=(40, 3))
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    quads = np.hstack([tri, rng.integers(0, 60, size=(len(tri), 1))])   # 4-gons, fanned
    offsets = np.arange(0, 4 * len(quads) + 1, 4)
    P = rng.normal(scale=1.5, size=(300, 3))
    got = gf.surface_distance(P, V, offsets, quads.ravel())
    fan = gf.fan_triangles(offsets, quads.ravel())
    assert fan.shape == (2 * len(quads), 3)
    n = len(fan)
    every = gf.point_triangle_distance(np.repeat(P, n, axis=0), *(np.tile(V[fan[:, k]], (len(P), 1))
                                                                   for k in range(3)))
    brute = every.reshape(len(P), n).min(axis=1)
    np.testing.assert_allclose(got, brute, rtol=0, atol=1e-12)
    # and the exact distance is the minimum over dense barycentric samples of each triangle
    s = np.linspace(0.0, 1.0, 41)
    u, v = np.meshgrid(s, s)
    keep = u + v <= 1.0
    u, v = u[keep], v[keep]
    A, B, C = V[fan[:, 0]], V[fan[:, 1]], V[fan[:, 2]]
    pts = (A[:, None] + u[None, :, None] * (B - A)[:, None]
           + v[None, :, None] * (C - A)[:, None]).reshape(-1, 3)
    sampled = np.linalg.norm(P[:, None, :] - pts[None, :, :], axis=2).min(axis=1)
    assert np.all(got <= sampled + 1e-12)
    edge = np.max(np.linalg.norm(np.stack([B - A, C - A, C - B]), axis=2)) / 40
    assert np.all(sampled - got <= edge)


def test_rib_knit_wale_spacing_of_a_generated_swatch_is_the_stitch_width():
    y, mesh = yarn_swatch("sheet", SHEET, "rib-2x2")
    sf = StageFile(KIND_YARN, mesh, provenance("yarn-gen", {}, "test", "m"), None, y)
    rib = gf.rib_spacing(sf)
    assert rib.knit_knit_pairs >= 10 and rib.knit_purl_pairs >= 10
    assert rib.knit_knit == pytest.approx(5.0, rel=0.05)          # mm: the 5 mm stitch width
    assert rib.knit_purl == pytest.approx(5.0, rel=0.05)
    assert rib.knit_across_purl == pytest.approx(15.0, rel=0.05)  # 3 stitches on a flat sheet
    assert rib.period == pytest.approx(20.0, rel=0.05)
    assert gf.rib_knit_wale_spacing(sf) == rib.knit_knit


def test_rib_pairs_need_k2_p2_along_the_row():
    names = np.array(["p", "k", "k", "p", "p", "k", "k", "p", "k", "p"], dtype=object)
    right = np.r_[np.arange(1, 10), -1]
    left = np.r_[-1, np.arange(0, 9)]
    pairs = gf.rib_pairs(names, right, left)
    assert pairs["knit_knit"].tolist() == [[1, 2]]             # 5 6 is followed by p k, not p p
    assert pairs["knit_purl"].tolist() == [[2, 3]]
    assert pairs["knit_across_purl"].tolist() == [[2, 5]]
    assert pairs["period"].tolist() == [[1, 5]]


def test_rib_pairs_on_a_closed_row_of_one_repeat_find_no_next_rib():
    names = np.array(["k", "k", "p", "p"], dtype=object)
    right, left = np.array([1, 2, 3, 0]), np.array([3, 0, 1, 2])
    pairs = gf.rib_pairs(names, right, left)
    assert pairs["knit_knit"].tolist() == [[0, 1]]
    assert len(pairs["period"]) == 0                          # f4 is f0 itself


def test_stockinette_has_no_rib_pairs(sheet):
    y, mesh = sheet
    sf = StageFile(KIND_YARN, mesh, provenance("yarn-gen", {}, "test", "m"), None, y)
    rib = gf.rib_spacing(sf)
    assert rib.knit_knit_pairs == 0 and np.isnan(rib.knit_knit)


def test_distances_by_stitch_type_cover_every_control_point(sheet):
    y, mesh = sheet
    sf = StageFile(KIND_YARN, mesh, provenance("yarn-gen", {}, "test", "m"), None, y)
    r = float(np.median(y.point_radius))
    d = gf.surface_distance(y.point_position, mesh.vertices, mesh.face_offsets,
                            mesh.face_vertices) / (2 * r)
    groups = gf.by_stitch_type(sf, d)
    assert sum(g["points"] for g in groups.values()) == y.n_points
    assert "k" in groups and groups["k"]["points"] > 0.5 * y.n_points
    assert groups["k"]["max"] <= d.max()
