"""remesh seeds as a knitter places them (issue 29 item 1): a flat piece cast on along one
border side (extent = "side") knits straight rows up it, not rings round its border; a closed
piece seeded "lowest" where it is flat (a capped cylinder) starts at the cap's centre, so its
rows are level rings; the border-side split shared with label; bad seeds refused."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.errors import ConfigError
from stitchmesh.numerics import garment_shapes, generators
from stitchmesh.numerics.border_sides import loop_corners, split_at_corners
from stitchmesh.numerics.topology import boundary_loops, build_edges
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.mesh_relax.kernel import relax
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.remesh.seeds import check_seeds, flat_cap_centre
from stitchmesh.stages.tessellate.kernel import tessellate

SIZE = (0.005, 0.004)
FACE_HEIGHT = 3 * SIZE[1]           # the default face_stitches = [4, 3]


def face_centroids(mesh) -> np.ndarray:
    """(F, 3) the mean of each face's corners."""
    sizes = np.diff(mesh.face_offsets)
    face = np.repeat(np.arange(mesh.n_faces), sizes)
    sums = np.zeros((mesh.n_faces, 3))
    np.add.at(sums, face, mesh.vertices[mesh.face_vertices])
    return sums / sizes[:, None]


def remeshed(V, o, c, **params):
    return remesh(V, o, c, dict(stage_defaults("remesh"), **params), SIZE)


def capped_cylinder(radius=0.03, height=0.06, segments=24, rings=6):
    """A closed cylinder round the y axis: the tube generator's quads and a triangle fan on
    each end, the fans' centres on the axis (the caps flat at y = 0 and y = height)."""
    V, o, c = generators.tube(radius, height, segments, rings)
    n = len(V)
    V = np.vstack([V, [[0.0, 0.0, 0.0], [0.0, height, 0.0]]])
    bottom, top = np.arange(segments), rings * segments + np.arange(segments)
    fans = [np.array([n, bottom[(k + 1) % segments], bottom[k]]) for k in range(segments)]
    fans += [np.array([n + 1, top[k], top[(k + 1) % segments]]) for k in range(segments)]
    faces = [c[o[f]:o[f + 1]] for f in range(len(o) - 1)] + fans
    offsets = np.concatenate([[0], np.cumsum([len(f) for f in faces])])
    return V, offsets, np.concatenate(faces)


def test_a_sheet_cast_on_along_its_bottom_side_knits_straight_rows_up_it():
    """extent = "side": every band a strip (no fan to or from a corner), only quads, rows
    ordered by height with each row's faces at one height to within a quarter row, and as many
    rows as the sheet is face rows tall; then tessellate and mesh-relax leave no inverted face."""
    V, o, c = generators.sheet(0.1, 0.08, 6, 5)
    r = remeshed(V, o, c, seeds=[{"lowest": "y", "extent": "side"}])
    assert r.report["row_kinds"] == {"strip": r.report["rows"]}
    assert r.report["rows"] == round(0.08 / FACE_HEIGHT)
    m = r.mesh
    assert (np.diff(m.face_offsets) == 4).all()
    y = face_centroids(m)[:, 1]
    rows = np.unique(m.face_row)
    row_y = np.array([np.median(y[m.face_row == k]) for k in rows])
    assert (np.diff(row_y) > 0.5 * FACE_HEIGHT).all()
    spread = [np.ptp(y[m.face_row == k]) for k in rows[1:-1]]     # the inner rows
    assert max(spread) < 0.25 * FACE_HEIGHT
    res = tessellate(m, SIZE, stage_defaults("tessellate"))
    rr = relax(res.mesh, res.input_mesh, dict(stage_defaults("mesh-relax"), max_steps=200))
    assert len(rr.inverted) == 0


def test_a_sheet_seeded_by_its_whole_border_loop_knits_rings_instead():
    """The default extent = "loop" takes the sheet's only border loop: rows run round it to
    the centre, so some row's faces span most of the sheet's height (the rings' sides)."""
    V, o, c = generators.sheet(0.1, 0.08, 6, 5)
    m = remeshed(V, o, c, seeds=[{"lowest": "y"}]).mesh
    y = face_centroids(m)[:, 1]
    assert max(np.ptp(y[m.face_row == k]) for k in np.unique(m.face_row)) > 0.04


