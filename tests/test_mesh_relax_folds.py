"""mesh-relax on a surface that folds (issue 29 item 4).

A T-shirt remeshed far too coarsely (about 1,500 stitch faces, 29 x 24 mm stitches, faces of
4 x 3 stitches) gets long thin underarm faces with reflex corners, whose Catmull-Clark
surface pleats (neighbouring triangles turn by up to 170 degrees). tessellate refuses its
collapsed stitch faces; with that check off (as a stitch mesh from another tool may come),
mesh-relax stalls at step 1 there ("no fraction of the step lowered the energy") and now says
why: it names the faces where the surface folds over, with the fix. The same shirt at a finer
stitch has no pleat and relaxes. (Folds are a diagnosis, not a refusal: a remeshed cap's hole
notches fold their surface by 120 to 150 degrees and relax with no face inverted.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stitchmesh.errors import RelaxError
from stitchmesh.numerics import garment_shapes
from stitchmesh.numerics.mvc import polygon_plane_coordinates_batched
from stitchmesh.numerics.subdivision import folded_faces, subdivide
from stitchmesh.numerics.triangles import fan_triangulate
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.mesh_relax.kernel import relax
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate

SEEDS = [{"lowest": "y"}, {"point": [0.48, 0.528, 0.0]}, {"point": [-0.48, 0.528, 0.0]}]


def _shirt(faces: int):
    """(stitch mesh, labelled mesh) of the T-shirt at a stitch size for about ``faces`` stitch
    faces (1.2 : 1), seeded at the hem and both cuffs."""
    v, o, c = garment_shapes.GENERATORS["tshirt"]()
    T, _ = fan_triangulate(o, c)
    area = 0.5 * np.linalg.norm(np.cross(v[T[:, 1]] - v[T[:, 0]], v[T[:, 2]] - v[T[:, 0]]),
                                axis=1).sum()
    h = math.sqrt(area / faces / 1.2)
    size = (round(1.2 * h, 4), round(h, 4))           # as bench/garment_suite_bench.py
    lm = remesh(v, o, c, dict(stage_defaults("remesh"), seeds=SEEDS), size).mesh
    # tessellate's own check refuses the coarse shirt's collapsed stitch faces; it is off
    # here, so that mesh-relax's guard (for stitch meshes other tools wrote) is what is tried
    return tessellate(lm, size, dict(stage_defaults("tessellate"), min_face_area=0.0)).mesh, lm


def _reflex(lm, f: int) -> bool:
    P = lm.vertices[lm.face_vertices[lm.face_offsets[f]:lm.face_offsets[f + 1]]]
    uv = polygon_plane_coordinates_batched(P[None])[0]
    e = np.roll(uv, -1, axis=0) - uv
    turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    area = 0.5 * np.sum(uv[:, 0] * np.roll(uv, -1, axis=0)[:, 1]
                        - np.roll(uv, -1, axis=0)[:, 0] * uv[:, 1])
    return bool((turn * np.sign(area) < 0).any())


def test_a_stall_on_a_pleated_surface_names_the_folded_faces():
    sm, lm = _shirt(1500)
    assert len(lm.face_offsets) - 1 == 125 and sm.n_faces > 1000
    faces, turn = folded_faces(subdivide(lm.vertices, lm.face_offsets, lm.face_vertices, 3))
    assert len(faces) and turn.max() > 150.0
    # the pleats are at faces with a reflex corner or beside them
    assert sum(_reflex(lm, int(f)) for f in faces) >= len(faces) // 2
    steps = []
    with pytest.raises(RelaxError) as err:
        relax(sm, lm, stage_defaults("mesh-relax"), on_step=lambda *a: steps.append(a))
    assert steps == []
    message = str(err.value)
    assert "stalled at step 1" in message and "folds over" in message
    assert f"{faces[0]} (" in message
    assert "face_stitches" in err.value.fix


def test_the_same_shirt_at_a_finer_stitch_relaxes():
    sm, lm = _shirt(6000)
    faces, _ = folded_faces(subdivide(lm.vertices, lm.face_offsets, lm.face_vertices, 3))
    assert len(faces) == 0
    res = relax(sm, lm, dict(stage_defaults("mesh-relax"), max_steps=30))
    assert len(res.history["step"]) == 30             # every step was taken
    assert res.history["energy"][-1] < res.history["energy"][0]
    assert len(res.inverted) == 0
