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
