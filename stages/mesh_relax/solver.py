"""The step's linear solve, compiled: the modified conjugate gradient method of Baraff and
Witkin (numerics/mcg.py is the plain reference implementation it is tested against), fused with
the matrix-free product (I + h K) v and the per-vertex filter, and run on all cores.

Filter modes per vertex: 0 free (unconstrained), 1 on the surface (the normal component is
removed), 2 on the border (only the border tangent is kept).
"""

from __future__ import annotations

import numpy as np
from numba import get_num_threads, njit, prange


@njit(cache=True, parallel=True)
def _filter(v, mode, normal, tangent, out):
    for i in prange(v.shape[0]):
        if mode[i] == 1:
            d = v[i, 0] * normal[i, 0] + v[i, 1] * normal[i, 1] + v[i, 2] * normal[i, 2]
            for t in range(3):
                out[i, t] = v[i, t] - d * normal[i, t]
        elif mode[i] == 2:
            d = v[i, 0] * tangent[i, 0] + v[i, 1] * tangent[i, 1] + v[i, 2] * tangent[i, 2]
            for t in range(3):
                out[i, t] = d * tangent[i, t]
        else:
            for t in range(3):
                out[i, t] = v[i, t]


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
def _product(v, h, springs, su, sa, sb, struts, wu, wa, wb, shear, g, k_shear, bufs, out):
    """out = (I + h K) v; each thread adds its share of the elements into its own buffer."""
    nt = bufs.shape[0]
    n_s, n_w, n_h = springs.shape[0], struts.shape[0], shear.shape[0]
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
    for i in prange(v.shape[0]):
        for t in range(3):
            acc = v[i, t]
            for th in range(nt):
                acc += bufs[th, i, t]
            out[i, t] = acc


@njit(cache=True, parallel=True)
def _dot(a, b):
    s = 0.0
    for i in prange(a.shape[0]):
        s += a[i, 0] * b[i, 0] + a[i, 1] * b[i, 1] + a[i, 2] * b[i, 2]
    return s


@njit(cache=True, parallel=True)
def pcg(rhs, h, springs, su, sa, sb, struts, wu, wa, wb, shear, g, k_shear, diag, mode, normal,
        tangent, tolerance, max_iterations, bufs):
    """(x, iterations, relative preconditioned residual) of (I + h K) x = rhs on the filtered
    space (Baraff and Witkin 1998, Ascher and Boxerman's initialisation x = 0)."""
    n = rhs.shape[0]
    x = np.zeros((n, 3))
    r = np.empty((n, 3))
    c = np.empty((n, 3))
    q = np.empty((n, 3))
    s = np.empty((n, 3))
    _filter(rhs, mode, normal, tangent, r)
    for i in range(n):
        for t in range(3):
            s[i, t] = r[i, t] / diag[i, t]
    _filter(s, mode, normal, tangent, c)
    delta0 = _dot(r, c)
    delta = delta0
    if not delta0 > 0.0:
        return x, 0, 0.0
    it = 0
    while it < max_iterations and delta > tolerance * tolerance * delta0:
        _product(c, h, springs, su, sa, sb, struts, wu, wa, wb, shear, g, k_shear, bufs, s)
        _filter(s, mode, normal, tangent, q)
        cq = _dot(c, q)
        if not cq > 0.0:
            break
        alpha = delta / cq
        for i in prange(n):
            for t in range(3):
                x[i, t] += alpha * c[i, t]
                r[i, t] -= alpha * q[i, t]
                s[i, t] = r[i, t] / diag[i, t]
        delta_old = delta
        delta = _dot(r, s)
        beta = delta / delta_old
        for i in prange(n):
            for t in range(3):
                s[i, t] += beta * c[i, t]
        _filter(s, mode, normal, tangent, c)
        it += 1
    return x, it, np.sqrt(max(delta, 0.0) / delta0)


def solve(model, rhs, h, diag, mode, normal, tangent, tolerance, max_iterations):
    bufs = np.zeros((max(1, get_num_threads()), model.n, 3))
    return pcg(rhs, h, model.springs, model.su, model.sa, model.sb, model.struts, model.wu,
               model.wa, model.wb, model.shear, model.g, model.k_shear, diag, mode, normal,
               tangent, tolerance, max_iterations, bufs)
