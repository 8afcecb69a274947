"""Semantic checks of schema meshes and yarns. Each failure names the element and the fix.

Structure (datasets present, dtypes, shapes) is checked in hdf5.py before any array is read;
these checks run on arrays already in memory, by readers and by writers alike.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import SchemaError
from stitchmesh.formats.mesh import KnitMesh, YarnSet
from stitchmesh.formats.schema import (EDGE_COURSE, EDGE_WALE, FLAG_CABLE, FLAG_MISMATCH,
                                       MAX_CABLE_SHIFT, MAX_COORDINATE, MAX_OFFSET, MAX_RATIO,
                                       POINT_ROLE_NAMES, REBUILD_TOLERANCE, SIDE_LEFT_WALE,
                                       SIDE_RIGHT_WALE, YARN_KIND_NAMES)
from stitchmesh.numerics.topology import corner_faces, next_corner

REWRITE = "rewrite the file with the stage that made it (or fix the program that wrote it)"


def _fail(message: str, path: str | None, element: str, fix: str = REWRITE) -> None:
    raise SchemaError(message, path=path, element=element, fix=fix)


def check_polygons(m: KnitMesh, path: str | None, group: str) -> None:
    """Offsets, corner ranges, edges, face_edges and edge_faces agree with each other."""
    o = m.face_offsets
    if len(o) == 0 or o[0] != 0:
        _fail("face_offsets must start at 0", path, f"/{group}/face_offsets")
    sizes = np.diff(o)
    if (sizes < 3).any():
        f = int(np.flatnonzero(sizes < 3)[0])
        _fail(f"face has {sizes[f]} corners (needs at least 3)", path, f"/{group} face {f}")
    if o[-1] != len(m.face_vertices) or len(m.face_edges) != len(m.face_vertices):
        _fail(f"face_offsets ends at {o[-1]} but there are {len(m.face_vertices)} face_vertices "
              f"and {len(m.face_edges)} face_edges", path, f"/{group}/face_offsets")
    nv, ne = m.n_vertices, m.n_edges
    for name, arr, hi in (("face_vertices", m.face_vertices, nv), ("edges", m.edges, nv),
                          ("face_edges", m.face_edges, ne)):
        bad = np.flatnonzero((arr < 0) | (arr >= hi)) if arr.size else np.zeros(0, int)
        if bad.size:
            _fail(f"index {arr.ravel()[bad[0]]} out of range [0, {hi})", path,
                  f"/{group}/{name}[{bad[0]}]")
    if ne and (m.edges[:, 0] >= m.edges[:, 1]).any():
        e = int(np.flatnonzero(m.edges[:, 0] >= m.edges[:, 1])[0])
        _fail("edge vertices must be sorted (v0 < v1)", path, f"/{group} edge {e}")
    key = m.edges[:, 0] * np.int64(max(nv, 1)) + m.edges[:, 1]
    if ne > 1 and (np.diff(key) <= 0).any():
        e = int(np.flatnonzero(np.diff(key) <= 0)[0]) + 1
        _fail("edges must be unique and sorted lexicographically", path, f"/{group} edge {e}")
    nxt = next_corner(o)
    a, b = m.face_vertices, m.face_vertices[nxt]
    ev = m.edges[m.face_edges]
    wrong = np.flatnonzero((np.minimum(a, b) != ev[:, 0]) | (np.maximum(a, b) != ev[:, 1]))
    if wrong.size:
        f = int(corner_faces(o)[wrong[0]])
        _fail(f"face slot {wrong[0] - o[f]} names edge {m.face_edges[wrong[0]]} which does not "
              f"join its corners", path, f"/{group} face {f}")
    count = np.bincount(m.face_edges, minlength=ne)
    if (count == 0).any() or (count > 2).any():
        e = int(np.flatnonzero((count == 0) | (count > 2))[0])
        _fail(f"edge is used by {count[e]} face slots (must be 1 or 2)", path, f"/{group} edge {e}")
    faces_of = corner_faces(o)
    ef = m.edge_faces
    bad = np.flatnonzero(((ef < -1) | (ef >= m.n_faces)).any(axis=1)) if ne else np.zeros(0, int)
    if bad.size:
        _fail(f"edge_faces {ef[bad[0]].tolist()} names no face (faces are 0..{m.n_faces - 1}, "
              "-1 for none)", path, f"/{group}/edge_faces[{bad[0]}]")
    expect_second = count == 2
    if ((ef[:, 1] >= 0) != expect_second).any() or (ef[:, 0] < 0).any():
        e = int(np.flatnonzero(((ef[:, 1] >= 0) != expect_second) | (ef[:, 0] < 0))[0])
        _fail("edge_faces disagrees with face_edges", path, f"/{group} edge {e}")
    member = np.zeros(ne, dtype=np.int64)
    np.add.at(member, m.face_edges, (faces_of == ef[m.face_edges, 0]) | (faces_of == ef[m.face_edges, 1]))
    if (member != count).any():
        e = int(np.flatnonzero(member != count)[0])
        _fail("edge_faces names a face that does not use the edge", path, f"/{group} edge {e}")
    forward = (a < b).astype(np.int64)
    fwd = np.bincount(m.face_edges, weights=forward, minlength=ne)
    bad = np.flatnonzero(expect_second & (fwd != 1))
    if bad.size:
        e = int(bad[0])
        _fail("the two faces of the edge traverse it in the same direction (inconsistent "
              "orientation)", path, f"/{group} edge {e} (vertices {m.edges[e, 0]}-{m.edges[e, 1]})")


def check_labels(m: KnitMesh, path: str | None, group: str) -> None:
    """Two wale edges per face in the canonical slots, rows, and mismatch flags."""
    f_count = m.n_faces
    if len(m.edge_label) != m.n_edges or len(m.edge_flags) != m.n_edges:
        _fail("edge_label and edge_flags need one entry per edge", path, f"/{group}/edge_label")
    if len(m.face_row) != f_count or len(m.face_bottom_count) != f_count:
        _fail("face_row and face_bottom_count need one entry per face", path, f"/{group}/face_row")
    bad = np.flatnonzero((m.edge_label != EDGE_WALE) & (m.edge_label != EDGE_COURSE))
    if bad.size:
        _fail(f"edge label {m.edge_label[bad[0]]} is neither wale (1) nor course (2)", path,
              f"/{group} edge {bad[0]}")
    sizes = m.face_sizes()
    b = m.face_bottom_count
    bad = np.flatnonzero((b < 0) | (b > sizes - 2))
    if bad.size:
        _fail(f"face_bottom_count {b[bad[0]]} does not fit a face of {sizes[bad[0]]} edges", path,
              f"/{group} face {bad[0]}")
    sides = m.slot_sides()
    is_wale_slot = (sides == SIDE_RIGHT_WALE) | (sides == SIDE_LEFT_WALE)
    wale = m.edge_label[m.face_edges] == EDGE_WALE
    wrong = np.flatnonzero(is_wale_slot != wale)
    if wrong.size:
        f = int(m.slot_faces()[wrong[0]])
        n_wale = int(wale[m.face_offsets[f]:m.face_offsets[f + 1]].sum())
        _fail(f"face has {n_wale} wale edges, or they are not in the canonical slots "
              f"(slot {b[f]} and the last slot); every face needs exactly two", path,
              f"/{group} face {f}")
    rows = m.face_row.astype(np.int64)
    if f_count and (rows.min() < 0 or len(np.unique(rows)) != rows.max() + 1):
        _fail("face_row must number the rows 0..R-1 without gaps", path, f"/{group}/face_row")
    ef = m.edge_faces
    inner_wale = np.flatnonzero((m.edge_label == EDGE_WALE) & (ef[:, 1] >= 0))
    split = inner_wale[rows[ef[inner_wale, 0]] != rows[ef[inner_wale, 1]]]
    if split.size:
        e = int(split[0])
        _fail(f"wale edge joins faces of rows {rows[ef[e, 0]]} and {rows[ef[e, 1]]}", path,
              f"/{group} edge {e}", fix="a row is the set of faces joined by wale edges: renumber")
    mismatch = np.zeros(m.n_edges, dtype=bool)
    mismatch[m.mismatched_edges()] = True
    flagged = (m.edge_flags & FLAG_MISMATCH) != 0
    wrong = np.flatnonzero(mismatch != flagged)
    if wrong.size:
        e = int(wrong[0])
        _fail("edge_flags mismatch bit disagrees with the faces' bottom and top sides", path,
              f"/{group} edge {e}")


def check_stitch_fields(m: KnitMesh, path: str | None, group: str, n_input_faces: int,
                        input_sizes: np.ndarray) -> None:
    """Stitch types, parent faces and mean value coordinates of a stitch mesh."""
    names = m.stitch_type_names or []
    st = m.face_stitch_type
    if st is None or len(st) != m.n_faces:
        _fail("face_stitch_type needs one entry per face", path, f"/{group}/face_stitch_type")
    bad = np.flatnonzero((st < 0) | (st >= len(names)))
    if bad.size:
        _fail(f"stitch type code {st[bad[0]]} has no name in stitch_type_names", path,
              f"/{group} face {bad[0]}")
    for name, arr, size in (("face_parent", m.face_parent, m.n_faces),
                            ("vertex_parent_face", m.vertex_parent_face, m.n_vertices)):
        if arr is None or len(arr) != size:
            _fail(f"{name} needs {size} entries", path, f"/{group}/{name}")
        bad = np.flatnonzero((arr < 0) | (arr >= n_input_faces))
        if bad.size:
            _fail(f"parent face {arr[bad[0]]} is not a face of /input_mesh", path,
                  f"/{group}/{name}[{bad[0]}]")
    off, w = m.vertex_parent_offsets, m.vertex_parent_weights
    expect = np.concatenate([[0], np.cumsum(input_sizes[m.vertex_parent_face])])
    if off is None or w is None or len(off) != m.n_vertices + 1 or (off != expect).any():
        _fail("vertex_parent_offsets must give each vertex one weight per corner of its parent "
              "face", path, f"/{group}/vertex_parent_offsets")
    if len(w) != off[-1]:
        _fail("vertex_parent_weights length disagrees with vertex_parent_offsets", path,
              f"/{group}/vertex_parent_weights")
    for name in ("face_stretch_area", "face_stretch_course", "face_stretch_wale"):
        value = getattr(m, name)
        if value is not None and (len(value) != m.n_faces
                                  or not ((value >= 0) & (value <= MAX_RATIO)).all()):
            _fail(f"{name} needs one ratio per face from 0 to {MAX_RATIO:g}", path,
                  f"/{group}/{name}")
    check_cables(m, path, group)
    if m.stitch_type_colours is not None and m.stitch_type_colours.shape != (len(names), 3):
        _fail("stitch_type_colours needs one RGB row per stitch type name", path,
              f"/{group}/stitch_type_colours")
    bad = np.flatnonzero(~np.isfinite(w))
    if bad.size:
        v = int(np.searchsorted(off, bad[0], side="right") - 1)
        _fail(f"mean value coordinate {w[bad[0]]} of the vertex is not finite", path,
              f"/{group} vertex {v} (/{group}/vertex_parent_weights[{bad[0]}])")
    sums = np.add.reduceat(w, off[:-1]) if len(w) else np.zeros(0)
    bad = np.flatnonzero(~(np.abs(sums - 1.0) <= 1e-9))
    if bad.size:
        _fail(f"mean value coordinates of the vertex sum to {sums[bad[0]]:.12g}, not 1", path,
              f"/{group} vertex {bad[0]}")
    if len(set(names)) != len(names) or not all(isinstance(n, str) and n.strip() for n in names):
        _fail("stitch_type_names must be distinct, non-empty names", path,
              f"/{group}/stitch_type_names")


def check_cables(m: KnitMesh, path: str | None, group: str) -> None:
    """Cable edges carry the cable bit, a shift of 1 to MAX_CABLE_SHIFT stitches either way and
    an order of +1 or -1; other edges carry neither."""
    cable = (m.edge_flags & FLAG_CABLE) != 0
    for name, arr, ok_on, ok_off in (
            ("edge_cable_shift", m.edge_cable_shift,
             lambda a: (a != 0) & (np.abs(a.astype(np.int64)) <= MAX_CABLE_SHIFT), lambda a: a == 0),
            ("edge_cable_order", m.edge_cable_order, lambda a: np.abs(a) == 1, lambda a: a == 0)):
        if arr is None:
            continue
        bad = np.flatnonzero(np.where(cable, ~ok_on(arr), ~ok_off(arr)))
        if bad.size:
            e = int(bad[0])
            what = "a cable edge" if cable[e] else "an edge without the cable bit"
            _fail(f"{name} is {arr[e]} on {what}", path, f"/{group}/{name}[{e}]",
                  fix=f"cable edges shift by 1 to {MAX_CABLE_SHIFT} stitches (order +1 or -1); "
                      "other edges by 0")


def check_tessellation_fields(m: KnitMesh, input_mesh: KnitMesh, path: str | None) -> None:
    """Optional datasets of schema 1.1: edge_parent_edge and the input's edge_tessellation."""
    if m.edge_parent_edge is not None:
        pe = m.edge_parent_edge
        bad = np.flatnonzero((pe < -1) | (pe >= input_mesh.n_edges))
        if bad.size:
            _fail(f"parent edge {pe[bad[0]]} is not an edge of /input_mesh", path,
                  f"/mesh/edge_parent_edge[{bad[0]}]")
    n = input_mesh.edge_tessellation
    if n is not None:
        bad = np.flatnonzero(n < 0)
        if bad.size:
            _fail(f"tessellation value {n[bad[0]]} must not be negative", path,
                  f"/input_mesh/edge_tessellation[{bad[0]}]")
        if m.edge_parent_edge is not None:
            cut = np.bincount(m.edge_parent_edge[m.edge_parent_edge >= 0],
                              minlength=input_mesh.n_edges)
            bad = np.flatnonzero(cut != n)
            if bad.size:
                _fail(f"input edge {bad[0]} has tessellation value {n[bad[0]]} but "
                      f"{cut[bad[0]]} stitch edges lie on it", path,
                      f"/input_mesh/edge_tessellation[{bad[0]}]")


