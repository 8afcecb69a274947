"""stitchmesh.fabric: the textile measures of a yarn-model file, on small generated swatches
(stage kernels) and hand-made yarns."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from conftest import ROOT, swatch_yarns
from swatch_builder import yarn_swatch
from stitchmesh import fabric
from stitchmesh.errors import MeshError, SchemaError
from stitchmesh.formats.hdf5 import KIND_YARN, StageFile, provenance
from stitchmesh.numerics import splines
from stitchmesh.numerics.face_quality import vector_areas

SHEET = dict(width=0.06, height=0.048, columns=2, rows=2)      # 12 x 12 stitches of 5 x 4 mm


def stage_file(y, mesh, units: str = "m") -> StageFile:
    return StageFile(KIND_YARN, mesh, provenance("yarn-gen", {}, "test", units), None, y)


@pytest.fixture(scope="module")
def stockinette():
    return yarn_swatch("sheet", SHEET)


@pytest.fixture(scope="module")
def measured(stockinette):
    return fabric.measure_fabric(stage_file(*stockinette))


def test_stockinette_spacing_and_gauge(measured):
    m = measured
    assert abs(m.wale_spacing - 5.0) < 0.02 * 5.0
    assert abs(m.course_spacing - 4.0) < 0.02 * 4.0
    assert abs(m.stitches_per_10cm - 20.0) < 0.4 and abs(m.rows_per_10cm - 25.0) < 0.5
    assert abs(m.width - 60.0) < 0.03 * 60.0 and abs(m.height - 48.0) < 0.03 * 48.0
    assert fabric.gauge_line(m) == (f"{m.stitches_per_10cm:.1f} sts x "
                                    f"{m.rows_per_10cm:.1f} rows / 10 cm")
    assert m.diameter == pytest.approx(2000 * 0.005 / 12, rel=0.2)     # auto radius, mm
    assert m.R == pytest.approx(m.k_c / m.k_w) and m.k_c == pytest.approx(
        m.loop_length / m.course_spacing)
    assert m.diameter < m.thickness < 4 * m.diameter
    assert m.crossings > 0 and m.crossing_distance > 0.5


def test_knit_side_is_where_the_legs_lie_in_front(stockinette):
    """The frame's normal points to the knit side: in yarn-gen's k stitch a loop's legs (its
    points at mid height) lie nearer that side than its head and feet (the top and bottom of
    the loop), which pass behind the neighbouring rows' legs; and it is the stitch mesh's
    front (the side its face normals point to)."""
    y, mesh = stockinette
    origin, frame = fabric.fabric_frame(stage_file(y, mesh))
    X = (y.point_position * 1000.0 - origin) @ frame.T
    front = vector_areas(mesh.vertices, mesh.face_offsets, mesh.face_vertices).sum(axis=0)
    assert float(frame[2] @ front) > 0.99 * np.linalg.norm(front)
    legs, ends = [], []
    lf = fabric.loop_faces(y.point_loop, y.point_face)
    for loop in np.flatnonzero((lf >= 0) & np.isin(mesh.face_row[np.maximum(lf, 0)],
                                                   range(3, 9))):
        P = X[(y.point_loop == loop) & (y.point_face >= 0)]
        h = np.abs(P[:, 1] - P[:, 1].mean())
        legs.append(P[h < 0.25 * h.max(), 2].mean())
        ends.append(P[h > 0.8 * h.max(), 2].mean())
    legs, ends = np.array(legs), np.array(ends)
    assert len(legs) > 50 and (legs > ends + 0.5).all()       # mm: more than half a diameter
    # wales point up the rows, courses along the columns
    cen = np.array([X[y.point_loop == lp].mean(axis=0) for lp in range(len(lf))])
    ok = lf >= 0
    assert np.corrcoef(cen[ok, 1], mesh.face_row[lf[ok]])[0, 1] > 0.95


def test_loop_length_is_the_dense_polyline_arc(stockinette, measured):
    """The median loop length against an independent arc length: numerics.splines samples
    (2000 per segment) summed as a polyline from each loop's first point to the next one's."""
    y, _ = stockinette
    X = y.point_position * 1000.0
    lengths, cents = [], []
    for yi in range(y.n_yarns):
        s, e = y.yarn_offsets[yi], y.yarn_offsets[yi + 1]
        pts, par = splines.sample(X[s:e], bool(y.yarn_closed[yi]), 2000)
        loops = y.point_loop[s:e]
        owner = loops[np.minimum(np.floor(par).astype(np.int64), e - s - 1)]
        steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        for lp in np.unique(loops[1:-1]):
            lengths.append(steps[owner[:-1] == lp].sum())
            cents.append(X[s:e][loops == lp].mean(axis=0))
    lengths, cents = np.array(lengths), np.array(cents)
    inner = ((cents[:, 0] > 12) & (cents[:, 0] < 48) & (cents[:, 1] > 10) & (cents[:, 1] < 38))
    assert inner.sum() > 30
    assert measured.loop_length == pytest.approx(float(np.median(lengths[inner])), rel=1e-4)
    assert 18.0 < measured.loop_length < 22.0                   # about 20 mm at 5 x 4 mm


def test_scaling_doubles_lengths_and_keeps_ratios(stockinette, measured):
    y, mesh = stockinette
    big = dataclasses.replace(y, point_position=2 * y.point_position,
                              point_radius=2 * y.point_radius)
    m2 = fabric.measure_fabric(stage_file(big, mesh))
    for name in ("width", "height", "thickness", "wale_spacing", "course_spacing",
                 "loop_length", "diameter"):
        assert getattr(m2, name) == pytest.approx(2 * getattr(measured, name), rel=1e-9), name
    for name in ("k_c", "k_w", "R", "loop_length_over_diameter", "curl_left", "curl_right",
                 "curl_bottom", "curl_top", "crossing_distance"):
        assert getattr(m2, name) == pytest.approx(getattr(measured, name), rel=1e-6,
                                                  abs=1e-9), name
    assert m2.crossings == measured.crossings
    # the units attribute converts: the same numbers in mm read as mm
    mm = dataclasses.replace(y, point_position=1000 * y.point_position,
                             point_radius=1000 * y.point_radius)
    assert fabric.measure_fabric(stage_file(mm, mesh, "mm")).loop_length == pytest.approx(
        measured.loop_length, rel=1e-9)


def test_rigid_motion_changes_nothing(stockinette, measured):
    y, mesh = stockinette
    q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    moved = dataclasses.replace(y, point_position=y.point_position @ q.T + [0.3, -1.0, 2.0])
    m2 = fabric.measure_fabric(stage_file(moved, mesh))
    for name, value in measured.as_dict().items():
        assert getattr(m2, name) == pytest.approx(value, rel=1e-6, abs=1e-6), name


def test_generated_rib_has_the_stockinette_stitch_count(measured):
    rib = fabric.measure_fabric(stage_file(*yarn_swatch("sheet", SHEET, "rib-2x2")))
    assert rib.stitches_per_10cm == pytest.approx(measured.stitches_per_10cm, rel=0.01)
    assert rib.rows_per_10cm == pytest.approx(measured.rows_per_10cm, rel=0.01)
    assert rib.width == pytest.approx(measured.width, rel=0.01)


def straight(a, b, n: int = 12) -> np.ndarray:
    """(n + 2, 3) an open yarn's points from a to b, with its end tangent points."""
    t = np.linspace(-1.0 / (n - 1), 1 + 1.0 / (n - 1), n + 2)[:, None]
    return np.asarray(a) + t * (np.asarray(b) - np.asarray(a))


