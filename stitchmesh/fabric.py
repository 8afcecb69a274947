"""Textile measures of a yarn-model file (yarn-gen or yarn-relax output), to hold a knitted
swatch against what real fabric does (issue 28: Munden's constants, rib pull-in, curl, contact).

Reads only the file: the yarns (``/yarns``) and the stitch mesh's topology (``face_row``, the
wale edges joining a row's faces, the course edges joining rows). The stitch mesh's vertex
positions are not used, so the measures follow the yarns wherever a relaxation moved them.
Every length is reported in mm (the file's ``units`` converted; ``unitless`` is taken as mm).

Definitions
-----------
Loops. A yarn loop is the control points of one ``point_loop`` id. Its centroid is the mean of
those points (end tangent points left out); its face is the stitch face holding most of them
(``loop_faces``); the face's row is ``face_row`` and its column the order along the row, from
the face without a left neighbour across its right wale edges (a closed row starts at its
lowest face index). A *plain* face has one bottom and one top course edge and exactly one
loop, and so do the faces across both those edges; only plain faces' loops count for spacings
and loop length. *Interior* leaves out 2 rows at the bottom and top and 2 columns at each end
of every row.

Fabric frame. PCA of all control points: the normal n is the axis of least variance; of the
other two the one best aligned with the mean step from a loop to its right neighbour is the
course axis u (signed that way), and the wale axis is v = n x u (the stitch mesh's convention:
seen from the front, wales up, courses run left to right). n points to the knit (right) side,
which is the stitch mesh's front: the side its face normals point to, where yarn-gen puts
positive ``point_offset``. The sign of n is chosen so that the points' normal coordinates
correlate positively with their ``point_offset`` (a relaxation keeps the offsets). How this
was decided: in yarn-gen's ``k`` stitch a loop's legs lie on the front (offset about +1.7
radii) and its head and feet on the back (about -1.9): the head passes behind the legs of the
loop above, which is how a knit stitch looks from the knit side (V's in front, purl bumps of
heads and sinkers behind). ``tests/test_fabric.py`` checks this on a stockinette swatch's
generated yarns, in the frame measured here.

Size and spacings, along the surface. width: median over interior rows of the length of the
path through the row's faces in column order (each at the mean of its loops' centroids), smoothed by a moving mean of 4 loops
(a whole period of 1x1 and 2x2 rib, so a rib's zigzag of knit and purl wales is averaged out
and its pull-in shows) and scaled from the path's n - 4 intervals to n (n loops); height
likewise up each interior column, smoothed over 2 rows (a period of garter and seed). Measured
along the surface, not projected on a plane, they do not shrink where a free edge rolls.
wale_spacing = width / n, course_spacing = height / rows; gauge = 100 mm / spacing.
thickness: the 5-95 percentile range of the interior curve samples' normal distance from the
plane fitted to the interior loop centroids, plus one diameter.

Loop length l: median over interior plain loops of the arc length of the uniform Catmull-Rom
curve from a loop's first control point to the next loop's first (each segment belongs to the
loop of its first control point; 8-point Gauss-Legendre quadrature of |C'(t)| per segment).
k_c = l / course_spacing, k_w = l / wale_spacing, R = k_c / k_w (Munden's dry relaxed plain
knit: 5.0, 3.8, 1.32); loop_length_over_diameter = l / d, d = 2 x median ``point_radius``.

Curl. Per edge, the signed normal offset, in diameters, of the mean of the edge's loop
centroids (first or last column for left and right, first or last row for bottom and top)
from the least-squares plane through the interior loop centroids; positive toward the knit
side. (Real stockinette: sides roll to the purl side, negative; cast-on and bind-off ends to
the knit side, positive.)

Crossings. Curve segments are sampled, sample pairs closer than 1.5 d (plus the sample
spacing) found on a spatial grid (numerics.spatial_grid.pairs_within, never all pairs), left
out where both lie on one yarn within 6 radii of arc of each other (the shorter way round a
closed yarn): so pairs of different yarns, of different loops of one yarn, or of one loop far
apart along it. Each such pair of curve segments gets its closest distance from a dense
16 x 16 sampling of both; those within 1.5 d that are local minima over the neighbouring
segment pairs (one per crossing, not every segment pair near it) are the crossings;
crossing_distance = their median distance / d.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from stitchmesh.errors import MeshError, SchemaError
from stitchmesh.numerics.yarn_contact import catmull_rom_basis as _basis
from stitchmesh.numerics.yarn_loops import loop_centroids, loop_faces  # noqa: F401 (re-exported)

UNIT_MM = {"m": 1000.0, "cm": 10.0, "mm": 1.0, "in": 25.4, "unitless": 1.0}
MIN_ROWS = MIN_COLUMNS = 5
BORDER = 2                      # rows / columns left out at each border for "interior"
CONTACT_REACH = 1.5             # diameters: centre lines closer than this cross
ARC_EXCLUSION = 6.0             # radii of arc along one yarn: closer is the same piece
COARSE_SAMPLES = 4              # per segment, for the pair search
DENSE_SAMPLES = 16              # per segment, for a segment pair's closest distance
GAUSS_T, GAUSS_W = np.polynomial.legendre.leggauss(8)
GAUSS_T, GAUSS_W = 0.5 * (GAUSS_T + 1.0), 0.5 * GAUSS_W


@dataclass(frozen=True)
class FabricMeasures:
    """A swatch's textile measures (see the module docstring); lengths in mm, gauges per
    100 mm, curl and crossing_distance in yarn diameters, k_c, k_w, R dimensionless."""

    width: float
    height: float
    thickness: float
    wale_spacing: float
    course_spacing: float
    stitches_per_10cm: float
    rows_per_10cm: float
    loop_length: float
    k_c: float
    k_w: float
    R: float
    loop_length_over_diameter: float
    curl_left: float
    curl_right: float
    curl_bottom: float
    curl_top: float
    crossing_distance: float
    crossings: int
    diameter: float

    def as_dict(self) -> dict:
        return asdict(self)


UNITS = {"width": "mm", "height": "mm", "thickness": "mm", "wale_spacing": "mm",
         "course_spacing": "mm", "stitches_per_10cm": "", "rows_per_10cm": "",
         "loop_length": "mm", "k_c": "", "k_w": "", "R": "", "loop_length_over_diameter": "",
         "curl_left": "d", "curl_right": "d", "curl_bottom": "d", "curl_top": "d",
         "crossing_distance": "d", "crossings": "", "diameter": "mm"}


def gauge_line(m: FabricMeasures) -> str:
    """``20.0 sts x 25.0 rows / 10 cm``: the gauge for the batch report."""
    return f"{m.stitches_per_10cm:.1f} sts x {m.rows_per_10cm:.1f} rows / 10 cm"


# ---------------------------------------------------------------- topology (no positions)

def _across(mesh, slot: np.ndarray, face: np.ndarray) -> np.ndarray:
    """(n,) the face on the other side of the edges of ``slot`` (n,) from ``face`` (n,); -1
    on a border."""
    ef = mesh.edge_faces[mesh.face_edges[slot]]
    return np.where(ef[:, 0] == face, ef[:, 1], ef[:, 0])


def face_neighbours(mesh) -> dict[str, np.ndarray]:
    """(F,) int64 each of the face to the ``right``/``left`` (across its wale edges) and
    ``above``/``below`` (across its only top / bottom course edge; -1 where none or several)."""
    F = mesh.n_faces
    f = np.arange(F)
    off, b = mesh.face_offsets, mesh.face_bottom_count.astype(np.int64)
    t = mesh.face_top_count()
    out = {"right": _across(mesh, off[:-1] + b, f), "left": _across(mesh, off[1:] - 1, f)}
    below = _across(mesh, off[:-1], f)
    above = _across(mesh, np.minimum(off[:-1] + b + 1, len(mesh.face_edges) - 1), f)
    out["below"] = np.where(b == 1, below, -1)
    out["above"] = np.where(t == 1, above, -1)
    return out


def face_columns(mesh, right: np.ndarray, left: np.ndarray) -> np.ndarray:
    """(F,) int64 each face's order along its row: 0 at the face without a left neighbour,
    counting across right wale edges (a closed row starts at its lowest face index)."""
    F = mesh.n_faces
    col = np.full(F, -1, np.int64)
    starts = list(np.flatnonzero(left < 0)) + list(range(F))   # open chains first, then cycles
    for s in starts:
        if col[s] >= 0:
            continue
        k, f = 0, int(s)
        while f >= 0 and col[f] < 0:
            col[f] = k
            k += 1
            f = int(right[f])
    return col


# ---------------------------------------------------------------- curves

def curve_segments(yarn_offsets: np.ndarray, yarn_closed: np.ndarray) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """((S, 4) int64 control points P[i-1], P[i], P[i+1], P[i+2] of every uniform Catmull-Rom
    segment, (S,) int64 its yarn): n segments for a closed yarn of n points, n - 3 for an open
    one (its first and last points are end tangent points)."""
    controls, yarn = [], []
    for y in range(len(yarn_offsets) - 1):
        s, e = int(yarn_offsets[y]), int(yarn_offsets[y + 1])
        n = e - s
        local = np.arange(n) if yarn_closed[y] else np.arange(1, n - 2)
        idx = (local[:, None] + np.arange(-1, 3)[None, :]) % n + s
        controls.append(idx)
        yarn.append(np.full(len(local), y, np.int64))
    if not controls:
        return np.zeros((0, 4), np.int64), np.zeros(0, np.int64)
    return np.concatenate(controls), np.concatenate(yarn)


def _basis_derivative(t: np.ndarray) -> np.ndarray:
    """(n, 4) d/dt of ``_basis``."""
    t = np.asarray(t, np.float64)[:, None]
    return 0.5 * np.hstack([-1 + 4 * t - 3 * t ** 2, -10 * t + 9 * t ** 2,
                            1 + 8 * t - 9 * t ** 2, -2 * t + 3 * t ** 2])


def segment_points(X: np.ndarray, controls: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(S, m, 3) points of segments ``controls`` (S, 4) at parameters t (m,) of X (P, 3)."""
    return np.einsum("mk,skd->smd", _basis(t), X[controls])