def check_yarns(y: YarnSet, mesh: KnitMesh, path: str | None, exact: bool = False) -> None:
    """The yarn group (2.0): sizes, finite values, ids in range, end tangent points, weights,
    contiguous yarn loops, and (``exact``) the embedding rebuilding every control point."""
    _check_yarn_sizes(y, path)
    _check_yarn_values(y, mesh, path)
    end = _check_end_points(y, path)
    _check_yarn_weights(y, mesh, path)
    _check_yarn_loops(y, path)
    if exact and len(y.point_position):
        _check_embedding(y, mesh, path, end)


def _check_yarn_sizes(y: YarnSet, path: str | None) -> None:
    """yarn_offsets rising from 0 to the points, one entry per yarn and per point in the
    per-yarn and per-point arrays, and enough control points for each yarn's curve."""
    from stitchmesh.numerics.splines import MIN_OPEN_POINTS

    off = y.yarn_offsets
    n = len(y.point_position)
    g = "/yarns"
    if (len(off) == 0 or off[0] != 0 or off[-1] != n or (np.diff(off) < 0).any()):
        _fail("yarn_offsets must rise from 0 to the number of control points", path,
              f"{g}/yarn_offsets")
    for name in ("yarn_closed", "yarn_kind", "yarn_row"):
        if len(getattr(y, name)) != y.n_yarns:
            _fail(f"{name} needs one entry per yarn ({y.n_yarns})", path, f"{g}/{name}")
    for name in ("point_radius", "point_face", "point_offset", "point_loop", "point_role"):
        if len(getattr(y, name)) != n:
            _fail(f"{name} needs one entry per control point ({n})", path, f"{g}/{name}")
    closed = np.asarray(y.yarn_closed, bool)
    sizes = np.diff(off)
    need = np.where(closed, 3, MIN_OPEN_POINTS)
    bad = np.flatnonzero(sizes < need)
    if bad.size:
        _fail(f"yarn {bad[0]} has {sizes[bad[0]]} control points; a"
              f"{' closed' if closed[bad[0]] else 'n open'} uniform Catmull-Rom yarn needs "
              f"{need[bad[0]]}", path, f"{g}/yarn_offsets[{bad[0]}]")


