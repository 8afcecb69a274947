"""The 2.5-D embedding of yarn control points on a stitch mesh (paper 4): a point is its mean
value coordinates over its face's corners plus an offset along the interpolated surface normal.

    position = sum_k w_k V[c_k] + offset * radius * n,   n = normalise(sum_k w_k N[c_k])

with N the vertex normals (vertex_normals). Points on an edge have weights only on the edge's
two ends, so they depend on that edge alone: neighbouring faces place them identically.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics.face_quality import vector_areas


def vertex_normals(V: np.ndarray, offsets: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(n, 3) float64 unit vertex normals: the sum of the vector areas of the faces around each
    vertex, normalised (a vertex of no face, or whose faces cancel, gets 0).

    V: (n, 3) float64; offsets: (F+1,), corners: (C,) int64 faces."""
    areas = vector_areas(V, offsets, corners)
    face_of = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    acc = np.zeros((len(V), 3))
    for k in range(3):
        acc[:, k] = np.bincount(corners, weights=areas[face_of, k], minlength=len(V))
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def embed(V: np.ndarray, normals: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
          point_face: np.ndarray, weight_offsets: np.ndarray, weights: np.ndarray,
          offset: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(P, 3) float64 positions of embedded points (NaN where point_face is -1).

    point_face: (P,) int64 face or -1; weight_offsets: (P+1,) int64 CSR into weights (W,)
    float64, one weight per corner of the point's face in corner order; offset: (P,) float64
    normal offsets in yarn radii; radius: (P,) float64 yarn radius in scene units."""
    P = len(point_face)
    count = np.diff(weight_offsets)
    owner = np.repeat(np.arange(P), count)
    local = np.arange(len(weights)) - weight_offsets[owner]
    vert = corners[offsets[point_face[owner]] + local]
    base = np.zeros((P, 3))
    nrm = np.zeros((P, 3))
    for k in range(3):
        base[:, k] = np.bincount(owner, weights=weights * V[vert, k], minlength=P)
        nrm[:, k] = np.bincount(owner, weights=weights * normals[vert, k], minlength=P)
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.divide(nrm, length, out=np.zeros_like(nrm), where=length > 0)
    out = base + (offset * radius)[:, None] * nrm
    out[point_face < 0] = np.nan
    return out
