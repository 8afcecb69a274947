"""Two-sided Hausdorff distance between two surfaces, measured with scipy on dense samples:
every triangle of each surface is sampled on a barycentric grid fine enough that samples lie
at most ``spacing`` apart, and scipy's k-d tree (scipy.spatial.cKDTree) gives every sample's
nearest sample of the other surface; the largest such distance either way is the result. It
overestimates the true distance by at most about ``spacing`` (a sample's nearest point on
the other surface is at most that far from the other's nearest sample)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


def surface_samples(V: np.ndarray, T: np.ndarray, spacing: float) -> np.ndarray:
    """(k, 3) points on the triangles T (m, 3) over V (n, 3), at most ``spacing`` apart."""
    out = [V[np.unique(T)]]
    P0, P1, P2 = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    longest = np.max([np.linalg.norm(P1 - P0, axis=1), np.linalg.norm(P2 - P1, axis=1),
                      np.linalg.norm(P0 - P2, axis=1)], axis=0)
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    for n in np.unique(steps):
        sel = np.flatnonzero(steps == n)
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = i[keep] / n, j[keep] / n
        pts = (P0[sel, None, :] + a[None, :, None] * (P1[sel] - P0[sel])[:, None, :]
               + b[None, :, None] * (P2[sel] - P0[sel])[:, None, :])
        out.append(pts.reshape(-1, 3))
    return np.concatenate(out)


def hausdorff(V1: np.ndarray, T1: np.ndarray, V2: np.ndarray, T2: np.ndarray,
              spacing: float) -> float:
    """The two-sided Hausdorff distance between two triangle surfaces (sampled, see above)."""
    return float(max(distances(V1, T1, V2, T2, spacing)[0].max(),
                     distances(V2, T2, V1, T1, spacing)[0].max()))


def distances(V1: np.ndarray, T1: np.ndarray, V2: np.ndarray, T2: np.ndarray,
              spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """((k,) the distance from each sample of surface 1 to surface 2's samples, (k, 3) the
    samples): the one-sided part of ``hausdorff``, to find where it is largest."""
    A = surface_samples(V1, T1, spacing)
    d, _ = cKDTree(surface_samples(V2, T2, spacing)).query(A, workers=-1)
    return d, A


# ---------------------------------------------------------------- coarse to fine, with places

def sample_points(V: np.ndarray, T: np.ndarray, spacing: float, inside: bool = False
                  ) -> tuple[np.ndarray, np.ndarray]:
    """((k, 3) points on the triangles T (m, 3) over V (n, 3) at most ``spacing`` apart (the
    barycentric grid of surface_samples, corners included once per triangle), (k,) int64 the
    triangle of each). inside: only the grid points inside each triangle and its centroid,
    so that no two triangles share a sample (a k-d tree's nearest samples then name k
    different triangles more often)."""
    P0, P1, P2 = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    longest = np.max([np.linalg.norm(P1 - P0, axis=1), np.linalg.norm(P2 - P1, axis=1),
                      np.linalg.norm(P0 - P2, axis=1)], axis=0)
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    pts, tri = [np.zeros((0, 3))], [np.zeros(0, np.int64)]
    for n in np.unique(steps):
        sel = np.flatnonzero(steps == n)
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i > 0) & (j > 0) & (i + j < n) if inside else i + j <= n
        a, b = np.append(i[keep] / n, 1 / 3), np.append(j[keep] / n, 1 / 3)
        if not inside:
            a, b = a[:-1], b[:-1]
        p = (P0[sel, None, :] + a[None, :, None] * (P1[sel] - P0[sel])[:, None, :]
             + b[None, :, None] * (P2[sel] - P0[sel])[:, None, :])
        pts.append(p.reshape(-1, 3))
        tri.append(np.repeat(sel, len(a)))
    return np.concatenate(pts), np.concatenate(tri)


def closest_on_triangles(P: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray
                         ) -> np.ndarray:
    """(k, 3) the point of triangle (A[i], B[i], C[i]) nearest P[i] (all (k, 3)): the
    Voronoi-region test of Ericson, Real-Time Collision Detection 5.1.5, vectorised. A
    triangle with no area gives a point of its edges (no division by zero)."""
    ab, ac, ap = B - A, C - A, P - A
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = P - B, P - C
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    tiny = np.finfo(float).tiny
    denom = va + vb + vc
    v = np.divide(vb, denom, out=np.zeros_like(vb), where=np.abs(denom) > tiny)
    w = np.divide(vc, denom, out=np.zeros_like(vc), where=np.abs(denom) > tiny)
    Q = A + v[:, None] * ab + w[:, None] * ac                            # inside the face
    t_ab = np.divide(d1, d1 - d3, out=np.zeros_like(d1), where=np.abs(d1 - d3) > tiny)
    t_ac = np.divide(d2, d2 - d6, out=np.zeros_like(d2), where=np.abs(d2 - d6) > tiny)
    e_bc = (d4 - d3) + (d5 - d6)
    t_bc = np.divide(d4 - d3, e_bc, out=np.zeros_like(d4), where=np.abs(e_bc) > tiny)
    regions = [  # later conditions take precedence, as the early returns of the original
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), B + t_bc[:, None] * (C - B)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), A + t_ac[:, None] * ac),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), A + t_ab[:, None] * ab),
        ((d6 >= 0) & (d5 <= d6), C), ((d3 >= 0) & (d4 <= d3), B), ((d1 <= 0) & (d2 <= 0), A)]
    for mask, X in regions:
        Q = np.where(mask[:, None], X, Q)
    return Q


@dataclass(frozen=True)
class Farthest:
    """The farthest place of surface 1 from surface 2: distance (scene units), point (3,) on
    surface 1, triangle (its triangle of surface 1), nearest (3,) the point of surface 2
    nearest it, nearest_triangle (that point's triangle of surface 2), bound: the true largest
    distance lies in [distance, distance + bound] (see farthest_point), refined: whether no
    cell was dropped above distance + the tolerance asked."""

    distance: float
    point: np.ndarray
    triangle: int
    nearest: np.ndarray
    nearest_triangle: int
    bound: float
    refined: bool


@dataclass(frozen=True)
class Sampled:
    """A surface sampled for farthest_point: V (n, 3), T (m, 3), points (k, 3) at most
    ``spacing`` apart, tri (k,) their triangles, tree their k-d tree."""

    V: np.ndarray
    T: np.ndarray
    points: np.ndarray
    tri: np.ndarray
    spacing: float
    tree: cKDTree


def sampled(V: np.ndarray, T: np.ndarray, spacing: float) -> Sampled:
    """The surface (V (n, 3), T (m, 3)) sampled at most ``spacing`` apart inside its
    triangles (sample_points(inside=True)), with its tree."""
    P, tri = sample_points(V, T, spacing, inside=True)
    return Sampled(V, T, P, tri, spacing, cKDTree(P))


def _nearest_exact(F: np.ndarray, two: Sampled, neighbours: int, chunk: int = 65_536
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """((f,) each point of F (f, 3)'s exact distance to the triangles of ``two`` holding its
    ``neighbours`` nearest samples, (f, 3) the nearest point of those, (f,) its triangle)."""
    k = min(neighbours, len(two.points))
    out_d, out_q = np.empty(len(F)), np.empty((len(F), 3))
    out_t = np.empty(len(F), np.int64)
    for lo in range(0, len(F), chunk):
        P = F[lo:lo + chunk]
        _, near = two.tree.query(P, k=k, workers=-1)
        near_tri = two.tri[near.reshape(len(P), k)]                     # (p, k)
        tri = two.T[near_tri]                                           # (p, k, 3)
        Pk = np.repeat(P, k, axis=0)
        Q = closest_on_triangles(Pk, *(two.V[tri[..., c].ravel()] for c in range(3)))
        dist = np.linalg.norm(Q - Pk, axis=1).reshape(len(P), k)
        best = np.argmin(dist, axis=1)
        out_d[lo:lo + chunk] = dist[np.arange(len(P)), best]
        out_q[lo:lo + chunk] = Q.reshape(len(P), k, 3)[np.arange(len(P)), best]
        out_t[lo:lo + chunk] = near_tri[np.arange(len(P)), best]
    return out_d, out_q, out_t


def _split(P: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points P (p, 3) with the midpoints of the edges of cells (c, 3) (indices into P)
    appended, (4c, 3) the cells' midpoint splits, indices into those points)."""
    a, b, c = cells[:, 0], cells[:, 1], cells[:, 2]
    base = len(P) + 3 * np.arange(len(cells))
    mids = np.stack([(P[a] + P[b]) / 2, (P[b] + P[c]) / 2, (P[c] + P[a]) / 2], axis=1)
    ab, bc, ca = base, base + 1, base + 2
    split = np.concatenate([np.stack(t, axis=1) for t in
                            ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return np.concatenate([P, mids.reshape(-1, 3)]), split


def _longest(P: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(c,) the longest edge of each triangle cells (c, 3) over the points P (p, 3)."""
    X = P[cells]
    return np.linalg.norm(X - np.roll(X, -1, axis=1), axis=2).max(axis=1)


def farthest_point(V: np.ndarray, T: np.ndarray, two: Sampled, tolerance: float,
                   start: float, at_most: int = 10_000, neighbours: int = 4,
                   rounds: int = 12) -> Farthest:
    """The farthest place of the triangles T (m, 3) over V (n, 3) from surface ``two``, by
    branch and bound on cells (triangles of T split at their midpoints).

    A cell corner's distance is its exact distance to the triangles of ``two`` that hold its
    ``neighbours`` nearest samples of ``two`` (closest_on_triangles; ``two`` may be sampled
    coarsely: the k-d tree only finds the triangles): never under the true distance, and
    equal to it where the nearest triangle is among them (it is unless ``two`` folds back
    within its spacing). The distance being 1-Lipschitz, no point of a cell is farther than
    its farthest corner plus the farthest any point of it lies from its nearest corner (at
    most the longest edge / sqrt(3): the circumradius of an acute triangle, half the longest
    edge of an obtuse one): that is the cell's upper bound. The cells start at most
    ``start`` on a side; each round keeps the cells whose upper bound passes the largest
    corner distance found (the lower bound, L) by more than ``tolerance``, at most
    ``at_most`` of them (the highest), and splits them in four, until none is left or after
    ``rounds``; every corner is measured once. ``bound`` = (the largest upper bound of any
    cell left, dropped ones included) - L: the true largest distance lies in [L, L + bound]
    (where no nearest triangle was missed)."""
    P, cells, owner = np.asarray(V, float), np.asarray(T, np.int64), np.arange(len(T))
    while True:                                               # cells at most `start` long
        big = _longest(P, cells) > start
        if not big.any():
            break
        P, split = _split(P, cells[big])
        cells = np.concatenate([cells[~big], split])
        owner = np.concatenate([owner[~big], np.tile(owner[big], 4)])
    d, Q, q_tri = np.full(len(P), np.nan), np.zeros((len(P), 3)), np.zeros(len(P), np.int64)
    best, dropped, top = None, 0.0, 0.0
    for _ in range(rounds):
        need = np.unique(cells)
        need = need[np.isnan(d[need])]                        # each corner measured once
        d[need], Q[need], q_tri[need] = _nearest_exact(P[need], two, neighbours)
        d3 = d[cells]
        k = int(np.argmax(d3))
        if best is None or d3.flat[k] > best[0]:
            j = int(cells.flat[k])
            best = (float(d[j]), P[j], int(owner[k // 3]), Q[j], int(q_tri[j]))
        upper = d3.max(axis=1) + _longest(P, cells) / np.sqrt(3.0)
        live = np.flatnonzero(upper > best[0] + tolerance)
        if len(live) > at_most:
            order = live[np.argsort(-upper[live], kind="stable")]
            dropped = max(dropped, float(upper[order[at_most]]))
            live = order[:at_most]
        top = max(dropped, float(upper[live].max()) if len(live) else best[0] + tolerance)
        if not len(live):
            break
        P, cells = _split(P, cells[live])
        owner = np.tile(owner[live], 4)
        grown = len(P) - len(d)
        d = np.concatenate([d, np.full(grown, np.nan)])
        Q = np.concatenate([Q, np.zeros((grown, 3))])
        q_tri = np.concatenate([q_tri, np.zeros(grown, np.int64)])
    return Farthest(best[0], best[1], best[2], best[3], best[4], max(0.0, top - best[0]),
                    dropped <= best[0] + tolerance)
