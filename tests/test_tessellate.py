"""tessellate: the stitch-mesh invariants on every built-in scene and generated mesh, stitch
sizes on the tube, increases and decreases forming seams on the tapered tube and the hat,
pentagons, triangles and several pieces, marked seams and mismatched wale directions."""

from __future__ import annotations

import os

import numpy as np
import pytest

from conftest import GENERATED, ROOT, label_params
from stitch_checks import assert_valid_stitch_mesh, row_stitch_counts
from stitchmesh.config import load_pipeline
from stitchmesh.formats.schema import SHAPE_NAMES
from stitchmesh.registry import stage_defaults
from stitchmesh.errors import ConfigError, TessellateError
from stitchmesh.formats.schema import EDGE_WALE, FLAG_MISMATCH, FLAG_SEAM
from stitchmesh.sources import generate
from stitchmesh.sources import read_mesh_file
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.remesh.kernel import remesh
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.tessellate.levels import level_counts

PIPELINE = load_pipeline(os.path.join(ROOT, "pipeline.toml"))


def params(**overrides) -> dict:
    p = {k: (list(v) if isinstance(v, list) else v) for k, v in stage_defaults("tessellate").items()}
    p.update(overrides)
    return p


def scene_meshes(name: str):
    """(labelled mesh, stitch-mesh result, scene) of a pipeline.toml scene."""
    scene = PIPELINE.scene(name)
    if isinstance(scene.input, str):                   # a mesh file (../shared's, for two)
        if not os.path.exists(scene.input):
            pytest.skip(f"{scene.input} is absent (../shared/data is not laid out here)")
        src = read_mesh_file(scene.input)
    else:
        src = generate(scene.input["generator"],
                       {k: v for k, v in scene.input.items() if k != "generator"})
    if scene.stages[0] == "remesh":
        lm = remesh(src.vertices, src.offsets, src.corners,
                    PIPELINE.stage_parameters(scene, "remesh"), scene.stitch_size).mesh
    else:
        lm = label_mesh(src.vertices, src.offsets, src.corners,
                        PIPELINE.stage_parameters(scene, "label")).mesh
    res = tessellate(lm, scene.stitch_size, PIPELINE.stage_parameters(scene, "tessellate"))
    return lm, res, scene


@pytest.mark.parametrize("name", sorted(PIPELINE.scenes))
def test_builtin_scene_gives_a_valid_stitch_mesh(name):
    lm, res, _ = scene_meshes(name)
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    if lm.mismatched_edges().size == 0:        # (a split through a bridge mismatches)
        bottom, top = row_stitch_counts(res.mesh)
        # no stitch is lost between consecutive stitch rows
        assert np.array_equal(top[:-1], bottom[1:])


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_generated_mesh_gives_a_valid_stitch_mesh(name):
    v, o, c = GENERATED[name]()
    seeds = [{"lowest": "y", "extent": "loop"}] if name == "hat" else [{"lowest": "y"}]
    lm = label_mesh(v, o, c, label_params(seeds=seeds)).mesh
    res = tessellate(lm, (0.07, 0.09), params())
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)


def test_tube_stitch_edges_are_within_ten_percent_of_the_stitch_size():
    _, res, scene = scene_meshes("tube")
    sm = res.mesh
    width, height = scene.stitch_size
    length = np.linalg.norm(sm.vertices[sm.edges[:, 1]] - sm.vertices[sm.edges[:, 0]], axis=1)
    target = np.where(sm.edge_label == EDGE_WALE, height, width)
    ratio = length / target
    assert 0.9 <= ratio.min() and ratio.max() <= 1.1, (ratio.min(), ratio.max())
    assert (sm.face_sizes() == 4).all()