def segment_lengths(X: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """(S,) arc length of each segment (8-point Gauss-Legendre quadrature of |C'(t)|)."""
    d = np.einsum("mk,skd->smd", _basis_derivative(GAUSS_T), X[controls])
    return np.linalg.norm(d, axis=2) @ GAUSS_W


# ---------------------------------------------------------------- crossings

def crossing_distances(X: np.ndarray, yarn_offsets: np.ndarray, yarn_closed: np.ndarray,
                       radius: float) -> np.ndarray:
    """(K,) the closest centre-line distance of every crossing (module docstring), in the
    units of X (P, 3); radius: the yarn radius in those units."""
    controls, yarn = curve_segments(yarn_offsets, yarn_closed)
    S = len(controls)
    if S < 2:
        return np.zeros(0)
    from stitchmesh.numerics.spatial_grid import pairs_within

    lengths = segment_lengths(X, controls)
    arc_start = np.zeros(S)
    first = np.r_[True, yarn[1:] != yarn[:-1]]
    csum = np.cumsum(lengths)
    base = (csum - lengths)[first][np.cumsum(first) - 1]     # arc where each yarn starts
    arc_start = csum - lengths - base
    period = np.zeros(int(yarn.max()) + 1)
    np.add.at(period, yarn, lengths)
    period[~np.asarray(yarn_closed, bool)[:len(period)]] = 0.0

    tc = (np.arange(COARSE_SAMPLES) + 0.5) / COARSE_SAMPLES
    coarse = segment_points(X, controls, tc).reshape(-1, 3)
    seg_of = np.repeat(np.arange(S), COARSE_SAMPLES)
    along = arc_start[seg_of] + np.tile(tc, S) * lengths[seg_of]
    reach = 2.0 * CONTACT_REACH * radius
    step = float(lengths.max()) / COARSE_SAMPLES
    pairs = pairs_within(coarse, reach + step, group=yarn[seg_of], along=along, period=period,
                         exclusion=ARC_EXCLUSION * radius)
    a, b = seg_of[pairs[:, 0]], seg_of[pairs[:, 1]]
    sp = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1), axis=0)
    sp = sp[sp[:, 0] != sp[:, 1]]
    arc = (arc_start, lengths, yarn, period, ARC_EXCLUSION * radius)
    dist = _closest(X, controls, sp, arc)
    keep = dist < reach
    sp, dist = sp[keep], dist[keep]
    return dist[_local_minima(sp, dist, controls, yarn, yarn_closed, yarn_offsets)]