def test_crossing_distance_of_straight_pieces():
    """Two straight yarns crossing at right angles 0.9 apart (radius 0.5): one crossing at
    0.9; a third yarn 3 diameters away crosses nothing; nor does one yarn with itself."""
    r = 0.5
    yarns = [straight([-5, 0, 0], [5, 0, 0]), straight([0.3, -5, 0.9], [0.3, 5, 0.9]),
             straight([-5, 3, 6.0], [5, 3, 6.0])]
    X = np.concatenate(yarns)
    offsets = np.r_[0, np.cumsum([len(p) for p in yarns])]
    d = fabric.crossing_distances(X, offsets, np.zeros(3, bool), r)
    assert len(d) == 1 and d[0] == pytest.approx(0.9, abs=1e-3)
    # closer than 1.5 diameters, not parallel: still one crossing, at its distance
    X[len(yarns[0]):offsets[2], 2] = 1.4
    d = fabric.crossing_distances(X, offsets, np.zeros(3, bool), r)
    assert len(d) == 1 and d[0] == pytest.approx(1.4, abs=1e-3)
    # beyond 1.5 diameters: none
    X[len(yarns[0]):offsets[2], 2] = 1.6
    assert len(fabric.crossing_distances(X, offsets, np.zeros(3, bool), r)) == 0


