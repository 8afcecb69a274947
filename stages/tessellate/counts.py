"""Tessellation values n: how many stitch edges each input edge is cut into (paper 5.2).

Course edges: n = max(1, round(length / course width)). Wale edges: the two wale edges of a face
share one value, so every wale edge of a row does; a row takes n = max(1, round(mean wale edge
length / wale height)). Overrides from pipeline.toml come last. Conflicts are resolved by these
rules and reported: wale edges of one row whose own lengths ask for different values, and
overrides of wale edges in one row that disagree (the largest wins).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stitchmesh.errors import ConfigError, TessellateError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_WALE, SIDE_BOTTOM, SIDE_TOP

# n above this for a single edge is refused before any arithmetic in integers
MAX_EDGE_VALUE = 1_000_000


@dataclass
class Tessellation:
    """edge_n: (E,) int64 stitch edges per input edge; row_n: (R,) int64 stitch rows per input
    row (the value of its wale edges); notes: conflicts and overrides, for the log."""

    edge_n: np.ndarray
    row_n: np.ndarray
    notes: list[str] = field(default_factory=list)


def find_edge(mesh: KnitMesh, item: dict, key: str, path: str | None) -> int:
    """Edge id named by ``{edge = id}`` or ``{vertices = [a, b]}`` (a ConfigError otherwise)."""
    if "edge" in item:
        e = item["edge"]
        if not 0 <= e < mesh.n_edges:
            raise ConfigError(f"edge {e} does not exist (the labelled mesh has {mesh.n_edges} "
                              "edges)", path=path, element=f"key {key}.edge",
                              fix="use an edge_id shown in label-edges.vtu")
        return int(e)
    a, b = sorted(int(v) for v in item["vertices"])
    lo = np.searchsorted(mesh.edges[:, 0], a, side="left")
    hi = np.searchsorted(mesh.edges[:, 0], a, side="right")
    hit = lo + np.flatnonzero(mesh.edges[lo:hi, 1] == b)
    if hit.size == 0:
        raise ConfigError(f"vertices {a} and {b} are not joined by an edge", path=path,
                          element=f"key {key}.vertices",
                          fix="name the two end vertices of one edge (point ids in label.vtu)")
    return int(hit[0])


def edge_rows(mesh: KnitMesh) -> np.ndarray:
    """(E,) int64 knitting row of each edge's first face."""
    return mesh.face_row[mesh.edge_faces[:, 0]].astype(np.int64)


