"""Row-by-row labelling from seed borders (paper 5.1).

The seed edges become course edges and the faces that use them form the first row; every still
unlabelled edge of that row with a vertex on the seed is a wale edge, the rest are course edges.
The row's new course edges (its top) seed the next row, until no face is reached.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.formats.schema import EDGE_COURSE, EDGE_UNLABELLED, EDGE_WALE
from stitchmesh.numerics.topology import EdgeTopology, corner_faces


def grow_rows(offsets: np.ndarray, corners: np.ndarray, topo: EdgeTopology, n_vertices: int,
              seed_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Label edges by growing rows from ``seed_edges`` (all seeds grow together, level by level).

    Returns edge_label (E,) int8 (0 where no row reached), face_level (F,) int64 (-1 where not
    reached) and slot_bottom (C,) bool: the slot's edge was in the front that reached its face.
    """
    n_faces = len(offsets) - 1
    n_edges = len(topo.edges)
    slot_face = corner_faces(offsets)
    edge_label = np.zeros(n_edges, dtype=np.int8)
    face_level = np.full(n_faces, -1, dtype=np.int64)
    slot_bottom = np.zeros(len(corners), dtype=bool)
    front = np.unique(seed_edges)
    edge_label[front] = EDGE_COURSE
    level = 0
    while front.size:
        in_front = np.zeros(n_edges, dtype=bool)
        in_front[front] = True
        on_front = np.zeros(n_vertices, dtype=bool)
        on_front[topo.edges[front].ravel()] = True
        touched = topo.edge_faces[front].ravel()
        touched = np.unique(touched[touched >= 0])
        new = touched[face_level[touched] < 0]
        if new.size == 0:
            break
        face_level[new] = level
        slots = np.flatnonzero(face_level[slot_face] == level)
        e = topo.face_edges[slots]
        fresh = e[edge_label[e] == EDGE_UNLABELLED]
        touches = on_front[topo.edges[fresh]].any(axis=1)
        edge_label[fresh] = np.where(touches, EDGE_WALE, EDGE_COURSE)
        slot_bottom[slots] = in_front[e]
        top = slots[(edge_label[e] == EDGE_COURSE) & ~in_front[e]]
        te = topo.face_edges[top]
        other = np.where(topo.edge_faces[te, 0] == slot_face[top], topo.edge_faces[te, 1],
                         topo.edge_faces[te, 0])
        front = np.unique(te[(other >= 0) & (face_level[np.maximum(other, 0)] < 0)])
        level += 1
    return edge_label, face_level, slot_bottom
