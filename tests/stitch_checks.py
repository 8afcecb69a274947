"""Property checks of stitch meshes from tessellate, used by several test modules."""

from __future__ import annotations

import numpy as np

from stitchmesh.formats.hdf5 import KIND_STITCH, StageFile, validate_stage_file
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import (EDGE_COURSE, EDGE_WALE, FLAG_MISMATCH, SIDE_BOTTOM,
                                       SIDE_TOP)
from stitchmesh.numerics.topology import build_edges, non_manifold_vertices


def assert_valid_stitch_mesh(sm: KnitMesh, lm: KnitMesh, catalog=None) -> None:
    """Every invariant the tessellate issue lists, checked directly on the arrays; with a
    stitch-type catalog, also that every face's type fits its bottom and top counts (pattern)
    instead of tessellate's default types."""
    validate_stage_file(StageFile(KIND_STITCH, sm, {}, lm))
    # manifold and consistently oriented: each interior edge used once in each direction
    topo = build_edges(sm.face_offsets, sm.face_vertices, sm.n_vertices)
    assert len(non_manifold_vertices(sm.face_offsets, sm.face_vertices, topo, sm.n_vertices)) == 0
    nxt = np.arange(len(sm.face_vertices)) + 1
    nxt[sm.face_offsets[1:] - 1] = sm.face_offsets[:-1]
    directed = sm.face_vertices * np.int64(sm.n_vertices) + sm.face_vertices[nxt]
    assert len(np.unique(directed)) == len(directed), "an edge is traversed twice the same way"
    # exactly two wale edges per face, in the canonical slots
    side = sm.slot_sides()
    faces_of = sm.slot_faces()
    wale = sm.edge_label[sm.face_edges] == EDGE_WALE
    assert (np.bincount(faces_of, weights=wale, minlength=sm.n_faces) == 2).all()
    assert (wale == ((side == 1) | (side == 3))).all()
    # wale edges: border, or shared by two faces of one stitch row
    ef = sm.edge_faces
    inner = ef[:, 1] >= 0
    w_in = inner & (sm.edge_label == EDGE_WALE)
    assert (sm.face_row[ef[w_in, 0]] == sm.face_row[ef[w_in, 1]]).all()
    # interior course edges: the top of one face and the bottom of the other, unless flagged
    course_slot = (side == SIDE_BOTTOM) | (side == SIDE_TOP)
    e = sm.face_edges[course_slot]
    tops = np.bincount(e, weights=side[course_slot] == SIDE_TOP, minlength=sm.n_edges)
    bottoms = np.bincount(e, weights=side[course_slot] == SIDE_BOTTOM, minlength=sm.n_edges)
    c_in = inner & (sm.edge_label == EDGE_COURSE)
    flagged = (sm.edge_flags & FLAG_MISMATCH) > 0
    ok = (tops == 1) & (bottoms == 1)
    assert (ok[c_in] | flagged[c_in]).all(), "a stitch is lost between rows"
    assert not (flagged & ~c_in).any()
    if lm.mismatched_edges().size == 0:
        assert not flagged.any()
    else:  # flagged stitch edges lie exactly on the input's mismatched edges
        parent = sm.edge_parent_edge
        assert set(np.unique(parent[flagged])) <= set(lm.mismatched_edges().tolist())
    # each input edge is cut into exactly its n stitch edges, seen from both of its faces
    n = lm.edge_tessellation
    parent = sm.edge_parent_edge
    on = parent >= 0
    assert np.array_equal(np.bincount(parent[on], minlength=lm.n_edges), n)
    if catalog is None:
        assert (n >= 1).all()
    assert np.array_equal(sm.edge_label[on], lm.edge_label[parent[on]])
    stitch_pairs = np.sort(np.where(ef[on] >= 0, sm.face_parent[np.maximum(ef[on], 0)], -1), axis=1)
    input_pairs = np.sort(lm.edge_faces[parent[on]], axis=1)
    assert np.array_equal(stitch_pairs, input_pairs)
    # stitch vertices on an input edge lie on its segment
    a = lm.vertices[lm.edges[parent[on], 0]]
    b = lm.vertices[lm.edges[parent[on], 1]]
    d = b - a
    for p in (sm.vertices[sm.edges[on, 0]], sm.vertices[sm.edges[on, 1]]):
        t = np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d)
        gap = np.linalg.norm(a + t[:, None] * d - p, axis=1)
        assert (gap <= 1e-9 * np.linalg.norm(d, axis=1)).all() and (t > -1e-9).all() and (t < 1 + 1e-9).all()
    # mean value coordinates reproduce every vertex from its input face's corners
    off, w = sm.vertex_parent_offsets, sm.vertex_parent_weights
    corner = (lm.face_offsets[np.repeat(sm.vertex_parent_face, np.diff(off))]
              + np.arange(len(w)) - np.repeat(off[:-1], np.diff(off)))
    rebuilt = np.zeros((sm.n_vertices, 3))
    np.add.at(rebuilt, np.repeat(np.arange(sm.n_vertices), np.diff(off)),
              w[:, None] * lm.vertices[lm.face_vertices[corner]])
    scale = np.ptp(lm.vertices, axis=0).max()
    assert np.abs(rebuilt - sm.vertices).max() <= 1e-9 * scale
    # each stitch row lies within one input row, and input rows are cut in order
    pairs = np.unique(np.stack([sm.face_row, lm.face_row[sm.face_parent]], axis=1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs), "a stitch row spans two input rows"
    assert (np.diff(pairs[:, 1]) >= 0).all()
    # stitch types agree with the faces' shapes
    names = np.array(sm.stitch_type_names)[sm.face_stitch_type]
    b, t = sm.face_bottom_count, sm.face_top_count()
    if catalog is not None:
        for f in range(sm.n_faces):
            st = catalog.find(str(names[f]))
            assert st is not None and st.fits(int(b[f]), int(t[f])), (f, names[f], b[f], t[f])
        return
    plain = (b == 1) & (t == 1)
    assert set(names[plain]) <= {"k", "cast-on", "bind-off"}
    assert set(names[(b == 1) & (t == 2)]) <= {"yk", "ky"}
    assert set(names[(b == 2) & (t == 1)]) <= {"d12k", "d21k"}
    assert set(names[t == 0]) <= {"bind-off"} and set(names[b == 0]) <= {"cast-on"}


def row_stitch_counts(sm: KnitMesh) -> tuple[np.ndarray, np.ndarray]:
    """(R,) stitches entering (bottom edges) and leaving (top edges) every stitch row."""
    r = sm.n_rows()
    return (np.bincount(sm.face_row, weights=sm.face_bottom_count, minlength=r),
            np.bincount(sm.face_row, weights=sm.face_top_count(), minlength=r))