def resolve(mesh: KnitMesh, stitch_size: tuple[float, float], overrides: list[dict],
            config_path: str | None = None, key: str = "tessellate.overrides") -> Tessellation:
    """Tessellation values of every edge of a labelled mesh.

    stitch_size: (course width, wale height) in scene units, both > 0.
    overrides: [{edge = id, n = k} | {vertices = [a, b], n = k}, ...].
    """
    width, height = (float(s) for s in stitch_size)
    if not (np.isfinite(width) and np.isfinite(height) and width > 0 and height > 0):
        raise ConfigError(f"stitch size {list(stitch_size)} must be two positive lengths",
                          path=config_path, element="key stitch_size",
                          fix="write stitch_size = [course width, wale height] in scene units")
    length = np.linalg.norm(mesh.vertices[mesh.edges[:, 1]] - mesh.vertices[mesh.edges[:, 0]],
                            axis=1)
    wale = mesh.edge_label == EDGE_WALE
    ratio = np.where(wale, length / height, length / width)
    if ratio.max(initial=0.0) > MAX_EDGE_VALUE:
        e = int(np.argmax(ratio))
        raise TessellateError(
            f"edge {e} (length {length[e]:.6g}) would be cut into {ratio[e]:.3g} stitch edges",
            element=f"edge {e}", fix="the stitch size is far too small for this mesh's units: "
                                     "check stitch_size and units")
    n = np.maximum(1, np.floor(ratio + 0.5)).astype(np.int64)
    notes: list[str] = []
    rows = edge_rows(mesh)
    n_rows = mesh.n_rows()
    w_idx = np.flatnonzero(wale)
    row_n = np.ones(n_rows, dtype=np.int64)
    if w_idx.size:
        r = rows[w_idx]
        count = np.bincount(r, minlength=n_rows)
        # the row's median wale length: a few slanted wale edges (beside increases, or where
        # rows of a remeshed garment turn) do not re-cut the whole row
        order = np.lexsort((length[w_idx], r))
        first = np.concatenate([[0], np.cumsum(count)[:-1]])
        ranked = length[w_idx][order]
        last = len(ranked) - 1
        lower = ranked[np.minimum(first + np.maximum(count - 1, 0) // 2, last)]
        upper = ranked[np.minimum(first + count // 2, last)]
        median = np.where(count > 0, 0.5 * (lower + upper), 0.0)
        row_n = np.maximum(1, np.floor(median / height + 0.5)).astype(np.int64)
        lo = np.full(n_rows, np.iinfo(np.int64).max)
        hi = np.zeros(n_rows, dtype=np.int64)
        np.minimum.at(lo, r, n[w_idx])
        np.maximum.at(hi, r, n[w_idx])
        spread = np.flatnonzero((count > 0) & (lo != hi))
        if spread.size:
            shown = ", ".join(f"row {k}: {lo[k]}..{hi[k]} -> {row_n[k]}" for k in spread[:6])
            notes.append(f"{spread.size} row(s) have wale edges whose lengths ask for different "
                         f"stitch-row counts; each row takes its rounded median length ({shown}"
                         f"{' ...' if spread.size > 6 else ''})")
    forced: dict[int, tuple[int, int]] = {}
    for i, item in enumerate(overrides):
        e = find_edge(mesh, item, f"{key}[{i}]", config_path)
        value = int(item["n"])
        if wale[e]:
            row = int(rows[e])
            if row in forced and forced[row][0] != value:
                prev_value, prev_edge = forced[row]
                notes.append(f"WARNING: overrides of wale edges {prev_edge} (n = {prev_value}) "
                             f"and {e} (n = {value}) in row {row} disagree; the row takes the "
                             f"larger, n = {max(value, prev_value)}")
                if prev_value >= value:
                    continue
            forced[row] = (value, e)
        else:
            n[e] = value
    for row, (value, _) in forced.items():
        row_n[row] = value
    if forced:
        notes.append(f"overrides set the stitch rows of {len(forced)} row(s)")
    if w_idx.size:
        n[w_idx] = row_n[rows[w_idx]]
    return Tessellation(n, row_n, notes)


def side_totals(mesh: KnitMesh, edge_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F,) int64 stitch counts along each face's bottom and top course edges."""
    side = mesh.slot_sides()
    f = mesh.slot_faces()
    n = edge_n[mesh.face_edges]
    bottom = np.bincount(f, weights=np.where(side == SIDE_BOTTOM, n, 0), minlength=mesh.n_faces)
    top = np.bincount(f, weights=np.where(side == SIDE_TOP, n, 0), minlength=mesh.n_faces)
    return bottom.astype(np.int64), top.astype(np.int64)


def estimate_faces(mesh: KnitMesh, tess: Tessellation) -> float:
    """An upper bound on the number of stitch faces: rows x the larger side, per input face."""
    bottom, top = side_totals(mesh, tess.edge_n)
    m = tess.row_n[mesh.face_row].astype(np.float64)
    return float(np.sum(m * np.maximum(np.maximum(bottom, top), 1)))


def check_face_limit(mesh: KnitMesh, tess: Tessellation, max_faces: int,
                     stitch_size: tuple[float, float], path: str | None) -> float:
    estimate = estimate_faces(mesh, tess)
    if estimate > max_faces:
        raise TessellateError(
            f"the stitch mesh would have up to {estimate:,.0f} faces, more than max_faces = "
            f"{max_faces:,} (stitch size {list(stitch_size)} on a mesh "
            f"{np.ptp(mesh.vertices, axis=0).max():.4g} units across)", path=path,
            element="stitch size",
            fix="raise stitch_size (scene units), or raise [tessellate] max_faces if the mesh is "
                "meant to be that large")
    return estimate


def course_sides(mesh: KnitMesh, f: int) -> tuple[np.ndarray, np.ndarray]:
    """(bottom, top) course edge ids of face f, each left to right (the top side runs right
    to left round the face)."""
    a, b = mesh.face_offsets[f], mesh.face_offsets[f + 1]
    nb = int(mesh.face_bottom_count[f])
    return mesh.face_edges[a:a + nb], mesh.face_edges[a + nb + 1:b - 1][::-1]


def shared_out(total: int, weights: np.ndarray) -> np.ndarray:
    """(k,) int64 whole numbers >= 1 summing to total >= k, in proportion to weights (k,) > 0
    (one each, the rest by largest remainder)."""
    k = len(weights)
    share = (total - k) * weights / weights.sum()
    out = np.floor(share).astype(np.int64)
    rest = total - k - int(out.sum())
    out[np.argsort(-(share - out), kind="stable")[:rest]] += 1
    return out + 1


def hold_counts(mesh: KnitMesh, tess: Tessellation, inside: np.ndarray, key: str,
                path: str | None = None) -> Tessellation:
    """The tessellation with every face whose stitch rows are all held plain (inside: (F,)
    bool) given as many stitches on its top as on its bottom, row by row upwards: its top
    course edges take its bottom edges' values one to one where the counts of edges match,
    else its bottom total shared out in proportion to their own values. Refuses (naming the
    faces) a held face that ends in an apex, a top of more edges than its bottom has stitches,
    and an edge two held faces ask different values of."""
    edge_n = tess.edge_n.copy()
    set_by: dict[int, int] = {}
    faces = np.flatnonzero(inside)
    for f in faces[np.argsort(mesh.face_row[faces], kind="stable")]:
        bottom, top = course_sides(mesh, int(f))
        total = int(edge_n[bottom].sum())
        if not len(bottom) or not len(top) or total < len(top):
            _refuse_hold(mesh, int(f), key, path,
                         "it ends in an apex" if not (len(bottom) and len(top)) else
                         f"its {total} stitch(es) below cannot fill its {len(top)} top edges")
        values = (edge_n[bottom] if len(bottom) == len(top)
                  else shared_out(total, edge_n[top].astype(np.float64)))
        for e, value in zip(top.tolist(), values.tolist()):
            if e in set_by and edge_n[e] != value:
                _refuse_hold(mesh, int(f), key, path, f"its top edge {e} is also held by face "
                             f"{set_by[e]} with {int(edge_n[e])} stitches, here {value}")
            edge_n[e], set_by[e] = value, int(f)
    B, T = side_totals(mesh, edge_n)
    broken = faces[B[faces] != T[faces]]
    if len(broken):
        _refuse_hold(mesh, int(broken[0]), key, path, f"its bottom was changed after its top "
                     f"(rows out of order): {int(B[broken[0]])} below, {int(T[broken[0]])} above",
                     broken.tolist())
    notes = [f"{key}: {len(faces)} input face(s) held at the stitch count of their bottom, "
             f"{int((edge_n != tess.edge_n).sum())} course edge value(s) changed"]
    return Tessellation(edge_n, tess.row_n, tess.notes + notes)


def _refuse_hold(mesh: KnitMesh, f: int, key: str, path: str | None, why: str,
                 faces: list[int] | None = None) -> None:
    raise TessellateError(
        f"face {f} (row {int(mesh.face_row[f])}) lies wholly in the stitch rows held plain by "
        f"{key}, but {why}", path=path, element=f"key {key}", faces=faces or [f],
        fix=f"move {key} off this row (to rows where the faces' tops and bottoms match), or "
            "remesh so that no face there closes to a point or splits")
