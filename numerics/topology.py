"""Topology of polygon meshes stored as offsets plus corner indices.

Conventions used throughout stitchmesh:
    offsets: (F+1,) int64, offsets[0] == 0, face f owns corners offsets[f]:offsets[f+1]
    corners: (C,) int64 vertex index of each face corner, counter-clockwise seen from the front
    half-edge c runs from corners[c] to corners[next_corner[c]]; it is the face-edge in slot c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from stitchmesh.errors import MeshError


@dataclass(frozen=True)
class EdgeTopology:
    """edges: (E, 2) int64 sorted vertex pairs (v0 < v1), lexicographically ordered;
    face_edges: (C,) int64 edge of each half-edge (slot); edge_faces: (E, 2) int64 the one or two
    faces of each edge, -1 where the edge lies on the border (the first face is always >= 0)."""

    edges: np.ndarray
    face_edges: np.ndarray
    edge_faces: np.ndarray


def edge_key(a: int, b: int) -> tuple[int, int]:
    """The undirected edge a-b as (smaller id, larger id), for dictionaries of edges."""
    return (a, b) if a < b else (b, a)


def face_sizes(offsets: np.ndarray) -> np.ndarray:
    """(F,) int64 number of corners of each face."""
    return np.diff(offsets)


def corner_faces(offsets: np.ndarray) -> np.ndarray:
    """(C,) int64 face owning each corner."""
    return np.repeat(np.arange(len(offsets) - 1, dtype=np.int64), face_sizes(offsets))


def next_corner(offsets: np.ndarray) -> np.ndarray:
    """(C,) int64 index of the next corner of the same face (cyclic)."""
    n_corners = int(offsets[-1])
    nxt = np.arange(1, n_corners + 1, dtype=np.int64)
    last = offsets[1:] - 1
    nxt[last] = offsets[:-1]
    return nxt


def prev_corner(offsets: np.ndarray) -> np.ndarray:
    """(C,) int64 index of the previous corner of the same face (cyclic)."""
    n_corners = int(offsets[-1])
    prv = np.arange(-1, n_corners - 1, dtype=np.int64)
    prv[offsets[:-1]] = offsets[1:] - 1
    return prv


def check_faces(offsets: np.ndarray, corners: np.ndarray, n_vertices: int, *,
                path: str | None = None) -> None:
    """Raise MeshError for faces with fewer than 3 corners, out-of-range or repeated vertices."""
    sizes = face_sizes(offsets)
    small = np.flatnonzero(sizes < 3)
    if small.size:
        raise MeshError(f"face has {sizes[small[0]]} corners; a polygon needs at least 3",
                        path=path, element=f"face {small[0]}",
                        fix="remove points and lines from the mesh; keep only polygons")
    bad = np.flatnonzero((corners < 0) | (corners >= n_vertices))
    if bad.size:
        f = int(corner_faces(offsets)[bad[0]])
        raise MeshError(f"face refers to vertex {corners[bad[0]]} but the mesh has {n_vertices}",
                        path=path, element=f"face {f}", fix="repair the face indices")
    faces_of = corner_faces(offsets)
    key = faces_of * np.int64(n_vertices) + corners
    uniq, counts = np.unique(key, return_counts=True)
    dup = np.flatnonzero(counts > 1)
    if dup.size:
        f, v = divmod(int(uniq[dup[0]]), n_vertices)
        raise MeshError(f"face uses vertex {v} twice (degenerate polygon)", path=path,
                        element=f"face {f}", fix="merge or remove the degenerate face")


def build_edges(offsets: np.ndarray, corners: np.ndarray, n_vertices: int, *,
                path: str | None = None) -> EdgeTopology:
    """Unique undirected edges and their faces; raise MeshError on non-manifold edges.

    An edge used by more than two faces is non-manifold; the message names it and its faces.
    """
    nxt = next_corner(offsets)
    a = corners
    b = corners[nxt]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    key = lo * np.int64(n_vertices) + hi
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    faces_of = corner_faces(offsets)
    over = np.flatnonzero(counts > 2)
    if over.size:
        e = int(over[0])
        u, v = divmod(int(uniq[e]), n_vertices)
        fs = sorted(set(faces_of[inverse == e].tolist()))
        raise MeshError(f"non-manifold edge (vertices {u}-{v}) is shared by {counts[e]} faces "
                        f"{fs}; {int(over.size)} such edge(s) in all", path=path,
                        element=f"edge {u}-{v}",
                        fix="split the mesh there so that every edge has one or two faces")
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1).astype(np.int64)
    order = np.argsort(inverse, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    edge_faces = np.full((len(uniq), 2), -1, dtype=np.int64)
    edge_faces[:, 0] = faces_of[order[starts]]
    two = counts == 2
    edge_faces[two, 1] = faces_of[order[starts[two] + 1]]
    same = two & (edge_faces[:, 0] == edge_faces[:, 1])
    if same.any():
        e = int(np.flatnonzero(same)[0])
        raise MeshError(f"face uses edge {edges[e, 0]}-{edges[e, 1]} twice",
                        path=path, element=f"face {edge_faces[e, 0]}",
                        fix="remove the degenerate face")
    return EdgeTopology(edges, inverse.astype(np.int64), edge_faces)


def misoriented_edges(offsets: np.ndarray, corners: np.ndarray, topo: EdgeTopology) -> np.ndarray:
    """Edge ids whose two faces traverse them in the same direction (inconsistent orientation)."""
    nxt = next_corner(offsets)
    forward = corners < corners[nxt]
    e = topo.face_edges
    n_forward = np.bincount(e, weights=forward, minlength=len(topo.edges))
    interior = topo.edge_faces[:, 1] >= 0
    return np.flatnonzero(interior & (n_forward != 1))


def edge_slots(topo: EdgeTopology) -> np.ndarray:
    """(E, 2) int64 the slot (half-edge) of each edge in edge_faces[:, 0] and [:, 1] (-1: none)."""
    n_edges = len(topo.edges)
    order = np.argsort(topo.face_edges, kind="stable")
    counts = np.bincount(topo.face_edges, minlength=n_edges)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slots = np.full((n_edges, 2), -1, dtype=np.int64)
    slots[:, 0] = order[starts]
    two = counts == 2
    slots[two, 1] = order[starts[two] + 1]
    return slots


class ParityConflict(Exception):
    """Raised by solve_parity; ``node`` is where the constraints contradict each other."""

    def __init__(self, node: int) -> None:
        super().__init__(f"parity constraints contradict each other at node {node}")
        self.node = node


def solve_parity(n: int, a: np.ndarray, b: np.ndarray, parity: np.ndarray) -> np.ndarray:
    """(n,) int8 bits x with x[a] ^ x[b] == parity for every pair, the first node of each
    connected group set to 0. Raises ParityConflict where no such bits exist (an odd cycle)."""
    adjacency: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for x, y, p in zip(a.tolist(), b.tolist(), parity.tolist()):
        adjacency[x].append((y, p))
        adjacency[y].append((x, p))
    state = np.full(n, -1, dtype=np.int8)
    for root in range(n):
        if state[root] >= 0:
            continue
        state[root] = 0
        stack = [root]
        while stack:
            f = stack.pop()
            for g, p in adjacency[f]:
                want = state[f] ^ p
                if state[g] < 0:
                    state[g] = want
                    stack.append(g)
                elif state[g] != want:
                    raise ParityConflict(g)
    return state


def flip_faces(offsets: np.ndarray, corners: np.ndarray, flip: np.ndarray) -> np.ndarray:
    """Corners with the faces where flip (F,) bool is True reversed (keeping the first corner)."""
    out = corners.copy()
    for f in np.flatnonzero(flip):
        s, t = offsets[f], offsets[f + 1]
        out[s + 1:t] = corners[s + 1:t][::-1]
    return out


def orient_consistently(offsets: np.ndarray, corners: np.ndarray, n_vertices: int, *,
                        path: str | None = None, topo: EdgeTopology | None = None
                        ) -> tuple[np.ndarray, int]:
    """Flip faces so that every interior edge is traversed once in each direction.

    The first face of each connected piece keeps its orientation; ``topo`` (the edges of these
    corners) saves rebuilding them. Returns (corners, n_flipped);
    raises MeshError if a piece is non-orientable (a Moebius-like strip).
    """
    if topo is None:
        topo = build_edges(offsets, corners, n_vertices, path=path)
    if misoriented_edges(offsets, corners, topo).size == 0:
        return corners, 0
    nxt = next_corner(offsets)
    forward = corners < corners[nxt]
    slot_of = edge_slots(topo)
    interior = np.flatnonzero(slot_of[:, 1] >= 0)
    # faces must differ in flip state iff they traverse the shared edge the same way
    parity = (forward[slot_of[interior, 0]] == forward[slot_of[interior, 1]]).astype(np.int8)
    try:
        state = solve_parity(len(offsets) - 1, topo.edge_faces[interior, 0],
                             topo.edge_faces[interior, 1], parity)
    except ParityConflict as conflict:
        raise MeshError("the mesh is not orientable (a Moebius-like band): its faces cannot be "
                        "given one consistent front side", path=path,
                        element=f"face {conflict.node}",
                        fix="cut the band open or remodel it as an orientable surface") from None
    flip = state == 1
    return flip_faces(offsets, corners, flip), int(flip.sum())


def require_manifold_vertices(offsets: np.ndarray, corners: np.ndarray, topo: EdgeTopology,
                              n_vertices: int, path: str | None = None) -> None:
    """Raise MeshError naming the first vertex whose faces form more than one fan."""
    pinched = non_manifold_vertices(offsets, corners, topo, n_vertices)
    if pinched.size:
        raise MeshError(f"non-manifold vertex: its faces form more than one fan "
                        f"({pinched.size} such vertices: {pinched[:10].tolist()})", path=path,
                        element=f"vertex {pinched[0]}",
                        fix="split the vertex so that each copy has a single fan of faces")


def non_manifold_vertices(offsets: np.ndarray, corners: np.ndarray, topo: EdgeTopology,
                          n_vertices: int) -> np.ndarray:
    """Vertices whose incident faces form more than one fan (a bow-tie or pinched vertex)."""
    nxt = next_corner(offsets)
    n_corners = len(corners)
    slots = edge_slots(topo)
    inner = slots[:, 1] >= 0
    h_a, h_b = slots[inner, 0], slots[inner, 1]
    # join the corners of both faces at each end of every interior edge
    a0, a1 = h_a, nxt[h_a]
    b_at_a0 = np.where(corners[h_b] == corners[a0], h_b, nxt[h_b])
    b_at_a1 = np.where(corners[h_b] == corners[a1], h_b, nxt[h_b])
    r = np.concatenate([a0, a1])
    c = np.concatenate([b_at_a0, b_at_a1])
    graph = sp.coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n_corners, n_corners))
    _, comp = connected_components(graph, directed=False)
    pairs = np.unique(corners * np.int64(n_corners) + comp)
    fans = np.bincount(pairs // n_corners, minlength=n_vertices)
    return np.flatnonzero(fans > 1)


def boundary_loops(offsets: np.ndarray, corners: np.ndarray, topo: EdgeTopology
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Border loops in the direction the faces traverse them.

    Returns a list of (vertices (k,), edges (k,)): edge i runs from vertices[i] to
    vertices[(i+1) % k]. Requires a manifold, consistently oriented mesh.
    """
    nxt = next_corner(offsets)
    border_edge = topo.edge_faces[:, 1] < 0
    h = np.flatnonzero(border_edge[topo.face_edges])
    start_v = corners[h]
    end_v = corners[nxt[h]]
    following = {int(s): (int(t), int(topo.face_edges[hh])) for s, t, hh in zip(start_v, end_v, h)}
    loops = []
    seen: set[int] = set()
    for s in start_v.tolist():
        if s in seen:
            continue
        vs, es = [], []
        v = s
        while v not in seen:
            seen.add(v)
            t, e = following[v]
            vs.append(v)
            es.append(e)
            v = t
        loops.append((np.array(vs, dtype=np.int64), np.array(es, dtype=np.int64)))
    return loops


def face_components(topo: EdgeTopology, n_faces: int) -> np.ndarray:
    """(F,) int64 connected piece of each face (faces joined through shared edges)."""
    interior = topo.edge_faces[:, 1] >= 0
    f0, f1 = topo.edge_faces[interior, 0], topo.edge_faces[interior, 1]
    graph = sp.coo_matrix((np.ones(len(f0), dtype=np.int8), (f0, f1)), shape=(n_faces, n_faces))
    _, comp = connected_components(graph, directed=False)
    return comp.astype(np.int64)
