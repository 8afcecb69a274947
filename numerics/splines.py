"""Uniform Catmull-Rom curves (the yarn centre lines of the paper and of BCC's ``C0`` type).

Segment i of a curve through control points P runs from P[i] to P[i+1] and is
C(t) = ((2 P1) + (P2 - P0) t + (2 P0 - 5 P1 + 4 P2 - P3) t^2 + (3 P1 - P0 - 3 P2 + P3) t^3) / 2
with (P0, P1, P2, P3) = (P[i-1], P[i], P[i+1], P[i+2]), t in [0, 1): it passes through its
control points and is C1. A closed curve of n points has n segments (indices wrap). An open
curve uses its first and last points as phantom end points (as BCC readers do): n points give
n - 3 segments from P[1] to P[n-2], so it needs at least 4.
"""

from __future__ import annotations

import numpy as np

MIN_OPEN_POINTS = 4
# the largest sum of |basis weight| over a segment (at t = 1/2): a curve point moves at most
# this times the largest motion of its segment's control points
BASIS_ABS_SUM = 1.25


def segment_count(n: int, closed: bool) -> int:
    """Segments of a curve of n control points."""
    return n if closed else max(n - 3, 0)


def sample(points: np.ndarray, closed: bool, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """(samples (S, 3), parameter (S,)) of one curve: per_segment points per segment, plus the
    end point of an open curve; the parameter is the control-point index plus t (so
    floor(parameter) names the segment's first control point).

    points: (n, 3) float64; closed: wraps; per_segment >= 1.
    """
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n < (1 if closed else MIN_OPEN_POINTS):
        raise ValueError(f"a {'closed' if closed else 'open'} Catmull-Rom curve needs at least "
                         f"{1 if closed else MIN_OPEN_POINTS} control points, this one has {n}")
    m = segment_count(n, closed)
    first = 0 if closed else 1
    seg = np.repeat(np.arange(m) + first, per_segment)
    t = np.tile(np.arange(per_segment) / per_segment, m)
    if not closed:
        seg = np.append(seg, n - 3)
        t = np.append(t, 1.0)
    idx = (seg[:, None] + np.arange(-1, 3)[None, :]) % n
    p0, p1, p2, p3 = (p[idx[:, k]] for k in range(4))
    tt = t[:, None]
    out = 0.5 * (2 * p1 + (p2 - p0) * tt + (2 * p0 - 5 * p1 + 4 * p2 - p3) * tt ** 2
                 + (3 * p1 - p0 - 3 * p2 + p3) * tt ** 3)
    return out, seg + t


def tangent(points: np.ndarray, closed: bool, parameter: np.ndarray) -> np.ndarray:
    """(S, 3) derivative dC/dt at the given parameters (as ``sample`` returns them)."""
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    par = np.asarray(parameter, dtype=np.float64)
    seg = np.minimum(np.floor(par).astype(np.int64), (n - 1 if closed else n - 3))
    t = (par - seg)[:, None]
    idx = (seg[:, None] + np.arange(-1, 3)[None, :]) % n
    p0, p1, p2, p3 = (p[idx[:, k]] for k in range(4))
    return 0.5 * ((p2 - p0) + 2 * (2 * p0 - 5 * p1 + 4 * p2 - p3) * t
                  + 3 * (3 * p1 - p0 - 3 * p2 + p3) * t ** 2)


# Uniform cubic B-splines (Mitsuba's ``bsplinecurve``, Embree's round B-spline curves): segment
# i of a B-spline with control points B is B(t) = [1 t t^2 t^3] BSPLINE_BASIS B[i:i+4].
BSPLINE_BASIS = np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]) / 6.0
CATMULL_ROM_BASIS = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1],
                                     [-1, 3, -3, 1]], dtype=np.float64)
# BSPLINE_BASIS^-1 CATMULL_ROM_BASIS: the 4 B-spline control points of one Catmull-Rom segment
# (rows sum to 1, so the conversion commutes with moving and rotating the curve)
CR_TO_BSPLINE = np.array([[7, -4, 5, -2], [-2, 11, -4, 1], [1, -4, 11, -2],
                          [-2, 5, -4, 7]], dtype=np.float64) / 6.0


def _segment_indices(n: int, closed: bool) -> np.ndarray:
    """(m, 4) indices (P0, P1, P2, P3) of each segment's control points, in ``sample``'s order."""
    first = 0 if closed else 1
    start = np.arange(segment_count(n, closed)) + first
    return (start[:, None] + np.arange(-1, 3)[None, :]) % max(n, 1)


def bspline_segments(points: np.ndarray, closed: bool) -> np.ndarray:
    """(m, 4, d) uniform cubic B-spline control points, 4 per Catmull-Rom segment, each 4 a
    curve of one segment that is exactly that segment (the same cubic over t in [0, 1]).

    A C1 Catmull-Rom curve is not C2, so no single B-spline control polygon reproduces it;
    one 4-point B-spline per segment does, and consecutive ones meet with equal position and
    tangent. points: (n, d) float64 (d = 3 for positions, any d works); closed as in ``sample``.
    """
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n < (1 if closed else MIN_OPEN_POINTS):
        raise ValueError(f"a {'closed' if closed else 'open'} Catmull-Rom curve needs at least "
                         f"{1 if closed else MIN_OPEN_POINTS} control points, this one has {n}")
    return np.einsum("jk,mk...->mj...", CR_TO_BSPLINE, p[_segment_indices(n, closed)])


def linear_bspline_segments(values: np.ndarray, closed: bool) -> np.ndarray:
    """(m, 4) B-spline control values, per Catmull-Rom segment, of the value that runs linearly
    from the segment's first control point to its second (the yarn radius, as the VTK tubes
    take it): (2 v1 - v2, v1, v2, 2 v2 - v1), a uniform cubic B-spline being exact on lines.

    values: (n,) float64 per control point. Negative entries appear where a value more than
    doubles over one segment."""
    v = np.asarray(values, dtype=np.float64)
    idx = _segment_indices(len(v), closed)
    v1, v2 = v[idx[:, 1]], v[idx[:, 2]]
    return np.stack([2 * v1 - v2, v1, v2, 2 * v2 - v1], axis=1)


def bspline_at(control: np.ndarray, parameter: np.ndarray, closed: bool) -> np.ndarray:
    """(S, d) points of per-segment B-splines (as ``bspline_segments`` gives them) at the
    parameters ``sample`` returns (control-point index plus t; an open curve's end point is
    its last segment at t = 1).

    control: (m, 4, d); parameter: (S,)."""
    c = np.asarray(control, dtype=np.float64)
    par = np.asarray(parameter, dtype=np.float64)
    first = 0 if closed else 1
    seg = np.clip(np.floor(par).astype(np.int64) - first, 0, len(c) - 1)
    t = par - (seg + first)
    power = np.stack([np.ones_like(t), t, t * t, t ** 3], axis=1)
    return np.einsum("sk,kj,sj...->s...", power, BSPLINE_BASIS, c[seg])
