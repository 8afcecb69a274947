"""Checks of generated yarns that share no logic with yarn-gen: continuity of the curves,
clearance between yarn pieces, and the over/under order of every crossing seen along a face's
normal, found from the sampled curves alone."""

from __future__ import annotations

import numpy as np

from stitchmesh.checks.yarns import GENERATED_CLEARANCE
from stitchmesh.checks.yarns import closest_approach as checked_closest_approach
from stitchmesh.numerics.splines import sample, tangent

CLEARANCE = GENERATED_CLEARANCE   # (of a diameter: see stitchmesh.checks.yarns)


def yarn_curves(yarns, per_segment: int = 8):
    """[(samples (S, 3), parameter (S,), lo, closed)] per yarn."""
    out = []
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        lo, hi = int(off[y]), int(off[y + 1])
        closed = bool(yarns.yarn_closed[y])
        pts, par = sample(yarns.point_position[lo:hi], closed, per_segment)
        out.append((pts, par, lo, closed))
    return out


def tangent_jumps(yarns) -> float:
    """Largest relative jump of the curve's derivative across a control point (0 for C1)."""
    worst = 0.0
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        lo, hi = int(off[y]), int(off[y + 1])
        p = yarns.point_position[lo:hi]
        closed = bool(yarns.yarn_closed[y])
        n = hi - lo
        ks = np.arange(n) if closed else np.arange(2, n - 2)
        if not len(ks):
            continue
        before = tangent(p, closed, (ks - 1e-9) % (n if closed else n))
        after = tangent(p, closed, ks + 0.0)
        scale = np.linalg.norm(after, axis=1) + 1e-300
        worst = max(worst, float((np.linalg.norm(after - before, axis=1) / scale).max()))
    return worst


def sharpest_turn(yarns, mesh) -> float:
    """Largest angle (degrees) between the control-polygon edges that meet at a point on a
    mesh edge (two non-zero weights) between control points of that edge's two faces: where
    the pieces of neighbouring faces join (the turns at a flat piece's border are not joins)."""
    w_off = yarns.point_weight_offsets
    nonzero = np.add.reduceat(np.abs(yarns.point_weights) > 1e-12, w_off[:-1].clip(
        max=len(yarns.point_weights) - 1)) if len(yarns.point_weights) else np.zeros(0)
    nonzero = np.where(np.diff(w_off) > 0, nonzero, 0)
    worst = 0.0
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        lo, hi = int(off[y]), int(off[y + 1])
        p = yarns.point_position[lo:hi]
        closed = bool(yarns.yarn_closed[y])
        ks = np.arange(hi - lo) if closed else np.arange(1, hi - lo - 1)
        ks = ks[nonzero[lo + ks] == 2]
        before = yarns.point_face[lo + (ks - 1) % len(p)]
        after = yarns.point_face[lo + (ks + 1) % len(p)]
        keep = [k for k, f0, f1 in zip(ks, before, after) if f0 != f1 and f0 >= 0 and f1 >= 0
                and _on_edge_of(mesh, yarns, lo + k, f0) and _on_edge_of(mesh, yarns, lo + k, f1)]
        ks = np.array(keep, dtype=np.int64)
        a = p[ks] - p[(ks - 1) % len(p)]
        b = p[(ks + 1) % len(p)] - p[ks]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        if len(cos):
            worst = max(worst, float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max()))
    return worst


def _on_edge_of(mesh, yarns, point: int, face: int) -> bool:
    """Whether the mesh edge a control point lies on (its two weighted corners) is an edge of
    ``face``."""
    f = yarns.point_face[point]
    w = yarns.point_weights[yarns.point_weight_offsets[point]:yarns.point_weight_offsets[point + 1]]
    ends = set(mesh.face_vertices[mesh.face_offsets[f]:mesh.face_offsets[f + 1]][np.abs(w) > 1e-12].tolist())
    return ends <= set(mesh.face_vertices[mesh.face_offsets[face]:mesh.face_offsets[face + 1]].tolist())


def closest_approach(yarns) -> float:
    """Smallest distance between samples of different yarns, or of one yarn more than
    stitchmesh.checks.yarns.NEIGHBOUR_ARC radii apart along it, as a fraction of the yarn diameter."""
    return checked_closest_approach(yarns.point_position, yarns.yarn_offsets, yarns.yarn_closed,
                                    float(np.median(yarns.point_radius)))


def crossings_2d(a: np.ndarray, b: np.ndarray):
    """Proper crossings of two 2-D polylines: [(index along a, t, index along b, s)]."""
    out = []
    for k in range(len(a) - 1):
        p, r = a[k], a[k + 1] - a[k]
        q, s = b[:-1], b[1:] - b[:-1]
        den = r[0] * s[:, 1] - r[1] * s[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((q[:, 0] - p[0]) * s[:, 1] - (q[:, 1] - p[1]) * s[:, 0]) / den
            u = ((q[:, 0] - p[0]) * r[1] - (q[:, 1] - p[1]) * r[0]) / den
        for m in np.flatnonzero((np.abs(den) > 1e-15) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)):
            out.append((k, float(t[m]), int(m), float(u[m])))
    return out


def face_crossings(yarns, mesh, face: int, per_segment: int = 16):
    """The crossings of the yarn pieces inside ``face``, seen along its normal: a list of
    (point (3,), over run, under run, height difference) where a run is (yarn, the control
    point in the middle of a piece of yarn inside the face), from the curves sampled and
    projected on the face's plane."""
    corners = mesh.face_vertices[mesh.face_offsets[face]:mesh.face_offsets[face + 1]]
    P = mesh.vertices[corners]
    centre = P.mean(axis=0)
    n = np.zeros(3)
    for k in range(len(P)):                  # Newell normal
        a, b = P[k], P[(k + 1) % len(P)]
        n += np.cross(a - centre, b - centre)
    n /= np.linalg.norm(n)
    e1 = P[1] - P[0]
    e1 -= n * (e1 @ n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    runs = []
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        lo, hi = int(off[y]), int(off[y + 1])
        inside = np.flatnonzero(yarns.point_face[lo:hi] == face)
        if not len(inside):
            continue
        closed = bool(yarns.yarn_closed[y])
        pts, par = sample(yarns.point_position[lo:hi], closed, per_segment)
        seg = np.floor(par).astype(np.int64) % (hi - lo)
        mine = np.isin(seg, inside) | np.isin((seg + 1) % (hi - lo), inside)
        idx = np.flatnonzero(mine)
        if not len(idx):
            continue
        breaks = np.flatnonzero(np.diff(idx) > 1) + 1
        for part in np.split(idx, breaks):
            q = pts[part] - centre
            runs.append(((y, lo + int(seg[part[len(part) // 2]])), np.column_stack([q @ e1, q @ e2]), q @ n,
                         pts[part]))
    out = []
    for x in range(len(runs)):
        for z in range(x + 1, len(runs)):
            (ida, a2, ha, a3), (idb, b2, hb, _) = runs[x], runs[z]
            for k, t, m, s in crossings_2d(a2, b2):
                height_a = ha[k] + t * (ha[k + 1] - ha[k])
                height_b = hb[m] + s * (hb[m + 1] - hb[m])
                point = a3[k] + t * (a3[k + 1] - a3[k])
                over, under = (ida, idb) if height_a > height_b else (idb, ida)
                out.append((point, over, under, abs(height_a - height_b)))
    return out
