"""The tessellate kernel: labelled input mesh (arrays) in, stitch mesh (arrays) out.

Steps (paper 5.2): tessellation values per input edge (counts.py); vertices spaced uniformly
along every input edge, made once per edge and shared by its faces; per input face, the stitch
counts of its course lines (levels.py); interior vertices at a Coons patch of the face's four
sides in its best-fit plane, expressed in mean value coordinates (Floater 2003) over the face's
corners, which give the 3-D position and are stored for mesh-relax; stitch faces between
consecutive levels, with increases and decreases next to the wale edges (layout.py).

Every step is vectorised over all faces except the layout of stitch rows whose two levels differ
(those with increases or decreases), which loops over such rows only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from stitchmesh.errors import ConfigError, MeshError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE, FLAG_MISMATCH, FLAG_SEAM
from stitchmesh.numerics.mvc import (DegeneratePolygonError, mean_value_coordinates_batched,
                                     polygon_plane_coordinates_batched)
from stitchmesh.numerics.topology import EdgeTopology, build_edges, corner_faces, next_corner
from stitchmesh.stages.tessellate import counts, levels
from stitchmesh.stages.tessellate.default_types import NAMES, default_types
from stitchmesh.stages.tessellate.layout import Balance, row_faces
from stitchmesh.stages.tessellate.placement import check_placement, check_small_faces, face_areas
from stitchmesh.stages.tessellate.spec import STAGE


@dataclass
class TessellateResult:
    """mesh: the stitch mesh; input_mesh: the labelled mesh with its tessellation values and
    seam flags; notes: what the log should say."""

    mesh: KnitMesh
    input_mesh: KnitMesh
    notes: list[str] = field(default_factory=list)


def _within(counts_: np.ndarray) -> np.ndarray:
    """0..c-1 for each group of the given sizes, concatenated."""
    total = int(counts_.sum())
    starts = np.repeat(np.cumsum(counts_) - counts_, counts_)
    return np.arange(total, dtype=np.int64) - starts


def seam_edges(mesh: KnitMesh, seams: list[dict], config_path: str | None,
               key: str = "tessellate.seams") -> np.ndarray:
    """(E,) bool: wale edges marked to carry their faces' increases and decreases."""
    marked = (mesh.edge_flags & FLAG_SEAM) > 0
    for i, item in enumerate(seams):
        e = counts.find_edge(mesh, item, f"{key}[{i}]", config_path)
        if mesh.edge_label[e] != EDGE_WALE:
            raise ConfigError(f"edge {e} (vertices {mesh.edges[e, 0]}-{mesh.edges[e, 1]}) is a "
                              "course edge; seams run along wale edges", path=config_path,
                              element=f"key {key}[{i}]",
                              fix="name a wale edge (label = 1 in label-edges.vtu)")
        marked[e] = True
    return marked


def _plane_corners(mesh: KnitMesh, path: str | None) -> np.ndarray:
    """(C, 2) float64 corner coordinates of every face in its own best-fit plane."""
    out = np.empty((len(mesh.face_vertices), 2))
    sizes = mesh.face_sizes()
    for n in np.unique(sizes):
        faces = np.flatnonzero(sizes == n)
        idx = mesh.face_offsets[faces][:, None] + np.arange(n)[None, :]
        try:
            out[idx] = polygon_plane_coordinates_batched(mesh.vertices[mesh.face_vertices[idx]])
        except DegeneratePolygonError as exc:
            f = int(faces[exc.index])
            raise MeshError(f"face {f} is degenerate: {exc.what}", path=path,
                            element=f"face {f}",
                            fix="remove or repair the zero-area face in the input mesh") from None
    return out


@dataclass(frozen=True)
class _Levels:
    """The course lines (levels) of every input face: F faces, L = sum(m + 1) levels.

    B, T: (F,) int64 stitches along each face's bottom and top; m: (F,) int64 stitch rows of
    each face; lev_off: (F+1,) int64 first level of each face; lev_c: (L,) int64 stitches on
    each level; lev_face: (L,) int64 face of each level; lev_j: (L,) int64 its index 0..m in
    that face.
    """

    B: np.ndarray
    T: np.ndarray
    m: np.ndarray
    lev_off: np.ndarray
    lev_c: np.ndarray
    lev_face: np.ndarray
    lev_j: np.ndarray


