"""Catmull-Clark subdivision (Catmull and Clark 1978) of polygon meshes with borders, and the
triangle mesh that approximates the surface (paper 6.1).

Rules: face point = centroid; interior edge point = (v0 + v1 + f0 + f1) / 4; border edge point =
midpoint; interior vertex of valence n: (Q + 2R + (n - 3) S) / n (Q: mean of its face points, R:
mean of its edge midpoints); border vertex: (a + 6 v + b) / 8 with a, b its border neighbours
(the cubic B-spline rule, so borders converge to curves); a border vertex with one face (a
corner) or more than two border edges stays where it is.

The first step turns each input face f with n corners into n quads, one per corner k, with the
grid [[v_k, edge point (k-1, k)], [edge point (k, k+1), face point]]; later steps refine each such
grid. So every point of the level-L surface is addressed by (input face, corner, grid position),
which is how stitch vertices are mapped onto it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.numerics.topology import build_edges, corner_faces, next_corner, prev_corner


@dataclass
class SubdivisionSurface:
    """vertices: (V, 3) positions at the last level; grids: (Q, m+1, m+1) int64 vertex ids, one
    grid per level-1 quad (m = 2**(levels-1)); quad_face, quad_corner: (Q,) the input face and
    corner each grid belongs to; triangles: (2 Q m^2, 3) int64, two per grid cell, counter-
    clockwise as the input faces (cell (i, j) of grid q gives triangles 2c and 2c+1 with
    c = (q m + i) m + j)."""

    vertices: np.ndarray
    grids: np.ndarray
    quad_face: np.ndarray
    quad_corner: np.ndarray
    triangles: np.ndarray
    levels: int

    @property
    def m(self) -> int:
        return self.grids.shape[1] - 1


def _step(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray):
    """One Catmull-Clark step. Returns new vertices (V + E + F, 3) (old vertex points first, then
    edge points, then face points) and the edge topology (for index lookups)."""
    n_v = len(vertices)
    n_f = len(offsets) - 1
    topo = build_edges(offsets, corners, n_v)
    faces_of = corner_faces(offsets)
    sizes = np.diff(offsets)
    face_pt = np.stack([np.bincount(faces_of, weights=vertices[corners, k], minlength=n_f)
                        for k in range(3)], axis=1) / sizes[:, None]
    e0, e1 = topo.edges[:, 0], topo.edges[:, 1]
    border = topo.edge_faces[:, 1] < 0
    mid = 0.5 * (vertices[e0] + vertices[e1])
    fa = face_pt[topo.edge_faces[:, 0]]
    fb = face_pt[np.maximum(topo.edge_faces[:, 1], 0)]
    edge_pt = np.where(border[:, None], mid, 0.5 * mid + 0.25 * (fa + fb))

    def vsum(idx, values):
        return np.stack([np.bincount(idx, weights=values[:, k], minlength=n_v) for k in range(3)],
                        axis=1)

    n_faces_at = np.bincount(corners, minlength=n_v).astype(np.float64)
    q = vsum(corners, face_pt[faces_of]) / np.maximum(n_faces_at, 1)[:, None]
    ends = np.concatenate([e0, e1])
    valence = np.bincount(ends, minlength=n_v).astype(np.float64)
    r = vsum(ends, np.concatenate([mid, mid])) / np.maximum(valence, 1)[:, None]
    n = np.maximum(valence, 1)[:, None]
    interior_pt = (q + 2 * r + (n - 3) * vertices) / n
    b_ends = np.concatenate([e0[border], e1[border]])
    b_other = np.concatenate([e1[border], e0[border]])
    b_count = np.bincount(b_ends, minlength=n_v)
    b_sum = vsum(b_ends, vertices[b_other])
    border_pt = (b_sum + 6 * vertices) / 8.0
    new_v = interior_pt
    on_border = b_count > 0
    new_v[on_border] = border_pt[on_border]
    fixed = (on_border & (b_count != 2)) | (on_border & (n_faces_at == 1))
    new_v[fixed] = vertices[fixed]
    return np.vstack([new_v, edge_pt, face_pt]), topo


def _edge_ids(topo, n_v: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    keys = topo.edges[:, 0] * np.int64(n_v) + topo.edges[:, 1]
    want = np.minimum(a, b) * np.int64(n_v) + np.maximum(a, b)
    return np.searchsorted(keys, want)


def subdivide(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
              levels: int) -> SubdivisionSurface:
    """The level-``levels`` Catmull-Clark surface (levels >= 1) of a polygon mesh.

    vertices: (V, 3); offsets: (F+1,); corners: (C,) counter-clockwise faces.
    """
    if levels < 1:
        raise ValueError("levels must be at least 1")
    n_v = len(vertices)
    v1, topo = _step(np.asarray(vertices, dtype=np.float64), offsets, corners)
    n_e = len(topo.edges)
    faces_of = corner_faces(offsets)
    nxt, prv = next_corner(offsets), prev_corner(offsets)
    vk = corners
    e_next = n_v + _edge_ids(topo, n_v, corners, corners[nxt])
    e_prev = n_v + _edge_ids(topo, n_v, corners[prv], corners)
    fpt = n_v + n_e + faces_of
    grids = np.empty((len(corners), 2, 2), dtype=np.int64)
    grids[:, 0, 0], grids[:, 1, 0], grids[:, 0, 1], grids[:, 1, 1] = vk, e_next, e_prev, fpt
    positions = v1
    for _ in range(levels - 1):
        positions, grids = _refine(positions, grids)
    g00 = grids[:, :-1, :-1].reshape(-1)
    g10 = grids[:, 1:, :-1].reshape(-1)
    g11 = grids[:, 1:, 1:].reshape(-1)
    g01 = grids[:, :-1, 1:].reshape(-1)
    tris = np.empty((2 * len(g00), 3), dtype=np.int64)
    tris[0::2] = np.stack([g00, g10, g11], axis=1)
    tris[1::2] = np.stack([g00, g11, g01], axis=1)
    quad_corner = np.arange(len(corners)) - offsets[faces_of]
    return SubdivisionSurface(positions, grids, faces_of.astype(np.int64), quad_corner.astype(np.int64),
                              tris, levels)


def _refine(positions: np.ndarray, grids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step on the quad mesh made of the grid cells; grids double in resolution."""
    n_q, mp1, _ = grids.shape
    m = mp1 - 1
    cells = np.stack([grids[:, :-1, :-1], grids[:, 1:, :-1], grids[:, 1:, 1:], grids[:, :-1, 1:]],
                     axis=-1).reshape(-1, 4)
    offsets = np.arange(0, 4 * len(cells) + 1, 4, dtype=np.int64)
    n_v = len(positions)
    new_pos, topo = _step(positions, offsets, cells.reshape(-1))
    n_e = len(topo.edges)
    out = np.empty((n_q, 2 * m + 1, 2 * m + 1), dtype=np.int64)
    out[:, ::2, ::2] = grids
    out[:, 1::2, ::2] = n_v + _edge_ids(topo, n_v, grids[:, :-1, :], grids[:, 1:, :])
    out[:, ::2, 1::2] = n_v + _edge_ids(topo, n_v, grids[:, :, :-1], grids[:, :, 1:])
    out[:, 1::2, 1::2] = n_v + n_e + np.arange(len(cells)).reshape(n_q, m, m)
    return new_pos, out


