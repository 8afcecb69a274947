"""remesh: any manifold mesh into knitting rows. Its numerics on their own (heat-method
distance, the level cut, the row matching), then whole meshes through remesh, tessellate,
pattern (2x2 rib) and mesh-relax: every tessellate invariant, no inverted face, the shape kept
(two-sided Hausdorff distance) and the stitch size kept; and bad input refused."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import run_tool, shared_file, write_obj
from stitch_checks import assert_valid_stitch_mesh
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError, MeshError
from stitchmesh.formats.schema import FLAG_MISMATCH, SIDE_BOTTOM, SIDE_TOP
from stitchmesh.numerics import generators, level_cut, triangles
from stitchmesh.numerics.harmonic import harmonic_fill
from stitchmesh.numerics.heat_geodesic import geodesic_distance
from stitchmesh.numerics.surface_distance import hausdorff
from stitchmesh.registry import stage_defaults
from stitchmesh.sources import read_mesh_file
from stitchmesh.stages.mesh_relax.kernel import relax
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.remesh import kernel, rows
from stitchmesh.stages.remesh.kernel import RemeshError, remesh
from stitchmesh.stages.tessellate.kernel import tessellate

SIZE = (0.006, 0.005)


def grid(n: int = 30, size: float = 1.0):
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), idx


# -- numerics ------------------------------------------------------------------------------

def test_heat_distance_from_a_border_and_from_a_point():
    V, T, idx = grid(40)
    from_border = geodesic_distance(V, T, idx[0])
    assert np.abs(from_border - V[:, 1]).max() < 0.05           # about an edge length
    centre = idx[20, 20]
    from_point = geodesic_distance(V, T, [centre])
    exact = np.linalg.norm(V - V[centre], axis=1)
    assert np.abs(from_point - exact).max() < 0.05 and from_point[centre] == 0


def test_heat_distance_reaches_the_far_end_of_a_long_fine_mesh():
    """Without the time step's lower bound the heat underflows the rounding error 150 edges
    from the source and the far end's distances come out as noise (seen: 1e135)."""
    v, o, c = generators.tube(0.05, 1.0, segments=12, rings=150)
    T, _ = triangles.fan_triangulate(o, c)
    t = geodesic_distance(v, T, np.flatnonzero(v[:, 1] == 0))
    assert np.abs(t - v[:, 1]).max() < 0.01


def test_pieces_without_a_source_get_no_distance():
    V, T, _ = grid(6)
    V2 = np.vstack([V, V + [5, 0, 0]])
    T2 = np.vstack([T, T + len(V)])
    t = geodesic_distance(V2, T2, [0])
    assert np.isfinite(t[:len(V)]).all() and np.isinf(t[len(V):]).all()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 16), n_levels=st.integers(1, 6))
def test_the_level_cut_keeps_the_surface_and_puts_every_triangle_in_one_band(seed, n_levels):
    V, T, _ = grid(12)
    rng = np.random.default_rng(seed)
    t = V @ rng.normal(size=3) + 0.1 * rng.normal(size=len(V))
    levels = np.sort(rng.uniform(t.min(), t.max(), n_levels))
    cut = level_cut.cut_levels(V, T, t, levels, 1e-9)
    area = lambda P, Q: 0.5 * np.linalg.norm(np.cross(P[Q[:, 1]] - P[Q[:, 0]], P[Q[:, 2]] - P[Q[:, 0]]), axis=1)
    assert np.isclose(area(cut.V, cut.T).sum(), area(V, T).sum(), rtol=1e-12)
    normal = np.cross(cut.V[cut.T[:, 1]] - cut.V[cut.T[:, 0]], cut.V[cut.T[:, 2]] - cut.V[cut.T[:, 0]])
    assert (normal[:, 2] >= -1e-15).all()                         # orientation kept
    tv = cut.t[cut.T]
    lo = np.r_[-np.inf, levels][cut.band]
    hi = np.r_[levels, np.inf][cut.band]
    assert ((tv >= lo[:, None] - 1e-12) & (tv <= hi[:, None] + 1e-12)).all()
    on = cut.level >= 0
    assert np.allclose(cut.t[on], levels[cut.level[on]])