def test_a_side_seed_by_point_takes_the_side_nearest_the_point():
    """{ point, extent = "side" } near the sheet's left side: rows run up from x = 0, so the
    rows are ordered along x."""
    V, o, c = generators.sheet(0.08, 0.1, 5, 6)
    r = remeshed(V, o, c, seeds=[{"point": [0.0, 0.05, 0.0], "extent": "side"}])
    assert r.report["row_kinds"] == {"strip": r.report["rows"]}
    x = face_centroids(r.mesh)[:, 0]
    row_x = [np.median(x[r.mesh.face_row == k]) for k in np.unique(r.mesh.face_row)]
    assert (np.diff(row_x) > 0).all()


def test_a_closed_capped_cylinder_starts_at_its_caps_centre_and_knits_level_rings():
    """lowest = "y" on a closed piece whose lowest part is a flat cap: the source is the cap
    vertex nearest its centre (on the axis), not one of the rim's; the cylinder's rows then
    lie level: each side row's faces within a quarter row of one height."""
    V, o, c = capped_cylinder()
    r = remeshed(V, o, c, seeds=[{"lowest": "y"}])
    assert any("centre of its flat cap" in n for n in r.notes)
    m = r.mesh
    cent = face_centroids(m)
    side = np.hypot(cent[:, 0], cent[:, 2]) > 0.9 * 0.03
    side &= (cent[:, 1] > FACE_HEIGHT) & (cent[:, 1] < 0.06 - FACE_HEIGHT)
    spread = [np.ptp(cent[side & (m.face_row == k), 1]) for k in np.unique(m.face_row[side])]
    assert max(spread) < 0.25 * FACE_HEIGHT


def test_the_flat_cap_centre_is_the_cap_vertex_nearest_its_centroid():
    """A 5 x 5 grid at y = 0 under a raised vertex: the grid's middle vertex; a piece whose
    lowest point is one vertex starts there."""
    x, z = np.meshgrid(np.arange(5.0), np.arange(5.0))
    V = np.stack([x.ravel(), np.zeros(25), z.ravel()], 1)
    V = np.vstack([V, [[2.0, 3.0, 2.0]]])
    v, cap = flat_cap_centre(V, np.arange(26), 1, 1.0)
    assert (v, cap) == (12, 25)
    V[7, 1] = -0.5
    assert flat_cap_centre(V, np.arange(26), 1, 1.0) == (7, 1)


def test_border_sides_split_a_square_at_its_four_corners_and_a_rim_not_at_all():
    k = 40
    square = np.concatenate([np.stack([np.linspace(0, 1, 11)[:-1], np.zeros(10)], 1),
                             np.stack([np.ones(10), np.linspace(0, 1, 11)[:-1]], 1),
                             np.stack([np.linspace(1, 0, 11)[:-1], np.ones(10)], 1),
                             np.stack([np.zeros(10), np.linspace(1, 0, 11)[:-1]], 1)])
    square = np.column_stack([square, np.zeros(k)])
    at = loop_corners(square, 50.0)
    assert at.tolist() == [0, 10, 20, 30]
    sides = split_at_corners(np.arange(k), np.arange(k), at)
    assert [len(vs) for vs, _ in sides] == [11] * 4
    assert sum(len(es) for _, es in sides) == k
    ring = np.column_stack([np.cos(np.arange(12) * np.pi / 6), np.sin(np.arange(12) * np.pi / 6),
                            np.zeros(12)])
    assert loop_corners(ring, 25.0).size == 0         # 30 degree turns, all alike: a rim


@pytest.mark.parametrize("seed, fix", [
    ({"vertices": [0, 1], "extent": "side"}, "leave extent out"),
    ({"lowest": "y", "extent": "edge"}, "extent = \"side\""),
])
def test_a_bad_extent_is_refused_naming_its_key(seed, fix):
    with pytest.raises(ConfigError) as err:
        check_seeds([seed], "remesh.seeds", "pipeline.toml")
    assert err.value.element == "key remesh.seeds[0].extent"
    assert fix in err.value.fix


