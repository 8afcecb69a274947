"""Bad input to the stages, as a new user brings it: the project's own views, broken mesh
files, a single quad, meshes far from the origin, broken configuration and output paths. Each
is read or refused with exit 2, a message naming the file and the element, and no output."""

from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import run_tool, write_obj
from stitchmesh.formats import read_stage_file
from stitchmesh.numerics import generators


def refused(res, *words):
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "Warning" not in res.stderr, res.stderr
    for w in words:
        assert w in res.stderr, (w, res.stderr)


def test_label_reads_the_projects_own_vtu_views(tmp_path):
    obj = write_obj(str(tmp_path / "tube.obj"), *generators.tube(0.5, 1.0, 8, 3))
    first = tmp_path / "first.h5"
    assert run_tool("stitchmesh-label", obj, "-o", str(first), "--vtk").returncode == 0
    again = tmp_path / "again.h5"
    res = run_tool("stitchmesh-label", str(tmp_path / "first.vtu"), "-o", str(again))
    assert res.returncode == 0, res.stderr
    a, b = read_stage_file(str(first)).mesh, read_stage_file(str(again)).mesh
    assert (a.n_faces, a.n_rows(), a.n_wale()) == (b.n_faces, b.n_rows(), b.n_wale())


@pytest.mark.parametrize("name, content", [
    ("empty.vtu", b""), ("empty.ply", b""), ("random.vtu", os.urandom(3000)),
    ("random.ply", b"ply\n" + os.urandom(3000)), ("truncated.vtu", None)])
def test_broken_mesh_files_are_refused_naming_the_file(tmp_path, name, content):
    path = tmp_path / name
    if content is None:
        obj = write_obj(str(tmp_path / "t.obj"), *generators.tube(0.5, 1.0, 8, 3))
        assert run_tool("stitchmesh-label", obj, "-o", str(tmp_path / "t.h5"), "--vtk").returncode == 0
        content = (tmp_path / "t.vtu").read_bytes()[:400]
    path.write_bytes(content)
    out = tmp_path / "out.h5"
    refused(run_tool("stitchmesh-label", str(path), "-o", str(out)), str(path))
    assert not out.exists()


def test_a_single_quad_and_a_one_face_sheet_label(tmp_path):
    quad = tmp_path / "quad.obj"
    quad.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    out = tmp_path / "q.h5"
    res = run_tool("stitchmesh-label", str(quad), "-o", str(out))
    assert res.returncode == 0, res.stderr
    m = read_stage_file(str(out)).mesh
    assert (m.n_rows(), m.n_wale(), m.n_course()) == (1, 2, 2)
    res = run_tool("stitchmesh-tessellate", str(out), "-o", str(tmp_path / "t.h5"),
                   "--stitch-size", "0.25", "0.25")
    assert res.returncode == 0 and read_stage_file(str(tmp_path / "t.h5")).mesh.n_faces == 16


def test_a_missing_mesh_named_on_the_command_line_is_blamed_on_the_command_line(tmp_path):
    refused(run_tool("stitchmesh-label", str(tmp_path / "nope.obj"), "-o", str(tmp_path / "o.h5")),
            "nope.obj", "check the path given on the command line")


def test_a_mesh_far_from_the_origin_is_refused_without_warnings(tmp_path):
    v, o, c = generators.sheet(1.0, 1.0, 2, 2)
    v = v.copy()
    v[4] = [1e300, 0.0, 0.0]
    obj = write_obj(str(tmp_path / "far.obj"), v, o, c)
    refused(run_tool("stitchmesh-label", obj, "-o", str(tmp_path / "o.h5")), "vertex 4", "1e+09")


def test_configuration_and_output_paths_are_checked_before_work(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_bytes(b"[scenes.a]\ninput = { generator = \"tube\" }\nstitch_size = 0.1 # \xff\n")
    refused(run_tool("stitchmesh-label", "--config", str(cfg)), str(cfg), "line 3, column 21")
    cfg.write_text("[scenes.a]\ninput = { generator = \"tube\" }\nstitch_size = 0.1\n")
    refused(run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(tmp_path)),
            "the output is a folder", "--output")
    refused(run_tool("stitchmesh-label", "--config", str(cfg), "-o", "/proc/x.h5"),
            "/proc/x.h5", "cannot write there")
    assert sorted(os.listdir(tmp_path)) == ["pipeline.toml"]


