"""Triangle meshes from polygon meshes: fan triangulation and linear (midpoint) subdivision,
each keeping the parent face of every triangle. Neither moves the surface."""

from __future__ import annotations

import numpy as np


def fan_triangulate(offsets: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((m, 3) int64 triangles, (m,) int64 parent face): each polygon (face_offsets (F+1,),
    corners (C,)) split into a fan from its first corner, keeping its orientation."""
    sizes = np.diff(offsets)
    parent = np.repeat(np.arange(len(sizes)), sizes - 2)
    first = offsets[:-1][parent]
    local = np.arange(len(parent)) - np.repeat(np.cumsum(sizes - 2) - (sizes - 2), sizes - 2)
    T = np.stack([corners[first], corners[first + local + 1], corners[first + local + 2]], axis=1)
    return T.astype(np.int64), parent.astype(np.int64)


def edge_lengths(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(m, 3) the length of each triangle's edge k (corner k to corner k + 1)."""
    return np.linalg.norm(V[np.roll(T, -1, axis=1)] - V[T], axis=2)


def midpoint_subdivide(V: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One linear subdivision step: ((n + E, 3) vertices, (4m, 3) triangles, (4m,) parent
    triangle). Every edge gets its midpoint (shared by both its triangles); the input
    vertices keep their ids."""
    n = len(V)
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    ends = np.concatenate([np.stack([a, b], 1), np.stack([b, c], 1), np.stack([c, a], 1)])
    key = np.minimum(ends[:, 0], ends[:, 1]) * n + np.maximum(ends[:, 0], ends[:, 1])
    unique, slot = np.unique(key, return_inverse=True)
    mid = 0.5 * (V[unique // n] + V[unique % n])
    m = len(T)
    ab, bc, ca = n + slot[:m], n + slot[m:2 * m], n + slot[2 * m:]
    T2 = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                         np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
    return np.concatenate([V, mid]), T2, np.tile(np.arange(m), 4)
