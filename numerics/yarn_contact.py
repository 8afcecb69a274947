"""Yarn-yarn contact along the Catmull-Rom curves (Kaldor et al. 2008), not only at their
control points. Lengths in yarn radii.

The contact energy of two yarn curves is the double integral over their arc lengths of
k_c f(d), f(d) = 1/d^2 + d^2 - 2 for d < 1 (d = distance / yarn diameter), zero beyond. It is
evaluated by the midpoint rule: a curve segment of rest length L carries n = ceil(L / spacing)
samples at t = (j + 1/2) / n, each a fixed combination of the segment's four control points
(the Catmull-Rom basis) and each carrying L / n of rest length. Pairs of
samples closer than a diameter are found with a spatial grid (never all pairs); samples of one yarn
closer than ``exclusion`` radii of rest length along it do not touch.

Because every sample is linear in the control points, a pair's difference is r = G x with G a
sparse row of 8 weights, so the gradient is G^T g and the Hessian G^T B G: it is applied
matrix-free (``ContactHessian``), with its exact diagonal for the preconditioner.

Control points of the yarn-gen models lie about 3 radii apart (up to 10 at the turns of flat
pieces), wider than a yarn diameter, so contact at the control points alone, or a fixed count
per segment, lets crossings sink into each other between the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit, prange
from stitchmesh.numerics.spatial_grid import pairs_within
from stitchmesh.numerics.yarn_energy import DIAMETER, YarnTopology

MAX_SAMPLES_PER_SEGMENT = 16
PAIR_CHUNKS = 64      # fixed chunks: a pair sum does not depend on the thread count


@njit(cache=True)
def _chunk_count(n):
    """How many fixed chunks a parallel pass over n items uses (at least 4096 items each)."""
    return max(1, min(PAIR_CHUNKS, n // 4096))


def catmull_rom_basis(t: np.ndarray) -> np.ndarray:
    """(n, 4) weights of P[i-1], P[i], P[i+1], P[i+2] at parameters t (n,) of segment i."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    return 0.5 * np.hstack([-t + 2 * t ** 2 - t ** 3, 2 - 5 * t ** 2 + 3 * t ** 3,
                            t + 4 * t ** 2 - 3 * t ** 3, -t ** 2 + t ** 3])


@dataclass(frozen=True)
class CurveSamples:
    """Q samples of the C curve segments.

    segment_controls: (C, 4) int64 control points of each curve segment (P[i-1] .. P[i+2]);
    segment_rest: (C,) rest length of each segment's chord; segment: (Q,) the segment of each
    sample; basis: (Q, 4) its Catmull-Rom weights; weight: (Q,) the rest length it carries;
    yarn: (Q,); arc: (Q,) rest arc length along its yarn; matrix: (Q, P) CSR, samples = matrix @ X;
    spacing: the largest rest length between samples (radii), unless a segment hit the cap.
    """

    segment_controls: np.ndarray
    segment_rest: np.ndarray
    segment: np.ndarray
    basis: np.ndarray
    weight: np.ndarray
    yarn: np.ndarray
    arc: np.ndarray
    matrix: sp.csr_matrix
    spacing: float

    @property
    def controls(self) -> np.ndarray:
        """(Q, 4) control points of each sample's segment."""
        return self.segment_controls[self.segment]


def curve_segments(topo: YarnTopology) -> tuple[np.ndarray, np.ndarray]:
    """((C, 4) control points, (C,) rest chord length) of every curve segment: a closed yarn
    of n points has n, an open one n - 3 (its end points are phantom tangent points)."""
    a, b = topo.segments[:, 0], topo.segments[:, 1]
    nxt = np.full(len(topo.mass), -1, np.int64)
    nxt[a] = b
    prv = np.full(len(topo.mass), -1, np.int64)
    prv[b] = a
    rest_from = np.zeros(len(topo.mass))
    rest_from[a] = topo.rest
    ok = (prv[a] >= 0) & (nxt[b] >= 0)          # the segment has both neighbours
    a, b = a[ok], b[ok]
    controls = np.stack([prv[a], a, b, nxt[b]], axis=1)
    return controls, rest_from[a]


