"""remesh's shape check (issue 29 item 5): the two-sided Hausdorff distance between the input
and the knitted surface (stages/remesh/shape_check.py), a warning naming the feature smaller
than the faces where it passes 1 % of the diagonal, none on a smooth mesh within it; the
branch-and-bound distance against the plain sampled one; the command's warning on stderr and
in the file."""

from __future__ import annotations

import json

import h5py
import numpy as np

from conftest import run_tool, write_obj
from stitchmesh.numerics import garment_shapes, generators, triangles
from stitchmesh.numerics.surface_distance import (closest_on_triangles, farthest_point,
                                                  hausdorff, sampled)
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.remesh.kernel import prepare, remesh
from stitchmesh.stages.remesh.shape_check import TOLERANCE, check_shape, stitch_proxy

SIZE = (0.006, 0.005)
BUMP_AT = np.array([0.1, 0.08, 0.0])           # on the tube's side, at angle 0
TIP = BUMP_AT + [0.01, 0.0, 0.0]               # the tip of bumped_tube()'s bump


def bumped_tube(height: float = 0.01):
    """An open tube of radius 0.1 m, 0.16 m tall (faces 2 x 2 mm), with a round bump
    ``height`` high and 6 mm wide (sigma) pushed out at BUMP_AT: its tip bends with a radius
    of sigma^2 / height = 3.6 mm, under a 5 mm stitch."""
    v, o, c = generators.tube(0.1, 0.16, segments=320, rings=80)
    r = np.linalg.norm(v - BUMP_AT, axis=1)
    radial = v * [1, 0, 1] / np.linalg.norm(v * [1, 0, 1], axis=1, keepdims=True)
    v = v + radial * (height * np.exp(-r ** 2 / (2 * 0.006 ** 2)))[:, None]
    return v, o, c


def checked(v, o, c, seeds, size):
    r = remesh(v, o, c, dict(stage_defaults("remesh"), seeds=seeds), size)
    T, parent, _ = prepare(v, o, c)
    return check_shape(v, T, parent, r.mesh.vertices, r.mesh.face_offsets, r.mesh.face_vertices,
                       size, (4, 3))


def test_a_bump_under_a_stitch_is_named_where_it_is():
    check = checked(*bumped_tube(), [{"lowest": "y"}], SIZE)
    assert check.over and check.ratio > TOLERANCE
    assert np.linalg.norm(check.point - TIP) < 0.01              # the place: on the bump
    assert np.linalg.norm(check.vertex_point - TIP) < 0.01       # the feature: the bump
    assert check.feature == "radius" and check.feature_size < min(SIZE)
    assert 0.003 < check.distance < 0.0115       # a part of the bump's height, at most all
    message = check.message("m")
    assert f"vertex {check.vertex}" in message and "under a stitch" in message
    assert check.suggested[0] < SIZE[0] and check.suggested[1] < SIZE[1]


def test_the_smooth_tube_is_within_one_percent_and_gets_no_warning():
    check = checked(*bumped_tube(0.0), [{"lowest": "y"}], SIZE)
    assert not check.over and check.ratio < TOLERANCE
    assert check.distance + check.bound < TOLERANCE * check.diagonal     # proven within


def test_the_capped_cylinder_names_the_sharp_rim_of_a_cap():
    v, o, c = garment_shapes.capped_cylinder()
    check = checked(v, o, c, [{"lowest": "y"}], (0.0071, 0.0059))
    assert check.over and check.feature == "sharp edge" and check.feature_size > 80
    x, y, z = check.vertex_point
    assert abs(np.hypot(x, z) - 0.05) < 1e-6 and min(abs(y), abs(y - 0.15)) < 1e-6
    assert 0.025 < check.ratio < 0.035        # garment_suite_bench measures 3.09 % tessellated


def test_the_plush_toys_small_part_is_named_as_a_bend_tighter_than_a_stitch():
    v, o, c = garment_shapes.plush_toy()
    check = checked(v, o, c, [{"point": [0.0, 0.24, 0.0]}], (0.0087, 0.0072))
    assert check.over and 0.04 < check.ratio < 0.055           # the bench: 4.65 %
    assert check.feature == "radius" and check.feature_size < 0.0072


def test_the_check_does_not_depend_on_the_units():
    """The work is done in remesh's unit frame: a power-of-two scale changes no bit of the
    ratio, and 1e-300 still measures (the command test of test_remesh_bounds writes rows)."""
    v, o, c = garment_shapes.capped_cylinder()
    base = checked(v, o, c, [{"lowest": "y"}], (0.0071, 0.0059))
    for s in (2.0 ** -900, 1024.0):
        scaled = checked(v * s, o, c, [{"lowest": "y"}], (0.0071 * s, 0.0059 * s))
        assert scaled.ratio == base.ratio and scaled.vertex == base.vertex
        assert np.allclose(scaled.point, base.point * s, rtol=1e-12, atol=0)


