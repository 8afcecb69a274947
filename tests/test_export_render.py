"""stitchmesh-export and stitchmesh-render on real stage files: the views each stage declares,
with their cells and arrays, and pictures that show the mesh."""

from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import run_tool
from stitchmesh import registry
from stitchmesh.export import export_file
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_LABELLED, KIND_STITCH, provenance
from stitchmesh.numerics import generators
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.tessellate.kernel import tessellate


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("views")
    v, o, c = generators.tube(0.5, 1.0, segments=8, rings=3)
    lm = label_mesh(v, o, c, registry.stage_defaults("label")).mesh
    label = str(folder / "label.h5")
    write_stage_file(label, StageFile(KIND_LABELLED, lm, provenance("label", {}, "test", "m")))
    res = tessellate(lm, (0.1, 0.1), registry.stage_defaults("tessellate"))
    stitch = str(folder / "tessellate.h5")
    write_stage_file(stitch, StageFile(KIND_STITCH, res.mesh, provenance("tessellate", {}, "t", "m"),
                                       res.input_mesh))
    return {"label": label, "tessellate": stitch}


@pytest.mark.parametrize("stage", ["label", "tessellate"])
def test_export_writes_the_views_the_stage_declares(files, stage):
    import pyvista as pv

    path = files[stage]
    written = export_file(path)
    stem = os.path.splitext(path)[0]
    assert written == [f"{stem}{v}.vtu" for v in registry.get(stage).views]
    sf = read_stage_file(path)
    faces = pv.read(f"{stem}.vtu")
    assert faces.n_cells == sf.mesh.n_faces and faces.n_points == sf.mesh.n_vertices
    assert (np.asarray(faces.cell_data["row"]) == sf.mesh.face_row).all()
    edges = pv.read(f"{stem}-edges.vtu")
    assert edges.n_cells == sf.mesh.n_edges
    assert (np.asarray(edges.cell_data["label"]) == sf.mesh.edge_label).all()
    if sf.input_mesh is not None:
        assert pv.read(f"{stem}-input.vtu").n_cells == sf.input_mesh.n_faces


def test_export_refuses_a_file_that_is_not_a_stage_file(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not hdf5")
    res = run_tool("stitchmesh-export", str(bad))
    assert res.returncode == 2 and str(bad) in res.stderr
    assert not (tmp_path / "x.vtu").exists()


def test_render_draws_the_mesh_and_refuses_unknown_views(files, tmp_path):
    out = tmp_path / "t.png"
    res = run_tool("stitchmesh-render", files["tessellate"], "-o", str(out), "--views", "iso,top",
                   "--size", "200")
    assert res.returncode == 0, res.stderr
    import matplotlib.image

    img = matplotlib.image.imread(str(out))
    assert img.shape[:2] == (200, 400)                     # one panel per view
    background = img[0, 0, :3]
    covered = np.any(np.abs(img[..., :3] - background) > 0.05, axis=2).mean()
    assert 0.05 < covered < 0.9, covered                    # the mesh fills part of each panel
    bad = run_tool("stitchmesh-render", files["tessellate"], "-o", str(tmp_path / "b.png"),
                   "--views", "sideways")
    assert bad.returncode == 2 and "sideways" in bad.stderr
    assert not (tmp_path / "b.png").exists()
    none = run_tool("stitchmesh-render", files["label"], "-o", str(tmp_path / "c.png"),
                    "--color", "stretch_area")
    assert none.returncode == 2 and "stretch_area" in none.stderr


def _tallness(path: str) -> float:
    """The fraction of rows, between the title and the colour bar, in which the middle band of
    columns shows something other than the background."""
    import matplotlib.image

    img = matplotlib.image.imread(path)[..., :3]
    h, w = img.shape[:2]
    band = img[int(0.12 * h):int(0.8 * h), int(0.4 * w):int(0.6 * w)]
    return float(np.any(np.abs(band - img[h // 2, 2]) > 0.05, axis=2).any(axis=1).mean())


@pytest.mark.parametrize("up", ["y", "z"])
def test_views_are_taken_about_the_scenes_up_axis(files, tmp_path, up):
    """A tall tube stands upright in the front view and shows its round rim from the top,
    whichever axis the scene calls up."""
    v, o, c = generators.tube(0.2, 1.5, segments=12, rings=4)
    lm = label_mesh(v, o, c, registry.stage_defaults("label")).mesh
    if up == "z":                                            # the same tube, z up
        import dataclasses

        lm = dataclasses.replace(lm, vertices=lm.vertices[:, [0, 2, 1]] * [1, -1, 1])
    path = str(tmp_path / "tall.h5")
    write_stage_file(path, StageFile(KIND_LABELLED, lm, provenance("label", {}, "test", "m")))
    for view, upright in (("front", True), ("top", False)):
        out = str(tmp_path / f"{up}-{view}.png")
        res = run_tool("stitchmesh-render", path, "-o", out, "--views", view, "--up", up,
                       "--size", "300")
        assert res.returncode == 0, res.stderr
        tallness = _tallness(out)
        assert (tallness > 0.95) if upright else (tallness < 0.6), (view, tallness)


def test_a_close_up_looks_at_a_named_place_or_a_point():
    """--focus: the highest or lowest point along the up axis, the middle of the cable edges,
    or a point x,y,z; anything else is refused by the argument parser."""
    import argparse

    from stitchmesh.render import _focus, focus_point

    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [3.0, -1.0, 4.0]])
    assert np.allclose(focus_point(pts, "y", "top"), [1, 2, 0])
    assert np.allclose(focus_point(pts, "z", "bottom"), [0, 0, 0])
    assert np.allclose(focus_point(pts, "y", "cable", pts[1:]), [2, 0.5, 2])
    assert np.allclose(focus_point(pts, "y", _focus("0.5,-1,2.25")), [0.5, -1, 2.25])
    for bad in ("side", "1,2", "1,2,nan", "a,b,c"):
        with pytest.raises(argparse.ArgumentTypeError):
            _focus(bad)
