"""The remesh kernel: any manifold polygon mesh in, a labelled mesh of knitting rows out
(arrays in and out, no file I/O).

1. The mesh is triangulated and, where its edges are long against a face, subdivided linearly
   (the surface does not move).
2. The time function: geodesic distance from the seeds (numerics.heat_geodesic), so that its
   level sets lie a constant distance apart along the surface.
3. Course lines are its level sets every ``face_stitches[1]`` wale heights; the mesh is cut
   along them (numerics.level_cut) into bands, one knitting row each.
4. Every band becomes one row of faces (stages.remesh.rows), by the shape of its boundary:
   a ring between two closed lines; a strip between two open lines whose ends are wale edges on
   the border; a fan where a row ends at a cone tip or starts at a seed point; where a ring
   splits in two (or two merge), a ring whose upper (lower) line runs round both loops through a
   bridge course edge, the top (bottom) of the two faces beside it, so that it is a mismatched
   course edge (paper 4.4), like a crotch seam; where rows from two sides meet (a ridge of the
   time function), a row whose upper line is the other side's top, mismatched the same way.
   Any other band is refused with the place named.

The work is done in a unit frame (the mesh centred and scaled by a power of two into [-1, 1]^3,
the stitch size with it; results scaled back), so the result does not depend on the units:
coordinates scaled by 1e-300 or 1e300 remesh as they do in metres, and scaling by a power of
two scales the result exactly. Before any work the subdivided size is bounded from the input
and the parameters (refined_bound) and a refine that would pass MAX_REFINED triangles is
refused with the largest value this mesh takes. Every long phase (subdivision, the
factorisations, the level cut, the bands, the rows) stops at a signal (stitchmesh.interrupt);
with -v the command logs each phase as it starts.
"""

from __future__ import annotations

import dataclasses

import logging
from dataclasses import dataclass, field

import numpy as np

from stitchmesh import interrupt
from stitchmesh.errors import ConfigError, FacesError, MeshError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE, FLAG_MISMATCH
from stitchmesh.numerics import level_cut, triangles
from stitchmesh.numerics.harmonic import harmonic_fill
from stitchmesh.numerics.heat_geodesic import geodesic_distance
from stitchmesh.numerics.topology import (boundary_loops, build_edges, check_faces,
                                          misoriented_edges, non_manifold_vertices,
                                          orient_consistently, require_manifold_vertices)
from stitchmesh.stages.remesh import rows
from stitchmesh.stages.remesh.bands import Band, Run, bands, saddle, saddles
from stitchmesh.stages.remesh.holes import filled, hole_loops, hole_targets, rows_go_over
from stitchmesh.stages.remesh.seeds import source_vertices
from stitchmesh.stages.remesh.spec import STAGE

MAX_TRIANGLES = 2_000_000      # subdivision stops before the fine mesh exceeds this
MAX_REFINED = 1_000_000        # refine may make at most this many triangles (or the input's own
                               # count, when larger): about a minute and 2 GB of remesh
DEGENERATE = 1e-12             # a triangle twice whose area is below this times its longest
                               # edge squared has no area (corners on one line or one point)
MAX_FACES_ACROSS = 5_000       # faces along the mesh's diagonal: more is a stitch size in the
                               # wrong units (a garment of 5,000 rows would be 25 m long)
CREASE_TOL = 1.5               # course lines keep a crease where it strays this many stitch widths
                               # from the chord (corner_positions)
SADDLE_TOL = 0.5               # ... and this many within SADDLE_REACH faces of a saddle, where
SADDLE_REACH = 2.0             # course lines bend sharply round the split
MAX_BRANCHES = 8               # a ring splits into (or merges from) at most this many in one row
ROUNDING = 1e-9                # relative: lengths this close to refine's limit are within it
EPS = 1e-6                     # of a row height: field values this close to a level move off it

log = logging.getLogger("stitchmesh.remesh")


class RemeshError(FacesError):
    """The mesh cannot be remeshed into knitting rows; ``faces``: the input faces where."""


@dataclass
class RemeshResult:
    """mesh: the labelled mesh; time: (V_in,) the time function at the input's vertices;
    notes: log lines; report: counts (rows, faces by shape, mismatched edges, levels)."""

    mesh: KnitMesh
    time: np.ndarray
    notes: list[str] = field(default_factory=list)
    report: dict = field(default_factory=dict)