@dataclass(frozen=True)
class _Numbering:
    """How stitch vertices are numbered: the K input vertices a face uses, then the vertices
    inside the input edges, then the interior ones from int_base on.

    keep: (K,) int64 those input vertices; first_corner: (K,) int64 the first input corner at
    each; vmap: (N,) int64 input vertex -> stitch vertex, -1 if unused; n_edge_inner: (E,) int64
    vertices inside each input edge; edge_base: (E,) int64 the first of them.
    """

    keep: np.ndarray
    first_corner: np.ndarray
    vmap: np.ndarray
    n_edge_inner: np.ndarray
    edge_base: np.ndarray
    int_base: int


@dataclass(frozen=True)
class _Rings:
    """The ring of boundary stitch vertices around every input face, R entries in all (face f's
    are ring_off[f]:ring_off[f+1], one per stitch along each side, from the face's first corner).

    slot_face: (C,) int64 input face of each input corner; nxt: (C,) int64 the next corner of
    the same face; ring_slot: (R,) int64 input corner whose side each entry lies on; ring_off:
    (F+1,) int64; e_of: (R,) int64 input edge of each entry; ring_vid: (R,) int64 its stitch
    vertex; corner2d: (C, 2) float64 input corners in their face's best-fit plane (scene units);
    ring2d: (R, 2) float64 ring entries in that plane.
    """

    slot_face: np.ndarray
    nxt: np.ndarray
    ring_slot: np.ndarray
    ring_off: np.ndarray
    e_of: np.ndarray
    ring_vid: np.ndarray
    corner2d: np.ndarray
    ring2d: np.ndarray


