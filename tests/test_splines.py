"""Uniform Catmull-Rom curves: they pass through their control points, are C1 at every joint,
close up, and refuse curves too short to have a segment."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics.splines import sample, segment_count, tangent


def circle(n: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a), 0.1 * a], axis=1)


@pytest.mark.parametrize("closed", [False, True])
def test_interpolates_and_is_c1(closed):
    p = circle(9)
    pts, par = sample(p, closed, 8)
    assert len(pts) == segment_count(9, closed) * 8 + (0 if closed else 1)
    joints = np.flatnonzero(np.isclose(par, np.round(par)))
    for j in joints:
        assert np.allclose(pts[j], p[int(round(par[j])) % 9])          # through its points
    k = np.round(par[joints[1:-1]]).astype(float)
    eps = 1e-7
    left = tangent(p, closed, k - eps)
    right = tangent(p, closed, k + eps)
    assert np.allclose(left, right, atol=1e-5)                          # C1 at the joints
    if closed:
        last = tangent(p, True, np.array([9 - eps]))
        first = tangent(p, True, np.array([0.0]))
        assert np.allclose(last, first, atol=1e-5)


def test_a_straight_line_stays_straight_and_evenly_paced():
    p = np.stack([np.arange(6.0), np.zeros(6), np.zeros(6)], axis=1)
    pts, _ = sample(p, False, 4)
    assert np.allclose(pts[:, 1:], 0) and np.allclose(np.diff(pts[:, 0]), 0.25)


def test_too_short_curves_are_refused():
    with pytest.raises(ValueError, match="at least 4"):
        sample(circle(3), False, 4)


def test_basis_abs_sum_bounds_how_far_a_curve_point_moves():
    """BASIS_ABS_SUM is the largest sum of |Catmull-Rom weight| over a segment: moving every
    control point by at most 1 moves a curve point by at most that, and by that at t = 1/2."""
    from stitchmesh.numerics.splines import BASIS_ABS_SUM

    t = np.linspace(0, 1, 10001)
    w = 0.5 * np.abs(np.stack([-t + 2 * t ** 2 - t ** 3, 2 - 5 * t ** 2 + 3 * t ** 3,
                               t + 4 * t ** 2 - 3 * t ** 3, -t ** 2 + t ** 3]))
    assert w.sum(axis=0).max() == pytest.approx(BASIS_ABS_SUM, abs=1e-12)
