"""Yarn loops of a yarn model (point_loop, point_face) as stitches: the face each loop belongs
to and where its centre is. Shared by yarn-relax (its patches), stitchmesh.fabric and
stitchmesh.garment_fit."""

from __future__ import annotations

import numpy as np


def loop_faces(point_loop: np.ndarray, point_face: np.ndarray) -> np.ndarray:
    """(L,) int64 the face holding most points of each yarn loop (-1 for a loop without
    faces); point_loop, point_face (P,) int."""
    ok = point_face >= 0
    n_loops = int(point_loop.max()) + 1 if len(point_loop) else 0
    out = np.full(n_loops, -1, np.int64)
    pairs, counts = np.unique(np.stack([point_loop[ok], point_face[ok]], axis=1), axis=0,
                              return_counts=True)
    order = np.lexsort((-counts, pairs[:, 0]))         # per loop, the most points first
    pairs = pairs[order]
    first = np.r_[True, pairs[1:, 0] != pairs[:-1, 0]]
    out[pairs[first, 0]] = pairs[first, 1]
    return out


def loop_centroids(X: np.ndarray, point_loop: np.ndarray,
                   point_face: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(faces (L,) of loop_faces, centroids (L, 3), has (L,) bool): each loop's centroid is the
    mean of its points in a face (X (P, 3), any unit; points outside every face, such as end
    tangents, left out); ``has`` marks the loops with a face and such points."""
    real = point_face >= 0
    faces = loop_faces(point_loop, point_face)
    L = len(faces)
    count = np.bincount(point_loop[real], minlength=L).astype(np.float64)
    centroids = np.stack([np.bincount(point_loop[real], X[real, k], minlength=L)
                          for k in range(3)], axis=1) / np.maximum(count, 1)[:, None]
    return faces, centroids, (faces >= 0) & (count > 0)
