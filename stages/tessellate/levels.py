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

Stitch rows held plain (``[tessellate] plain_rows``) keep their count: the interpolation runs
over a face's other stitch rows only, so that all of its change falls outside the held ones.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import TessellateError

MAX_RATIO = 3


def level_counts(bottom: np.ndarray, top: np.ndarray, rows: np.ndarray,
                 held: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Counts of every level of every face.

    bottom, top: (F,) int64 stitch counts of each face's sides (0 for an apex); rows: (F,) int64
    stitch rows m >= 1 of each face; held: (sum m,) bool, face by face, whether each of its
    stitch rows 0..m-1 keeps its count (None: none does). Returns (offsets (F+1,) int64,
    counts (offsets[-1],) int64): face f's levels 0..m_f are counts[offsets[f]:offsets[f+1]].
    """
    m = rows.astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(m + 1)]).astype(np.int64)
    face = np.repeat(np.arange(len(m)), m + 1)
    j = np.arange(offsets[-1]) - offsets[face]
    g = _progress(offsets, m, held, j)
    B, T, mf = bottom[face], top[face], m[face]
    # the first and last stitch rows stay plain if some stitch row between them may change
    middle = g[offsets[:-1] + np.maximum(m - 1, 0)] - g[offsets[:-1] + np.minimum(m, 1)]
    keep = ((m >= 3) & (middle > 0))[face]
    counts = _interpolated(j, g, offsets[face], B, T, mf, keep)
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
        counts[redo] = _interpolated(j[redo], g, offsets[face][redo], B[redo], T[redo],
                                     mf[redo], np.zeros(int(redo.sum()), dtype=bool))
    return offsets, counts


def _progress(offsets: np.ndarray, m: np.ndarray, held: np.ndarray | None,
              j: np.ndarray) -> np.ndarray:
    """(L,) int64 at each level, the stitch rows of its face below it that may change count
    (j itself when none is held)."""
    if held is None:
        return j
    free = (~held).astype(np.int64)
    cum = np.concatenate([[0], np.cumsum(free)])          # free rows before each face row
    row_off = np.concatenate([[0], np.cumsum(m)])          # first stitch row of each face
    face = np.repeat(np.arange(len(m)), m + 1)
    return cum[row_off[face] + j] - cum[row_off[face]]


def _interpolated(j, g, start, B, T, mf, keep_sides):
    """Level j's count of a face of mf stitch rows from B to T: rounded linear interpolation
    between its first and last stitch rows that change (those next to a side are kept when
    ``keep_sides``; the row next to an apex always has 1), over the rows that may change: g
    (L,) those below each level of all faces, start: the index of each level's face's level
    0 in g."""
    j0 = np.where((B == 0) | keep_sides, 1, 0)
    j1 = np.where((T == 0) | keep_sides, mf - 1, mf)
    g0, g1 = g[start + j0], g[start + j1]
    frac = np.clip((g[start + j] - g0) / np.maximum(g1 - g0, 1), 0.0, 1.0)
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


def check_held(offsets: np.ndarray, counts: np.ndarray, held: np.ndarray,
               face_row: np.ndarray, key: str, path: str | None = None) -> None:
    """Raise TessellateError naming the faces where a held stitch row (held: (sum m,) bool,
    face by face) would still change its count: the two levels around it differ."""
    last = np.zeros(len(counts), dtype=bool)
    last[offsets[1:] - 1] = True
    lo_idx = np.flatnonzero(~last)
    bad = held & (counts[lo_idx] != counts[lo_idx + 1])
    if not bad.any():
        return
    face = np.searchsorted(offsets, lo_idx[bad], side="right") - 1
    faces = np.unique(face)
    f, k = int(face[0]), int(lo_idx[bad][0])
    apex = int((np.minimum(counts[offsets[faces]], counts[offsets[faces + 1] - 1]) == 0).sum())
    raise TessellateError(
        f"{faces.size} input face(s) would change their stitch count inside the rows held plain "
        f"by {key}; face {f} (row {int(face_row[f])}) goes from {int(counts[k])} to "
        f"{int(counts[k + 1])} stitches in one held stitch row ({apex} of the faces end in an "
        "apex, where the count must change)", path=path, element=f"key {key}",
        faces=faces.tolist(),
        fix=f"move {key} off these faces' rows (the stitch rows of the pattern that needs them "
            "can move with it), or keep the ranges away from rows that close to a point")
