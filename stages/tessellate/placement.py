"""Refuse a tessellation whose stitches would fall outside their labelled faces.

Interior stitch vertices are Coons-patch points of each labelled face's flattened outline,
placed in 3-D by mean value coordinates over its corners. For a face that is too large or too
bent for the stitch size (a remeshed garment's five- and six-sided faces at a coarse stitch
size, non-convex when flattened) a Coons point falls outside the outline, where mean value
coordinates extrapolate without bound: a T-shirt at 26 x 22 mm stitches put vertices 5 m from
a 0.5 m garment, and mesh-relax then stalls at its first step. Refused here instead, naming
the faces.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import TessellateError

REACH = 0.25     # of a face's diagonal: how far past its corners' box an interior point may lie


def stray_faces(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                point_face: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Ids of the labelled faces (offsets (F+1,), corners (C,) into vertices (V, 3)) with an
    interior stitch vertex points (P, 3) (of face point_face (P,)) farther than REACH x the
    face's diagonal outside the box of its corners."""
    if not len(points):
        return np.zeros(0, np.int64)
    face = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    P = vertices[corners]
    lo = np.full((len(offsets) - 1, 3), np.inf)
    hi = np.full((len(offsets) - 1, 3), -np.inf)
    np.minimum.at(lo, face, P)
    np.maximum.at(hi, face, P)
    slack = REACH * np.linalg.norm(hi - lo, axis=1)
    out = np.maximum(lo[point_face] - points, 0.0) + np.maximum(points - hi[point_face], 0.0)
    return np.unique(point_face[np.linalg.norm(out, axis=1) > slack[point_face]])


def check_placement(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                    point_face: np.ndarray, points: np.ndarray, path: str | None) -> None:
    """TessellateError naming the labelled faces whose stitches would fall outside them."""
    bad = stray_faces(vertices, offsets, corners, point_face, points)
    if len(bad):
        sizes = np.diff(offsets)[bad]
        raise TessellateError(
            f"{len(bad)} labelled face(s) are too large or too bent for the stitch size: their "
            f"stitches would fall outside them ({int((sizes > 4).sum())} of them with more than "
            "four corners)", faces=bad.tolist(), path=path, element=f"face {int(bad[0])}",
            fix="use a smaller stitch_size, or smaller remesh faces (face_stitches), so that "
                "each face is nearly flat and convex")