def test_harmonic_fill_is_linear_along_a_strip_fixed_at_both_ends():
    V, T, idx = grid(20)
    fixed = np.concatenate([idx[:, 0], idx[:, -1]])
    h = harmonic_fill(V, T, fixed, np.repeat([2.0, 5.0], len(idx)))
    assert np.abs(h - (2.0 + 3.0 * V[:, 0])).max() < 1e-12


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 16), longest=st.floats(0.03, 0.5))
def test_splitting_long_edges_keeps_the_surface_and_makes_a_conforming_mesh(seed, longest):
    """Adaptive refinement of a mesh with long thin triangles: the area and orientation are
    kept, every edge ends up no longer than asked, and every inner edge still has exactly two
    triangles (no hanging vertex)."""
    rng = np.random.default_rng(seed)
    V, T, _ = grid(6)
    V = V * [1.0, 0.2, 1.0] + 0.002 * rng.normal(size=V.shape) * [1, 1, 0]
    area = lambda P, Q: 0.5 * np.cross(P[Q[:, 1]] - P[Q[:, 0]], P[Q[:, 2]] - P[Q[:, 0]])[:, 2]
    parent = np.arange(len(T))
    V2, T2 = V, T
    while triangles.edge_lengths(V2, T2).max() > longest:
        V2, T2, p = triangles.split_long_edges(V2, T2, longest)
        parent = parent[p]
    assert np.isclose(area(V2, T2).sum(), area(V, T).sum(), rtol=1e-12)
    assert (area(V2, T2) > 0).all()
    assert np.allclose(np.bincount(parent, area(V2, T2), minlength=len(T)), area(V, T))
    e = np.sort(np.concatenate([T2[:, [0, 1]], T2[:, [1, 2]], T2[:, [2, 0]]]), axis=1)
    _, uses = np.unique(e, axis=0, return_counts=True)
    assert uses.max() == 2
    n_border = 4 * 5                                  # the grid's border edges, each split alike
    assert (uses == 1).sum() >= n_border


def test_a_hem_cut_at_a_slant_becomes_a_whole_number_of_rows_up():
    """A tube whose far end is cut at a slant of less than two rows: level_borders makes that
    end one level of the time function, a whole number of rows from the seed."""
    v, o, c = generators.tube(0.05, 0.3, segments=24, rings=30)
    v = v.copy()
    v[:, 1] += 0.01 * v[:, 0] / 0.05 * (v[:, 1] / 0.3)      # the top tilts by +-1 cm
    T, _ = triangles.fan_triangulate(o, c)
    height = 0.015
    bottom = np.flatnonzero(np.isclose(v[:, 1], 0.0))
    top = np.flatnonzero(np.isclose(v[:, 1], 0.3 + 0.01 * v[:, 0] / 0.05))
    t = geodesic_distance(v, T, bottom)
    assert np.ptp(t[top]) > 0.015                           # the cut spans a whole row
    t2, n = kernel.level_borders(v, T, t, [bottom, top], bottom, height)
    assert n == 1
    assert np.ptp(t2[top]) < 1e-9 and np.isclose(t2[top[0]] / height, round(t2[top[0]] / height))
    assert np.abs(t2[bottom]).max() < 1e-12


def _ring_cases():
    theta = lambda n, phase=0.0: 2 * np.pi * (np.arange(n) + phase) / n
    for nb, nt, phase in ((12, 12, 0.0), (10, 14, 0.3), (15, 11, 0.7), (12, 12, 0.5), (5, 14, 0.0)):
        low = np.stack([np.cos(theta(nb)), np.zeros(nb), -np.sin(theta(nb))], 1)
        up = 1.1 * np.stack([np.cos(theta(nt, phase)), np.full(nt, 0.1), -np.sin(theta(nt, phase))], 1)
        yield nb, nt, np.vstack([low, up])


