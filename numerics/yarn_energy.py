"""Energies of the yarn model of yarn-relax (paper 6.3; Kaldor et al. 2008), on the control
points of the yarn curves. Lengths are in yarn radii (positions divided by the radius), so one
set of stiffnesses works at any scale; energies are then dimensionless.

X: (P, 3) float64 control points. Yarn topology is described by:
- segments: (S, 2) int64 consecutive points of one yarn (closed yarns wrap), rest: (S,) rest
  lengths;
- triples: (B, 3) int64 points i-1, i, i+1 of one yarn, bend_rest: (B,) the mean rest length
  of their two segments;
- mass: (P,) the rest length each point carries (half its two segments).

Terms (each with value, gradient (P, 3) and a sparse Hessian (3P, 3P)):
- stretch: k_s / 2 (|e| - L)^2 / L per segment: stiff springs to a rest length per yarn loop;
- bend: k_b / 2 |x_{i-1} - 2 x_i + x_{i+1}|^2 / L^3 per triple: isotropic, straight at rest
  (a discrete squared curvature times length);
(Yarn-yarn contact, along the curves, is numerics.yarn_contact.)

Hessians come exact (``psd=False``, for tests) or projected to positive semi-definite blocks
(``psd=True``: the solver's matrix), by dropping the negative part of each term's Hessian in
its own direction (compressed springs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit

DIAMETER = 2.0          # in yarn radii


@dataclass(frozen=True)
class YarnTopology:
    """segments (S, 2), rest (S,); triples (B, 3), bend_rest (B,); mass (P,); yarn (P,) the yarn
    of each point; arc (P,) rest arc length along its yarn; yarn_length (Y,); closed (Y,)."""

    segments: np.ndarray
    rest: np.ndarray
    triples: np.ndarray
    bend_rest: np.ndarray
    mass: np.ndarray
    yarn: np.ndarray
    arc: np.ndarray
    yarn_length: np.ndarray
    closed: np.ndarray


def topology(yarn_offsets: np.ndarray, closed: np.ndarray, rest_points: np.ndarray,
             rest_scale: np.ndarray | float = 1.0) -> YarnTopology:
    """The springs of yarns whose rest shape is ``rest_points`` (P, 3) in radii (rest lengths
    are those segment lengths times ``rest_scale``, a scalar or one value per segment)."""
    P = len(rest_points)
    off = np.asarray(yarn_offsets, np.int64)
    closed = np.asarray(closed, bool)
    n = np.diff(off)
    yarn = np.repeat(np.arange(len(n)), n)
    local = np.arange(P) - off[yarn]
    nxt = np.where(local + 1 < n[yarn], np.arange(P) + 1, off[yarn])   # next point, wrapping
    prv = np.where(local > 0, np.arange(P) - 1, off[yarn] + n[yarn] - 1)
    has_next = closed[yarn] | (local + 1 < n[yarn])
    has_both = closed[yarn] | ((local > 0) & (local + 1 < n[yarn]))
    # segment of point p: p -> next(p), numbered as the points that start one
    starts = np.flatnonzero(has_next)
    segments = np.stack([starts, nxt[starts]], axis=1)
    seg_index = np.full(P, -1, np.int64)
    seg_index[starts] = np.arange(len(starts))
    length = np.linalg.norm(rest_points[segments[:, 1]] - rest_points[segments[:, 0]], axis=1)
    rest = np.maximum(length * rest_scale, 1e-6)
    mass = np.zeros(P)
    np.add.at(mass, segments[:, 0], 0.5 * rest)
    np.add.at(mass, segments[:, 1], 0.5 * rest)
    mid = np.flatnonzero(has_both)
    triples = np.stack([prv[mid], mid, nxt[mid]], axis=1)
    bend_rest = 0.5 * (rest[seg_index[prv[mid]]] + rest[seg_index[mid]])
    # rest arc length along each yarn (to keep a point's own neighbours out of contact)
    step = np.zeros(P)
    step[nxt[starts][local[nxt[starts]] > 0]] = rest[local[nxt[starts]] > 0]
    arc = np.cumsum(step)
    arc -= np.repeat(arc[off[:-1]] if len(off) > 1 else np.zeros(0), n)
    ylen = np.bincount(yarn[starts], weights=rest, minlength=len(n))
    return YarnTopology(segments, rest, triples, bend_rest, mass, yarn, arc, ylen, closed)


def scatter_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, 3): row index[k] += values[k] (bincount per column: several times faster than
    np.add.at)."""
    return np.stack([np.bincount(index, weights=values[:, c], minlength=n) for c in range(3)],
                    axis=1)


