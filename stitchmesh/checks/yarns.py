"""Continuity and clearance of yarn curves, from their control points alone (arrays in,
numbers out). Lengths are in yarn radii where the name says so."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from stitchmesh.numerics.splines import sample

MAX_SEGMENT = 40.0           # radii: yarn-gen places control points 3 to 10 radii apart in a
                             # face of the stitch size (median 3.1 on the dress), and up to 27
                             # where a yarn crosses stitch faces stretched twice their size (the
                             # dress's strap bases); beyond 40, three stitch widths at the
                             # scenes' sizes, the yarn is torn open
MIN_SEGMENT = 1e-6           # radii: points closer than this are a degenerate segment
MAX_PENETRATION = 0.3        # of a diameter: after yarn-relax no two pieces of yarn have centre
                             # lines closer than 0.7 diameters (measured on the built scenes:
                             # 0.02 to 0.15, and 0.26 at the sweater's neck, where the bind-off
                             # pulls its loops tight; first set at 0.25 before the sweater)
GENERATED_CLEARANCE = 0.12   # of a diameter: generated (unrelaxed) yarns may overlap, as the
                             # paper's do before yarn-relax, but their centre lines never come
                             # closer than this, which keeps every crossing a crossing (measured:
                             # sheet 0.24, tube 0.14, hat 0.14 on the built-in scenes)
CROSSING_REACH = 4.0         # radii: chord pairs this close in the generated state and in
                             # contact in the relaxed one have their crossing sign compared
                             # (yarn-gen puts crossings 3 radii apart, so a diameter would miss
                             # most of them in the generated state)
NEIGHBOUR_ARC = 6.0          # radii: samples closer than this along one yarn are neighbours
CHUNK = 200_000              # samples queried at once (bounds the memory of the search)
NEAREST = 32                 # neighbours looked at per sample (own-yarn ones included)


def segment_lengths(X: np.ndarray, offsets: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """(S,) lengths of the control polygon's segments. X: (P, 3) control points; offsets:
    (Y + 1,) each yarn's first point; closed: (Y,) bool."""
    out = []
    for y in range(len(offsets) - 1):
        p = X[offsets[y]:offsets[y + 1]]
        if closed[y] and len(p) > 1:
            p = np.vstack([p, p[:1]])
        out.append(np.linalg.norm(np.diff(p, axis=0), axis=1))
    return np.concatenate(out) if out else np.zeros(0)


def continuity_problems(X: np.ndarray, offsets: np.ndarray, closed: np.ndarray,
                        radius: float) -> list[str]:
    """What keeps the yarns from being continuous curves: non-finite points, degenerate or
    torn segments (outside MIN_SEGMENT..MAX_SEGMENT radii). Empty when they are."""
    problems = []
    if not np.isfinite(X).all():
        problems.append(f"{int((~np.isfinite(X).all(axis=1)).sum())} control points are NaN "
                        "or inf")
        return problems
    seg = segment_lengths(X, offsets, closed) / radius
    if len(seg) and seg.min() < MIN_SEGMENT:
        problems.append(f"{int((seg < MIN_SEGMENT).sum())} segments shorter than "
                        f"{MIN_SEGMENT:g} radii")
    if len(seg) and seg.max() > MAX_SEGMENT:
        problems.append(f"{int((seg > MAX_SEGMENT).sum())} segments longer than {MAX_SEGMENT:g} "
                        f"radii (the longest {seg.max():.3g}): the yarn is torn open")
    return problems


def closest_approach(X: np.ndarray, offsets: np.ndarray, closed: np.ndarray, radius: float,
                     per_segment: int = 8) -> float:
    """Smallest distance between the sampled curves of different yarns, or of one yarn more
    than NEIGHBOUR_ARC radii apart along it, as a fraction of the yarn diameter (inf if none
    come within a diameter). Searched CHUNK samples at a time, NEAREST neighbours each."""
    pts, yarn, arc, length = [], [], [], []
    for y in range(len(offsets) - 1):
        p, _ = sample(X[offsets[y]:offsets[y + 1]], bool(closed[y]), per_segment)
        a = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        pts.append(p)
        yarn.append(np.full(len(p), y))
        arc.append(a)
        length.append(a[-1])
    pts, yarn, arc = np.concatenate(pts), np.concatenate(yarn), np.concatenate(arc)
    length = np.asarray(length)
    diameter = 2.0 * radius
    tree = cKDTree(pts)
    best = np.inf
    k = min(NEAREST, len(pts))
    for lo in range(0, len(pts), CHUNK):
        q = pts[lo:lo + CHUNK]
        d, j = tree.query(q, k=k, distance_upper_bound=diameter)
        i = np.broadcast_to(np.arange(lo, lo + len(q))[:, None], j.shape)
        hit = np.isfinite(d) & (j != i)
        i, j, d = i[hit], j[hit], d[hit]
        gap = np.abs(arc[i] - arc[j])
        gap = np.where(closed[yarn[i]], np.minimum(gap, length[yarn[i]] - gap), gap)
        far = (yarn[i] != yarn[j]) | (gap > NEIGHBOUR_ARC * radius)
        if far.any():
            best = min(best, float(d[far].min()))
    return best / diameter