def test_the_proxy_of_a_bent_quad_lies_on_its_corners_patch_and_a_flat_face_is_a_fan():
    """A quad folded along its diagonal: the proxy's points stay inside the corners' box and
    pass through the corners; a face of no area gives its (flat) fan, finite."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.4], [0, 1, 0], [2, 0, 0], [3, 0, 0],
                  [4, 0, 0], [5, 0, 0]], float)
    offsets, corners = np.array([0, 4, 8]), np.arange(8)
    X, T, face = stitch_proxy(V, offsets, corners, 0.1)
    first = X[np.unique(T[face == 0])]
    assert (first.min(axis=0) >= -1e-12).all()
    assert (first.max(axis=0) <= np.array([1, 1, 0.4]) + 1e-12).all()
    assert all(np.linalg.norm(first - p, axis=1).min() < 1e-12 for p in V[:4])
    flat = X[np.unique(T[face == 1])]
    assert np.isfinite(flat).all() and np.abs(flat[:, 1:]).max() < 1e-12
    assert np.linalg.norm(flat[:, None] - V[4:][None], axis=2).min(axis=0).max() < 1e-12


def test_closest_points_on_triangles_are_the_nearest_of_a_dense_sampling():
    rng = np.random.default_rng(3)
    A, B, C = rng.normal(size=(3, 300, 3))
    P = 2 * rng.normal(size=(300, 3))
    Q = closest_on_triangles(P, A, B, C)
    u = np.linspace(0, 1, 151)
    a, b = np.meshgrid(u, u)
    keep = a + b <= 1
    a, b = a[keep], b[keep]
    for i in range(300):
        S = A[i] + a[:, None] * (B[i] - A[i]) + b[:, None] * (C[i] - A[i])
        dense = np.linalg.norm(S - P[i], axis=1).min()
        exact = np.linalg.norm(Q[i] - P[i])
        assert exact <= dense + 1e-12 and dense - exact < 0.02


def test_branch_and_bound_agrees_with_the_dense_sampled_distance():
    """Two ellipsoids of different shape: the bounded value and the sampled Hausdorff (which
    is within its spacing of the true one) agree to the sum of their bounds."""
    v1, o1, c1 = generators.ellipsoid(0.1, 0.15, 0.1, segments=32)
    v2, o2, c2 = generators.ellipsoid(0.11, 0.14, 0.09, segments=24)
    T1, _ = triangles.fan_triangulate(o1, c1)
    T2, _ = triangles.fan_triangulate(o2, c2)
    spacing = 0.0015
    dense = hausdorff(v1, T1, v2, T2, spacing)
    one = farthest_point(v1, T1, sampled(v2, T2, 0.004), 0.0002, 0.005)
    two = farthest_point(v2, T2, sampled(v1, T1, 0.004), 0.0002, 0.005)
    ours = max(one.distance, two.distance)
    bound = max(one.bound, two.bound)
    assert ours - spacing <= dense <= ours + bound + spacing
    assert 0.005 < ours < 0.02


def test_the_command_warns_on_stderr_and_in_the_file_and_exits_0(tmp_path):
    obj = write_obj(str(tmp_path / "bumped.obj"), *bumped_tube())
    out = str(tmp_path / "remesh.h5")
    res = run_tool("stitchmesh-remesh", obj, "-o", out, "--stitch-size", *map(str, SIZE))
    assert res.returncode == 0, res.stderr
    warning = [line for line in res.stderr.splitlines() if "WARNING: shape:" in line]
    assert len(warning) == 1 and "smaller stitch_size" in warning[0]
    with h5py.File(out, "r") as fh:
        recorded = fh.attrs["remesh_shape_warning"]
        figures = json.loads(fh.attrs["remesh_shape"])
    recorded = recorded.decode() if isinstance(recorded, bytes) else recorded
    assert recorded in warning[0]
    assert figures["over"] and figures["ratio"] > TOLERANCE
    assert np.linalg.norm(np.array(figures["point"]) - TIP) < 0.01
    info = run_tool("stitchmesh-info", out)
    assert info.returncode == 0, info.stderr


def test_the_command_records_the_figures_but_no_warning_within_one_percent(tmp_path):
    obj = write_obj(str(tmp_path / "tube.obj"), *bumped_tube(0.0))
    out = str(tmp_path / "remesh.h5")
    res = run_tool("stitchmesh-remesh", obj, "-o", out, "--stitch-size", *map(str, SIZE))
    assert res.returncode == 0, res.stderr
    assert "WARNING" not in res.stderr and "shape: the stitches lie within" in res.stderr
    with h5py.File(out, "r") as fh:
        assert "remesh_shape_warning" not in fh.attrs
        assert not json.loads(fh.attrs["remesh_shape"])["over"]
