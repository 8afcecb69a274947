"""tessellate refuses, naming them, labelled faces whose stitches would fall outside them (issue
29 item 4: no degenerate geometry reaches mesh-relax): a remeshed T-shirt at a stitch size so
coarse that its five- and six-sided faces are far from flat put stitch vertices metres away,
and mesh-relax stalled at its first step."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.errors import TessellateError
from stitchmesh.numerics import garment_shapes
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.tessellate.placement import stray_faces

SEEDS = [{"lowest": "y"}, {"point": [0.48, 0.528, 0.0]}, {"point": [-0.48, 0.528, 0.0]}]


def test_a_shirt_remeshed_too_coarsely_is_refused_naming_the_bent_face():
    v, o, c = garment_shapes.tshirt()
    coarse = (0.026, 0.0217)
    lm = remesh(v, o, c, dict(stage_defaults("remesh"), seeds=SEEDS), coarse).mesh
    with pytest.raises(TessellateError) as err:
        tessellate(lm, coarse, stage_defaults("tessellate"))
    faces = err.value.faces
    assert faces and err.value.element == f"face {faces[0]}"
    assert (np.diff(lm.face_offsets)[faces] > 4).any()
    assert "smaller stitch_size" in err.value.fix


def test_a_point_inside_its_face_is_not_stray_and_one_far_outside_is():
    """A unit square face: its centre and a point just past a corner (within a quarter of the
    diagonal) pass; a point two diagonals away names the face."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    o, c = np.array([0, 4]), np.arange(4)
    inside = np.array([[0.5, 0.5, 0.0], [1.2, 1.2, 0.0]])
    assert stray_faces(V, o, c, np.zeros(2, np.int64), inside).size == 0
    assert stray_faces(V, o, c, np.zeros(1, np.int64), np.array([[3.0, 3.0, 0.0]])).tolist() == [0]