def _closest(X: np.ndarray, controls: np.ndarray, sp: np.ndarray, arc: tuple,
             chunk: int = 4096) -> np.ndarray:
    """(m,) the closest distance between the two segments of each pair ``sp`` (m, 2), from a
    DENSE_SAMPLES x DENSE_SAMPLES grid of parameters (t from 0 to 1 on both), leaving out
    sample pairs of one yarn within the arc exclusion (inf where nothing is left). arc:
    (arc_start (S,), lengths (S,), yarn (S,), period (Y,) closed yarn lengths or 0,
    exclusion) in the units of X."""
    arc_start, lengths, yarn, period, exclusion = arc
    t = np.linspace(0.0, 1.0, DENSE_SAMPLES)
    out = np.empty(len(sp))
    for s in range(0, len(sp), chunk):
        q = sp[s:s + chunk]
        A = segment_points(X, controls[q[:, 0]], t)
        B = segment_points(X, controls[q[:, 1]], t)
        d2 = ((A[:, :, None, :] - B[:, None, :, :]) ** 2).sum(axis=3)
        sa = arc_start[q[:, 0], None] + t[None, :] * lengths[q[:, 0], None]     # (m, T)
        sb = arc_start[q[:, 1], None] + t[None, :] * lengths[q[:, 1], None]
        gap = np.abs(sa[:, :, None] - sb[:, None, :])
        per = period[yarn[q[:, 0]]][:, None, None]
        gap = np.where(per > 0, np.minimum(gap, per - gap), gap)
        near = (yarn[q[:, 0]] == yarn[q[:, 1]])[:, None, None] & (gap <= exclusion)
        d2[near] = np.inf
        out[s:s + chunk] = np.sqrt(d2.reshape(len(q), -1).min(axis=1))
    return out