def _column_angles(lm, sm, faces):
    """Angle around the y axis of the input wale edge each face lies against (None if none)."""
    out = []
    for f in faces:
        slots = sm.face_edges[sm.face_offsets[f]:sm.face_offsets[f + 1]]
        parents = sm.edge_parent_edge[slots]
        wale_parents = [p for p in parents if p >= 0 and lm.edge_label[p] == EDGE_WALE]
        if not wale_parents:
            out.append(None)
            continue
        mid = lm.vertices[lm.edges[wale_parents[0]]].mean(axis=0)
        out.append(round(float(np.degrees(np.arctan2(-mid[2], mid[0]))) % 360, 3))
    return out


@pytest.mark.parametrize("name, shape", [("taper", (1, 2)), ("hat", (2, 1))])
def test_increases_and_decreases_follow_the_circumference_and_line_up_into_seams(name, shape):
    lm, res, scene = scene_meshes(name)
    sm = res.mesh
    bottom, top = row_stitch_counts(sm)
    b, t = sm.face_bottom_count, sm.face_top_count()
    changing = np.flatnonzero(sm.face_shape() == ["1-1", "1-2", "1-3", "2-1", "3-1"].index(
        f"{shape[0]}-{shape[1]}"))
    assert changing.size > 0
    # every extra (or lost) stitch is one of these faces, apart from the faces of a closed
    # crown's last row, which end the row at the apex; the stitch count grows (or shrinks) with
    # the circumference of the input rings
    row_end = np.flatnonzero(sm.face_shape() == SHAPE_NAMES.index("row end"))
    assert set(sm.face_row[row_end].tolist()) <= {sm.n_rows() - 1}
    plain = np.setdiff1d(np.arange(sm.n_faces), np.concatenate([changing, row_end]))
    assert (t[plain] == b[plain]).all()
    assert (int(np.sum(t[changing] - b[changing])) + int(np.sum(t[row_end] - b[row_end]))
            == int(top[-1] - bottom[0]))
    assert (row_end.size > 0) == (name == "hat")
    input_n = res.input_mesh.edge_tessellation
    course = lm.edge_label != EDGE_WALE
    ring_y = np.round(lm.vertices[lm.edges[:, 0], 1], 9)
    per_ring = {y: int(input_n[course & (ring_y == y)].sum()) for y in np.unique(ring_y[course])}
    ys = sorted(per_ring)
    expected_change = sum(per_ring[ys[i + 1]] - per_ring[ys[i]] for i in range(len(ys) - 1))
    total_change = int(np.sum(t[changing] - b[changing]))
    assert total_change == expected_change
    # they lie against the input mesh's wale edges, and those columns line up over several rows
    angles = _column_angles(lm, sm, changing)
    assert None not in angles
    columns, hits = np.unique(angles, return_counts=True)
    segments = scene.input["segments"]
    assert len(columns) <= segments
    rows_per_column = {c: len(np.unique(lm.face_row[sm.face_parent[changing[np.array(angles) == c]]]))
                       for c in columns}
    assert max(rows_per_column.values()) >= 2, "no column carries changes on two input rows"


def test_marked_seam_takes_every_increase_of_its_faces():
    scene = PIPELINE.scene("taper")
    src = generate("tapered_tube", {k: v for k, v in scene.input.items() if k != "generator"})
    lm = label_mesh(src.vertices, src.offsets, src.corners,
                    PIPELINE.stage_parameters(scene, "label")).mesh
    # every wale edge of the column at angle 0 (x > 0, z = 0)
    mid = lm.vertices[lm.edges].mean(axis=1)
    column = np.flatnonzero((lm.edge_label == EDGE_WALE) & (np.abs(mid[:, 2]) < 1e-9) & (mid[:, 0] > 0))
    assert column.size == lm.n_rows()
    res = tessellate(lm, scene.stitch_size, params(seams=[{"edge": int(e)} for e in column]))
    sm = res.mesh
    assert_valid_stitch_mesh(sm, res.input_mesh)
    on_seam = (sm.edge_flags & FLAG_SEAM) > 0
    assert set(np.unique(sm.edge_parent_edge[on_seam])) == set(column.tolist())
    assert ((res.input_mesh.edge_flags & FLAG_SEAM) > 0).sum() == column.size
    inc = np.flatnonzero(sm.face_shape() == 1)
    touching = np.isin(sm.edge_parent_edge[sm.face_edges], column)
    touches = np.bincount(sm.slot_faces()[touching], minlength=sm.n_faces) > 0
    beside = np.isin(sm.face_parent, lm.edge_faces[column].ravel())
    assert inc[beside[inc]].size > 0
    assert touches[inc[beside[inc]]].all(), "an increase beside the seam is not on it"


