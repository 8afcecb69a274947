"""A stitch mesh as editable faces: each face is its bottom and top side (vertex lists, left to
right), so every edit of paper 5.3 is a list operation, and the arrays are rebuilt once.

A face with bottom [b0..bb] and top [t0..tt] has the canonical corners
[b0, .., bb, tt, .., t0] (formats/SCHEMA.md): bb-tt is its right wale edge and t0-b0 its left.
A side without course edges (an apex) is a single vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE, FLAG_CABLE, FLAG_MISMATCH, FLAG_SEAM
from stitchmesh.numerics.mvc import edge_point_coordinates, face_point_coordinates
from stitchmesh.numerics.topology import build_edges, corner_faces


@dataclass
class Faces:
    """bottom, top: per face vertex lists; types: per face stitch-type names; row, parent: per
    face stitch row and input face. vertices: (V, 3) positions; vparent: (V,) parent input face;
    vweights: per vertex weight arrays over the parent face's corners. edge_attrs: attributes of
    the edges of the mesh this was made from, by (min, max) vertex pair: (flags, shift, order,
    parent input edge)."""

    bottom: list[list[int]]
    top: list[list[int]]
    types: list[str]
    row: list[int]
    parent: list[int]
    vertices: np.ndarray
    vparent: np.ndarray
    vweights: list[np.ndarray]
    edge_attrs: dict
    new_positions: list = None
    new_parents: list = None
    fid: list = None

    def __post_init__(self) -> None:
        self.new_positions = self.new_positions or []
        self.new_parents = self.new_parents or []
        self.fid = self.fid if self.fid is not None else list(range(len(self.bottom)))
        self.next_fid = max(self.fid, default=-1) + 1

    def new_fid(self) -> int:
        self.next_fid += 1
        return self.next_fid - 1

    def index_of(self, fid: int) -> int | None:
        try:
            return self.fid.index(fid)
        except ValueError:
            return None

    def keep_faces(self, keep: list[int]) -> None:
        """Drop every face not in ``keep`` (indices), in place."""
        for name in ("bottom", "top", "types", "row", "parent", "fid"):
            values = getattr(self, name)
            setattr(self, name, [values[f] for f in keep])

    def append_face(self, bottom: list[int], top: list[int], stitch_type: str, row: int,
                    parent: int, fid: int | None = None) -> int:
        self.bottom.append(list(bottom))
        self.top.append(list(top))
        self.types.append(stitch_type)
        self.row.append(int(row))
        self.parent.append(int(parent))
        self.fid.append(self.new_fid() if fid is None else fid)
        return len(self.bottom) - 1

    @property
    def n_vertices(self) -> int:
        return len(self.vertices) + len(self.new_positions)

    def position(self, v: int) -> np.ndarray:
        n = len(self.vertices)
        return self.vertices[v] if v < n else self.new_positions[v - n]

    def parent_of(self, v: int) -> int:
        n = len(self.vertices)
        return int(self.vparent[v]) if v < n else self.new_parents[v - n]

    def flush(self) -> None:
        """Move added vertices into the arrays."""
        if self.new_positions:
            self.vertices = np.vstack([self.vertices, np.array(self.new_positions)])
            self.vparent = np.concatenate([self.vparent, np.array(self.new_parents, np.int64)])
            self.new_positions, self.new_parents = [], []

    @property
    def n_faces(self) -> int:
        return len(self.bottom)

    def corners(self, f: int) -> list[int]:
        return self.bottom[f] + self.top[f][::-1]

    def add_vertex(self, position: np.ndarray, parent: int, weights: np.ndarray | None = None) -> int:
        """A new vertex; without weights, its mean value coordinates over the parent face are
        computed (for all such vertices at once) by resolve_weights."""
        self.new_positions.append(np.asarray(position, dtype=np.float64))
        self.new_parents.append(int(parent))
        self.vweights.append(None if weights is None else np.asarray(weights, dtype=np.float64))
        return self.n_vertices - 1

    def resolve_weights(self, input_mesh: KnitMesh) -> None:
        pending = np.array([v for v, w in enumerate(self.vweights) if w is None], dtype=np.int64)
        if not pending.size:
            return
        self.flush()
        w_off, w = face_point_coordinates(input_mesh.vertices, input_mesh.face_offsets,
                                          input_mesh.face_vertices, self.vparent[pending],
                                          self.vertices[pending])
        for k, vi in enumerate(pending):
            self.vweights[vi] = w[w_off[k]:w_off[k + 1]]


def from_mesh(m: KnitMesh) -> Faces:
    off, fv, b = m.face_offsets, m.face_vertices, m.face_bottom_count
    bottom, top = [], []
    for f in range(m.n_faces):
        c = fv[off[f]:off[f + 1]].tolist()
        k = int(b[f]) + 1
        bottom.append(c[:k])
        top.append(c[k:][::-1])
    names = np.array(m.stitch_type_names, dtype=object)[m.face_stitch_type].tolist()
    w_off = m.vertex_parent_offsets
    weights = [m.vertex_parent_weights[w_off[v]:w_off[v + 1]].copy() for v in range(m.n_vertices)]
    shift = m.edge_cable_shift if m.edge_cable_shift is not None else np.zeros(m.n_edges, np.int8)
    order = m.edge_cable_order if m.edge_cable_order is not None else np.zeros(m.n_edges, np.int8)
    parent = m.edge_parent_edge if m.edge_parent_edge is not None else np.full(m.n_edges, -1)
    attrs = {(int(a), int(c)): (int(fl), int(s), int(o), int(p))
             for (a, c), fl, s, o, p in zip(m.edges, m.edge_flags, shift, order, parent)}
    return Faces(bottom, top, names, m.face_row.tolist(), m.face_parent.tolist(),
                 m.vertices.copy(), m.vertex_parent_face.copy(), weights, attrs)


def point_weights(input_mesh: KnitMesh, face: int, point: np.ndarray) -> np.ndarray:
    """Mean value coordinates of a 3-D point over an input face (projected on its plane)."""
    _, w = face_point_coordinates(input_mesh.vertices, input_mesh.face_offsets,
                                  input_mesh.face_vertices, np.array([face]), point)
    return w


def edge_point_weights(input_mesh: KnitMesh, edge: int, point: np.ndarray) -> tuple[int, np.ndarray]:
    """(parent face, weights) of a point on an input edge: linear along it, in its first face."""
    a, b = input_mesh.edges[edge]
    f = int(input_mesh.edge_faces[edge, 0])
    t = edge_point_coordinates(input_mesh.vertices[a], input_mesh.vertices[b], point)
    idx = input_mesh.face_vertices[input_mesh.face_offsets[f]:input_mesh.face_offsets[f + 1]].tolist()
    w = np.zeros(len(idx))
    w[idx.index(a)] = 1 - t
    w[idx.index(b)] = t
    return f, w


def to_mesh(fs: Faces, names: list[str], path: str | None = None) -> KnitMesh:
    """The arrays of a stitch mesh, unused vertices dropped, faces ordered by row (stable)."""
    fs.flush()
    order = sorted(range(fs.n_faces), key=lambda f: fs.row[f])
    corner_lists = [fs.corners(f) for f in order]
    sizes = np.array([len(c) for c in corner_lists], dtype=np.int64)
    corners = np.fromiter((v for c in corner_lists for v in c), dtype=np.int64, count=int(sizes.sum()))
    used = np.unique(corners)
    remap = np.full(len(fs.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    corners = remap[corners]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n_v = len(used)
    topo = build_edges(offsets, corners, n_v, path=path)
    bottom_count = np.array([len(fs.bottom[f]) - 1 for f in order], dtype=np.int32)
    face_of_slot = corner_faces(offsets)
    local = np.arange(len(corners)) - offsets[face_of_slot]
    wale_slot = (local == bottom_count[face_of_slot]) | (local == sizes[face_of_slot] - 1)
    label = np.full(len(topo.edges), EDGE_COURSE, dtype=np.int8)
    label[topo.face_edges[wale_slot]] = EDGE_WALE
    flags = np.zeros(len(topo.edges), dtype=np.uint8)
    shift = np.zeros(len(topo.edges), dtype=np.int8)
    cable_order = np.zeros(len(topo.edges), dtype=np.int8)
    parent = np.full(len(topo.edges), -1, dtype=np.int64)
    for e, (a, b) in enumerate(used[topo.edges]):
        got = fs.edge_attrs.get((int(min(a, b)), int(max(a, b))))
        if got is not None:
            flags[e] = got[0] & (FLAG_SEAM | FLAG_CABLE)
            shift[e], cable_order[e], parent[e] = got[1], got[2], got[3]
    type_code = {n: i for i, n in enumerate(names)}
    w_sizes = np.array([len(fs.vweights[v]) for v in used], dtype=np.int64)
    mesh = KnitMesh(fs.vertices[used], offsets, corners, topo.edges, topo.edge_faces,
                    topo.face_edges, label, flags, np.array([fs.row[f] for f in order], np.int32),
                    bottom_count,
                    face_stitch_type=np.array([type_code[fs.types[f]] for f in order], np.int16),
                    stitch_type_names=list(names),
                    face_parent=np.array([fs.parent[f] for f in order], np.int64),
                    vertex_parent_face=fs.vparent[used].astype(np.int64),
                    vertex_parent_offsets=np.concatenate([[0], np.cumsum(w_sizes)]).astype(np.int64),
                    vertex_parent_weights=np.concatenate([fs.vweights[v] for v in used])
                    if len(used) else np.zeros(0),
                    edge_cable_shift=shift, edge_cable_order=cable_order, edge_parent_edge=parent)
    mesh.edge_flags[mesh.mismatched_edges()] |= FLAG_MISMATCH
    return mesh