def _check_yarn_values(y: YarnSet, mesh: KnitMesh, path: str | None) -> None:
    """Finite positions, radii and offsets within their bounds; rows, kinds, roles and faces
    in range."""
    g = "/yarns"
    bad = np.flatnonzero(~np.isfinite(y.point_position).all(axis=1)
                         | (np.abs(y.point_position) > MAX_COORDINATE).any(axis=1))
    if bad.size:
        _fail(f"control point {bad[0]} is not finite or lies beyond {MAX_COORDINATE:g} scene "
              "units", path, f"{g}/point_position[{bad[0]}]")
    bad = np.flatnonzero(~(np.isfinite(y.point_radius) & (y.point_radius > 0)
                           & (y.point_radius <= MAX_COORDINATE)))
    if bad.size:
        _fail(f"control point {bad[0]} has radius {y.point_radius[bad[0]]}; radii are positive "
              f"and finite, at most {MAX_COORDINATE:g} scene units", path,
              f"{g}/point_radius[{bad[0]}]")
    rows = int(mesh.face_row.max()) + 1 if mesh.n_faces else 0
    bad = np.flatnonzero((y.yarn_row < 0) | (y.yarn_row >= max(rows, 1)))
    if bad.size:
        _fail(f"yarn {bad[0]} names stitch row {y.yarn_row[bad[0]]}; the mesh has rows 0..{rows - 1}",
              path, f"{g}/yarn_row[{bad[0]}]")
    bad = np.flatnonzero(~np.isfinite(y.point_offset) | (np.abs(y.point_offset) > MAX_OFFSET))
    if bad.size:
        _fail(f"control point {bad[0]} has normal offset {y.point_offset[bad[0]]} radii (at most "
              f"{MAX_OFFSET:g})", path, f"{g}/point_offset[{bad[0]}]")
    for name, arr, hi in (("yarn_kind", y.yarn_kind, len(YARN_KIND_NAMES)),
                          ("point_role", y.point_role, len(POINT_ROLE_NAMES)),
                          ("point_face", y.point_face, mesh.n_faces)):
        lo = -1 if name == "point_face" else 0
        bad = np.flatnonzero((arr < lo) | (arr >= hi))
        if bad.size:
            _fail(f"{name}[{bad[0]}] is {arr[bad[0]]}, outside {lo}..{hi - 1}", path,
                  f"{g}/{name}[{bad[0]}]")


