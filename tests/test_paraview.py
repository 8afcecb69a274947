"""ParaView (pvpython, 5.11 or newer) opens every VTK file the pipeline writes and finds the
arrays that formats/SCHEMA.md documents."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from conftest import run_tool
from stitchmesh.formats import read_stage_file
from stitchmesh.formats.vtk import EDGE_ARRAYS, FACE_ARRAYS

PVPYTHON = shutil.which("pvpython")
SCRIPT = os.path.join(os.path.dirname(__file__), "scripts", "pv_arrays.py")
pytestmark = pytest.mark.skipif(PVPYTHON is None, reason="pvpython is not installed "
                                "(apt-get install paraview); ParaView loading is not checked")

VTK_POLYGON, VTK_LINE = 7, 3


def test_paraview_reads_label_outputs(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[scenes.s]\ninput = { generator = "hat", segments = 8, rings = 3 }\n'
                   'stitch_size = 0.1\n[scenes.bad]\ninput = { generator = "sheet", columns = 3, rows = 3 }\n'
                   'stitch_size = 0.1\n[scenes.bad.label]\nseeds = [{ lowest = "y", extent = "loop" }]\n')
    out = tmp_path / "label.h5"
    assert run_tool("stitchmesh-label", "--config", str(cfg), "--scene", "s", "-o", str(out),
                    "--vtk").returncode == 0
    bad = tmp_path / "bad.h5"
    assert run_tool("stitchmesh-label", "--config", str(cfg), "--scene", "bad", "-o", str(bad)).returncode == 2
    files = [str(tmp_path / n) for n in ("label.vtu", "label-edges.vtu", "bad-error.vtu")]
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", SCRIPT, *files],
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("JSON")), None)
    assert line, res.stdout + res.stderr
    found = json.loads(line[4:])
    faces, edges, error = (found[f] for f in files)
    assert faces["reader"] == "XMLUnstructuredGridReader"
    assert faces["cells"] == 24 and faces["cell_types"] == [VTK_POLYGON]
    assert set(FACE_ARRAYS) <= set(faces["cell_arrays"]) and faces["cell_arrays"]["wale_direction"] == 3
    assert edges["cell_types"] == [VTK_LINE] and set(EDGE_ARRAYS) <= set(edges["cell_arrays"])
    assert "label_names" in edges["field_arrays"]
    assert {"offending", "reason", "face_id"} <= set(error["cell_arrays"])


def test_paraview_reads_tessellate_outputs(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[scenes.s]\ninput = { generator = "hat", segments = 8, rings = 3 }\n'
                   'stitch_size = 0.1\n')
    label = tmp_path / "label.h5"
    assert run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(label)).returncode == 0
    out = tmp_path / "tessellate.h5"
    assert run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(out),
                    "--vtk").returncode == 0
    bad = tmp_path / "bad.h5"
    assert run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(bad),
                    "--set", "overrides=[{vertices=[8, 9], n=40}]").returncode == 2
    files = [str(tmp_path / n) for n in ("tessellate.vtu", "tessellate-edges.vtu",
                                         "tessellate-input.vtu", "bad-error.vtu")]
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", SCRIPT, *files],
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("JSON")), None)
    assert line, res.stdout + res.stderr
    found = json.loads(line[4:])
    faces, edges, inputs, error = (found[f] for f in files)
    sf = read_stage_file(str(out))
    assert faces["cells"] == sf.mesh.n_faces and faces["cell_types"] == [VTK_POLYGON]
    assert set(FACE_ARRAYS) | {"stitch_type"} <= set(faces["cell_arrays"])
    assert {"stitch_type_names", "shape_names"} <= set(faces["field_arrays"])
    assert faces["cell_arrays"]["stitch_colour"] == 3
    assert edges["cells"] == sf.mesh.n_edges and set(EDGE_ARRAYS) <= set(edges["cell_arrays"])
    assert inputs["cells"] == sf.input_mesh.n_faces
    assert "offending" in error["cell_arrays"]


def test_paraview_reads_mesh_relax_outputs(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[scenes.s]\ninput = { generator = "hat", segments = 8, rings = 3 }\n'
                   'stitch_size = 0.1\nstages = ["label", "tessellate", "mesh-relax"]\n')
    label, tess, out = tmp_path / "label.h5", tmp_path / "tessellate.h5", tmp_path / "relaxed.h5"
    assert run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(label)).returncode == 0
    assert run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(tess)).returncode == 0
    assert run_tool("stitchmesh-mesh-relax", str(tess), "--config", str(cfg), "-o", str(out),
                    "--vtk").returncode == 0
    files = [str(tmp_path / "relaxed.vtu")]
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", SCRIPT, *files],
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("JSON")), None)
    assert line, res.stdout + res.stderr
    faces = json.loads(line[4:])[files[0]]
    assert {"stretch_area", "stretch_course", "stretch_wale"} <= set(faces["cell_arrays"])


def test_the_scene_script_opens_every_stage_in_pvpython_with_yarns_as_tubes(tmp_path):
    """make writes build/<scene>/open-in-paraview.py; pvpython runs it: every stage's view
    opened and coloured, yarns as tubes of their radius (not rendered: Debian's pvpython
    needs a display to render)."""
    from test_makefile import RELAX_CONFIG, make

    (tmp_path / "pipeline.toml").write_text(RELAX_CONFIG.replace("outputs = []",
                                                                 'outputs = ["vtk"]'))
    res = make(tmp_path, "scene")
    assert res.returncode == 0, res.stderr
    opener = tmp_path / "build" / "relax" / "open-in-paraview.py"
    run = subprocess.run([PVPYTHON, "--force-offscreen-rendering", str(opener)],
                         capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, STITCHMESH_NO_RENDER="1"))
    assert run.returncode == 0, run.stdout + run.stderr
    views = [f"{stage}{ext}" for stage in ("label", "tessellate", "yarn-gen", "yarn-relax")
             for ext in (".vtu", ".vtp") if (opener.parent / f"{stage}{ext}").exists()]
    assert len(views) == 6                    # a stitch mesh each, yarns for the last two
    assert "opened 6 views of scene relax" in run.stdout
    # make check-vtk opens every VTK file of the build in pvpython, and names one it cannot
    vtk_files = sorted((tmp_path / "build").rglob("*.vt[up]"))
    assert len(vtk_files) >= 12
    res = make(tmp_path, "check-vtk")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(vtk_files)} of {len(vtk_files)} files open in ParaView" in res.stdout
    cut = tmp_path / "build" / "relax" / "yarn-gen.vtp"
    cut.write_bytes(cut.read_bytes()[:300])
    res = make(tmp_path, "check-vtk")
    assert res.returncode != 0 and f"FAILED {cut}" in res.stdout