def sleeve_row_deviation(mesh, side: float) -> np.ndarray:
    """(k,) degrees by which the course edges on the generated sweater's sleeve (``side`` +1
    or -1 along x), from 0.15 m past the sleeve skeleton's start to its cuff, turn from
    perpendicular to the sleeve's axis."""
    from stitchmesh.formats.schema import EDGE_COURSE
    body, length, sleeve, reach, drop = 0.16, 0.5, 0.05, 0.45, 0.3    # the generator's defaults
    a = np.array([side * 0.75 * body, length - 1.2 * sleeve, 0.0])
    b = np.array([side * (0.75 * body + reach), length - 1.2 * sleeve - drop * reach, 0.0])
    axis = (b - a) / np.linalg.norm(b - a)
    E = mesh.edges[mesh.edge_label == EDGE_COURSE]
    P = mesh.vertices
    along = (0.5 * (P[E[:, 0]] + P[E[:, 1]]) - a) @ axis
    d = P[E[:, 1]] - P[E[:, 0]]
    d /= np.linalg.norm(d, axis=1)[:, None]
    on = (along > 0.15) & (along < reach - 0.01)
    return np.degrees(np.arcsin(np.clip(np.abs(d[on] @ axis), 0, 1)))


@pytest.fixture(scope="module")
def sweater():
    return generators.sweater()


CUFFS = [{"point": [0.57, 0.305, 0.0]}, {"point": [-0.57, 0.305, 0.0]}]


def test_a_sweater_seeded_at_its_hem_and_cuffs_knits_its_sleeves_round_the_arms(sweater):
    """Hem and both cuffs as seeds (the least of their distances): the rows meet at the
    underarms and merge there (a merge ring of three), and 95 % of the sleeves' course edges lie
    within 20 degrees of perpendicular to the sleeve axis (issue 29: rows round the arm), where
    seeding the hem alone leaves fewer than 80 % so (the rows arc over the shoulders)."""
    V, o, c = sweater
    both = remeshed(V, o, c, seeds=[{"lowest": "y"}, *CUFFS])
    hem = remeshed(V, o, c, seeds=[{"lowest": "y"}])
    assert "merge ring of 3 (bridge course edges)" in both.report["row_kinds"]
    for side in (1.0, -1.0):
        assert np.mean(sleeve_row_deviation(both.mesh, side) <= 20) >= 0.95
        assert np.mean(sleeve_row_deviation(hem.mesh, side) <= 20) < 0.8


def test_timed_distance_is_the_least_of_each_seeds_time_plus_its_distance():
    """A 1 x 0.2 strip seeded at x = 0 (time 0) and x = 1 (time 0.33, rounded to 0.3: rows of
    0.1): t = min(x, 0.3 + 1 - x) to the heat method's accuracy, the fronts meeting at 0.65."""
    from stitchmesh.stages.remesh.kernel import timed_distance
    n, m = 51, 11
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 0.2, m))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * m)], 1)
    idx = np.arange(n * m).reshape(m, n)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(),
                  idx[1:, :-1].ravel())
    T = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    t, timed = timed_distance(V, T, [(idx[:, 0], 0.0), (idx[:, -1], 0.33)], 1.0, 0.1)
    assert timed == [(1, pytest.approx(0.3))]
    exact = np.minimum(V[:, 0], 0.3 + 1 - V[:, 0])
    assert np.abs(t - exact).max() < 0.02


@pytest.mark.parametrize("value", [-0.1, True, "0.2", float("inf"), 1e7])
def test_a_bad_seed_time_is_refused_naming_its_key(value):
    with pytest.raises(ConfigError) as err:
        check_seeds([{"lowest": "y", "time": value}], "remesh.seeds", "pipeline.toml")
    assert err.value.element == "key remesh.seeds[0].time"


@pytest.mark.parametrize("angle, a, b, centre", [
    (0.0, 0.008, 0.004, 0.06),      # a button hole inside one row: refused before
    (30.0, 0.02, 0.006, 0.05),      # a slanted slot whose top grazed a course line: refused
    (45.0, 0.015, 0.004, 0.03),
    (0.0, 0.03, 0.008, 0.054),      # an eye slot across course lines: knitted before too
])
def test_the_rows_of_a_cap_pass_on_both_sides_of_a_hole(angle, a, b, centre):
    """A hole in the band (issue 29 item 2): remesh finds it and runs the rows across it as if
    it were closed (bound off below, cast on above), so the rows more than two rows from it lie
    level, within a quarter row (the geodesic distance round the big slot alone bends them by
    0.18 rows, and the other three were refused); then tessellate and mesh-relax leave no
    inverted face. The hole stays a hole: the stitch mesh has two border loops."""
    (V, o, c), taken = garment_shapes.cap_with_hole(angle, a, b, centre)
    assert taken > 0
    r = remeshed(V, o, c, seeds=[{"lowest": "y"}])
    assert any(n.startswith("1 hole(s)") for n in r.notes)
    cen = face_centroids(r.mesh)
    far = (np.linalg.norm(cen - [0.0, centre, 0.1], axis=1) > max(a, b) + 2 * FACE_HEIGHT)
    far &= cen[:, 1] < 0.095                                    # the band, not the crown
    rows = r.mesh.face_row
    assert max(np.ptp(cen[far & (rows == k), 1]) for k in np.unique(rows[far])) \
        < 0.25 * FACE_HEIGHT
    res = tessellate(r.mesh, SIZE, stage_defaults("tessellate"))
    sm = res.mesh
    topo = build_edges(sm.face_offsets, sm.face_vertices, sm.n_vertices)
    assert len(boundary_loops(sm.face_offsets, sm.face_vertices, topo)) == 2
    rr = relax(sm, res.input_mesh, dict(stage_defaults("mesh-relax"), max_steps=150))
    assert len(rr.inverted) == 0