def surface_area(vertices: np.ndarray, triangles: np.ndarray) -> float:
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals of a triangle mesh."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, triangles[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def domain_quad(uv: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q00, q10, q11, q01), each (p, 2): the level-1 quad of corner k (p,) of polygons uv
    (p, n, 2) in their plane: the corner, the midpoint of the next edge, the centroid and the
    midpoint of the previous edge (the domain of that corner's grid)."""
    n = uv.shape[1]
    rows = np.arange(len(uv))
    a = uv[rows, k]
    return a, 0.5 * (a + uv[rows, (k + 1) % n]), uv.mean(axis=1), 0.5 * (a + uv[rows, (k - 1) % n])


def inverse_bilinear(q00, q10, q11, q01, p, iterations: int = 12) -> np.ndarray:
    """(k, 2) (u, v) with bilinear(q; u, v) = p, by Newton's method from the centre.

    q**: (k, 2) quad corners in the plane; p: (k, 2). Points outside the quad get (u, v) outside
    [0, 1]^2 (the Newton iterate is clipped to [-1, 2] to stay finite on degenerate quads)."""
    uv = np.full((len(p), 2), 0.5)
    for _ in range(iterations):
        u, v = uv[:, :1], uv[:, 1:]
        f = (1 - u) * (1 - v) * q00 + u * (1 - v) * q10 + u * v * q11 + (1 - u) * v * q01 - p
        du = (1 - v) * (q10 - q00) + v * (q11 - q01)
        dv = (1 - u) * (q01 - q00) + u * (q11 - q10)
        det = du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0]
        det = np.where(np.abs(det) < 1e-300, 1e-300, det)
        step_u = (f[:, 0] * dv[:, 1] - f[:, 1] * dv[:, 0]) / det
        step_v = (du[:, 0] * f[:, 1] - du[:, 1] * f[:, 0]) / det
        uv = np.clip(uv - np.stack([step_u, step_v], axis=1), -1.0, 2.0)
    return uv


