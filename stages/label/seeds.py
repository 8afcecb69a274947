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
            chosen.append(np.array(edges, dtype=np.int64))
            notes.append(f"seed {i}: {len(edges)} edges through vertices {ids[0]}..{ids[-1]}")
            continue
        if not pieces:
            raise LabelError("the mesh has no border to seed from (it is closed)",
                             path=config_path, element=f"key {key}",
                             fix="cut the mesh open, or seed with vertices = [...] along a path")
        if "point" in seed:
            p = np.asarray(seed["point"], dtype=np.float64)
            dist = [_point_segment_distance(np.broadcast_to(p, (len(es), 3)),
                                            vertices[topo.edges[es, 0]], vertices[topo.edges[es, 1]]).min()
                    for _, es in pieces]
            j = int(np.argmin(dist))
            chosen.append(pieces[j][1])
            notes.append(f"seed {i}: {extent} of {len(pieces[j][1])} border edges nearest "
                         f"{p.tolist()} (distance {dist[j]:.4g})")
            continue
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
        for j in picks:
            chosen.append(pieces[j][1])
        notes.append(f"seed {i}: lowest {extent} along {axis}: {len(picks)} border piece(s), "
                     f"{sum(len(pieces[j][1]) for j in picks)} edges")
    return np.unique(np.concatenate(chosen)), notes