def _local_minima(sp: np.ndarray, dist: np.ndarray, controls: np.ndarray, yarn: np.ndarray,
                  yarn_closed: np.ndarray, yarn_offsets: np.ndarray) -> np.ndarray:
    """(m,) bool: segment pairs ``sp`` (m, 2) whose distance is at most that of each of the
    eight neighbouring pairs (a segment's neighbour is the next or previous one along its
    yarn; a pair not in ``sp`` counts as farther)."""
    S = len(controls)
    nxt, prv = np.arange(S) + 1, np.arange(S) - 1
    last = np.r_[yarn[1:] != yarn[:-1], True]
    first = np.r_[True, yarn[1:] != yarn[:-1]]
    closed = np.asarray(yarn_closed, bool)[yarn]
    first_of = np.flatnonzero(first)[np.cumsum(first) - 1]
    last_of = np.flatnonzero(last)[np.cumsum(first) - 1]
    nxt[last] = np.where(closed[last], first_of[last], -1)
    prv[first] = np.where(closed[first], last_of[first], -1)
    step = {-1: prv, 0: np.arange(S), 1: nxt}
    key = sp[:, 0] * S + sp[:, 1]
    order = np.argsort(key)
    skey, sdist = key[order], dist[order]
    ok = np.ones(len(sp), bool)
    for da in (-1, 0, 1):
        for db in (-1, 0, 1):
            if da == 0 and db == 0:
                continue
            na, nb = step[da][sp[:, 0]], step[db][sp[:, 1]]
            valid = (na >= 0) & (nb >= 0)
            lo, hi = np.minimum(na, nb), np.maximum(na, nb)
            k = np.where(valid, lo * S + hi, -1)
            at = np.clip(np.searchsorted(skey, k), 0, len(skey) - 1)
            found = valid & (skey[at] == k)
            ok &= ~(found & (sdist[at] < dist))
    return ok


