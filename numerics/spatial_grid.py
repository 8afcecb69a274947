"""All pairs of points closer than a radius, with a uniform spatial grid (compiled with numba):
cells as wide as the radius, points sorted by cell, each cell compared with itself and its 13
forward neighbours, in two parallel passes (count, then fill). Never all pairs: the work is
linear in the points and the pairs found. Used for yarn-relax's contact pairs, where a k-d tree
over millions of curve samples cost seconds per rebuild.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

# the forward half of the 26 neighbour offsets (the other half is met from the other side)
_FORWARD = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) > (0, 0, 0)], dtype=np.int64)


@njit(cache=True)
def _cell_pairs(points, order, start, end, i_cell, j_cell, same, r2, group, along, period,
                exclusion, out, at, limit):
    """Write (below ``limit``; counting on past it) the pairs of cells i_cell, j_cell closer
    than sqrt(r2), leaving out points of one group closer than ``exclusion`` along it;
    returns the new write position. points, group and along are in cell order (contiguous
    per cell); order maps them back to the caller's indices."""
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
            if at < limit:
                p, q = order[a], order[b]
                out[at, 0] = min(p, q)
                out[at, 1] = max(p, q)
            at += 1
    return at


@njit(cache=True)
def _cells_pairs(points, order, cells, start, end, coords, dims, radius, group, along,
                 period, exclusion, c0, c1, out, at, limit):
    """The pairs of cells c0 .. c1 - 1 (each with itself and its forward neighbours), written
    from ``at`` below ``limit``; returns the position after the last (written or not)."""
    r2 = radius * radius
    n_cells = len(cells)
    for c in range(c0, c1):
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
                             along, period, exclusion, out, at, limit)
    return at


@njit(cache=True, parallel=True)
def _chunk_pairs(points, order, cells, start, end, coords, dims, radius, group, along, period,
                 exclusion, bounds, base, capacity, out, counts):
    """Chunk q (cells bounds[q] .. bounds[q + 1] - 1) writes its pairs from out[base[q]] on,
    at most capacity[q] of them, and counts them all in counts[q]."""
    for q in prange(len(bounds) - 1):
        at = _cells_pairs(points, order, cells, start, end, coords, dims, radius, group,
                          along, period, exclusion, bounds[q], bounds[q + 1], out, base[q],
                          base[q] + capacity[q])
        counts[q] = at - base[q]


CHUNKS = 256        # cell chunks searched in parallel, each into its own part of the output


@dataclass(frozen=True)
class _Cells:
    """The n points sorted into the c non-empty grid cells: order (n,) int64 point index of each
    sorted row; cells (c,) int64 cell keys; start, end (c,) int64 each cell's rows; coords
    (c, 3) int64 its grid coordinates; dims (3,) int64 the grid's size in cells."""

    order: np.ndarray
    cells: np.ndarray
    start: np.ndarray
    end: np.ndarray
    coords: np.ndarray
    dims: np.ndarray


def _cells(P: np.ndarray, radius: float) -> _Cells:
    """The points P (n, 3) in cells as wide as the radius; refuses non-finite points, a
    radius that is not positive, or a grid of 2^62 cells or more."""
    if not np.isfinite(P).all() or not radius > 0:
        raise ValueError("pairs_within needs finite points and a positive radius")
    lo, hi = _bounds(P)
    with np.errstate(over="ignore"):
        span = np.floor((hi - lo) / radius) + 1.0
    if not np.isfinite(span).all() or float(np.prod(span)) >= 2.0 ** 62:
        raise ValueError("the points span too many cells of this radius")
    grid = np.floor((P - lo) / radius).astype(np.int64)
    dims = grid.max(axis=0) + 1
    keys = (grid[:, 0] * dims[1] + grid[:, 1]) * dims[2] + grid[:, 2]
    cells_spanned = int(dims[0] * dims[1] * dims[2])
    order = (_counting_order(keys, cells_spanned) if cells_spanned <= 8 * len(P) + 1024
             else np.argsort(keys, kind="stable"))
    sorted_keys = keys[order]
    start = np.r_[0, np.flatnonzero(np.diff(sorted_keys)) + 1]     # sorted: no second sort
    cells = sorted_keys[start]
    end = np.r_[start[1:], len(P)]
    coords = grid[order[start]]
    return _Cells(order, cells, start, end, coords, dims)


def _kernel_args(P: np.ndarray, c: _Cells, radius: float, group: np.ndarray | None,
                 along: np.ndarray | None, period: np.ndarray | None,
                 exclusion: float) -> tuple:
    """The arguments _chunk_pairs takes before its chunk bounds: points, groups and positions
    along in cell order, the cells, radius, periods and exclusion."""
    order = c.order
    # the kernel reads points in cell order: contiguous, not gathered through ``order``
    if exclusion > 0.0:
        g = np.ascontiguousarray(np.asarray(group, np.int64)[order])
        s = np.ascontiguousarray(np.asarray(along, np.float64)[order])
        T = np.ascontiguousarray(period, np.float64)
    else:
        g, s, T = np.zeros(len(P), np.int64), np.zeros(len(P)), np.zeros(1)
    return (np.ascontiguousarray(P[order]), order, c.cells, c.start, c.end, c.coords, c.dims,
            float(radius), g, s, T, float(exclusion))