def _blocks_to_sparse(rows: np.ndarray, cols: np.ndarray, blocks: np.ndarray, P: int):
    """Sum 3x3 blocks (n, 3, 3) at point pairs (rows, cols) into a (3P, 3P) CSR matrix."""
    r = (3 * rows[:, None, None] + np.arange(3)[None, :, None]).repeat(3, axis=2)
    c = (3 * cols[:, None, None] + np.arange(3)[None, None, :]).repeat(3, axis=1)
    return sp.csr_matrix((blocks.ravel(), (r.ravel(), c.ravel())), shape=(3 * P, 3 * P))


def _pair_hessian(a: np.ndarray, b: np.ndarray, block: np.ndarray, P: int):
    """The Hessian of a term of x_b - x_a with Hessian ``block`` (n, 3, 3) in that difference."""
    rows = np.concatenate([a, b, a, b])
    cols = np.concatenate([a, b, b, a])
    return _blocks_to_sparse(rows, cols, np.concatenate([block, block, -block, -block]), P)


def stretch(X: np.ndarray, topo: YarnTopology, k: float, psd: bool = True,
            hessian: bool = True):
    """(energy, gradient (P, 3), Hessian, or None with hessian=False) of the length springs."""
    a, b = topo.segments[:, 0], topo.segments[:, 1]
    e = X[b] - X[a]
    length = np.linalg.norm(e, axis=1)
    L = topo.rest
    u = e / np.maximum(length, 1e-300)[:, None]
    energy = 0.5 * k * float(np.sum((length - L) ** 2 / L))
    f = (k * (length - L) / L)[:, None] * u
    grad = scatter_rows(np.concatenate([b, a]), np.concatenate([f, -f]), len(X))
    if not hessian:
        return energy, grad, None
    uu = u[:, :, None] * u[:, None, :]
    tangential = (length - L) / np.maximum(length, 1e-300)
    if psd:
        tangential = np.maximum(tangential, 0.0)     # a compressed spring: no negative stiffness
    block = (k / L)[:, None, None] * (uu + tangential[:, None, None] * (np.eye(3) - uu))
    return energy, grad, _pair_hessian(a, b, block, len(X))


def bend(X: np.ndarray, topo: YarnTopology, k: float, psd: bool = True, hessian: bool = True):
    """(energy, gradient, Hessian or None) of the bending term (quadratic: its Hessian is
    constant)."""
    del psd
    t = topo.triples
    if not len(t):
        return 0.0, np.zeros_like(X), sp.csr_matrix((3 * len(X), 3 * len(X)))
    w = k / topo.bend_rest ** 3
    d = X[t[:, 0]] - 2 * X[t[:, 1]] + X[t[:, 2]]
    energy = 0.5 * float(np.sum(w * np.einsum("ij,ij->i", d, d)))
    wd = w[:, None] * d
    grad = scatter_rows(t.T.ravel(), np.concatenate([wd, -2.0 * wd, wd]), len(X))
    if not hessian:
        return energy, grad, None
    coef = np.array([1.0, -2.0, 1.0])
    rows = np.repeat(t, 3, axis=1).ravel()
    cols = np.tile(t, (1, 3)).ravel()
    scale = (w[:, None] * np.outer(coef, coef).ravel()[None, :]).ravel()
    blocks = scale[:, None, None] * np.eye(3)[None]
    return energy, grad, _blocks_to_sparse(rows, cols, blocks, len(X))


