"""All pairs of points closer than a radius, with a uniform spatial grid (compiled with numba):
cells as wide as the radius, points sorted by cell, each cell compared with itself and its 13
forward neighbours, in two parallel passes (count, then fill). Never all pairs: the work is
linear in the points and the pairs found. Used for yarn-relax's contact pairs, where a k-d tree
over millions of curve samples cost seconds per rebuild.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# the forward half of the 26 neighbour offsets (the other half is met from the other side)
_FORWARD = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) > (0, 0, 0)], dtype=np.int64)


@njit(cache=True)
def _cell_pairs(points, order, start, end, i_cell, j_cell, same, r2, group, along, period,
                exclusion, out, at):
    """Write (or with out empty, count) the pairs of cells i_cell, j_cell closer than
    sqrt(r2), leaving out points of one group closer than ``exclusion`` along it; returns the
    new write position. points, group and along are in cell order (contiguous per cell);
    order maps them back to the caller's indices."""
    for a in range(start[i_cell], end[i_cell]):
        ax, ay, az = points[a, 0], points[a, 1], points[a, 2]
        ga = group[a]
        b0 = a + 1 if same else start[j_cell]
        for b in range(b0, end[j_cell]):
            dx = ax - points[b, 0]
            dy = ay - points[b, 1]
            dz = az - points[b, 2]
            if dx * dx + dy * dy + dz * dz >= r2:
                continue
            if exclusion > 0.0 and ga == group[b]:
                gap = abs(along[a] - along[b])
                length = period[ga]
                if length > 0.0:
                    gap = min(gap, length - gap)
                if gap <= exclusion:
                    continue
            if out.shape[0]:
                p, q = order[a], order[b]
                out[at, 0] = min(p, q)
                out[at, 1] = max(p, q)
            at += 1
    return at


@njit(cache=True, parallel=True)
def _grid_pairs(points, order, cells, start, end, coords, dims, radius, group, along, period,
                exclusion, counts, offsets, out):
    r2 = radius * radius
    n_cells = len(cells)
    for c in prange(n_cells):
        at = offsets[c]
        at0 = at
        for k in range(len(_FORWARD) + 1):
            j = np.int64(c)
            if k > 0:
                x = coords[c, 0] + _FORWARD[k - 1, 0]
                y = coords[c, 1] + _FORWARD[k - 1, 1]
                z = coords[c, 2] + _FORWARD[k - 1, 2]
                if x < 0 or y < 0 or z < 0 or x >= dims[0] or y >= dims[1] or z >= dims[2]:
                    continue
                key = (x * dims[1] + y) * dims[2] + z
                j = np.int64(np.searchsorted(cells, key))
                if j >= n_cells or cells[j] != key:
                    continue
            at = _cell_pairs(points, order, start, end, np.int64(c), j, k == 0, r2, group,
                             along, period, exclusion, out, at)
        counts[c] = at - at0


def pairs_within(points: np.ndarray, radius: float, group: np.ndarray | None = None,
                 along: np.ndarray | None = None, period: np.ndarray | None = None,
                 exclusion: float = 0.0) -> np.ndarray:
    """(m, 2) int64 pairs (i < j) of rows of ``points`` (n, 3) closer than ``radius``, in no
    particular order. With ``exclusion`` > 0, pairs of one ``group`` (n,) int64 whose
    ``along`` (n,) positions differ by at most ``exclusion`` are left out (the distance
    wraps around where ``period`` (groups,) is positive: a closed yarn's length)."""
    P = np.ascontiguousarray(points, dtype=np.float64)
    if len(P) < 2:
        return np.zeros((0, 2), np.int64)
    if not np.isfinite(P).all() or not radius > 0:
        raise ValueError("pairs_within needs finite points and a positive radius")
    lo = P.min(axis=0)
    with np.errstate(over="ignore"):
        span = np.floor((P.max(axis=0) - lo) / radius) + 1.0
    if not np.isfinite(span).all() or float(np.prod(span)) >= 2.0 ** 62:
        raise ValueError("the points span too many cells of this radius")
    grid = np.floor((P - lo) / radius).astype(np.int64)
    dims = grid.max(axis=0) + 1
    keys = (grid[:, 0] * dims[1] + grid[:, 1]) * dims[2] + grid[:, 2]
    order = np.argsort(keys)
    sorted_keys = keys[order]
    start = np.r_[0, np.flatnonzero(np.diff(sorted_keys)) + 1]     # sorted: no second sort
    cells = sorted_keys[start]
    end = np.r_[start[1:], len(P)]
    coords = grid[order[start]]
    # the kernel reads points in cell order: contiguous, not gathered through ``order``
    if exclusion > 0.0:
        g = np.ascontiguousarray(np.asarray(group, np.int64)[order])
        s = np.ascontiguousarray(np.asarray(along, np.float64)[order])
        T = np.ascontiguousarray(period, np.float64)
    else:
        g, s, T = np.zeros(len(P), np.int64), np.zeros(len(P)), np.zeros(1)
    counts = np.zeros(len(cells), np.int64)
    none = np.zeros((0, 2), np.int64)
    args = (np.ascontiguousarray(P[order]), order, cells, start, end, coords, dims,
            float(radius), g, s, T, float(exclusion))
    _grid_pairs(*args, counts, np.zeros(len(cells), np.int64), none)
    offsets = np.r_[0, np.cumsum(counts)[:-1]]
    out = np.empty((int(counts.sum()), 2), np.int64)
    _grid_pairs(*args, counts, offsets, out)
    return out

