"""Partial tiling on rows of any width (issue 29 item 6): on a remeshed piece whose first rows
are narrower than the pattern (a front edge, the rows fanning out of a seed point), the narrow
rows keep their stitches as untiled border and the wide rows take the pattern; a region no row
of which is as wide as the pattern is still refused."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError
from stitchmesh.numerics import generators
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate

SIZE = (0.006, 0.005)
CATALOG = load_catalog()


@pytest.fixture(scope="module")
def egg():
    """An ellipsoid knitted from its bottom tip: its first stitch rows are 4 faces wide."""
    V, o, c = generators.ellipsoid(0.1, 0.15, 0.1, 24)
    r = remesh(V, o, c, dict(stage_defaults("remesh"), seeds=[{"point": [0, -0.15, 0]}]), SIZE)
    res = tessellate(r.mesh, SIZE, stage_defaults("tessellate"))
    return res


def type_names(mesh) -> np.ndarray:
    return np.asarray(mesh.stitch_type_names)[mesh.face_stitch_type]


def test_narrow_rows_stay_border_and_wide_rows_take_the_pattern(egg):
    m = egg.mesh
    widths = np.bincount(m.face_row)
    assert widths[0] < 8 and widths[1] < 8 and widths[:6].max() >= 8   # basketweave: 8 wide
    out = run_edits(m, egg.input_mesh, [{"op": "pattern", "pattern": "basketweave",
                                         "tiling": "partial", "rows": [0, 6]}],
                    CATALOG, PatternLibrary(CATALOG)).mesh
    before, after = type_names(m), type_names(out)
    for row in np.flatnonzero(widths[:6] < 8):
        assert (after[out.face_row == row] == before[m.face_row == row]).all()
    wide = int(np.flatnonzero(widths[:6] >= 8)[0])
    assert {"k", "p"} <= set(after[out.face_row == wide])


def test_a_region_no_row_of_which_fits_the_pattern_is_refused(egg):
    with pytest.raises(ConfigError, match=r"8 stitches wide but the region has only 4"):
        run_edits(egg.mesh, egg.input_mesh, [{"op": "pattern", "pattern": "basketweave",
                                              "tiling": "partial", "rows": [0, 2]}],
                  CATALOG, PatternLibrary(CATALOG))
