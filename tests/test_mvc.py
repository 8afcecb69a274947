"""Mean value coordinates: reproduction, partition of unity, Lagrange and edge properties."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics.mvc import mean_value_coordinates, polygon_plane_coordinates

SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
PENTAGON = np.array([[0, 0], [0.5, -0.1], [1, 0], [1, 1], [0, 1]], float)
L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)


@pytest.mark.parametrize("poly", [SQUARE, PENTAGON, L_SHAPE, SQUARE[::-1]])
def test_reproduction_and_partition_of_unity(poly):
    rng = np.random.default_rng(1)
    pts = rng.random((500, 2)) * 0.98 + 0.01
    if poly is L_SHAPE:
        pts = pts * 2
        pts = pts[~((pts[:, 0] > 1) & (pts[:, 1] > 1))]
    w = mean_value_coordinates(poly, pts)
    assert np.allclose(w.sum(axis=1), 1, atol=1e-12)
    assert np.allclose(w @ poly, pts, atol=1e-12)
    if poly is not L_SHAPE:  # convex: all weights positive inside
        assert (w > 0).all()


def test_vertices_and_edges_are_exact():
    w = mean_value_coordinates(PENTAGON, PENTAGON)
    assert np.allclose(w, np.eye(5))
    mid = 0.25 * PENTAGON[2] + 0.75 * PENTAGON[3]
    w = mean_value_coordinates(PENTAGON, mid[None])[0]
    assert np.allclose(w, [0, 0, 0.25, 0.75, 0])


def test_weights_are_continuous_up_to_the_border():
    near = np.array([[0.5, 1e-9], [1 - 1e-9, 0.5]])
    on = np.array([[0.5, 0.0], [1.0, 0.5]])
    assert np.allclose(mean_value_coordinates(SQUARE, near), mean_value_coordinates(SQUARE, on), atol=1e-7)


def test_plane_coordinates_keep_shape_and_orientation():
    rot = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    if np.linalg.det(rot) < 0:
        rot[:, 0] *= -1
    p3 = np.hstack([PENTAGON, np.zeros((5, 1))]) @ rot.T + [1, 2, 3]
    uv = polygon_plane_coordinates(p3)
    d = lambda x: np.linalg.norm(x[:, None] - x[None], axis=2)
    assert np.allclose(d(uv), d(PENTAGON))
    signed = 0.5 * np.sum(uv[:, 0] * np.roll(uv[:, 1], -1) - np.roll(uv[:, 0], -1) * uv[:, 1])
    assert signed > 0
