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

INITIAL_SPHERES = 2          # spheres per segment at the top of the hierarchy
MAX_DEPTH = 24               # halvings of an interval at most (2^-24 of a segment)


@njit(cache=True)
def _basis(t):
    return (0.5 * (-t + 2 * t * t - t ** 3), 0.5 * (2 - 5 * t * t + 3 * t ** 3),
            0.5 * (t + 4 * t * t - 3 * t ** 3), 0.5 * (-t * t + t ** 3))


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
def _coefficients(P, out):
    """out (4, 3): the segment of control points P (4, 3) as c0 + c1 s + c2 s^2 + c3 s^3."""
    for k in range(3):
        p0, p1, p2, p3 = P[0, k], P[1, k], P[2, k], P[3, k]
        out[0, k] = p1
        out[1, k] = 0.5 * (p2 - p0)
        out[2, k] = 0.5 * (2 * p0 - 5 * p1 + 4 * p2 - p3)
        out[3, k] = 0.5 * (3 * p1 - p0 - 3 * p2 + p3)


@njit(cache=True)
def _sphere(coef, base, s1, s2, c0, v):
    """The sphere that bounds the curve over [s1, s2] through the whole step: its centre at
    t = 0 into c0 (3,), the centre's velocity into v (3,); returns its radius. coef[base] and
    coef[base + 1] (4, 3) are the segment's cubic coefficients (_coefficients) at the step's
    start and end. The
    curve at any t lies in the hull of its four Bezier points over the interval, which move
    linearly like the centre, so their largest distance from the centre at either end of the
    step bounds it for the whole step."""
    m = 0.5 * (s1 + s2)
    h = (s2 - s1) / 3.0
    r2 = 0.0
    for end in range(2):
        e0 = e1 = e2 = e3 = 0.0
        for k in range(3):
            a = coef[base + end, 0, k]
            b = coef[base + end, 1, k]
            c = coef[base + end, 2, k]
            d = coef[base + end, 3, k]
            centre = a + m * (b + m * (c + m * d))
            p1 = a + s1 * (b + s1 * (c + s1 * d))
            p2 = a + s2 * (b + s2 * (c + s2 * d))
            q1 = p1 + h * (b + s1 * (2 * c + 3 * s1 * d))
            q2 = p2 - h * (b + s2 * (2 * c + 3 * s2 * d))
            e0 += (p1 - centre) * (p1 - centre)
            e1 += (q1 - centre) * (q1 - centre)
            e2 += (q2 - centre) * (q2 - centre)
            e3 += (p2 - centre) * (p2 - centre)
            if end == 0:
                c0[k] = centre
            else:
                v[k] = centre - c0[k]
        r2 = max(r2, e0, e1, e2, e3)
    return np.sqrt(r2)


@njit(cache=True)
def _closest_in_step(r0, w):
    """(smallest |r0 + t w| over t in [0, 1], the t where it is); r0, w (3,)."""
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    rw = r0[0] * w[0] + r0[1] * w[1] + r0[2] * w[2]
    t = 0.0
    if ww > 0.0:
        t = min(1.0, max(0.0, -rw / ww))
    x, y, z = r0[0] + t * w[0], r0[1] + t * w[1], r0[2] + t * w[2]
    return np.sqrt(x * x + y * y + z * z), t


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


STACK = INITIAL_SPHERES * INITIAL_SPHERES + 8 * MAX_DEPTH + 8     # depth-first descent


