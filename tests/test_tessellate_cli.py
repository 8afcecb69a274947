"""stitchmesh-tessellate end to end: outputs, bad input, exit codes, nothing left behind."""

from __future__ import annotations

import os

import h5py
import numpy as np

from conftest import run_tool, write_obj
from stitchmesh.formats import read_stage_file
from stitchmesh.numerics import generators

CONFIG = """
[pipeline]
default_scene = "swatch"

[scenes.swatch]
input = {{ generator = "tube", radius = 0.5, height = 1.0, segments = 8, rings = 3 }}
stitch_size = {size}
{extra}
"""


def labelled(tmp_path, size: str = "0.1", extra: str = "") -> tuple[str, str]:
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text(CONFIG.format(size=size, extra=extra))
    label = tmp_path / "label.h5"
    res = run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(label))
    assert res.returncode == 0, res.stderr
    return str(cfg), str(label)


def test_help():
    res = run_tool("stitchmesh-tessellate", "--help")
    assert res.returncode == 0 and "--stitch-size" in res.stdout
    res = run_tool("stitchmesh-render", "--help")
    assert res.returncode == 0 and "--color" in res.stdout


def test_tessellate_from_config_writes_stitch_mesh_and_views(tmp_path):
    cfg, label = labelled(tmp_path)
    out = tmp_path / "tessellate.h5"
    res = run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", str(out), "--vtk")
    assert res.returncode == 0, res.stderr
    sf = read_stage_file(str(out))
    assert sf.kind == "stitch-mesh" and sf.attrs["stage"] == "tessellate"
    assert sf.stage_parameters["stitch_size"] == [0.1, 0.1]
    assert sf.attrs["input"] == label and len(sf.attrs["input_sha256"]) == 64
    assert sf.input_mesh.edge_tessellation is not None and sf.mesh.edge_parent_edge is not None
    for suffix in (".vtu", "-edges.vtu", "-input.vtu"):
        assert (tmp_path / f"tessellate{suffix}").exists()
    info = run_tool("stitchmesh-info", str(out))
    assert info.returncode == 0 and "stitch-mesh" in info.stdout


def test_without_config_needs_a_stitch_size(tmp_path):
    _, label = labelled(tmp_path)
    out = tmp_path / "t.h5"
    res = run_tool("stitchmesh-tessellate", label, "-o", str(out))
    assert res.returncode == 2 and "--stitch-size" in res.stderr and not out.exists()
    res = run_tool("stitchmesh-tessellate", label, "-o", str(out), "--stitch-size", "0.1", "0.08")
    assert res.returncode == 0, res.stderr


def _refused(res, out, *words):
    assert res.returncode == 2, res.stderr
    for w in words:
        assert w in res.stderr, res.stderr
    assert not os.path.exists(out), "a refused run left an output file"


def test_bad_stitch_sizes_are_refused(tmp_path):
    cfg, label = labelled(tmp_path)
    out = str(tmp_path / "t.h5")
    for size in (("0", "0.1"), ("-0.1", "0.1")):
        res = run_tool("stitchmesh-tessellate", label, "-o", out, "--stitch-size", *size)
        _refused(res, out, "stitch size", "positive")
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.format(size="[0.1, 0.0]", extra=""))
    res = run_tool("stitchmesh-tessellate", label, "--config", str(bad), "-o", out)
    _refused(res, out, "scenes.swatch.stitch_size", "positive")
    # far too small: refused by the face limit before any work, with the fix
    res = run_tool("stitchmesh-tessellate", label, "-o", out, "--stitch-size", "1e-5", "1e-5")
    _refused(res, out, "max_faces", "raise stitch_size")
    res = run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", out,
                   "--set", "max_faces=50")
    _refused(res, out, "max_faces = 50")


def test_a_file_without_labels_is_refused(tmp_path):
    obj = write_obj(str(tmp_path / "tube.obj"), *generators.tube(1.0, 1.0, 8, 3))
    out = str(tmp_path / "t.h5")
    res = run_tool("stitchmesh-tessellate", obj, "-o", out, "--stitch-size", "0.1", "0.1")
    _refused(res, out, "tube.obj", "no knitting labels", "stitchmesh-label")
    # a stitch mesh is not a labelled mesh
    cfg, label = labelled(tmp_path)
    first = str(tmp_path / "first.h5")
    assert run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", first).returncode == 0
    res = run_tool("stitchmesh-tessellate", first, "--config", cfg, "-o", out)
    _refused(res, out, "stitch-mesh file", "expected labelled-mesh")


def test_invalid_labels_are_refused_with_the_face(tmp_path):
    cfg, label = labelled(tmp_path)
    with h5py.File(label, "r+") as fh:
        lab = fh["mesh/edge_label"][()]
        wale = np.flatnonzero(lab == 1)
        lab[wale[0]] = 2                       # a face left with one wale edge
        fh["mesh/edge_label"][...] = lab
    out = str(tmp_path / "t.h5")
    res = run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", out)
    _refused(res, out, "label.h5", "face", "wale")


def test_too_steep_a_change_marks_the_faces(tmp_path):
    extra = "[scenes.swatch.tessellate]\noverrides = [{ vertices = [0, 8], n = 1 }, { vertices = [8, 9], n = 30 }]\n"
    cfg, label = labelled(tmp_path, extra=extra)
    out = str(tmp_path / "t.h5")
    res = run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", out)
    _refused(res, out, "more than 3 stitches to one", "t-error.vtu")
    assert (tmp_path / "t-error.vtu").exists()


def test_render_writes_a_picture_coloured_by_face_shape(tmp_path):
    import matplotlib.image

    extra = "[scenes.swatch.tessellate]\noverrides = [{ vertices = [16, 17], n = 12 }]\n"
    cfg, label = labelled(tmp_path, extra=extra)
    out = tmp_path / "t.h5"
    assert run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", str(out)).returncode == 0
    png = tmp_path / "t.png"
    res = run_tool("stitchmesh-render", str(out), "-o", str(png), "--views", "front,top",
                   "--size", "300")
    assert res.returncode == 0, res.stderr
    img = matplotlib.image.imread(str(png))
    assert img.shape[:2] == (300, 600)
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 20          # shaded faces in several shape colours, not a blank frame
    res = run_tool("stitchmesh-render", str(out), "--views", "sideways")
    assert res.returncode == 2 and "unknown view" in res.stderr
