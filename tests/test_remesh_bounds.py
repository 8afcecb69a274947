"""remesh at the edges of its input (issue 27, item 9): the result does not depend on the
units (coordinates scaled by 1e-300 or 1e300 remesh as in metres; a power-of-two scale scales
the result exactly), meshes with no size or no area and non-finite coordinates are refused
naming the file and the place, the subdivided size is bounded before any work (a refine
that would pass the limit refused by key with the largest value the mesh takes), and every
long phase stops at a signal: a real SIGTERM sent while the time function is solved stops
the command before the next phase, with exit 143 and nothing left behind."""

from __future__ import annotations

import os
import signal
import subprocess

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import example, given, settings, strategies as st

from conftest import run_tool, tool, write_obj
from stitchmesh import interrupt
from stitchmesh.errors import ConfigError, MeshError
from stitchmesh.numerics import generators, level_cut, triangles
from stitchmesh.numerics.heat_geodesic import (SEPARATE_FROM, cotan_laplacian, lumped_mass,
                                               sparse_solve)
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.remesh import bands, kernel
from stitchmesh.stages.remesh.kernel import remesh

SIZE = (0.006, 0.005)
PARAMS = dict(stage_defaults("remesh"), seeds=[{"lowest": "y"}])


def small_tube():
    """480 triangles (240 quads), 0.1 tall: 7 rows of faces at the default stitch size."""
    return generators.tube(0.05, 0.1, segments=24, rings=10)


def jittered_tube():
    """small_tube with its vertices moved up to about a millimetre at random (no two
    choices tie, as they do on the perfectly round tube, where rounding picks the seam)."""
    v, o, c = small_tube()
    return v + np.random.default_rng(1).normal(scale=1e-3, size=v.shape), o, c


@pytest.fixture(scope="module")
def reference():
    v, o, c = small_tube()
    return remesh(v, o, c, PARAMS, SIZE)


@pytest.fixture(scope="module")
def jittered_reference():
    v, o, c = jittered_tube()
    return remesh(v, o, c, PARAMS, SIZE)


def scaled(v, o, c, s: float, params=PARAMS):
    return remesh(v * s, o, c, params, (SIZE[0] * s, SIZE[1] * s))


# -- units -----------------------------------------------------------------------------------

@settings(max_examples=8, deadline=None)
@given(exponent=st.integers(-990, 990))
def test_scaling_the_input_by_a_power_of_two_scales_the_result_exactly(reference, exponent):
    s = float(np.ldexp(1.0, exponent))
    v, o, c = small_tube()
    r = scaled(v, o, c, s)
    assert (r.mesh.face_vertices == reference.mesh.face_vertices).all()
    assert (r.mesh.edge_label == reference.mesh.edge_label).all()
    assert (r.mesh.vertices == reference.mesh.vertices * s).all()
    assert (r.time == reference.time * s).all()


@pytest.mark.parametrize("s", [1e-300, 1e-3, 7.3, 1e3, 1e300])
def test_scaling_the_input_by_any_factor_scales_the_result(jittered_reference, s):
    """The issue's 1e-300 raised 'Factor is exactly singular'; 1e300 refused the stitch size
    (the diagonal overflowed). The same rows and faces, the vertices scaled to rounding."""
    v, o, c = jittered_tube()
    r = scaled(v, o, c, s)
    ref = jittered_reference
    assert r.report == ref.report
    assert (r.mesh.face_vertices == ref.mesh.face_vertices).all()
    np.testing.assert_allclose(r.mesh.vertices / s, ref.mesh.vertices, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.time / s, ref.time, rtol=0, atol=1e-12)


def test_a_seed_point_is_taken_in_the_scene_units():
    v, o, c = jittered_tube()
    params = dict(PARAMS, seeds=[{"point": [0.0, 0.0, 0.05]}])
    base = remesh(v, o, c, params, SIZE)
    s = 1e-300
    params_s = dict(PARAMS, seeds=[{"point": [0.0, 0.0, 0.05 * s]}])
    r = scaled(v, o, c, s, params_s)
    assert r.report == base.report
    np.testing.assert_allclose(r.mesh.vertices / s, base.mesh.vertices, rtol=0, atol=1e-10)


def test_a_mesh_whose_vertices_are_all_at_one_point_is_refused():
    v, o, c = small_tube()
    with pytest.raises(MeshError, match="lie at one point") as info:
        remesh(np.zeros_like(v) + 3.0, o, c, PARAMS, SIZE, path="one.obj")
    assert info.value.path == "one.obj"


def test_a_face_with_no_area_is_refused_by_its_number():
    v, o, c = small_tube()
    v = v.copy()
    a, b, d = c[o[37]:o[37] + 3]
    v[d] = v[a] + 0.5 * (v[b] - v[a])      # face 37's third corner midway along its first side
    with pytest.raises(MeshError, match="no area") as info:
        remesh(v, o, c, PARAMS, SIZE, path="flat.obj")
    assert info.value.element == "face 37"