def test_seed_times_count_from_the_earliest_and_a_seed_after_every_row_is_refused():
    """Only differences of time place rows: a lone seed at time 1000 m knits the sheet's 7 rows
    as at time 0 (it asked for 83,339 course lines before); a second seed starting more than
    the mesh's diagonal after the first would start no row, and is refused naming its key."""
    V, o, c = generators.sheet(0.1, 0.08, 6, 5)
    side = {"lowest": "y", "extent": "side"}
    late = remeshed(V, o, c, seeds=[{**side, "time": 1000.0}])
    plain = remeshed(V, o, c, seeds=[side])
    assert late.report == plain.report
    assert np.array_equal(late.mesh.vertices, plain.mesh.vertices)
    with pytest.raises(ConfigError) as err:
        remeshed(V, o, c, seeds=[side, {"point": [0.1, 0.04, 0.0], "extent": "side",
                                        "time": 1000.0}])
    assert err.value.element == "key remesh.seeds[1].time"


JACKET_CUFFS = [{"point": [0.48, 0.528, 0.0]}, {"point": [-0.48, 0.528, 0.0]}]
JACKET_SIZE = (0.0147, 0.0122)           # about 6,000 stitch faces (bench/garment_suite_bench)


@pytest.mark.parametrize("seeds, kind", [
    ([{"lowest": "y", "extent": "side"}, *JACKET_CUFFS], "strip merging 2 ring(s)"),
    ([{"lowest": "y", "extent": "side"}], "strip splitting off 1 ring(s)"),   # one per sleeve
])
def test_a_jacket_open_at_the_front_joins_its_sleeve_rings_to_its_body_strip(seeds, kind):
    """A jacket whose one border loop runs round the hem, both front edges and the neck: the
    body is knitted as open rows (a strip) and the sleeves as rings. Where they meet, one band
    holds the strip's boundary (both course lines) and the sleeve rings; it used to be refused
    ("a boundary loop holds both course lines and another loop besides"). The rings are now
    bridged into the strip's lower line at the time function's saddles (cuffs seeded: they
    merge into it) or its upper line (hem alone: they split off it), as rings merge into rings.
    The labelled mesh is a valid stitch-mesh file, every face has two wale edges, and it covers
    the input's area."""
    from stitchmesh.formats.hdf5 import StageFile, provenance, validate_stage_file
    from stitchmesh.formats.schema import EDGE_WALE

    V, o, c = garment_shapes.GENERATORS["jacket_open_front"]()
    res = remesh(V, o, c, dict(stage_defaults("remesh"), seeds=seeds), JACKET_SIZE)
    m = res.mesh
    assert any(k.startswith(kind) for k in res.report["row_kinds"]), res.report["row_kinds"]
    attrs = provenance("labelled-mesh", {}, "test", "m", "jacket", vertices_exact=False)
    validate_stage_file(StageFile("labelled-mesh", m, attrs, None, None))
    wale_per_face = np.zeros(m.n_faces, np.int64)
    for f in range(m.n_faces):
        wale_per_face[f] = int((m.edge_label[m.face_edges[m.face_offsets[f]:m.face_offsets[f + 1]]]
                                == EDGE_WALE).sum())
    assert (wale_per_face == 2).all()
    from stitchmesh.numerics.triangles import fan_triangulate

    def area(X, offsets, corners):
        T, _ = fan_triangulate(offsets, corners)
        return 0.5 * np.linalg.norm(np.cross(X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]]),
                                    axis=1).sum()

    area_in, area_out = area(V, o, c), area(m.vertices, m.face_offsets, m.face_vertices)
    assert abs(area_out / area_in - 1) < 0.05
