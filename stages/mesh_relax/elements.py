"""The spring elements of the mesh-based relaxation (paper 6.1, Fig. 15), from stitch-mesh
topology: stretch springs on wale and course edges and on the diagonals of every sub-quad, shear
corners of every sub-quad, and wale struts across consecutive rows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_WALE
from stitchmesh.numerics.topology import next_corner, prev_corner


@dataclass
class Elements:
    """springs: (S, 2) vertex pairs with rest (S,) lengths and kind (S,) 0 course, 1 wale,
    2 diagonal; shear: (H, 3) corners (i, j, k) with j the corner; struts: (W, 3) (i, j, k) for
    wale edges i-j and j-k on consecutive rows; subquads: (Q, 4) corner vertices;
    subquad_face: (Q,) face of each sub-quad."""

    springs: np.ndarray
    kind: np.ndarray
    shear: np.ndarray
    struts: np.ndarray
    subquads: np.ndarray
    subquad_face: np.ndarray


def subquads(m: KnitMesh) -> tuple[np.ndarray, np.ndarray]:
    """(Q, 4) counter-clockwise sub-quads and their faces: a face with b bottom and t top course
    edges has max(b, t) sub-quads, sub-quad s joining bottom edge floor(s b / n) to top edge
    floor(s t / n); a quad is its own sub-quad and a face without bottom or top edges has none."""
    b = m.face_bottom_count.astype(np.int64)
    t = m.face_top_count().astype(np.int64)
    n = np.where((b > 0) & (t > 0), np.maximum(b, t), 0)
    face = np.repeat(np.arange(m.n_faces), n)
    s = np.arange(len(face)) - np.repeat(np.cumsum(n) - n, n)
    nf, bf, tf = n[face], b[face], t[face]
    eb = s * bf // nf
    et = s * tf // nf
    off = m.face_offsets[face]
    size = bf + tf + 2
    fv = m.face_vertices
    # corners: bottom k is slot k; top k (left to right) is slot size - 1 - k
    q = np.stack([fv[off + eb], fv[off + eb + 1], fv[off + size - 1 - (et + 1)],
                  fv[off + size - 1 - et]], axis=1)
    return q.astype(np.int64), face.astype(np.int64)


def build_elements(m: KnitMesh) -> Elements:
    q, qf = subquads(m)
    diag = np.concatenate([q[:, [0, 2]], q[:, [1, 3]]])
    springs = np.concatenate([m.edges, diag]).astype(np.int64)
    kind = np.concatenate([np.where(m.edge_label == EDGE_WALE, 1, 0),
                           np.full(len(diag), 2)]).astype(np.int8)
    shear = np.concatenate([q[:, [3, 0, 1]], q[:, [0, 1, 2]], q[:, [1, 2, 3]], q[:, [2, 3, 0]]])
    return Elements(springs, kind, shear.astype(np.int64), wale_struts(m), q, qf)


def face_corners(m: KnitMesh) -> np.ndarray:
    """(C, 3) (previous, corner, next) vertices of every corner of every face, in face order
    (the inversion barrier's elements)."""
    fv = m.face_vertices
    return np.stack([fv[prev_corner(m.face_offsets)], fv, fv[next_corner(m.face_offsets)]],
                    axis=1).astype(np.int64)


def wale_struts(m: KnitMesh) -> np.ndarray:
    """(W, 3) (i, j, k): wale edge i-j ends at j where wale edge j-k of the next row starts.

    Each wale edge is directed from bottom to top by its face (the right wale edge runs from
    slot b's corner up; the left one comes down). A vertex with exactly one wale edge ending at
    it and one starting at it gets a strut."""
    faces = m.slot_faces()
    local = np.arange(len(m.face_vertices)) - m.face_offsets[faces]
    b = m.face_bottom_count[faces]
    size = np.diff(m.face_offsets)[faces]
    nxt = np.arange(len(m.face_vertices)) + 1
    nxt[m.face_offsets[1:] - 1] = m.face_offsets[:-1]
    right = local == b
    left = local == size - 1
    lo = np.concatenate([m.face_vertices[right], m.face_vertices[nxt][left]])
    hi = np.concatenate([m.face_vertices[nxt][right], m.face_vertices[left]])
    pairs = np.unique(np.stack([lo, hi], axis=1), axis=0)       # each directed wale edge once
    ends = np.bincount(pairs[:, 1], minlength=m.n_vertices)
    starts = np.bincount(pairs[:, 0], minlength=m.n_vertices)
    ok = (ends == 1) & (starts == 1)
    below = np.full(m.n_vertices, -1)
    above = np.full(m.n_vertices, -1)
    below[pairs[:, 1]] = pairs[:, 0]
    above[pairs[:, 0]] = pairs[:, 1]
    j = np.flatnonzero(ok)
    return np.stack([below[j], j, above[j]], axis=1).astype(np.int64)