def prepare(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
            path: str | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """((m, 3) triangles, (m,) their input faces, faces flipped): the input checked (finite,
    valid faces, manifold edges and vertices) and consistently oriented."""
    if not np.isfinite(vertices).all():
        v = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise MeshError("vertex position is NaN or infinite", path=path, element=f"vertex {v}",
                        fix="repair the vertex coordinates")
    n = len(vertices)
    check_faces(offsets, corners, n, path=path)
    topo = build_edges(offsets, corners, n, path=path)
    corners, flipped = orient_consistently(offsets, corners, n, path=path, topo=topo)
    if flipped:
        topo = build_edges(offsets, corners, n, path=path)
    require_manifold_vertices(offsets, corners, topo, n, path=path)
    T, parent = triangles.fan_triangulate(offsets, corners)
    return T, parent, int(flipped)


@dataclass(frozen=True)
class Frame:
    """The unit frame: scene point x is (x - centre) / scale in it; scale is a power of two
    (so scaling the input by a power of two changes no bit of the work)."""

    centre: np.ndarray
    scale: float

    def to_unit(self, X: np.ndarray) -> np.ndarray:
        return (X - self.centre) / self.scale

    def to_scene(self, X: np.ndarray) -> np.ndarray:
        return X * self.scale + self.centre


def unit_frame(V: np.ndarray, path: str | None = None) -> Frame:
    """The frame that centres the finite vertices V (n, 3) on their bounding box and scales
    its largest half-side into [0.5, 1) (halves taken first: no overflow near 1e308);
    MeshError when every vertex is at one point (no size to scale)."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    half = float((hi / 2 - lo / 2).max())
    if half == 0.0:
        raise MeshError(f"all {len(V)} vertices of the faces lie at one point "
                        f"{np.asarray(lo).tolist()}: the mesh has no size", path=path,
                        element="vertices", fix="check the file's coordinates")
    exponent = min(int(np.frexp(half)[1]), 1023)    # 2^1024 is past the float range
    return Frame(lo / 2 + hi / 2, float(np.ldexp(1.0, exponent)))


def check_areas(U: np.ndarray, T: np.ndarray, parent: np.ndarray, path: str | None = None
                ) -> None:
    """MeshError naming the first input face with a triangle of no area (its corners on one
    line or at one point, to DEGENERATE of its size): the time function cannot be solved on
    it. U: (n, 3) unit-frame vertices; parent: (m,) each triangle's input face."""
    longest = triangles.edge_lengths(U, T).max(axis=1)
    twice = np.linalg.norm(np.cross(U[T[:, 1]] - U[T[:, 0]], U[T[:, 2]] - U[T[:, 0]]), axis=1)
    bad = np.flatnonzero(twice <= DEGENERATE * longest ** 2)
    if len(bad):
        faces = np.unique(parent[bad])
        raise MeshError(f"{len(faces)} face(s) have no area (corners on one line or at one "
                        "point)",
                        path=path, element=f"face {int(faces[0])}",
                        fix="remove the face or move its corners apart (merge coincident "
                            "vertices)")


def _halvings_bound(longest_edges: np.ndarray, longest: float) -> float:
    """sum over the triangles of 4^k, k the halvings that take its longest edge to
    ``longest`` or less."""
    ratio = np.maximum(longest_edges / longest, 1.0)
    k = np.ceil(np.log2(ratio))
    return float(np.exp2(2.0 * k).sum())


def refined_bound(U: np.ndarray, T: np.ndarray, longest: float) -> float:
    """The most triangles refine(U, T, ..., longest) makes, from the input alone: every
    triangle split 1 -> 4 as many times as halving takes its longest edge to ``longest`` (what
    uniform midpoint subdivision makes; splitting only the long edges makes no more, which
    tests/test_remesh_bounds.py checks on random meshes)."""
    return _halvings_bound(triangles.edge_lengths(U, T).max(axis=1), longest)


def largest_refine(U: np.ndarray, T: np.ndarray, face: float, limit: float,
                   low: float = 1.0, high: float = 50.0) -> float | None:
    """The largest refine in [low, high], to 3 significant digits (rounded down), whose
    refined_bound for faces of ``face`` (the smaller side) stays within ``limit``; None
    when even ``low`` passes it."""
    lengths = triangles.edge_lengths(U, T).max(axis=1)
    if _halvings_bound(lengths, face / low) > limit:
        return None
    a, b = low, high
    if _halvings_bound(lengths, face / b) <= limit:
        return high
    for _ in range(60):                     # the bound only grows with refine
        mid = 0.5 * (a + b)
        if _halvings_bound(lengths, face / mid) <= limit:
            a = mid
        else:
            b = mid
    digits = 2 - int(np.floor(np.log10(a)))
    return max(low, float(np.floor(a * 10.0 ** digits) / 10.0 ** digits))


def check_refined_size(U: np.ndarray, T: np.ndarray, face: float, value: float,
                       config_path: str | None = None, key: str = "remesh.refine") -> int:
    """Refuse (ConfigError on ``key``, where the value was set) a refine whose refined_bound passes
    MAX_REFINED triangles (or the input's count, when larger), naming the largest value this
    mesh takes, before any work; returns the bound. face: the smaller side of a face, in the
    frame of U."""
    limit = max(MAX_REFINED, len(T))
    bound = refined_bound(U, T, face / value)
    if bound <= limit:
        return int(bound)
    best = largest_refine(U, T, face, limit)
    if best is None:
        fix = ("even refine = 1 makes up to "
               f"{refined_bound(U, T, face):,.0f}: use larger faces (face_stitches) or check "
               "the stitch size")
    else:
        fix = f"use refine = {best:g} or less for this mesh (or larger faces: face_stitches)"
    raise ConfigError(f"refine = {value:g} would subdivide the {len(T):,} triangles into up to "
                      f"{bound:,.0f}; a run makes at most {limit:,}", path=config_path,
                      element=f"key {key}", fix=fix)


def refine(V: np.ndarray, T: np.ndarray, parent: np.ndarray, longest: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split edges longer than ``longest`` at their midpoints until none is left (or the next
    step could pass MAX_TRIANGLES): the surface does not move, and only long triangles are
    refined. A signal stops it between two steps."""
    # an edge halved down to ``longest`` exactly (refine a power of 2) comes out a rounding
    # error longer: it is not split again (refined_bound counts halvings in exact arithmetic)
    longest *= 1.0 + ROUNDING
    while True:
        interrupt.check()
        lengths = triangles.edge_lengths(V, T)
        long = int(np.count_nonzero((lengths > longest).any(axis=1)))
        if not long or len(T) + 3 * long > MAX_TRIANGLES:
            return V, T, parent
        V, T, p = triangles.split_long_edges(V, T, longest)
        parent = parent[p]


def _triangle_topology(T: np.ndarray, n: int):
    offsets = np.arange(0, 3 * len(T) + 1, 3, dtype=np.int64)
    corners = T.ravel()
    return offsets, corners, build_edges(offsets, corners, n)


def _pieces(T: np.ndarray, n: int) -> np.ndarray:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]]])
    _, label = connected_components(sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])),
                                                  shape=(n, n)), directed=False)
    return label


def arc_positions(points: np.ndarray, closed: bool, spacing: float) -> np.ndarray:
    """(k,) arc-length positions along a polyline (n, 3) for coarse vertices about ``spacing``
    apart: an open one from end to end (at least one edge), a closed one at least 3."""
    seg = np.linalg.norm(np.diff(np.vstack([points, points[:1]]) if closed else points,
                                 axis=0), axis=1)
    total = float(seg.sum())
    k = max(3 if closed else 1, int(np.floor(total / spacing + 0.5)))
    return np.arange(k + (0 if closed else 1)) * total / k


def followed_positions(seq: np.ndarray, s: np.ndarray, closed: bool, below: np.ndarray,
                       spacing: float) -> np.ndarray:
    """Arc-length positions on the polyline seq (n, 3) (s: (n,) its arc length at each
    vertex; a closed one's seq repeats its first vertex) of the points nearest to ``below``
    (k, 3), with gaps wider than 1.5 spacings filled evenly and points closer than half a
    spacing merged; an open line keeps both ends."""
    total = float(s[-1])
    a, ab = seq[:-1], np.diff(seq, axis=0)
    ap = below[:, None, :] - a[None]
    f = np.clip(np.einsum("ksi,si->ks", ap, ab) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
    d2 = ((ap - f[:, :, None] * ab[None]) ** 2).sum(axis=2)
    j = np.argmin(d2, axis=1)
    pos = np.sort(s[j] + f[np.arange(len(below)), j] * np.diff(s)[j])
    if not closed:
        pos = np.concatenate([[0.0], pos[(pos > 0.5 * spacing) & (pos < total - 0.5 * spacing)],
                              [total]])
    kept = [float(pos[0])]
    for x in pos[1:]:                            # merge crowding (an open line's end stays)
        if x - kept[-1] >= 0.5 * spacing or (not closed and x == total and len(kept) == 1):
            kept.append(float(x))                # (an open line keeps both its ends)
        elif not closed and x == total:
            kept[-1] = total
    if closed and len(kept) > 1 and kept[0] + total - kept[-1] < 0.5 * spacing:
        kept.pop()
    out = []
    ring = kept + ([kept[0] + total] if closed else [])
    for x, y in zip(ring[:-1], ring[1:]):        # fill gaps
        k = max(1, int(np.floor((y - x) / spacing + 0.5)))
        out += [x + (y - x) * i / k for i in range(k)]
    if not closed:
        out.append(ring[-1])
    if closed and len(out) < 3:
        return arc_positions(seq[:-1], True, spacing)
    return np.asarray(out) % total if closed else np.asarray(out)


def _point_at(seq: np.ndarray, s: np.ndarray, q: float) -> np.ndarray:
    i = int(np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(s) - 2))
    f = (q - s[i]) / max(s[i + 1] - s[i], 1e-300)
    return seq[i] + f * (seq[i + 1] - seq[i])


def corner_positions(seq: np.ndarray, s: np.ndarray, pos: np.ndarray, closed: bool,
                     tol: float, unit: float, min_units: int = 2) -> np.ndarray:
    """(k',) the sorted arc-length positions ``pos`` on the polyline seq (n, 3) (s: (n,) its
    arc length; a closed one's seq repeats its first vertex), with a position added wherever
    the polyline strays more than ``tol`` from the straight edge between two neighbours (a
    crease of the input, the bend of a course line past a saddle), Douglas-Peucker-wise. An
    added position is moved to a whole number of ``unit``s (a stitch's width) from the one
    before, at most half a unit from the polyline's farthest vertex, so that both new edges
    still take whole stitches; none is added where an edge would be shorter than ``min_units``
    units (a vertex a stitch from a sharp ridge's tip folds the faces beside it)."""
    total = float(s[-1])
    shortest = min_units * unit
    pos = np.sort(np.asarray(pos, np.float64))
    if len(pos) < 2 and not closed:
        return pos
    if closed:                                   # unrolled twice, so an edge may wrap
        seq = np.vstack([seq, seq[1:]])
        s = np.concatenate([s, s[1:] + total])
        todo = [(float(a), float(b)) for a, b in zip(pos, np.append(pos[1:], pos[0] + total))]
    else:
        todo = [(float(a), float(b)) for a, b in zip(pos[:-1], pos[1:])]
    out = list(pos)
    while todo:
        a, b = todo.pop()
        if b - a < 2 * shortest:
            continue
        lo, hi = np.searchsorted(s, [a, b], side="right")
        if hi - lo < 1:
            continue
        pa, pb = _point_at(seq, s, a), _point_at(seq, s, b)
        ab = pb - pa
        ap = seq[lo:hi] - pa
        f = np.clip(ap @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        dev = np.linalg.norm(ap - f[:, None] * ab, axis=1)
        k = int(np.argmax(dev))
        if dev[k] <= tol:
            continue
        x = a + max(min_units, round((float(s[lo + k]) - a) / unit)) * unit
        if b - x < shortest - 1e-9 * unit:
            x = b - shortest
        out.append(x % total if closed else x)
        todo += [(a, x), (x, b)]
    return np.sort(np.asarray(out))


def relative_times(groups: list[tuple[np.ndarray, float]], diagonal: float, scale: float,
                   config_path: str | None) -> list[tuple[np.ndarray, float]]:
    """The seeds' (sources, time) with times counted from the earliest seed's (only their
    differences place the rows), refusing a seed that starts more than the mesh's ``diagonal``
    (frame units; ``scale`` to scene units) after the earliest: every row would be made before
    it, and the levels in between would be made for nothing (time = 1e6 asked for 8e7)."""
    first = min(v for _, v in groups)
    out = [(ids, v - first) for ids, v in groups]
    for i, (_, v) in enumerate(out):
        if v > diagonal:
            raise ConfigError(f"seed {i} starts {scale * v:.4g} after the earliest seed, more "
                              f"than the mesh's diagonal ({scale * diagonal:.4g}): no row "
                              "would start from it", path=config_path,
                              element=f"key remesh.seeds[{i}].time",
                              fix="give seeds times a few rows apart at most (scene units)")
    return out


def timed_distance(V: np.ndarray, T: np.ndarray, groups: list[tuple[np.ndarray, float]],
                   smoothing: float, height: float) -> tuple[np.ndarray, list[tuple[int, float]]]:
    """((n,) the time function: the least over the seeds of its time + the geodesic distance
    from its sources, the (seed, time) of each seed with a time). groups: (source ids (k,),
    time) per seed, in the units of V (n, 3); times are rounded to whole rows of ``height``,
    so that a seed border lies on a course line. Seeds of one time share one heat solve: with
    every time 0 this is one solve from all sources."""
    times: dict[float, list[np.ndarray]] = {}
    timed = []
    for i, (ids, value) in enumerate(groups):
        at = height * float(np.floor(value / height + 0.5))
        times.setdefault(at, []).append(ids)
        if value:
            timed.append((i, at))
    t = np.full(len(V), np.inf)
    for at, ids in sorted(times.items()):
        interrupt.check()
        t = np.minimum(t, at + geodesic_distance(V, T, np.concatenate(ids), smoothing))
    return t, timed


def across_holes(V: np.ndarray, T: np.ndarray, t: np.ndarray, loops: list[np.ndarray],
                 seeded: np.ndarray, groups: list[tuple[np.ndarray, float]], smoothing: float,
                 height: float) -> tuple[np.ndarray, list[int]]:
    """((n,) the time function with the rows run across the holes, the holes' indices into
    ``loops``): the loops holes.hole_loops finds in t (n,) over V (n, 3), T (m, 3), kept where
    the time function solved again with them closed runs on above them (holes.rows_go_over),
    solved once more with only those closed where some were not; t as it is without holes."""
    candidates = hole_loops(V, T, t, loops, seeded)
    if not candidates:
        return t, []
    Vh, Th = filled(V, T, [loops[i] for i in candidates])
    closed = timed_distance(Vh, Th, groups, smoothing, height)[0][:len(V)]
    holes = [i for i in candidates if rows_go_over(V, closed, loops[i], height)]
    if holes and holes != candidates:
        Vh, Th = filled(V, T, [loops[i] for i in holes])
        closed = timed_distance(Vh, Th, groups, smoothing, height)[0][:len(V)]
    return (closed, holes) if holes else (t, [])


def level_borders(V: np.ndarray, T: np.ndarray, t: np.ndarray, loops: list[np.ndarray],
                  sources: np.ndarray, height: float, holes: list[int] = ()
                  ) -> tuple[np.ndarray, int]:
    """((n,) the time function with every nearly level border loop made level and every hole
    made to straddle whole course lines, the count of loops made level). A loop that no seed is
    on, that is none of the ``holes`` (indices into loops: rows pass on both sides of them,
    holes.hole_loops) and whose values span less than two rows (a hem, a cuff, a branch's
    end cut at a slant) is set to a whole number of rows (its mean, rounded); a hole's values
    are remapped onto a range across course lines (holes.hole_targets). The differences are
    spread by the harmonic function that is zero on the seeds and makes them up on the loops,
    so the rows tilt a little all the way up to them instead of the last one being a wedge from
    one to two rows tall, or a hole lying inside one row."""
    seeded = np.zeros(len(t), bool)
    seeded[sources] = True
    fixed, values = [sources], [np.zeros(len(sources))]
    leveled = 0
    for i, loop in enumerate(loops):
        if seeded[loop].any():
            continue
        if i in holes:
            fixed.append(loop)
            values.append(hole_targets(t[loop], height) - t[loop])
            continue
        low, high = float(t[loop].min()), float(t[loop].max())
        if high - low >= 2 * height:
            continue
        target = height * max(1.0, np.floor(float(t[loop].mean()) / height + 0.5))
        fixed.append(loop)
        values.append(target - t[loop])
        leveled += 1
    if len(fixed) == 1:
        return t, 0
    return t + harmonic_fill(V, T, np.concatenate(fixed), np.concatenate(values)), leveled


def course_levels(t: np.ndarray, loops: list[np.ndarray], sources: np.ndarray,
                  height: float, holes: list[int] = ()) -> np.ndarray:
    """(L,) the time function's values of the course lines: every ``height`` up to half a
    row below its maximum, leaving out those that would cut a border loop that is nearly
    level (its values span less than two rows: a sleeve's cuff, a trouser leg's hem) or pass
    within half a row below it, so that such a border is the top of one row rather than cut
    into slivers. The ``holes`` (indices into loops) keep theirs: rows run past them."""
    levels = height * np.arange(1, int(np.floor(t.max() / height - 0.5)) + 1)
    seeded = np.zeros(len(t), bool)
    seeded[sources] = True
    keep = np.ones(len(levels), bool)
    for i, loop in enumerate(loops):
        if seeded[loop].any() or i in holes:
            continue
        low, high = float(t[loop].min()), float(t[loop].max())
        if high - low < 2 * height:
            keep &= ~((levels > low - 0.5 * height) & (levels < high + 0.5 * height))
    return levels[keep]


def _line(runs: list[Run]) -> np.ndarray:
    """The fine vertices along consecutive runs (each run's last is the next one's first)."""
    parts = [r.vertices[:-1] for r in runs[:-1]] + [runs[-1].vertices]
    return np.concatenate(parts)


def _cycle_vertices(cycle: list[Run]) -> np.ndarray:
    if len(cycle) == 1 and cycle[0].closed:
        return cycle[0].vertices
    return np.concatenate([r.vertices[:-1] for r in cycle])


class _Builder:
    """The coarse vertices: fine vertices marked, and points placed inside fine edges (kept
    per edge, so that both bands beside a course line find the same ones); the faces made."""

    def __init__(self, cut: level_cut.LevelCut, spacing: float, unit: float):
        self.cut = cut
        self.spacing = spacing                   # a face's course width
        self.unit = unit                         # a stitch's course width
        self.coarse = np.zeros(len(cut.V), bool)
        self._points = np.empty((1024, 3))       # placed points, grown by doubling
        self._n_points = 0
        self._xyz: np.ndarray | None = None
        self.on_edge: dict[int, list[tuple[float, int]]] = {}
        self.faces: list[tuple[list[int], int]] = []
        self.face_row: list[int] = []
        self.row = -1
        self.saddles = np.zeros((0, 3))          # where rows split or merge (see mark)
        self.corner_angle = 50.0                 # degrees: a border's sides end where it turns more

    def new_row(self) -> None:
        self.row += 1

    def _key(self, u: int, v: int) -> int:
        n = len(self.cut.V)
        return min(u, v) * n + max(u, v)

    def mark(self, verts: np.ndarray, closed: bool, below: np.ndarray | None = None,
             notch: bool = False) -> None:
        """Place coarse vertices along the fine polyline ``verts``: evenly, or where the
        points ``below`` (k, 3) (the course line below's coarse vertices) meet it nearest,
        with gaps filled and crowding thinned to about the spacing, so that wale edges run
        straight up the surface instead of slanting to evenly spaced vertices. A ``notch``
        (an arc of a hole from a course line back to it) keeps its farthest point from its
        chord, so that it does not become the same edge as the hole's other arc."""
        V = self.cut.V
        pts = V[verts]
        seq = np.vstack([pts, pts[:1]]) if closed else pts
        seg = np.linalg.norm(np.diff(seq, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        targets = (arc_positions(pts, closed, self.spacing) if below is None or not len(below)
                   else followed_positions(seq, s, closed, below, self.spacing))
        if notch and not closed and len(targets) <= 2 and len(pts) > 2:
            chord = pts[-1] - pts[0]
            off = pts - pts[0]
            f = np.clip(off @ chord / max(float(chord @ chord), 1e-300), 0.0, 1.0)
            far = int(np.argmax(np.linalg.norm(off - f[:, None] * chord, axis=1)))
            targets = np.unique(np.concatenate([targets, [s[far]]]))
        near_saddle = len(self.saddles) and (
            np.linalg.norm(pts[:, None, :] - self.saddles[None], axis=2).min()
            < SADDLE_REACH * self.spacing)
        tol = (SADDLE_TOL if near_saddle else CREASE_TOL) * self.unit
        self.mark_at(verts, closed, corner_positions(seq, s, targets, closed, tol, self.unit))

    def mark_at(self, verts: np.ndarray, closed: bool, targets: np.ndarray) -> None:
        """Place coarse vertices at the arc-length positions ``targets`` along the fine
        polyline ``verts`` (closed: back to its first vertex)."""
        V = self.cut.V
        pts = V[verts]
        seq = np.vstack([pts, pts[:1]]) if closed else pts
        seg = np.linalg.norm(np.diff(seq, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        for target in targets:
            i = int(np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(seg) - 1))
            f = (target - s[i]) / max(seg[i], 1e-300)
            u, v = int(verts[i]), int(verts[(i + 1) % len(verts)])
            tol = 1e-3 * self.spacing / max(seg[i], 1e-300)
            if f <= tol:
                self.coarse[u] = True
            elif f >= 1 - tol:
                self.coarse[v] = True
            else:
                key = self._key(u, v)
                here = self.on_edge.setdefault(key, [])
                frac = f if u < v else 1.0 - f
                if not any(abs(frac - g) < tol for g, _ in here):
                    here.append((frac, len(V) + self._n_points))
                    self._place(V[u] + f * (V[v] - V[u]))

    def course(self, verts: np.ndarray, closed: bool) -> list[int]:
        """The coarse vertices along the fine polyline ``verts``, in its order."""
        out = []
        n = len(verts)
        for i in range(n if closed else n - 1):
            u = int(verts[i])
            if self.coarse[u]:
                out.append(u)
            v = int(verts[(i + 1) % n])
            here = self.on_edge.get(self._key(u, v))
            if here:
                ordered = sorted(here) if u < v else sorted(here, reverse=True)
                out += [pid for _, pid in ordered]
        if not closed and self.coarse[int(verts[-1])]:
            out.append(int(verts[-1]))
        return out

    def _place(self, point: np.ndarray) -> None:
        if self._n_points == len(self._points):
            self._points = np.vstack([self._points, np.empty_like(self._points)])
        self._points[self._n_points] = point
        self._n_points += 1
        self._xyz = None

    def xyz(self) -> np.ndarray:
        """(n + k, 3) the fine vertices, then the placed points (made again only after a
        point was placed)."""
        if self._xyz is None:
            self._xyz = np.vstack([self.cut.V, self._points[:self._n_points]])
        return self._xyz

    def add(self, faces: list) -> None:
        """Faces of the current row (rows are numbered as they are made)."""
        self.faces += faces
        self.face_row += [self.row] * len(faces)


def _saddle_points(all_bands: list[Band], cut) -> np.ndarray:
    """(k, 3) the saddles of the bands where a ring splits (two or more upper course lines
    and one lower) or rings merge (the other way up)."""
    out = []
    for band in all_bands:
        if not 3 <= len(band.cycles) <= MAX_BRANCHES + 1:
            continue
        kinds = [{r.kind for r in c} for c in band.cycles]
        for kind, other, split in (({"T"}, {"B"}, True), ({"B"}, {"T"}, False)):
            several = [c for c, k in zip(band.cycles, kinds) if k == kind]
            if len(several) >= 2 and sum(k == other for k in kinds) == 1:
                try:
                    joins = saddles(cut, band, [_cycle_vertices(c) for c in several], split)
                except ValueError:
                    continue
                out += [cut.V[v] for _, _, v in joins]
    return np.asarray(out).reshape(-1, 3)


def _mark_upper_lines(band: Band, b: _Builder) -> None:
    """Coarse vertices on the band's upper course lines (the lower ones have theirs from the
    band below), following its lower lines' (or its seed border's) up the surface."""
    runs = [r for c in band.cycles for r in c]
    below = [b.course(r.vertices, r.closed) for r in runs if r.kind == "B"]
    if not below:
        for c in band.cycles:                     # a seed border: a whole border loop
            if len(c) == 1 and c[0].kind == "W":
                b.mark(c[0].vertices, True)
                below.append(b.course(c[0].vertices, True))
    points = b.xyz()[np.concatenate(below).astype(np.int64)] if below else np.zeros((0, 3))
    for r in runs:
        if r.kind == "T":
            b.mark(r.vertices, r.closed, points)


def _mean_t(cut, verts) -> float:
    return float(cut.t[verts].mean())


def _bridge(a: list[int], b: list[int], xyz: np.ndarray, saddle: int) -> list[int]:
    """The closed line round both closed lines a and b (band direction) through a bridge over
    the saddle vertex between them, joined to each line's vertex nearest to it: a from c1
    round to c1, c1 -> saddle -> c2, b from c2 round to c2, c2 -> saddle. The bridge's two
    edges are each passed once each way."""
    A, B = np.asarray(a), np.asarray(b)
    i = int(np.argmin(((xyz[A] - xyz[saddle]) ** 2).sum(axis=1)))
    j = int(np.argmin(((xyz[B] - xyz[saddle]) ** 2).sum(axis=1)))
    return (list(np.roll(A, -i)) + [int(A[i]), saddle] + list(np.roll(B, -j))
            + [int(B[j]), saddle])


def _refuse(band: Band, cut, parent, message: str) -> RemeshError:
    faces = np.unique(parent[cut.parent[band.triangles]])
    return RemeshError(f"band {band.index} (between course lines {band.index - 1} and "
                       f"{band.index}): {message}", faces=faces.tolist(),
                       element=f"input faces {faces[:8].tolist()}"
                               + (" ..." if len(faces) > 8 else ""),
                       fix="seed from other borders (or fewer, or a seed point), raise "
                           "smoothing, or remodel the mesh there; the faces are marked in the "
                           "-error.vtu file")


def is_notch(c: list[Run], i: int) -> bool:
    """Whether border run i of the boundary cycle c leaves a course line and comes back to
    it (the runs on either side are both upper or both lower course lines): an arc of a hole
    that the course line crosses."""
    n = len(c)
    if n < 2 or c[i].kind != "W" or c[i].closed:
        return False
    before, after = c[(i - 1) % n].kind, c[(i + 1) % n].kind
    return before == after and before in ("B", "T")


def _course_cycle(b: _Builder, c: list[Run]) -> list[int]:
    """The coarse vertices round the boundary cycle c, its border runs marked first."""
    for i, r in enumerate(c):
        if r.kind == "W":
            b.mark(r.vertices, r.closed, notch=is_notch(c, i))
    return b.course(_cycle_vertices(c), True)


def _mesh_one_cycle(band: Band, b: _Builder, row: int, parent) -> str:
    """A band bounded by one cycle: a fan from a seed point or to a cone tip (one closed run),
    else an open band (_mesh_open)."""
    cut, c = b.cut, band.cycles[0]
    if len(c) > 1:
        return _mesh_open(band, c, b, row, parent)
    tri_verts = np.unique(cut.T[band.triangles])
    line = _course_cycle(b, c)
    if c[0].kind == "T":                                 # a row from a seed point
        apex = int(tri_verts[np.argmin(cut.t[tri_verts])])
        b.coarse[apex] = True
        b.add(rows.fan_from_apex(apex, line))
        return "fan from a point"
    apex = int(tri_verts[np.argmax(cut.t[tri_verts])])
    b.coarse[apex] = True
    b.add(rows.fan_to_apex(line, apex))
    return "fan to a tip"


def _cycle_roles(band: Band, b: _Builder, parent) -> tuple[list[int], list[int], list[float]]:
    """(the lower cycles, the upper cycles, each cycle's mean t) of a band of several cycles: a
    cycle with a lower course line is lower, one with an upper upper; a border loop is lower
    when it is lower than the rest of the band's boundary. Refused where a cycle holds both."""
    cycles, cut = band.cycles, b.cut
    kinds = [{r.kind for r in c} for c in cycles]
    if any("B" in k and "T" in k for k in kinds):
        raise _refuse(band, cut, parent, "a boundary loop holds both course lines and another "
                      "loop besides: the rows cannot be closed here")
    t_mean = [_mean_t(cut, _cycle_vertices(c)) for c in cycles]
    lower, upper = [], []
    for i, k in enumerate(kinds):
        is_lower = "B" in k if k & {"B", "T"} else \
            t_mean[i] < min(t_mean[j] for j in range(len(cycles)) if j != i)
        (lower if is_lower else upper).append(i)
    return lower, upper, t_mean


def _cycle_lines(band: Band, b: _Builder, lower: list[int], upper: list[int]
                 ) -> list[list[int]]:
    """The coarse vertices round each cycle: the lower ones first; an upper border loop's
    follow the line below, as course lines do."""
    cycles = band.cycles
    lines: list[list[int]] = [[] for _ in cycles]
    for i in lower:
        lines[i] = _course_cycle(b, cycles[i])
    below = b.xyz()[np.asarray([v for i in lower for v in lines[i]], np.int64)]
    for i in upper:
        if len(cycles[i]) == 1 and cycles[i][0].kind == "W":
            b.mark(cycles[i][0].vertices, True, below)
            lines[i] = b.course(cycles[i][0].vertices, True)
        else:
            lines[i] = _course_cycle(b, cycles[i])
    return lines


def _two_cycles(band: Band, b: _Builder, parent, lower: list[int], upper: list[int],
                lines: list[list[int]], t_mean: list[float]) -> tuple[list[int], list[int], str]:
    """(bottom, top, kind) of a band between two cycles: a ring, or a ridge where rows from
    both sides meet; refused with two upper lines and no lower one."""
    if len(lower) == 2:                                  # rows from both sides meet: a ridge
        lo, hi = sorted(lower, key=lambda i: t_mean[i])
        return lines[lo], lines[hi], "ridge ring (mismatched course line)"
    if len(upper) == 2:
        raise _refuse(band, b.cut, parent, "two course lines above and none below: no seed "
                      "reaches this band from below")
    return lines[lower[0]], lines[upper[0]], "ring"


def _split_or_merge(band: Band, b: _Builder, parent, lower: list[int], upper: list[int],
                    lines: list[list[int]]) -> tuple[list[int], list[int], str]:
    """(bottom, top, kind) of a band where one line splits into several (or several merge
    into one): the several bridged through the time function's saddles between them."""
    cut, cycles = b.cut, band.cycles
    split = len(lower) == 1
    several = upper if split else lower
    joins = saddles(cut, band, [_cycle_vertices(cycles[i]) for i in several], split)
    on_lines = np.concatenate([_cycle_vertices(c) for c in cycles])
    if np.isin([s for _, _, s in joins], on_lines).any():
        raise _refuse(band, cut, parent, "two course lines touch: no room for the faces "
                      "between them")
    xyz = b.xyz()
    joined = {k: lines[i] for k, i in enumerate(several)}   # a line round each group
    for group_a, group_b, s in joins:      # bridged in the order the level sets join
        b.coarse[s] = True
        joined[min(group_a + group_b)] = _bridge(joined.pop(min(group_a)),
                                                 joined.pop(min(group_b)), xyz, s)
    (round_all,) = joined.values()
    n = len(several)
    if split:
        return (lines[lower[0]], round_all, f"split ring into {n} (bridge course edges)"
                if n > 2 else "split ring (bridge course edges)")
    return (round_all, lines[upper[0]], f"merge ring of {n} (bridge course edges)"
            if n > 2 else "merge ring (bridge course edges)")


def _mesh_band(band: Band, b: _Builder, row: int, parent) -> str:
    """Make one band's row; returns its kind."""
    cycles = band.cycles
    if len(cycles) == 1:
        return _mesh_one_cycle(band, b, row, parent)
    mixed = _strip_with_rings(band)
    if mixed is not None:
        return _mesh_open(band, mixed[0], b, row, parent, rings=mixed[1])
    lower, upper, t_mean = _cycle_roles(band, b, parent)
    lines = _cycle_lines(band, b, lower, upper)
    if len(cycles) == 2:
        bottom, top, kind = _two_cycles(band, b, parent, lower, upper, lines, t_mean)
    elif len(cycles) <= MAX_BRANCHES + 1 and (len(lower) == 1 or len(upper) == 1):
        bottom, top, kind = _split_or_merge(band, b, parent, lower, upper, lines)
    else:
        raise _refuse(band, b.cut, parent, f"{len(cycles)} boundary loops ({len(lower)} below, "
                      f"{len(upper)} above): more rows split or merge in one band than one "
                      "row can carry")
    if len(bottom) < 1 or len(top) < 1:
        raise _refuse(band, b.cut, parent, "a course line too short for one face")
    b.add(rows.ring(bottom, top[::-1], b.xyz()))
    return kind


def _split_run(run: Run, flag: np.ndarray) -> list[Run]:
    """A border run cut into the runs of its edges whose two ends carry the same flag ("B",
    "T" or "W"; an edge between two flags is "W"), in order, ends shared."""
    v = run.vertices
    edge = np.where(flag[:-1] == flag[1:], flag[:-1], "W")
    cuts = np.flatnonzero(edge[1:] != edge[:-1]) + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [len(edge)]])
    return [Run(str(edge[a]), v[a:z + 1], False) for a, z in zip(starts, stops)]


def _inner_side(points: np.ndarray, corner_angle: float) -> np.ndarray | None:
    """(k,) bool: the vertices of the open polyline ``points`` (k, 3) between its first and
    last corner (a turn sharper than ``corner_angle`` degrees), both included; None where it
    has fewer than two corners."""
    if len(points) < 3:
        return None
    a, b = points[1:-1] - points[:-2], points[2:] - points[1:-1]
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    at = np.flatnonzero(np.degrees(np.arccos(np.clip(cos, -1, 1))) > corner_angle) + 1
    if len(at) < 2:
        return None
    inner = np.zeros(len(points), bool)
    inner[at[0]:at[-1] + 1] = True
    return inner


def level_border_runs(c: list[Run], V: np.ndarray, t: np.ndarray, lo: float, hi: float,
                      corner_angle: float) -> list[Run]:
    """The boundary cycle ``c`` of an open band with the level parts of its border taken as
    course lines: where the band has no lower course line, the border edges at its lowest
    value (a seed border side, t = lo) are its bottom "B"; where it has no upper one and a
    border run turns at two corners or more, the part between its first and last corner (a flat
    piece's top side, past the two sides the rows run up) is its top "T", if all of it lies in
    the band's upper half. V, t: the cut mesh's vertices (n, 3) and field (n,); lo, hi: the
    band's lowest and highest values."""
    kinds = {r.kind for r in c}
    out: list[Run] = []
    for r in c:
        if r.kind != "W" or r.closed:
            out.append(r)
            continue
        flag = np.full(len(r.vertices), "W")
        if "B" not in kinds:
            flag[t[r.vertices] <= lo + EPS * (hi - lo)] = "B"
        inner = _inner_side(V[r.vertices], corner_angle) if "T" not in kinds else None
        if inner is not None and (t[r.vertices[inner]] > 0.5 * (lo + hi)).all():
            flag[inner] = "T"
        out += _split_run(r, flag)
    return out


def _mesh_open(band: Band, c: list[Run], b: _Builder, row: int, parent,
               rings: tuple[list[Run], ...] = ()) -> str:
    """A band with one boundary cycle of several runs: a strip, a ridge strip or an open fan;
    with ``rings`` (closed course lines inside the band, see _strip_with_rings), a strip that
    they merge into or split from."""
    cut = b.cut
    tri_t = cut.t[cut.T[band.triangles]]
    given = {id(r) for r in c}
    c = level_border_runs(c, cut.V, cut.t, float(tri_t.min()), float(tri_t.max()),
                          b.corner_angle)
    for kind in ("B", "T"):        # border runs taken as course lines get coarse vertices
        for r in c:
            if r.kind == kind and id(r) not in given:
                below = [b.course(q.vertices, False) for q in c if q.kind == "B"]
                b.mark(r.vertices, False, b.xyz()[np.concatenate(below).astype(np.int64)]
                       if kind == "T" and below else None)
    n = len(c)
    level_runs = [i for i in range(n) if c[i].kind != "W"]
    kinds = [c[i].kind for i in level_runs]
    if not level_runs:
        raise _refuse(band, cut, parent, "the band has no course line")
    sides = []
    for i in range(n):
        if c[i].kind != "W":
            continue
        before = next(c[(i - s) % n].kind for s in range(1, n + 1) if c[(i - s) % n].kind != "W")
        after = next(c[(i + s) % n].kind for s in range(1, n + 1) if c[(i + s) % n].kind != "W")
        if before != after or (set(kinds) == {"B"} and kinds.count("B") == 2):
            sides.append(i)
    if "T" not in kinds and kinds.count("B") == 1 or "B" not in kinds and kinds.count("T") == 1:
        return _open_fan(band, c, b, row)
    if len(sides) == 4 and set(kinds) == {"B", "T"}:
        return _two_strips(c, sides, b, row)
    if len(sides) != 2:
        raise _refuse(band, cut, parent, f"its boundary runs {''.join(r.kind for r in c)} "
                      "(B lower course line, T upper, W border) do not make one row")
    s1, s2 = sides
    first = [c[i] for i in range(s1 + 1, s2)]
    second = [c[i % n] for i in range(s2 + 1, s1 + n)]
    right, left = c[s2], c[s1]         # the sides from the bottom's end, from the top's end
    if any(r.kind == "T" for r in first) or ("T" not in kinds and
                                             _mean_t(cut, _line(first)) > _mean_t(cut, _line(second))):
        first, second = second, first
        right, left = left, right
    for r in first + second:
        if r.kind == "W":
            b.mark(r.vertices, False, notch=is_notch(c, next(i for i in range(n) if c[i] is r)))
    bottom = b.course(_line(first), False)
    top = b.course(_line(second), False)[::-1]
    if len(bottom) < 2 or len(top) < 2:
        raise _refuse(band, cut, parent, "a course line too short for one face")
    bottom, top = _bent_ends(b, bottom, top, right, left)
    if rings:
        bottom, top, kind = _spliced_rings(band, b, parent, c, rings, bottom, top)
        b.add(rows.strip(bottom, top, b.xyz()))
        return kind
    b.add(rows.strip(bottom, top, b.xyz()))
    return "strip" if "T" in kinds else "ridge strip (mismatched course line)"


def _strip_with_rings(band: Band) -> tuple[list[Run], tuple[list[Run], ...]] | None:
    """(the open cycle, the rings) of a band where closed rows merge into an open one or split
    from it (a jacket open at the front, whose sleeves join its body strip at the underarms):
    one boundary cycle holds both course lines and the others are each one whole closed
    course line, all lower or all upper, at most MAX_BRANCHES; None otherwise."""
    kinds = [{r.kind for r in c} for c in band.cycles]
    open_ = [i for i, k in enumerate(kinds) if {"B", "T"} <= k]
    if len(open_) != 1:
        return None
    rings = [c for i, c in enumerate(band.cycles) if i != open_[0]]
    ring_kinds = {c[0].kind for c in rings}
    if (len(rings) > MAX_BRANCHES or len(ring_kinds) != 1 or ring_kinds <= {"W"}
            or any(len(c) != 1 or not c[0].closed for c in rings)):
        return None
    return band.cycles[open_[0]], tuple(rings)


def _splice(line: list[int], ring: list[int], xyz: np.ndarray, saddle: int) -> list[int]:
    """The open line ``line`` (band direction) with a detour round the closed line ``ring``
    (band direction) over a bridge at the saddle vertex: line to its vertex i nearest the
    saddle, i -> saddle -> the ring's nearest vertex j, round the ring to j, j -> saddle -> i,
    on along line. Like _bridge, each bridge edge is passed once each way."""
    L, R = np.asarray(line), np.asarray(ring)
    i = int(np.argmin(((xyz[L] - xyz[saddle]) ** 2).sum(axis=1)))
    j = int(np.argmin(((xyz[R] - xyz[saddle]) ** 2).sum(axis=1)))
    return ([int(v) for v in L[:i + 1]] + [saddle] + [int(v) for v in np.roll(R, -j)]
            + [int(R[j]), saddle] + [int(v) for v in L[i:]])


def _spliced_rings(band: Band, b: _Builder, parent, c: list[Run], rings: tuple[list[Run], ...],
                   bottom: list[int], top: list[int]) -> tuple[list[int], list[int], str]:
    """(bottom, top, kind) of a strip whose lower (or upper) course line also runs round the
    band's rings, bridged through the time function's saddles between them in the order the
    level sets join (as _split_or_merge bridges rings into a ring)."""
    cut = b.cut
    split = rings[0][0].kind == "T"
    side = "T" if split else "B"
    strip_line = np.concatenate([r.vertices for r in c if r.kind == side])
    loops = [strip_line] + [_cycle_vertices(r) for r in rings]
    joins = saddles(cut, band, loops, split)
    on_lines = np.concatenate([_cycle_vertices(q) for q in (c, *rings)])
    if np.isin([v for _, _, v in joins], on_lines).any():
        raise _refuse(band, cut, parent, "two course lines touch: no room for the faces "
                      "between them")
    xyz = b.xyz()
    # the strip's line runs the band's way: the bottom as it is, the top reversed
    joined: dict[int, list[int]] = {0: bottom if not split else top[::-1]}
    for k, r in enumerate(rings, start=1):
        joined[k] = b.course(_cycle_vertices(r), True)
    for group_a, group_b, v in joins:
        b.coarse[v] = True
        a, z = min(group_a), min(group_b)
        line_a, line_z = joined.pop(a), joined.pop(z)
        if a == 0 or z == 0:                      # the group holding the strip's open line
            line, ring = (line_a, line_z) if a == 0 else (line_z, line_a)
            joined[0] = _splice(line, ring, xyz, v)
        else:
            joined[min(a, z)] = _bridge(line_a, line_z, xyz, v)
    (line,) = joined.values()
    n = len(rings)
    if split:
        return bottom, line[::-1], f"strip splitting off {n} ring(s) (bridge course edges)"
    return line, top, f"strip merging {n} ring(s) (bridge course edges)"


def side_positions(seq: np.ndarray, s: np.ndarray, t_seq: np.ndarray, tol: float, unit: float,
                   spacing: float, before: np.ndarray, after: np.ndarray
                   ) -> tuple[np.ndarray, int] | None:
    """A strip's end side, the border polyline seq (n, 3) (s: (n,) its arc length, t_seq: (n,)
    the time function on it) from one course line's end to the other's, where it bends more
    than ``tol`` from its chord (a slanted hem round a crease, a strap's base): (the
    arc-length positions of coarse vertices along it, the index k of the one where the end's
    wale edge starts). The wale edge is one piece of the bent side, from its k-th to its
    (k + 1)-th position; the pieces before it lengthen the first line along the border, those
    after it the second, about ``spacing`` apart. It is the steepest piece (in the time
    function) whose lengthened lines go on the way they came: ``before`` (3,) is the first
    line's direction into the side, ``after`` (3,) the second line's direction into it
    (a line that turned back on itself would fold its face). None where the side is straight
    enough to be one edge, or no piece keeps both lines going on."""
    corners = corner_positions(seq, s, np.array([0.0, float(s[-1])]), False, tol, unit)
    if len(corners) <= 2:
        return None
    rise = np.abs(np.diff(np.interp(corners, s, t_seq)))
    for k in np.argsort(-rise, kind="stable"):
        out, wale = [float(corners[0])], 0
        for i, (a, b) in enumerate(zip(corners[:-1], corners[1:])):
            if i == k:
                wale = len(out) - 1
            m = 1 if i == k else max(1, int(np.floor((b - a) / spacing + 0.5)))
            out += [a + (b - a) * j / m for j in range(1, m + 1)]
        P = np.array([_point_at(seq, s, x) for x in out])
        if wale > 0 and float(before @ (P[1] - P[0])) <= 0:
            continue
        if wale < len(out) - 2 and float(after @ (P[-2] - P[-1])) <= 0:
            continue
        return np.asarray(out), wale
    return None


def _bent_ends(b: _Builder, bottom: list[int], top: list[int], right: Run,
               left: Run) -> tuple[list[int], list[int]]:
    """A strip's course lines (both left to right) lengthened along its bent end sides (see
    side_positions): ``right`` runs from the bottom's last vertex to the top's, ``left`` from
    the top's first to the bottom's."""
    cut = b.cut
    xyz = b.xyz()
    for side, at_right in ((right, True), (left, False)):
        seq = cut.V[side.vertices]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seq, axis=0), axis=1))])
        if at_right:
            ends = (bottom[-1], top[-1])
            before, after = xyz[bottom[-1]] - xyz[bottom[-2]], xyz[top[-1]] - xyz[top[-2]]
        else:
            ends = (top[0], bottom[0])
            before, after = xyz[top[0]] - xyz[top[1]], xyz[bottom[0]] - xyz[bottom[1]]
        found = side_positions(seq, s, cut.t[side.vertices], CREASE_TOL * b.unit, b.unit,
                               b.spacing, before, after)
        if found is None:
            continue
        positions, k = found
        b.mark_at(side.vertices, False, positions[1:-1])
        ids = b.course(side.vertices, False)
        if len(ids) != len(positions) or (ids[0], ids[-1]) != ends:
            continue                       # (crowded vertices merged: the side stays one edge)
        if at_right:
            bottom, top = bottom + ids[1:k + 1], top + ids[k + 1:-1][::-1]
        else:
            top, bottom = ids[1:k + 1][::-1] + top, ids[k + 1:-1] + bottom
        xyz = b.xyz()
    return bottom, top


def _two_strips(c: list[Run], sides: list[int], b: _Builder, row: int) -> str:
    """One cycle B W T W B W T W: two rows side by side running opposite ways. A course edge
    between the nearest vertices of the two lower lines (or of the two upper ones, if nearer)
    cuts it into two strips, each with one rising and one falling border side; the cut is the
    bottom (top) of both, a mismatched course edge (paper 4.4) like a seam."""
    n = len(c)
    xyz_of = b.xyz

    def level_before(i: int) -> str:
        return next(c[(i - s) % n].kind for s in range(1, n + 1) if c[(i - s) % n].kind != "W")

    for i in range(n):
        if c[i].kind == "W" and i not in sides:
            b.mark(c[i].vertices, False)
    rising = sorted(i for i in sides if level_before(i) == "B")
    falling = sorted(i for i in sides if level_before(i) == "T")

    def between(start: int, stop: int) -> list[Run]:
        return [c[i % n] for i in range(start + 1, stop if stop > start else stop + n)]

    # the two lower and two upper lines, each as coarse vertices in the band's direction
    lows, highs = [], []
    for r in rising:
        f_before = max((f for f in falling if f < r), default=max(falling))
        f_after = min((f for f in falling if f > r), default=min(falling))
        lows.append(b.course(_line(between(f_before, r)), False))
        highs.append(b.course(_line(between(r, f_after)), False))
    xyz = xyz_of()

    def nearest(u: list[int], v: list[int]) -> tuple[int, int, float]:
        d2 = ((xyz[u][:, None, :] - xyz[v][None, :, :]) ** 2).sum(axis=2)
        i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
        return int(i), int(j), float(d2[i, j])

    il, jl, dl = nearest(lows[0], lows[1])
    iu, ju, du = nearest(highs[0], highs[1])
    if dl <= du:       # strip k: lower line = other lower's head, the cut, own lower's tail
        bottoms = [lows[1][:jl + 1] + lows[0][il:], lows[0][:il + 1] + lows[1][jl:]]
        tops = [highs[0], highs[1]]
    else:              # the same with the upper lines (traversed the other way)
        bottoms = [lows[0], lows[1]]
        tops = [highs[0][:iu + 1] + highs[1][ju:], highs[1][:ju + 1] + highs[0][iu:]]
    for k in range(2):
        if len(bottoms[k]) < 2 or len(tops[k]) < 2:
            raise RemeshError("a course line too short for one face", element=f"row {row}")
        if k:
            b.new_row()
        b.add(rows.strip(bottoms[k], tops[k][::-1], xyz))
    return "two strips (mismatched cut)"


def _open_fan(band: Band, c: list[Run], b: _Builder, row: int) -> str:
    """One course line and the border: the row ends at (or starts from) the border point
    where the time function peaks (bottoms out); the border on either side is a wale edge."""
    cut = b.cut
    n = len(c)
    i = next(k for k in range(n) if c[k].kind != "W")
    line_run = c[i]
    border = np.concatenate([c[(i + s) % n].vertices[:-1] for s in range(1, n)]
                            + [c[(i - 1) % n].vertices[-1:]])
    up = line_run.kind == "B"
    apex = int(border[np.argmax(cut.t[border]) if up else np.argmin(cut.t[border])])
    b.coarse[apex] = True                 # (the line's vertices are those the band below set)
    line = b.course(line_run.vertices, False)
    if up:
        faces = [([line[k], line[k + 1], apex], 1) for k in range(len(line) - 1)]
    else:
        faces = [([apex, line[k], line[k + 1]], 0) for k in range(len(line) - 1)]
    b.add(faces)
    return "fan to the border" if up else "fan from the border"


def _time_function(Uf: np.ndarray, Tf: np.ndarray, parent_f: np.ndarray,
                   loops: list[np.ndarray], sources: np.ndarray,
                   groups: list[tuple[np.ndarray, float]], params, height: float, frame: Frame,
                   path: str | None) -> tuple[np.ndarray, list[int], list[str]]:
    """((n,) the time function on the subdivided mesh Uf (n, 3), Tf (m, 3) (parent_f: the
    input face of each triangle), the holes (indices into loops), notes): the seeds' timed
    geodesic distance, run across the holes, with the nearly level borders made level.
    Refuses NaN (a degenerate mesh) and faces no seed reaches."""
    notes = []
    interrupt.check()
    log.debug("time function: the heat method on %d vertices", len(Uf))
    t, timed = _solved(lambda: timed_distance(Uf, Tf, groups, float(params.smoothing),
                                              height), path)
    notes += [f"seed {i}: time {frame.scale * v:.4g} ({v / height:.0f} rows)"
              for i, v in timed]
    if not np.isfinite(t).all():
        missed = np.unique(parent_f[~np.isfinite(t[Tf]).any(axis=1)])
        if np.isnan(t).any():
            raise RemeshError("the time function came out NaN on "
                              f"{len(missed)} face(s): the mesh is too degenerate there",
                              faces=missed.tolist(), path=path, element=f"face {missed[0]}",
                              fix="repair the faces (slivers, folds) there")
        raise RemeshError(f"{len(missed)} face(s) lie on pieces that no seed reaches",
                          faces=missed.tolist(), path=path, element=f"face {missed[0]}",
                          fix="add a seed on every piece (lowest seeds take one per piece)")
    seeded = np.zeros(len(Uf), bool)
    seeded[sources] = True
    t, holes = _solved(lambda: across_holes(Uf, Tf, t, loops, seeded, groups,
                                            float(params.smoothing), height), path)
    if holes:
        notes.append(f"{len(holes)} hole(s) the rows pass on both sides of (an eye slot, a "
                     "button hole): the rows run across them as if closed, bound off below "
                     "each and cast on above, each made to cross whole course lines")
    t, leveled = _solved(lambda: level_borders(Uf, Tf, t, loops, sources, height, holes),
                         path)
    if leveled:
        notes.append(f"{leveled} nearly level border loop(s) made course lines (the time "
                     "function corrected harmonically between them and the seeds)")
    return t, holes, notes


def _rows(cut, width: float, unit: float, corner_angle: float, parent_f: np.ndarray
          ) -> tuple[_Builder, list[Band], dict[str, int]]:
    """(the builder holding every row's faces, the bands, the count of each kind of row): one
    row of faces a band, from the bottom up."""
    builder = _Builder(cut, width, unit)
    builder.corner_angle = corner_angle
    log.debug("bands of %d triangles", len(cut.T))
    all_bands = bands(cut)
    builder.saddles = _saddle_points(all_bands, cut)
    log.debug("rows: %d bands", len(all_bands))
    kinds: dict[str, int] = {}
    for band in all_bands:
        interrupt.check()
        _mark_upper_lines(band, builder)
        builder.new_row()
        kind = _mesh_band(band, builder, builder.row, parent_f)
        kinds[kind] = kinds.get(kind, 0) + 1
    return builder, all_bands, kinds


def remesh(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray, params,
           stitch_size: tuple[float, float], path: str | None = None,
           config_path: str | None = None, keys: dict | None = None) -> RemeshResult:
    """Remesh a polygon mesh (vertices (V, 3), face offsets (F+1,), corners (C,)) into a
    labelled mesh of knitting rows, faces about params.face_stitches stitches of
    ``stitch_size`` (course width, wale height) in scene units. params: the [remesh]
    parameters (a Params, or a mapping of them all); keys: parameter name -> the key its value
    came from, for refusals (``--set refine``, ``scenes.x.remesh.refine``)."""
    params = STAGE.params(params)
    V = np.asarray(vertices, np.float64)
    T, parent, flipped = prepare(V, np.asarray(offsets, np.int64), np.asarray(corners, np.int64),
                                 path)
    on_faces = np.unique(T)
    if len(on_faces) < len(V):            # vertices of no face: left out (seed ids still work)
        remap = np.full(len(V), -1, np.int64)
        remap[on_faces] = np.arange(len(on_faces))
        params = dataclasses.replace(params, seeds=tuple(
            _remapped_seed(s, remap, config_path, i) for i, s in enumerate(params.seeds)))
        V, T = V[on_faces], remap[T]
    frame = unit_frame(V, path)
    U = frame.to_unit(V)
    check_areas(U, T, parent, path)
    notes = [f"flipped {flipped} face(s) to one front side"] if flipped else []
    across, up = params.face_stitches
    width, height = across * stitch_size[0], up * stitch_size[1]
    diagonal = frame.scale * float(np.linalg.norm(np.ptp(U, axis=0)))
    check_face_size(width, height, diagonal, config_path)     # before anything is allocated
    width, height, unit = width / frame.scale, height / frame.scale, stitch_size[0] / frame.scale
    refine_by = float(params.refine)
    bound = check_refined_size(U, T, min(width, height), refine_by, config_path,
                               (keys or {}).get("refine", "remesh.refine"))
    log.debug("subdividing %d triangles (at most %d)", len(T), bound)
    Uf, Tf, parent_f = refine(U, T, parent, min(width, height) / refine_by)
    notes.append(f"{len(T)} triangles, {len(Tf)} after subdivision")
    offs, cors, topo = _triangle_topology(Tf, len(Uf))
    loops = [vs for vs, _ in boundary_loops(offs, cors, topo)]
    piece = _pieces(Tf, len(Uf))
    loop_piece = np.array([piece[lp[0]] for lp in loops], np.int64)
    sources, seed_notes, groups = source_vertices(params.seeds, Uf, loops, piece,
                                                  loop_piece, len(V), config_path, frame=frame,
                                                  corner_angle=float(params.corner_angle))
    notes += seed_notes
    groups = relative_times(groups, float(np.linalg.norm(np.ptp(Uf, axis=0))), frame.scale,
                            config_path)
    t, holes, time_notes = _time_function(Uf, Tf, parent_f, loops, sources, groups, params,
                                          height, frame, path)
    notes += time_notes
    levels = course_levels(t, loops, sources, height, holes)
    log.debug("cutting along %d course lines", len(levels))
    cut = level_cut.cut_levels(Uf, Tf, t, levels, EPS * height)
    builder, all_bands, kinds = _rows(cut, width, unit, float(params.corner_angle), parent_f)
    mesh = _assemble(builder, path, frame)
    n_mis = int(np.count_nonzero(mesh.edge_flags & FLAG_MISMATCH))
    sizes = np.diff(mesh.face_offsets)
    notes.append(f"{len(levels)} course lines, {len(all_bands)} bands, {builder.row + 1} rows ("
                 + ", ".join(f"{v} {k}" for k, v in sorted(kinds.items())) + f"); "
                 f"{mesh.n_faces} faces ({int((sizes == 4).sum())} quads, "
                 f"{int((sizes == 3).sum())} triangles, {int((sizes > 4).sum())} larger)"
                 + (f"; {n_mis} mismatched course edges (paper 4.4)" if n_mis else ""))
    report = {"levels": len(levels), "rows": builder.row + 1, "row_kinds": kinds,
              "faces": int(mesh.n_faces), "mismatched": n_mis, "fine_triangles": len(Tf)}
    return RemeshResult(mesh, t[:len(V)] * frame.scale, notes, report)   # (V: on faces)


def check_face_size(width: float, height: float, diagonal: float,
                    config_path: str | None = None) -> None:
    """ConfigError on key stitch_size for faces (width x height, scene units) that are not
    finite and positive, or that would put more than MAX_FACES_ACROSS faces across the mesh
    (its ``diagonal``), or that are more than MAX_FACES_ACROSS times its diagonal: a stitch
    size in the wrong units either way."""
    if not (np.isfinite(width) and np.isfinite(height) and width > 0 and height > 0):
        raise ConfigError(f"faces of {width:.4g} x {height:.4g}: the stitch size must be "
                          "finite and positive", path=config_path, element="key stitch_size",
                          fix="give a course width and a wale height, e.g. 0.006 0.005")
    if diagonal / min(width, height) > MAX_FACES_ACROSS:
        raise ConfigError(f"faces of {width:.4g} x {height:.4g} would put more than "
                          f"{MAX_FACES_ACROSS} faces across this mesh (its diagonal is "
                          f"{diagonal:.4g})", path=config_path, element="key stitch_size",
                          fix="check the stitch size against the mesh's units, or raise "
                              "face_stitches")
    if min(width, height) / diagonal > MAX_FACES_ACROSS:
        raise ConfigError(f"faces of {width:.4g} x {height:.4g} are more than "
                          f"{MAX_FACES_ACROSS} times this mesh's diagonal ({diagonal:.4g})",
                          path=config_path, element="key stitch_size",
                          fix="check the stitch size against the mesh's units")


def _solved(solve, path: str | None):
    """solve() with a singular sparse system (scipy's RuntimeError) refused as a RemeshError
    instead of a traceback."""
    try:
        return solve()
    except RuntimeError as err:
        raise RemeshError(f"the time function cannot be solved on this mesh ({err})",
                          path=path, element="the time function",
                          fix="repair degenerate faces (slivers, folds, coincident vertices)"
                              " or seed elsewhere") from err


def _remapped_seed(seed: dict, remap: np.ndarray, config_path, i: int) -> dict:
    """A seed's vertex ids in the mesh without its unused vertices."""
    if "vertices" not in seed:
        return seed
    ids = [int(v) for v in seed["vertices"]]
    bad = [v for v in ids if v >= len(remap) or remap[v] < 0]
    if bad:
        raise ConfigError(f"vertex {bad[0]} is on no face (or does not exist)", path=config_path,
                          element=f"key remesh.seeds[{i}].vertices",
                          fix="seed with vertices of the mesh's faces")
    return dict(seed, vertices=[int(remap[v]) for v in ids])


def _assemble(b: _Builder, path, frame: Frame) -> KnitMesh:
    """The labelled mesh of the faces made (in scene units, from the unit ``frame``): coarse
    vertices renumbered, edges, labels, rows."""
    used = np.unique(np.concatenate([np.asarray(f, np.int64) for f, _ in b.faces]))
    xyz = b.xyz()
    new_id = np.full(len(xyz), -1, np.int64)
    new_id[used] = np.arange(len(used))
    sizes = np.array([len(f) for f, _ in b.faces], np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    corners = new_id[np.concatenate([np.asarray(f, np.int64) for f, _ in b.faces])]
    bottom = np.array([k for _, k in b.faces], np.int64)
    for f, (verts, _) in enumerate(b.faces):
        if len(set(verts)) != len(verts):
            raise RemeshError(f"face {f} of row {b.face_row[f]} would pass a vertex twice: its "
                              "course lines are too short for the faces asked",
                              path=path, element=f"row {b.face_row[f]}",
                              fix="use smaller faces (face_stitches) or raise refine")
    try:
        topo = build_edges(offsets, corners, len(used), path=path)
    except MeshError as err:
        raise RemeshError(f"the rows overlap: {err.message}", path=path, element=err.element,
                          fix="raise smoothing or seed elsewhere") from err
    pinched = non_manifold_vertices(offsets, corners, topo, len(used))
    if len(pinched):
        v = int(pinched[0])
        rows_at = sorted({b.face_row[f] for f in
                          np.searchsorted(offsets, np.flatnonzero(corners == v), side="right") - 1})
        raise RemeshError(f"{len(pinched)} vertices where rows {rows_at} touch at a point only",
                          path=path, element="vertex at "
                          f"{np.round(frame.to_scene(xyz[used[v]]), 6).tolist()}",
                          fix="raise smoothing or seed elsewhere")
    bad = misoriented_edges(offsets, corners, topo)
    if len(bad):
        raise RemeshError(f"{len(bad)} edges are crossed the same way by both faces: rows fold",
                          path=path, element=f"edge {int(bad[0])}",
                          fix="raise smoothing or seed elsewhere")
    slot_face = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(corners)) - offsets[slot_face]
    wale_slot = (local == bottom[slot_face]) | (local == sizes[slot_face] - 1)
    label = np.zeros(len(topo.edges), np.int8)
    wale = np.zeros(len(topo.edges), np.int64)
    course = np.zeros(len(topo.edges), np.int64)
    np.add.at(wale, topo.face_edges[wale_slot], 1)
    np.add.at(course, topo.face_edges[~wale_slot], 1)
    clash = np.flatnonzero((wale > 0) & (course > 0))
    if len(clash):
        e = int(clash[0])
        raise RemeshError(f"edge {e} is a wale edge of one face and a course edge of the other",
                          path=path, element=f"edge {e}", fix="raise smoothing or seed elsewhere")
    label[wale > 0] = EDGE_WALE
    label[course > 0] = EDGE_COURSE
    mesh = KnitMesh(vertices=frame.to_scene(xyz[used]), face_offsets=offsets, face_vertices=corners,
                    edges=topo.edges, edge_faces=topo.edge_faces, face_edges=topo.face_edges,
                    edge_label=label, edge_flags=np.zeros(len(topo.edges), np.uint8),
                    face_row=np.asarray(b.face_row, np.int32),
                    face_bottom_count=bottom.astype(np.int32))
    mesh.edge_flags[mesh.mismatched_edges()] |= FLAG_MISMATCH
    return mesh