def _pentagon_mesh():
    """Two quads below one pentagon whose bottom side is their two top edges, then a quad row."""
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0],
                  [0, 2, 0], [2, 2, 0], [0, 3, 0], [2, 3, 0]], dtype=float)
    faces = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 5, 7, 6], [6, 7, 9, 8]]
    offsets = np.cumsum([0] + [len(f) for f in faces])
    return v, offsets, np.concatenate(faces)


def test_pentagon_with_two_bottom_edges():
    v, o, c = _pentagon_mesh()
    lm = label_mesh(v, o, c, label_params()).mesh
    assert sorted(lm.face_bottom_count.tolist()) == [1, 1, 1, 2]
    res = tessellate(lm, (0.25, 0.2), params())
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    bottom, top = row_stitch_counts(res.mesh)
    assert np.array_equal(top[:-1], bottom[1:])
    # with unequal sides the pentagon carries increases; the stitch count is conserved
    res = tessellate(lm, (0.25, 0.2), params(overrides=[{"vertices": [6, 7], "n": 12}]))
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    b, t = row_stitch_counts(res.mesh)
    assert np.array_equal(t[:-1], b[1:]) and t.max() == 12 and b.min() == 8


def test_two_pieces_and_triangle_row_ends():
    v1, o1, c1 = GENERATED["hat"]()
    v2, o2, c2 = GENERATED["tube"]()
    v = np.vstack([v1, v2 + [5.0, 0, 0]])
    o = np.concatenate([o1, o2[1:] + o1[-1]])
    c = np.concatenate([c1, c2 + len(v1)])
    lm = label_mesh(v, o, c, label_params(seeds=[{"lowest": "y", "extent": "loop",
                                                  "per_piece": True}])).mesh
    res = tessellate(lm, (0.1, 0.1), params())
    sm = res.mesh
    assert_valid_stitch_mesh(sm, res.input_mesh)
    assert (sm.face_top_count() == 0).sum() == 12       # one 1-0 face where each crown triangle ends
    assert len(np.unique(sm.face_parent)) == lm.n_faces


def test_mismatched_wale_directions_are_flagged_not_lost():
    v, o, c = GENERATED["sheet"]()
    lm = label_mesh(v, o, c, label_params(auto_flip=False, flip_rows=[2])).mesh
    mismatched = lm.mismatched_edges()
    assert mismatched.size > 0
    res = tessellate(lm, (0.1, 0.1), params())
    sm = res.mesh
    assert_valid_stitch_mesh(sm, res.input_mesh)
    flagged = np.flatnonzero(sm.edge_flags & FLAG_MISMATCH)
    assert set(np.unique(sm.edge_parent_edge[flagged])) == set(mismatched.tolist())
    assert flagged.size == res.input_mesh.edge_tessellation[mismatched].sum()


def test_overrides_set_course_values_and_whole_rows():
    v, o, c = GENERATED["sheet"]()
    lm = label_mesh(v, o, c, label_params()).mesh
    wale = np.flatnonzero(lm.edge_label == EDGE_WALE)
    row0 = wale[lm.face_row[lm.edge_faces[wale, 0]] == 0]
    course = np.flatnonzero(lm.edge_label != EDGE_WALE)[0]
    res = tessellate(lm, (0.1, 0.1), params(overrides=[{"edge": int(row0[0]), "n": 7},
                                                       {"edge": int(course), "n": 5}]))
    n = res.input_mesh.edge_tessellation
    assert (n[row0] == 7).all() and n[course] == 5
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
    # two overrides of one row that disagree: the larger wins, and it is reported
    res = tessellate(lm, (0.1, 0.1), params(overrides=[{"edge": int(row0[0]), "n": 3},
                                                       {"edge": int(row0[1]), "n": 6}]))
    assert (res.input_mesh.edge_tessellation[row0] == 6).all()
    assert any("disagree" in note for note in res.notes)


