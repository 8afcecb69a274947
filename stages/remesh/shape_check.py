"""How far the knitted surface strays from the input (issue 29, item 5): arrays in, a ShapeCheck
out, no I/O.

The surface measured is a proxy of tessellate's stitch mesh built from the labelled mesh alone:
each labelled face flattened into its best-fit plane (numerics.mvc, as tessellate does), its
outline fanned from the mean of its corners, each fan triangle cut into a barycentric grid at
most a stitch (the smaller side of the stitch size) apart, and every grid point placed in 3-D
by its mean value coordinates over the face's corners: the map tessellate places its interior
stitch vertices with (its edge vertices are the same map on the outline, where mean value
coordinates are linear). So the proxy is a piecewise flat surface of stitch-sized triangles on
the same smooth patch as the stitch vertices. Its bias: (1) where tessellate's Coons points of
a face fall outside the flattened outline (a non-convex face; tessellate refuses those beyond
placement.REACH) the stitch mesh reaches farther than the proxy, so the proxy can read low
there; a face whose proxy points leave its corners' box by more than REACH x its diagonal
(tessellate refuses it), or a face with no area, is measured as its flat fan instead; (2) the
stitch mesh's own triangles join points of that patch a stitch apart, as the proxy's do, but
not the same points, which moves the reading by at most the patch's sagitta over a stitch (a
stitch squared over 8 x the patch's radius of curvature: under 0.1 % of the diagonal wherever
the patch bends less sharply than the input); (3) mesh-relax later moves the stitch vertices
onto the labelled mesh's Catmull-Clark surface, which is smoother again and shrinks convex
parts (garment_suite_bench measures the relaxed mesh 1.2 to 1.5 times farther off): this check
does not measure that.

The distance is the two-sided Hausdorff distance, by branch and bound
(numerics.surface_distance.farthest_point): each surface's triangles cut into cells at most
diagonal / START on a side, whose corners are measured exactly against the other's nearest
triangles (found by a k-d tree of its samples diagonal / TREE_SAMPLES apart); the cells that
may hold the farthest point split in four until it is known to diagonal / PRECISION (0.1 %) or
12 rounds, at most 10,000 cells a round (the cells dropped count in the bound reported: the
true distance lies in [distance, distance + bound]). Each corner's distance is exact to the
triangles of its 4 nearest tree samples, so it can read high, never low, where its nearest
triangle is not among them (on the garment suite by at most 0.13 % of the diagonal, two flat
sheets, against 8 samples; 8 cost twice the time at 50k triangles). Cost at 50k input
triangles: 1.5-2.8 s on a 2-core machine at load 4. Where the distance passes TOLERANCE of the
input's bounding-box diagonal, the place is named (input vertex, face and position) with the
feature there that is small against the faces: a sharp edge (faces turning by more than
SHARP_DEGREES), the radius of curvature (edge normal curvature 2 |n_i . (x_j - x_i)| / |x_j -
x_i|^2 over the input's edges near it, vertex normals area weighted) or the distance across to
the input's other side (along the normal, both ways: a wall's thickness or a gap's width), and
the stitch size that would keep the shape within TOLERANCE.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from stitchmesh.numerics.mvc import (DegeneratePolygonError, mean_value_coordinates_batched,
                                     polygon_plane_coordinates_batched)
from stitchmesh.numerics.surface_distance import Farthest, farthest_point, sampled
from stitchmesh.stages.remesh.kernel import Frame, unit_frame
from stitchmesh.stages.tessellate.placement import REACH

TOLERANCE = 0.01          # of the input's bounding-box diagonal
START = 60                # the cells start at most diagonal / this on a side ...
PRECISION = 1000          # ... and are split until the distance is known to diagonal / this
TREE_SAMPLES = 100        # the nearest triangles are found among samples diagonal / this apart
SHARP_DEGREES = 30.0      # input faces turning by more than this across an edge: a sharp edge
MARGIN = 0.9              # the suggested stitch size aims at this share of the tolerance


@dataclass(frozen=True)
class ShapeCheck:
    """The shape check of one remesh. Lengths in scene units.

    distance: the two-sided Hausdorff distance between the input and the proxy; bound: the
    true distance is within this of it (see farthest_point); diagonal: the input's
    bounding-box diagonal; side: "input" where the input's farthest point from the stitches
    is the larger, "stitches" where the stitches' farthest point from the input is; face: the
    input face there; point (3,): the input's point there; far (3,): the proxy's point at the
    other end of the distance; vertex: the input vertex of the feature, at vertex_point (3,);
    feature: "sharp edge", "radius" or
    "across"; feature_size: its radius or distance across (the turn in degrees for a sharp
    edge); face_size: (width, height) of a labelled face; stitch_size: (width, height);
    suggested: (width, height) of a stitch size that keeps the shape within TOLERANCE
    (estimated, see suggested_size)."""

    distance: float
    bound: float
    diagonal: float
    side: str
    vertex: int
    face: int
    point: np.ndarray
    far: np.ndarray
    vertex_point: np.ndarray
    feature: str
    feature_size: float
    face_size: tuple[float, float]
    stitch_size: tuple[float, float]
    suggested: tuple[float, float]

    @property
    def ratio(self) -> float:
        return self.distance / self.diagonal

    @property
    def over(self) -> bool:
        return self.distance > TOLERANCE * self.diagonal

    def record(self) -> dict:
        """The figures as plain JSON types (the output file's attribute)."""
        return {"hausdorff": self.distance, "bound": self.bound, "diagonal": self.diagonal,
                "ratio": self.ratio, "tolerance": TOLERANCE, "over": self.over,
                "side": self.side, "vertex": self.vertex, "face": self.face,
                "point": [float(x) for x in self.point], "far": [float(x) for x in self.far],
                "vertex_point": [float(x) for x in self.vertex_point],
                "feature": self.feature,
                "feature_size": self.feature_size if np.isfinite(self.feature_size) else None,
                "stitch_size": list(self.stitch_size), "suggested_stitch_size":
                list(self.suggested), "proxy": "labelled faces at stitch size, placed by mean "
                "value coordinates as tessellate places stitches"}

    def message(self, units: str = "") -> str:
        """One line naming the place, the feature and the fix."""
        u = f" {units}" if units else ""
        at = ", ".join(f"{x:.4g}" for x in self.point)
        at_v = ", ".join(f"{x:.4g}" for x in self.vertex_point)
        sw, sh = self.stitch_size
        fw, fh = self.face_size
        faces = f"labelled faces of {fw:.3g} x {fh:.3g}{u} (stitch {sw:.3g} x {sh:.3g}{u})"
        if self.feature == "sharp edge":
            why = (f"the input has a sharp edge near vertex {self.vertex} at ({at_v}) (its "
                   f"faces turn by "
                   f"{self.feature_size:.0f} degrees), which {faces} cut across")
        else:
            what = ("bends with a radius of" if self.feature == "radius"
                    else "is, along its normal, this far across to its other side:")
            under = ("under a stitch, for" if self.feature_size < min(sw, sh) else
                     "under a face, for" if self.feature_size < max(fw, fh) else "too tight for")
            why = (f"the input near vertex {self.vertex} at ({at_v}) {what} "
                   f"{self.feature_size:.3g}{u}, {under} {faces}")
        which = ("the input lies {} from the stitch surface" if self.side == "input" else
                 "the stitch surface lies {} from the input")
        amount = (f"{100 * self.ratio:.2f} % of the bounding-box diagonal ({self.distance:.3g}"
                  f"{u}, known to +{self.bound:.2g}{u})")
        return (f"shape: {which.format(amount)} at input face {self.face} ({at}), over "
                f"{100 * TOLERANCE:g} %: {why}: a smaller stitch_size (at most about "
                f"{self.suggested[0]:.2g} x {self.suggested[1]:.2g}{u}) or smaller face_stitches "
                f"keeps the shape within {100 * TOLERANCE:g} %")


# ---------------------------------------------------------------- the proxy

def _grid(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a (g,), b (g,)) barycentric grid coordinates i/m, j/m with i + j <= m and (t, 3) its
    triangles."""
    i, j = np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij")
    keep = i + j <= m
    index = np.full((m + 1, m + 1), -1, np.int64)
    index[keep] = np.arange(int(keep.sum()))
    up = [(index[a, b], index[a + 1, b], index[a, b + 1])
          for a in range(m) for b in range(m - a)]
    down = [(index[a + 1, b], index[a + 1, b + 1], index[a, b + 1])
            for a in range(m) for b in range(m - a - 1)]
    return i[keep] / m, j[keep] / m, np.array(up + down, np.int64).reshape(-1, 3)


def _plane_corners(P3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((f, n, 2) the corners of the polygons P3 (f, n, 3) in their best-fit planes, (f,) bool
    the degenerate ones (no area, or a first edge of no length): those get a regular n-gon
    as wide as their corners' box instead, so that their grid is defined (their proxy is the
    flat fan)."""
    bad = np.zeros(len(P3), bool)
    while True:
        good = np.flatnonzero(~bad)
        try:
            P2 = np.zeros(P3.shape[:2] + (2,))
            P2[good] = polygon_plane_coordinates_batched(P3[good])
            break
        except DegeneratePolygonError as err:
            bad[good[err.index]] = True
    n = P3.shape[1]
    a = 2 * np.pi * np.arange(n) / n
    width = np.linalg.norm(np.ptp(P3[bad], axis=1), axis=1)                 # (b,)
    P2[bad] = 0.5 * width[:, None, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    return P2, bad


def stitch_proxy(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                 spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The proxy of the stitch surface (module docstring): ((p, 3) points, (t, 3) triangles,
    (t,) the labelled face of each) for the labelled mesh (vertices (V, 3), offsets (F+1,),
    corners (C,)), triangles at most ``spacing`` on a side in the faces' planes."""
    sizes = np.diff(offsets)
    pts, tris, owner, base = [], [], [], 0
    for n in np.unique(sizes):
        faces = np.flatnonzero(sizes == n)
        idx = offsets[faces][:, None] + np.arange(n)[None, :]
        P3 = vertices[corners[idx]]                                     # (f, n, 3)
        P2, flat = _plane_corners(P3)                                   # (f, n, 2), (f,)
        centre = P2.mean(axis=1)
        nxt = np.roll(P2, -1, axis=1)
        reach = max(float(np.linalg.norm(P2 - centre[:, None], axis=2).max()),
                    float(np.linalg.norm(nxt - P2, axis=2).max()))
        m = max(1, int(np.ceil(reach / spacing)))
        a, b, grid_t = _grid(m)
        C3 = P3.mean(axis=1)
        lo, hi = P3.min(axis=1), P3.max(axis=1)
        slack = REACH * np.linalg.norm(hi - lo, axis=1)                   # (f,)
        placed = []
        for k in range(n):                 # fan triangle (centre, corner k, corner k + 1)
            X = (centre[:, None, :] + a[None, :, None] * (P2[:, k] - centre)[:, None, :]
                 + b[None, :, None] * (nxt[:, k] - centre)[:, None, :])   # (f, g, 2)
            L = (C3[:, None, :] + a[None, :, None] * (P3[:, k] - C3)[:, None, :]
                 + b[None, :, None] * (P3[:, (k + 1) % n] - C3)[:, None, :])
            Y = L.copy()                   # on the outline (a + b = 1): linear, as MVC is
            inner = np.flatnonzero(a + b < 1 - 1e-12)
            w = mean_value_coordinates_batched(np.repeat(P2, len(inner), axis=0),
                                               X[:, inner].reshape(-1, 2))   # (f g', n)
            Y[:, inner] = np.einsum("qn,qnd->qd", w, np.repeat(P3, len(inner), axis=0)
                                    ).reshape(len(faces), len(inner), 3)
            placed.append((Y, L))
        out = np.zeros(len(faces))
        for Y, _ in placed:
            gap = (np.maximum(lo[:, None] - Y, 0) + np.maximum(Y - hi[:, None], 0))
            out = np.maximum(out, np.linalg.norm(gap, axis=2).max(axis=1))
        stray = (out > slack) | flat               # tessellate refuses these: flat fan instead
        for Y, L in placed:
            Y = np.where(stray[:, None, None], L, Y).reshape(-1, 3)
            pts.append(Y)
            tris.append((grid_t[None, :, :] + base + len(a) * np.arange(len(faces))[:, None, None]
                         ).reshape(-1, 3))
            owner.append(np.repeat(faces, len(grid_t)))
            base += len(Y)
    return np.concatenate(pts), np.concatenate(tris), np.concatenate(owner)


# ---------------------------------------------------------------- the feature

def vertex_normals(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(n, 3) unit area-weighted vertex normals of the triangles T (m, 3) over V (n, 3)."""
    fn = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    N = np.zeros_like(V)
    for c in range(3):
        np.add.at(N, T[:, c], fn)
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)


def _near_edges(V: np.ndarray, T: np.ndarray, point: np.ndarray, radius: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """((e, 2) the directed half-edges of T with a vertex within ``radius`` of ``point``, (e,)
    each one's triangle)."""
    near = np.linalg.norm(V - point, axis=1) <= radius
    E = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    tri = np.tile(np.arange(len(T)), 3)
    keep = near[E[:, 0]] | near[E[:, 1]]
    return E[keep], tri[keep]


def sharpest_edge(V: np.ndarray, T: np.ndarray, point: np.ndarray, radius: float
                  ) -> tuple[float, int]:
    """(the largest turn in degrees between the two triangles of an edge near ``point``
    (within ``radius``), the vertex of that edge nearest ``point``); (0, -1) with none."""
    E, tri = _near_edges(V, T, point, radius)
    if not len(E):
        return 0.0, -1
    fn = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    key = np.sort(E, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, tri = key[order], tri[order]
    pair = np.flatnonzero((key[1:] == key[:-1]).all(axis=1))      # interior edges: 2 triangles
    if not len(pair):
        return 0.0, -1
    cos = np.einsum("ij,ij->i", fn[tri[pair]], fn[tri[pair + 1]])
    turn = np.degrees(np.arccos(np.clip(np.abs(cos), -1.0, 1.0)))   # orientation-blind
    i = int(np.argmax(turn))
    ends = key[pair[i]]
    v = int(ends[np.argmin(np.linalg.norm(V[ends] - point, axis=1))])
    return float(turn[i]), v


def curvature_radius(V: np.ndarray, T: np.ndarray, normals: np.ndarray, point: np.ndarray,
                     radius: float) -> tuple[float, int]:
    """(the smallest radius of curvature of the input's edges near ``point`` (within
    ``radius``): 1 / max 2 |n_i . (x_j - x_i)| / |x_j - x_i|^2, which is exact on a sphere
    with exact normals; the vertex i where); (inf, -1) on a flat patch or with no edge."""
    E, _ = _near_edges(V, T, point, radius)
    if not len(E):
        return np.inf, -1
    d = V[E[:, 1]] - V[E[:, 0]]
    length2 = np.einsum("ij,ij->i", d, d)
    kappa = 2 * np.abs(np.einsum("ij,ij->i", normals[E[:, 0]], d)) / np.maximum(length2, 1e-300)
    i = int(np.argmax(kappa))
    return (1.0 / kappa[i] if kappa[i] > 0 else np.inf), int(E[i, 0])


def distance_across(V: np.ndarray, T: np.ndarray, point: np.ndarray, normal: np.ndarray,
                    skip: float) -> float:
    """The distance from ``point`` along +-``normal`` (unit) to the first other crossing of the
    triangles T (Moller-Trumbore over all of them), ignoring crossings nearer than ``skip``;
    inf where the line meets nothing else."""
    A, B, C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    e1, e2 = B - A, C - A
    h = np.cross(normal, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = point - A
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * (q @ normal)
    t = inv * np.einsum("ij,ij->i", e2, q)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (np.abs(t) > skip)
    return float(np.abs(t[hit]).min()) if hit.any() else np.inf


# ---------------------------------------------------------------- the check

def suggested_size(stitch: tuple[float, float], ratio: float, linear: bool
                   ) -> tuple[float, float]:
    """The stitch size scaled to bring the distance (``ratio`` of the diagonal) to MARGIN x
    TOLERANCE: the faces' chord error grows with the face size for a sharp edge or a feature
    under a face (``linear``) and with its square on a smooth bend wider than a face (the
    sagitta w^2 / 8R). An estimate: remeshing moves the course lines too."""
    k = min(1.0, MARGIN * TOLERANCE / ratio)
    k = k if linear else np.sqrt(k)
    return tuple(float(s * k) for s in stitch)      # rounded to 2 digits in scene units


def check_shape(V: np.ndarray, T: np.ndarray, parent: np.ndarray, lm_vertices: np.ndarray,
                lm_offsets: np.ndarray, lm_corners: np.ndarray,
                stitch_size: tuple[float, float], face_stitches: tuple[int, int]
                ) -> ShapeCheck:
    """The shape check of a remesh: the input's triangles T (m, 3) over V (n, 3) (consistently
    oriented or not), parent (m,) each one's input face; the labelled mesh (lm_vertices (L,
    3), lm_offsets (F+1,), lm_corners (C,)); stitch_size (width, height) in scene units;
    face_stitches (across, up): a labelled face's size in stitches."""
    frame = unit_frame(V[np.unique(T)])       # the work in the unit frame: any scale works
    scale = frame.scale
    V, lm_vertices = frame.to_unit(V), frame.to_unit(lm_vertices)
    size = (stitch_size[0] / scale, stitch_size[1] / scale)
    diagonal = float(np.linalg.norm(np.ptp(V[np.unique(T)], axis=0)))
    PV, PT, _ = stitch_proxy(lm_vertices, lm_offsets, lm_corners, min(size))
    start, tol, tree = diagonal / START, diagonal / PRECISION, diagonal / TREE_SAMPLES
    from_input = farthest_point(V, T, sampled(PV, PT, tree), tol, start)
    from_proxy = farthest_point(PV, PT, sampled(V, T, tree), tol, start)
    if from_input.distance >= from_proxy.distance:
        side, far = "input", from_input
        point, tri, other = far.point, far.triangle, far.nearest
    else:
        side, far = "stitches", from_proxy
        point, tri, other = far.nearest, far.nearest_triangle, far.point
    face_size = (face_stitches[0] * size[0], face_stitches[1] * size[1])
    unit = _named(V, T, parent, far, side, point, tri, other, diagonal, face_size, size)
    return _to_scene(unit, frame, tuple(float(s) for s in stitch_size))


def _to_scene(c: ShapeCheck, frame: Frame, stitch: tuple[float, float]) -> ShapeCheck:
    """The check made in the unit ``frame`` in scene units (``stitch``: the scene's stitch
    size, as given)."""
    k = frame.scale
    length = (lambda x: x) if c.feature == "sharp edge" else (lambda x: x * k)
    return dataclasses.replace(
        c, distance=c.distance * k, bound=c.bound * k, diagonal=c.diagonal * k,
        point=frame.to_scene(c.point), far=frame.to_scene(c.far),
        vertex_point=frame.to_scene(c.vertex_point), feature_size=length(c.feature_size),
        face_size=(c.face_size[0] * k, c.face_size[1] * k), stitch_size=stitch,
        suggested=tuple(float(f"{x * k:.2g}") for x in c.suggested))


def _named(V: np.ndarray, T: np.ndarray, parent: np.ndarray, far: Farthest, side: str,
           point: np.ndarray, tri: int, other: np.ndarray, diagonal: float,
           face_size: tuple[float, float], stitch: tuple[float, float]) -> ShapeCheck:
    """The ShapeCheck with the feature at the input's ``point`` (on triangle ``tri``) named:
    looked for within half a face (or the distance, where larger) of it."""
    corners = T[tri]
    vertex = int(corners[np.argmin(np.linalg.norm(V[corners] - point, axis=1))])
    span = max(face_size)
    reach = max(0.5 * span, far.distance)
    turn, v_sharp = sharpest_edge(V, T, point, reach)
    normals = vertex_normals(V, T)
    radius, v_bend = curvature_radius(V, T, normals, point, reach)
    n = np.cross(V[corners[1]] - V[corners[0]], V[corners[2]] - V[corners[0]])
    n /= max(float(np.linalg.norm(n)), 1e-300)
    across = distance_across(V, T, point, n, 1e-6 * diagonal)
    if turn > SHARP_DEGREES:
        feature, size, vertex, linear = "sharp edge", turn, v_sharp, True
    elif radius <= 0.5 * across:
        feature, size, vertex, linear = "radius", radius, v_bend, radius < span
    else:
        feature, size, linear = "across", across, True
    ratio = far.distance / diagonal
    return ShapeCheck(far.distance, far.bound, diagonal, side, vertex, int(parent[tri]),
                      np.asarray(point, float), np.asarray(other, float),
                      np.asarray(V[vertex], float), feature, float(size),
                      face_size, stitch, suggested_size(stitch, ratio, linear))
