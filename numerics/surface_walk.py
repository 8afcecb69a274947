"""Keeping points on a triangle mesh: closest-point walks (compiled with numba).

A point lives on a triangle (index, barycentric coordinates). After a move it is projected back
onto the mesh by walking: the closest point over its triangle and every triangle sharing a
vertex with it, repeated from the best one until it stays (at most ``max_walk`` times). A point
on the mesh's border lives on a border edge and walks along the border the same way. The walk
assumes moves that are small against the surface's curvature radius (true for relaxation steps);
it never leaves the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@njit(cache=True)
def closest_on_triangle(p, P, T, t):
    """(squared distance, w0, w1, w2): the closest point to p (3,) on triangle t of (P, T) in
    barycentric coordinates (Ericson 2005, 5.1.5), without allocating."""
    a, b, c = T[t, 0], T[t, 1], T[t, 2]
    ax, ay, az = P[a, 0], P[a, 1], P[a, 2]
    abx, aby, abz = P[b, 0] - ax, P[b, 1] - ay, P[b, 2] - az
    acx, acy, acz = P[c, 0] - ax, P[c, 1] - ay, P[c, 2] - az
    apx, apy, apz = p[0] - ax, p[1] - ay, p[2] - az
    d1 = _dot(abx, aby, abz, apx, apy, apz)
    d2 = _dot(acx, acy, acz, apx, apy, apz)
    bpx, bpy, bpz = apx - abx, apy - aby, apz - abz
    d3 = _dot(abx, aby, abz, bpx, bpy, bpz)
    d4 = _dot(acx, acy, acz, bpx, bpy, bpz)
    cpx, cpy, cpz = apx - acx, apy - acy, apz - acz
    d5 = _dot(abx, aby, abz, cpx, cpy, cpz)
    d6 = _dot(acx, acy, acz, cpx, cpy, cpz)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    if d1 <= 0.0 and d2 <= 0.0:
        v, w = 0.0, 0.0
    elif d3 >= 0.0 and d4 <= d3:
        v, w = 1.0, 0.0
    elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v, w = d1 / (d1 - d3), 0.0
    elif d6 >= 0.0 and d5 <= d6:
        v, w = 0.0, 1.0
    elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        v, w = 0.0, d2 / (d2 - d6)
    elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v = 1.0 - w
    else:
        denom = 1.0 / (va + vb + vc)
        v, w = vb * denom, vc * denom
    qx = ax + v * abx + w * acx - p[0]
    qy = ay + v * aby + w * acy - p[1]
    qz = az + v * abz + w * acz - p[2]
    return qx * qx + qy * qy + qz * qz, 1.0 - v - w, v, w


@njit(cache=True, parallel=True)
def walk_triangles(points, tri, P, T, vt_offsets, vt_list, max_walk, out_pos, out_bary):
    """Project points (n, 3) onto the mesh starting from triangles tri (n,) (updated in place)."""
    for q in prange(points.shape[0]):
        p = points[q]
        t = tri[q]
        best_d, w0, w1, w2 = closest_on_triangle(p, P, T, t)
        for _ in range(max_walk):
            centre = t
            for corner in range(3):
                v = T[centre, corner]
                for s in range(vt_offsets[v], vt_offsets[v + 1]):
                    cand = vt_list[s]
                    if cand == t:
                        continue
                    d, c0, c1, c2 = closest_on_triangle(p, P, T, cand)
                    if d < best_d - 1e-30:
                        best_d, w0, w1, w2, t = d, c0, c1, c2, cand
            if t == centre:
                break
        tri[q] = t
        out_bary[q, 0], out_bary[q, 1], out_bary[q, 2] = w0, w1, w2
        for k in range(3):
            out_pos[q, k] = w0 * P[T[t, 0], k] + w1 * P[T[t, 1], k] + w2 * P[T[t, 2], k]


@njit(cache=True)
def walk_border(points, edge, P, E, ve_offsets, ve_list, max_walk, out_pos, out_t):
    """Project points onto border edges E (m, 2) starting from edges ``edge`` (updated)."""
    for q in range(points.shape[0]):
        p = points[q]
        e = edge[q]
        best_d = 1e300
        best_pos = np.zeros(3)
        best_t = 0.0
        for _ in range(max_walk):
            moved = False
            for end in range(2):
                v = E[e, end]
                for s in range(ve_offsets[v], ve_offsets[v + 1]):
                    cand = ve_list[s]
                    a = P[E[cand, 0]]
                    b = P[E[cand, 1]]
                    ab = b - a
                    t = min(1.0, max(0.0, ((p - a) @ ab) / max(ab @ ab, 1e-300)))
                    cp = a + t * ab
                    d = ((cp - p) ** 2).sum()
                    if d < best_d - 1e-30:
                        best_d = d
                        best_pos = cp
                        best_t = t
                        if cand != e:
                            e = cand
                            moved = True
            if not moved:
                break
        edge[q] = e
        out_pos[q] = best_pos
        out_t[q] = best_t


def _incidence(elements: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR vertex -> elements that use it."""
    flat = elements.ravel()
    owner = np.repeat(np.arange(len(elements)), elements.shape[1])
    order = np.argsort(flat, kind="stable")
    offsets = np.concatenate([[0], np.cumsum(np.bincount(flat, minlength=n_vertices))])
    return offsets.astype(np.int64), owner[order].astype(np.int64)


