"""label on the built-in sheet, tube, tapered tube and hat: valid rows and wale directions."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import GENERATED, label_params
from label_checks import assert_valid_labels
from stitchmesh.errors import ConfigError, LabelError
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE, FLAG_MISMATCH
from stitchmesh.numerics import generators
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.label.labels_file import write_labels_file

EXPECTED_ROWS = {"sheet": 5, "tube": 6, "tapered_tube": 6, "hat": 5}


def test_generated_scenes_label_validly(generated):
    name, mesh = generated
    result = label_mesh(*mesh, label_params(seeds=[{"lowest": "y", "extent": "loop"}]
                                            if name == "hat" else [{"lowest": "y"}]))
    m = result.mesh
    assert_valid_labels(m)
    assert m.n_rows() == EXPECTED_ROWS[name]
    # rows are knitted upwards: the wale direction climbs on every face (the hat's crown
    # faces are nearly horizontal, hence the small bound)
    assert (m.wale_direction()[:, 1] > 0.1).all()
    # row r holds the faces of ring r (the generators number faces ring by ring)
    per_row = np.bincount(m.face_row)
    assert (per_row == per_row[0]).all()


def test_sheet_rows_and_wale_edges_follow_the_grid():
    v, o, c = generators.sheet(3.0, 2.0, columns=3, rows=2)
    m = label_mesh(v, o, c, label_params()).mesh
    ends = v[m.edges]
    vertical = np.isclose(ends[:, 0, 0], ends[:, 1, 0])
    assert (m.edge_label[vertical] == EDGE_WALE).all()
    assert (m.edge_label[~vertical] == EDGE_COURSE).all()
    centre_y = np.array([v[m.face_vertices[m.face_offsets[f]:m.face_offsets[f + 1]], 1].mean()
                         for f in range(m.n_faces)])
    assert np.array_equal(m.face_row, np.round(centre_y - 0.5).astype(int))
    # canonical slots: bottom edge first, then the right wale edge (larger x)
    first = m.face_vertices[m.face_offsets[:-1]]
    second = m.face_vertices[m.face_offsets[:-1] + 1]
    assert np.allclose(v[first, 1], v[second, 1]) and (v[second, 0] > v[first, 0]).all()


def test_hat_crown_row_is_triangles_with_no_top_edge():
    m = label_mesh(*GENERATED["hat"](), label_params()).mesh
    last = m.face_row == m.face_row.max()
    assert (m.face_sizes()[last] == 3).all()
    assert (m.face_top_count()[last] == 0).all() and (m.face_bottom_count[last] == 1).all()


def test_two_seeds_on_a_tube_meet_and_rows_are_flipped_to_match():
    mesh = generators.tube(0.5, 2.0, segments=10, rings=6)
    seeds = [{"lowest": "y"}, {"lowest": "-y"}]
    flipped = label_mesh(*mesh, label_params(seeds=seeds))
    assert_valid_labels(flipped.mesh)
    assert flipped.auto_flipped_rows, "some rows must be flipped to remove the mismatch"
    raw = label_mesh(*mesh, label_params(seeds=seeds, auto_flip=False))
    assert_valid_labels(raw.mesh, allow_mismatch=True)
    mism = raw.mesh.mismatched_edges()
    assert len(mism) == 10  # one ring of course edges where the two fronts meet
    assert ((raw.mesh.edge_flags[mism] & FLAG_MISMATCH) != 0).all()


def test_flip_rows_reverses_the_chosen_rows_only():
    mesh = generators.tube(0.5, 2.0, segments=8, rings=4)
    base = label_mesh(*mesh, label_params()).mesh
    flip = label_mesh(*mesh, label_params(flip_rows=[3])).mesh
    d0, d1 = base.wale_direction(), flip.wale_direction()
    top = base.face_row == 3
    assert np.allclose(d1[top], -d0[top]) and np.allclose(d1[~top], d0[~top])
    assert len(flip.mismatched_edges()) == 8  # the ring between rows 2 and 3
    with pytest.raises(ConfigError, match="row 9"):
        label_mesh(*mesh, label_params(flip_rows=[9]))


def test_labels_from_a_file_reproduce_the_labelling(tmp_path):
    mesh = generators.tapered_tube(0.6, 0.4, 1.0, segments=9, rings=5)
    first = label_mesh(*mesh, label_params()).mesh
    path = str(tmp_path / "labels.txt")
    write_labels_file(path, first.edges, first.edge_label)
    again = label_mesh(*mesh, label_params(), labels_path=path).mesh
    assert np.array_equal(first.edge_label, again.edge_label)
    assert np.array_equal(first.face_row, again.face_row)
    assert np.array_equal(first.face_vertices, again.face_vertices)


@pytest.mark.parametrize("edit, message, where", [
    (lambda lines: lines[:-1], "have no label", "edge"),
    (lambda lines: lines + [lines[1]], "listed twice", "line"),
    (lambda lines: lines[:1] + ["0 1 purl"] + lines[2:], "unknown label 'purl'", "line"),
    (lambda lines: lines[:1] + ["0 999 wale"] + lines[2:], "not a vertex id", "line"),
])
def test_bad_labels_file_names_line_and_column(tmp_path, edit, message, where):
    mesh = generators.sheet(columns=2, rows=2)
    m = label_mesh(*mesh, label_params()).mesh
    path = str(tmp_path / "labels.txt")
    write_labels_file(path, m.edges, m.edge_label)
    lines = open(path).read().splitlines()
    open(path, "w").write("\n".join(edit(lines)) + "\n")
    with pytest.raises(LabelError, match=message) as info:
        label_mesh(*mesh, label_params(), labels_path=path)
    assert info.value.path == path
    assert (info.value.element or "").startswith(where), info.value.element


def test_labels_file_with_three_wale_edges_on_a_face_is_refused(tmp_path):
    mesh = generators.sheet(columns=2, rows=2)
    m = label_mesh(*mesh, label_params()).mesh
    labels = m.edge_label.copy()
    labels[np.flatnonzero(labels == EDGE_COURSE)[2]] = EDGE_WALE
    path = str(tmp_path / "labels.txt")
    write_labels_file(path, m.edges, labels)
    with pytest.raises(LabelError, match="exactly two wale edges") as info:
        label_mesh(*mesh, label_params(), labels_path=path)
    assert info.value.faces


def test_mesh_that_cannot_be_separated_into_rows_names_faces():
    # a 3x3 sheet seeded on its whole border loop: each corner quad has two border edges, the
    # centre quad touches the first row on all four sides, so it gets four wale edges
    v, o, c = generators.sheet(1.0, 1.0, columns=3, rows=3)
    with pytest.raises(LabelError) as info:
        label_mesh(v, o, c, label_params(seeds=[{"lowest": "y", "extent": "loop"}]))
    err = info.value
    assert err.faces == [4] and "exactly two wale edges" in str(err)
    assert err.fix


def test_every_reported_row_count_matches_face_rows(generated):
    name, mesh = generated
    res = label_mesh(*mesh, label_params(seeds=[{"lowest": "y", "extent": "side"}]))
    assert f"{res.mesh.n_rows()} rows" in " ".join(res.notes)


def test_single_row_sheet_matches_the_schema_example():
    """The worked example in formats/SCHEMA.md, and a one-row sheet whose rim is uneven."""
    m = label_mesh(*generators.sheet(1.0, 1.0, columns=2, rows=1), label_params()).mesh
    assert m.face_vertices.tolist() == [0, 1, 4, 3, 1, 2, 5, 4]
    assert m.face_edges.tolist() == [0, 3, 5, 1, 2, 4, 6, 3]
    assert m.edge_label.tolist() == [2, 1, 2, 1, 1, 2, 2]
    assert m.face_bottom_count.tolist() == [1, 1] and m.face_row.tolist() == [0, 0]


def test_coarse_tube_rim_is_one_smooth_side():
    # a hexagonal rim turns 60 degrees at every vertex, more than corner_angle, yet is one side
    m = label_mesh(*generators.tube(segments=6, rings=2), label_params()).mesh
    assert_valid_labels(m)
    assert m.n_rows() == 2


def test_seed_advice_does_not_repeat_what_was_given():
    from stitchmesh.stages.label.kernel import _seed_advice, prepare

    v, o, c = generators.sheet(1.0, 1.0, 2, 2)
    open_mesh = prepare(v, o, c, pair=False)
    assert "extent = \"loop\"" in _seed_advice([{"lowest": "y"}], open_mesh)
    assert "extent" not in _seed_advice([{"lowest": "y", "extent": "loop"}], open_mesh)
    cube_v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    closed = prepare(cube_v, np.arange(0, 25, 4), np.array(quads).ravel(), pair=False)
    assert "closed" in _seed_advice([{"vertices": [0, 1, 3]}], closed)
