"""Mean value coordinates (Floater 2003) of points with respect to polygons.

Evaluated in the numerically stable form of Hormann and Floater (2006): with s_i = v_i - x,
r_i = |s_i|, A_i = det(s_i, s_{i+1}) / 2 and D_i = s_i . s_{i+1},
tan(alpha_i / 2) = (r_i r_{i+1} - D_i) / (2 A_i) and w_i = (t_{i-1} + t_i) / r_i, normalised.
Points on a vertex get that vertex's indicator; points on an edge interpolate linearly along it.
Valid for any simple polygon (weights may be negative outside the kernel of a non-convex one).
"""

from __future__ import annotations

import numpy as np


class DegeneratePolygonError(ValueError):
    """A polygon without area or with a zero-length first edge; index: which one in a batch."""

    def __init__(self, index: int, what: str) -> None:
        super().__init__(f"degenerate polygon {index}: {what}")
        self.index = index
        self.what = what


def mean_value_coordinates(polygon: np.ndarray, points: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """(m, n) float64 weights, rows summing to 1, such that weights @ polygon == points.

    polygon: (n, 2) float64 vertices in order (either orientation); points: (m, 2) float64;
    eps: relative tolerance (to the polygon's size) for "on a vertex" and "on an edge".
    """
    poly = np.asarray(polygon, dtype=np.float64)
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    return mean_value_coordinates_batched(np.broadcast_to(poly, (len(pts), *poly.shape)), pts, eps)


def mean_value_coordinates_batched(polygons: np.ndarray, points: np.ndarray,
                                   eps: float = 1e-12) -> np.ndarray:
    """(m, n) float64 weights of each point over its own polygon (one polygon per point).

    polygons: (m, n, 2) float64, all with n vertices; points: (m, 2) float64.
    """
    poly = np.asarray(polygons, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    m, n = poly.shape[:2]
    if m == 0:
        return np.zeros((0, n))
    scale = np.maximum(np.ptp(poly, axis=1).max(axis=1), 1e-300)[:, None]   # (m, 1)
    s = poly - pts[:, None, :]                            # (m, n, 2)
    s_next = np.roll(s, -1, axis=1)
    r = np.sqrt(np.einsum("mni,mni->mn", s, s))           # (m, n)
    r_next = np.roll(r, -1, axis=1)
    area2 = s[..., 0] * s_next[..., 1] - s[..., 1] * s_next[..., 0]   # 2 A_i
    dot = np.einsum("mni,mni->mn", s, s_next)
    w = np.zeros((m, n))
    at_vertex = r < eps * scale
    on_edge = ((np.abs(area2) <= eps * scale * (r + r_next)) & (dot < 0) & ~at_vertex
               & ~np.roll(at_vertex, -1, axis=1))
    special = at_vertex.any(axis=1) | on_edge.any(axis=1)
    general = ~special
    if general.any():
        t = (r[general] * r_next[general] - dot[general]) / area2[general]   # tan(alpha_i / 2)
        wg = (np.roll(t, 1, axis=1) + t) / r[general]
        w[general] = wg / wg.sum(axis=1, keepdims=True)
    for k in np.flatnonzero(special):
        vi = np.flatnonzero(at_vertex[k])
        if vi.size:
            w[k, vi[0]] = 1.0
            continue
        i = int(np.flatnonzero(on_edge[k])[0])
        j = (i + 1) % n
        total = r[k, i] + r[k, j]
        w[k, i] = r[k, j] / total
        w[k, j] = r[k, i] / total
    return w


def polygon_plane_coordinates(polygon: np.ndarray) -> np.ndarray:
    """(n, 2) float64 coordinates of a 3-D polygon (n, 3) in its best-fit plane (Newell normal),
    keeping its orientation: counter-clockwise seen from the side its normal points to."""
    return polygon_plane_coordinates_batched(np.asarray(polygon, dtype=np.float64)[None])[0]


def polygon_plane_frames_batched(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (f, 3), u (f, 3), v (f, 3)) plane frames of f polygons (f, n, 3)."""
    q = np.roll(p, -1, axis=1)
    normal = np.stack([np.sum((p[..., 1] - q[..., 1]) * (p[..., 2] + q[..., 2]), axis=1),
                       np.sum((p[..., 2] - q[..., 2]) * (p[..., 0] + q[..., 0]), axis=1),
                       np.sum((p[..., 0] - q[..., 0]) * (p[..., 1] + q[..., 1]), axis=1)], axis=1)
    norm = np.linalg.norm(normal, axis=1)
    if (norm == 0).any():
        raise DegeneratePolygonError(int(np.flatnonzero(norm == 0)[0]), "it has no area")
    normal /= norm[:, None]
    u = p[:, 1] - p[:, 0]
    u -= normal * np.einsum("fi,fi->f", u, normal)[:, None]
    u_norm = np.linalg.norm(u, axis=1)
    if (u_norm == 0).any():
        raise DegeneratePolygonError(int(np.flatnonzero(u_norm == 0)[0]),
                                     "its first edge has no length")
    u /= u_norm[:, None]
    v = np.cross(normal, u)
    return p.mean(axis=1), u, v


def polygon_plane_coordinates_batched(polygons: np.ndarray) -> np.ndarray:
    """(f, n, 2) float64 plane coordinates of f 3-D polygons (f, n, 3), as
    polygon_plane_coordinates does for one. Raises DegeneratePolygonError naming the first
    polygon with no area."""
    p = np.asarray(polygons, dtype=np.float64)
    centre, u, v = polygon_plane_frames_batched(p)
    c = p - centre[:, None, :]
    return np.stack([np.einsum("fni,fi->fn", c, u), np.einsum("fni,fi->fn", c, v)], axis=2)


def face_point_coordinates(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                           faces: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean value coordinates of P 3-D points over the corners of their faces, each point
    projected on its face's best-fit plane (polygon_plane_frames_batched).

    vertices: (V, 3) float64; offsets: (F+1,) and corners: (C,) the faces; faces: (P,) the face
    of each point; points: (P, 3) float64. Returns (weight offsets (P+1,) int64, weights (W,)
    float64): point p's weights over face faces[p]'s corners, in corner order, are
    weights[w_off[p]:w_off[p+1]].
    """
    faces = np.asarray(faces, dtype=np.int64)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    sizes = np.diff(offsets)[faces]
    w_off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    weights = np.zeros(int(w_off[-1]))
    for n in np.unique(sizes):
        sel = np.flatnonzero(sizes == n)
        idx = offsets[faces[sel]][:, None] + np.arange(n)[None, :]
        poly = vertices[corners[idx]]
        centre, u, v = polygon_plane_frames_batched(poly)
        rel = poly - centre[:, None, :]
        uv = np.stack([np.einsum("fni,fi->fn", rel, u), np.einsum("fni,fi->fn", rel, v)], axis=2)
        d = pts[sel] - centre
        p2 = np.stack([np.einsum("fi,fi->f", d, u), np.einsum("fi,fi->f", d, v)], axis=1)
        weights[w_off[sel][:, None] + np.arange(n)[None, :]] = mean_value_coordinates_batched(uv, p2)
    return w_off, weights


def edge_point_coordinates(a: np.ndarray, b: np.ndarray, point: np.ndarray) -> float:
    """t in [0, 1] of the point of segment a-b (3-D) nearest ``point``: its coordinates over
    the edge's ends are (1 - t, t), which is what mean value coordinates give on an edge."""
    d = b - a
    return float(np.clip(np.dot(point - a, d) / np.dot(d, d), 0.0, 1.0))
