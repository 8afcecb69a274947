"""The low-level edits of paper 5.3 (Fig. 13) and the high-level alternate operation: each keeps
every stitch-mesh invariant, and an edit list that breaks one is refused naming the edit."""

from __future__ import annotations

import numpy as np
import pytest

from stitch_checks import assert_valid_stitch_mesh, row_stitch_counts
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from test_tessellate import scene_meshes

CATALOG = load_catalog()
LIBRARY = PatternLibrary(CATALOG)
_, RES, _ = scene_meshes("sheet")
SM = RES.mesh


def edit(*edits):
    out = run_edits(SM, RES.input_mesh, list(edits), CATALOG, LIBRARY)
    assert_valid_stitch_mesh(out.mesh, out.input_mesh, CATALOG)
    b, t = row_stitch_counts(out.mesh)
    assert np.array_equal(t[:-1], b[1:])
    return out.mesh


def face_at(row: int, column: int) -> int:
    faces = np.flatnonzero(SM.face_row == row)
    x = SM.vertices[SM.face_vertices[SM.face_offsets[faces]], 0]
    return int(faces[np.argsort(x)[column]])


def top_edge(f: int) -> list[int]:
    c = SM.face_vertices[SM.face_offsets[f]:SM.face_offsets[f + 1]]
    return [int(c[2]), int(c[3])]           # a 1-1 face: [bl, br, tr, tl]


def shape(m, row):
    faces = np.flatnonzero(m.face_row == row)
    return sorted(zip(m.face_bottom_count[faces].tolist(), m.face_top_count()[faces].tolist()))


def test_split_course_makes_an_increase_below_and_a_decrease_above():
    f = face_at(10, 5)
    m = edit({"op": "split_course", "vertices": top_edge(f)})
    assert (1, 2) in shape(m, 10) and (2, 1) in shape(m, 11)
    names = np.array(m.stitch_type_names)[m.face_stitch_type]
    assert {"ky", "d12k"} <= set(names)
    assert m.n_vertices == SM.n_vertices + 1


def test_split_then_collapse_restores_the_shapes():
    f = face_at(10, 5)
    m = edit({"op": "split_course", "vertices": top_edge(f)},
             {"op": "split_course", "vertices": top_edge(face_at(10, 6))},
             {"op": "collapse_course", "vertices": [top_edge(face_at(10, 6))[0], SM.n_vertices + 1],
              "types": ["k", "k"]})
    assert (1, 2) in shape(m, 10) and all(s == (1, 1) for s in shape(m, 10) if s != (1, 2))


def test_remove_then_add_wale_edge():
    f = face_at(10, 5)
    c = SM.face_vertices[SM.face_offsets[f]:SM.face_offsets[f + 1]]
    right_wale = [int(c[1]), int(c[2])]
    with pytest.raises(ConfigError, match="stitch type matches counts"):
        edit({"op": "remove_wale", "vertices": right_wale})   # a 2-2 face has no stitch type
    m = edit({"op": "remove_wale", "vertices": right_wale},
             {"op": "add_wale", "face": f, "bottom": 1, "top": 1, "types": ["p", "p"]})
    assert m.n_faces == SM.n_faces
    names = np.array(m.stitch_type_names)[m.face_stitch_type]
    assert (names == "p").sum() == 2


def test_shift_wale_moves_a_stitch_between_neighbours():
    left, right = face_at(10, 5), face_at(10, 6)
    c = SM.face_vertices[SM.face_offsets[left]:SM.face_offsets[left + 1]]
    wale = [int(c[1]), int(c[2])]
    with pytest.raises(ConfigError, match="one course edge on that side"):
        edit({"op": "shift_wale", "vertices": wale, "end": "top", "by": 1})
    m = edit({"op": "split_course", "vertices": top_edge(right)},
             {"op": "shift_wale", "vertices": wale, "end": "top", "by": 1})
    assert shape(m, 10).count((1, 2)) == 1 and (2, 1) in shape(m, 11)


