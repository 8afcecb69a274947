"""Geometric quality of polygon faces: vector areas, and the faces a deformation inverted or
collapsed. A mesh can pass every combinatorial check and still be folded; these counts say so.

All functions take V: (n, 3) float64 vertex positions and the faces as offsets (F+1,) and
corners (C,) int64 (formats/SCHEMA.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

DEGENERATE_FRACTION = 0.1      # a face under this fraction of the median face area is degenerate


@njit(cache=True, parallel=True)
def _vector_areas(V, offsets, corners, out):
    for f in prange(offsets.shape[0] - 1):
        lo, hi = offsets[f], offsets[f + 1]
        cx = cy = cz = 0.0
        for c in range(lo, hi):
            cx += V[corners[c], 0]
            cy += V[corners[c], 1]
            cz += V[corners[c], 2]
        n = max(hi - lo, 1)
        cx, cy, cz = cx / n, cy / n, cz / n
        ax = ay = az = 0.0
        for c in range(lo, hi):
            p, q = corners[c], corners[c + 1 if c + 1 < hi else lo]
            px, py, pz = V[p, 0] - cx, V[p, 1] - cy, V[p, 2] - cz
            qx, qy, qz = V[q, 0] - cx, V[q, 1] - cy, V[q, 2] - cz
            ax += py * qz - pz * qy
            ay += pz * qx - px * qz
            az += px * qy - py * qx
        out[f, 0], out[f, 1], out[f, 2] = 0.5 * ax, 0.5 * ay, 0.5 * az


def vector_areas(V: np.ndarray, offsets: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(F, 3) float64 vector area of each face: half the sum of the cross products of the fan
    around its centroid; its direction is the face's normal, its length the face's area (exact
    for planar faces, the area of the centroid fan otherwise)."""
    out = np.zeros((len(offsets) - 1, 3))
    _vector_areas(np.ascontiguousarray(V, dtype=np.float64), np.asarray(offsets, np.int64),
                  np.asarray(corners, np.int64), out)
    return out


@njit(cache=True, parallel=True)
def _normal_areas(areas, normals, offsets, corners, out):
    for f in prange(offsets.shape[0] - 1):
        nx = ny = nz = 0.0
        for c in range(offsets[f], offsets[f + 1]):
            nx += normals[corners[c], 0]
            ny += normals[corners[c], 1]
            nz += normals[corners[c], 2]
        out[f] = areas[f, 0] * nx + areas[f, 1] * ny + areas[f, 2] * nz


def face_normal_areas(areas: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                      corners: np.ndarray) -> np.ndarray:
    """(F,) signed area of each face along the mean of its corners' normals (V, 3): the
    orientation of a face on a surface, whichever way the surface turns in space (the sign is
    that of the mean; the magnitude is scaled by its length)."""
    out = np.zeros(len(offsets) - 1)
    _normal_areas(np.ascontiguousarray(areas), np.ascontiguousarray(normals),
                  np.asarray(offsets, np.int64), np.asarray(corners, np.int64), out)
    return out


def inverted_faces(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Ids of the faces whose orientation reversed between two states of the same faces:
    before and after are (F, 3) vector areas (the normal turned by more than 90 degrees in
    space) or (F,) signed areas along a surface's normal (face_normal_areas)."""
    dot = np.einsum("fi,fi->f", before, after) if np.ndim(before) == 2 else before * after
    return np.flatnonzero(dot < 0.0)


def degenerate_faces(areas: np.ndarray, fraction: float = DEGENERATE_FRACTION) -> np.ndarray:
    """Ids of the faces whose area (F,) is below ``fraction`` of the median face area."""
    if not len(areas):
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(areas < fraction * np.median(areas))