@njit(cache=True)
def _assemble_along(out, csr_pos, bend_scalar, spring_slot, a, b, X, rest, k, diag_slot, d):
    """Fill the CSR data ``out`` (9 blocks entries, in CSR order through csr_pos: block slot
    j's entry (r, c) lives at out[csr_pos[9 j + 3 r + c]]) with bending (a scalar times the
    identity per block), the springs' PSD Hessian blocks (+ at aa and bb, - at ab and ba;
    spring_slot (4 ns,) in that order) and the diagonal d (P, 3)."""
    out[:] = 0.0
    for j in range(len(bend_scalar)):
        v = bend_scalar[j]
        if v != 0.0:
            for r in range(3):
                out[csr_pos[9 * j + 4 * r]] += v
    ns = len(a)
    block = np.empty((3, 3))
    for e in range(ns):
        ex = X[b[e], 0] - X[a[e], 0]
        ey = X[b[e], 1] - X[a[e], 1]
        ez = X[b[e], 2] - X[a[e], 2]
        length = np.sqrt(ex * ex + ey * ey + ez * ez)
        inv = 1.0 / max(length, 1e-300)
        u0, u1, u2 = ex * inv, ey * inv, ez * inv
        tangential = max((length - rest[e]) * inv, 0.0)
        scale = k / rest[e]
        u = (u0, u1, u2)
        for r in range(3):
            for c in range(3):
                uu = u[r] * u[c]
                block[r, c] = scale * (uu + tangential * ((1.0 if r == c else 0.0) - uu))
        for q in range(4):
            base = 9 * spring_slot[q * ns + e]
            sign = 1.0 if q < 2 else -1.0
            for r in range(3):
                for c in range(3):
                    out[csr_pos[base + 3 * r + c]] += sign * block[r, c]
    for p in range(len(diag_slot)):
        base = 9 * diag_slot[p]
        for r in range(3):
            out[csr_pos[base + 4 * r]] += d[p, r]


@njit(cache=True)
def _assemble_lower_band(L, triples, bend_weight, a, b, X, rest, k):
    """Add bending (w (1, -2, 1)^T (1, -2, 1) times the identity per triple) and the
    springs' PSD Hessian blocks to the lower band L (3P, w + 1) (banded's form)."""
    w = L.shape[1] - 1
    coef = (1.0, -2.0, 1.0)
    for t in range(len(triples)):
        for p in range(3):
            for q in range(3):
                R, C = triples[t, p], triples[t, q]
                if R < C or 3 * (R - C) > w:
                    continue
                v = bend_weight[t] * coef[p] * coef[q]
                for r in range(3):
                    L[3 * R + r, 3 * (R - C)] += v
    block = np.empty((3, 3))
    for e in range(len(a)):
        ex = X[b[e], 0] - X[a[e], 0]
        ey = X[b[e], 1] - X[a[e], 1]
        ez = X[b[e], 2] - X[a[e], 2]
        length = np.sqrt(ex * ex + ey * ey + ez * ez)
        inv = 1.0 / max(length, 1e-300)
        u = (ex * inv, ey * inv, ez * inv)
        tangential = max((length - rest[e]) * inv, 0.0)
        scale = k / rest[e]
        for r in range(3):
            for c in range(3):
                uu = u[r] * u[c]
                block[r, c] = scale * (uu + tangential * ((1.0 if r == c else 0.0) - uu))
        for point in (a[e], b[e]):                     # + at aa and bb
            for r in range(3):
                for c in range(r + 1):
                    L[3 * point + r, r - c] += block[r, c]
        R, C = max(a[e], b[e]), min(a[e], b[e])        # - at ab (and ba, its mirror)
        for r in range(3):
            for c in range(3):
                d = 3 * (R - C) + r - c
                if 0 < d <= w:
                    L[3 * R + r, d] -= block[r, c]


