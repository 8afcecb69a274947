"""Yarn pull-through detection of the paper's section 6.3, compiled with numba. Lengths in
yarn radii; time t in [0, 1] runs over one step, in which every control point moves linearly,
X(t) = X + t dX.

A yarn pulls through another only if their centre lines meet. For a pair of Catmull-Rom
segments, bounding spheres cover parameter intervals of both: a sphere's centre is the curve
point at the interval's middle, which moves linearly in t, and its radius is the largest
distance from it of the interval's four Bezier points at either end of the step (the curve
lies in their convex hull, and they too move linearly in t, so that bounds every t). Two spheres meet in the step
if the smallest distance of their centres over t in [0, 1] (a quadratic in t) is at most the
sum of their radii. Spheres that meet are split in halves and tested again until both are
smaller than ``resolution``; spheres that still meet there are a pull-through, and the step
is cut to half the first time at which any of them meet.

Safe bounds (Eq. 8 to 10, with the weighted partition d_i = |b_i| d / sum |b_i|): for every
sphere pair that does not meet, with gap d (the smallest distance of the sphere surfaces over
the step), every control point of the first segment may move by (d / 2) / sum_i max |b_i|
(the maximum over its interval) without the two pieces meeting; likewise for the second. The
smallest such value over the pair's hierarchy bounds each segment's control points for that
pair. Whatever fraction of the step is taken, the state lies inside the spheres, so the bound
holds from there; a later step may skip the test while the motions of the eight control
points since the bound was made add up to less than it (path length, so the bound also holds
across several steps).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

INITIAL_SPHERES = 4          # spheres per segment at the top of the hierarchy
MAX_DEPTH = 24               # halvings of an interval at most (2^-24 of a segment)


@njit(cache=True)
def _basis(t):
    return (0.5 * (-t + 2 * t * t - t ** 3), 0.5 * (2 - 5 * t * t + 3 * t ** 3),
            0.5 * (t + 4 * t * t - 3 * t ** 3), 0.5 * (-t * t + t ** 3))


@njit(cache=True)
def _dbasis(t):
    return (0.5 * (-1 + 4 * t - 3 * t * t), 0.5 * (-10 * t + 9 * t * t),
            0.5 * (1 + 8 * t - 9 * t * t), 0.5 * (-2 * t + 3 * t * t))


# parameters inside [0, 1] where a basis function has an extreme
_B_EXTREMES = ((1.0 / 3.0, 1.0), (0.0, 0.0), (1.0, 1.0), (0.0, 2.0 / 3.0))


@njit(cache=True)
def _max_abs_basis(s1, s2, out):
    """out[i] = max over [s1, s2] of |b_i|."""
    a = _basis(s1)
    b = _basis(s2)
    for i in range(4):
        out[i] = max(abs(a[i]), abs(b[i]))
    for i in range(4):
        for c in _B_EXTREMES[i]:
            if s1 < c < s2:
                v = _basis(c)[i]
                out[i] = max(out[i], abs(v))


@njit(cache=True)
def _curve(P, s, out):
    """out (3,) = the curve point at s of the segment with control points P (4, 3)."""
    b = _basis(s)
    for k in range(3):
        out[k] = b[0] * P[0, k] + b[1] * P[1, k] + b[2] * P[2, k] + b[3] * P[3, k]


@njit(cache=True)
def _bezier(P, s1, s2, out):
    """out (4, 3) = the Bezier points of the curve over [s1, s2] (its convex hull holds it)."""
    h = (s2 - s1) / 3.0
    b1 = _basis(s1)
    b2 = _basis(s2)
    d1 = _dbasis(s1)
    d2 = _dbasis(s2)
    for k in range(3):
        p1 = b1[0] * P[0, k] + b1[1] * P[1, k] + b1[2] * P[2, k] + b1[3] * P[3, k]
        p2 = b2[0] * P[0, k] + b2[1] * P[1, k] + b2[2] * P[2, k] + b2[3] * P[3, k]
        v1 = d1[0] * P[0, k] + d1[1] * P[1, k] + d1[2] * P[2, k] + d1[3] * P[3, k]
        v2 = d2[0] * P[0, k] + d2[1] * P[1, k] + d2[2] * P[2, k] + d2[3] * P[3, k]
        out[0, k] = p1
        out[1, k] = p1 + h * v1
        out[2, k] = p2 - h * v2
        out[3, k] = p2


@njit(cache=True)
def _sphere(P0, P1, s1, s2, c0, v, work, mid):
    """The sphere that bounds the curve over [s1, s2] through the whole step: its centre at
    t = 0 into c0 (3,), the centre's velocity into v (3,); returns its radius. P0, P1 (4, 3)
    are the control points at the step's start and end. The curve at any t lies in the hull
    of its Bezier points, which move linearly like the centre, so their largest distance from
    the centre at either end of the step bounds it for the whole step."""
    m = 0.5 * (s1 + s2)
    radius = 0.0
    for end in range(2):
        P = P0 if end == 0 else P1
        _curve(P, m, mid)
        if end == 0:
            for k in range(3):
                c0[k] = mid[k]
        else:
            for k in range(3):
                v[k] = mid[k] - c0[k]
        _bezier(P, s1, s2, work)
        for i in range(4):
            d = 0.0
            for k in range(3):
                d += (work[i, k] - mid[k]) ** 2
            radius = max(radius, np.sqrt(d))
    return radius


@njit(cache=True)
def _closest_in_step(r0, w):
    """(smallest |r0 + t w| over t in [0, 1], the t where it is)."""
    ww = np.dot(w, w)
    t = 0.0
    if ww > 0.0:
        t = min(1.0, max(0.0, -np.dot(r0, w) / ww))
    return np.sqrt(np.sum((r0 + t * w) ** 2)), t


@njit(cache=True)
def _first_meet(r0, w, R):
    """The first t in [0, 1] with |r0 + t w| <= R (0 if already)."""
    c = np.dot(r0, r0) - R * R
    if c <= 0.0:
        return 0.0
    a = np.dot(w, w)
    b = 2.0 * np.dot(r0, w)
    disc = b * b - 4 * a * c
    if a <= 0.0 or disc < 0.0:
        return 1.0
    return max(0.0, min(1.0, (-b - np.sqrt(disc)) / (2 * a)))


@njit(cache=True)
def _test_pair(A0, A1, B0, B1, resolution):
    """(hit, first meeting time of the finest spheres that meet, bound for A's control
    points, bound for B's, sphere pairs tested)."""
    work = np.empty((4, 3))
    mid = np.empty(3)
    ca = np.empty(3)
    va = np.empty(3)
    cb = np.empty(3)
    vb = np.empty(3)
    r0 = np.empty(3)
    w = np.empty(3)
    ba = np.zeros(4)
    cap = INITIAL_SPHERES * INITIAL_SPHERES + 8 * MAX_DEPTH + 8     # depth-first
    stack = np.empty((cap, 4))
    top = 0
    for i in range(INITIAL_SPHERES):
        for j in range(INITIAL_SPHERES):
            stack[top, 0] = i / INITIAL_SPHERES
            stack[top, 1] = (i + 1) / INITIAL_SPHERES
            stack[top, 2] = j / INITIAL_SPHERES
            stack[top, 3] = (j + 1) / INITIAL_SPHERES
            top += 1
    hit = False
    t_hit = 1.0
    bound_a = np.inf
    bound_b = np.inf
    tests = 0
    min_width = 0.5 ** MAX_DEPTH
    while top > 0:
        top -= 1
        s1, s2, s3, s4 = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        ra = _sphere(A0, A1, s1, s2, ca, va, work, mid)
        rb = _sphere(B0, B1, s3, s4, cb, vb, work, mid)
        tests += 1
        for k in range(3):
            r0[k] = ca[k] - cb[k]
            w[k] = va[k] - vb[k]
        dist, _ = _closest_in_step(r0, w)
        gap = dist - ra - rb
        if gap > 0.0:
            _max_abs_basis(s1, s2, ba)
            bound_a = min(bound_a, 0.5 * gap / (ba[0] + ba[1] + ba[2] + ba[3]))
            _max_abs_basis(s3, s4, ba)
            bound_b = min(bound_b, 0.5 * gap / (ba[0] + ba[1] + ba[2] + ba[3]))
            continue
        small_a = ra <= resolution or s2 - s1 <= min_width
        small_b = rb <= resolution or s4 - s3 <= min_width
        if (small_a and small_b) or top + 4 > cap:
            hit = True
            t_hit = min(t_hit, _first_meet(r0, w, ra + rb))
            bound_a = 0.0
            bound_b = 0.0
            continue
        # split the larger sphere (both when alike)
        split_a = not small_a and (small_b or ra >= 0.5 * rb)
        split_b = not small_b and (small_a or rb >= 0.5 * ra)
        ma = 0.5 * (s1 + s2)
        mb = 0.5 * (s3 + s4)
        for ia in range(2 if split_a else 1):
            lo_a = (s1 if ia == 0 else ma) if split_a else s1
            hi_a = (ma if ia == 0 else s2) if split_a else s2
            for ib in range(2 if split_b else 1):
                stack[top, 0] = lo_a
                stack[top, 1] = hi_a
                stack[top, 2] = (s3 if ib == 0 else mb) if split_b else s3
                stack[top, 3] = (mb if ib == 0 else s4) if split_b else s4
                top += 1
    return hit, t_hit, bound_a, bound_b, tests


@njit(cache=True, parallel=True)
def _test_pairs(X, dX, controls, pairs, resolution):
    n = len(pairs)
    hit = np.zeros(n, np.bool_)
    t_hit = np.ones(n)
    bound_a = np.zeros(n)
    bound_b = np.zeros(n)
    tests = np.zeros(n, np.int64)
    for k in prange(n):
        ia = controls[pairs[k, 0]]
        ib = controls[pairs[k, 1]]
        A0 = np.empty((4, 3))
        A1 = np.empty((4, 3))
        B0 = np.empty((4, 3))
        B1 = np.empty((4, 3))
        for i in range(4):
            for c in range(3):
                A0[i, c] = X[ia[i], c]
                A1[i, c] = X[ia[i], c] + dX[ia[i], c]
                B0[i, c] = X[ib[i], c]
                B1[i, c] = X[ib[i], c] + dX[ib[i], c]
        h, t, ea, eb, nt = _test_pair(A0, A1, B0, B1, resolution)
        hit[k] = h
        t_hit[k] = t
        bound_a[k] = ea
        bound_b[k] = eb
        tests[k] = nt
    return hit, t_hit, bound_a, bound_b, tests


def test_pairs(X: np.ndarray, dX: np.ndarray, controls: np.ndarray, pairs: np.ndarray,
               resolution: float):
    """Test segment pairs over one step.

    X, dX: (P, 3) float64 control points at the step's start and their motion in the step;
    controls: (C, 4) int64 control points of each curve segment; pairs: (n, 2) int64 segment
    pairs; resolution: sphere radius (radii) below which meeting spheres count as a
    pull-through. Returns hit (n,) bool, t_hit (n,) first meeting time of the finest spheres
    (1 where none), bound_a, bound_b (n,) safe motion of each segment's control points (0
    after a hit), tests (n,) sphere pairs tested. Runs on numba's thread count (the stage
    sets it with threads.use_free_cores).
    """
    if not len(pairs):
        z = np.zeros(0)
        return np.zeros(0, bool), z, z, z, np.zeros(0, np.int64)
    return _test_pairs(np.ascontiguousarray(X, np.float64),
                       np.ascontiguousarray(dX, np.float64),
                       np.ascontiguousarray(controls, np.int64),
                       np.ascontiguousarray(pairs, np.int64), float(resolution))


def segment_spheres(X: np.ndarray, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centres (C, 3), radii (C,)) of spheres that hold each whole curve segment: centred at
    its middle, through the farthest of its Bezier points."""
    P0, P1, P2, P3 = (X[controls[:, k]] for k in range(4))
    centre = (-P0 + 9 * P1 + 9 * P2 - P3) / 16.0
    bezier = (P1, P1 + (P2 - P0) / 6.0, P2 - (P3 - P1) / 6.0, P2)
    radius = np.max([np.linalg.norm(b - centre, axis=1) for b in bezier], axis=0)
    return centre, radius


def candidate_pairs(X: np.ndarray, dX: np.ndarray, controls: np.ndarray, yarn: np.ndarray,
                    arc: np.ndarray, yarn_length: np.ndarray, closed: np.ndarray,
                    exclusion: float) -> np.ndarray:
    """(n, 2) int64 segment pairs (first < second) whose centre lines could meet in the step:
    their spheres (segment_spheres) come within the largest motion of their control points.
    Consecutive segments (they meet at a joint) and segments of one yarn less than
    ``exclusion`` radii of rest length apart (``arc``: (C,) rest arc length at each segment's
    start, per yarn) are left out. A k-d tree, never all pairs.

    yarn: (C,) int64 each segment's yarn; yarn_length: (Y,); closed: (Y,) bool."""
    from scipy.spatial import cKDTree

    if not len(controls):
        return np.zeros((0, 2), np.int64)
    centre, radius = segment_spheres(X, controls)
    motion = np.linalg.norm(dX, axis=1)[controls].max(axis=1)
    reach = radius + motion
    pairs = cKDTree(centre).query_pairs(2 * float(reach.max()), output_type="ndarray")
    if not len(pairs):
        return np.zeros((0, 2), np.int64)
    a, b = pairs[:, 0], pairs[:, 1]
    near = np.linalg.norm(centre[a] - centre[b], axis=1) <= reach[a] + reach[b]
    gap = np.abs(arc[a] - arc[b])
    gap = np.where(closed[yarn[a]], np.minimum(gap, yarn_length[yarn[a]] - gap), gap)
    joined = (controls[a, 2] == controls[b, 1]) | (controls[b, 2] == controls[a, 1])
    keep = near & ~joined & ((yarn[a] != yarn[b]) | (gap >= exclusion))
    return np.sort(pairs[keep], axis=1).astype(np.int64)
