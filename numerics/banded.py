"""Banded Cholesky factorisation, compiled, of symmetric matrices made of independent banded
diagonal blocks (the yarn preconditioner: one block per yarn).

LAPACK's dpbtrf/dpbtrs (scipy.linalg.cholesky_banded, cho_solve_banded) handle a narrow
band (half-width 8) column by column through level-2 BLAS calls of length 8, so their call
overhead dominates: on a sweater's 1.8 million unknowns they took 0.21 s to factor and
0.04 s per solve, on one core. Here the factor is one loop nest per block, blocks in
parallel. The band is kept by rows in "lower" form: ``L[i, 0]`` is the diagonal entry i and
``L[i, d]`` the entry (i, i - d), d = 1 .. half width; the factor overwrites it the same way
(L L^T = the band) except that column 0 then holds the inverses of the factor's diagonal, so
that the triangular solves multiply: their rows depend on each other, and a division's
latency would set their pace.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


def whole(n: int) -> np.ndarray:
    """(2,) the block starts of one block of n rows."""
    return np.array([0, n], np.int64)


def band_from_csr(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                  diagonal: np.ndarray, half_width: int) -> np.ndarray:
    """(n, half_width + 1) the lower band of the symmetric CSR matrix (indptr, indices,
    data) (n, n) with ``diagonal`` (n,) on its diagonal; entries outside the band ignored,
    duplicates summed."""
    n = len(indptr) - 1
    if diagonal.shape != (n,):
        raise ValueError(f"a diagonal of {diagonal.shape} for a matrix of {n} rows")
    L = np.zeros((n, half_width + 1))
    _fill_lower_band(indptr, indices, data, np.ascontiguousarray(diagonal, np.float64), L)
    return L


def factor(L: np.ndarray, starts: np.ndarray) -> bool:
    """Overwrite the lower band L (n, w + 1) with its Cholesky factor (column 0: the inverses
    of the factor's diagonal), block by block
    (starts (B + 1,) int64: the first row of each block, then n; couplings between blocks
    are taken to be zero). False (L then partly overwritten) if a block is not positive
    definite."""
    return bool(_factor_blocks(L, np.ascontiguousarray(starts, np.int64)))


def solve(L: np.ndarray, b: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(n,) x with L L^T x = b (n,), L from factor with the same starts."""
    return _solve_blocks(L, np.ascontiguousarray(b, np.float64),
                         np.ascontiguousarray(starts, np.int64))


@njit(cache=True, parallel=True)
def _fill_lower_band(indptr, indices, data, diagonal, L):
    w = L.shape[1] - 1
    for i in prange(len(indptr) - 1):
        L[i, 0] = diagonal[i]
        for k in range(indptr[i], indptr[i + 1]):
            d = i - indices[k]
            if 0 < d <= w:
                L[i, d] += data[k]


@njit(cache=True)
def _factor_block(L, inv, first, end):
    w = L.shape[1] - 1
    for j in range(first, end):
        top = min(j - first, w)
        for d in range(top, 0, -1):                  # L(j, k), k = j - d increasing
            k = j - d
            s = L[j, d]
            for e in range(d + 1, top + 1):          # sum over m = j - e < k of L(j, m) L(k, m)
                s -= L[j, e] * L[k, e - d]
            L[j, d] = s * inv[k]
        s = L[j, 0]
        for d in range(1, top + 1):
            s -= L[j, d] * L[j, d]
        if not s > 0.0:
            return False
        inv[j] = 1.0 / np.sqrt(s)
        L[j, 0] = inv[j]
    return True


@njit(cache=True, parallel=True)
def _factor_blocks(L, starts):
    inv = np.empty(L.shape[0])
    blocks = len(starts) - 1
    ok = np.ones(blocks, np.bool_)
    for q in prange(blocks):
        ok[q] = _factor_block(L, inv, starts[q], starts[q + 1])
    return ok.all()


@njit(cache=True, parallel=True)
def _solve_blocks(L, b, starts):
    w = L.shape[1] - 1
    y = np.empty(len(b))
    for q in prange(len(starts) - 1):
        first, end = starts[q], starts[q + 1]
        for i in range(first, end):                  # L y = b, the nearest term last
            s = b[i]
            for d in range(min(i - first, w), 0, -1):
                s -= L[i, d] * y[i - d]
            y[i] = s * L[i, 0]
        for i in range(end - 1, first - 1, -1):      # L^T x = y
            s = y[i]
            for d in range(min(end - 1 - i, w), 0, -1):
                s -= L[i + d, d] * y[i + d]
            y[i] = s * L[i, 0]
    return y