def test_runtime_refusals_name_the_key_as_written_in_pipeline_toml(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[scenes.swatch]\ninput = { generator = "sheet", columns = 2, rows = 2 }\n'
                   'stitch_size = 0.1\nstages = ["label", "tessellate", "pattern"]\n'
                   '[scenes.swatch.pattern]\nedits = [{ op = "pattern", pattern = "rib-9x9" }]\n'
                   '[scenes.swatch.label]\nseeds = [{ vertices = [0, 99] }]\n')
    refused(run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(tmp_path / "l.h5")),
            "key scenes.swatch.label.seeds[0].vertices")
    cfg.write_text(cfg.read_text().replace("seeds = [{ vertices = [0, 99] }]", "seeds = []")
                   .replace("[scenes.swatch.label]\nseeds = []\n", ""))
    assert run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(tmp_path / "l.h5")).returncode == 0
    assert run_tool("stitchmesh-tessellate", str(tmp_path / "l.h5"), "--config", str(cfg), "-o",
                    str(tmp_path / "t.h5")).returncode == 0
    refused(run_tool("stitchmesh-pattern", str(tmp_path / "t.h5"), "--config", str(cfg), "-o",
                     str(tmp_path / "p.h5")), "key scenes.swatch.pattern.edits[0].pattern",
            "no pattern named 'rib-9x9'")
    assert not (tmp_path / "p.h5").exists()


def test_zero_area_faces_and_unwelded_meshes_are_named_for_what_they_are(tmp_path):
    v, o, c = generators.sheet(1.0, 1.0, 2, 2)
    flat = v.copy()
    flat[flat[:, 1] == 0.5, 1] = 0.0                    # the middle row collapses onto the first
    flat[flat[:, 1] == 1.0, 1] = 0.5
    obj = write_obj(str(tmp_path / "flat.obj"), flat, o, c)
    refused(run_tool("stitchmesh-label", obj, "-o", str(tmp_path / "a.h5")), "have no area",
            "face 0")
    # an unwelded mesh: every face has its own four vertices
    faces = [c[o[f]:o[f + 1]] for f in range(len(o) - 1)]
    vs = np.concatenate([v[f] for f in faces])
    offsets = np.arange(0, 4 * len(faces) + 1, 4)
    loose = write_obj(str(tmp_path / "loose.obj"), vs, offsets, np.arange(4 * len(faces)))
    res = run_tool("stitchmesh-label", loose, "-o", str(tmp_path / "b.h5"),
                   "--set", "seeds=[{lowest='y', per_piece=false}]")
    refused(res, "looks unwelded", "merge vertices by distance")


def test_a_stitch_type_the_catalog_does_not_know_is_not_written_on(tmp_path):
    import h5py

    obj = write_obj(str(tmp_path / "s.obj"), *generators.sheet(0.4, 0.3, 2, 2))
    assert run_tool("stitchmesh-label", obj, "-o", str(tmp_path / "l.h5")).returncode == 0
    tess = tmp_path / "t.h5"
    assert run_tool("stitchmesh-tessellate", str(tmp_path / "l.h5"), "-o", str(tess),
                    "--stitch-size", "0.04", "0.04").returncode == 0
    with h5py.File(tess, "r+") as fh:
        names = [n.decode() for n in fh["mesh/stitch_type_names"][()]]
        names[names.index("k")] = "k-mystery"
        del fh["mesh/stitch_type_names"]
        fh.create_dataset("mesh/stitch_type_names", data=names, dtype=h5py.string_dtype())
    for tool_name in ("stitchmesh-pattern", "stitchmesh-mesh-relax"):
        out = tmp_path / f"{tool_name}.h5"
        refused(run_tool(tool_name, str(tess), "-o", str(out)), "'k-mystery'",
                "not in the stitch-type catalog")
        assert not out.exists()


@pytest.mark.parametrize("name, text, words", [
    ("flat.off", "OFF\n6 1 0\n0 0\n1 0\n1 1\n0 1\n2 2\n3 3\n4 0 1 2 3\n", "line 3, column 1"),
    ("huge.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3 99999999999999999999999\n", "face 0"),
    ("grid.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\n"
                 "DIMENSIONS 2 2 2\nORIGIN 0 0 0\nSPACING 1 1 1\n", "not a polygon mesh"),
])
def test_hostile_mesh_files_are_refused(tmp_path, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    refused(run_tool("stitchmesh-label", str(path), "-o", str(tmp_path / "o.h5")), str(path), words)


def test_text_attributes_that_are_not_utf8_are_refused_by_name(tmp_path):
    import h5py

    obj = write_obj(str(tmp_path / "s.obj"), *generators.sheet(0.4, 0.3, 2, 2))
    out = tmp_path / "l.h5"
    assert run_tool("stitchmesh-label", obj, "-o", str(out)).returncode == 0
    with h5py.File(out, "r+") as fh:
        fh.attrs["stage"] = np.bytes_(b"\xff")
    refused(run_tool("stitchmesh-info", str(out)), "attribute stage", "not UTF-8")
    with h5py.File(out, "r+") as fh:
        fh.attrs["stage"] = "label"
        fh.attrs["stage_parameters"] = "[" * 100000 + "]" * 100000
    refused(run_tool("stitchmesh-info", str(out)), "attribute stage_parameters")


def test_generator_counts_are_bounded_before_allocation(tmp_path):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[scenes.s]\ninput = { generator = "sheet", columns = 40000000, rows = 40000000 }\n'
                   'stitch_size = 0.1\n')
    refused(run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(tmp_path / "o.h5")),
            "scenes.s.input", "more than 10000000 faces")
