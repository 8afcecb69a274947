"""Two-sided Hausdorff distance between two surfaces, measured with scipy on dense samples:
every triangle of each surface is sampled on a barycentric grid fine enough that samples lie
at most ``spacing`` apart, and scipy's k-d tree (scipy.spatial.cKDTree) gives every sample's
nearest sample of the other surface; the largest such distance either way is the result. It
overestimates the true distance by at most about ``spacing`` (a sample's nearest point on
the other surface is at most that far from the other's nearest sample)."""

from __future__ import annotations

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