def test_set_cable_edges_with_shift_and_order():
    faces = [face_at(10, k) for k in range(4, 8)]
    edges = [top_edge(f)[::-1] for f in faces]
    m = edit({"op": "set_cable", "edges": edges, "shifts": [2, 2, -2, -2],
              "orders": ["f", "f", "b", "b"]})
    cable = np.flatnonzero(m.edge_flags & 4)
    assert len(cable) == 4
    assert sorted(m.edge_cable_shift[cable].tolist()) == [-2, -2, 2, 2]
    with pytest.raises(ConfigError, match="do not rearrange"):
        edit({"op": "set_cable", "edges": edges, "shifts": [1, 1, -2, -2],
              "orders": ["f", "f", "b", "b"]})
    with pytest.raises(ConfigError, match="consecutive"):
        edit({"op": "set_cable", "edges": [edges[0], edges[2]], "shifts": [1, -1],
              "orders": ["f", "b"]})


def test_alternate_types_over_columns_and_rows():
    m = edit({"op": "alternate", "types": ["k", "p"], "over": "columns", "period": 2,
              "rows": [5, 10]})
    names = np.array(m.stitch_type_names)[m.face_stitch_type]
    row = [int(f) for f in np.flatnonzero(m.face_row == 7)]
    x = m.vertices[m.face_vertices[m.face_offsets[row]], 0]
    seq = names[np.array(row)[np.argsort(x)]].tolist()
    assert seq[:8] == ["k", "k", "p", "p", "k", "k", "p", "p"]
    m = edit({"op": "alternate", "types": ["k", "p"], "over": "rows", "rows": [5, 10]})
    names = np.array(m.stitch_type_names)[m.face_stitch_type]
    assert set(names[m.face_row == 5]) == {"k"} and set(names[m.face_row == 6]) == {"p"}


def test_a_pattern_in_a_box_changes_exactly_the_faces_whose_centre_is_in_it():
    """A region by position (a panel on a remeshed garment, whose face ids are not known
    beforehand): reverse stockinette in a box over the sheet's middle makes the faces whose
    corner mean lies in the box purl, and only those; a box that is not one is refused."""
    centre = np.array([SM.vertices[SM.face_vertices[SM.face_offsets[f]:SM.face_offsets[f + 1]]]
                       .mean(axis=0) for f in range(SM.n_faces)])
    lo, hi = centre.min(axis=0), centre.max(axis=0)
    box_lo = lo + 0.3 * (hi - lo) - [0, 0, 1]
    box_hi = lo + 0.6 * (hi - lo) + [0, 0, 1]
    m = edit({"op": "pattern", "pattern": "reverse-stockinette",
              "box": [box_lo.tolist(), box_hi.tolist()]})
    names = np.array(m.stitch_type_names)[m.face_stitch_type]
    inside = np.all((centre >= box_lo) & (centre <= box_hi), axis=1)
    assert inside.sum() > 10 and (~inside).sum() > 10
    assert set(names[inside]) == {"p"} and "p" not in set(names[~inside])
    from stitchmesh.stages.pattern.spec import check_region

    for bad in ([box_hi.tolist(), box_lo.tolist()], [[0, 0], [1, 1]], [[0, 0, float("nan")],
                                                                       [1, 1, 1]]):
        with pytest.raises(ConfigError, match="box must be"):
            check_region({"box": bad}, "pattern.edits[0]", "pipeline.toml")


def test_an_edit_that_breaks_an_invariant_is_named():
    f = face_at(10, 5)
    with pytest.raises(ConfigError) as err:
        edit({"op": "pattern", "pattern": "seed", "rows": [1, 5]},
             {"op": "collapse_course", "vertices": top_edge(f)})
    assert "edit 1 (collapse_course)" in str(err.value)
    assert "stitch type matches counts" in str(err.value)
    with pytest.raises(ConfigError, match="does not fit|has shape"):
        edit({"op": "set_type", "faces": [f], "type": "kyk"})
    with pytest.raises(ConfigError, match="not a course edge"):
        c = SM.face_vertices[SM.face_offsets[f]:SM.face_offsets[f + 1]]
        edit({"op": "split_course", "vertices": [int(c[1]), int(c[2])]})
