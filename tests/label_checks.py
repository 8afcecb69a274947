"""Property checks of labelled meshes, used by several test modules."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from stitchmesh.formats import validate
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_WALE, SIDE_LEFT_WALE, SIDE_RIGHT_WALE


def assert_valid_labels(m: KnitMesh, allow_mismatch: bool = False) -> None:
    """Two wale edges per face, every face in one contiguous row, consistent wale directions."""
    validate.check_mesh(m)
    fe = m.face_edges
    wale_per_face = np.bincount(m.slot_faces(), weights=m.edge_label[fe] == EDGE_WALE,
                                minlength=m.n_faces)
    assert (wale_per_face == 2).all()
    rows = m.face_row
    assert rows.min() == 0 and set(np.unique(rows)) == set(range(rows.max() + 1))
    ef = m.edge_faces
    inner = (m.edge_label == EDGE_WALE) & (ef[:, 1] >= 0)
    a, b = ef[inner, 0], ef[inner, 1]
    assert (rows[a] == rows[b]).all(), "a wale edge joins two rows"
    g = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(m.n_faces, m.n_faces))
    _, comp = connected_components(g, directed=False)
    for r in np.unique(rows):
        assert len(np.unique(comp[rows == r])) == 1, f"row {r} is not contiguous"
    # along a row, a shared wale edge is the right wale of one face and the left of the other
    sides = m.slot_sides()
    slot_sum = np.bincount(fe, weights=sides, minlength=m.n_edges)
    assert (slot_sum[inner] == SIDE_RIGHT_WALE + SIDE_LEFT_WALE).all()
    if not allow_mismatch:
        assert len(m.mismatched_edges()) == 0
