"""stitchmesh-render --engine mitsuba (issue 31): a straight yarn covers its diameter, the same
seed gives the same picture, the render's yarn mask matches the VTK picture's from the same
camera, and without Mitsuba the tool refuses with the install command. Tiny pictures, few
samples: the whole file runs in well under a minute on 2 cores."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from stitchmesh import render
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_YARN, provenance
from stitchmesh.render_scene import Camera, Settings, camera_for, write_curves, yarn_segments

from stitchmesh import render_mitsuba as rm


@pytest.fixture(scope="module")
def mi():
    """Mitsuba (in .[test], so CI runs these tests; absent, they fail with the install command
    rather than skip)."""
    return rm.load_mitsuba()


@pytest.fixture(scope="module")
def swatch_file(tmp_path_factory):
    """A 6 x 6 stitch stockinette swatch (560 control points) made into yarn, in the xy plane."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.numerics import generators
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_gen.kernel import auto_radius, face_models, generate

    v, o, c = generators.GENERATORS["sheet"](width=0.03, height=0.024, columns=2, rows=2)
    res = tessellate(label_mesh(v, o, c, stage_defaults("label")).mesh, (0.005, 0.004),
                     stage_defaults("tessellate"))
    models, face_model = face_models(res.mesh, load_catalog())
    y = generate(res.mesh, models, face_model, auto_radius(res.mesh))
    path = str(tmp_path_factory.mktemp("mitsuba") / "swatch.h5")
    write_stage_file(path, StageFile(KIND_YARN, res.mesh, provenance("yarn-gen", {}, "test", "m"),
                                     res.input_mesh, y))
    return path


def test_variant_is_scalar_without_a_new_llvm(mi, monkeypatch):
    """Debian 12's LLVM 14/15 cannot run llvm_ad_rgb: without a libLLVM >= 17 the variant is
    scalar_rgb, and the choice is logged by render."""
    if rm.llvm_library() is None:
        assert mi.variant() == rm.SCALAR
    else:
        assert mi.variant() in (rm.SCALAR, rm.LLVM)


def test_a_straight_yarn_covers_its_diameter(mi, tmp_path):
    """A straight yarn of radius r along x, seen orthographically from +z (2 scene units across
    200 pixels): every column's coverage adds up to 2 r / pixel within 1 pixel, and the median
    column's pixels covered at least half do too."""
    r, width = 0.0437, 200
    x = np.linspace(-1.5, 1.5, 9)
    pts = np.stack([x, 0.1 * np.ones(9), np.zeros(9)], axis=1)
    path = str(tmp_path / "line.txt")
    write_curves(path, yarn_segments(pts, np.full(9, r), closed=False))
    settings = Settings(width=width, height=120, spp=16)
    cam = Camera(np.array([0.0, 0, 5]), np.zeros(3), np.array([0.0, 1, 0]), 30.0)
    scene = mi.load_dict({"type": "scene", "sensor": rm.sensor(mi, cam, settings, 1.0, "rgba"),
                          "integrator": {"type": "path", "max_depth": 2, "hide_emitters": True},
                          "yarn": {"type": "bsplinecurve", "filename": path}})
    alpha = rm.render_image(mi, scene, settings)[..., 3]
    pixel = 2.0 / width
    covered = alpha.sum(axis=0)                  # covered pixels per column, edges fractional
    assert np.abs(covered - 2 * r / pixel).max() <= 1.0          # measured 0.49-0.51
    assert np.abs(np.median((alpha >= 0.5).sum(axis=0)) - 2 * r / pixel) <= 1.0
    rows = np.flatnonzero(alpha.max(axis=1) >= 0.5)       # above the centre: y = +0.1 is up
    assert rows.mean() < 60


def test_same_seed_same_picture_other_seed_another(mi, swatch_file, tmp_path):
    sf = read_stage_file(swatch_file)
    settings = Settings(width=48, height=36, spp=2, view="front", seed=3)
    scene = rm.build_scene(mi, sf, settings, str(tmp_path))
    a = rm.render_image(mi, scene, settings)
    b = rm.render_image(mi, scene, settings)
    settings.seed = 4
    c = rm.render_image(mi, scene, settings)
    assert np.array_equal(a, b)          # bit for bit (box filter; 1 spp passes on llvm)
    assert not np.array_equal(a, c) and np.abs(a - c).mean() > 1e-4


