"""Catmull-Rom to B-spline conversion (Mitsuba's bsplinecurve): the per-segment B-splines are
the Catmull-Rom curve itself, evaluated with the B-spline basis by our own code, to 1e-9."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics.splines import (bspline_at, bspline_segments, linear_bspline_segments,
                                         sample, segment_count)


def wiggly(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a), 0.3 * np.sin(3 * a)], axis=1) + 0.2 * rng.random((n, 3))


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("n", [4, 5, 17])
def test_per_segment_bsplines_are_the_catmull_rom_curve(closed, n):
    p = wiggly(n, n) * 1000.0 + 3.0               # mm-size scale and an offset: still exact
    ref, par = sample(p, closed, 16)
    control = bspline_segments(p, closed)
    assert control.shape == (segment_count(n, closed), 4, 3)
    got = bspline_at(control, par, closed)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(p).max()


def test_consecutive_segments_meet_with_equal_tangents():
    control = bspline_segments(wiggly(9, 1), True)
    end = (control[:, 0] + 4 * control[:, 1] + control[:, 2]) / 6      # B(0)
    tan0 = (control[:, 2] - control[:, 0]) / 2                          # B'(0)
    tan1 = (control[:, 3] - control[:, 1]) / 2                          # B'(1)
    fin = (control[:, 1] + 4 * control[:, 2] + control[:, 3]) / 6      # B(1)
    assert np.allclose(fin, np.roll(end, -1, axis=0), atol=1e-12)
    assert np.allclose(tan1, np.roll(tan0, -1, axis=0), atol=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_radius_runs_linearly_between_control_points(closed):
    r = np.array([1.0, 1.5, 1.2, 1.8, 1.1, 1.3])
    _, par = sample(np.zeros((6, 3)), closed, 8)
    got = bspline_at(linear_bspline_segments(r, closed)[:, :, None], par, closed)[:, 0]
    i = np.floor(par).astype(int)
    i = np.minimum(i, len(r) - 2) if not closed else i
    t = par - i
    want = (1 - t) * r[i % 6] + t * r[(i + 1) % 6]
    assert np.abs(got - want).max() <= 1e-12


def test_too_short_open_curves_are_refused():
    with pytest.raises(ValueError, match="at least 4"):
        bspline_segments(wiggly(3, 0), False)