class AlongYarnHessian:
    """The solver's matrix of the along-yarn terms, assembled fast every step: the stretch
    springs' PSD Hessian (changes with X), the bending Hessian (constant, computed once) and
    a diagonal (mass and damping), in one block-sparse (3 x 3 blocks, BSR) pattern fixed by
    the topology: points two apart along a yarn at most. A step only scatters the springs'
    blocks into known slots."""

    def __init__(self, topo: YarnTopology, k_bend: float):
        P = len(topo.mass)
        self.P = P
        self.topo = topo
        a, b = topo.segments[:, 0], topo.segments[:, 1]
        t = topo.triples
        spring_rows = np.concatenate([a, b, a, b])
        spring_cols = np.concatenate([a, b, b, a])
        bend_rows = np.repeat(t, 3, axis=1).ravel()
        bend_cols = np.tile(t, (1, 3)).ravel()
        diag = np.arange(P)
        rows = np.concatenate([spring_rows, bend_rows, diag])
        cols = np.concatenate([spring_cols, bend_cols, diag])
        keys = rows.astype(np.int64) * P + cols
        unique, slot = np.unique(keys, return_inverse=True)
        self.indices = (unique % P).astype(np.int32)
        self.indptr = np.searchsorted(unique // P, np.arange(P + 1)).astype(np.int32)
        self.blocks = len(unique)
        ns, nb = len(spring_rows), len(bend_rows)
        self.spring_slot = slot[:ns]
        self.diag_slot = slot[ns + nb:]
        coef = np.array([1.0, -2.0, 1.0])
        w = k_bend / topo.bend_rest ** 3 if len(t) else np.zeros(0)
        bend_scalar = (w[:, None] * np.outer(coef, coef).ravel()[None, :]).ravel()
        self.bend_scalar = np.bincount(slot[ns:ns + nb], weights=bend_scalar,
                                       minlength=self.blocks)
        self.bend_weight = np.ascontiguousarray(w, np.float64)
        # along-yarn terms couple no two yarns: the band splits into one block per yarn
        change = np.flatnonzero(np.diff(topo.yarn)) + 1
        self.dof_starts = 3 * np.concatenate([[0], change, [P]]).astype(np.int64)
        # the scalar CSR of the blocks, and where each block entry goes in its data
        bptr = self.indptr.astype(np.int64)
        count = np.diff(bptr)
        block_row = np.repeat(np.arange(P), count)
        k = np.arange(self.blocks)
        r = np.arange(3)[None, :, None]
        c = np.arange(3)[None, None, :]
        pos = (9 * bptr[block_row][:, None, None] + 3 * r * count[block_row][:, None, None]
               + 3 * (k - bptr[block_row])[:, None, None] + c)
        self.perm = np.empty(9 * self.blocks, np.int64)
        self.perm[pos.ravel()] = np.arange(9 * self.blocks)
        csr_indices = np.empty(9 * self.blocks, np.int32)
        csr_indices[pos.ravel()] = np.broadcast_to(3 * self.indices.astype(np.int64)[:, None, None]
                                                   + c, pos.shape).ravel()
        self.csr_indices = csr_indices
        self.csr_indptr = np.empty(3 * P + 1, np.int64)
        self.csr_indptr[:-1] = (9 * bptr[:-1, None] + 3 * np.arange(3)[None, :] * count[:, None]).ravel()
        self.csr_indptr[-1] = 9 * self.blocks
        self.csr_pos = np.empty(9 * self.blocks, np.int64)      # block entry -> CSR place
        self.csr_pos[self.perm] = np.arange(9 * self.blocks)

    def lower_band(self, X: np.ndarray, k_stretch: float, diagonal: np.ndarray,
                   half_width: int) -> np.ndarray:
        """(3P, half_width + 1) the band of ``matrix(X, k_stretch, diagonal)`` in
        numerics.banded's lower form (column 0 the whole diagonal, column d the entries
        (i, i - d)), assembled straight from X with no sparse matrix: what the yarn
        preconditioner factors. Couplings farther than half_width apart (a closed yarn's
        wrap-around) are left out."""
        topo = self.topo
        L = np.zeros((3 * self.P, half_width + 1))
        L[:, 0] = diagonal
        _assemble_lower_band(L, np.ascontiguousarray(topo.triples, np.int64), self.bend_weight,
                             np.ascontiguousarray(topo.segments[:, 0], np.int64),
                             np.ascontiguousarray(topo.segments[:, 1], np.int64),
                             np.ascontiguousarray(X, np.float64), topo.rest, float(k_stretch))
        return L

    def matrix(self, X: np.ndarray, k_stretch: float, diagonal: np.ndarray) -> sp.csr_matrix:
        """(3P, 3P) CSR: the springs' PSD Hessian at X (P, 3) + bending + diag(diagonal)
        (assembled as blocks, then gathered into the fixed scalar CSR: scipy's CSR product
        is the faster)."""
        topo = self.topo
        data = np.empty(9 * self.blocks)
        _assemble_along(data, self.csr_pos, self.bend_scalar, self.spring_slot,
                        np.ascontiguousarray(topo.segments[:, 0], np.int64),
                        np.ascontiguousarray(topo.segments[:, 1], np.int64),
                        np.ascontiguousarray(X, np.float64), topo.rest, float(k_stretch),
                        self.diag_slot, np.ascontiguousarray(diagonal, np.float64).reshape(self.P, 3))
        return sp.csr_matrix((data, self.csr_indices, self.csr_indptr),
                             shape=(3 * self.P, 3 * self.P))


def stretch_energy(X: np.ndarray, topo: YarnTopology, k: float) -> float:
    """The springs' energy alone (line search trials)."""
    length = np.linalg.norm(X[topo.segments[:, 1]] - X[topo.segments[:, 0]], axis=1)
    return 0.5 * k * float(np.sum((length - topo.rest) ** 2 / topo.rest))


def bend_energy(X: np.ndarray, topo: YarnTopology, k: float) -> float:
    """The bending energy alone (line search trials)."""
    t = topo.triples
    if not len(t):
        return 0.0
    d = X[t[:, 0]] - 2 * X[t[:, 1]] + X[t[:, 2]]
    return 0.5 * float(np.sum(k / topo.bend_rest ** 3 * np.einsum("ij,ij->i", d, d)))


def stretch_line(X: np.ndarray, dX: np.ndarray, topo: YarnTopology, k: float):
    """f -> the springs' energy at X + f dX (X, dX: (P, 3)); the gathers are done once, so a
    line search trial costs only the arithmetic."""
    a, b = topo.segments[:, 0], topo.segments[:, 1]
    e0, de = X[b] - X[a], dX[b] - dX[a]
    rest = topo.rest

    def at(f: float) -> float:
        length = np.linalg.norm(e0 + f * de, axis=1)
        return 0.5 * k * float(np.sum((length - rest) ** 2 / rest))

    return at


def bend_line(X: np.ndarray, dX: np.ndarray, topo: YarnTopology, k: float):
    """f -> the bending energy at X + f dX: a quadratic in f, its three coefficients made
    once."""
    t = topo.triples
    if not len(t):
        return lambda f: 0.0
    d0 = X[t[:, 0]] - 2 * X[t[:, 1]] + X[t[:, 2]]
    dd = dX[t[:, 0]] - 2 * dX[t[:, 1]] + dX[t[:, 2]]
    w = k / topo.bend_rest ** 3
    c0 = 0.5 * float(np.sum(w * np.einsum("ij,ij->i", d0, d0)))
    c1 = float(np.sum(w * np.einsum("ij,ij->i", d0, dd)))
    c2 = 0.5 * float(np.sum(w * np.einsum("ij,ij->i", dd, dd)))
    return lambda f: c0 + f * (c1 + f * c2)


@njit(cache=True)
def _along_energy_gradient(X, seg_a, seg_b, rest, k_stretch, t0, t1, t2, bend_w, grad,
                           want_grad):
    """The springs' and bending energies at X (P, 3); adds their gradient into grad (P, 3)
    when want_grad. One pass over segments and one over triples (compiled: the numpy terms
    gather and scatter each array several times)."""
    e_stretch = 0.0
    for s in range(len(seg_a)):
        a, b = seg_a[s], seg_b[s]
        ex = X[b, 0] - X[a, 0]
        ey = X[b, 1] - X[a, 1]
        ez = X[b, 2] - X[a, 2]
        length = np.sqrt(ex * ex + ey * ey + ez * ez)
        stretch = length - rest[s]
        e_stretch += stretch * stretch / rest[s]
        if want_grad:
            c = k_stretch * stretch / (rest[s] * max(length, 1e-300))
            grad[b, 0] += c * ex
            grad[b, 1] += c * ey
            grad[b, 2] += c * ez
            grad[a, 0] -= c * ex
            grad[a, 1] -= c * ey
            grad[a, 2] -= c * ez
    e_bend = 0.0
    for j in range(len(t0)):
        p, q, r = t0[j], t1[j], t2[j]
        w = bend_w[j]
        for c in range(3):
            d = X[p, c] - 2.0 * X[q, c] + X[r, c]
            e_bend += w * d * d
            if want_grad:
                grad[p, c] += w * d
                grad[q, c] -= 2.0 * w * d
                grad[r, c] += w * d
    return 0.5 * k_stretch * e_stretch, 0.5 * e_bend


def along_energy(X: np.ndarray, topo: YarnTopology, k_stretch: float, k_bend: float,
                 gradient: bool = True):
    """(stretch energy, bend energy, gradient (P, 3) of both or None): ``stretch`` and
    ``bend`` without their Hessians, in one compiled pass."""
    t = topo.triples if len(topo.triples) else np.zeros((0, 3), np.int64)
    w = k_bend / topo.bend_rest ** 3 if len(topo.triples) else np.zeros(0)
    grad = np.zeros((len(X), 3))
    e_s, e_b = _along_energy_gradient(
        np.ascontiguousarray(X, np.float64), np.ascontiguousarray(topo.segments[:, 0], np.int64),
        np.ascontiguousarray(topo.segments[:, 1], np.int64), topo.rest, float(k_stretch),
        np.ascontiguousarray(t[:, 0], np.int64), np.ascontiguousarray(t[:, 1], np.int64),
        np.ascontiguousarray(t[:, 2], np.int64), np.ascontiguousarray(w, np.float64), grad,
        bool(gradient))
    return e_s, e_b, (grad if gradient else None)