def test_a_ring_uses_every_edge_once_and_its_wale_edges_join_the_two_loops():
    for nb, nt, xyz in _ring_cases():
        faces = rows.ring(list(range(nb)), list(range(nb, nb + nt)), xyz)
        assert sum(b for _, b in faces) == nb
        assert sum(len(f) - b - 2 for f, b in faces) == nt
        for f, b in faces:
            assert f[b] < nb and f[b + 1] >= nb and f[-1] >= nb and f[0] < nb
            assert min(b, len(f) - b - 2) == 1 and max(b, len(f) - b - 2) <= rows.MAX_EXTRA
        bottoms = sorted(tuple(f[:b + 1]) for f, b in faces)
        assert len(bottoms) == len(set(bottoms))
        # consecutive faces share their wale edge: the right one of each is another's left
        assert {(f[b], f[b + 1]) for f, b in faces} == {(f[0], f[-1]) for f, b in faces}


def test_a_ring_keeps_its_wale_edges_straight_past_extra_vertices_on_either_line():
    """An extra vertex on the bottom line in one place and on the top line in another (a
    crease kept on one line only) does not shift the match round the loop."""
    n = 16
    theta = 2 * np.pi * np.arange(n) / n
    low = np.stack([np.cos(theta), np.zeros(n), np.sin(theta)], 1)
    up = low + [0, 0.2, 0]
    faces = rows.ring(list(range(n)), list(range(n, 2 * n)), np.vstack([low, up]))
    assert all(len(f) == 4 for f, _ in faces)
    low2 = np.insert(low, 3, 0.5 * (low[2] + low[3]), axis=0)
    up2 = np.insert(up, 11, 0.5 * (up[10] + up[11]), axis=0)
    xyz = np.vstack([low2, up2])
    faces = rows.ring(list(range(n + 1)), list(range(n + 1, 2 * n + 2)), xyz)
    wale = [np.linalg.norm(xyz[f[b]] - xyz[f[b + 1]]) for f, b in faces]
    half_step = np.linalg.norm(low2[3] - low2[2])
    assert len(faces) == n and max(wale) <= np.hypot(0.2, half_step) + 1e-12


@settings(max_examples=40, deadline=None)
@given(creases=st.lists(st.floats(0.1, 0.9), min_size=0, max_size=3, unique=True),
       bend=st.floats(0.0, 1.0))
def test_corner_positions_keep_creases_within_the_tolerance_in_whole_stitches(creases, bend):
    """A polyline with sharp bends: after corner_positions no fine vertex strays more than the
    tolerance from the edge between its neighbouring positions (where that edge is long
    enough to split: twice the shortest edge), no edge is shorter than the shortest
    (min_units stitches), and every added position is a whole number of stitches from a
    neighbour."""
    unit, tol = 1.0, 0.5
    xs = np.linspace(0, 40, 401)
    y = np.zeros_like(xs)
    for c in creases:
        y += bend * 10 * np.maximum(0, 1 - np.abs(xs - 40 * c) / 4)   # tent-shaped creases
    seq = np.stack([xs, y, np.zeros_like(xs)], 1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seq, axis=0), axis=1))])
    start = np.array([0.0, s[-1]])
    pos = kernel.corner_positions(seq, s, start, False, tol, unit)
    shortest = 2 * unit                                   # the default min_units
    assert pos[0] == 0.0 and pos[-1] == s[-1] and (np.diff(pos) >= shortest - 1e-9).all()
    for a, b in zip(pos[:-1], pos[1:]):
        if b - a < 2 * shortest:
            continue
        inside = (s > a) & (s < b)
        pa, pb = kernel._point_at(seq, s, a), kernel._point_at(seq, s, b)
        ab = pb - pa
        f = np.clip((seq[inside] - pa) @ ab / (ab @ ab), 0, 1)
        assert (np.linalg.norm(seq[inside] - pa - f[:, None] * ab, axis=1) <= tol + 1e-9).all()
    for x in np.setdiff1d(pos, start):
        i = int(np.flatnonzero(pos == x)[0])
        gaps = np.array([x - pos[i - 1], pos[i + 1] - x]) / unit
        assert np.isclose(gaps, np.round(gaps), atol=1e-9).any()


