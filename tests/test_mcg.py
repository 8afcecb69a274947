"""The modified conjugate gradient method (numerics.mcg): the reference solves a filtered SPD
system, and the compiled solver, with a product any stage can pass in, gives the same answer
for every filter mode."""

from __future__ import annotations

import numpy as np
from numba import njit

from stitchmesh.numerics.mcg import BORDER, FREE, SURFACE, filtered, filtered_pcg, modified_pcg


def spd_system(n: int, seed: int):
    """(A (3n, 3n) SPD, b (n, 3), two (n, 3) fields of unit vectors, rng)."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((3 * n, 3 * n))
    A = M @ M.T + 3 * n * np.eye(3 * n)
    units = rng.standard_normal((2, n, 3))
    units /= np.linalg.norm(units, axis=2, keepdims=True)
    return A, rng.standard_normal((n, 3)), units[0], units[1], rng


def test_modified_cg_solves_a_filtered_spd_system():
    n = 30
    A, b, normal, _, _ = spd_system(n, 1)

    def filt(v):
        return v - normal * np.einsum("ij,ij->i", normal, v)[:, None]

    def apply(v, out):
        out[:] = (A @ v.ravel()).reshape(n, 3)

    res = modified_pcg(apply, b, filt, np.diag(A).reshape(n, 3), 1e-12, 500)
    assert res.converged
    # the answer solves S A S x = S b within the filtered space
    S = np.zeros((3 * n, 3 * n))
    for i in range(n):
        S[3 * i:3 * i + 3, 3 * i:3 * i + 3] = np.eye(3) - np.outer(normal[i], normal[i])
    r = S @ (A @ res.x.ravel()) - S @ b.ravel()
    assert np.linalg.norm(r) < 1e-9 * np.linalg.norm(b)
    assert np.abs(np.einsum("ij,ij->i", res.x, normal)).max() < 1e-12


@njit(cache=True)
def dense_product(data, v, out):
    """out = A v for a dense (3n, 3n) A: a product defined outside numerics."""
    (A,) = data
    n = v.shape[0]
    for i in range(3 * n):
        s = 0.0
        for j in range(3 * n):
            s += A[i, j] * v[j // 3, j % 3]
        out[i // 3, i % 3] = s


def test_compiled_solver_matches_the_reference_with_a_product_from_outside():
    n = 24
    A, b, normal, tangent, rng = spd_system(n, 4)
    mode = rng.choice(np.array([FREE, SURFACE, BORDER], dtype=np.int8), size=n)
    diag = np.diag(A).reshape(n, 3).copy()
    product = lambda v, out: dense_product((A,), v, out)           # noqa: E731
    x, iterations, rel = filtered_pcg(product, b, diag, mode, normal, tangent, 1e-12, 500)
    ref = modified_pcg(lambda v, out: out.__setitem__(slice(None), (A @ v.ravel()).reshape(n, 3)),
                       b, lambda v: filtered(v, mode, normal, tangent), diag, 1e-12, 500)
    assert ref.converged and rel <= 1e-12 and 0 < iterations <= 500
    assert np.abs(x - ref.x).max() <= 1e-9 * np.abs(ref.x).max()
    surface, border = mode == SURFACE, mode == BORDER
    assert np.abs(np.einsum("ij,ij->i", x[surface], normal[surface])).max() < 1e-12
    along = np.einsum("ij,ij->i", x[border], tangent[border])[:, None] * tangent[border]
    assert np.abs(x[border] - along).max() < 1e-12
    # a zero right-hand side gives zero at once; a capped run says how far it got
    zero, it0, _ = filtered_pcg(product, np.zeros_like(b), diag, mode, normal, tangent, 1e-12, 500)
    assert it0 == 0 and not zero.any()
    _, it1, rel1 = filtered_pcg(product, b, diag, mode, normal, tangent, 1e-12, 2)
    assert it1 == 2 and rel1 > 1e-12
