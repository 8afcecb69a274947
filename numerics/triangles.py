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


def split_long_edges(V: np.ndarray, T: np.ndarray, longest: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One adaptive step: ((n + k, 3) vertices, (m', 3) triangles, (m',) parent triangle).
    Every edge longer than ``longest`` gets its midpoint (shared by both its triangles) and
    each triangle is split by how many of its sides were: 1 -> 2 triangles, 2 -> 3 (the
    remaining quad cut along its shorter diagonal), 3 -> 4 (as midpoint_subdivide). The
    surface does not move, orientation is kept, and short edges are left alone, so a mesh
    with a few long triangles (a cloth simulator's) is refined only where it needs it."""
    n, m = len(V), len(T)
    ends = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    key = np.minimum(ends[:, 0], ends[:, 1]) * n + np.maximum(ends[:, 0], ends[:, 1])
    unique, slot = np.unique(key, return_inverse=True)
    lo, hi = unique // n, unique % n
    split = np.linalg.norm(V[hi] - V[lo], axis=1) > longest
    new_id = np.full(len(unique), -1, np.int64)
    new_id[split] = n + np.arange(int(split.sum()))
    mid = new_id[slot].reshape(3, m).T                 # (m, 3) midpoint of side k, or -1
    Vn = np.concatenate([V, 0.5 * (V[lo[split]] + V[hi[split]])])
    marked = mid >= 0
    count = marked.sum(axis=1)
    out, parent = [T[count == 0]], [np.flatnonzero(count == 0)]
    # rotate every split triangle so that its first marked side (for 1 and 3) or its one
    # unmarked side (for 2) comes where the patterns below expect it
    for c in (1, 2, 3):
        sel = np.flatnonzero(count == c)
        if not len(sel):
            continue
        if c == 2:
            r = (np.argmin(marked[sel], axis=1) + 1) % 3     # the unmarked side becomes side 2
        else:
            r = np.argmax(marked[sel], axis=1)               # a marked side becomes side 0
        k = (r[:, None] + np.arange(3)[None]) % 3
        t = np.take_along_axis(T[sel], k, axis=1)
        md = np.take_along_axis(mid[sel], k, axis=1)
        a, b, cc = t[:, 0], t[:, 1], t[:, 2]
        m0, m1, m2 = md[:, 0], md[:, 1], md[:, 2]
        if c == 1:
            parts = [np.stack([a, m0, cc], 1), np.stack([m0, b, cc], 1)]
        elif c == 2:                                         # sides 0 (ab) and 1 (bc) split
            d_am1 = np.linalg.norm(Vn[a] - Vn[m1], axis=1)
            d_m0c = np.linalg.norm(Vn[m0] - Vn[cc], axis=1)
            via_a = d_am1 <= d_m0c
            q1 = np.where(via_a[:, None], np.stack([a, m0, m1], 1), np.stack([a, m0, cc], 1))
            q2 = np.where(via_a[:, None], np.stack([a, m1, cc], 1), np.stack([m0, m1, cc], 1))
            parts = [np.stack([m0, b, m1], 1), q1, q2]
        else:
            parts = [np.stack([a, m0, m2], 1), np.stack([m0, b, m1], 1),
                     np.stack([m2, m1, cc], 1), np.stack([m0, m1, m2], 1)]
        out += parts
        parent += [sel] * len(parts)
    return Vn, np.concatenate(out), np.concatenate(parent)
