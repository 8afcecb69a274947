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
from stitchmesh.numerics.topology import build_edges, corner_faces, next_corner
from stitchmesh.stages.tessellate import counts, levels
from stitchmesh.stages.tessellate.default_types import NAMES, default_types
from stitchmesh.stages.tessellate.layout import Balance, row_faces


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


def tessellate(lm: KnitMesh, stitch_size: tuple[float, float], params: dict,
               path: str | None = None, config_path: str | None = None,
               keys: dict | None = None) -> TessellateResult:
    """Stitch mesh of a labelled mesh.

    lm: labelled mesh (schema /mesh of a labelled-mesh file); stitch_size: (course width, wale
    height) in scene units; params: resolved [tessellate] parameters (overrides, seams,
    max_faces); path: the input file, for messages; keys: parameter name -> the dotted key it
    came from, for messages.
    """
    keys = keys or {}
    tess = counts.resolve(lm, stitch_size, params.get("overrides", []), config_path,
                          keys.get("overrides", "tessellate.overrides"))
    estimate = counts.check_face_limit(lm, tess, int(params.get("max_faces", 5_000_000)),
                                       stitch_size, path)
    notes = list(tess.notes)
    seam = seam_edges(lm, params.get("seams", []), config_path, keys.get("seams", "tessellate.seams"))
    edge_n = tess.edge_n
    n_f = lm.n_faces
    B, T = counts.side_totals(lm, edge_n)
    m = tess.row_n[lm.face_row].astype(np.int64)
    lev_off, lev_c = levels.level_counts(B, T, m)
    levels.check_ratios(lev_off, lev_c, lm.face_row, path)

    # ---- vertices of the input mesh and along its edges -------------------------------------
    keep, first_corner = np.unique(lm.face_vertices, return_index=True)
    vmap = np.full(lm.n_vertices, -1, dtype=np.int64)
    vmap[keep] = np.arange(len(keep))
    n_edge_inner = edge_n - 1
    edge_base = len(keep) + np.concatenate([[0], np.cumsum(n_edge_inner)[:-1]]).astype(np.int64)
    n_vert_edges = int(n_edge_inner.sum())
    int_base = len(keep) + n_vert_edges

    # ---- the ring of boundary stitch vertices around every input face --------------------------
    slot_face = corner_faces(lm.face_offsets)
    nxt = next_corner(lm.face_offsets)
    fe = lm.face_edges
    per_slot = edge_n[fe]
    ring_slot = np.repeat(np.arange(len(fe)), per_slot)
    ring_k = _within(per_slot)
    ring_off = np.concatenate([[0], np.cumsum(np.bincount(slot_face, weights=per_slot,
                                                          minlength=n_f))]).astype(np.int64)
    e_of = fe[ring_slot]
    n_of = edge_n[e_of]
    forward = lm.face_vertices[ring_slot] == lm.edges[e_of, 0]
    inner = np.where(forward, ring_k - 1, n_of - ring_k - 1)
    ring_vid = np.where(ring_k == 0, vmap[lm.face_vertices[ring_slot]], edge_base[e_of] + inner)
    corner2d = _plane_corners(lm, path)
    t = (ring_k / n_of)[:, None]
    ring2d = (1 - t) * corner2d[ring_slot] + t * corner2d[nxt[ring_slot]]

    # ---- interior vertices: Coons patch in the plane, then mean value coordinates ----------------
    lev_face = np.repeat(np.arange(n_f), m + 1)
    lev_j = np.arange(len(lev_c)) - lev_off[lev_face]
    interior_level = (lev_j > 0) & (lev_j < m[lev_face])
    n_int = np.where(interior_level, np.maximum(lev_c - 1, 0), 0)
    pt_level = np.repeat(np.arange(len(lev_c)), n_int)
    pt_k = _within(n_int) + 1
    pf = lev_face[pt_level]
    ro, Bp, Tp, mp = ring_off[pf], B[pf], T[pf], m[pf]
    Pp = ring_off[pf + 1] - ro
    u = (pt_k / lev_c[pt_level])[:, None]
    v = (lev_j[pt_level] / mp)[:, None]

    def along(start: np.ndarray, count: np.ndarray, step: int) -> np.ndarray:
        """Point at u along the chain ring[start + step*i], i = 0..count (constant if 0)."""
        s = u[:, 0] * count
        i = np.minimum(np.floor(s), np.maximum(count - 1, 0)).astype(np.int64)
        fr = (s - i)[:, None]
        a = ring2d[start + step * i]
        b = ring2d[start + step * np.minimum(i + 1, count)]
        return (1 - fr) * a + fr * b

    bottom_u = along(ro, Bp, 1)
    top_u = along(ro + Bp + mp + Tp, Tp, -1)
    left_v = ring2d[ro + Pp - lev_j[pt_level]]
    right_v = ring2d[ro + Bp + lev_j[pt_level]]
    p00, p10 = ring2d[ro], ring2d[ro + Bp]
    p11, p01 = ring2d[ro + Bp + mp], ring2d[ro + Bp + mp + Tp]
    coons = ((1 - v) * bottom_u + v * top_u + (1 - u) * left_v + u * right_v
             - ((1 - u) * (1 - v) * p00 + u * (1 - v) * p10 + (1 - u) * v * p01 + u * v * p11))
    sizes_in = lm.face_sizes()
    n_pts = len(pt_level)
    pt_weights = {}
    pt_pos = np.empty((n_pts, 3))
    for n in np.unique(sizes_in[pf]) if n_pts else []:
        sel = np.flatnonzero(sizes_in[pf] == n)
        idx = lm.face_offsets[pf[sel]][:, None] + np.arange(n)[None, :]
        w = mean_value_coordinates_batched(corner2d[idx], coons[sel])
        pt_weights[int(n)] = (sel, w)
        pt_pos[sel] = np.einsum("pn,pnd->pd", w, lm.vertices[lm.face_vertices[idx]])

    # ---- vertex ids of every level, left to right -------------------------------------------------
    lev_len = np.maximum(lev_c, 0) + 1
    lev_ids_off = np.concatenate([[0], np.cumsum(lev_len)]).astype(np.int64)
    ent_level = np.repeat(np.arange(len(lev_c)), lev_len)
    ent_k = _within(lev_len)
    ef_ = lev_face[ent_level]
    ej, em = lev_j[ent_level], m[ef_]
    ero, eB, eT = ring_off[ef_], B[ef_], T[ef_]
    eP = ring_off[ef_ + 1] - ero
    ring_index = np.where(ej == 0, ero + ent_k,
                 np.where(ej == em, ero + eB + em + eT - ent_k,
                 np.where(ent_k == 0, ero + eP - ej, ero + eB + ej)))
    int_start = int_base + np.concatenate([[0], np.cumsum(n_int)[:-1]]).astype(np.int64)
    is_inner = (ej > 0) & (ej < em) & (ent_k > 0) & (ent_k < lev_c[ent_level])
    lev_ids = np.where(is_inner, int_start[ent_level] + ent_k - 1,
                       ring_vid[np.where(is_inner, 0, ring_index)])

    # ---- stitch faces ------------------------------------------------------------------------------
    row_start = np.concatenate([[0], np.cumsum(tess.row_n)[:-1]]).astype(np.int64)
    sr_level = np.flatnonzero(lev_j < m[lev_face])          # bottom level of each stitch row
    sr_face = lev_face[sr_level]
    p_c, q_c = lev_c[sr_level], lev_c[sr_level + 1]
    sr_row = row_start[lm.face_row[sr_face]] + lev_j[sr_level]
    quad = (p_c == q_c) & (p_c > 0)
    qrow = np.repeat(np.flatnonzero(quad), p_c[quad])
    qi = _within(p_c[quad])
    lb = lev_ids_off[sr_level[qrow]] + qi
    lt = lev_ids_off[sr_level[qrow] + 1] + qi
    quad_corners = np.stack([lev_ids[lb], lev_ids[lb + 1], lev_ids[lt + 1], lev_ids[lt]], axis=1)
    n_q = len(qrow)
    face_lists = [quad_corners.ravel()]
    size_lists = [np.full(n_q, 4, dtype=np.int64)]
    bot_lists = [np.ones(n_q, dtype=np.int64)]
    end_lists = [np.zeros(n_q, dtype=np.int8)]
    key_row, key_face, key_pos = [sr_row[qrow]], [sr_face[qrow]], [qi]
    left_slot = lm.face_offsets[1:] - 1
    right_slot = lm.face_offsets[:-1] + lm.face_bottom_count
    left_seam = seam[fe[left_slot]]
    right_seam = seam[fe[right_slot]]
    balance, current = Balance(), -1
    for r in np.flatnonzero(~quad):
        f = int(sr_face[r])
        if f != current:
            balance, current = Balance(), f
        b_i, t_i, end = row_faces(int(p_c[r]), int(q_c[r]), bool(left_seam[f]),
                                  bool(right_seam[f]), balance)
        bottom_ids = lev_ids[lev_ids_off[sr_level[r]]:lev_ids_off[sr_level[r] + 1]]
        top_ids = lev_ids[lev_ids_off[sr_level[r] + 1]:lev_ids_off[sr_level[r] + 2]]
        s = np.concatenate([[0], np.cumsum(b_i)])
        q = np.concatenate([[0], np.cumsum(t_i)])
        for i in range(len(b_i)):
            face_lists.append(np.concatenate([bottom_ids[s[i]:s[i + 1] + 1],
                                              top_ids[q[i]:q[i + 1] + 1][::-1]]))
        size_lists.append(b_i + t_i + 2)
        bot_lists.append(b_i)
        end_lists.append(end)
        key_row.append(np.full(len(b_i), sr_row[r]))
        key_face.append(np.full(len(b_i), f))
        key_pos.append(np.arange(len(b_i)))
    sizes = np.concatenate(size_lists)
    corners = np.concatenate(face_lists).astype(np.int64)
    order = np.lexsort((np.concatenate(key_pos), np.concatenate(key_face), np.concatenate(key_row)))
    offsets0 = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    sizes = sizes[order]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    corners = corners[np.repeat(offsets0[:-1][order], sizes) + _within(sizes)]
    face_bottom = np.concatenate(bot_lists)[order]
    face_end = np.concatenate(end_lists)[order]
    face_parent = np.concatenate(key_face)[order].astype(np.int64)
    face_row = np.concatenate(key_row)[order].astype(np.int32)

    # ---- vertex positions and their coordinates over the input faces --------------------------------
    n_v = int_base + n_pts
    positions = np.empty((n_v, 3))
    positions[:len(keep)] = lm.vertices[keep]
    e_rep = np.repeat(np.arange(lm.n_edges), n_edge_inner)
    tau = (_within(n_edge_inner) + 1) / edge_n[e_rep]
    a, b = lm.vertices[lm.edges[e_rep, 0]], lm.vertices[lm.edges[e_rep, 1]]
    positions[len(keep):int_base] = (1 - tau)[:, None] * a + tau[:, None] * b
    positions[int_base:] = pt_pos

    parent = np.empty(n_v, dtype=np.int64)
    parent[:len(keep)] = slot_face[first_corner]
    e_face = lm.edge_faces[e_rep, 0]
    parent[len(keep):int_base] = e_face
    parent[int_base:] = pf
    w_off = np.concatenate([[0], np.cumsum(sizes_in[parent])]).astype(np.int64)
    weights = np.zeros(int(w_off[-1]))
    weights[w_off[:len(keep)] + first_corner - lm.face_offsets[slot_face[first_corner]]] = 1.0
    # the slot of each edge in its first face, and which end of the edge that slot starts at
    first_face_slot = np.full(lm.n_edges, -1, dtype=np.int64)
    own = slot_face == lm.edge_faces[fe, 0]
    first_face_slot[fe[own]] = np.flatnonzero(own)
    s_e = first_face_slot[e_rep]
    local = s_e - lm.face_offsets[e_face]
    local_next = nxt[s_e] - lm.face_offsets[e_face]
    starts_at_v0 = lm.face_vertices[s_e] == lm.edges[e_rep, 0]
    base = w_off[len(keep):int_base]
    weights[base + local] = np.where(starts_at_v0, 1 - tau, tau)
    weights[base + local_next] = np.where(starts_at_v0, tau, 1 - tau)
    for n, (sel, w) in pt_weights.items():
        weights[w_off[int_base + sel][:, None] + np.arange(n)[None, :]] = w

    # ---- edges, labels, flags -------------------------------------------------------------------------
    topo = build_edges(offsets, corners, n_v, path=path)
    face_of_slot = corner_faces(offsets)
    local_slot = np.arange(len(corners)) - offsets[face_of_slot]
    wale_slot = (local_slot == face_bottom[face_of_slot]) | (local_slot == sizes[face_of_slot] - 1)
    edge_label = np.full(len(topo.edges), EDGE_COURSE, dtype=np.int8)
    edge_label[topo.face_edges[wale_slot]] = EDGE_WALE
    ring_next = np.arange(len(ring_vid)) + 1
    ends = ring_off[1:] - 1
    ring_next[ends] = ring_off[:-1]
    lo = np.minimum(ring_vid, ring_vid[ring_next])
    hi = np.maximum(ring_vid, ring_vid[ring_next])
    keys = topo.edges[:, 0] * np.int64(n_v) + topo.edges[:, 1]
    hit = np.searchsorted(keys, lo * np.int64(n_v) + hi)
    edge_parent = np.full(len(topo.edges), -1, dtype=np.int64)
    edge_parent[hit] = e_of
    flags = np.zeros(len(topo.edges), dtype=np.uint8)
    on_input = edge_parent >= 0
    flags[on_input & seam[np.maximum(edge_parent, 0)]] |= FLAG_SEAM

    mesh = KnitMesh(positions, offsets, corners, topo.edges, topo.edge_faces, topo.face_edges,
                    edge_label, flags, face_row, face_bottom.astype(np.int32),
                    face_parent=face_parent, vertex_parent_face=parent,
                    vertex_parent_offsets=w_off, vertex_parent_weights=weights,
                    edge_parent_edge=edge_parent)
    mesh.edge_flags[mesh.mismatched_edges()] |= FLAG_MISMATCH
    border = topo.edge_faces[:, 1] < 0
    side_bottom = local_slot < face_bottom[face_of_slot]
    side_top = ~side_bottom & ~wale_slot
    top_n = sizes - 2 - face_bottom
    bottom_border = np.bincount(face_of_slot[side_bottom & border[topo.face_edges]],
                                minlength=len(sizes)) == face_bottom
    top_border = np.bincount(face_of_slot[side_top & border[topo.face_edges]],
                             minlength=len(sizes)) == top_n
    mesh.face_stitch_type = default_types(face_bottom, top_n, face_end, bottom_border & (face_bottom > 0),
                                          top_border & (top_n > 0))
    mesh.stitch_type_names = list(NAMES)
    in_flags = lm.edge_flags.copy()
    in_flags[seam] |= FLAG_SEAM
    input_mesh = dataclasses.replace(lm, edge_flags=in_flags, edge_tessellation=edge_n.astype(np.int32))
    shapes = np.unique(np.stack([face_bottom, top_n], axis=1), axis=0, return_counts=True)
    notes.append(f"{mesh.n_faces} stitch faces ({', '.join(f'{b}-{t}: {c}' for (b, t), c in zip(*shapes))}) "
                 f"in {int(tess.row_n.sum())} stitch rows, {mesh.n_vertices} vertices "
                 f"(estimated at most {estimate:,.0f} faces)")
    return TessellateResult(mesh, input_mesh, notes)
