"""Seed borders for labelling: border sides or loops chosen by axis, by point or by vertex ids."""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import ConfigError, LabelError
from stitchmesh.numerics.border_sides import border_pieces
from stitchmesh.numerics.topology import EdgeTopology, face_components

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def _vertex_seed(seed: dict, i: int, key: str, vertices: np.ndarray, topo: EdgeTopology,
                 config_path: str | None) -> tuple[list[np.ndarray], str]:
    """([edges (n,) int64 of the path through seed["vertices"]], note); refuses a vertex that
    does not exist or two consecutive vertices without an edge between them."""
    ids = list(seed["vertices"])
    bad = [v for v in ids if v >= len(vertices)]
    if bad:
        raise ConfigError(f"vertex {bad[0]} does not exist (the mesh has {len(vertices)})",
                          path=config_path, element=f"key {key}.vertices",
                          fix="use vertex ids of the (0-based) input mesh")
    key_of = {(int(a), int(b)): e for e, (a, b) in enumerate(topo.edges.tolist())}
    edges = []
    for a, b in zip(ids[:-1], ids[1:]):
        e = key_of.get((min(a, b), max(a, b)))
        if e is None:
            raise ConfigError(f"vertices {a} and {b} are not joined by an edge",
                              path=config_path, element=f"key {key}.vertices",
                              fix="list the vertices of a path along the border, in order")
        edges.append(e)
    note = f"seed {i}: {len(edges)} edges through vertices {ids[0]}..{ids[-1]}"
    return [np.array(edges, dtype=np.int64)], note


def _point_seed(seed: dict, i: int, extent: str, pieces: list, vertices: np.ndarray,
                topo: EdgeTopology) -> tuple[list[np.ndarray], str]:
    """([edges of the border piece nearest seed["point"]], note)."""
    p = np.asarray(seed["point"], dtype=np.float64)
    dist = [_point_segment_distance(np.broadcast_to(p, (len(es), 3)),
                                    vertices[topo.edges[es, 0]], vertices[topo.edges[es, 1]]).min()
            for _, es in pieces]
    j = int(np.argmin(dist))
    note = (f"seed {i}: {extent} of {len(pieces[j][1])} border edges nearest "
            f"{p.tolist()} (distance {dist[j]:.4g})")
    return [pieces[j][1]], note


def _lowest_seed(seed: dict, i: int, extent: str, pieces: list, vertices: np.ndarray,
                 topo: EdgeTopology, n_faces: int) -> tuple[list[np.ndarray], str]:
    """(edges of the lowest border piece along seed["lowest"], of each mesh piece unless
    per_piece is false; note)."""
    axis = seed["lowest"]
    sign = -1.0 if axis.startswith("-") else 1.0
    ax = AXIS_INDEX[axis.lstrip("-")]
    score = np.array([sign * vertices[vs, ax].mean() for vs, _ in pieces])
    if seed.get("per_piece", True):
        comp = face_components(topo, n_faces)
        piece_comp = np.array([comp[topo.edge_faces[es[0], 0]] for _, es in pieces])
        picks = [int(np.flatnonzero(piece_comp == c)[np.argmin(score[piece_comp == c])])
                 for c in np.unique(piece_comp)]
    else:
        picks = [int(np.argmin(score))]
    note = (f"seed {i}: lowest {extent} along {axis}: {len(picks)} border piece(s), "
            f"{sum(len(pieces[j][1]) for j in picks)} edges")
    return [pieces[j][1] for j in picks], note


def resolve_seeds(seeds: list[dict], vertices: np.ndarray, offsets: np.ndarray,
                  corners: np.ndarray, topo: EdgeTopology, corner_angle: float,
                  config_path: str | None = None, key_prefix: str = "label.seeds"
                  ) -> tuple[np.ndarray, list[str]]:
    """Edge ids of all seed borders (course edges of the first rows) and a line per seed."""
    chosen: list[np.ndarray] = []
    notes: list[str] = []
    n_faces = len(offsets) - 1
    for i, seed in enumerate(seeds):
        key = f"{key_prefix}[{i}]"
        extent = seed.get("extent", "side")
        pieces = border_pieces(vertices, offsets, corners, topo, extent, corner_angle)
        if "vertices" in seed:
            edges, note = _vertex_seed(seed, i, key, vertices, topo, config_path)
        elif not pieces:
            raise LabelError("the mesh has no border to seed from (it is closed)",
                             path=config_path, element=f"key {key}",
                             fix="cut the mesh open, or seed with vertices = [...] along a path")
        elif "point" in seed:
            edges, note = _point_seed(seed, i, extent, pieces, vertices, topo)
        else:
            edges, note = _lowest_seed(seed, i, extent, pieces, vertices, topo, n_faces)
        chosen.extend(edges)
        notes.append(note)
    return np.unique(np.concatenate(chosen)), notes
