"""Gauss linking numbers (numerics.linking): the Hopf link links once (its sign follows the
orientation), separate or nested-but-unlinked rings not at all, and rings threaded k times
k times."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics.linking import linking_number


def ring(n=64, centre=(0, 0, 0), normal="z", radius=1.0):
    t = 2 * np.pi * np.arange(n) / n
    c, s = radius * np.cos(t), radius * np.sin(t)
    pts = {"z": np.stack([c, s, 0 * t], 1), "y": np.stack([c, 0 * t, s], 1)}[normal]
    return pts + np.asarray(centre, float)


def test_the_hopf_link_links_once_and_orientation_flips_the_sign():
    a, b = ring(), ring(centre=(1, 0, 0), normal="y")
    # these two rings, both counter-clockwise about +z and +y, link with number -1
    assert linking_number(a, b) == pytest.approx(-1.0, abs=1e-6)
    assert linking_number(a, b) == pytest.approx(-linking_number(a, b[::-1]), abs=1e-9)
    assert linking_number(a, b) == pytest.approx(linking_number(b, a), abs=1e-9)


def test_unlinked_rings_do_not_link():
    assert linking_number(ring(), ring(centre=(3, 0, 0), normal="y")) == pytest.approx(0, abs=1e-9)
    assert linking_number(ring(), ring(centre=(0, 0, 1), radius=0.5)) == pytest.approx(0, abs=1e-6)


@pytest.mark.parametrize("turns", [2, 3])
def test_a_curve_that_winds_through_a_ring_k_times_links_k_times(turns):
    """A torus knot-like coil around the ring's core links it ``turns`` times."""
    t = 2 * np.pi * np.arange(400) / 400
    core = ring(200, radius=2.0)
    coil = np.stack([(2 + 0.5 * np.cos(turns * t)) * np.cos(t),
                     (2 + 0.5 * np.cos(turns * t)) * np.sin(t), 0.5 * np.sin(turns * t)], 1)
    assert abs(linking_number(core, coil)) == pytest.approx(turns, abs=1e-6)