# -- whole meshes --------------------------------------------------------------------------

def stitch_size_share(sm, size) -> float:
    """The share of stitch faces whose mean course edge and mean wale edge both lie within
    20 % of the stitch size."""
    side, face = sm.slot_sides(), sm.slot_faces()
    nxt = np.arange(len(sm.face_vertices)) + 1
    nxt[sm.face_offsets[1:] - 1] = sm.face_offsets[:-1]
    length = np.linalg.norm(sm.vertices[sm.face_vertices[nxt]] - sm.vertices[sm.face_vertices], axis=1)
    course = (side == SIDE_BOTTOM) | (side == SIDE_TOP)
    width = (np.bincount(face[course], weights=length[course], minlength=sm.n_faces)
             / np.maximum(np.bincount(face[course], minlength=sm.n_faces), 1))
    height = np.bincount(face[~course], weights=length[~course], minlength=sm.n_faces) / 2
    ok = (np.abs(width / size[0] - 1) <= 0.2) & (np.abs(height / size[1] - 1) <= 0.2)
    return float(ok.mean())


def through_the_pipeline(v, o, c, size=SIZE, max_steps=200, **remesh_params):
    """remesh -> tessellate -> 2x2 rib -> mesh-relax, checking every stage's output; returns
    (remesh result, stitch mesh, relax result)."""
    params = dict(stage_defaults("remesh"), **remesh_params)
    r = remesh(v, o, c, params, size)
    res = tessellate(r.mesh, size, stage_defaults("tessellate"))
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    cat = load_catalog()
    pm = run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "rib-2x2",
                                               "tiling": "partial"}], cat, PatternLibrary(cat)).mesh
    assert_valid_stitch_mesh(pm, res.input_mesh, cat)
    rr = relax(pm, res.input_mesh, dict(stage_defaults("mesh-relax"), max_steps=max_steps))
    assert len(rr.inverted) == 0
    return r, res.mesh, rr


def shape_error(v, o, c, sm) -> float:
    """Two-sided Hausdorff distance between the input and the stitch mesh over the input's
    bounding-box diagonal."""
    diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
    T1, _ = triangles.fan_triangulate(o, c)
    T2, _ = triangles.fan_triangulate(sm.face_offsets, sm.face_vertices)
    return hausdorff(v, T1, sm.vertices, T2, diagonal / 600) / diagonal


def _polyline(*corners, step=0.001):
    """A fine polyline through the corners (k, 3), with its arc length."""
    pts = [np.asarray(corners[0], float)]
    for a, b in zip(corners[:-1], corners[1:]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        pts += [a + (b - a) * k / n for k in range(1, n + 1)]
    seq = np.array(pts)
    return seq, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seq, axis=0), axis=1))])


