"""Seed borders for labelling: border sides or loops chosen by axis, by point or by vertex ids."""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import ConfigError, LabelError
from stitchmesh.numerics.topology import EdgeTopology, boundary_loops, face_components

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
EVEN_TURN_DEGREES = 10.0


RIGHT_ANGLE_TURN = 89.0     # degrees: an evenly turning loop with turns this sharp has corners


def border_pieces(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                  topo: EdgeTopology, extent: str, corner_angle: float
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Border loops ("loop") or their sides ("side": runs between corners where the border turns
    by more than ``corner_angle`` degrees; a loop whose turns all lie within EVEN_TURN_DEGREES
    of each other, like a tube's rim, is a single side). Each item is (vertices (k+1,) or (k,), edges (k,))."""
    pieces = []
    for vs, es in boundary_loops(offsets, corners, topo):
        if extent == "loop":
            pieces.append((vs, es))
            continue
        p = vertices[vs]
        incoming = p - np.roll(p, 1, axis=0)
        outgoing = np.roll(p, -1, axis=0) - p
        cos = np.einsum("ij,ij->i", incoming, outgoing) / np.maximum(
            np.linalg.norm(incoming, axis=1) * np.linalg.norm(outgoing, axis=1), 1e-300)
        turn = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        # a loop that turns evenly (a coarse tube's rim turns 360/n degrees at every vertex) is
        # one smooth side, however coarse; otherwise corners turn sharper than corner_angle. A
        # loop of right-angle (or sharper) turns is a polygon's outline, not a rim: a single
        # quad's border has four sides
        even = (turn.max() - turn.min() <= EVEN_TURN_DEGREES) and turn.max() < RIGHT_ANGLE_TURN
        corner_at = np.zeros(0, dtype=np.int64) if even else np.flatnonzero(turn > corner_angle)
        if corner_at.size == 0:
            pieces.append((vs, es))
            continue
        k = len(vs)
        for i, start in enumerate(corner_at.tolist()):
            stop = corner_at[(i + 1) % len(corner_at)]
            n = (stop - start) % k or k
            idx = (start + np.arange(n)) % k
            pieces.append((np.append(vs[idx], vs[(start + n) % k]), es[idx]))
    return pieces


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
