"""An independent pull-through check that shares no code with the detector
(numerics.pullthrough) or the contact model: the yarn curves sampled finely
(numerics.splines.sample, 8 points per segment, so the chords follow the curves to a small
fraction of a radius), straight chords between consecutive samples, their closest points by the classic clamped segment-segment solution, and the sign of
(a1 - a0) x (b1 - b0) . (closest point on b - closest point on a). While two chords stay in
contact, that sign flips only if one passed through the other.

A pair counts when, in both states, the chords are closer than the yarn diameter, their
closest points lie inside both chords (not at an end, where a chord can slide past another
without passing through it), and they are not nearly parallel (the sign of a near-zero cross
product means nothing). Chords that share a control point are neighbours, not a pair.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

END_MARGIN = 0.05           # closest points within this fraction of a chord's end are at its end
MIN_SINE = 0.2              # chords closer to parallel than this (sine of the angle) are skipped


def polylines(X: np.ndarray, yarn_offsets: np.ndarray, closed: np.ndarray,
              per_segment: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(samples (S, 3), offsets (Y + 1,)) of every yarn's curve (same layout for every state
    of one topology)."""
    from stitchmesh.numerics.splines import sample

    pts = [sample(X[yarn_offsets[y]:yarn_offsets[y + 1]], bool(closed[y]), per_segment)[0]
           for y in range(len(yarn_offsets) - 1)]
    return np.concatenate(pts), np.concatenate([[0], np.cumsum([len(p) for p in pts])])


def chords(yarn_offsets: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """(S, 2) int64 consecutive control points of every yarn (closed yarns wrap)."""
    out = []
    for y in range(len(yarn_offsets) - 1):
        lo, hi = int(yarn_offsets[y]), int(yarn_offsets[y + 1])
        idx = np.arange(lo, hi)
        nxt = np.roll(idx, -1)
        out.append(np.stack([idx, nxt], axis=1)[: (hi - lo) if closed[y] else hi - lo - 1])
    return np.concatenate(out) if out else np.zeros((0, 2), np.int64)


def closest_parameters(a0, a1, b0, b1):
    """(s, t) (n,) of the closest points a0 + s (a1 - a0), b0 + t (b1 - b0), both in [0, 1]."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    den = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-12 * a * e, np.clip((b * f - c * e) / den, 0, 1), 0.0)
        t = (b * s + f) / e
        t_clipped = np.clip(t, 0, 1)
        s = np.where(t != t_clipped, np.clip((b * t_clipped - c) / a, 0, 1), s)
    return s, t_clipped


def _measure(X, segs, pairs):
    a0, a1 = X[segs[pairs[:, 0], 0]], X[segs[pairs[:, 0], 1]]
    b0, b1 = X[segs[pairs[:, 1], 0]], X[segs[pairs[:, 1], 1]]
    s, t = closest_parameters(a0, a1, b0, b1)
    qa = a0 + s[:, None] * (a1 - a0)
    qb = b0 + t[:, None] * (b1 - b0)
    cross = np.cross(a1 - a0, b1 - b0)
    sine = np.linalg.norm(cross, axis=1) / (np.linalg.norm(a1 - a0, axis=1)
                                            * np.linalg.norm(b1 - b0, axis=1))
    sign = np.sign(np.einsum("ij,ij->i", cross, qb - qa))
    inside = ((s > END_MARGIN) & (s < 1 - END_MARGIN) & (t > END_MARGIN) & (t < 1 - END_MARGIN))
    return np.linalg.norm(qb - qa, axis=1), sign, inside & (sine > MIN_SINE)


def contact_chords(X: np.ndarray, segs: np.ndarray, diameter: float) -> np.ndarray:
    """(n, 2) chord pairs closer than ``diameter`` (not sharing a control point)."""
    mid = 0.5 * (X[segs[:, 0]] + X[segs[:, 1]])
    half = 0.5 * np.linalg.norm(X[segs[:, 1]] - X[segs[:, 0]], axis=1)
    pairs = cKDTree(mid).query_pairs(2 * half.max() + diameter, output_type="ndarray")
    if not len(pairs):
        return np.zeros((0, 2), np.int64)
    # chords farther apart than their half lengths and a diameter cannot touch
    gap = np.linalg.norm(mid[pairs[:, 0]] - mid[pairs[:, 1]], axis=1)
    pairs = pairs[gap < half[pairs[:, 0]] + half[pairs[:, 1]] + diameter]
    a, b = segs[pairs[:, 0]], segs[pairs[:, 1]]
    share = (a[:, :1] == b).any(axis=1) | (a[:, 1:] == b).any(axis=1)
    pairs = pairs[~share]
    dist, _, _ = _measure(X, segs, pairs)
    return pairs[dist < diameter]


def sign_flips(X0: np.ndarray, X1: np.ndarray, segs: np.ndarray, diameter: float,
               start_reach: float | None = None) -> tuple[int, int]:
    """(pairs checked, pairs whose sign flipped) between two states (P, 3): the chord pairs
    in contact (closer than ``diameter``) in X1 that were within ``start_reach`` (default: in
    contact too) in X0. Consecutive steps of a run use the default; the generated and the
    relaxed yarns a start reach of a few radii, as stitchmesh.checks does (yarn-gen puts
    crossings 3 radii apart, and relaxing brings them into contact). Pairs not in contact at
    the end are left out: control-polygon chords that do not touch may pass each other while
    their curves do not."""
    pairs = contact_chords(X0, segs, diameter if start_reach is None else start_reach)
    if not len(pairs):
        return 0, 0
    d0, s0, ok0 = _measure(X0, segs, pairs)
    d1, s1, ok1 = _measure(X1, segs, pairs)
    keep = ok0 & ok1 & (d1 < diameter) & (s0 != 0) & (s1 != 0)
    return int(keep.sum()), int((s0[keep] != s1[keep]).sum())
