"""How well a garment's yarns keep the garment's shape (issue 28 item 4): the distance of the
yarns to the stitch-mesh surface they were made on, and how far apart a 2x2 rib's knit wales
sit, for generated and relaxed yarn files.

Arrays in, arrays out, plus thin readers of stage files (catalog.read_checked). No stage is
imported; the topology helpers are stitchmesh.fabric's (loop_faces, face_neighbours,
face_columns).

Surface distance. The stitch mesh's polygon faces are fan-triangulated (corner 0 with each
pair of following corners). The distance of a point to the surface is the exact Euclidean
distance to the closest triangle (Ericson's closest point on a triangle, by Voronoi region,
vectorised). Candidates come from a scipy cKDTree over the triangle centroids: with d0 the
exact distance to the triangle of the nearest centroid, a triangle t can only be closer if
|p - c_t| - R_t <= d0 (R_t: the largest distance from its centroid to its corners), so the
ball of radius d0 + max R_t around p holds every triangle that matters. Nothing is sampled:
the result is the exact distance to the piecewise-flat surface.

yarn-gen puts the yarn off the surface by the stitch model's normal offsets (``point_offset``,
about +-2 radii), so generated yarns are already up to about one diameter away; relaxed yarns
are reported beside them, and the per-point change (relaxed minus generated, the same control
points) too.

Rib wale spacing. A 2x2 rib knit pair is a face of stitch type ``k`` whose right neighbour is
``k``, with ``p`` to the left of the first and two ``p`` to the right of the second (K2 P2
along the row, the rib-2x2 pattern); its knit-to-purl pair is the second knit face and the
purl face to its right; where the next rib follows, the knit faces either side of the two purl
faces and one whole repeat (4 stitches) are measured too (rib_pairs). Only faces holding
exactly one yarn loop count. The spacing is the median distance
in space between the two faces' loop centroids (the mean of the loop's control points, end
tangent points left out), in mm.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from stitchmesh.fabric import (UNIT_MM, curve_segments, face_neighbours, loop_faces,
                               segment_points)

CHUNK = 200_000                 # candidate point-triangle pairs evaluated at once


# ---------------------------------------------------------------- triangles and distances

def fan_triangles(face_offsets: np.ndarray, face_corners: np.ndarray) -> np.ndarray:
    """(T, 3) int64 vertex indices of the fan triangulation of polygon faces: face f with
    corners ``face_corners[face_offsets[f]:face_offsets[f+1]]`` (each >= 3) gives the
    triangles (c0, c_k, c_k+1), k = 1 .. n-2."""
    off = np.asarray(face_offsets, np.int64)
    corners = np.asarray(face_corners, np.int64)
    sizes = np.diff(off)
    n_tri = sizes - 2
    face = np.repeat(np.arange(len(sizes)), n_tri)
    first = np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    k = np.arange(int(n_tri.sum())) - first + 1                 # 1 .. n-2 within each face
    base = off[face]
    return np.stack([corners[base], corners[base + k], corners[base + k + 1]], axis=1)


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray,
                            c: np.ndarray) -> np.ndarray:
    """(n,) exact distance from points p (n, 3) to triangles (a, b, c) (each (n, 3)), pair by
    pair: the closest point by Voronoi region of the triangle (Ericson, Real-Time Collision
    Detection 5.1.5); a degenerate triangle falls back to its closest edge or corner."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
    q = a + v[:, None] * ab + w[:, None] * ac                   # inside the face
    inside = (va >= 0) & (vb >= 0) & (vc >= 0) & (denom > 0)
    edges = np.minimum(np.minimum(_segment_distance(p, a, b), _segment_distance(p, b, c)),
                       _segment_distance(p, c, a))
    return np.where(inside, np.linalg.norm(p - np.where(inside[:, None], q, a), axis=1),
                    edges)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance from p (n, 3) to segments a-b (n, 3 each)."""
    ab = b - a
    ll = _dot(ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ll > 0, _dot(p - a, ab) / ll, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def surface_distance(yarn_X: np.ndarray, mesh_vertices: np.ndarray, face_offsets: np.ndarray,
                     face_corners: np.ndarray) -> np.ndarray:
    """(P,) exact distance of each point of ``yarn_X`` (P, 3) to the fan-triangulated polygon
    surface (``mesh_vertices`` (V, 3), ``face_offsets`` (F+1,), ``face_corners`` (C,)), in the
    units of the positions. Candidates by cKDTree over triangle centroids (module docstring)."""
    X = np.asarray(yarn_X, np.float64)
    V = np.asarray(mesh_vertices, np.float64)
    tri = fan_triangles(face_offsets, face_corners)
    A, B, C = V[tri[:, 0]], V[tri[:, 1]], V[tri[:, 2]]
    cen = (A + B + C) / 3.0
    reach = np.max(np.linalg.norm(np.stack([A, B, C]) - cen[None], axis=2), axis=0)   # (T,)
    tree = cKDTree(cen)
    _, near = tree.query(X, k=1)
    d0 = point_triangle_distance(X, A[near], B[near], C[near])
    balls = tree.query_ball_point(X, d0 + float(reach.max()) + 1e-12)
    counts = np.fromiter((len(b) for b in balls), np.int64, len(balls))
    pt = np.repeat(np.arange(len(X)), counts)
    tr = np.fromiter((t for b in balls for t in b), np.int64, int(counts.sum()))
    keep = np.linalg.norm(X[pt] - cen[tr], axis=1) - reach[tr] <= d0[pt] + 1e-12
    pt, tr = pt[keep], tr[keep]
    out = d0.copy()
    for s in range(0, len(pt), CHUNK):
        p, t = pt[s:s + CHUNK], tr[s:s + CHUNK]
        np.minimum.at(out, p, point_triangle_distance(X[p], A[t], B[t], C[t]))
    return out


def distance_summary(distance: np.ndarray, diameter: float) -> dict:
    """{median, p95, max (in diameters), over_1d (the fraction farther than one diameter),
    points} of distances (P,) in the units of ``diameter``."""
    d = np.asarray(distance, np.float64) / diameter
    return {"median": float(np.median(d)), "p95": float(np.percentile(d, 95)),
            "max": float(d.max()), "over_1d": float(np.mean(d > 1.0)), "points": int(len(d))}


# ---------------------------------------------------------------- yarn files

def yarn_samples(X: np.ndarray, yarn_offsets: np.ndarray, yarn_closed: np.ndarray,
                 per_segment: int = 4) -> np.ndarray:
    """(S * per_segment, 3) points of every yarn's uniform Catmull-Rom curve (fabric's
    segments), at t = k / per_segment, k = 0 .. per_segment-1, from control points X (P, 3)."""
    controls, _ = curve_segments(yarn_offsets, yarn_closed)
    t = np.arange(per_segment) / per_segment
    return segment_points(np.asarray(X, np.float64), controls, t).reshape(-1, 3)


@dataclass(frozen=True)
class SurfaceFit:
    """Distances of one yarn file's yarns to a stitch-mesh surface, in yarn diameters:
    control points and dense curve samples (4 a segment), each a distance_summary dict;
    diameter in mm."""

    control_points: dict
    curve_samples: dict
    diameter: float

    def as_dict(self) -> dict:
        return asdict(self)


def _scale(stage_file) -> float:
    return UNIT_MM[str(stage_file.attrs.get("units", "unitless"))]


def yarn_surface_distances(yarn_file, surface_file) -> tuple[np.ndarray, np.ndarray, float]:
    """(control-point distances (P,), curve-sample distances (4 S,), diameter), all in mm,
    of the yarns of StageFile ``yarn_file`` to the stitch mesh of StageFile ``surface_file``
    (both in their own units, converted)."""
    y, m = yarn_file.yarns, surface_file.mesh
    X = np.asarray(y.point_position, np.float64) * _scale(yarn_file)
    V = np.asarray(m.vertices, np.float64) * _scale(surface_file)
    dc = surface_distance(X, V, m.face_offsets, m.face_vertices)
    ds = surface_distance(yarn_samples(X, y.yarn_offsets, y.yarn_closed), V, m.face_offsets,
                          m.face_vertices)
    return dc, ds, 2.0 * float(np.median(y.point_radius)) * _scale(yarn_file)


def surface_fit(yarn_path: str, surface_path: str) -> SurfaceFit:
    """The SurfaceFit of the yarn-model file at ``yarn_path`` against the stitch mesh of the
    stage file at ``surface_path`` (a mesh-relax output), both read by read_checked."""
    from stitchmesh.catalog import read_checked
    from stitchmesh.formats.hdf5 import KIND_YARN

    dc, ds, d = yarn_surface_distances(read_checked(yarn_path, expect=(KIND_YARN,)),
                                       read_checked(surface_path))
    return SurfaceFit(distance_summary(dc, d), distance_summary(ds, d), d)


# ---------------------------------------------------------------- 2x2 rib wale spacing

def loop_centroids(point_loop: np.ndarray, point_face: np.ndarray, X: np.ndarray,
                   n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """((F,) bool: the face holds exactly one yarn loop, (F, 3) that loop's centroid, NaN
    elsewhere): centroids are the mean of the loop's control points X (P, 3) with a face (end
    tangent points left out); a loop's face is fabric.loop_faces'."""
    real = point_face >= 0
    lf = loop_faces(point_loop, point_face)
    L = len(lf)
    cnt = np.bincount(point_loop[real], minlength=L).astype(np.float64)
    cen = np.stack([np.bincount(point_loop[real], X[real, k], minlength=L) for k in range(3)],
                   axis=1) / np.maximum(cnt, 1)[:, None]
    has = (lf >= 0) & (cnt > 0)
    one = np.bincount(lf[has], minlength=n_faces) == 1
    out = np.full((n_faces, 3), np.nan)
    loops = np.flatnonzero(has)
    single = one[lf[loops]]
    out[lf[loops[single]]] = cen[loops[single]]
    return one, out


PAIRS = ("knit_knit", "knit_purl", "knit_across_purl", "period")


def rib_pairs(type_name: np.ndarray, right: np.ndarray, left: np.ndarray) -> dict[str,
                                                                                 np.ndarray]:
    """{pair name: (n, 2) face pairs} of 2x2 rib. With f0 a ``k`` face, f1 .. f5 the faces to
    its right and ``p`` to its left, and f0 f1 f2 f3 = K K P P (the rib-2x2 pattern along a
    row): ``knit_knit`` (f0, f1), the two knit wales side by side in one rib; ``knit_purl``
    (f1, f2). Where also f4 f5 = K K (the next rib): ``knit_across_purl`` (f1, f4), the knit
    wales on either side of two purl wales, and ``period`` (f0, f4), one rib repeat (4
    stitches). type_name (F,) the faces' stitch-type names; right, left (F,) the wale
    neighbours (-1 none)."""
    knit, purl = type_name == "k", type_name == "p"

    def at(mask: np.ndarray, face: np.ndarray) -> np.ndarray:
        return (face >= 0) & mask[np.maximum(face, 0)]

    f = [np.arange(len(type_name))]
    for _ in range(5):
        f.append(np.where(f[-1] >= 0, right[np.maximum(f[-1], 0)], -1))
    ok = knit & at(knit, f[1]) & at(purl, left) & at(purl, f[2]) & at(purl, f[3])
    nxt = ok & at(knit, f[4]) & at(knit, f[5]) & (f[4] != f[0])

    def pairs(mask: np.ndarray, a: int, b: int) -> np.ndarray:
        return np.stack([f[a][mask], f[b][mask]], axis=1)

    return {"knit_knit": pairs(ok, 0, 1), "knit_purl": pairs(ok, 1, 2),
            "knit_across_purl": pairs(nxt, 1, 4), "period": pairs(nxt, 0, 4)}


@dataclass(frozen=True)
class RibSpacing:
    """Median loop-centroid distances (mm) in 2x2 rib, for each pair of rib_pairs, and how
    many pairs were measured (``<name>_pairs``)."""

    knit_knit: float
    knit_purl: float
    knit_across_purl: float
    period: float
    knit_knit_pairs: int
    knit_purl_pairs: int
    knit_across_purl_pairs: int
    period_pairs: int

    def as_dict(self) -> dict:
        return asdict(self)


def rib_spacing(stage_file) -> RibSpacing:
    """The RibSpacing of a yarn-model StageFile (module docstring); NaN where no 2x2 rib
    face pair holds one loop on each side."""
    y, mesh = stage_file.yarns, stage_file.mesh
    X = np.asarray(y.point_position, np.float64) * _scale(stage_file)
    names = np.asarray(mesh.stitch_type_names, dtype=object)[mesh.face_stitch_type]
    nb = face_neighbours(mesh)
    one, cen = loop_centroids(y.point_loop, y.point_face, X, mesh.n_faces)

    def median(pairs: np.ndarray) -> tuple[float, int]:
        pairs = pairs[one[pairs[:, 0]] & one[pairs[:, 1]]]
        if not len(pairs):
            return math.nan, 0
        d = np.linalg.norm(cen[pairs[:, 1]] - cen[pairs[:, 0]], axis=1)
        return float(np.median(d)), int(len(pairs))

    got = {k: median(v) for k, v in rib_pairs(names, nb["right"], nb["left"]).items()}
    return RibSpacing(**{k: got[k][0] for k in PAIRS}, **{f"{k}_pairs": got[k][1] for k in PAIRS})


def rib_knit_wale_spacing(stage_file) -> float:
    """The median knit-knit loop-centroid distance (mm) in 2x2 rib faces of a yarn-model
    StageFile (NaN where there is none)."""
    return rib_spacing(stage_file).knit_knit


def point_stitch_types(stage_file) -> np.ndarray:
    """(P,) object: the stitch-type name of each control point's face (``end`` for an end
    tangent point, which has none)."""
    y, mesh = stage_file.yarns, stage_file.mesh
    names = np.asarray(mesh.stitch_type_names, dtype=object)
    face = np.asarray(y.point_face, np.int64)
    return np.where(face >= 0, names[mesh.face_stitch_type[np.maximum(face, 0)]], "end")


def by_stitch_type(stage_file, distance_d: np.ndarray) -> dict:
    """{stitch type: distance_summary} of control-point distances (P,) already in diameters,
    grouped by the stitch type of each point's face: where the yarns stand off the surface
    (yarn-gen's decrease and increase models stack loops, with larger normal offsets)."""
    types = point_stitch_types(stage_file)
    return {str(t): distance_summary(distance_d[types == t], 1.0) for t in np.unique(types)}


def garment_fit(surface_path: str, generated_path: str, relaxed_path: str) -> dict:
    """The figures of issue 28 item 4 for a built scene: surface fits of the generated and the
    relaxed yarn-model files against the stitch-mesh file ``surface_path``, the per-point change
    (relaxed minus generated, in diameters, where the two files have the same control points),
    the control-point distances by stitch type, and the 2x2 rib spacings of both and the relaxed / generated knit-knit ratio."""
    from stitchmesh.catalog import read_checked
    from stitchmesh.formats.hdf5 import KIND_YARN

    surface = read_checked(surface_path)
    gen = read_checked(generated_path, expect=(KIND_YARN,))
    rel = read_checked(relaxed_path, expect=(KIND_YARN,))
    gc, gs, d = yarn_surface_distances(gen, surface)
    rc, rs, _ = yarn_surface_distances(rel, surface)
    out = {"diameter_mm": d,
           "generated": {"control_points": distance_summary(gc, d),
                         "curve_samples": distance_summary(gs, d)},
           "relaxed": {"control_points": distance_summary(rc, d),
                       "curve_samples": distance_summary(rs, d)}}
    if len(gc) == len(rc):
        change = (rc - gc) / d
        out["change"] = {"median": float(np.median(change)),
                         "p95": float(np.percentile(change, 95)),
                         "max": float(change.max()), "min": float(change.min()),
                         "farther_by_1d": float(np.mean(change > 1.0))}
    out["by_stitch_type"] = {"generated": by_stitch_type(gen, gc / d),
                             "relaxed": by_stitch_type(rel, rc / d)}
    rg, rr = rib_spacing(gen), rib_spacing(rel)
    out["rib"] = {"generated": rg.as_dict(), "relaxed": rr.as_dict(),
                  **{f"{k}_ratio": getattr(rr, k) / getattr(rg, k) for k in PAIRS}}
    return out