def test_a_flat_line_of_a_mesh_is_refused():
    v, o, c = small_tube()
    line = np.zeros_like(v)
    line[:, 1] = v[:, 1]                    # every vertex on the y axis
    with pytest.raises(MeshError, match="no area"):
        remesh(line, o, c, PARAMS, SIZE)


@pytest.mark.parametrize("factor", [1e-6, 1e6])
def test_a_stitch_size_far_from_the_mesh_s_units_is_refused(factor):
    """Faces 5,000 times the mesh (the 1e-300 mesh with the stitch size left in metres) and
    a 5,000th of it are both the wrong units."""
    v, o, c = small_tube()
    with pytest.raises(ConfigError, match="diagonal") as info:
        remesh(v, o, c, PARAMS, (SIZE[0] * factor, SIZE[1] * factor))
    assert info.value.element == "key stitch_size"


@pytest.mark.parametrize("size", [(np.inf, 0.005), (np.nan, 0.005)])
def test_a_stitch_size_that_is_not_finite_is_refused(size):
    v, o, c = small_tube()
    with pytest.raises(ConfigError, match="finite") as info:
        remesh(v, o, c, PARAMS, size)
    assert info.value.element == "key stitch_size"


@pytest.mark.parametrize("case, words", [
    ("1e-300", None), ("1e300", "lies beyond"), ("one point", "lie at one point"),
    ("nan", "is not finite"), ("inf", "is not finite")])
def test_the_command_on_degenerate_coordinates_writes_rows_or_refuses_cleanly(tmp_path, case,
                                                                             words):
    """Coordinates of 1e-300 make rows; the mesh reader takes no coordinate beyond 1e9 units
    (schema.MAX_COORDINATE), so 1e300 is refused there, as NaN and inf are."""
    v, o, c = small_tube()
    size = SIZE
    if case in ("1e-300", "1e300"):
        s = float(case)
        v, size = v * s, (SIZE[0] * s, SIZE[1] * s)
    elif case == "one point":
        v = np.ones_like(v)
    else:
        v = v.copy()
        v[5, 2] = float(case)
    obj = write_obj(str(tmp_path / "m.obj"), v, o, c)
    out = tmp_path / "r.h5"
    res = run_tool("stitchmesh-remesh", obj, "-o", str(out), "--stitch-size", repr(size[0]),
                   repr(size[1]))
    assert "Traceback" not in res.stderr
    if words is None:
        assert res.returncode == 0, res.stderr
        assert out.exists()
        return
    assert res.returncode == 2, res.stderr
    assert words in res.stderr and obj in res.stderr
    assert sorted(os.listdir(tmp_path)) == ["m.obj"]


# -- the subdivided size ---------------------------------------------------------------------

def _jittered_mesh(seed: int):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, rng.uniform(0.2, 3.0), n))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    V[:, :2] += rng.uniform(-0.3, 0.3, (n * n, 2)) / n
    V[:, 2] = 0.2 * rng.normal(size=n * n)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(),
                  idx[1:, :-1].ravel())
    flip = rng.random(len(a)) < 0.5                   # either diagonal of each quad
    T = np.concatenate([np.where(flip[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1)),
                        np.where(flip[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))])
    return V, T


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 20), divisions=st.floats(1.0, 40.0))
@example(seed=516108, divisions=4.0)        # halved to the limit exactly: 140 > 128 before
def test_the_bound_on_the_subdivided_size_is_never_below_what_subdivision_makes(seed,
                                                                                divisions):
    V, T = _jittered_mesh(seed)
    longest = float(triangles.edge_lengths(V, T).max()) / divisions
    bound = kernel.refined_bound(V, T, longest)
    Vf, Tf, _ = kernel.refine(V, T, np.arange(len(T)), longest)
    assert len(Tf) <= bound
    # (not stopped by the cap; an edge halved to ``longest`` exactly may round a hair over)
    assert triangles.edge_lengths(Vf, Tf).max() <= longest * (1 + kernel.ROUNDING)


def test_a_refine_past_the_limit_is_refused_before_any_work_naming_the_largest_it_takes(
        monkeypatch):
    """The issue's refine = 50 on a 480-triangle tube (1.97 million triangles, minutes)."""
    v, o, c = small_tube()

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(kernel, "refine", no_work)
    monkeypatch.setattr(kernel, "geodesic_distance", no_work)
    with pytest.raises(ConfigError, match="up to 1,966,080") as info:
        remesh(v, o, c, dict(PARAMS, refine=50.0), SIZE)
    assert info.value.element == "key remesh.refine"
    assert "use refine = 29.1 or less" in info.value.fix


def test_the_largest_refine_named_is_taken_and_a_little_more_is_not():
    v, o, c = small_tube()
    T, _, _ = kernel.prepare(v, o, c)
    face = min(4 * SIZE[0], 3 * SIZE[1])
    best = kernel.largest_refine(v, T, face, kernel.MAX_REFINED)
    assert kernel.check_refined_size(v, T, face, best) <= kernel.MAX_REFINED
    with pytest.raises(ConfigError, match="a run makes at most") as info:
        kernel.check_refined_size(v, T, face, best * 1.01)
    assert info.value.element == "key remesh.refine"


