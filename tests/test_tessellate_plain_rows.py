"""tessellate keeps requested stitch rows free of shaping (issue 29 item 6b): a remeshed garment
has increases in nearly every band, so a pattern that changes stitch counts found no 6 plain
rows. ``[tessellate] plain_rows = [[start, stop]]`` holds those stitch rows at one count per
input face, moves the shaping to the rows outside, and the pattern stage places a 6-row pattern
there."""

from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import ROOT
from stitch_checks import assert_valid_stitch_mesh, row_stitch_counts
from stitchmesh.catalog import load_catalog
from stitchmesh.config import load_pipeline
from stitchmesh.errors import ConfigError, TessellateError
from stitchmesh.numerics import generators
from stitchmesh.registry import stage_defaults
from stitchmesh.sources import load_source
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.tessellate.spec import STAGE

PIPELINE = load_pipeline(os.path.join(ROOT, "pipeline.toml"))
CATALOG = load_catalog()
BAND = [30, 42]          # stitch rows 30..41 of the branching tube: 7 of them shaped as it is
PLAIN_TYPES = {"k", "p"}


def params(**overrides) -> dict:
    return dict(stage_defaults("tessellate"), **overrides)


@pytest.fixture(scope="module")
def branching():
    """The branching scene's remeshed tube (a trunk widening into two branches) and its
    stitch size."""
    scene = PIPELINE.scene("branching")
    mesh, _ = load_source(scene.input)
    lm = remesh(mesh.vertices, mesh.offsets, mesh.corners,
                PIPELINE.stage_parameters(scene, "remesh"), scene.stitch_size).mesh
    return lm, scene.stitch_size


def shaped_faces(mesh, rows) -> np.ndarray:
    """(k,) ids of the faces in stitch rows ``rows`` that are not one stitch in, one out."""
    top = mesh.face_top_count()
    return np.flatnonzero(np.isin(mesh.face_row, list(rows))
                          & ((mesh.face_bottom_count != 1) | (top != 1)))


def test_held_rows_keep_their_count_and_the_shaping_moves_out(branching):
    lm, size = branching
    rows = range(*BAND)
    before = tessellate(lm, size, params()).mesh
    assert len(shaped_faces(before, rows)) >= 10
    assert len(np.unique(before.face_row[shaped_faces(before, rows)])) >= 4
    result = tessellate(lm, size, params(plain_rows=[BAND]))
    mesh = result.mesh
    assert_valid_stitch_mesh(mesh, result.input_mesh)
    assert len(shaped_faces(mesh, rows)) == 0
    names = np.asarray(mesh.stitch_type_names)[mesh.face_stitch_type]
    assert set(names[np.isin(mesh.face_row, list(rows))]) <= PLAIN_TYPES
    bottom, top = row_stitch_counts(mesh)
    assert len(set(bottom[BAND[0]:BAND[1]]) | set(top[BAND[0]:BAND[1]])) == 1
    # no stitch lost between the rows in and around the band (beyond it the tube branches)
    near = slice(BAND[0] - 3, BAND[1] + 3)
    assert np.array_equal(top[near], bottom[BAND[0] - 2:BAND[1] + 4])
    # the shaping the band would have had is made up in the rows after it
    after = shaped_faces(mesh, range(BAND[1], BAND[1] + 3))
    assert len(after) > len(shaped_faces(before, range(BAND[1], BAND[1] + 3)))
    assert any("held at the stitch count of their bottom" in n for n in result.notes)


def test_a_six_row_pattern_fits_the_held_rows_and_not_the_shaped_ones(branching):
    lm, size = branching
    edit = {"op": "pattern", "pattern": "diagonal-eyelets", "tiling": "partial",
            "rows": [BAND[0], BAND[0] + 6]}
    held = tessellate(lm, size, params(plain_rows=[BAND]))
    out = run_edits(held.mesh, held.input_mesh, [edit], CATALOG, PatternLibrary(CATALOG))
    names = np.asarray(out.mesh.stitch_type_names)[out.mesh.face_stitch_type]
    assert "d12k" in set(names[out.mesh.face_row == BAND[0]])
    plain = tessellate(lm, size, params())
    with pytest.raises(ConfigError, match="must be plain stitches"):
        run_edits(plain.mesh, plain.input_mesh, [edit], CATALOG, PatternLibrary(CATALOG))


def test_a_cone_holds_its_rows_one_edge_to_one():
    """A labelled frustum (every input face a quad, one course edge below and one above):
    each held face's top edge takes its bottom edge's value."""
    scene = PIPELINE.scene("taper")
    mesh, _ = load_source(scene.input)
    lm = label_mesh(mesh.vertices, mesh.offsets, mesh.corners,
                    PIPELINE.stage_parameters(scene, "label")).mesh
    band = [20, 32]
    before = tessellate(lm, scene.stitch_size, params()).mesh
    assert len(shaped_faces(before, range(*band))) > 0
    result = tessellate(lm, scene.stitch_size, params(plain_rows=[band]))
    assert len(shaped_faces(result.mesh, range(*band))) == 0
    bottom, _ = row_stitch_counts(result.mesh)
    assert len(set(bottom[band[0]:band[1]])) == 1
    assert bottom[-1] == row_stitch_counts(before)[0][-1]      # the top still as long


def test_rows_closing_to_an_apex_cannot_be_held():
    v, o, c = generators.hat(0.09, segments=24, rings=8)
    lm = label_mesh(v, o, c, dict(stage_defaults("label"),
                                  seeds=[{"lowest": "y", "extent": "loop"}])).mesh
    size = (0.005, 0.004)
    total = int(tessellate(lm, size, params()).mesh.face_row.max()) + 1
    with pytest.raises(TessellateError) as err:
        tessellate(lm, size, params(plain_rows=[[total - 2, total]]))
    assert err.value.element == "key tessellate.plain_rows" and err.value.faces
    assert (lm.face_row[err.value.faces] == lm.face_row.max()).all()


@pytest.mark.parametrize("value, element", [
    ("10..16", "key tessellate.plain_rows"),
    ([[5, 5]], "key tessellate.plain_rows[0]"),
    ([[6, 3]], "key tessellate.plain_rows[0]"),
    ([[-1, 3]], "key tessellate.plain_rows[0]"),
    ([[0, 3, 5]], "key tessellate.plain_rows[0]"),
    ([[0, 20_000_000]], "key tessellate.plain_rows[0]"),
    ([[10, 20], [15, 25]], "key tessellate.plain_rows[1]"),
    ([[10, 20], [0, 5]], "key tessellate.plain_rows[1]"),
    ([[i, i + 1] for i in range(0, 2002, 2)], "key tessellate.plain_rows"),
])
def test_bad_ranges_are_refused_naming_the_key(value, element):
    with pytest.raises(ConfigError) as err:
        STAGE.check_table({"plain_rows": value}, "tessellate", "pipeline.toml")
    assert err.value.element == element and err.value.fix


def test_ranges_in_order_pass_and_one_past_the_mesh_is_refused(branching):
    STAGE.check_table({"plain_rows": [[0, 4], [4, 8], [20, 30]]}, "tessellate", "pipeline.toml")
    lm, size = branching
    total = int(tessellate(lm, size, params()).mesh.face_row.max()) + 1
    with pytest.raises(ConfigError) as err:
        tessellate(lm, size, params(plain_rows=[[0, 4], [total - 2, total + 1]]))
    assert err.value.element == "key tessellate.plain_rows[1]"
    assert f"{total} stitch rows" in str(err.value)