@dataclass
class TriangleSurface:
    """A triangle mesh with the incidence the walks need; border: (B, 2) border edges."""

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    border: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.vertices)
        self.vt = _incidence(self.triangles, n)
        self.ve = _incidence(self.border, n) if len(self.border) else (np.zeros(n + 1, np.int64),
                                                                        np.zeros(0, np.int64))

    def project(self, points: np.ndarray, tri: np.ndarray, max_walk: int = 64):
        """(positions, barycentric) of points projected from their triangles (tri updated)."""
        pos = np.empty_like(points)
        bary = np.empty_like(points)
        walk_triangles(np.ascontiguousarray(points), tri, self.vertices, self.triangles,
                       self.vt[0], self.vt[1], max_walk, pos, bary)
        return pos, bary

    def project_border(self, points: np.ndarray, edge: np.ndarray, max_walk: int = 64):
        pos = np.empty_like(points)
        t = np.empty(len(points))
        walk_border(np.ascontiguousarray(points), edge, self.vertices, self.border,
                    self.ve[0], self.ve[1], max_walk, pos, t)
        return pos, t

    def nearest_border_edge(self, points: np.ndarray) -> np.ndarray:
        """(n,) border edge closest to each point (brute force, for starting walks)."""
        a = self.vertices[self.border[:, 0]]
        b = self.vertices[self.border[:, 1]]
        out = np.empty(len(points), dtype=np.int64)
        for q0 in range(0, len(points), 256):
            p = points[q0:q0 + 256, None, :]
            ab = b - a
            t = np.clip(np.einsum("pbi,bi->pb", p - a, ab) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
            d = np.linalg.norm(a + t[..., None] * ab - p, axis=2)
            out[q0:q0 + 256] = np.argmin(d, axis=1)
        return out

    def face_normals(self, tri: np.ndarray) -> np.ndarray:
        """(n, 3) unit normals of triangles ``tri``."""
        a, b, c = (self.vertices[self.triangles[tri, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    def normal_at(self, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        n = np.einsum("pk,pkd->pd", bary, self.normals[self.triangles[tri]])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    def border_tangent(self, edge: np.ndarray) -> np.ndarray:
        d = self.vertices[self.border[edge, 1]] - self.vertices[self.border[edge, 0]]
        return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)


def border_edges(triangles: np.ndarray) -> np.ndarray:
    """(B, 2) edges of a triangle mesh used by one triangle."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.sort(e, axis=1)
    uniq, counts = np.unique(key, axis=0, return_counts=True)
    return uniq[counts == 1].astype(np.int64)