def test_a_bent_strip_end_keeps_one_wale_edge_and_lengthens_the_lines_along_the_border():
    """A strip's end side that runs level 5 cm and then climbs a row (a slanted hem round a
    crease): its wale edge is the climb, and the level part lengthens the lower line, the
    way that line was going, in whole faces. Where that would turn the lower line back on
    itself (a strap's base), the level part is the wale edge and the climb goes to the upper
    line instead. A straight side stays one edge."""
    unit, spacing = 0.006, 0.024
    seq, s = _polyline([0, 0, 0], [0.05, 0, 0], [0.05, 0.015, 0])
    t = seq[:, 1]                                     # the time function rises with y
    pos, k = kernel.side_positions(seq, s, t, 1.5 * unit, unit, spacing,
                                   np.array([1.0, 0, 0]), np.array([1.0, 0, 0]))
    P = np.array([kernel._point_at(seq, s, x) for x in pos])
    # (the corner moves to a whole number of stitches from the line's end: 8, at 4.8 cm)
    assert np.allclose(P[k], [0.048, 0, 0], atol=1e-9) and np.allclose(P[k + 1], P[-1])
    assert k == 2 and np.allclose(P[:k + 1, 1], 0)    # two level edges of 2.4 cm
    pos, k = kernel.side_positions(seq, s, t, 1.5 * unit, unit, spacing,
                                   np.array([-1.0, 0, 0]), np.array([0.5, -1.0, 0]))
    P = np.array([kernel._point_at(seq, s, x) for x in pos])
    assert k == 0 and np.allclose(P[1], [0.048, 0, 0], atol=1e-9) and len(P) == 3
    straight, s2 = _polyline([0, 0, 0], [0.01, 0.015, 0])
    assert kernel.side_positions(straight, s2, straight[:, 1], 1.5 * unit, unit, spacing,
                                 np.array([1.0, 0, 0]), np.array([1.0, 0, 0])) is None


def test_cylinder_from_arcsim_becomes_rings_of_quads():
    m = read_mesh_file(shared_file("arcsim-garments", "cylinder.obj"))
    r, sm, rr = through_the_pipeline(m.vertices, m.offsets, m.corners,
                                     seeds=[{"lowest": "z"}])
    assert r.report["row_kinds"] == {"ring": r.report["rows"]}
    assert (np.diff(r.mesh.face_offsets) == 4).all()
    assert rr.converged
    error = shape_error(m.vertices, m.offsets, m.corners, sm)
    print(f"cylinder: Hausdorff {100 * error:.2f} % of the diagonal")
    assert error < 0.01
    assert stitch_size_share(sm, SIZE) >= 0.95


def test_a_closed_mesh_starts_at_its_seed_point_and_ends_at_a_tip():
    v, o, c = generators.ellipsoid(0.1, 0.15, 0.1, segments=24)
    r, sm, rr = through_the_pipeline(v, o, c, seeds=[{"point": [0.0, -0.15, 0.0]}])
    kinds = r.report["row_kinds"]
    assert kinds["fan from a point"] == 1 and kinds["fan to a tip"] == 1
    assert r.report["mismatched"] == 0
    # the first row fans out of the seed point: its faces share the vertex nearest the seed
    first = np.flatnonzero(r.mesh.face_row == 0)
    corner0 = r.mesh.face_vertices[r.mesh.face_offsets[first]]
    assert len(np.unique(corner0)) == 1
    assert np.linalg.norm(r.mesh.vertices[corner0[0]] - [0, -0.15, 0]) < 0.01
    error = shape_error(v, o, c, sm)
    print(f"ellipsoid: Hausdorff {100 * error:.2f} % of the diagonal")
    assert error < 0.01
    assert stitch_size_share(sm, SIZE) >= 0.95


def test_a_tube_that_splits_in_two_is_joined_through_a_bridge_at_the_saddle():
    v, o, c = generators.branching_tube()
    r, sm, rr = through_the_pipeline(v, o, c)
    assert r.report["row_kinds"].get("split ring (bridge course edges)") == 1
    # the bridge: two course edges, each the top of both faces beside it, meeting at the
    # time function's saddle, which on this mesh is the crotch point on the symmetry plane:
    # x = z = 0, where the smooth union's two branch distances are equal, at the height
    # where that distance is radius + k ln 2 (the generator's blend)
    lm = r.mesh
    bridge = np.flatnonzero(lm.edge_flags & FLAG_MISMATCH)
    assert len(bridge) == 2
    shared = np.intersect1d(lm.edges[bridge[0]], lm.edges[bridge[1]])
    axis = np.array([0.12, 0.25]) / np.hypot(0.12, 0.25)
    crotch = np.array([0.0, (0.05 + 0.025 * np.log(2)) / axis[0], 0.0])
    assert np.linalg.norm(lm.vertices[shared[0]] - crotch) < 0.005
    assert lm.n_rows() == r.report["rows"]
    error = shape_error(v, o, c, sm)
    print(f"branching tube: Hausdorff {100 * error:.2f} % of the diagonal")
    assert error < 0.01
    assert stitch_size_share(sm, SIZE) >= 0.95
    assert rr.converged