@dataclass(frozen=True)
class _Interior:
    """The P interior stitch vertices, numbered level by level from int_base.

    n_int: (L,) int64 interior vertices on each level; pt_face: (P,) int64 input face of each;
    pt_pos: (P, 3) float64 positions; pt_weights: face size n -> (points (P_n,) int64 indices
    into the P, weights (P_n, n) float64 mean value coordinates over the face's corners).
    """

    n_int: np.ndarray
    pt_face: np.ndarray
    pt_pos: np.ndarray
    pt_weights: dict[int, tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class _StitchRows:
    """The S stitch rows, each between two consecutive levels of one input face.

    level: (S,) int64 bottom level; face: (S,) int64 input face; p, q: (S,) int64 stitches on
    its bottom and top level; row: (S,) int64 stitch row across the whole mesh.
    """

    level: np.ndarray
    face: np.ndarray
    p: np.ndarray
    q: np.ndarray
    row: np.ndarray


@dataclass
class _FaceLists:
    """Stitch faces as they are made, in blocks (all quads first, then row by row): corners of
    each face or block, and per block its (k,) sizes, bottom counts, ends (int8), stitch rows,
    input faces and positions within the row, which give the final order."""

    corners: list[np.ndarray] = field(default_factory=list)
    sizes: list[np.ndarray] = field(default_factory=list)
    bottom: list[np.ndarray] = field(default_factory=list)
    end: list[np.ndarray] = field(default_factory=list)
    row: list[np.ndarray] = field(default_factory=list)
    face: list[np.ndarray] = field(default_factory=list)
    pos: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class _StitchFaces:
    """The Fs stitch faces sorted by stitch row, input face and position along the row.

    offsets: (Fs+1,) int64; corners: (Cs,) int64 stitch vertices; sizes: (Fs,) int64; bottom:
    (Fs,) int64 bottom course edges; end: (Fs,) int8 LEFT/RIGHT end whose extras a face carries;
    parent: (Fs,) int64 input face; row: (Fs,) int32 stitch row.
    """

    offsets: np.ndarray
    corners: np.ndarray
    sizes: np.ndarray
    bottom: np.ndarray
    end: np.ndarray
    parent: np.ndarray
    row: np.ndarray


@dataclass(frozen=True)
class _Slots:
    """The Cs corners (slots) of the stitch faces: face (Cs,) int64 stitch face of each; local
    (Cs,) int64 its index within the face; wale (Cs,) bool whether its side is a wale edge."""

    face: np.ndarray
    local: np.ndarray
    wale: np.ndarray


def _held_rows(lm: KnitMesh, tess: counts.Tessellation, plain_rows, key: str,
               config_path: str | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The stitch rows held plain: (held (sum m,) bool per stitch row of each face, face by
    face; inside (F,) bool faces all of whose stitch rows are held), or None for none."""
    if not plain_rows:
        return None
    total = int(tess.row_n.sum())
    band = np.zeros(total, dtype=bool)
    for i, (start, stop) in enumerate(plain_rows):
        if stop > total:
            raise ConfigError(f"range [{start}, {stop}) reaches past the {total} stitch rows of "
                              "this mesh", path=config_path, element=f"key {key}[{i}]",
                              fix=f"use stitch rows within 0..{total}")
        band[start:stop] = True
    row_start = np.concatenate([[0], np.cumsum(tess.row_n)[:-1]]).astype(np.int64)
    m = tess.row_n[lm.face_row].astype(np.int64)
    first = row_start[lm.face_row]
    held = band[np.repeat(first, m) + _within(m)]
    cum = np.concatenate([[0], np.cumsum(band)])
    return held, cum[first + m] - cum[first] == m


def _face_levels(lm: KnitMesh, tess: counts.Tessellation, path: str | None,
                 held: np.ndarray | None = None, key: str = "tessellate.plain_rows") -> _Levels:
    """Stitch counts of every course line of every input face; refuses too steep changes and
    held stitch rows (held: (sum m,) bool, see _held_rows) that would change."""
    B, T = counts.side_totals(lm, tess.edge_n)
    m = tess.row_n[lm.face_row].astype(np.int64)
    lev_off, lev_c = levels.level_counts(B, T, m, held)
    if held is not None:
        levels.check_held(lev_off, lev_c, held, lm.face_row, key, path)
    levels.check_ratios(lev_off, lev_c, lm.face_row, path)
    lev_face = np.repeat(np.arange(lm.n_faces), m + 1)
    lev_j = np.arange(len(lev_c)) - lev_off[lev_face]
    return _Levels(B, T, m, lev_off, lev_c, lev_face, lev_j)


def _numbering(lm: KnitMesh, edge_n: np.ndarray) -> _Numbering:
    """Numbers of the input vertices kept and of the vertices along the input edges."""
    keep, first_corner = np.unique(lm.face_vertices, return_index=True)
    vmap = np.full(lm.n_vertices, -1, dtype=np.int64)
    vmap[keep] = np.arange(len(keep))
    n_edge_inner = edge_n - 1
    edge_base = len(keep) + np.concatenate([[0], np.cumsum(n_edge_inner)[:-1]]).astype(np.int64)
    int_base = len(keep) + int(n_edge_inner.sum())
    return _Numbering(keep, first_corner, vmap, n_edge_inner, edge_base, int_base)


def _face_rings(lm: KnitMesh, edge_n: np.ndarray, num: _Numbering, path: str | None) -> _Rings:
    """The boundary stitch vertices around every input face, in 3-D numbering and in the
    face's plane; refuses a degenerate face."""
    slot_face = corner_faces(lm.face_offsets)
    nxt = next_corner(lm.face_offsets)
    fe = lm.face_edges
    per_slot = edge_n[fe]
    ring_slot = np.repeat(np.arange(len(fe)), per_slot)
    ring_k = _within(per_slot)
    ring_off = np.concatenate([[0], np.cumsum(np.bincount(slot_face, weights=per_slot,
                                                          minlength=lm.n_faces))]).astype(np.int64)
    e_of = fe[ring_slot]
    n_of = edge_n[e_of]
    forward = lm.face_vertices[ring_slot] == lm.edges[e_of, 0]
    inner = np.where(forward, ring_k - 1, n_of - ring_k - 1)
    ring_vid = np.where(ring_k == 0, num.vmap[lm.face_vertices[ring_slot]],
                        num.edge_base[e_of] + inner)
    corner2d = _plane_corners(lm, path)
    t = (ring_k / n_of)[:, None]
    ring2d = (1 - t) * corner2d[ring_slot] + t * corner2d[nxt[ring_slot]]
    return _Rings(slot_face, nxt, ring_slot, ring_off, e_of, ring_vid, corner2d, ring2d)


def _along(ring2d: np.ndarray, u: np.ndarray, start: np.ndarray, count: np.ndarray,
           step: int) -> np.ndarray:
    """(P, 2) points at u (P, 1) along the chains ring2d[start + step*i], i = 0..count (P,)
    (constant where count is 0)."""
    s = u[:, 0] * count
    i = np.minimum(np.floor(s), np.maximum(count - 1, 0)).astype(np.int64)
    fr = (s - i)[:, None]
    a = ring2d[start + step * i]
    b = ring2d[start + step * np.minimum(i + 1, count)]
    return (1 - fr) * a + fr * b


def _coons_points(lv: _Levels, rings: _Rings, pt_level: np.ndarray,
                  pt_k: np.ndarray) -> np.ndarray:
    """(P, 2) float64 interior points in their face's plane: the Coons patch of its four sides
    at u = k / count along level pt_level (P,) and v = j / m across the face."""
    pf = lv.lev_face[pt_level]
    ro, Bp, Tp, mp = rings.ring_off[pf], lv.B[pf], lv.T[pf], lv.m[pf]
    Pp = rings.ring_off[pf + 1] - ro
    u = (pt_k / lv.lev_c[pt_level])[:, None]
    v = (lv.lev_j[pt_level] / mp)[:, None]
    ring2d = rings.ring2d
    bottom_u = _along(ring2d, u, ro, Bp, 1)
    top_u = _along(ring2d, u, ro + Bp + mp + Tp, Tp, -1)
    left_v = ring2d[ro + Pp - lv.lev_j[pt_level]]
    right_v = ring2d[ro + Bp + lv.lev_j[pt_level]]
    p00, p10 = ring2d[ro], ring2d[ro + Bp]
    p11, p01 = ring2d[ro + Bp + mp], ring2d[ro + Bp + mp + Tp]
    return ((1 - v) * bottom_u + v * top_u + (1 - u) * left_v + u * right_v
            - ((1 - u) * (1 - v) * p00 + u * (1 - v) * p10 + (1 - u) * v * p01 + u * v * p11))


def _interior_vertices(lm: KnitMesh, lv: _Levels, rings: _Rings) -> _Interior:
    """Interior stitch vertices: Coons patch points in the plane, placed in 3-D by their mean
    value coordinates over the input face's corners."""
    interior_level = (lv.lev_j > 0) & (lv.lev_j < lv.m[lv.lev_face])
    n_int = np.where(interior_level, np.maximum(lv.lev_c - 1, 0), 0)
    pt_level = np.repeat(np.arange(len(lv.lev_c)), n_int)
    pt_k = _within(n_int) + 1
    pf = lv.lev_face[pt_level]
    coons = _coons_points(lv, rings, pt_level, pt_k)
    sizes_in = lm.face_sizes()
    n_pts = len(pt_level)
    pt_weights = {}
    pt_pos = np.empty((n_pts, 3))
    for n in np.unique(sizes_in[pf]) if n_pts else []:
        sel = np.flatnonzero(sizes_in[pf] == n)
        idx = lm.face_offsets[pf[sel]][:, None] + np.arange(n)[None, :]
        w = mean_value_coordinates_batched(rings.corner2d[idx], coons[sel])
        pt_weights[int(n)] = (sel, w)
        pt_pos[sel] = np.einsum("pn,pnd->pd", w, lm.vertices[lm.face_vertices[idx]])
    return _Interior(n_int, pf, pt_pos, pt_weights)


def _level_ids(lv: _Levels, rings: _Rings, num: _Numbering,
               interior: _Interior) -> tuple[np.ndarray, np.ndarray]:
    """Stitch vertex ids of every level, left to right: (ids (sum(lev_c + 1),) int64, offsets
    (L+1,) int64), level l's are ids[offsets[l]:offsets[l+1]]."""
    lev_c, lev_j = lv.lev_c, lv.lev_j
    lev_len = np.maximum(lev_c, 0) + 1
    lev_ids_off = np.concatenate([[0], np.cumsum(lev_len)]).astype(np.int64)
    ent_level = np.repeat(np.arange(len(lev_c)), lev_len)
    ent_k = _within(lev_len)
    ef_ = lv.lev_face[ent_level]
    ej, em = lev_j[ent_level], lv.m[ef_]
    ero, eB, eT = rings.ring_off[ef_], lv.B[ef_], lv.T[ef_]
    eP = rings.ring_off[ef_ + 1] - ero
    ring_index = np.where(ej == 0, ero + ent_k,
                 np.where(ej == em, ero + eB + em + eT - ent_k,
                 np.where(ent_k == 0, ero + eP - ej, ero + eB + ej)))
    int_start = num.int_base + np.concatenate([[0], np.cumsum(interior.n_int)[:-1]]
                                              ).astype(np.int64)
    is_inner = (ej > 0) & (ej < em) & (ent_k > 0) & (ent_k < lev_c[ent_level])
    lev_ids = np.where(is_inner, int_start[ent_level] + ent_k - 1,
                       rings.ring_vid[np.where(is_inner, 0, ring_index)])
    return lev_ids, lev_ids_off


def _stitch_rows(lm: KnitMesh, tess: counts.Tessellation, lv: _Levels) -> _StitchRows:
    """The stitch rows of every input face, each above one of its levels but the top."""
    row_start = np.concatenate([[0], np.cumsum(tess.row_n)[:-1]]).astype(np.int64)
    sr_level = np.flatnonzero(lv.lev_j < lv.m[lv.lev_face])   # bottom level of each row
    sr_face = lv.lev_face[sr_level]
    p_c, q_c = lv.lev_c[sr_level], lv.lev_c[sr_level + 1]
    sr_row = row_start[lm.face_row[sr_face]] + lv.lev_j[sr_level]
    return _StitchRows(sr_level, sr_face, p_c, q_c, sr_row)


def _quad_rows(rows: _StitchRows, lev_ids: np.ndarray, lev_ids_off: np.ndarray,
               out: _FaceLists) -> np.ndarray:
    """Adds the faces of the rows whose two levels have the same count (all quads) as one
    block; returns (S,) bool which rows those are."""
    quad = (rows.p == rows.q) & (rows.p > 0)
    qrow = np.repeat(np.flatnonzero(quad), rows.p[quad])
    qi = _within(rows.p[quad])
    lb = lev_ids_off[rows.level[qrow]] + qi
    lt = lev_ids_off[rows.level[qrow] + 1] + qi
    quad_corners = np.stack([lev_ids[lb], lev_ids[lb + 1], lev_ids[lt + 1], lev_ids[lt]], axis=1)
    n_q = len(qrow)
    out.corners.append(quad_corners.ravel())
    out.sizes.append(np.full(n_q, 4, dtype=np.int64))
    out.bottom.append(np.ones(n_q, dtype=np.int64))
    out.end.append(np.zeros(n_q, dtype=np.int8))
    out.row.append(rows.row[qrow])
    out.face.append(rows.face[qrow])
    out.pos.append(qi)
    return quad


def _shaped_rows(lm: KnitMesh, seam: np.ndarray, rows: _StitchRows, quad: np.ndarray,
                 lev_ids: np.ndarray, lev_ids_off: np.ndarray, out: _FaceLists) -> None:
    """Adds the faces of the rows with increases or decreases, row by row (layout.row_faces),
    one Balance per input face; seam (E,) bool marks wale edges that take them."""
    fe = lm.face_edges
    left_slot = lm.face_offsets[1:] - 1
    right_slot = lm.face_offsets[:-1] + lm.face_bottom_count
    left_seam = seam[fe[left_slot]]
    right_seam = seam[fe[right_slot]]
    balance, current = Balance(), -1
    for r in np.flatnonzero(~quad):
        f = int(rows.face[r])
        if f != current:
            balance, current = Balance(), f
        b_i, t_i, end = row_faces(int(rows.p[r]), int(rows.q[r]), bool(left_seam[f]),
                                  bool(right_seam[f]), balance)
        level = rows.level[r]
        bottom_ids = lev_ids[lev_ids_off[level]:lev_ids_off[level + 1]]
        top_ids = lev_ids[lev_ids_off[level + 1]:lev_ids_off[level + 2]]
        s = np.concatenate([[0], np.cumsum(b_i)])
        q = np.concatenate([[0], np.cumsum(t_i)])
        for i in range(len(b_i)):
            out.corners.append(np.concatenate([bottom_ids[s[i]:s[i + 1] + 1],
                                               top_ids[q[i]:q[i + 1] + 1][::-1]]))
        out.sizes.append(b_i + t_i + 2)
        out.bottom.append(b_i)
        out.end.append(end)
        out.row.append(np.full(len(b_i), rows.row[r]))
        out.face.append(np.full(len(b_i), f))
        out.pos.append(np.arange(len(b_i)))


def _sorted_faces(out: _FaceLists) -> _StitchFaces:
    """The collected faces in stitch-row order (then input face, then position)."""
    sizes = np.concatenate(out.sizes)
    corners = np.concatenate(out.corners).astype(np.int64)
    order = np.lexsort((np.concatenate(out.pos), np.concatenate(out.face),
                        np.concatenate(out.row)))
    offsets0 = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    sizes = sizes[order]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    corners = corners[np.repeat(offsets0[:-1][order], sizes) + _within(sizes)]
    return _StitchFaces(offsets, corners, sizes,
                        bottom=np.concatenate(out.bottom)[order],
                        end=np.concatenate(out.end)[order],
                        parent=np.concatenate(out.face)[order].astype(np.int64),
                        row=np.concatenate(out.row)[order].astype(np.int32))


def _stitch_faces(lm: KnitMesh, tess: counts.Tessellation, lv: _Levels, seam: np.ndarray,
                  lev_ids: np.ndarray, lev_ids_off: np.ndarray) -> _StitchFaces:
    """Stitch faces between consecutive levels, with increases and decreases next to the wale
    edges (layout.py)."""
    rows = _stitch_rows(lm, tess, lv)
    out = _FaceLists()
    quad = _quad_rows(rows, lev_ids, lev_ids_off, out)
    _shaped_rows(lm, seam, rows, quad, lev_ids, lev_ids_off, out)
    return _sorted_faces(out)


def _edge_points(lm: KnitMesh, edge_n: np.ndarray,
                 num: _Numbering) -> tuple[np.ndarray, np.ndarray]:
    """The vertices inside the input edges: (input edge (M,) int64, fraction tau (M,) float64
    of the way from the edge's first vertex to its second)."""
    e_rep = np.repeat(np.arange(lm.n_edges), num.n_edge_inner)
    tau = (_within(num.n_edge_inner) + 1) / edge_n[e_rep]
    return e_rep, tau


def _positions(lm: KnitMesh, num: _Numbering, interior: _Interior, e_rep: np.ndarray,
               tau: np.ndarray) -> np.ndarray:
    """(V, 3) float64 stitch vertex positions: input vertices, points along the input edges,
    interior points."""
    keep, int_base = num.keep, num.int_base
    positions = np.empty((int_base + len(interior.pt_face), 3))
    positions[:len(keep)] = lm.vertices[keep]
    a, b = lm.vertices[lm.edges[e_rep, 0]], lm.vertices[lm.edges[e_rep, 1]]
    positions[len(keep):int_base] = (1 - tau)[:, None] * a + tau[:, None] * b
    positions[int_base:] = interior.pt_pos
    return positions


def _wale_heights(lm: KnitMesh, tess: counts.Tessellation, height: float) -> np.ndarray:
    """(F, 2) float64 the shortest and longest wale edge of every input face, in wale heights
    per stitch row of its row (1 where a face's sides are as tall as its stitch rows ask)."""
    wale = lm.edge_label[lm.face_edges] == EDGE_WALE
    e = lm.face_edges[wale]
    f = lm.slot_faces()[wale]
    per_row = np.linalg.norm(lm.vertices[lm.edges[e, 1]] - lm.vertices[lm.edges[e, 0]], axis=1) / (
        height * tess.row_n[lm.face_row[f]])
    out = np.stack([np.full(lm.n_faces, np.inf), np.zeros(lm.n_faces)], axis=1)
    np.minimum.at(out[:, 0], f, per_row)
    np.maximum.at(out[:, 1], f, per_row)
    return out


def _check_areas(lm: KnitMesh, tess: counts.Tessellation, height: float, num: _Numbering,
                 interior: _Interior, faces: _StitchFaces, fraction: float, key: str,
                 path: str | None) -> np.ndarray:
    """(Fs,) float64 stitch face areas (placement.face_areas, scene units squared); refuses
    faces under ``fraction`` x the median of their kind (placement.check_small_faces)."""
    e_rep, tau = _edge_points(lm, tess.edge_n, num)
    area = face_areas(_positions(lm, num, interior, e_rep, tau), faces.offsets, faces.corners)
    check_small_faces(area, faces.sizes, faces.parent, fraction,
                      lambda: _wale_heights(lm, tess, height), key, path)
    return area


def _parent_weights(lm: KnitMesh, num: _Numbering, rings: _Rings, interior: _Interior,
                    e_rep: np.ndarray, tau: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each stitch vertex's coordinates over one input face's corners: (parent face (V,) int64,
    offsets (V+1,) int64, weights (offsets[-1],) float64)."""
    keep, int_base, first_corner = num.keep, num.int_base, num.first_corner
    slot_face, fe = rings.slot_face, lm.face_edges
    sizes_in = lm.face_sizes()
    parent = np.empty(int_base + len(interior.pt_face), dtype=np.int64)
    parent[:len(keep)] = slot_face[first_corner]
    e_face = lm.edge_faces[e_rep, 0]
    parent[len(keep):int_base] = e_face
    parent[int_base:] = interior.pt_face
    w_off = np.concatenate([[0], np.cumsum(sizes_in[parent])]).astype(np.int64)
    weights = np.zeros(int(w_off[-1]))
    weights[w_off[:len(keep)] + first_corner - lm.face_offsets[slot_face[first_corner]]] = 1.0
    # the slot of each edge in its first face, and which end of the edge that slot starts at
    first_face_slot = np.full(lm.n_edges, -1, dtype=np.int64)
    own = slot_face == lm.edge_faces[fe, 0]
    first_face_slot[fe[own]] = np.flatnonzero(own)
    s_e = first_face_slot[e_rep]
    local = s_e - lm.face_offsets[e_face]
    local_next = rings.nxt[s_e] - lm.face_offsets[e_face]
    starts_at_v0 = lm.face_vertices[s_e] == lm.edges[e_rep, 0]
    base = w_off[len(keep):int_base]
    weights[base + local] = np.where(starts_at_v0, 1 - tau, tau)
    weights[base + local_next] = np.where(starts_at_v0, tau, 1 - tau)
    for n, (sel, w) in interior.pt_weights.items():
        weights[w_off[int_base + sel][:, None] + np.arange(n)[None, :]] = w
    return parent, w_off, weights


def _slots(faces: _StitchFaces) -> _Slots:
    """Which stitch face each stitch corner belongs to and whether its side is a wale edge
    (the side after the bottom course edges, and the last side)."""
    face_of_slot = corner_faces(faces.offsets)
    local_slot = np.arange(len(faces.corners)) - faces.offsets[face_of_slot]
    wale_slot = ((local_slot == faces.bottom[face_of_slot])
                 | (local_slot == faces.sizes[face_of_slot] - 1))
    return _Slots(face_of_slot, local_slot, wale_slot)


def _edge_parents(topo: EdgeTopology, rings: _Rings, n_v: int) -> np.ndarray:
    """(Es,) int64 input edge each stitch edge lies on, -1 for edges inside input faces."""
    ring_vid, ring_off = rings.ring_vid, rings.ring_off
    ring_next = np.arange(len(ring_vid)) + 1
    ends = ring_off[1:] - 1
    ring_next[ends] = ring_off[:-1]
    lo = np.minimum(ring_vid, ring_vid[ring_next])
    hi = np.maximum(ring_vid, ring_vid[ring_next])
    keys = topo.edges[:, 0] * np.int64(n_v) + topo.edges[:, 1]
    hit = np.searchsorted(keys, lo * np.int64(n_v) + hi)
    edge_parent = np.full(len(topo.edges), -1, dtype=np.int64)
    edge_parent[hit] = rings.e_of
    return edge_parent


def _stitch_mesh(lm: KnitMesh, edge_n: np.ndarray, seam: np.ndarray, num: _Numbering,
                 rings: _Rings, interior: _Interior, faces: _StitchFaces,
                 path: str | None) -> tuple[KnitMesh, EdgeTopology, _Slots]:
    """The stitch mesh of the faces: positions, parent coordinates, edges with their labels,
    parents and flags (seam, mismatch), its edge topology and corners; stitch types are not
    set yet."""
    e_rep, tau = _edge_points(lm, edge_n, num)
    positions = _positions(lm, num, interior, e_rep, tau)
    parent, w_off, weights = _parent_weights(lm, num, rings, interior, e_rep, tau)
    n_v = len(positions)
    topo = build_edges(faces.offsets, faces.corners, n_v, path=path)
    slots = _slots(faces)
    edge_label = np.full(len(topo.edges), EDGE_COURSE, dtype=np.int8)
    edge_label[topo.face_edges[slots.wale]] = EDGE_WALE
    edge_parent = _edge_parents(topo, rings, n_v)
    flags = np.zeros(len(topo.edges), dtype=np.uint8)
    on_input = edge_parent >= 0
    flags[on_input & seam[np.maximum(edge_parent, 0)]] |= FLAG_SEAM
    mesh = KnitMesh(positions, faces.offsets, faces.corners, topo.edges, topo.edge_faces,
                    topo.face_edges, edge_label, flags, faces.row, faces.bottom.astype(np.int32),
                    face_parent=faces.parent, vertex_parent_face=parent,
                    vertex_parent_offsets=w_off, vertex_parent_weights=weights,
                    edge_parent_edge=edge_parent)
    mesh.edge_flags[mesh.mismatched_edges()] |= FLAG_MISMATCH
    return mesh, topo, slots


def _set_stitch_types(mesh: KnitMesh, topo: EdgeTopology, faces: _StitchFaces,
                      slots: _Slots) -> np.ndarray:
    """Sets the default stitch types (cast-on and bind-off where a face's whole bottom or top
    is on the border); returns (Fs,) int64 top course edges of each face."""
    border = topo.edge_faces[:, 1] < 0
    face_bottom, sizes = faces.bottom, faces.sizes
    side_bottom = slots.local < face_bottom[slots.face]
    side_top = ~side_bottom & ~slots.wale
    top_n = sizes - 2 - face_bottom
    bottom_border = np.bincount(slots.face[side_bottom & border[topo.face_edges]],
                                minlength=len(sizes)) == face_bottom
    top_border = np.bincount(slots.face[side_top & border[topo.face_edges]],
                             minlength=len(sizes)) == top_n
    mesh.face_stitch_type = default_types(face_bottom, top_n, faces.end,
                                          bottom_border & (face_bottom > 0),
                                          top_border & (top_n > 0))
    mesh.stitch_type_names = list(NAMES)
    return top_n


def tessellate(lm: KnitMesh, stitch_size: tuple[float, float], params,
               path: str | None = None, config_path: str | None = None,
               keys: dict | None = None) -> TessellateResult:
    """Stitch mesh of a labelled mesh.

    lm: labelled mesh (schema /mesh of a labelled-mesh file); stitch_size: (course width, wale
    height) in scene units; params: the [tessellate] parameters (overrides, seams,
    plain_rows, min_face_area, max_faces: a Params or a mapping of them all); path: the input file, for messages; keys: parameter
    name -> the dotted key it came from, for messages.
    """
    params = STAGE.params(params)
    keys = keys or {}
    tess = counts.resolve(lm, stitch_size, params.overrides, config_path,
                          keys.get("overrides", "tessellate.overrides"))
    estimate = counts.check_face_limit(lm, tess, params.max_faces, stitch_size, path)
    plain_key = keys.get("plain_rows", "tessellate.plain_rows")
    held = _held_rows(lm, tess, params.plain_rows, plain_key, config_path)
    if held is not None:
        tess = counts.hold_counts(lm, tess, held[1], plain_key, path)
    notes = list(tess.notes)
    seam = seam_edges(lm, params.seams, config_path, keys.get("seams", "tessellate.seams"))
    edge_n = tess.edge_n
    lv = _face_levels(lm, tess, path, None if held is None else held[0], plain_key)
    num = _numbering(lm, edge_n)
    rings = _face_rings(lm, edge_n, num, path)
    interior = _interior_vertices(lm, lv, rings)
    check_placement(lm.vertices, lm.face_offsets, lm.face_vertices, interior.pt_face,
                    interior.pt_pos, path)
    lev_ids, lev_ids_off = _level_ids(lv, rings, num, interior)
    faces = _stitch_faces(lm, tess, lv, seam, lev_ids, lev_ids_off)
    _check_areas(lm, tess, float(stitch_size[1]), num, interior, faces, params.min_face_area,
                 keys.get("min_face_area", "tessellate.min_face_area"), path)
    mesh, topo, slots = _stitch_mesh(lm, edge_n, seam, num, rings, interior, faces, path)
    top_n = _set_stitch_types(mesh, topo, faces, slots)
    in_flags = lm.edge_flags.copy()
    in_flags[seam] |= FLAG_SEAM
    input_mesh = dataclasses.replace(lm, edge_flags=in_flags, edge_tessellation=edge_n.astype(np.int32))
    shapes = np.unique(np.stack([faces.bottom, top_n], axis=1), axis=0, return_counts=True)
    notes.append(f"{mesh.n_faces} stitch faces ({', '.join(f'{b}-{t}: {c}' for (b, t), c in zip(*shapes))}) "
                 f"in {int(tess.row_n.sum())} stitch rows, {mesh.n_vertices} vertices "
                 f"(estimated at most {estimate:,.0f} faces)")
    return TessellateResult(mesh, input_mesh, notes)
