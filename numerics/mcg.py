"""The modified preconditioned conjugate gradient method of Baraff and Witkin (1998), with the
initialisation of Ascher and Boxerman (2003): solves A x = b for x restricted, vertex by vertex,
to a subspace given by a filter S_i (the tangent plane of a surface, a border tangent, or
nothing). A must be symmetric positive definite on the filtered space.

Two implementations of one algorithm:

- :func:`filtered_pcg`, the production solver: fused, multi-threaded kernels (numba) for every
  vector operation (dot products summed over fixed blocks of rows in block order, so the
  result is bit for bit the same at every thread count), a matrix-free product passed in as
  ``product(v, out)`` (out = A v; any stage's system plugs in, typically a compiled kernel),
  and the filter given per vertex by a mode (0 free, 1 surface: the normal component removed,
  2 border: only the tangent kept).
- :func:`modified_pcg`, the plain numpy reference it is tested against, for any callables.

Unknowns are (n, 3) float64 arrays. Both stop when the preconditioned residual falls below
``tolerance`` times its initial value, or after ``max_iterations``, or when A is found not to be
positive definite along a search direction; the relative residual they return says which.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

FREE, SURFACE, BORDER = 0, 1, 2


@dataclass
class CGResult:
    x: np.ndarray
    iterations: int
    relative_residual: float
    converged: bool


@njit(cache=True, parallel=True)
def filter_vectors(v, mode, normal, tangent, out):
    """out = S v per vertex: mode (n,) int8 (FREE, SURFACE, BORDER), normal and tangent (n, 3)
    unit vectors (read only where the mode needs them)."""
    for i in prange(v.shape[0]):
        if mode[i] == SURFACE:
            d = v[i, 0] * normal[i, 0] + v[i, 1] * normal[i, 1] + v[i, 2] * normal[i, 2]
            for t in range(3):
                out[i, t] = v[i, t] - d * normal[i, t]
        elif mode[i] == BORDER:
            d = v[i, 0] * tangent[i, 0] + v[i, 1] * tangent[i, 1] + v[i, 2] * tangent[i, 2]
            for t in range(3):
                out[i, t] = d * tangent[i, t]
        else:
            for t in range(3):
                out[i, t] = v[i, t]


BLOCK = 1024     # rows per partial sum: a dot product's order is fixed whatever the thread count


@njit(cache=True, inline="always")
def _block_count(n):
    return max(1, (n + BLOCK - 1) // BLOCK)


@njit(cache=True)
def _sum_in_order(partial):
    total = 0.0
    for k in range(partial.shape[0]):
        total += partial[k]
    return total


@njit(cache=True, parallel=True)
def _dot(a, b):
    """sum over rows of a_i . b_i: partial sums over fixed blocks of BLOCK rows, added in
    block order (so the result does not depend on the thread count)."""
    n = a.shape[0]
    partial = np.zeros(_block_count(n))
    for k in prange(partial.shape[0]):
        s = 0.0
        for i in range(k * BLOCK, min(n, (k + 1) * BLOCK)):
            s += a[i, 0] * b[i, 0] + a[i, 1] * b[i, 1] + a[i, 2] * b[i, 2]
        partial[k] = s
    return _sum_in_order(partial)


@njit(cache=True, parallel=True)
def _precondition(r, diag, s):
    for i in prange(r.shape[0]):
        for t in range(3):
            s[i, t] = r[i, t] / diag[i, t]


@njit(cache=True, parallel=True)
def _advance(x, r, s, c, q, diag, alpha):
    """x += alpha c, r -= alpha q, s = r / diag; returns r . s (summed as _dot does)."""
    n = x.shape[0]
    partial = np.zeros(_block_count(n))
    for k in prange(partial.shape[0]):
        delta = 0.0
        for i in range(k * BLOCK, min(n, (k + 1) * BLOCK)):
            for t in range(3):
                x[i, t] += alpha * c[i, t]
                r[i, t] -= alpha * q[i, t]
                s[i, t] = r[i, t] / diag[i, t]
                delta += r[i, t] * s[i, t]
        partial[k] = delta
    return _sum_in_order(partial)


@njit(cache=True, parallel=True)
def _new_direction(s, c, beta, mode, normal, tangent):
    """c = S (s + beta c), vertex by vertex in place."""
    for i in prange(s.shape[0]):
        for t in range(3):
            c[i, t] = s[i, t] + beta * c[i, t]
        if mode[i] == SURFACE:
            d = c[i, 0] * normal[i, 0] + c[i, 1] * normal[i, 1] + c[i, 2] * normal[i, 2]
            for t in range(3):
                c[i, t] -= d * normal[i, t]
        elif mode[i] == BORDER:
            d = c[i, 0] * tangent[i, 0] + c[i, 1] * tangent[i, 1] + c[i, 2] * tangent[i, 2]
            for t in range(3):
                c[i, t] = d * tangent[i, t]


def filtered_pcg(product: Callable[[np.ndarray, np.ndarray], None], rhs: np.ndarray,
                 diag: np.ndarray, mode: np.ndarray, normal: np.ndarray, tangent: np.ndarray,
                 tolerance: float, max_iterations: int) -> tuple[np.ndarray, int, float]:
    """(x (n, 3), iterations, relative preconditioned residual) of A x = rhs on the filtered
    space; product(v, out) writes A v into out (a compiled kernel for speed); diag: (n, 3)
    positive diagonal of A (the Jacobi preconditioner).

    The loop is Python and every vector operation a fused, multi-threaded kernel: a step costs
    a few kernel calls besides the product, and any product plugs in (numba caches the
    specialisations of a compiled loop that takes a compiled function as an argument badly:
    a second product made saving its cache fail)."""
    n = rhs.shape[0]
    x = np.zeros((n, 3))
    r = np.empty((n, 3))
    c = np.empty((n, 3))
    q = np.empty((n, 3))
    s = np.empty((n, 3))
    filter_vectors(np.ascontiguousarray(rhs), mode, normal, tangent, r)
    _precondition(r, diag, s)
    filter_vectors(s, mode, normal, tangent, c)
    delta0 = _dot(r, c)
    delta = delta0
    if not delta0 > 0.0:
        return x, 0, 0.0
    it = 0
    while it < max_iterations and delta > tolerance * tolerance * delta0:
        product(c, s)
        filter_vectors(s, mode, normal, tangent, q)
        cq = _dot(c, q)
        if not cq > 0.0:
            break                               # not positive definite along c: stop here
        delta_old = delta
        delta = _advance(x, r, s, c, q, diag, delta / cq)
        _new_direction(s, c, delta / delta_old, mode, normal, tangent)
        it += 1
    return x, it, float(np.sqrt(max(delta, 0.0) / delta0))


def filtered(v: np.ndarray, mode: np.ndarray, normal: np.ndarray, tangent: np.ndarray) -> np.ndarray:
    """S v as a new (n, 3) array."""
    out = np.empty_like(v)
    filter_vectors(np.ascontiguousarray(v), mode, normal, tangent, out)
    return out


def modified_pcg(apply_a: Callable[[np.ndarray, np.ndarray], None], b: np.ndarray,
                 filt: Callable[[np.ndarray], np.ndarray], diagonal: np.ndarray,
                 tolerance: float = 1e-3, max_iterations: int = 200) -> CGResult:
    """The reference: apply_a(v, out) writes A v into out; filt(v) returns S v; diagonal: (n, 3)
    of A, > 0."""
    inv_p = 1.0 / diagonal
    x = np.zeros_like(b)
    q = np.empty_like(b)
    r = filt(b)
    c = filt(inv_p * r)
    delta0 = float(np.sum(filt(b) * inv_p * filt(b)))
    delta = float(np.sum(r * c))
    if delta0 <= 0.0 or not np.isfinite(delta0):
        return CGResult(x, 0, 0.0 if delta0 == 0.0 else np.inf, delta0 == 0.0)
    it = 0
    while it < max_iterations and delta > tolerance * tolerance * delta0:
        apply_a(c, q)
        q = filt(q)
        cq = float(np.sum(c * q))
        if cq <= 0.0 or not np.isfinite(cq):
            break                               # not positive definite along c: stop here
        alpha = delta / cq
        x += alpha * c
        r -= alpha * q
        s = inv_p * r
        delta_old, delta = delta, float(np.sum(r * s))
        c = filt(s + (delta / delta_old) * c)
        it += 1
    rel = float(np.sqrt(max(delta, 0.0) / delta0))
    return CGResult(x, it, rel, rel <= tolerance)