def test_the_arcsim_sleeve_keeps_its_shape_and_stitch_size():
    m = read_mesh_file(shared_file("arcsim-garments", "sleeve.obj"))
    size = SIZE
    r, sm, rr = through_the_pipeline(m.vertices, m.offsets, m.corners, size=size,
                                     seeds=[{"lowest": "x"}])
    error = shape_error(m.vertices, m.offsets, m.corners, sm)
    print(f"sleeve: Hausdorff {100 * error:.2f} % of the diagonal")
    assert error < 0.01
    assert stitch_size_share(sm, size) >= 0.95


@pytest.mark.parametrize("name", ["pants3", "dress4"])
def test_arcsim_garments_keep_their_shape_and_stitch_size_and_relax_unfolded(name):
    """Trousers (a split into legs, the waist seeded) and a dress (armholes, neck and shoulder
    ridges) through remesh, tessellate, 2x2 rib and mesh-relax: every invariant, no inverted
    face, the stitch size on 95 % of the faces, and the shape (the dress's strap, narrower
    than a face, leaves its row's end side bent round its base: see side_positions)."""
    m = read_mesh_file(shared_file("arcsim-garments", f"{name}.obj"))
    # 60 steps: the folds seen while this was built came in the first 30 (the scenes run 300)
    r, sm, rr = through_the_pipeline(m.vertices, m.offsets, m.corners, max_steps=60)
    error = shape_error(m.vertices, m.offsets, m.corners, sm)
    print(f"{name}: Hausdorff {100 * error:.2f} % of the diagonal")
    assert error < 0.01
    assert stitch_size_share(sm, SIZE) >= 0.95
    if name == "pants3":
        assert r.report["row_kinds"].get("split ring (bridge course edges)") == 1


# -- bad input -----------------------------------------------------------------------------

def test_a_non_manifold_mesh_is_refused_naming_the_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    c = np.array([0, 1, 2, 1, 0, 3, 0, 1, 4])
    with pytest.raises(MeshError, match="non-manifold"):
        remesh(v, np.array([0, 3, 6, 9]), c, dict(stage_defaults("remesh")), SIZE)


def test_a_stitch_size_in_the_wrong_units_is_refused_before_any_work():
    v, o, c = generators.tube(0.05, 0.1, segments=12, rings=4)
    with pytest.raises(ConfigError, match="faces across this mesh") as info:
        remesh(v, o, c, dict(stage_defaults("remesh")), (1e-9, 1e-9))
    assert info.value.element == "key stitch_size"


def test_a_seed_point_far_from_the_mesh_names_nothing():
    v, o, c = generators.tube(0.05, 0.1, segments=12, rings=4)
    params = dict(stage_defaults("remesh"), seeds=[{"point": [5.0, 5.0, 5.0]}])
    with pytest.raises(ConfigError, match="names no border and no vertex") as info:
        remesh(v, o, c, params, SIZE)
    assert "seeds[0].point" in info.value.element


