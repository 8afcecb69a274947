"""Stitch counts on the course lines ("levels") that cut each input face into stitch rows.

A face with m stitch rows has levels j = 0..m: level 0 is its bottom side (B stitches, the sum of
its bottom edges' values), level m its top side (T). In between the count is interpolated
linearly and rounded (paper 5.2). When m >= 3 the first and last stitch rows keep the side
counts, so that cast-on and bind-off rows and the rows next to input edges are plain stitches
and every increase or decrease lies inside the face, unless its sides differ so much that one
stitch row cannot take the change: then it is spread over all of the face's stitch rows. A side
without course edges (a triangle's apex) has count 0; the level next to it has 1, so the row
there is one triangle.

One stitch face joins at most three stitches to one (paper Table 1), so consecutive levels may
differ by at most a factor of three.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import TessellateError

MAX_RATIO = 3


def level_counts(bottom: np.ndarray, top: np.ndarray, rows: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Counts of every level of every face.

    bottom, top: (F,) int64 stitch counts of each face's sides (0 for an apex); rows: (F,) int64
    stitch rows m >= 1 of each face. Returns (offsets (F+1,) int64, counts (offsets[-1],) int64):
    face f's levels 0..m_f are counts[offsets[f]:offsets[f+1]].
    """
    m = rows.astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(m + 1)]).astype(np.int64)
    face = np.repeat(np.arange(len(m)), m + 1)
    j = np.arange(offsets[-1]) - offsets[face]
    B, T, mf = bottom[face], top[face], m[face]
    keep = mf >= 3
    counts = _interpolated(j, B, T, mf, keep)
    # a face whose sides differ too much for one stitch row spreads the change over all of
    # its stitch rows instead of keeping the side counts on the first and last
    last = np.zeros(len(counts), dtype=bool)
    last[offsets[1:] - 1] = True
    k = np.flatnonzero(~last)
    small = np.minimum(counts[k], counts[k + 1])
    big = np.maximum(counts[k], counts[k + 1])
    steep = np.zeros(len(m), dtype=bool)
    steep[face[k[np.where(small == 0, big > MAX_RATIO, big > MAX_RATIO * small)]]] = True
    if steep.any():
        redo = steep[face]
        counts[redo] = _interpolated(j[redo], B[redo], T[redo], mf[redo],
                                     np.zeros(int(redo.sum()), dtype=bool))
    return offsets, counts


def _interpolated(j, B, T, mf, keep_sides):
    """Level j's count of a face of mf stitch rows from B to T: rounded linear interpolation
    between its first and last stitch rows that change (those next to a side are kept when
    ``keep_sides``; the row next to an apex always has 1)."""
    j0 = np.where((B == 0) | keep_sides, 1, 0)
    j1 = np.where((T == 0) | keep_sides, mf - 1, mf)
    frac = np.clip((j - j0) / np.maximum(j1 - j0, 1), 0.0, 1.0)
    b1, t1 = np.maximum(B, 1), np.maximum(T, 1)
    counts = np.floor(b1 + (t1 - b1) * frac + 0.5).astype(np.int64)
    counts[j == 0] = B[j == 0]
    counts[j == mf] = T[j == mf]
    return counts


def check_ratios(offsets: np.ndarray, counts: np.ndarray, face_row: np.ndarray,
                 path: str | None = None) -> None:
    """Raise TessellateError where two consecutive levels of a face differ more than 3 to 1."""
    last = np.zeros(len(counts), dtype=bool)
    last[offsets[1:] - 1] = True
    lo_idx = np.flatnonzero(~last)
    p, q = counts[lo_idx], counts[lo_idx + 1]
    small = np.minimum(p, q)
    big = np.maximum(p, q)
    bad = np.where(small == 0, big > MAX_RATIO, big > MAX_RATIO * small)
    if not bad.any():
        return
    face = np.searchsorted(offsets, lo_idx[bad], side="right") - 1
    f = int(face[0])
    k = int(lo_idx[bad][0])
    faces = np.unique(face)
    raise TessellateError(
        f"{faces.size} input face(s) would need a stitch row that joins more than {MAX_RATIO} "
        f"stitches to one; face {f} (row {int(face_row[f])}) goes from {int(counts[k])} to "
        f"{int(counts[k + 1])} stitches in one stitch row", path=path, element=f"face {f}",
        faces=faces.tolist(),
        fix=f"give row {int(face_row[f])} more stitch rows (a [tessellate] override of one of its "
            "wale edges with a larger n) or change its course edges' values so that the sides "
            "differ less")
