"""stitchmesh-mesh-relax end to end: the relaxed file with stretch ratios, the netCDF history
(CF conventions, an iteration dimension), and refusals that leave nothing behind."""

from __future__ import annotations

import os

import numpy as np

from conftest import label_and_tessellate, run_tool
from stitchmesh.formats import read_stage_file
from stitchmesh.formats.history import read_history

CONFIG = """
[pipeline]
default_scene = "s"

[scenes.s]
input = { generator = "tube", radius = 0.5, height = 1.0, segments = 8, rings = 4 }
stitch_size = 0.1
stages = ["label", "tessellate", "mesh-relax"]
"""


def build(tmp_path):
    return label_and_tessellate(tmp_path, CONFIG)


def test_relax_writes_the_mesh_the_history_and_views(tmp_path):
    cfg, _, tess = build(tmp_path)
    out = tmp_path / "relaxed.h5"
    res = run_tool("stitchmesh-mesh-relax", tess, "--config", cfg, "-o", str(out), "--vtk")
    assert res.returncode == 0, res.stderr
    assert "converged" in res.stderr and "ms per step" in res.stderr
    sf = read_stage_file(str(out))
    assert sf.attrs["stage"] == "mesh-relax" and sf.stage_parameters["converged"] is True
    for name in ("face_stretch_area", "face_stretch_course", "face_stretch_wale"):
        assert np.isfinite(getattr(sf.mesh, name)).all()
    before = read_stage_file(tess).mesh
    assert np.array_equal(sf.mesh.face_vertices, before.face_vertices)      # topology kept
    data, attrs = read_history(str(tmp_path / "relaxed-history.nc"))
    assert attrs["Conventions"] == "CF-1.8" and attrs["converged"] == 1
    n = len(data["step"])
    assert n >= 1 and list(data["step"]) == list(range(1, n + 1))
    for name in ("wall_time", "residual", "energy", "max_motion", "cg_iterations"):
        assert len(data[name]) == n and np.isfinite(data[name]).all()
    assert (tmp_path / "relaxed.vtu").exists()
    import netCDF4

    with netCDF4.Dataset(str(tmp_path / "relaxed-history.nc")) as ds:
        assert ds.dimensions["iteration"].isunlimited()
        assert ds.variables["wall_time"].units == "s"


def test_refusals_leave_nothing(tmp_path):
    cfg, label, tess = build(tmp_path)
    out = tmp_path / "r.h5"
    res = run_tool("stitchmesh-mesh-relax", label, "-o", str(out))
    assert res.returncode == 2 and "expected stitch-mesh" in res.stderr
    res = run_tool("stitchmesh-mesh-relax", tess, "-o", str(out), "--set", "alpha=2")
    assert res.returncode == 2 and "alpha" in res.stderr
    res = run_tool("stitchmesh-mesh-relax", tess, "-o", str(out), "--set", "stop_on='twist'")
    assert res.returncode == 2 and "stop_on" in res.stderr
    assert not out.exists() and not (tmp_path / "r-history.nc").exists()


def test_not_converged_is_said(tmp_path):
    _, _, tess = build(tmp_path)
    out = tmp_path / "r.h5"
    res = run_tool("stitchmesh-mesh-relax", tess, "-o", str(out), "--set", "max_steps=2",
                   "--set", "tolerance=1e-9")
    assert res.returncode == 0
    assert "not converged: stopped at the step cap max_steps = 2" in res.stderr
    assert read_stage_file(str(out)).stage_parameters["converged"] is False
    assert os.path.exists(tmp_path / "r-history.nc")


def test_a_diverging_run_exits_2_and_keeps_its_partial_history_only(tmp_path):
    _, _, tess = build(tmp_path)
    out = tmp_path / "r.h5"
    ok = run_tool("stitchmesh-mesh-relax", tess, "-o", str(out))
    assert ok.returncode == 0 and "faces: 0 inverted" in ok.stderr
    assert read_stage_file(str(out)).stage_parameters["inverted_faces"] == 0
    data, attrs = read_history(str(tmp_path / "r-history.nc"))
    assert attrs["inverted_faces"] == 0 and (data["inverted_faces"] == 0).all()
    assert (data["step_fraction"] > 0).all() and (data["step_fraction"] <= 1).all()
    res = run_tool("stitchmesh-mesh-relax", tess, "-o", str(out), "--set", "kappa_wale=1e8")
    assert res.returncode == 2, res.stderr
    assert "diverged" in res.stderr and "kappa_wale = 1e+08" in res.stderr
    # the earlier run's outputs are gone with it; the steps this run made are kept, apart
    assert not out.exists() and not (tmp_path / "r-history.nc").exists()
    partial, _ = read_history(str(tmp_path / "r-history.partial.nc"))
    assert len(partial["step"]) >= 1 and "r-history.partial.nc" in res.stderr