# ---------------------------------------------------------------- the measures

def _refuse(cls, message: str, path: str | None, fix: str) -> None:
    raise cls(message, path=path, fix=fix)


def _frame(X: np.ndarray, offset: np.ndarray, course_step: np.ndarray) -> np.ndarray:
    """(3, 3) rows u (courses), v (wales), n (normal to the knit side): PCA of X (P, 3),
    n signed so that X . n grows with ``offset`` (P,), u the in-plane PCA axis best aligned
    with ``course_step`` (3,), signed along it; v = n x u."""
    C = X - X.mean(axis=0)
    _, vecs = np.linalg.eigh(C.T @ C)            # ascending variance
    n = vecs[:, 0]
    if float((C @ n) @ (offset - offset.mean())) < 0:
        n = -n
    inplane = vecs[:, 1:].T
    dots = inplane @ course_step
    u = inplane[int(np.argmax(np.abs(dots)))]
    u = u if dots[int(np.argmax(np.abs(dots)))] >= 0 else -u
    return np.stack([u, np.cross(n, u), n])


ROW_WINDOW = 4          # loops averaged along a row: a period of 1x1 and of 2x2 rib
COLUMN_WINDOW = 2       # rows averaged up a column: a period of garter and seed


def _path_length(points: np.ndarray, order: np.ndarray, group: np.ndarray,
                 groups: np.ndarray, window: int) -> tuple[float, float]:
    """(median length, median loops) over ``groups`` of the path through each group's
    ``points`` (L, 3) in ``order``, smoothed by a moving mean of ``window`` loops, scaled from
    its n - window intervals to n: the fabric's size along its surface, which follows a
    rolled edge but not the zigzag of a rib's wales (a whole period is averaged out)."""
    out, count = [], []
    for g in groups:
        idx = np.flatnonzero(group == g)
        n = len(idx)
        if n <= window + 1:
            continue
        c = points[idx[np.argsort(order[idx])]]
        kernel = np.cumsum(np.vstack([np.zeros((1, 3)), c]), axis=0)
        mean = (kernel[window:] - kernel[:-window]) / window
        length = float(np.linalg.norm(np.diff(mean, axis=0), axis=1).sum())
        out.append(length * n / (n - window))
        count.append(n)
    return (float(np.median(out)), float(np.median(count))) if out else (math.nan, math.nan)