def _check_end_points(y: YarnSet, path: str | None) -> np.ndarray:
    """(n,) bool, the end tangent points, checked to be exactly the first and last points of
    the open yarns, and to be the points without a face."""
    g = "/yarns"
    off = y.yarn_offsets
    n = len(y.point_position)
    end = y.point_role == POINT_ROLE_NAMES.index("end")
    want = np.zeros(n, bool)
    open_y = np.flatnonzero(~np.asarray(y.yarn_closed, bool))
    want[off[:-1][open_y]] = True
    want[off[1:][open_y] - 1] = True
    bad = np.flatnonzero(end != want)
    if bad.size:
        _fail(f"control point {bad[0]} {'is' if end[bad[0]] else 'is not'} an end tangent point; "
              "those are exactly the first and last points of every open yarn", path,
              f"{g}/point_role[{bad[0]}]")
    bad = np.flatnonzero(end != (y.point_face < 0))
    if bad.size:
        _fail(f"control point {bad[0]}: point_face is -1 exactly on end tangent points", path,
              f"{g}/point_face[{bad[0]}]")
    return end


def _check_yarn_weights(y: YarnSet, mesh: KnitMesh, path: str | None) -> None:
    """One weight per corner of each point's face, finite, summing to 1."""
    g = "/yarns"
    n = len(y.point_position)
    w_off = y.point_weight_offsets
    face_size = np.where(y.point_face >= 0, np.diff(mesh.face_offsets)[np.maximum(y.point_face, 0)], 0)
    if (len(w_off) != n + 1 or w_off[0] != 0 or w_off[-1] != len(y.point_weights)):
        _fail("point_weight_offsets must rise from 0 to the number of weights, one entry per "
              "control point and one more", path, f"{g}/point_weight_offsets")
    bad = np.flatnonzero(np.diff(w_off) != face_size)
    if bad.size:
        _fail(f"control point {bad[0]} has {np.diff(w_off)[bad[0]]} weights; its face has "
              f"{face_size[bad[0]]} corners", path, f"{g}/point_weight_offsets[{bad[0]}]")
    if not np.isfinite(y.point_weights).all():
        _fail("point weights must be finite", path, f"{g}/point_weights")
    owner = np.repeat(np.arange(n), np.diff(w_off))
    sums = np.bincount(owner, weights=y.point_weights, minlength=n)
    sums = np.where(face_size > 0, sums, 1.0)
    bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-6)
    if bad.size:
        _fail(f"the weights of control point {bad[0]} sum to {sums[bad[0]]:.9g}, not 1", path,
              f"{g}/point_weights")


