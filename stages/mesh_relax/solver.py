"""The step's linear system (I + h K) x = h f, matrix-free and compiled: the product of the
clamped Hessians of the springs, struts and shear elements, solved by the shared modified
conjugate gradient method (numerics.mcg.filtered_pcg) with the per-vertex surface filter.

The product splits the elements into a fixed number of chunks (chunk_count: from the element
count alone, never the thread count), each added into its own buffer, and the buffers are added
in chunk order: the product, and so the whole relaxation, is bit for bit the same at every
thread count (docs/DETERMINISM.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from stitchmesh.numerics.mcg import filtered_pcg


@njit(cache=True, inline="always")
def _pairs(v, h, pairs, col_i, col_j, u, a_coef, b_coef, lo, hi, buf):
    """Add h H (v_i - v_j) to i and its opposite to j for two-vertex elements lo..hi, where
    H = a u u^T + b (I - u u^T)."""
    for s in range(lo, hi):
        i, j = pairs[s, col_i], pairs[s, col_j]
        d0 = v[i, 0] - v[j, 0]
        d1 = v[i, 1] - v[j, 1]
        d2 = v[i, 2] - v[j, 2]
        a = h * (a_coef[s] - b_coef[s]) * (u[s, 0] * d0 + u[s, 1] * d1 + u[s, 2] * d2)
        b = h * b_coef[s]
        w0, w1, w2 = a * u[s, 0] + b * d0, a * u[s, 1] + b * d1, a * u[s, 2] + b * d2
        buf[i, 0] += w0
        buf[i, 1] += w1
        buf[i, 2] += w2
        buf[j, 0] -= w0
        buf[j, 1] -= w1
        buf[j, 2] -= w2


@njit(cache=True, parallel=True)
def system_product(data, v, out):
    """out = (I + h K) v; data = (h, springs, su, sa, sb, struts, wu, wa, wb, shear, g,
    k_shear, corners, cg, cc, bufs); chunk th of the bufs.shape[0] chunks adds its share of
    each kind of element into bufs[th], the buffers are then added in chunk order. Shear
    corners have the Hessian (k_shear / 2) g g^T, barrier corners cc[e] G G^T."""
    h, springs, su, sa, sb, struts, wu, wa, wb, shear, g, k_shear, corners, cg, cc, bufs = data
    nt = bufs.shape[0]
    n_s, n_w, n_h, n_c = springs.shape[0], struts.shape[0], shear.shape[0], corners.shape[0]
    c = 0.5 * h * k_shear
    for th in prange(nt):
        buf = bufs[th]
        buf[:] = 0.0
        _pairs(v, h, springs, 0, 1, su, sa, sb, th * n_s // nt, (th + 1) * n_s // nt, buf)
        _pairs(v, h, struts, 0, 2, wu, wa, wb, th * n_w // nt, (th + 1) * n_w // nt, buf)
        for e in range(th * n_h // nt, (th + 1) * n_h // nt):
            i, j, k = shear[e, 0], shear[e, 1], shear[e, 2]
            s = 0.0
            for t in range(3):
                s += g[e, t] * v[i, t] + g[e, 3 + t] * v[j, t] + g[e, 6 + t] * v[k, t]
            s *= c
            for t in range(3):
                buf[i, t] += s * g[e, t]
                buf[j, t] += s * g[e, 3 + t]
                buf[k, t] += s * g[e, 6 + t]
        for e in range(th * n_c // nt, (th + 1) * n_c // nt):
            i, j, k = corners[e, 0], corners[e, 1], corners[e, 2]
            s = 0.0
            for t in range(3):
                s += cg[e, t] * v[i, t] + cg[e, 3 + t] * v[j, t] + cg[e, 6 + t] * v[k, t]
            s *= h * cc[e]
            for t in range(3):
                buf[i, t] += s * cg[e, t]
                buf[j, t] += s * cg[e, 3 + t]
                buf[k, t] += s * cg[e, 6 + t]
    for i in prange(v.shape[0]):
        for t in range(3):
            acc = v[i, t]
            for th in range(nt):
                acc += bufs[th, i, t]
            out[i, t] = acc


CHUNK_ELEMENTS = 2048      # elements per chunk of the product, at least ...
MAX_CHUNKS = 4             # ... and at most this many chunks (threads beyond it idle there)


def chunk_count(elements: int) -> int:
    """How many chunks the product of ``elements`` elements is split into: 1 to MAX_CHUNKS,
    from the element count alone, so the sums are the same whatever the thread count."""
    return max(1, min(MAX_CHUNKS, elements // CHUNK_ELEMENTS))


def system_data(model, h: float) -> tuple:
    """The product's data tuple for a ForceModel at its last evaluated state."""
    corners, cg, cc = model.active_barrier()
    elements = len(model.springs) + len(model.struts) + len(model.shear) + len(corners)
    bufs = np.zeros((chunk_count(elements), model.n, 3))
    return (float(h), model.springs, model.su, model.sa, model.sb, model.struts, model.wu,
            model.wa, model.wb, model.shear, model.g, float(model.k_shear), corners, cg, cc, bufs)


def solve(model, rhs, h, diag, mode, normal, tangent, tolerance, max_iterations):
    """(x, iterations, relative residual) of (I + h K) x = rhs on the filtered space."""
    data = system_data(model, h)
    return filtered_pcg(lambda v, out: system_product(data, v, out), rhs, diag, mode, normal,
                        tangent, tolerance, max_iterations)