def fabric_frame(stage_file, path: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,) in mm, frame (3, 3): rows u along courses, v along wales, n toward the
    knit side) of a yarn-model StageFile, as measure_fabric uses them."""
    lay = _layout(stage_file, path)
    return lay["origin"], lay["frame"]


def _layout(stage_file, path: str | None) -> dict:
    """What the measures share: positions X (P, 3) in mm, radius, the faces' rows, columns,
    neighbours and interior flags, the loops' faces and centroids, the plain faces, the frame.
    Refuses what measure_fabric refuses."""
    y, mesh = stage_file.yarns, stage_file.mesh
    if y is None or y.n_points == 0:
        _refuse(SchemaError, "the file holds no yarns to measure", path,
                "measure a yarn-model file (what a stage that makes or relaxes yarns writes)")
    scale = UNIT_MM[str(stage_file.attrs.get("units", "unitless"))]
    X = np.asarray(y.point_position, np.float64) * scale
    radius = float(np.median(y.point_radius)) * scale

    nb = face_neighbours(mesh)
    col = face_columns(mesh, nb["right"], nb["left"])
    row = mesh.face_row.astype(np.int64)
    n_rows = int(row.max()) + 1
    n_cols = int(col.max()) + 1
    if n_rows < MIN_ROWS or n_cols < MIN_COLUMNS:
        _refuse(MeshError, f"the stitch mesh has {n_rows} rows and {n_cols} columns; measuring "
                f"a fabric needs at least {MIN_ROWS} of each", path,
                "measure a swatch of at least 5 x 5 stitches")
    row_len = np.zeros(n_rows, np.int64)
    np.maximum.at(row_len, row, col + 1)
    interior_face = ((row >= BORDER) & (row < n_rows - BORDER) & (col >= BORDER)
                     & (col < row_len[row] - BORDER))

    # loops: centroid, face, plain
    real = y.point_face >= 0
    lf, cen, has = loop_centroids(X, y.point_loop, y.point_face)
    L = len(lf)
    loops_of_face = np.bincount(lf[has], minlength=mesh.n_faces)
    face_loop = np.full(mesh.n_faces, -1, np.int64)
    face_loop[lf[has]] = np.flatnonzero(has)
    one = loops_of_face == 1
    t_count = mesh.face_top_count()
    above, below = nb["above"], nb["below"]
    plain = (one & (mesh.face_bottom_count == 1) & (t_count == 1) & (above >= 0) & (below >= 0))
    plain &= one[np.maximum(above, 0)] & one[np.maximum(below, 0)]
    core = plain & interior_face
    if not core.any():
        _refuse(MeshError, "the stitch mesh has no interior plain stitches (one loop, one "
                "stitch below and above, 2 stitches from every border)", path,
                "measure a swatch of at least 5 x 5 plain stitches")

    # frame
    right = nb["right"]
    f_r = np.flatnonzero(plain & (right >= 0))
    f_r = f_r[plain[right[f_r]]]
    course_step = (cen[face_loop[right[f_r]]] - cen[face_loop[f_r]]).mean(axis=0)
    frame = _frame(X[real], y.point_offset[real], course_step)
    origin = X[real].mean(axis=0)
    return dict(X=X, radius=radius, nb=nb, col=col, row=row, n_rows=n_rows, n_cols=n_cols,
                row_len=row_len, interior_face=interior_face, lf=lf, L=L, cen=cen, has=has,
                face_loop=face_loop, plain=plain, core=core, frame=frame, origin=origin)


def measure_fabric(stage_file, path: str | None = None) -> FabricMeasures:
    """The measures of a yarn-model StageFile (``.yarns`` and ``.mesh``); ``path`` names the
    file in a refusal. Raises SchemaError for a file without yarns, MeshError for a stitch
    mesh of fewer than 5 rows or 5 columns or one without interior plain stitches."""
    lay = _layout(stage_file, path)
    y = stage_file.yarns
    X, radius, nb, col, row = lay["X"], lay["radius"], lay["nb"], lay["col"], lay["row"]
    n_rows, n_cols, row_len = lay["n_rows"], lay["n_cols"], lay["row_len"]
    interior_face, lf, L, cen, has = (lay["interior_face"], lay["lf"], lay["L"], lay["cen"],
                                      lay["has"])
    face_loop, plain, core = lay["face_loop"], lay["plain"], lay["core"]
    frame, origin = lay["frame"], lay["origin"]
    d = 2.0 * radius
    right, above = nb["right"], nb["above"]
    U = (cen - origin) @ frame.T                   # (L, 3) loop centroids: u, v, n

    # size along the surface, and the spacings it gives
    lrow, lcol = row[lf[has]], col[lf[has]]
    Uh = U[has]
    # one point per face: the mean of its loops' centroids (a bind-off face holds several)
    F = len(row)
    per_face = np.bincount(lf[has], minlength=F).astype(np.float64)
    face_cen = np.stack([np.bincount(lf[has], cen[has, k], minlength=F) for k in range(3)],
                        axis=1) / np.maximum(per_face, 1)[:, None]
    faces = np.flatnonzero(per_face > 0)
    width, per_row = _path_length(face_cen[faces], col[faces], row[faces],
                                  np.arange(BORDER, n_rows - BORDER), ROW_WINDOW)
    height, per_column = _path_length(face_cen[faces], row[faces], col[faces],
                                      np.arange(BORDER, n_cols - BORDER), COLUMN_WINDOW)
    wale_spacing, course_spacing = width / per_row, height / per_column

    # plane through the interior loop centroids, curl, thickness
    inner = interior_face[lf[has]]
    A = np.c_[np.ones(int(inner.sum())), Uh[inner, 0], Uh[inner, 1]]
    coef = np.linalg.lstsq(A, Uh[inner, 2], rcond=None)[0]

    def off_plane(P: np.ndarray) -> np.ndarray:
        return P[:, 2] - (coef[0] + coef[1] * P[:, 0] + coef[2] * P[:, 1])

    def curl(mask: np.ndarray) -> float:
        return float(off_plane(Uh[mask].mean(axis=0)[None])[0] / d) if mask.any() else math.nan

    lrl = row_len[lrow]
    controls, _ = curve_segments(y.yarn_offsets, y.yarn_closed)
    start_face = y.point_face[controls[:, 1]]
    inner_seg = (start_face >= 0) & interior_face[np.maximum(start_face, 0)]
    samples = segment_points(X, controls[inner_seg], np.arange(8) / 8).reshape(-1, 3)
    normal = off_plane((samples - origin) @ frame.T)
    lo, hi = np.percentile(normal, [5, 95]) if len(normal) else (math.nan, math.nan)

    # loop length
    seg_len = segment_lengths(X, controls)
    loop_len = np.bincount(y.point_loop[controls[:, 1]], seg_len, minlength=L)
    loop_length = float(np.median(loop_len[face_loop[core]]))

    cross = crossing_distances(X, y.yarn_offsets, y.yarn_closed, radius)
    k_c, k_w = loop_length / course_spacing, loop_length / wale_spacing
    return FabricMeasures(
        width=width, height=height, thickness=float(hi - lo + d),
        wale_spacing=wale_spacing, course_spacing=course_spacing,
        stitches_per_10cm=100.0 / wale_spacing, rows_per_10cm=100.0 / course_spacing,
        loop_length=loop_length, k_c=k_c, k_w=k_w, R=k_c / k_w,
        loop_length_over_diameter=loop_length / d,
        curl_left=curl(lcol == 0), curl_right=curl(lcol == lrl - 1),
        curl_bottom=curl(lrow == 0), curl_top=curl(lrow == n_rows - 1),
        crossing_distance=float(np.median(cross) / d) if len(cross) else math.nan,
        crossings=int(len(cross)), diameter=d)


def surface_gauge(stage_file) -> tuple[float, float]:
    """(stitches, rows) per 10 cm of any yarn-model file, garments and tubes too: 100 mm over
    the median distance in space between the loop centroids of a face with one loop and its
    right neighbour (stitches) or the face above (rows), both with one loop, over every such
    pair (no fabric frame, no interior: a distance along the surface, where measure_fabric's
    spacings are projections on a flat swatch's plane). NaN where no such pair exists."""
    y, mesh = stage_file.yarns, stage_file.mesh
    if y is None or y.n_points == 0:
        return math.nan, math.nan
    scale = UNIT_MM[str(stage_file.attrs.get("units", "unitless"))]
    X = np.asarray(y.point_position, np.float64) * scale
    lf, cen, has = loop_centroids(X, y.point_loop, y.point_face)
    one = np.bincount(lf[has], minlength=mesh.n_faces) == 1
    face_loop = np.full(mesh.n_faces, -1, np.int64)
    face_loop[lf[has]] = np.flatnonzero(has)
    nb = face_neighbours(mesh)

    def spacing(other: np.ndarray) -> float:
        f = np.flatnonzero(one & (other >= 0))
        f = f[one[other[f]]]
        if not len(f):
            return math.nan
        return float(np.median(np.linalg.norm(cen[face_loop[other[f]]] - cen[face_loop[f]],
                                              axis=1)))

    return 100.0 / spacing(nb["right"]), 100.0 / spacing(nb["above"])


def measure_path(path: str) -> FabricMeasures:
    """The measures of the yarn-model file at ``path`` (read and checked by
    catalog.read_checked, as the stages read their input)."""
    from stitchmesh.catalog import read_checked
    from stitchmesh.formats.hdf5 import KIND_YARN

    return measure_fabric(read_checked(path, expect=(KIND_YARN,)), path=path)