def _square_with_three_holes():
    """A square (0.2 across) with three small holes about as far from its outline, which
    seeds it: the last band holds its lower course line and the three holes."""
    V, T, idx = grid(41, 0.2)
    centre = [(20, 13), (20, 27), (27, 20)]                # three holes of 2 x 2 cells
    holes = np.zeros(len(T), bool)
    cells = np.arange(len(T)) % (40 * 40)
    row, col = cells // 40, cells % 40
    for r0, c0 in centre:
        holes |= (row >= r0) & (row < r0 + 2) & (col >= c0) & (col < c0 + 2)
    T = T[~holes]
    return V, np.arange(0, 3 * len(T) + 1, 3), T.ravel()


def test_a_sweater_body_that_splits_into_body_and_both_sleeves_in_one_row_is_bridged():
    """The generated sweater (marching cubes) seeded at its hem: at the armpits the body's
    ring splits into three at once (the body going on up to the neck, and both sleeves),
    which one row carries, its top a line round all three joined by two bridges at the
    saddles; every tessellate invariant, and the shape within 1 %."""
    v, o, c = generators.sweater()
    size = (0.006, 0.005)
    r = remesh(v, o, c, dict(stage_defaults("remesh"), seeds=[{"lowest": "y"}]), size)
    assert r.report["row_kinds"].get("split ring into 3 (bridge course edges)") == 1
    res = tessellate(r.mesh, size, stage_defaults("tessellate"))
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    assert shape_error(v, o, c, res.mesh) < 0.01


def test_a_glove_splits_off_its_thumb_then_four_fingers_each_closing_at_a_tip():
    """The generated glove seeded at the wrist, as its scene has it: one split for the thumb,
    one row splitting into the palm's four fingers, five fans at the tips; every tessellate
    invariant, and the shape within 2 % (the finger tips' domes, 9 mm across, under fans of
    rows 9.6 mm tall)."""
    v, o, c = generators.glove()
    size = (0.004, 0.0032)
    params = dict(stage_defaults("remesh"), seeds=[{"lowest": "y"}], face_stitches=[2, 3])
    r = remesh(v, o, c, params, size)
    kinds = r.report["row_kinds"]
    assert kinds["fan to a tip"] == 5 and kinds["split ring (bridge course edges)"] == 1
    assert kinds["split ring into 4 (bridge course edges)"] == 1
    res = tessellate(r.mesh, size, stage_defaults("tessellate"))
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    assert shape_error(v, o, c, res.mesh) < 0.02


def test_a_band_with_more_loops_than_a_row_can_carry_is_refused_with_its_faces(monkeypatch):
    """A square seeded along its outline with three small holes about as far from it, where
    a row may split into two at most: refused, its faces named."""
    V, o, c = _square_with_three_holes()
    monkeypatch.setattr(kernel, "MAX_BRANCHES", 2)
    params = dict(stage_defaults("remesh"), seeds=[{"lowest": "y"}])
    with pytest.raises(RemeshError, match="boundary loops") as info:
        remesh(V, o, c, params, (0.01, 0.02))
    assert info.value.faces


def test_the_command_leaves_no_output_on_failure_and_writes_a_labelled_mesh(tmp_path):
    v, o, c = generators.tube(0.05, 0.1, segments=12, rings=4)
    obj = write_obj(str(tmp_path / "tube.obj"), v, o, c)
    out = str(tmp_path / "remesh.h5")
    res = run_tool("stitchmesh-remesh", obj, "-o", out, "--stitch-size", "0.006", "0.005",
                   "--vtk")
    assert res.returncode == 0, res.stderr
    assert os.path.exists(out) and os.path.exists(str(tmp_path / "remesh.vtu"))
    info = run_tool("stitchmesh-info", out)
    assert info.returncode == 0 and "labelled-mesh" in info.stdout
    bad = run_tool("stitchmesh-remesh", obj, "-o", out, "--stitch-size", "0.006", "0.005",
                   "--set", "seeds=[{point=[9,9,9]}]")
    assert bad.returncode == 2 and "names no border" in bad.stderr
    assert not os.path.exists(out)
    assert run_tool("stitchmesh-remesh", "--help").returncode == 0
