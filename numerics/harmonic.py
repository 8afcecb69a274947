"""Harmonic interpolation on a triangle mesh: the function that takes given values at some
vertices and is harmonic (cotangent Laplacian zero) at the rest, with scipy's sparse LU.
Free borders get the natural (zero normal derivative) condition. Units are the values'.
The factorisation answers signals while it runs (heat_geodesic.sparse_solve)."""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics.heat_geodesic import cotan_laplacian, sparse_solve


def harmonic_fill(V: np.ndarray, T: np.ndarray, fixed: np.ndarray, values: np.ndarray
                  ) -> np.ndarray:
    """(n,) the harmonic function over the triangles T (m, 3) of V (n, 3) equal to ``values``
    (k,) at the ``fixed`` (k,) vertex ids (a vertex given twice takes its last value).
    Vertices on pieces with no fixed vertex, and on no triangle, get 0."""
    n = len(V)
    out = np.zeros(n)
    out[fixed] = values
    is_fixed = np.zeros(n, bool)
    is_fixed[fixed] = True
    used = np.zeros(n, bool)
    used[T.ravel()] = True
    L = cotan_laplacian(V, T).tocsr()
    reached = _reached_from(L, is_fixed)
    free = np.flatnonzero(used & reached & ~is_fixed)
    if not len(free):
        return out
    A = -L[free][:, free]
    rhs = L[free][:, np.flatnonzero(is_fixed)] @ out[is_fixed]
    out[free] = sparse_solve(A, np.asarray(rhs).ravel())
    return out


def _reached_from(L, start: np.ndarray) -> np.ndarray:
    from scipy.sparse.csgraph import connected_components

    _, label = connected_components(L, directed=False)
    return np.isin(label, np.unique(label[start]))