def test_the_command_refuses_the_issue_s_refine_by_key(tmp_path):
    v, o, c = small_tube()
    obj = write_obj(str(tmp_path / "tube.obj"), v, o, c)
    out = tmp_path / "r.h5"
    res = run_tool("stitchmesh-remesh", obj, "-o", str(out), "--stitch-size", "0.006", "0.005",
                   "--set", "refine=50")
    assert res.returncode == 2, res.stderr
    assert "key --set refine" in res.stderr and "use refine = 29.1 or less" in res.stderr
    assert "Traceback" not in res.stderr
    assert sorted(os.listdir(tmp_path)) == ["tube.obj"]


# -- signals ---------------------------------------------------------------------------------

@pytest.fixture
def pending_sigterm():
    """A SIGTERM that arrived (the flag set, as in a stage run) before the call under test."""
    interrupt.install()
    os.kill(os.getpid(), signal.SIGTERM)
    assert interrupt.pending() == signal.SIGTERM
    yield
    interrupt.uninstall()


def _fine_tube():
    v, o, c = generators.tube(0.5, 1.0, segments=150, rings=150)
    T, _ = triangles.fan_triangulate(o, c)
    return v, T


def test_subdivision_stops_at_a_signal(pending_sigterm):
    v, o, c = small_tube()
    T, parent, _ = kernel.prepare(v, o, c)
    with pytest.raises(interrupt.Interrupted):
        kernel.refine(v, T, parent, 1e-3)


def _heat_matrix():
    v, T = _fine_tube()
    assert len(v) >= SEPARATE_FROM                  # solved in a child process
    return sp.diags(lumped_mass(v, T)) - 0.01 * cotan_laplacian(v, T)


def test_a_large_solve_in_a_child_process_gives_the_solution():
    A = _heat_matrix()
    b = np.random.default_rng(0).normal(size=A.shape[0])
    x = sparse_solve(A, b)
    assert np.abs(A @ x - b).max() < 1e-9 * np.abs(b).max()


def test_a_large_solve_stops_at_a_signal(pending_sigterm):
    A = _heat_matrix()
    with pytest.raises(interrupt.Interrupted):
        sparse_solve(A, np.ones(A.shape[0]))


def test_a_singular_system_in_a_child_process_raises_as_splu_does():
    A = _heat_matrix().tolil()
    A[5, :] = 0.0
    with pytest.raises(RuntimeError, match="singular"):
        sparse_solve(A.tocsc(), np.ones(A.shape[0]))


def test_the_level_cut_stops_at_a_signal(pending_sigterm):
    v, T = _fine_tube()
    with pytest.raises(interrupt.Interrupted):
        level_cut.cut_levels(v, T, v[:, 1], np.linspace(0.1, 0.9, 9), 1e-9)


def test_the_bands_stop_at_a_signal():
    v, T = _fine_tube()
    cut = level_cut.cut_levels(v, T, v[:, 1], np.linspace(0.1, 0.9, 9), 1e-9)
    interrupt.install()
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        with pytest.raises(interrupt.Interrupted):
            bands.bands(cut)
    finally:
        interrupt.uninstall()


def test_the_rows_stop_at_a_signal(monkeypatch):
    """A signal that arrives once the bands are found stops the row loop at its next band."""
    v, o, c = small_tube()
    found = kernel.bands

    def then_a_signal(cut):
        out = found(cut)
        os.kill(os.getpid(), signal.SIGTERM)
        return out

    calls = []
    monkeypatch.setattr(kernel, "bands", then_a_signal)
    monkeypatch.setattr(kernel, "_mesh_band", lambda *a: calls.append(1) or "ring")
    interrupt.install()
    try:
        with pytest.raises(interrupt.Interrupted):
            remesh(v, o, c, PARAMS, SIZE)
    finally:
        interrupt.uninstall()
    assert calls == []


def test_sigterm_while_the_time_function_is_solved_stops_the_command(tmp_path):
    """A real SIGTERM, sent once the command logs that the heat method has started on
    185,000 vertices (seconds of factorisation): exit 143 before the level cut starts, no
    output and no temporary file left."""
    v, o, c = small_tube()
    obj = write_obj(str(tmp_path / "tube.obj"), v, o, c)
    out = tmp_path / "r.h5"
    proc = subprocess.Popen([tool("stitchmesh-remesh"), obj, "-o", str(out), "-v",
                             "--stitch-size", "0.006", "0.005", "--set", "refine=20"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "time function: the heat method" in line:
            proc.send_signal(signal.SIGTERM)
            break
    rest = proc.stderr.read()
    proc.wait(timeout=300)
    err = "".join(seen) + rest
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in err
    assert "cutting along" not in err and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["tube.obj"]