def vtk_mask(sf, settings: Settings) -> np.ndarray:
    """(h, w) bool: where the VTK picture (stitchmesh-render's yarn tubes and camera; the faint
    stitch mesh kept for the camera's bounds but drawn fully transparent) shows yarn."""
    import pyvista as pv

    from stitchmesh.formats.vtk import faces_grid

    grid = pv.wrap(faces_grid(sf.mesh))
    pl = pv.Plotter(off_screen=True, window_size=(settings.width, settings.height))
    pl.set_background("white")
    pl.add_mesh(grid, opacity=0.0)
    pl.add_mesh(render.yarn_tubes(sf, per_segment=8, sides=16), color="black", lighting=False)
    render.place_camera(pl, sf, grid.length, render.view_frame(settings.up)[settings.view],
                        settings.up, settings.focus, settings.zoom, "swatch")
    img = pl.screenshot(return_img=True)
    pl.close()
    return img[..., :3].mean(axis=2) < 128


@pytest.mark.parametrize("focus, zoom, size", [([0.015, 0.012, 0.0], 3.0, (200, 150)),
                                               ("all", 1.0, (160, 160))])
def test_yarn_mask_matches_the_vtk_picture(mi, swatch_file, tmp_path, focus, zoom, size):
    """Same file, same camera keys: the render's yarn mask and the VTK picture's overlap with
    IoU >= 0.9 in a close-up (yarn about 10 pixels wide); framing the whole swatch (yarn 2-3
    pixels wide, where half a pixel of outline is a large share) their bounding boxes agree
    within 2 pixels and IoU >= 0.7 (measured 0.94 and 0.76)."""
    sf = read_stage_file(swatch_file)
    settings = Settings(width=size[0], height=size[1], spp=4, view="front", focus=focus,
                        zoom=zoom)
    ours = rm.coverage(mi, sf, settings, str(tmp_path)) >= 0.5
    theirs = vtk_mask(sf, settings)
    iou = (ours & theirs).sum() / (ours | theirs).sum()
    if focus == "all":
        box = lambda m: np.array([np.flatnonzero(m.any(0))[[0, -1]], np.flatnonzero(m.any(1))[[0, -1]]])
        assert np.abs(box(ours) - box(theirs)).max() <= 2 and iou >= 0.7
    else:
        assert iou >= 0.9


def test_the_cli_writes_the_picture_and_exr(swatch_file, tmp_path, capsys):
    from PIL import Image

    out, exr = str(tmp_path / "r.png"), str(tmp_path / "r.exr")
    code = render.main([swatch_file, "--engine", "mitsuba", "--views", "front", "--resolution",
                        "40x30", "--spp", "2", "--plies", "3", "-o", out, "--exr", exr])
    assert code == 0
    assert Image.open(out).size == (40, 30)
    assert read_exr_size(exr) == (30, 40)
    err = capsys.readouterr().err
    from stitchmesh.render_mitsuba import pick_variant

    assert pick_variant() in err                      # the log names the variant it used
    assert "2/2 spp" in err


def read_exr_size(path: str) -> tuple[int, int]:
    import mitsuba as mi

    return tuple(np.array(mi.Bitmap(path)).shape[:2])