def test_level_counts_keep_first_and_last_stitch_rows_plain():
    off, c = level_counts(np.array([4, 6, 0, 5]), np.array([8, 3, 5, 0]), np.array([6, 4, 4, 3]))
    levels = [c[off[f]:off[f + 1]].tolist() for f in range(4)]
    assert levels[0][:2] == [4, 4] and levels[0][-2:] == [8, 8]
    assert levels[1][:2] == [6, 6] and levels[1][-2:] == [3, 3]
    assert levels[2][:2] == [0, 1] and levels[2][-1] == 5
    assert levels[3][-2:] == [1, 0]


def test_refusals_name_the_problem():
    v, o, c = GENERATED["tube"]()
    lm = label_mesh(v, o, c, label_params()).mesh
    with pytest.raises(ConfigError, match="positive"):
        tessellate(lm, (0.0, 0.1), params())
    with pytest.raises(TessellateError, match="max_faces"):
        tessellate(lm, (1e-4, 1e-4), params())
    with pytest.raises(TessellateError, match="max_faces = 100"):
        tessellate(lm, (0.1, 0.1), params(max_faces=100))
    with pytest.raises(ConfigError, match="not joined by an edge"):
        tessellate(lm, (0.1, 0.1), params(overrides=[{"vertices": [0, 50], "n": 2}]))
    course = int(np.flatnonzero(lm.edge_label != EDGE_WALE)[0])
    with pytest.raises(ConfigError, match="seams run along wale edges"):
        tessellate(lm, (0.1, 0.1), params(seams=[{"edge": course}]))
    # a row that would join more than three stitches to one
    row0 = np.flatnonzero((lm.edge_label == EDGE_WALE) & (lm.face_row[lm.edge_faces[:, 0]] == 0))
    top0 = [int(e) for e in np.flatnonzero(lm.edge_label != EDGE_WALE)
            if lm.face_row[lm.edge_faces[e, 0]] == 0 and lm.edge_faces[e, 1] >= 0][:1]
    with pytest.raises(TessellateError, match="more than 3 stitches to one") as err:
        tessellate(lm, (0.1, 0.1), params(overrides=[{"edge": int(row0[0]), "n": 1},
                                                     {"edge": top0[0], "n": 40}]))
    assert err.value.faces


def test_face_limit_is_checked_before_any_large_allocation():
    import tracemalloc

    v, o, c = GENERATED["tube"]()
    lm = label_mesh(v, o, c, label_params()).mesh
    tracemalloc.start()
    with pytest.raises(TessellateError, match="max_faces"):
        tessellate(lm, (1e-6, 1e-6), params())       # about 10^12 faces
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 20e6


def test_rows_whose_wale_edges_disagree_take_the_mean_and_are_reported():
    v, o, c = GENERATED["sheet"]()                 # 2.0 x 1.5, rows 0.3 high
    v = v.copy()
    top = np.isclose(v[:, 1], 1.5)
    v[top, 1] += 0.4 * v[top, 0]                    # the last row grows from 0.3 to 1.1 high
    lm = label_mesh(v, o, c, label_params()).mesh
    res = tessellate(lm, (0.1, 0.1), params())
    note = next(n for n in res.notes if "ask for different" in n)
    last = lm.n_rows() - 1
    assert f"row {last}: 3..11 -> 7" in note
    n = res.input_mesh.edge_tessellation
    wale = (lm.edge_label == EDGE_WALE) & (lm.face_row[lm.edge_faces[:, 0]] == last)
    assert (n[wale] == 7).all()
    assert_valid_stitch_mesh(res.mesh, res.input_mesh)
