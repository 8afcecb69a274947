"""Mean value coordinates (Floater 2003) of points with respect to a polygon.

Evaluated in the numerically stable form of Hormann and Floater (2006): with s_i = v_i - x,
r_i = |s_i|, A_i = det(s_i, s_{i+1}) / 2 and D_i = s_i . s_{i+1},
tan(alpha_i / 2) = (r_i r_{i+1} - D_i) / (2 A_i) and w_i = (t_{i-1} + t_i) / r_i, normalised.
Points on a vertex get that vertex's indicator; points on an edge interpolate linearly along it.
Valid for any simple polygon (weights may be negative outside the kernel of a non-convex one).
"""

from __future__ import annotations

import numpy as np


def mean_value_coordinates(polygon: np.ndarray, points: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """(m, n) float64 weights, rows summing to 1, such that weights @ polygon == points.

    polygon: (n, 2) float64 vertices in order (either orientation); points: (m, 2) float64;
    eps: relative tolerance (to the polygon's size) for "on a vertex" and "on an edge".
    """
    poly = np.asarray(polygon, dtype=np.float64)
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    n = len(poly)
    scale = max(float(np.ptp(poly, axis=0).max()), 1e-300)
    s = poly[None, :, :] - pts[:, None, :]              # (m, n, 2)
    s_next = np.roll(s, -1, axis=1)
    r = np.linalg.norm(s, axis=2)                        # (m, n)
    r_next = np.roll(r, -1, axis=1)
    area2 = s[..., 0] * s_next[..., 1] - s[..., 1] * s_next[..., 0]   # 2 A_i
    dot = np.einsum("mni,mni->mn", s, s_next)
    w = np.zeros((len(pts), n))
    at_vertex = r < eps * scale
    on_edge = (np.abs(area2) <= eps * scale * (r + r_next)) & (dot < 0) & ~at_vertex & ~np.roll(at_vertex, -1, axis=1)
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
    p = np.asarray(polygon, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    normal = np.array([np.sum((p[:, 1] - q[:, 1]) * (p[:, 2] + q[:, 2])),
                       np.sum((p[:, 2] - q[:, 2]) * (p[:, 0] + q[:, 0])),
                       np.sum((p[:, 0] - q[:, 0]) * (p[:, 1] + q[:, 1]))])
    norm = np.linalg.norm(normal)
    if norm == 0:
        raise ValueError("degenerate polygon: it has no area")
    normal /= norm
    u = p[1] - p[0]
    u -= normal * np.dot(u, normal)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    c = p - p.mean(axis=0)
    return np.stack([c @ u, c @ v], axis=1)
