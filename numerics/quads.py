"""Pair triangles into quads across their shared edges (greedy, best-shaped quads first)."""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics.topology import EdgeTopology, face_sizes


def _corner_angle_error(p: np.ndarray) -> np.ndarray:
    """Largest |angle - 90 degrees| over the corners of quads p: (n, 4, 3); inf if not convex."""
    a = np.roll(p, 1, axis=1) - p
    b = np.roll(p, -1, axis=1) - p
    na = np.linalg.norm(a, axis=2)
    nb = np.linalg.norm(b, axis=2)
    cos = np.einsum("nki,nki->nk", a, b) / np.maximum(na * nb, 1e-300)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    err = np.abs(angle - 90.0).max(axis=1)
    # convexity: the corner normals must agree in direction
    normals = np.cross(b, a)
    ref = normals.sum(axis=1)
    convex = (np.einsum("nki,ni->nk", normals, ref) > 0).all(axis=1)
    return np.where(convex, err, np.inf)


def pair_triangles(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                   topo: EdgeTopology, max_angle_error: float = 30.0
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """Merge pairs of adjacent triangles into convex quads whose corner angles stay within
    ``max_angle_error`` degrees of 90, best first. Other faces are kept unchanged and in order;
    a merged quad takes the place of its lower-numbered triangle.

    Returns (offsets, corners, n_pairs). Requires a consistently oriented mesh.
    """
    sizes = face_sizes(offsets)
    tri = sizes == 3
    ef = topo.edge_faces
    cand = np.flatnonzero((ef[:, 1] >= 0) & tri[np.maximum(ef[:, 0], 0)] & tri[np.maximum(ef[:, 1], 0)])
    if cand.size == 0:
        return offsets, corners, 0
    quads = np.empty((len(cand), 4), dtype=np.int64)
    for i, e in enumerate(cand.tolist()):
        f, g = ef[e]
        a, b = topo.edges[e]
        tf = corners[offsets[f]:offsets[f] + 3].tolist()
        tg = corners[offsets[g]:offsets[g] + 3].tolist()
        # rotate f so that it reads (x, y, c) with the shared edge x -> y
        k = next(k for k in range(3) if {tf[k], tf[(k + 1) % 3]} == {a, b})
        x, y, c = tf[k], tf[(k + 1) % 3], tf[(k + 2) % 3]
        d = next(v for v in tg if v not in (a, b))
        quads[i] = (y, c, x, d)
    err = _corner_angle_error(vertices[quads])
    used = np.zeros(len(sizes), dtype=bool)
    merged: dict[int, np.ndarray] = {}
    drop = set()
    for i in np.argsort(err, kind="stable").tolist():
        if not err[i] <= max_angle_error:
            break
        f, g = ef[cand[i]]
        if used[f] or used[g]:
            continue
        used[f] = used[g] = True
        keep, gone = min(f, g), max(f, g)
        merged[int(keep)] = quads[i]
        drop.add(int(gone))
    faces = []
    for f in range(len(sizes)):
        if f in drop:
            continue
        faces.append(merged.get(f, corners[offsets[f]:offsets[f + 1]]))
    new_sizes = np.array([len(x) for x in faces], dtype=np.int64)
    new_offsets = np.concatenate([[0], np.cumsum(new_sizes)]).astype(np.int64)
    return new_offsets, np.concatenate(faces).astype(np.int64), len(merged)