def _chunk_bounds(start: np.ndarray, n_points: int) -> np.ndarray:
    """(K+1,) int64 first cell of each of K <= CHUNKS chunks of about equal point counts (work
    grows with the points, not the cells), then the number of cells."""
    K = int(min(CHUNKS, len(start)))
    bounds = np.searchsorted(start, np.linspace(0, n_points, K + 1)[:-1]).astype(np.int64)
    return np.unique(np.r_[bounds, len(start)])


def _capacities(args: tuple, bounds: np.ndarray, start: np.ndarray, n_points: int,
                expected: int) -> np.ndarray:
    """(K,) int64 room for each chunk's pairs: a share of 1.25 x expected (plus 1024) by its
    points, or, with no expectation, the exact counts from a counting pass."""
    K = len(bounds) - 1
    if expected > 0:                  # one pass, into room for a quarter more than expected
        share = np.diff(np.r_[start, n_points][bounds]) + 1      # points per chunk
        return (1.25 * expected * share / share.sum()).astype(np.int64) + 1024
    counts = np.zeros(K, np.int64)    # count, then fill
    capacity = np.zeros(K, np.int64)
    _chunk_pairs(*args, bounds, np.zeros(K, np.int64), capacity,
                 np.zeros((0, 2), np.int64), counts)
    return counts.copy()


def _gathered(args: tuple, bounds: np.ndarray, room: np.ndarray, base: np.ndarray,
              capacity: np.ndarray, counts: np.ndarray, dtype: type) -> np.ndarray:
    """(m, 2) the chunks' pairs as one array: the overflowing chunks searched again into
    exact room, else the parts moved down in place and the slack given back."""
    K = len(bounds) - 1
    if (counts > capacity).any():      # chunks overflowed their room: those again, exactly
        parts = []
        for q in range(K):
            if counts[q] <= capacity[q]:
                parts.append(room[base[q]:base[q] + counts[q]])
            else:
                part = np.empty((int(counts[q]), 2), dtype)
                _chunk_pairs(*args, bounds[q:q + 2], np.zeros(1, np.int64),
                             counts[q:q + 1].copy(), part, np.zeros(1, np.int64))
                parts.append(part)
        return np.concatenate(parts)
    at = 0
    for q in range(K):                 # close the gaps in place (each part moves down)
        n = int(counts[q])
        room[at:at + n] = room[base[q]:base[q] + n]
        at += n
    try:                               # give the slack back without copying the pairs
        room.resize((at, 2), refcheck=False)
    except ValueError:
        room = room[:at].copy()
    return room


def pairs_within(points: np.ndarray, radius: float, group: np.ndarray | None = None,
                 along: np.ndarray | None = None, period: np.ndarray | None = None,
                 exclusion: float = 0.0, expected: int = 0,
                 dtype: type = np.int64) -> np.ndarray:
    """(m, 2) int64 pairs (i < j) of rows of ``points`` (n, 3) closer than ``radius``, in no
    particular order (but the same for the same input). With ``exclusion`` > 0, pairs of one
    ``group`` (n,) int64 whose ``along`` (n,) positions differ by at most ``exclusion`` are
    left out (the distance wraps around where ``period`` (groups,) is positive: a closed
    yarn's length). ``expected``: about how many pairs there will be (a Verlet list's last
    build): the search then runs once, into room for 1.25 times as many, and only the cell
    chunks that overflow it are searched again; else it counts first, then fills. ``dtype``:
    of the pairs (np.int32 halves a big list, for fewer than 2^31 points)."""
    P = np.ascontiguousarray(points, dtype=np.float64)
    if len(P) < 2:
        return np.zeros((0, 2), np.int64)
    c = _cells(P, radius)
    args = _kernel_args(P, c, radius, group, along, period, exclusion)
    bounds = _chunk_bounds(c.start, len(P))
    capacity = _capacities(args, bounds, c.start, len(P), expected)
    counts = np.zeros(len(bounds) - 1, np.int64)
    base = np.r_[0, np.cumsum(capacity)[:-1]].astype(np.int64)
    room = np.empty((int(capacity.sum()), 2), dtype)
    _chunk_pairs(*args, bounds, base, capacity, room, counts)
    return _gathered(args, bounds, room, base, capacity, counts, dtype)


@njit(cache=True)
def _counting_order(keys, n_keys):
    """(n,) the stable order that sorts ``keys`` (n,) in 0 .. n_keys - 1 (a counting sort:
    linear, where argsort of millions of keys took 0.2 s)."""
    count = np.zeros(n_keys + 1, np.int64)
    for k in keys:
        count[k + 1] += 1
    for i in range(n_keys):
        count[i + 1] += count[i]
    order = np.empty(len(keys), np.int64)
    for i in range(len(keys)):
        k = keys[i]
        order[count[k]] = i
        count[k] += 1
    return order


@njit(cache=True)
def _bounds(P):
    """((3,) lowest, (3,) highest) coordinates of P (n, 3), n > 0 (numpy's axis-0 min and
    max over 3 columns are strided, several times slower)."""
    lo = P[0].copy()
    hi = P[0].copy()
    for i in range(1, len(P)):
        for k in range(3):
            lo[k] = min(lo[k], P[i, k])
            hi[k] = max(hi[k], P[i, k])
    return lo, hi