def test_long_segments_of_one_yarn_do_not_cross_where_they_join():
    """Segments longer than the 6-radii arc exclusion (a flat piece's row turn is one such):
    neighbouring segments meet at their shared point, which is no crossing; a yarn folded back
    on itself 0.8 away, far along its arc, is."""
    r = 0.4
    X = straight([0, 0, 0], [20, 0, 0], n=6)                     # 4 mm segments
    assert len(fabric.crossing_distances(X, np.array([0, len(X)]), np.zeros(1, bool), r)) == 0
    t = np.linspace(0, np.pi, 40)
    hairpin = np.c_[np.r_[np.linspace(-10, 0, 20), 2 * np.sin(t), np.linspace(0, -10, 20)],
                    np.r_[np.zeros(20), 1 - np.cos(t) * 1.0, np.full(20, 2.0)] * 0.4,
                    np.zeros(80)]
    d = fabric.crossing_distances(hairpin, np.array([0, 80]), np.zeros(1, bool), r)
    assert len(d) > 0 and np.median(d) == pytest.approx(0.8, abs=1e-3)


def test_tiny_mesh_and_no_yarns_are_refused():
    y, mesh = yarn_swatch("sheet", dict(width=0.02, height=0.016, columns=1, rows=1))
    with pytest.raises(MeshError) as err:
        fabric.measure_fabric(stage_file(y, mesh), path="tiny.h5")
    assert "tiny.h5" in str(err.value) and "4 rows and 4 columns" in str(err.value)
    with pytest.raises(SchemaError) as err:
        fabric.measure_fabric(StageFile(KIND_YARN, mesh, provenance("t", {}, "t", "m")),
                              path="none.h5")
    assert "none.h5" in str(err.value) and "no yarns" in str(err.value)


def test_cli_json_and_table(tmp_path):
    _, path = swatch_yarns(tmp_path)
    res = subprocess.run([sys.executable, "-m", "stitchmesh.fabric_cli", path, "--json"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out) == {f.name for f in dataclasses.fields(fabric.FabricMeasures)}
    assert out["wale_spacing"] == pytest.approx(5.0, rel=0.02)
    assert out == pytest.approx(fabric.measure_path(path).as_dict(), nan_ok=True)
    res = subprocess.run([sys.executable, "-m", "stitchmesh.fabric_cli", path],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "sts x" in res.stdout and "loop_length" in res.stdout
    bad = os.path.join(str(tmp_path), "missing.h5")
    res = subprocess.run([sys.executable, "-m", "stitchmesh.fabric_cli", bad],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "missing.h5" in res.stderr
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        scripts = tomllib.load(fh)["project"]["scripts"]
    assert scripts["stitchmesh-measure"] == "stitchmesh.fabric_cli:main"