@njit(cache=True)
def _test_pair(A0, A1, B0, B1, resolution, coef, vec, ba, stack):
    """(hit, first meeting time of the finest spheres that meet, bound for A's control
    points, bound for B's, sphere pairs tested). coef (4, 4, 3), vec (6, 3), ba (4,) and
    stack (STACK, 4) are scratch."""
    ca, va, cb, vb, r0, w = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5]
    _coefficients(A0, coef[0])
    _coefficients(A1, coef[1])
    _coefficients(B0, coef[2])
    _coefficients(B1, coef[3])
    cap = stack.shape[0]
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
        ra = _sphere(coef, 0, s1, s2, ca, va)
        rb = _sphere(coef, 2, s3, s4, cb, vb)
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
    chunks = min(n, 64)
    for chunk in prange(chunks):             # scratch allocated once per chunk, not per pair
        A0 = np.empty((4, 3))
        A1 = np.empty((4, 3))
        B0 = np.empty((4, 3))
        B1 = np.empty((4, 3))
        coef = np.empty((4, 4, 3))
        vec = np.empty((6, 3))
        ba = np.empty(4)
        stack = np.empty((STACK, 4))
        for k in range(chunk * n // chunks, (chunk + 1) * n // chunks):
            ia = controls[pairs[k, 0]]
            ib = controls[pairs[k, 1]]
            for i in range(4):
                for c in range(3):
                    A0[i, c] = X[ia[i], c]
                    A1[i, c] = X[ia[i], c] + dX[ia[i], c]
                    B0[i, c] = X[ib[i], c]
                    B1[i, c] = X[ib[i], c] + dX[ib[i], c]
            h, t, ea, eb, nt = _test_pair(A0, A1, B0, B1, resolution, coef, vec, ba, stack)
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


SUB_RADIUS = 1.0            # radii: segments are covered by spheres about this small


@njit(cache=True, parallel=True)
def _sub_spheres(X, controls, first, count, centre, radius):
    """Fill centre (m, 3) and radius (m,) with the static spheres of each segment's count[c]
    equal sub-intervals, from row first[c] on."""
    for c in prange(len(controls)):
        local = np.empty((2, 4, 3))
        P = np.empty((4, 3))
        for i in range(4):
            for k in range(3):
                P[i, k] = X[controls[c, i], k]
        _coefficients(P, local[0])
        local[1] = local[0]                       # a static sphere: both ends alike
        c0 = np.empty(3)
        v = np.empty(3)
        n = count[c]
        for j in range(n):
            radius[first[c] + j] = _sphere(local, 0, j / n, (j + 1) / n, c0, v)
            for k in range(3):
                centre[first[c] + j, k] = c0[k]


def sphere_partition(X: np.ndarray, controls: np.ndarray, target: float = SUB_RADIUS):
    """(count (C,), first (C,), segment (m,)): a segment gets ceil(its whole sphere's radius
    / target) sub-spheres, 1 to 16, from row first[c] on."""
    _, whole = segment_spheres(X, controls)
    count = np.clip(np.ceil(whole / target), 1, 16).astype(np.int64)
    seg = np.repeat(np.arange(len(controls)), count)
    return count, np.r_[0, np.cumsum(count)[:-1]].astype(np.int64), seg


def partition_spheres(X: np.ndarray, controls: np.ndarray, count: np.ndarray,
                      first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centres (m, 3), radii (m,)) of the sub-spheres of a partition (sphere_partition) at X."""
    centre = np.empty((int(count.sum()), 3))
    radius = np.empty(len(centre))
    _sub_spheres(np.ascontiguousarray(X, np.float64), np.ascontiguousarray(controls, np.int64),
                 first, count, centre, radius)
    return centre, radius


def sub_spheres(X: np.ndarray, controls: np.ndarray, target: float = SUB_RADIUS):
    """(segment (m,), centres (m, 3), radii (m,)) of spheres covering every segment, each
    holding a sub-interval of it (centred at its middle, through its farthest Bezier point);
    a segment gets ceil(its whole sphere's radius / target) of them, 1 to 16."""
    count, first, seg = sphere_partition(X, controls, target)
    return (seg, *partition_spheres(X, controls, count, first))


def apart_pairs(a: np.ndarray, b: np.ndarray, controls: np.ndarray, yarn: np.ndarray,
                arc: np.ndarray, yarn_length: np.ndarray, closed: np.ndarray,
                exclusion: float) -> np.ndarray:
    """(n,) bool: segment pairs (a, b) that may pull through each other: not the same or
    consecutive segments, and of different yarns or ``exclusion`` radii of rest length apart
    along one (closed yarns wrap)."""
    return _apart(np.ascontiguousarray(a, np.int64), np.ascontiguousarray(b, np.int64),
                  np.ascontiguousarray(controls, np.int64), np.ascontiguousarray(yarn, np.int64),
                  np.ascontiguousarray(arc, np.float64),
                  np.ascontiguousarray(yarn_length, np.float64),
                  np.ascontiguousarray(closed, np.bool_), float(exclusion))


@njit(cache=True, parallel=True)
def _apart(a, b, controls, yarn, arc, yarn_length, closed, exclusion):
    out = np.empty(len(a), np.bool_)
    for k in prange(len(a)):
        i, j = a[k], b[k]
        joined = i == j or controls[i, 2] == controls[j, 1] or controls[j, 2] == controls[i, 1]
        if joined:
            out[k] = False
        elif yarn[i] != yarn[j]:
            out[k] = True
        else:
            gap = abs(arc[i] - arc[j])
            if closed[yarn[i]]:
                gap = min(gap, yarn_length[yarn[i]] - gap)
            out[k] = gap >= exclusion
    return out


def candidate_pairs(X: np.ndarray, dX: np.ndarray, controls: np.ndarray, yarn: np.ndarray,
                    arc: np.ndarray, yarn_length: np.ndarray, closed: np.ndarray,
                    exclusion: float, margin: float = 0.0) -> np.ndarray:
    """(n, 2) int64 segment pairs (first < second) whose centre lines could meet in the step:
    spheres covering them (sub_spheres) come within 1.25 times the largest motion of their
    control points (how far a curve point can move) plus ``margin`` (radii; a yarn diameter
    gives the paper's broad phase: every pair in contact at the start of the step). Consecutive segments (they meet at a joint) and segments of one yarn less than
    ``exclusion`` radii of rest length apart (``arc``: (C,) rest arc length at each segment's
    start, per yarn) are left out. A spatial grid over the small spheres, never all pairs.

    yarn: (C,) int64 each segment's yarn; yarn_length: (Y,); closed: (Y,) bool."""
    from stitchmesh.numerics.spatial_grid import pairs_within

    if not len(controls):
        return np.zeros((0, 2), np.int64)
    seg, centre, radius = sub_spheres(X, controls)
    from stitchmesh.numerics.splines import BASIS_ABS_SUM

    motion = BASIS_ABS_SUM * np.linalg.norm(dX, axis=1)[controls].max(axis=1)
    reach = radius + motion[seg] + 0.5 * margin
    # sub-spheres of one yarn closer than the exclusion along it never make a pair: leave
    # them out in the search (they are most of the near pairs)
    period = np.where(closed, yarn_length, 0.0)
    start_arc = arc[seg]
    pairs = pairs_within(centre, 2 * float(reach.max()), yarn[seg], start_arc, period,
                         max(exclusion * (1 - 1e-9), 1e-12))
    if not len(pairs):
        return np.zeros((0, 2), np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    near = np.linalg.norm(centre[i] - centre[j], axis=1) <= reach[i] + reach[j]
    a, b = seg[i[near]], seg[j[near]]
    C = len(controls)
    key = np.unique(np.minimum(a, b) * C + np.maximum(a, b))
    a, b = key // C, key % C
    ab = np.stack([a, b], axis=1)
    keep = apart_pairs(a, b, controls, yarn, arc, yarn_length, closed, exclusion)
    return ab[keep].astype(np.int64)


@njit(cache=True, parallel=True)
def _reaching(centre, reach, pairs):
    """(n,) bool: sphere pairs whose centres lie within the sum of their reaches."""
    n = len(pairs)
    out = np.zeros(n, np.bool_)
    for k in prange(n):
        i, j = pairs[k, 0], pairs[k, 1]
        d2 = ((centre[i, 0] - centre[j, 0]) ** 2 + (centre[i, 1] - centre[j, 1]) ** 2
              + (centre[i, 2] - centre[j, 2]) ** 2)
        r = reach[i] + reach[j]
        out[k] = d2 <= r * r
    return out


class CandidateList:
    """The detector's broad phase kept as a Verlet list, so the spatial search runs only every
    few steps: small spheres cover every segment (sub_spheres, their partition fixed when the
    list is built), and the list holds the sphere pairs closer than ``width`` then (same
    segment, consecutive segments and pairs within ``exclusion`` along one yarn left out once,
    at the build). A step's candidates are the segment pairs with a listed sphere pair whose
    centres lie within the sum of their reaches, a sphere's reach being its radius + 1.25 x
    the largest motion of its segment's control points + margin / 2 + resolution: so every
    pair whose centre lines can come within 2 x resolution in the step (every pair the narrow
    phase can find) is a candidate. The list holds while no pair can have left it:
    2 x (largest reach + largest centre displacement since the build) <= width; else it is
    rebuilt (width = 2 x the largest reach then + skin)."""

    def __init__(self, controls: np.ndarray, yarn: np.ndarray, arc: np.ndarray,
                 yarn_length: np.ndarray, closed: np.ndarray, exclusion: float,
                 margin: float = 0.0, resolution: float = 0.0, skin: float = 2.0):
        self.controls = np.ascontiguousarray(controls, np.int64)
        self.yarn, self.arc = yarn, arc
        self.yarn_length, self.closed = yarn_length, closed
        self.exclusion, self.margin = float(exclusion), float(margin)
        self.resolution, self.skin = float(resolution), float(skin)
        self.builds = 0
        self._built = None          # (count, first, seg, centre at the build, width)
        self._pairs = np.zeros((0, 2), np.int64)
        self._found = 0             # sphere pairs the last build's search found

    def _spheres(self, X: np.ndarray, count: np.ndarray, first: np.ndarray, seg: np.ndarray):
        return partition_spheres(X, self.controls, count, first)

    def _build(self, X: np.ndarray, motion: np.ndarray) -> None:
        from stitchmesh.numerics.spatial_grid import pairs_within
        from stitchmesh.numerics.splines import BASIS_ABS_SUM

        count, first, seg = sphere_partition(X, self.controls)
        centre, radius = self._spheres(X, count, first, seg)
        reach = (radius + BASIS_ABS_SUM * float(motion.max(initial=0.0)) + 0.5 * self.margin
                 + self.resolution)
        width = 2 * float(reach.max()) + self.skin
        period = np.where(self.closed, self.yarn_length, 0.0)
        pairs = pairs_within(centre, width, self.yarn[seg], self.arc[seg], period,
                             max(self.exclusion * (1 - 1e-9), 1e-12), expected=self._found)
        self._found = len(pairs)
        keep = apart_pairs(seg[pairs[:, 0]], seg[pairs[:, 1]], self.controls, self.yarn,
                           self.arc, self.yarn_length, self.closed, self.exclusion)
        self._pairs = np.ascontiguousarray(pairs[keep])
        self._built = (count, first, seg, centre, width)
        self.builds += 1

    def pairs(self, X: np.ndarray, dX: np.ndarray) -> np.ndarray:
        """(n, 2) int64 segment pairs (first < second, sorted) that are candidates for the
        step dX (P, 3) from X (P, 3)."""
        from stitchmesh.numerics.splines import BASIS_ABS_SUM

        if not len(self.controls):
            return np.zeros((0, 2), np.int64)
        motion = np.linalg.norm(dX, axis=1)[self.controls].max(axis=1)        # (C,)
        for attempt in range(2):
            if self._built is None:
                self._build(X, motion)
            count, first, seg, centre_b, width = self._built
            centre, radius = self._spheres(X, count, first, seg)
            reach = (radius + BASIS_ABS_SUM * motion[seg] + 0.5 * self.margin
                     + self.resolution)
            drift = float(np.sqrt(np.max(np.sum((centre - centre_b) ** 2, axis=1))))
            if 2 * (float(reach.max()) + drift) < width:
                break
            self._built = None                      # a pair may have left the list: rebuild
        near = _reaching(centre, reach, self._pairs)
        a, b = seg[self._pairs[near, 0]], seg[self._pairs[near, 1]]
        C = len(self.controls)
        key = np.unique(np.minimum(a, b) * C + np.maximum(a, b))
        return np.stack([key // C, key % C], axis=1).astype(np.int64)