def curve_samples(topo: YarnTopology, spacing: float) -> CurveSamples:
    """The contact samples of these yarns (see the module docstring): each segment gets
    ceil(rest length / spacing) samples (1 to MAX_SAMPLES_PER_SEGMENT), spacing in radii."""
    if not spacing > 0:
        raise ValueError(f"the contact sample spacing must be positive, not {spacing}")
    controls, rest = curve_segments(topo)
    C = len(controls)
    counts = np.clip(np.ceil(rest / spacing), 1, MAX_SAMPLES_PER_SEGMENT).astype(np.int64)
    segment = np.repeat(np.arange(C), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    local = np.arange(len(segment)) - first[segment]
    tt = (local + 0.5) / counts[segment]
    basis = catmull_rom_basis(tt)
    weight = rest[segment] / counts[segment]
    start = controls[segment, 1]
    yarn = topo.yarn[start]
    arc = topo.arc[start] + tt * rest[segment]
    P = len(topo.mass)
    matrix = sp.csr_matrix((basis.ravel(), (np.repeat(np.arange(len(segment)), 4),
                                            controls[segment].ravel())), shape=(len(segment), P))
    return CurveSamples(controls, rest, segment, basis, weight, yarn, arc, matrix, float(spacing))


def sample_positions(X: np.ndarray, samples: CurveSamples) -> np.ndarray:
    """(Q, 3) the samples' positions for control points X (P, 3)."""
    m = samples.matrix
    return _csr_times_points(m.indptr, m.indices, m.data, np.ascontiguousarray(X, np.float64))


@njit(cache=True, parallel=True)
def _csr_times_points(indptr, indices, data, X):
    """(n, 3) CSR (n, P) @ X (P, 3), rows in parallel (scipy's product is single-threaded)."""
    n = len(indptr) - 1
    out = np.empty((n, 3))
    for i in prange(n):
        x = 0.0
        y = 0.0
        z = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            c, w = indices[k], data[k]
            x += w * X[c, 0]
            y += w * X[c, 1]
            z += w * X[c, 2]
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
    return out


def contact_pairs(X: np.ndarray, topo: YarnTopology, samples: CurveSamples,
                  exclusion: float, margin: float = 0.0) -> np.ndarray:
    """(n, 2) int64 pairs of samples closer than a yarn diameter + ``margin``, of different
    yarns or more than ``exclusion`` radii of rest length apart along one yarn (a spatial
    grid, numerics.spatial_grid). A margin of 2 * splines.BASIS_ABS_SUM * (largest control point motion) keeps every pair
    that can come into contact within a step."""
    S = sample_positions(X, samples)
    period = np.where(topo.closed, topo.yarn_length, 0.0)
    return pairs_within(S, DIAMETER + margin, samples.yarn, samples.arc, period,
                        max(exclusion, 1e-12))


@dataclass(frozen=True)
class ContactHessian:
    """G^T B G: G (n, P) CSR, the pairs' differences in control points; B (n, 3, 3) the
    Hessian of each pair's energy in its difference."""

    G: sp.csr_matrix
    B: np.ndarray

    def matvec(self, V: np.ndarray) -> np.ndarray:
        """(P, 3) the Hessian applied to motions V (P, 3)."""
        if not len(self.B):
            return np.zeros_like(V)
        r = self.G @ V
        return self.G.T @ np.einsum("nij,nj->ni", self.B, r)

    def diagonal(self) -> np.ndarray:
        """(3P,) its diagonal (the Jacobi preconditioner's share)."""
        if not len(self.B):
            return np.zeros(3 * self.G.shape[1])
        diag = self.G.multiply(self.G).T @ np.einsum("nii->ni", self.B)
        return np.asarray(diag).ravel()

    def to_sparse(self) -> sp.csr_matrix:
        """(3P, 3P) CSR, assembled (the Newton solver's matrix; tests)."""
        n, P = self.G.shape
        if not n:
            return sp.csr_matrix((3 * P, 3 * P))
        G3 = sp.kron(self.G, sp.identity(3), format="csr")
        B = sp.bsr_matrix((np.ascontiguousarray(self.B), np.arange(n), np.arange(n + 1)),
                          shape=(3 * n, 3 * n)).tocsr()
        return (G3.T @ B @ G3).tocsr()


def onset_hessian(X: np.ndarray, samples: CurveSamples, k: float, pairs: np.ndarray) -> ContactHessian:
    """The contact stiffness that sample ``pairs`` (n, 2) not yet in contact (a little beyond a
    diameter) would have as they touch: k w_a w_b f''(1) / D^2 along each pair's direction
    (f''(1) = 8), with no force. A Newton model without it sees no cost in a step that drives
    yarns into each other and overshoots: measured on a free stockinette swatch, a damped
    Newton step of 3 radii raised the energy by 1017 without it and lowered it with it.
    yarn-relax gives it to pairs up to 0.25 radii beyond contact: on a free 10 x 10
    stockinette swatch the energy after 300 steps was 69.0 with none, 59.6 with 0.25, 61.0
    with 0.5 and 73.1 with 1 radius (103.5 generated)."""
    G = pair_matrix(samples, pairs)
    r = G @ X
    u = r / np.maximum(np.linalg.norm(r, axis=1), 1e-300)[:, None]
    w = k * samples.weight[pairs[:, 0]] * samples.weight[pairs[:, 1]]
    B = (w * 8.0 / DIAMETER ** 2)[:, None, None] * u[:, :, None] * u[:, None, :]
    return ContactHessian(G, B)


def pair_matrix(samples: CurveSamples, pairs: np.ndarray) -> sp.csr_matrix:
    """(n, P) CSR: row k is sample pairs[k, 0] minus sample pairs[k, 1] in control points."""
    n = len(pairs)
    a, b = pairs[:, 0], pairs[:, 1]
    ctrl = samples.segment_controls[samples.segment]
    cols = np.hstack([ctrl[a], ctrl[b]])
    vals = np.hstack([samples.basis[a], -samples.basis[b]])
    return sp.csr_matrix((vals.ravel(), (np.repeat(np.arange(n), 8), cols.ravel())),
                         shape=(n, samples.matrix.shape[1]))


def contact(X: np.ndarray, samples: CurveSamples, k: float, pairs: np.ndarray,
            psd: bool = True, hessian: bool = True):
    """(energy, gradient (P, 3), ContactHessian or None) of the contact energy over the sample
    ``pairs`` (contact_pairs). psd=True drops the negative tangential stiffness."""
    P = len(X)
    if not len(pairs):
        empty = ContactHessian(sp.csr_matrix((0, P)), np.zeros((0, 3, 3)))
        return 0.0, np.zeros_like(X), (empty if hessian else None)
    G = pair_matrix(samples, pairs)
    r = G @ X
    dist = np.linalg.norm(r, axis=1)
    d = np.maximum(dist / DIAMETER, 1e-6)
    inside = d < 1.0
    w = k * samples.weight[pairs[:, 0]] * samples.weight[pairs[:, 1]] * inside
    f = 1.0 / d ** 2 + d ** 2 - 2.0
    f1 = -2.0 / d ** 3 + 2.0 * d                 # df/dd
    f2 = 6.0 / d ** 4 + 2.0                      # d2f/dd2
    energy = float(np.sum(w * f))
    u = r / np.maximum(dist, 1e-300)[:, None]
    g = (w * f1 / DIAMETER)[:, None] * u         # dE/dr
    grad = np.asarray(G.T @ g)
    if not hessian:
        return energy, grad, None
    uu = u[:, :, None] * u[:, None, :]
    tangential = w * f1 / (DIAMETER * np.maximum(dist, 1e-300))
    if psd:
        tangential = np.maximum(tangential, 0.0)
    B = (w * f2 / DIAMETER ** 2)[:, None, None] * uu + tangential[:, None, None] * (np.eye(3) - uu)
    return energy, grad, ContactHessian(G, B)


@njit(cache=True, parallel=True)
def _within(S, pairs, limit):
    """(pairs (k, 2) int64, distances (k,)) of ``pairs`` (n, 2) whose samples S are closer
    than limit, in their order: two parallel passes over chunks (count, then fill)."""
    n = len(pairs)
    chunks = _chunk_count(n)
    counts = np.zeros(chunks + 1, np.int64)
    for c in prange(chunks):
        k0, k1 = c * n // chunks, (c + 1) * n // chunks
        m = 0
        for k in range(k0, k1):
            a, b = pairs[k, 0], pairs[k, 1]
            d2 = (S[a, 0] - S[b, 0]) ** 2 + (S[a, 1] - S[b, 1]) ** 2 + (S[a, 2] - S[b, 2]) ** 2
            if d2 < limit * limit:
                m += 1
        counts[c + 1] = m
    start = np.cumsum(counts)
    out = np.empty((start[-1], 2), np.int64)
    out_d = np.empty(start[-1])
    for c in prange(chunks):
        k0, k1 = c * n // chunks, (c + 1) * n // chunks
        j = start[c]
        for k in range(k0, k1):
            a, b = pairs[k, 0], pairs[k, 1]
            d2 = (S[a, 0] - S[b, 0]) ** 2 + (S[a, 1] - S[b, 1]) ** 2 + (S[a, 2] - S[b, 2]) ** 2
            if d2 < limit * limit:
                out[j, 0] = a
                out[j, 1] = b
                out_d[j] = np.sqrt(d2)
                j += 1
    return out, out_d


@njit(cache=True, parallel=True)
def _largest_distance(A, B):
    """max over rows of |A - B| (A, B (n, 3))."""
    n = len(A)
    chunks = _chunk_count(n)
    best = np.zeros(chunks)
    for c in prange(chunks):
        m = 0.0
        for i in range(c * n // chunks, (c + 1) * n // chunks):
            d2 = (A[i, 0] - B[i, 0]) ** 2 + (A[i, 1] - B[i, 1]) ** 2 + (A[i, 2] - B[i, 2]) ** 2
            m = max(m, d2)
        best[c] = m
    return np.sqrt(best.max()) if n else 0.0


class NeighbourList:
    """A Verlet list of sample pairs: pairs closer than a diameter + ``skin`` when it was
    built, kept while no sample has moved more than half of what the skin leaves beyond the
    reach asked for, so the grid search is redone only every few steps. ``near`` returns
    exactly the pairs within a diameter + reach, in the order of the grid search at the last
    build. That order depends on where the samples were then (``reference``), so a
    checkpoint keeps ``state()`` and a resumed run ``restore``s it: the same builds, the same
    order, the same sums (sorting tens of millions of pairs into a canonical order instead
    cost seconds per build at garment size)."""

    def __init__(self, topo: YarnTopology, samples: CurveSamples, exclusion: float,
                 skin: float):
        self.topo, self.samples, self.exclusion, self.skin = topo, samples, exclusion, skin
        self.pairs = np.zeros((0, 2), np.int32)
        self.reference: np.ndarray | None = None
        self.margin = 0.0
        self.builds = 0

    def _build(self, S: np.ndarray, margin: float) -> None:
        period = np.where(self.topo.closed, self.topo.yarn_length, 0.0)
        p = pairs_within(S, DIAMETER + margin, self.samples.yarn, self.samples.arc, period,
                         max(self.exclusion, 1e-12), expected=len(self.pairs),
                         # int32 halves the list that every step reads
                         dtype=np.int32 if len(S) < 2 ** 31 else np.int64)
        self.pairs = p
        self.reference, self.margin = S, float(margin)
        self.builds += 1

    def state(self) -> dict:
        """What a checkpoint keeps: the samples at the last build (Q, 3) and its margin."""
        return {"reference": (self.reference if self.reference is not None
                              else np.zeros((0, 3))), "margin": self.margin}

    def restore(self, state: dict) -> None:
        """Rebuild the list exactly as it was built from ``state`` (NeighbourList.state)."""
        reference = np.asarray(state["reference"], np.float64)
        if len(reference):
            if reference.shape != (len(self.samples.weight), 3) or not np.isfinite(reference).all():
                raise ValueError("a neighbour list state of other samples")
            self._build(reference, float(state["margin"]))

    def near(self, X: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """((n, 2) sample pairs within a diameter + reach at X, (n,) their distances)."""
        S = sample_positions(X, self.samples)
        moved = np.inf if self.reference is None else _largest_distance(S, self.reference)
        if 2 * moved + reach > self.skin or reach > self.skin:
            self._build(S, max(self.skin, reach))
        return _within(S, self.pairs, DIAMETER + reach)           # keeps the order


@njit(cache=True, parallel=True)
def _pair_energy(S, dS, f, pairs, weight, k):
    """sum over ``pairs`` (n, 2) of k w_a w_b f(d) at the samples S + f dS (Q, 3), d the
    distance in diameters (zero beyond a diameter); chunk sums added in order."""
    n = len(pairs)
    chunks = _chunk_count(n)
    partial = np.zeros(chunks)
    for c in prange(chunks):
        total = 0.0
        for q in range(c * n // chunks, (c + 1) * n // chunks):
            a, b = pairs[q, 0], pairs[q, 1]
            d2 = 0.0
            for i in range(3):
                r = (S[a, i] + f * dS[a, i]) - (S[b, i] + f * dS[b, i])
                d2 += r * r
            if d2 < DIAMETER * DIAMETER:
                d = max(np.sqrt(d2) / DIAMETER, 1e-6)
                total += k * weight[a] * weight[b] * (1.0 / d ** 2 + d ** 2 - 2.0)
        partial[c] = total
    out = 0.0
    for c in range(chunks):
        out += partial[c]
    return out


def contact_energy(X: np.ndarray, samples: CurveSamples, k: float, pairs: np.ndarray) -> float:
    """The contact energy alone over the sample ``pairs`` (line search trials)."""
    if not len(pairs):
        return 0.0
    S = sample_positions(X, samples)
    return float(_pair_energy(S, S, 0.0, pairs, samples.weight, float(k)))


def contact_line(X: np.ndarray, dX: np.ndarray, samples: CurveSamples, k: float,
                 pairs: np.ndarray):
    """f -> the contact energy over the sample ``pairs`` at X + f dX (samples and their
    motions computed once; only the pairs that can come within a diameter kept)."""
    if not len(pairs):
        return lambda f: 0.0
    S, dS = sample_positions(X, samples), sample_positions(dX, samples)
    reach = np.linalg.norm(dS, axis=1)
    pairs = pairs[_may_touch(S, reach, pairs)]
    weight, k = samples.weight, float(k)
    return lambda f: float(_pair_energy(S, dS, float(f), pairs, weight, k))


@njit(cache=True, parallel=True)
def _may_touch(S, reach, pairs):
    """(n,) bool: pairs whose samples, each moving at most ``reach`` (Q,), can come within a
    diameter."""
    n = len(pairs)
    out = np.empty(n, np.bool_)
    for q in prange(n):
        a, b = pairs[q, 0], pairs[q, 1]
        d2 = (S[a, 0] - S[b, 0]) ** 2 + (S[a, 1] - S[b, 1]) ** 2 + (S[a, 2] - S[b, 2]) ** 2
        out[q] = np.sqrt(d2) < DIAMETER + reach[a] + reach[b]
    return out


def contact_gradient(X: np.ndarray, samples: CurveSamples, k: float,
                     pairs: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(energy, gradient (P, 3), the PSD Hessian's diagonal (3P,)) of the contact energy over
    the sample ``pairs``: what ``contact`` gives with the Hessian's diagonal only (L-BFGS needs
    no more), compiled, with no pair matrix built."""
    P = len(X)
    if not len(pairs):
        return 0.0, np.zeros((P, 3)), np.zeros(3 * P)
    S = sample_positions(X, samples)
    energy, grad, diag = _contact_gradient(S, pairs, samples.weight, float(k),
                                           samples.segment, samples.segment_controls,
                                           samples.basis, P)
    return float(energy), grad, diag.ravel()


@njit(cache=True)
def _contact_gradient(S, pairs, weight, k, segment, controls, basis, P):
    """The pairs' energy, gradient (P, 3) and PSD Hessian diagonal (P, 3) scattered into the
    control points through each pair's 8 Catmull-Rom weights (a control point shared by both
    samples gets their difference, as G's entry), in pair order."""
    grad = np.zeros((P, 3))
    diag = np.zeros((P, 3))
    energy = 0.0
    ctrl = np.empty(8, np.int64)
    coef = np.empty(8)
    for q in range(len(pairs)):
        a, b = pairs[q, 0], pairs[q, 1]
        r0 = S[a, 0] - S[b, 0]
        r1 = S[a, 1] - S[b, 1]
        r2 = S[a, 2] - S[b, 2]
        dist = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if not dist < DIAMETER:
            continue
        d = max(dist / DIAMETER, 1e-6)
        w = k * weight[a] * weight[b]
        energy += w * (1.0 / d ** 2 + d ** 2 - 2.0)
        f1 = -2.0 / d ** 3 + 2.0 * d
        f2 = 6.0 / d ** 4 + 2.0
        inv = 1.0 / max(dist, 1e-300)
        u0, u1, u2 = r0 * inv, r1 * inv, r2 * inv
        g = w * f1 / DIAMETER
        normal = w * f2 / DIAMETER ** 2
        tangential = max(w * f1 / (DIAMETER * max(dist, 1e-300)), 0.0)
        # B = normal u u^T + tangential (I - u u^T): its diagonal
        b0 = normal * u0 * u0 + tangential * (1.0 - u0 * u0)
        b1 = normal * u1 * u1 + tangential * (1.0 - u1 * u1)
        b2 = normal * u2 * u2 + tangential * (1.0 - u2 * u2)
        m = 0
        for side in range(2):
            s = a if side == 0 else b
            sign = 1.0 if side == 0 else -1.0
            for j in range(4):
                c = controls[segment[s], j]
                at = -1
                for i in range(m):
                    if ctrl[i] == c:
                        at = i
                if at < 0:
                    ctrl[m] = c
                    coef[m] = sign * basis[s, j]
                    m += 1
                else:
                    coef[at] += sign * basis[s, j]
        for i in range(m):
            c, v = ctrl[i], coef[i]
            grad[c, 0] += v * g * u0
            grad[c, 1] += v * g * u1
            grad[c, 2] += v * g * u2
            diag[c, 0] += v * v * b0
            diag[c, 1] += v * v * b1
            diag[c, 2] += v * v * b2
    return energy, grad, diag
