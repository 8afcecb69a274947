"""Cut a triangle mesh along level sets of a piecewise linear scalar field: every triangle that
a level crosses is split along the level's segment, so that the level curves become chains of
mesh edges and every triangle lies between two consecutive levels (in one "band").

Values within ``eps`` of a level are first moved off it (to level +- eps), so no original vertex
lies on a level and a level never runs along an original edge: the cut is then a set of simple
curves, each a closed loop or a chain from border to border. A signal (SIGINT, SIGTERM)
stops the cut between two levels (stitchmesh.interrupt).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh import interrupt


@dataclass(frozen=True)
class LevelCut:
    """V: (n, 3) vertices (the input's first, then the cut points); T: (m, 3) triangles, with
    the input's orientation; t: (n,) the field; level: (n,) int64 the level a vertex lies on
    (-1: none); band: (m,) int64 the band of each triangle (band k lies between levels k - 1
    and k; band 0 below the first level); parent: (m,) int64 the input triangle it lies in."""

    V: np.ndarray
    T: np.ndarray
    t: np.ndarray
    level: np.ndarray
    band: np.ndarray
    parent: np.ndarray


def cut_levels(V: np.ndarray, T: np.ndarray, t: np.ndarray, levels: np.ndarray,
               eps: float) -> LevelCut:
    """Split the triangles T (m, 3) over V (n, 3) along the levels (L,) increasing of t (n,)."""
    levels = np.asarray(levels, np.float64)
    t = np.array(t, np.float64)
    for value in levels:                   # off the levels
        interrupt.check()
        near = np.abs(t - value) < eps
        t[near] = np.where(t[near] >= value, value + eps, value - eps)
    V = np.array(V, np.float64)
    T = np.array(T, np.int64)
    level = np.full(len(V), -1, np.int64)
    parent = np.arange(len(T))
    for k, value in enumerate(levels):
        interrupt.check()
        V, T, t, level, parent = _cut_one(V, T, t, level, parent, float(value), k)
    centre = t[T].mean(axis=1)
    band = np.searchsorted(levels, centre)
    return LevelCut(V, T, t, level, band, parent)


def _cut_one(V, T, t, level, parent, value, k):
    above = t[T] > value                                    # (m, 3); no vertex is on the level
    count = above.sum(axis=1)
    crossed = np.flatnonzero((count == 1) | (count == 2))
    if not len(crossed):
        return V, T, t, level, parent
    tri = T[crossed]
    # the lone corner: the one above when one is, else the one below; rotate it to slot 0
    lone = np.where(count[crossed] == 1, np.argmax(above[crossed], axis=1),
                    np.argmin(above[crossed], axis=1))
    rot = (lone[:, None] + np.arange(3)[None, :]) % 3
    tri = np.take_along_axis(tri, rot, axis=1)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # one new vertex per crossed edge, shared by the triangles on both sides
    n = len(V)
    ends = np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)])
    key = np.minimum(ends[:, 0], ends[:, 1]) * n + np.maximum(ends[:, 0], ends[:, 1])
    unique, slot = np.unique(key, return_inverse=True)
    i, j = unique // n, unique % n
    f = (value - t[i]) / (t[j] - t[i])
    new_V = V[i] + f[:, None] * (V[j] - V[i])
    ids = n + np.arange(len(unique))
    p, q = ids[slot[:len(tri)]], ids[slot[len(tri):]]      # on ab and on ac
    pieces = np.concatenate([np.stack([a, p, q], 1), np.stack([p, b, c], 1),
                             np.stack([p, c, q], 1)])
    keep = np.ones(len(T), bool)
    keep[crossed] = False
    T = np.concatenate([T[keep], pieces])
    parent = np.concatenate([parent[keep], np.tile(parent[crossed], 3)])
    V = np.concatenate([V, new_V])
    t = np.concatenate([t, np.full(len(unique), value)])
    level = np.concatenate([level, np.full(len(unique), k, np.int64)])
    return V, T, t, level, parent
