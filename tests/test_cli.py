"""The command-line tools end to end: outputs, bad input, exit codes, nothing left behind."""

from __future__ import annotations

import os

import h5py
import numpy as np

from conftest import run_tool, shared_file, write_obj
from stitchmesh.formats import read_stage_file
from stitchmesh.numerics import generators

CONFIG = """
[pipeline]
default_scene = "swatch"

[scenes.swatch]
input = {{ generator = "sheet", width = 1.0, height = 1.0, columns = 4, rows = 3 }}
stitch_size = 0.05
{extra}
"""


def write_config(tmp_path, extra: str = "") -> str:
    path = tmp_path / "pipeline.toml"
    path.write_text(CONFIG.format(extra=extra))
    return str(path)


def test_help_for_every_tool():
    for name in ("stitchmesh-label", "stitchmesh-tessellate", "stitchmesh-pattern",
                 "stitchmesh-mesh-relax", "stitchmesh-export", "stitchmesh-render",
                 "stitchmesh-info", "stitchmesh-stage"):
        res = run_tool(name, "--help")
        assert res.returncode == 0 and "usage" in res.stdout


def test_label_from_config_writes_h5_and_vtk(tmp_path):
    cfg = write_config(tmp_path)
    out = tmp_path / "out" / "label.h5"
    res = run_tool("stitchmesh-label", "--config", cfg, "--output", str(out), "--vtk")
    assert res.returncode == 0, res.stderr
    assert "3 rows" in res.stderr
    sf = read_stage_file(str(out))
    assert sf.mesh.n_faces == 12 and sf.attrs["stage"] == "label"
    assert "generator:sheet" in sf.attrs["input"]
    assert (tmp_path / "out" / "label.vtu").exists() and (tmp_path / "out" / "label-edges.vtu").exists()
    info = run_tool("stitchmesh-info", str(out))
    assert info.returncode == 0 and "rows: 3" in info.stdout and "schema_version: 2.0.0" in info.stdout


def test_label_a_mesh_file_with_flags(tmp_path):
    obj = write_obj(str(tmp_path / "tube.obj"), *generators.tube(1.0, 1.0, 8, 3))
    out = tmp_path / "t.h5"
    res = run_tool("stitchmesh-label", obj, "-o", str(out), "--set", "seeds=[{lowest='-y'}]")
    assert res.returncode == 0, res.stderr
    sf = read_stage_file(str(out))
    assert sf.attrs["input"] == obj and len(sf.attrs["input_sha256"]) == 64
    assert (sf.mesh.wale_direction()[:, 1] < -0.9).all()  # knitted downwards from the top


def assert_refused(res, *needles, leftover=()):
    assert res.returncode != 0
    text = res.stderr
    assert "error" in text
    for n in needles:
        assert n in text, text
    for path in leftover:
        assert not os.path.exists(path), path


def test_unknown_toml_key(tmp_path):
    cfg = write_config(tmp_path, "[scenes.swatch.label]\nsedes = []\n")
    out = tmp_path / "label.h5"
    res = run_tool("stitchmesh-label", "--config", cfg, "-o", str(out))
    assert_refused(res, "scenes.swatch.label.sedes", "did you mean seeds", leftover=[out])


def test_missing_input_file(tmp_path):
    out = tmp_path / "label.h5"
    res = run_tool("stitchmesh-label", str(tmp_path / "none.obj"), "-o", str(out))
    assert_refused(res, "none.obj", "not found", leftover=[out])


def test_non_manifold_mesh(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]]  # three triangles on edge 0-1
    offsets = np.array([0, 3, 6, 9])
    obj = write_obj(str(tmp_path / "fin.obj"), v, offsets, np.array(sum(faces, [])))
    out = tmp_path / "label.h5"
    res = run_tool("stitchmesh-label", obj, "-o", str(out))
    assert_refused(res, "fin.obj", "non-manifold edge", "0-1", "fix:", leftover=[out])


def test_truncated_and_future_files_are_refused_by_every_reader(tmp_path):
    cfg = write_config(tmp_path)
    good = tmp_path / "label.h5"
    assert run_tool("stitchmesh-label", "--config", cfg, "-o", str(good)).returncode == 0
    cut = tmp_path / "cut.h5"
    cut.write_bytes(good.read_bytes()[:3000])
    future = tmp_path / "future.h5"
    future.write_bytes(good.read_bytes())
    with h5py.File(future, "r+") as fh:
        fh.attrs["schema_version"] = "3.1.0"
    for tool_name in ("stitchmesh-info", "stitchmesh-export"):
        assert_refused(run_tool(tool_name, str(cut)), "cut.h5", "truncated or corrupt",
                       leftover=[tmp_path / "cut.vtu"])
        assert_refused(run_tool(tool_name, str(future)), "future.h5", "major version 3",
                       leftover=[tmp_path / "future.vtu"])


def test_unlabellable_mesh_writes_marked_faces_and_no_h5(tmp_path):
    cfg = write_config(tmp_path, "[scenes.swatch.label]\nseeds = [{ lowest = \"y\", extent = \"loop\" }]\n")
    out = tmp_path / "label.h5"
    out.write_bytes(b"stale")
    res = run_tool("stitchmesh-label", "--config", cfg, "-o", str(out))
    assert_refused(res, "exactly two wale edges", "face", leftover=[out])
    import pyvista as pv

    marked = pv.read(str(tmp_path / "label-error.vtu"))
    flagged = np.flatnonzero(marked.cell_data["offending"])
    assert len(flagged) > 0 and (marked.cell_data["reason"][flagged] > 0).all()


def test_shared_mesh_refusal_is_precise(tmp_path):
    obj = shared_file("arcsim-garments", "pants3.obj")
    out = tmp_path / "pants.h5"
    res = run_tool("stitchmesh-label", obj, "-o", str(out), "--set", "seeds=[{lowest='z', extent='loop'}]")
    assert_refused(res, "pants3.obj", "no top course edge", "triangles", leftover=[out])
    assert (tmp_path / "pants-error.vtu").exists()
