"""numerics.banded: the compiled banded Cholesky against dense linear algebra."""

import numpy as np
import scipy.linalg as sla
from hypothesis import given, settings, strategies as st

from stitchmesh.numerics import banded


def random_band(n: int, width: int, starts: np.ndarray, seed: int) -> np.ndarray:
    """(n, n) a symmetric positive definite matrix of half-bandwidth ``width`` made of
    independent diagonal blocks (``starts``)."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    M = M + M.T
    i, j = np.indices((n, n))
    block = np.searchsorted(starts, np.arange(n), side="right")
    M[(np.abs(i - j) > width) | (block[i] != block[j])] = 0.0
    M[np.diag_indices(n)] = np.abs(M).sum(axis=1) + 0.5       # diagonally dominant
    return M


def lower_form(M: np.ndarray, width: int) -> np.ndarray:
    L = np.zeros((len(M), width + 1))
    for d in range(width + 1):
        L[d:, d] = np.diagonal(M, -d)
    return L


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 60), width=st.integers(0, 9), cuts=st.lists(st.integers(1, 59),
                                                                     max_size=4),
       seed=st.integers(0, 2 ** 16))
def test_factor_and_solve_invert_block_banded_matrices(n, width, cuts, seed):
    starts = np.unique(np.r_[0, [c for c in cuts if c < n], n]).astype(np.int64)
    M = random_band(n, width, starts, seed)
    L = lower_form(M, width)
    assert banded.factor(L, starts)
    b = np.random.default_rng(seed + 1).normal(size=n)
    x = banded.solve(L, b, starts)
    assert np.allclose(M @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())
    # the factor is the dense Cholesky factor's band, its diagonal kept inverted
    C = lower_form(sla.cholesky(M, lower=True), width)
    assert np.allclose(L[:, 1:], C[:, 1:], rtol=0, atol=1e-12 * np.abs(C).max())
    assert np.allclose(L[:, 0], 1.0 / C[:, 0], rtol=1e-12, atol=0)


def test_the_factor_of_one_block_equals_lapacks():
    n, width = 300, 8
    M = random_band(n, width, banded.whole(n), 7)
    L = lower_form(M, width)
    assert banded.factor(L, banded.whole(n))
    upper = np.zeros((width + 1, n))
    for d in range(width + 1):
        upper[width - d, d:] = np.diagonal(M, d)
    U = sla.cholesky_banded(upper, lower=False)
    b = np.arange(n, dtype=float)
    assert np.allclose(banded.solve(L, b, banded.whole(n)), sla.cho_solve_banded((U, False), b),
                       rtol=1e-12, atol=1e-12)


def test_a_band_that_is_not_positive_definite_is_refused():
    M = random_band(40, 3, banded.whole(40), 3)
    M[25, 25] = -1.0
    assert not banded.factor(lower_form(M, 3), banded.whole(40))
    assert not banded.factor(lower_form(-M, 3), np.array([0, 20, 40]))


def test_band_from_csr_keeps_the_band_sums_duplicates_and_takes_the_diagonal():
    M = random_band(30, 5, banded.whole(30), 11)
    rows, cols = np.nonzero(M)
    vals = M[rows, cols]
    # every entry written as two halves (duplicate CSR entries), and one outside the band
    r = np.r_[rows, rows, 29]
    c = np.r_[cols, cols, 0]
    v = np.r_[vals / 2, vals / 2, 9.0]
    order = np.argsort(r, kind="stable")
    indptr = np.searchsorted(r[order], np.arange(31))
    diagonal = np.full(30, 100.0)
    L = banded.band_from_csr(indptr, c[order].astype(np.int32), v[order], diagonal, 5)
    want = lower_form(M, 5)
    want[:, 0] = 100.0
    assert np.allclose(L, want, rtol=0, atol=1e-14)
