"""tessellate refuses nearly collapsed stitch faces, naming them (issue 29 item 4a): a plush toy
got 30 faces under a tenth of the median area and mesh-relax stalled at its first step. A face
under ``min_face_area`` x the median area of the stitch faces with as many corners is refused
with its id, its input face and its area; our own scenes' stitch meshes have none."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_tool, write_obj
from stitchmesh.config import load_pipeline
from stitchmesh.errors import TessellateError
from stitchmesh.registry import stage_defaults
from stitchmesh.sources import load_source
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.tessellate.placement import face_areas, reference_areas

SIZE = (0.025, 0.02)
THIN = 0.001     # the height of one row of the sheet below: a twentieth of a wale


def thin_row_sheet() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4 x 4 quad sheet 0.1 wide whose third row of faces is THIN high (the others 0.1): its
    stitch faces are 0.05 of the others' area. Returns (vertices (25, 3), offsets (17,),
    corners (64,)); faces 8..11 are the thin row."""
    ys = np.array([0.0, 0.1, 0.2, 0.2 + THIN, 0.3 + THIN])
    x, y = np.meshgrid(np.linspace(0.0, 0.1, 5), ys)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    quads = [[r * 5 + c, r * 5 + c + 1, (r + 1) * 5 + c + 1, (r + 1) * 5 + c]
             for r in range(4) for c in range(4)]
    return vertices, np.arange(0, 65, 4), np.array(quads).ravel()


def labelled(v, o, c):
    return label_mesh(v, o, c, stage_defaults("label")).mesh


def areas_of(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(areas (Fs,), each over the median of its kind (Fs,)) of a stitch mesh."""
    a = face_areas(mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    return a, a / reference_areas(a, np.diff(mesh.face_offsets))


def test_vector_area_of_a_square_a_triangle_and_a_folded_quad():
    V = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [1, 1, 5]], float)
    offsets = np.array([0, 4, 7, 11])
    corners = np.array([0, 1, 2, 3, 0, 1, 4, 0, 1, 3, 2])     # the last one a bow tie
    a = face_areas(V, offsets, corners)
    assert a[0] == pytest.approx(2.0)
    assert a[1] == pytest.approx(0.5 * 2 * np.hypot(1, 5))
    assert a[2] == pytest.approx(0.0, abs=1e-12)


def test_a_row_far_lower_than_a_wale_is_refused_naming_its_faces():
    lm = labelled(*thin_row_sheet())
    thin = np.flatnonzero(np.isclose(np.ptp(
        lm.vertices[lm.face_vertices].reshape(-1, 4, 3)[:, :, 1], axis=1), THIN))
    assert len(thin) == 4
    with pytest.raises(TessellateError) as err:
        tessellate(lm, SIZE, stage_defaults("tessellate"))
    e = err.value
    assert sorted(e.faces) == thin.tolist()
    assert e.element.startswith("stitch face ") and f"(input face {e.faces[0]})" in e.element
    assert "0.050 x the median" in str(e) and "min_face_area = 0" in e.fix
    result = tessellate(lm, SIZE, dict(stage_defaults("tessellate"), min_face_area=0.0))
    _, rel = areas_of(result.mesh)
    small = np.flatnonzero(rel < 0.1)
    assert np.unique(result.mesh.face_parent[small]).tolist() == thin.tolist()
    assert rel[small] == pytest.approx(THIN / 0.02)


def test_a_row_a_third_of_a_wale_high_passes():
    """0.2 x the median: under the old rows but above min_face_area."""
    v, o, c = thin_row_sheet()
    v[v[:, 1] > 0.2, 1] += 0.004 - THIN
    mesh = tessellate(labelled(v, o, c), SIZE, stage_defaults("tessellate")).mesh
    assert areas_of(mesh)[1].min() == pytest.approx(0.2)


def test_the_cli_refuses_leaves_no_output_and_marks_the_input_faces(tmp_path):
    obj = write_obj(str(tmp_path / "thin.obj"), *thin_row_sheet())
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text('[pipeline]\ndefault_scene = "s"\n[scenes.s]\ninput = "thin.obj"\n'
                   f'stitch_size = {list(SIZE)}\n')
    label = tmp_path / "label.h5"
    res = run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(label))
    assert res.returncode == 0, res.stderr
    out = tmp_path / "tessellate.h5"
    res = run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(out))
    assert res.returncode == 2
    assert "nearly collapsed" in res.stderr and "input face" in res.stderr
    assert not out.exists()
    error_vtu = tmp_path / "tessellate-error.vtu"
    assert error_vtu.exists() and str(error_vtu) in res.stderr
    res = run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(out),
                   "--set", "min_face_area=0")
    assert res.returncode == 0, res.stderr
    assert out.exists() and not error_vtu.exists()
    with h5py.File(out) as fh:
        assert fh.attrs["kind"] == "stitch-mesh"


def test_min_face_area_is_a_fraction_below_one():
    from stitchmesh.errors import ConfigError
    from stitchmesh.stages.tessellate.spec import STAGE

    for bad in (-0.1, 1.0, "0.1"):
        with pytest.raises(ConfigError) as err:
            STAGE.check_table({"min_face_area": bad}, "tessellate", "pipeline.toml")
        assert "min_face_area" in err.value.element


PIPELINE = load_pipeline(os.path.join(ROOT, "pipeline.toml"))
# dress and trousers (45 s of remesh between them) are left out: tests/test_remesh.py's arcsim
# test remeshes and tessellates the same meshes with the same stitch size and remesh defaults,
# the small-face check on, so a collapsed face there fails that test
COVERED_ELSEWHERE = ("dress", "trousers")
SCENES = [name for name in PIPELINE.own_scenes if "tessellate" in PIPELINE.scene(name).stages
          and name not in COVERED_ELSEWHERE]


def scene_labelled(name: str):
    """The labelled mesh a scene's label or remesh stage makes, in this process."""
    scene = PIPELINE.scene(name)
    if isinstance(scene.input, str) and not os.path.exists(scene.input):
        pytest.skip(f"{scene.input} is absent (../shared/data is not laid out here)")
    mesh, _ = load_source(scene.input)
    if "remesh" in scene.stages:
        params = PIPELINE.stage_parameters(scene, "remesh")
        return remesh(mesh.vertices, mesh.offsets, mesh.corners, params, scene.stitch_size).mesh
    params = PIPELINE.stage_parameters(scene, "label")
    return label_mesh(mesh.vertices, mesh.offsets, mesh.corners, params).mesh


@pytest.mark.parametrize("name", SCENES)
def test_our_scenes_have_no_nearly_collapsed_stitch_face(name):
    scene = PIPELINE.scene(name)
    result = tessellate(scene_labelled(name), scene.stitch_size,
                        PIPELINE.stage_parameters(scene, "tessellate"))
    _, rel = areas_of(result.mesh)
    assert rel.min() >= 0.1
