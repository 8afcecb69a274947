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


# ---------------------------------------------------------------- stitch faces too small

def face_areas(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(F,) float64 area of every polygon (offsets (F+1,), corners (C,) into vertices (V, 3)):
    the norm of its vector area, 1/2 |sum p_i x p_i+1| (scene units squared). For a planar
    polygon that is its area; a bent one counts as its projection on its best plane, and a
    folded one (a bow tie) as the difference of its halves, so a fold reads as a collapse."""
    sizes = np.diff(offsets)
    face = np.repeat(np.arange(len(sizes)), sizes)
    nxt = np.arange(len(corners)) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    P = vertices[corners]
    origin = np.repeat(P[offsets[:-1]], sizes, axis=0)   # about the first corner: no cancellation
    cross = np.cross(P - origin, vertices[corners[nxt]] - origin)
    total = np.zeros((len(sizes), 3))
    np.add.at(total, face, cross)
    return 0.5 * np.linalg.norm(total, axis=1)


def reference_areas(areas: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(F,) float64 the median area of the faces with as many corners as each face (sizes (F,)):
    a 1-0 triangle at an apex is half a stitch and a 1-3 face two, by construction, so each is
    measured against its own kind (a remeshed sweater's shoulder apexes are 0.06 of the median
    quad but 0.55 of the median triangle)."""
    ref = np.empty(len(areas))
    for n in np.unique(sizes):
        sel = sizes == n
        ref[sel] = np.median(areas[sel])
    return ref


def small_faces(areas: np.ndarray, sizes: np.ndarray, fraction: float) -> np.ndarray:
    """(k,) int64 ids of the faces under ``fraction`` x the median area of their kind (sizes:
    (F,) corners of each face); none when fraction is 0."""
    if fraction <= 0 or not len(areas):
        return np.zeros(0, np.int64)
    return np.flatnonzero(areas < fraction * reference_areas(areas, sizes))


def check_small_faces(areas: np.ndarray, sizes: np.ndarray, parent: np.ndarray,
                      fraction: float, wale_heights, key: str, path: str | None) -> None:
    """TessellateError naming the stitch faces (areas (Fs,), sizes (Fs,) corners, parent (Fs,)
    input face) under ``fraction`` x the median area of their kind, and their input faces.
    wale_heights: a callable giving (F, 2) the shortest and longest wale edge of each input
    face in wale heights per stitch row (called only to word the refusal)."""
    bad = small_faces(areas, sizes, fraction)
    if not len(bad):
        return
    ref = reference_areas(areas, sizes)
    shown = ", ".join(f"stitch face {int(f)} (input face {int(parent[f])}, {int(sizes[f])} "
                      f"corners, area {areas[f]:.3g} = {areas[f] / ref[f]:.3f} x the median)"
                      for f in bad[:8])
    inputs = np.unique(parent[bad])
    heights = wale_heights()
    sides = ", ".join(f"{int(f)}: {heights[f, 0]:.2f}-{heights[f, 1]:.2f}" for f in inputs[:8])
    raise TessellateError(
        f"{len(bad)} stitch face(s) are nearly collapsed, under {fraction:g} x the median area "
        f"of the stitch faces with as many corners: {shown}{' ...' if len(bad) > 8 else ''}; "
        f"the wale edges of their {len(inputs)} input face(s), in wale heights per stitch row, "
        f"are {sides}{' ...' if len(inputs) > 8 else ''} (1 is even; far from 1, the face is "
        "stretched or tapers to a point along its rows)", faces=inputs.tolist(), path=path,
        element=f"stitch face {int(bad[0])} (input face {int(parent[bad[0]])})",
        fix="make the input faces more even: remesh with a larger smoothing (e.g. 3 or 10: "
            "rounder rows, less stretched faces) or a smaller face_stitches; an input row much "
            "lower than a wale takes a smaller stitch_size or a mended input mesh; "
            f"{key} = 0 lets such faces through (mesh-relax may then stall)")