def _check_yarn_loops(y: YarnSet, path: str | None) -> None:
    """Yarn-loop ids >= 0, each loop one contiguous run inside one yarn (a closed yarn's may
    wrap round its end)."""
    g = "/yarns"
    off = y.yarn_offsets
    n = len(y.point_position)
    closed = np.asarray(y.yarn_closed, bool)
    sizes = np.diff(off)
    loop = y.point_loop
    bad = np.flatnonzero((loop < 0) | (loop >= max(n, 1)))
    if bad.size:
        _fail(f"point_loop[{bad[0]}] is {loop[bad[0]]}; yarn-loop ids run from 0 to fewer than "
              f"the {n} control points", path, f"{g}/point_loop[{bad[0]}]")
    if not n:
        return
    start = np.ones(n, bool)
    start[1:] = loop[1:] != loop[:-1]
    start[off[:-1][sizes > 0]] = True
    run = np.flatnonzero(start)
    run_loop = loop[run]
    keep = np.ones(len(run), bool)
    yarn_of = np.searchsorted(off, run, side="right") - 1
    for yy in np.flatnonzero(closed & (sizes > 0)):
        runs = np.flatnonzero(yarn_of == yy)
        if len(runs) > 1 and run_loop[runs[0]] == run_loop[runs[-1]]:
            keep[runs[-1]] = False
    counts = np.bincount(run_loop[keep], minlength=int(loop.max()) + 1)
    bad = np.flatnonzero(counts > 1)
    if bad.size:
        _fail(f"yarn loop {bad[0]} is split into {counts[bad[0]]} runs of control points; "
              "each loop's points are consecutive along one yarn", path, f"{g}/point_loop")