def test_without_mitsuba_the_tool_refuses_with_the_install_command(swatch_file, tmp_path,
                                                                    monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mitsuba", None)        # import mitsuba -> ImportError
    out = tmp_path / "none.png"
    code = render.main([swatch_file, "--engine", "mitsuba", "--views", "front", "-o", str(out)])
    assert code == 2 and not out.exists()
    assert "pip install -e '.[render]'" in capsys.readouterr().err


def test_mitsuba_hits_the_tube_about_our_catmull_rom_curve(mi, tmp_path):
    """Rays shot down at a closed, wavy yarn hit Mitsuba's surface at distance r from our own
    Catmull-Rom sampling of the centre line (to float32 precision): the conversion and the
    file's control-point order are what Mitsuba reads."""
    from stitchmesh.numerics.splines import sample

    a = 2 * np.pi * np.arange(11) / 11
    pts = np.stack([np.cos(a), np.sin(a) * 0.8, 0.2 * np.sin(3 * a)], axis=1)
    r = 0.05
    path = str(tmp_path / "ring.txt")
    write_curves(path, yarn_segments(pts, np.full(11, r), closed=True))
    scene = mi.load_dict({"type": "scene", "yarn": {"type": "bsplinecurve", "filename": path}})
    dense, _ = sample(pts, True, 400)
    gaps = []
    for x in np.linspace(-1.1, 1.1, 23):
        for y in np.linspace(-0.9, 0.9, 19):
            si = scene.ray_intersect(mi.Ray3f([float(x), float(y), 5.0], [0.0, 0.0, -1.0]))
            if np.array(si.is_valid()).ravel()[0]:            # scalar bool or width-1 array
                p = np.array(si.p, np.float64).reshape(3)
                gaps.append(np.linalg.norm(dense - p, axis=1).min() - r)
    assert len(gaps) > 20
    assert np.abs(gaps).max() < 5e-5        # measured 6e-6; the raw Catmull-Rom points: 0.085


def test_plies_pack_inside_the_yarn_and_close_on_a_closed_yarn():
    from stitchmesh.numerics.splines import sample
    from stitchmesh.render_scene import ply_curves, ply_radius

    assert np.isclose(ply_radius(1.0, 2), 0.5) and np.isclose(ply_radius(1.0, 4), 0.4142, atol=1e-4)
    a = 2 * np.pi * np.arange(16) / 16
    pts = np.stack([np.cos(a), np.sin(a), np.zeros(16)], axis=1)
    r = 0.05
    plies = ply_curves(pts, np.full(16, r), True, 3, 0.25)
    dense, _ = sample(pts, True, 200)
    rp = ply_radius(r, 3)
    for q, rq in plies:
        assert np.allclose(rq, rp)
        d = np.array([np.linalg.norm(dense - p, axis=1).min() for p in q])
        assert np.abs(d - (r - rp)).max() < 0.02 * r          # on the helix about the centre
    # neighbouring plies at the same sample are 2 pi / 3 apart: 2 (r - rp) sin(pi/3) = 2 rp
    gap = np.linalg.norm(plies[0][0] - plies[1][0], axis=1)
    assert np.allclose(gap, 2 * rp, rtol=0.02)


@pytest.mark.parametrize("view", ["top", "front", "iso"])
def test_the_light_stays_out_of_the_picture(mi, swatch_file, tmp_path, view):
    """The area light sits 47 degrees off the view axis, so no view looks into its dark back
    (a top view once did: a black picture); the ground and the environment fill the rest."""
    sf = read_stage_file(swatch_file)
    settings = Settings(width=40, height=30, spp=2, view=view)
    img = rm.render_image(mi, rm.build_scene(mi, sf, settings, str(tmp_path)), settings)
    assert (img.max(axis=2) < 0.02).mean() < 0.02


@pytest.mark.parametrize("option, value", [
    ("--resolution", "100000x100000"), ("--resolution", "7x600"), ("--resolution", "axb"),
    ("--spp", "0"), ("--spp", "100000000"), ("--seed", "-1"), ("--twist", "nan"),
    ("--twist", "0"), ("--views", "front,iso")])
def test_a_size_out_of_range_is_refused_naming_the_option_before_any_work(swatch_file, tmp_path,
                                                                         capsys, option, value):
    out = tmp_path / "bad.png"
    args = [swatch_file, "--engine", "mitsuba", "-o", str(out), option, value]
    if option != "--views":
        args += ["--views", "front"]
    assert render.main(args) == 2
    err = capsys.readouterr().err
    assert f"{option}: {option}" in err and "fix:" in err
    assert not out.exists()