def locate(surface: SubdivisionSurface, offsets: np.ndarray, corners: np.ndarray,
           vertices: np.ndarray, face: np.ndarray, weights_offsets: np.ndarray,
           weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(triangle (P,), barycentric (P, 3)) on the surface's triangle mesh of P points given as
    mean value coordinates over input faces: face (P,) and weights_offsets (P+1,) / weights
    (the stitch-mesh fields vertex_parent_*); offsets, corners, vertices: the input mesh.

    The point's place in its input face's plane picks the level-1 quad (corner, edge midpoints,
    centroid) holding it and its bilinear coordinates there, which address the refined grid.
    In a face with a reflex corner the domain quads do not cover the polygon: a point outside
    them all is clipped onto the nearest, so several stitch vertices may share one place (two
    exact alternatives, edges placed exactly and such faces addressed through the regular
    polygon, each left one face of the arcsim dress inverted after mesh-relax, so neither is
    used; mesh-relax separates the vertices).
    """
    from stitchmesh.numerics.mvc import polygon_plane_coordinates_batched

    sizes = np.diff(offsets)
    n_p = len(face)
    tri = np.empty(n_p, dtype=np.int64)
    bary = np.empty((n_p, 3))
    m = surface.m
    first_quad = np.searchsorted(surface.quad_face, np.arange(len(sizes)))
    for n in np.unique(sizes[face]):
        sel = np.flatnonzero(sizes[face] == n)
        f = face[sel]
        idx = offsets[f][:, None] + np.arange(n)[None, :]
        uv = polygon_plane_coordinates_batched(vertices[corners[idx]])     # (k, n, 2)
        w = weights[weights_offsets[sel][:, None] + np.arange(n)[None, :]]
        p = np.einsum("kn,kni->ki", w, uv)
        best = np.full(len(sel), np.inf)
        best_uv = np.zeros((len(sel), 2))
        best_k = np.zeros(len(sel), dtype=np.int64)
        for k in range(n):
            st = inverse_bilinear(*domain_quad(uv, np.full(len(sel), k)), p)
            out = np.maximum(np.maximum(-st, st - 1), 0).sum(axis=1)
            better = out < best - 1e-12
            best[better], best_uv[better], best_k[better] = out[better], st[better], k
        st = np.clip(best_uv, 0.0, 1.0) * m
        i = np.minimum(np.floor(st[:, 0]), m - 1).astype(np.int64)
        j = np.minimum(np.floor(st[:, 1]), m - 1).astype(np.int64)
        s, t = st[:, 0] - i, st[:, 1] - j
        q = first_quad[f] + best_k
        cell = (q * m + i) * m + j
        upper = t > s
        tri[sel] = 2 * cell + upper
        bary[sel] = np.where(upper[:, None], np.stack([1 - t, s, t - s], axis=1),
                             np.stack([1 - s, s - t, t], axis=1))
    return tri, bary


def face_places(surface: SubdivisionSurface, offsets: np.ndarray, corners: np.ndarray,
                vertices: np.ndarray, tri: np.ndarray, bary: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of ``locate``: (input face (P,), weight offsets (P+1,), mean value
    coordinates (W,)) of P points given as triangles and barycentric coordinates on the surface.
    Each point's grid cell gives its bilinear place in a level-1 domain quad, whose point in the
    input face's plane is expressed over the face's corners."""
    from stitchmesh.numerics.mvc import mean_value_coordinates_batched, polygon_plane_coordinates_batched

    m = surface.m
    cell, upper = np.divmod(tri, 2)
    q, rest = np.divmod(cell, m * m)
    i, j = np.divmod(rest, m)
    s = np.where(upper == 1, bary[:, 1], 1 - bary[:, 0])
    t = np.where(upper == 1, 1 - bary[:, 0], bary[:, 2])
    u, v = ((i + s) / m)[:, None], ((j + t) / m)[:, None]
    face = surface.quad_face[q]
    sizes = np.diff(offsets)
    w_off = np.concatenate([[0], np.cumsum(sizes[face])]).astype(np.int64)
    weights = np.zeros(int(w_off[-1]))
    for n in np.unique(sizes[face]):
        sel = np.flatnonzero(sizes[face] == n)
        idx = offsets[face[sel]][:, None] + np.arange(n)[None, :]
        uv = polygon_plane_coordinates_batched(vertices[corners[idx]])
        q00, q10, q11, q01 = domain_quad(uv, surface.quad_corner[q[sel]])
        uu, vv = u[sel], v[sel]
        p = (1 - uu) * (1 - vv) * q00 + uu * (1 - vv) * q10 + uu * vv * q11 + (1 - uu) * vv * q01
        weights[w_off[sel][:, None] + np.arange(n)[None, :]] = mean_value_coordinates_batched(uv, p)
    return face.astype(np.int64), w_off, weights


def folded_faces(surface: SubdivisionSurface, limit_degrees: float = 120.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The input faces where the subdivided surface folds over: (faces (k,) int64 sorted,
    (k,) float64 the largest turn in degrees between the normals of two neighbouring
    triangles in or at each face, over ``limit_degrees``).

    Catmull-Clark smooths a mesh of convex, round faces; a face with a reflex corner, or a
    long thin one beside a much shorter neighbour, can make a surface whose neighbouring
    triangles face opposite ways (a pleat). Stitch vertices placed on a pleat fold as soon as
    they move, so a relaxation on such a surface cannot take a step. A garment's real crease
    turns by up to about 90 degrees (our trousers' crotch: 93); the default limit, 120, is
    past that. A triangle pair across an edge shared by two input faces counts for both.
    """
    V, T = surface.vertices, surface.triangles
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(T)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    pair = np.flatnonzero(np.all(edges[1:] == edges[:-1], axis=1))
    a, b = owner[pair], owner[pair + 1]
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[a], n[b]), -1.0, 1.0)))
    bad = turn > limit_degrees
    cells = 2 * surface.m * surface.m
    faces = np.concatenate([surface.quad_face[a[bad] // cells], surface.quad_face[b[bad] // cells]])
    worst = np.concatenate([turn[bad], turn[bad]])
    out = np.unique(faces)
    largest = np.zeros(len(out))
    np.maximum.at(largest, np.searchsorted(out, faces), worst)
    return out.astype(np.int64), largest