def _check_embedding(y: YarnSet, mesh: KnitMesh, path, end) -> None:
    """Every control point is where its face, weights and offset put it; end tangent points
    continue their yarn's end segment (2 P[1] - P[2])."""
    from stitchmesh.numerics.embedding import embed, vertex_normals

    normals = vertex_normals(mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    pos = embed(mesh.vertices, normals, mesh.face_offsets, mesh.face_vertices, y.point_face,
                y.point_weight_offsets, y.point_weights, y.point_offset, y.point_radius)
    off = y.yarn_offsets
    open_y = np.flatnonzero(~np.asarray(y.yarn_closed, bool))
    lo, hi = off[:-1][open_y], off[1:][open_y]
    pos[lo] = 2 * y.point_position[lo + 1] - y.point_position[lo + 2]
    pos[hi - 1] = 2 * y.point_position[hi - 2] - y.point_position[hi - 3]
    scale = max(float(np.ptp(mesh.vertices, axis=0).max()), 1e-300)
    err = np.linalg.norm(pos - y.point_position, axis=1)
    bad = np.flatnonzero(err > REBUILD_TOLERANCE * scale)
    if bad.size:
        _fail(f"control point {bad[0]} is {err[bad[0]]:.3g} from where its face, weights and "
              "offset put it (the file says yarn_embedding_exact = 1)", path,
              f"/yarns/point_position[{bad[0]}]",
              fix="write yarn_embedding_exact = 0 if a stage moved the yarns, else rewrite them")


def check_finite(m: KnitMesh, path: str | None, group: str) -> None:
    if m.vertices.ndim != 2 or m.vertices.shape[1] != 3:
        _fail("vertices must be (V, 3)", path, f"/{group}/vertices")
    bad = np.flatnonzero(~np.isfinite(m.vertices).all(axis=1))
    if bad.size:
        _fail("vertex position is NaN or infinite", path, f"/{group} vertex {bad[0]}")
    bad = np.flatnonzero((np.abs(m.vertices) > MAX_COORDINATE).any(axis=1))
    if bad.size:
        _fail(f"vertex position {m.vertices[bad[0]].tolist()} is beyond {MAX_COORDINATE:g} scene "
              "units from the origin", path, f"/{group} vertex {bad[0]}",
              fix="scale the model to a garment's size (and set the scene's units)")


def check_rebuilt_from_input(m: KnitMesh, input_mesh: KnitMesh, path: str | None) -> None:
    """Each stitch vertex is its weights times its parent input face's corners (the invariant
    tessellate and pattern keep; mesh-relax moves vertices onto the subdivision surface)."""
    off, w = m.vertex_parent_offsets, m.vertex_parent_weights
    if not m.n_vertices:
        return
    sizes = np.diff(off)
    corner = (input_mesh.face_offsets[m.vertex_parent_face].repeat(sizes)
              + np.arange(len(w)) - off[:-1].repeat(sizes))
    rebuilt = np.zeros((m.n_vertices, 3))
    np.add.at(rebuilt, np.arange(m.n_vertices).repeat(sizes),
              w[:, None] * input_mesh.vertices[input_mesh.face_vertices[corner]])
    scale = max(float(np.ptp(input_mesh.vertices, axis=0).max()), 1e-300)
    error = np.linalg.norm(rebuilt - m.vertices, axis=1)
    bad = np.flatnonzero(~(error <= REBUILD_TOLERANCE * scale))
    if bad.size:
        v = int(bad[np.argmax(error[bad])])
        _fail(f"the vertex lies {error[v]:.3g} scene units from where its mean value coordinates "
              f"over input face {m.vertex_parent_face[v]} put it (tolerance "
              f"{REBUILD_TOLERANCE:g} of the input's size)", path, f"/mesh vertex {v}")


def check_mesh(m: KnitMesh, path: str | None = None, group: str = "mesh") -> None:
    """All semantic checks of a labelled mesh (stitch fields are checked by the file reader)."""
    check_finite(m, path, group)
    check_polygons(m, path, group)
    check_labels(m, path, group)
