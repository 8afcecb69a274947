"""yarn-gen's kernel: arrays in, arrays out (paper 4, 4.3 to 4.5, 6.2).

1. every face's yarn model (models.py) is placed with mean value coordinates over its corners
   and the interpolated vertex normal (numerics.embedding);
2. the yarn crosses every edge at *nodes* computed from that edge alone (one on a wale edge,
   two on a course edge), so the pieces of neighbouring faces share them;
3. cable edges become the cable face (4.5): the loops below end just under the edge, the loops
   above start just over it, and cable pieces join loop i to position i + edge_cable_shift
   along the course, in front (order +1) or behind (-1);
4. pieces are chained at their nodes into whole yarns; loose ends on border wale edges of
   consecutive rows are joined where the yarn turns (Fig. 6, on alternating sides); the others
   are tied: an end tangent point closes the open Catmull-Rom curve.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from stitchmesh.errors import ConfigError, SchemaError
from stitchmesh.formats.mesh import KnitMesh, YarnSet
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE, FLAG_CABLE, FLAG_MISMATCH
from stitchmesh.numerics.cables import cable_runs
from stitchmesh.numerics.embedding import embed, vertex_normals
from stitchmesh.numerics.mvc import mean_value_coordinates
from stitchmesh.stages.yarn_gen.models import (YarnModel, model_for, port_position,
                                               reference_polygon, square_to_reference)

NODE_COURSE, NODE_WALE, NODE_INNER, NODE_CABLE, NODE_POINT = 0, 1, 2, 3, 4
PIECE_HEAD, PIECE_ROW, PIECE_CABLE, PIECE_TURN = 0, 1, 2, 3
ROLE_NAMES = ("stitch", "cable", "end")          # per control point
KIND_NAMES = ("row", "cable", "tied", "mismatch")   # per yarn
CABLE_INSET = 0.12       # a cable edge's loops end this far (of the face's height) from it
CABLE_LIFT = 2.5         # |z| in the middle of a cable piece, yarn radii (order +1: in front)
RADIUS_PER_COURSE = 1.0 / 12.0     # auto radius: this fraction of the median course edge


def auto_radius(mesh: KnitMesh) -> float:
    """The yarn radius when [yarn-gen] radius = 0: a twelfth of the median length of the
    course edges (``mesh.edges`` (E, 2) labelled ``EDGE_COURSE``), in scene units; NaN where
    the mesh has no course edge."""
    course = mesh.edges[mesh.edge_label == EDGE_COURSE]
    lengths = np.linalg.norm(mesh.vertices[course[:, 0]] - mesh.vertices[course[:, 1]], axis=1)
    return float(np.median(lengths)) * RADIUS_PER_COURSE


def face_models(mesh: KnitMesh, catalog, path: str | None = None):
    """(models: list[YarnModel], face_model (F,) int64 index into it). Errors name the face and
    its type: a type the catalog lacks, one that does not fit the face, or one without a model
    that can be generated."""
    names = list(mesh.stitch_type_names or [])
    b = mesh.face_bottom_count.astype(np.int64)
    t = mesh.face_top_count().astype(np.int64)
    key = (mesh.face_stitch_type.astype(np.int64) * 16 + b) * 16 + t
    uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    models = []
    for code, f in zip(uniq, first):
        f = int(f)
        name = names[int(code // 256)]
        st = catalog.find(name)
        if st is None:
            raise SchemaError(f"face {f} has stitch type {name!r}, which the stitch-type catalog "
                              "does not hold", path=path, element=f"/mesh face {f}",
                              fix="add the type to a stitch-type folder ($STITCHMESH_STITCH_TYPES "
                                  "or the stage's stitch_types) or re-run pattern")
        if not st.fits(int(b[f]), int(t[f])):
            raise SchemaError(f"face {f} is {b[f]}-{t[f]} (bottom-top course edges) but its stitch "
                              f"type {name!r} fits {', '.join(f'{x}-{y}' for x, y in st.shapes)}",
                              path=path, element=f"/mesh face {f}",
                              fix="give it a type of its shape: "
                                  f"{', '.join(catalog.for_shape(int(b[f]), int(t[f]))) or 'none known'}")
        try:
            models.append(model_for(st, int(b[f]), int(t[f])))
        except ConfigError as err:
            where = f" ({err.path}, {err.element})" if err.path else ""
            raise SchemaError(f"face {f} (stitch type {name!r}, {b[f]}-{t[f]}): {err.message}"
                              f"{where}", path=path, element=f"/mesh face {f}",
                              fix=err.fix) from None
    return models, inverse.reshape(-1).astype(np.int64)


class _Points:
    """Control-point candidates: nodes and interior points, each with a face, its weights over
    the face's corners (padded to k_max), an offset and a kind."""

    def __init__(self, k_max: int):
        self.k_max = k_max
        self.chunks = []
        self.count = 0

    def reserve(self, n: int) -> np.ndarray:
        """ids of n rows filled later with ``fill``."""
        return self.add(np.full(n, -1), np.zeros((n, 0)), np.zeros(n), NODE_POINT)

    def add(self, face, weights, offset, kind) -> np.ndarray:
        n = len(face)
        w = np.zeros((n, self.k_max))
        w[:, :weights.shape[1]] = weights
        self.chunks.append([np.asarray(face, np.int64).copy(), w,
                            np.broadcast_to(np.asarray(offset, np.float64), (n,)).copy(),
                            np.full(n, kind, np.int8)])
        ids = np.arange(self.count, self.count + n)
        self.count += n
        return ids

    def finish(self):
        face = np.concatenate([c[0] for c in self.chunks])
        w = np.concatenate([c[1] for c in self.chunks])
        off = np.concatenate([c[2] for c in self.chunks])
        kind = np.concatenate([c[3] for c in self.chunks])
        return face, w, off, kind


def _first_slots(mesh: KnitMesh) -> np.ndarray:
    """(E,) the slot of face edge_faces[e, 0] that holds edge e."""
    slot_face = mesh.slot_faces()
    out = np.full(mesh.n_edges, -1, np.int64)
    mine = slot_face == mesh.edge_faces[mesh.face_edges, 0]
    out[mesh.face_edges[mine]] = np.flatnonzero(mine)
    return out


def _edge_weights(mesh: KnitMesh, slot: np.ndarray, start_vertex: np.ndarray,
                  frac: np.ndarray) -> np.ndarray:
    """(n, k_max) weights of the point at ``frac`` from ``start_vertex`` along the edge in
    ``slot`` (over that slot's face's corners)."""
    off = mesh.face_offsets
    face = mesh.slot_faces()[slot]
    local = slot - off[face]
    size = np.diff(off)[face]
    nxt = (local + 1) % size
    k_max = int(np.diff(off).max())
    w = np.zeros((len(slot), k_max))
    forward = mesh.face_vertices[slot] == start_vertex
    rows = np.arange(len(slot))
    w[rows, local] = np.where(forward, 1 - frac, frac)
    w[rows, nxt] = np.where(forward, frac, 1 - frac)
    return w


@dataclass(frozen=True)
class _WaleEnds:
    """Where each wale edge's yarn crosses: right_slot (F,) int64 each face's right wale slot;
    left_slot (F,) int64 its left one (the last); bottom_vertex, top_vertex (E,) int64 the wale
    edges' ends (-1 on course edges); edge_fraction (E,) float64 the crossing's fraction from
    the bottom, the largest its faces' models ask for."""

    right_slot: np.ndarray
    left_slot: np.ndarray
    bottom_vertex: np.ndarray
    top_vertex: np.ndarray
    edge_fraction: np.ndarray


@dataclass
class _EdgeNodes:
    """The N edge nodes, edge e's are edge_node[e]:edge_node[e+1] (1 per wale edge, 2 per course
    edge, 4 per cable edge): edge_node (E+1,) int64; face (N,) int64 the face each is placed
    over (-1 until set); weights (N, k_max) float64 over its corners; kind (N,) int8 NODE_*;
    node_edge (N,) int64 edge of each; z, n (N,) float64 sum and count of the offsets the faces'
    models prefer there."""

    edge_node: np.ndarray
    face: np.ndarray
    weights: np.ndarray
    kind: np.ndarray
    node_edge: np.ndarray
    z: np.ndarray
    n: np.ndarray


@dataclass(frozen=True)
class _Pieces:
    """The P yarn pieces between nodes: starts, ends (P,) int64 nodes; face (P,) int64 (-1 for
    turns); kind (P,) int8 PIECE_*; first (P,) int64 first interior point, n (P,) int64 their
    count."""

    starts: np.ndarray
    ends: np.ndarray
    face: np.ndarray
    kind: np.ndarray
    first: np.ndarray
    n: np.ndarray


def _checked_cables(mesh: KnitMesh) -> np.ndarray:
    """(E,) bool cable edges; refuses one with mismatched wale directions."""
    cable = (mesh.edge_flags & FLAG_CABLE) != 0
    if (cable & ((mesh.edge_flags & FLAG_MISMATCH) != 0)).any():
        e = int(np.flatnonzero(cable & ((mesh.edge_flags & FLAG_MISMATCH) != 0))[0])
        raise SchemaError(f"edge {e} is a cable edge with mismatched wale directions",
                          element=f"/mesh edge {e}", fix="cables need a row below and a row above")
    return cable


def _wale_ends(mesh: KnitMesh, models: list[YarnModel], face_model: np.ndarray) -> _WaleEnds:
    """Wale edges: bottom and top ends, crossing fraction (the larger its faces ask for)."""
    off, fv, fe = mesh.face_offsets, mesh.face_vertices, mesh.face_edges
    E = mesh.n_edges
    b_all = mesh.face_bottom_count.astype(np.int64)
    right_slot = off[:-1] + b_all
    left_slot = off[1:] - 1
    bottom_vertex = np.full(E, -1, np.int64)
    top_vertex = np.full(E, -1, np.int64)
    nxt_right = np.where(right_slot + 1 < off[1:], right_slot + 1, off[:-1])
    bottom_vertex[fe[right_slot]] = fv[right_slot]
    top_vertex[fe[right_slot]] = fv[nxt_right]
    bottom_vertex[fe[left_slot]] = fv[off[:-1]]
    top_vertex[fe[left_slot]] = fv[left_slot]
    face_fraction = np.array([m.wale_fraction for m in models])[face_model]
    edge_fraction = np.zeros(E)
    np.maximum.at(edge_fraction, fe[right_slot], face_fraction)
    np.maximum.at(edge_fraction, fe[left_slot], face_fraction)
    return _WaleEnds(right_slot, left_slot, bottom_vertex, top_vertex, edge_fraction)


def _edge_nodes(mesh: KnitMesh, cable: np.ndarray, ends: _WaleEnds, k_max: int) -> _EdgeNodes:
    """The edge nodes, course nodes at 1/4 and 3/4 of their edge and wale nodes at the
    crossing fraction, placed over the edge's first face; cable nodes are placed later."""
    E = mesh.n_edges
    wale = mesh.edge_label == EDGE_WALE
    per_edge = np.where(wale, 1, np.where(cable, 4, 2))
    edge_node = np.concatenate([[0], np.cumsum(per_edge)]).astype(np.int64)
    n_nodes = int(edge_node[-1])
    face_rows, w_rows, kind_rows = (np.full(n_nodes, -1, np.int64), np.zeros((n_nodes, k_max)),
                                    np.full(n_nodes, NODE_COURSE, np.int8))
    slot0 = _first_slots(mesh)
    f0 = mesh.edge_faces[:, 0]
    plain = ~wale & ~cable
    for c, frac in ((0, 0.25), (1, 0.75)):
        ids = edge_node[:-1][plain] + c
        face_rows[ids] = f0[plain]
        w_rows[ids] = _edge_weights(mesh, slot0[plain], mesh.edges[plain, 0],
                                    np.full(plain.sum(), frac))
    ids = edge_node[:-1][wale]
    face_rows[ids] = f0[wale]
    w_rows[ids] = _edge_weights(mesh, slot0[wale], ends.bottom_vertex[wale],
                                ends.edge_fraction[wale])
    kind_rows[ids] = NODE_WALE
    node_edge = np.repeat(np.arange(E), per_edge)
    return _EdgeNodes(edge_node, face_rows, w_rows, kind_rows, node_edge,
                      z=np.zeros(n_nodes), n=np.zeros(n_nodes))


def _model_pieces(mesh: KnitMesh, model: YarnModel, faces: np.ndarray, cable: np.ndarray,
                  nodes: _EdgeNodes, pts: _Points, pieces: list, cable_fill: list) -> None:
    """Places one yarn model in all its faces (F_m,): its inner nodes and the interior points
    of its pieces go to pts, the pieces (start ids, end ids, faces, kind, interior start,
    interior n) to pieces, cable nodes to fill to cable_fill; adds the preferred port offsets
    to nodes.z and nodes.n."""
    b, t = model.bottom, model.top
    poly = reference_polygon(b, t)
    inner_ids = {}
    for nid, (pt, z) in sorted(model.inner_nodes().items()):
        w = mean_value_coordinates(poly, square_to_reference(pt[None], b, t))
        inner_ids[nid] = pts.add(faces, np.broadcast_to(w, (len(faces), w.shape[1])), z,
                                 NODE_INNER)
    port_z = model.port_offsets()
    for start, end, uv, z, s_idx in model.pieces():
        ends_ids = [_port_nodes(mesh, faces, port, b, t, nodes.edge_node, cable, inner_ids,
                                cable_fill) for port in (start, end)]
        for port, ids in zip((start, end), ends_ids):
            if port[0] != "inner":
                np.add.at(nodes.z, ids, port_z[port])
                np.add.at(nodes.n, ids, 1.0)
        n = len(uv)
        if n:
            w = mean_value_coordinates(poly, square_to_reference(uv, b, t))     # (n, k)
            ids = pts.add(np.repeat(faces, n), np.tile(w, (len(faces), 1)),
                          np.tile(z, len(faces)), NODE_POINT)
            first = ids[::n]
        else:
            first = np.zeros(len(faces), np.int64)
        role = PIECE_HEAD if model.strands[s_idx].role == "head" else PIECE_ROW
        pieces.append((ends_ids[0], ends_ids[1], faces, np.full(len(faces), role, np.int8),
                       first, np.full(len(faces), n, np.int64)))


def _all_pieces(mesh: KnitMesh, models: list[YarnModel], face_model: np.ndarray,
                cable: np.ndarray, nodes: _EdgeNodes, pts: _Points, k_max: int) -> list:
    """The pieces of every face's model, then the cable pieces, as (start ids, end ids, faces,
    kind, interior start, interior n) chunks; places the cable edges' nodes."""
    pieces = []        # per chunk: (start ids, end ids, faces, kind, interior start, interior n)
    cable_fill = []    # (node ids, faces, unit-square points (n, 2), bottom, top)
    for m_idx, model in enumerate(models):
        faces = np.flatnonzero(face_model == m_idx)
        if not len(faces):
            continue
        _model_pieces(mesh, model, faces, cable, nodes, pts, pieces, cable_fill)
    for ids, faces, uv, b, t in cable_fill:
        w = mean_value_coordinates(reference_polygon(b, t), square_to_reference(uv, b, t))
        nodes.face[ids] = faces
        nodes.weights[ids, :w.shape[1]] = w
        nodes.kind[ids] = NODE_CABLE
    pieces += _cable_pieces(mesh, cable, nodes.edge_node, pts, k_max)
    return pieces


@dataclass(frozen=True)
class _ControlPoints:
    """All Q control-point candidates, edge nodes first: face (Q,) int64 the face each is placed
    over; weights (Q, k_max) float64 over its corners; offset (Q,) float64 along the normal,
    yarn radii; kind (Q,) int8 NODE_*; edge (Q,) int64 the edge of an edge node, -1 otherwise."""

    face: np.ndarray
    weights: np.ndarray
    offset: np.ndarray
    kind: np.ndarray
    edge: np.ndarray


def _control_points(pts: _Points, nodes: _EdgeNodes) -> _ControlPoints:
    """The edge nodes (with their offsets) and the points of pts in one table."""
    face_pt, w_pt, off_pt, kind_pt = pts.finish()
    n_edge_nodes = int(nodes.edge_node[-1])
    # an edge's node sits at the mean of the offsets its faces' models prefer there (the two
    # faces of a knit-purl wale edge meet on the surface, two knits behind it)
    off_rows = np.divide(nodes.z, nodes.n, out=np.zeros_like(nodes.z), where=nodes.n > 0)
    face_pt[:n_edge_nodes], w_pt[:n_edge_nodes] = nodes.face, nodes.weights
    off_pt[:n_edge_nodes], kind_pt[:n_edge_nodes] = off_rows, nodes.kind
    node_edge = np.concatenate([nodes.node_edge, np.full(len(face_pt) - n_edge_nodes, -1)])
    return _ControlPoints(face_pt, w_pt, off_pt, kind_pt, node_edge)


def _embedded(mesh: KnitMesh, cp: _ControlPoints, seq: np.ndarray, k_max: int,
              radius: float) -> dict[str, np.ndarray]:
    """The YarnSet point fields of the control points seq (M,): position (M, 3) and radius (M,)
    in scene units, face (M,), weight offsets (M+1,) and weights over the face's corners,
    offset (M,) yarn radii."""
    off, fv = mesh.face_offsets, mesh.face_vertices
    face = cp.face[seq]
    w = cp.weights[seq]
    size = np.where(face >= 0, np.diff(off)[np.maximum(face, 0)], 0)
    mask = np.arange(k_max)[None, :] < size[:, None]
    weights = w[mask]
    w_off = np.concatenate([[0], np.cumsum(size)]).astype(np.int64)
    offset = cp.offset[seq]
    rad = np.full(len(seq), float(radius))
    normals = vertex_normals(mesh.vertices, off, fv)
    pos = embed(mesh.vertices, normals, off, fv, face, w_off, weights, offset, rad)
    return dict(point_position=pos, point_radius=rad, point_face=face,
                point_weight_offsets=w_off, point_weights=weights, point_offset=offset)


def _with_turns(mesh: KnitMesh, pieces: list, ends_: _WaleEnds, kind_pt: np.ndarray,
                node_edge: np.ndarray, face_pt: np.ndarray) -> _Pieces:
    """The pieces joined into arrays, with the turns where the yarn passes from one row to the
    next at the border; refuses a node used by more than two pieces."""
    starts = np.concatenate([p[0] for p in pieces])
    ends = np.concatenate([p[1] for p in pieces])
    p_face = np.concatenate([p[2] for p in pieces])
    p_kind = np.concatenate([p[3] for p in pieces])
    p_first = np.concatenate([p[4] for p in pieces])
    p_n = np.concatenate([p[5] for p in pieces])
    incid = np.bincount(np.concatenate([starts, ends]), minlength=len(face_pt))
    if (incid > 2).any():
        bad = int(np.flatnonzero(incid > 2)[0])
        raise SchemaError(f"{incid[bad]} yarn pieces meet at one crossing of edge "
                          f"{node_edge[bad]}", element=f"/mesh edge {node_edge[bad]}",
                          fix="each side of an edge must use each of its crossings once")
    t_start, t_end = _turns(mesh, kind_pt, node_edge, face_pt, incid, ends_.right_slot,
                            ends_.bottom_vertex, ends_.top_vertex)
    n_turn = len(t_start)
    starts, ends = np.concatenate([starts, t_start]), np.concatenate([ends, t_end])
    p_face = np.concatenate([p_face, np.full(n_turn, -1)])
    p_kind = np.concatenate([p_kind, np.full(n_turn, PIECE_TURN, np.int8)])
    p_first = np.concatenate([p_first, np.zeros(n_turn, np.int64)])
    p_n = np.concatenate([p_n, np.zeros(n_turn, np.int64)])
    return _Pieces(starts, ends, p_face, p_kind, p_first, p_n)


def generate(mesh: KnitMesh, models: list[YarnModel], face_model: np.ndarray,
             radius: float) -> YarnSet:
    """All yarns of a stitch mesh. mesh: stitch mesh (face_stitch_type set); models and
    face_model: from face_models; radius: yarn radius in scene units."""
    k_max = int(np.diff(mesh.face_offsets).max())
    cable = _checked_cables(mesh)
    wale_ends = _wale_ends(mesh, models, face_model)
    nodes = _edge_nodes(mesh, cable, wale_ends, k_max)
    pts = _Points(k_max)
    pts.reserve(int(nodes.edge_node[-1]))
    pieces = _all_pieces(mesh, models, face_model, cable, nodes, pts, k_max)
    cp = _control_points(pts, nodes)
    pc = _with_turns(mesh, pieces, wale_ends, cp.kind, cp.edge, cp.face)
    order, reverse, yarn_off, closed = chain(pc.starts.astype(np.int64), pc.ends.astype(np.int64),
                                             len(cp.face))
    seq, seq_yarn_off, item_start = _sequence(order, reverse, yarn_off, closed, pc.starts,
                                              pc.ends, pc.first, pc.n)

    # loops run from one sinker (a wale crossing or an inner sinker) to the next; where the
    # yarn turns at the border the two rows' end loops meet at the second wale crossing
    kind_seq = cp.kind[seq]
    boundary = (kind_seq == NODE_WALE) | (kind_seq == NODE_INNER)
    boundary[item_start[pc.kind[order] == PIECE_TURN]] = False
    loop = _loop_ids(boundary, seq_yarn_off, closed)
    y_kind, y_row = _yarn_kinds(mesh, order, yarn_off, closed, pc.kind, pc.face, seq,
                                seq_yarn_off, cp.kind, cp.edge)
    points = _embedded(mesh, cp, seq, k_max, radius)
    role = np.where(kind_seq == NODE_CABLE, 1, 0).astype(np.int8)
    role[(kind_seq == NODE_POINT) & _cable_point_mask(pts, seq)] = 1
    return _with_end_points(YarnSet(
        **points, point_loop=loop, point_role=role,
        yarn_offsets=seq_yarn_off, yarn_closed=closed.astype(bool), yarn_kind=y_kind,
        yarn_row=y_row))


def _cable_point_mask(pts: _Points, seq: np.ndarray) -> np.ndarray:
    cable_from = getattr(pts, "cable_from", None)
    if cable_from is None:
        return np.zeros(len(seq), bool)
    return seq >= cable_from


def _port_nodes(mesh: KnitMesh, faces, port, b, t, edge_node, cable, inner_ids,
                cable_fill) -> np.ndarray:
    """(n,) node of ``port`` in each of ``faces`` (all of shape b-t)."""
    off, fv, fe = mesh.face_offsets, mesh.face_vertices, mesh.face_edges
    if port[0] == "inner":
        return inner_ids[port[1]]
    if port[0] in ("left", "right"):
        slot = off[faces + 1] - 1 if port[0] == "left" else off[faces] + b
        return edge_node[fe[slot]]
    side, j, c = port
    slot = off[faces] + (j if side == "bottom" else b + t - j)
    e = fe[slot]
    forward = fv[slot] == mesh.edges[e, 0]
    # bottom edges run left to right in slot order, top edges right to left
    cc = np.where(forward, c, 1 - c) if side == "bottom" else np.where(forward, 1 - c, c)
    node = edge_node[e] + cc
    on_cable = cable[e]
    if on_cable.any():
        if side == "bottom":
            node = np.where(on_cable, node + 2, node)
        pos = port_position(port, b, t)
        inset = np.array([pos[0], CABLE_INSET if side == "bottom" else 1 - CABLE_INSET])
        sel = np.flatnonzero(on_cable)
        cable_fill.append((node[sel], faces[sel], np.tile(inset, (len(sel), 1)), b, t))
    return node


@dataclass
class _CableLegs:
    """The cable pieces being collected, two legs per cable edge: starts, ends (M,) node ids
    below and above; faces (M,) the face below; band (3M rows): their three points as (slot,
    fraction from the left seen from below, side 0 below / 1 on / 2 above the edge, z in yarn
    radii, cable edge)."""

    starts: list[int] = field(default_factory=list)
    ends: list[int] = field(default_factory=list)
    faces: list[int] = field(default_factory=list)
    band: list[tuple] = field(default_factory=list)


def _run_legs(mesh: KnitMesh, run: list, edge_node: np.ndarray, above: dict[int, int],
              legs: _CableLegs) -> None:
    """Adds the legs of one run of consecutive cable edges ((edge, face below, slot) each),
    each loop joined to its place shift edges along; refuses a shift past the run's end or a
    cable edge with no row above."""
    shift = mesh.edge_cable_shift.astype(np.int64)
    order = mesh.edge_cable_order.astype(np.int64)
    edges = [e for e, _, _ in run]
    rank = []                    # place among neighbours moving the same way
    for idx, e in enumerate(edges):
        same = idx > 0 and (shift[edges[idx - 1]], order[edges[idx - 1]]) == (shift[e], order[e])
        rank.append(rank[-1] + 1 if same else 0)
    for idx, (e, f_low, slot) in enumerate(run):
        dst = idx + int(shift[e])
        if not 0 <= dst < len(run):
            raise SchemaError(f"cable edge {e} moves its loop {shift[e]:+d} stitches, past the "
                              f"end of its run of {len(run)} cable edges "
                              f"({', '.join(str(x) for x in edges)})",
                              element=f"/mesh edge {e}",
                              fix="each run of consecutive cable edges must rearrange its own "
                                  "loops; re-run pattern (it now makes a cable repeat that a "
                                  "partial tiling cuts plain)")
        e_dst = edges[dst]
        if e_dst not in above:
            raise SchemaError(f"cable edge {e_dst} has no row above it",
                              element=f"/mesh edge {e_dst}",
                              fix="cable edges lie between two rows")
        # loops moving side by side alternate between two depths so that they never meet
        lift = order[e] * CABLE_LIFT * (1.0 + 0.8 * (rank[idx] % 2))
        for c in (0, 1):         # left and right leg, seen from the row below
            legs.starts.append(edge_node[e] + _lower_index(mesh, slot, c))
            legs.ends.append(edge_node[e_dst] + 2 + _upper_index(mesh, above[e_dst], c))
            legs.faces.append(f_low)
            x0, x1 = idx + (0.25, 0.75)[c], dst + (0.25, 0.75)[c]
            for q, side, z in ((0.25, 0, 0.75 * lift), (0.5, 1, lift), (0.75, 2, 0.75 * lift)):
                x = x0 + q * (x1 - x0)
                k = min(int(np.floor(x)), len(run) - 1)
                legs.band.append((run[k][2], x - k, side, z, run[k][0]))


def _band_points(mesh: KnitMesh, band: np.ndarray, above: dict[int, int],
                 k_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(face (n,) int64, weights (n, k_max) over its corners, z (n,) yarn radii) of the band's
    points (n, 5): on the edge along it, below and above it at half the inset inside the
    face."""
    off, fv = mesh.face_offsets, mesh.face_vertices
    slot_face = mesh.slot_faces()
    b_all = mesh.face_bottom_count.astype(np.int64)
    t_all = mesh.face_top_count().astype(np.int64)
    slot = band[:, 0].astype(np.int64)
    frac, side, z = band[:, 1], band[:, 2].astype(np.int64), band[:, 3]
    edge = band[:, 4].astype(np.int64)
    n = len(band)
    face = slot_face[slot].copy()
    w = np.zeros((n, k_max))
    on = side == 1
    if on.any():                     # on the edge: its left end is the top slot's end vertex
        s_on = slot[on]
        nxt = np.where(s_on + 1 < off[face[on] + 1], s_on + 1, off[face[on]])
        w[on] = _edge_weights(mesh, s_on, fv[nxt], frac[on])
    uv = np.zeros((n, 2))
    low = side == 0                  # inside the face below, half the inset from the edge
    fl = face[low]
    j = b_all[fl] + t_all[fl] - (slot[low] - off[fl])       # its top edge j, left to right
    uv[low] = np.column_stack([(j + frac[low]) / t_all[fl], np.full(len(fl), 1 - CABLE_INSET / 2)])
    high = side == 2                 # inside the face above
    up_slot = np.array([above[int(x)] for x in edge[high]], dtype=np.int64)
    face[high] = slot_face[up_slot]
    fh = face[high]
    uv[high] = np.column_stack([(up_slot - off[fh] + frac[high]) / np.maximum(b_all[fh], 1),
                                np.full(len(fh), CABLE_INSET / 2)])
    inside = ~on
    shapes = np.stack([b_all[face], t_all[face]], axis=1)
    for bt in np.unique(shapes[inside], axis=0):
        sel = inside & (shapes[:, 0] == bt[0]) & (shapes[:, 1] == bt[1])
        poly = reference_polygon(int(bt[0]), int(bt[1]))
        ww = mean_value_coordinates(poly, square_to_reference(uv[sel], int(bt[0]), int(bt[1])))
        w[sel, :ww.shape[1]] = ww
    return face, w, z


def _cable_pieces(mesh: KnitMesh, cable: np.ndarray, edge_node: np.ndarray, pts: _Points,
                  k_max: int) -> list:
    """The cable face's pieces: each loop below a cable edge joined to its place above, three
    points each (below the edge, on it, above it), batched by face shape."""
    if not cable.any():
        return []
    fe = mesh.face_edges
    sides = mesh.slot_sides()
    above = {}                       # cable edge -> the slot of the face above holding it
    for slot in np.flatnonzero((sides == 0) & cable[fe]):
        above[int(fe[slot])] = int(slot)
    legs = _CableLegs()
    for run in cable_runs(mesh, cable):
        _run_legs(mesh, run, edge_node, above, legs)
    face, w, z = _band_points(mesh, np.array(legs.band, dtype=np.float64), above, k_max)
    pts.cable_from = pts.count          # the cable pieces' points come last
    ids = pts.add(face, w, z, NODE_POINT)
    m = len(legs.starts)
    return [(np.array(legs.starts, np.int64), np.array(legs.ends, np.int64),
             np.array(legs.faces, np.int64), np.full(m, PIECE_CABLE, np.int8), ids[::3],
             np.full(m, 3, np.int64))]


def _lower_index(mesh: KnitMesh, top_slot: int, c: int) -> int:
    """Canonical crossing index on the edge of a top slot for crossing c (0 left) seen from
    the face below."""
    e = mesh.face_edges[top_slot]
    forward = mesh.face_vertices[top_slot] == mesh.edges[e, 0]
    return 1 - c if forward else c


def _upper_index(mesh: KnitMesh, bottom_slot: int, c: int) -> int:
    e = mesh.face_edges[bottom_slot]
    forward = mesh.face_vertices[bottom_slot] == mesh.edges[e, 0]
    return c if forward else 1 - c


def _turns(mesh: KnitMesh, kind, node_edge, node_face, incid, right_slot, bottom_vertex,
           top_vertex) -> tuple[np.ndarray, np.ndarray]:
    """Turn pieces (Fig. 6): the loose wale end of row r joins row r + 1's on the same border
    side, on the right after even rows and on the left after odd ones."""
    loose = np.flatnonzero((kind == NODE_WALE) & (incid == 1))
    right_edges = set(mesh.face_edges[right_slot].tolist())
    table = {}
    for n in loose:
        e = int(node_edge[n])
        f = int(node_face[n])
        side = "right" if e in right_edges and mesh.face_edges[right_slot[f]] == e else "left"
        table[(int(mesh.face_row[f]), side, int(bottom_vertex[e]))] = (int(n), int(top_vertex[e]))
    starts, ends = [], []
    for (row, side, _), (n, top) in table.items():
        if (row % 2 == 0) != (side == "right"):
            continue
        partner = table.get((row + 1, side, top))
        if partner is not None:
            starts.append(n)
            ends.append(partner[0])
    return np.array(starts, np.int64), np.array(ends, np.int64)


@njit(cache=True)
def _chain(starts, ends, n_nodes):
    n = starts.shape[0]
    first = np.full(n_nodes, -1, np.int64)
    second = np.full(n_nodes, -1, np.int64)
    for pe in range(2 * n):
        node = starts[pe // 2] if pe % 2 == 0 else ends[pe // 2]
        if first[node] < 0:
            first[node] = pe
        else:
            second[node] = pe
    partner = np.full(2 * n, -1, np.int64)
    for node in range(n_nodes):
        if first[node] >= 0 and second[node] >= 0:
            partner[first[node]] = second[node]
            partner[second[node]] = first[node]
    visited = np.zeros(n, np.bool_)
    order = np.empty(n, np.int64)
    reverse = np.zeros(n, np.bool_)
    yarn_off = np.zeros(n + 1, np.int64)
    closed = np.zeros(n, np.bool_)
    count = 0
    yarns = 0
    for sweep in range(2):
        for pe0 in range(2 * n):
            if visited[pe0 // 2]:
                continue
            if sweep == 0 and partner[pe0] >= 0:
                continue                       # open yarns first: start at a loose end
            if sweep == 1 and pe0 % 2 == 1:
                continue
            pe = pe0
            start_piece = pe0 // 2
            while True:
                p = pe // 2
                visited[p] = True
                order[count] = p
                reverse[count] = pe % 2 == 1
                count += 1
                out = 2 * p + (1 - pe % 2)
                nxt = partner[out]
                if nxt < 0:
                    break
                if nxt // 2 == start_piece and sweep == 1:
                    closed[yarns] = True
                    break
                if visited[nxt // 2]:
                    break
                pe = nxt
            yarns += 1
            yarn_off[yarns] = count
    return order, reverse, yarn_off[:yarns + 1], closed[:yarns]


def chain(starts: np.ndarray, ends: np.ndarray, n_nodes: int):
    """Chain pieces (start node, end node) into yarns: (order (n,) pieces in yarn order,
    reverse (n,) bool traversed end to start, yarn offsets (Y+1,) into order, closed (Y,))."""
    return _chain(starts, ends, n_nodes)


def _sequence(order, reverse, yarn_off, closed, starts, ends, p_first, p_n):
    """Point ids of every yarn's control points: each traversed piece gives its entry node and
    its interior points (reversed when traversed backwards); an open yarn ends with the exit
    node of its last piece. Returns (ids (P,), yarn offsets (Y+1,))."""
    entry = np.where(reverse, ends[order], starts[order])
    exit_ = np.where(reverse, starts[order], ends[order])
    n_int = p_n[order]
    last_of_open = np.zeros(len(order), bool)
    open_y = np.flatnonzero(~closed)
    last_of_open[yarn_off[1:][open_y] - 1] = True
    count = 1 + n_int + last_of_open
    item_off = np.concatenate([[0], np.cumsum(count)])
    item = np.repeat(np.arange(len(order)), count)
    k = np.arange(int(item_off[-1])) - item_off[item]
    ni = n_int[item]
    first = p_first[order][item]
    inner = np.where(reverse[item], first + ni - k, first + k - 1)
    seq = np.where(k == 0, entry[item], np.where(k <= ni, inner, exit_[item]))
    return seq.astype(np.int64), item_off[yarn_off].astype(np.int64), item_off[:-1]


def _loop_ids(boundary: np.ndarray, yarn_off: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """(P,) yarn-loop ids: a new loop at every boundary point and at every yarn's start; a
    closed yarn's last run continues its first when the yarn does not start at a boundary."""
    b = boundary.copy()
    starts_at = b[yarn_off[:-1]].copy()
    b[yarn_off[:-1]] = True
    loop = np.cumsum(b) - 1
    for y in np.flatnonzero(closed & ~starts_at):
        lo, hi = yarn_off[y], yarn_off[y + 1]
        last = loop[hi - 1]
        if last != loop[lo]:
            loop[lo:hi][loop[lo:hi] == last] = loop[lo]
    _, dense = np.unique(loop, return_inverse=True)
    return dense.reshape(-1).astype(np.int64)


def _yarn_kinds(mesh, order, yarn_off, closed, p_kind, p_face, seq, seq_yarn_off, kind_pt,
                node_edge):
    """(kind (Y,) int8 into KIND_NAMES, row (Y,) int32): a closed yarn whose course crossings all
    lie on mismatched edges is a mismatch piece (Fig. 8); a yarn with row or turn pieces is a
    row yarn; one of cable pieces only a cable piece; the rest (loose heads) tied pieces."""
    Y = len(yarn_off) - 1
    piece_yarn = np.repeat(np.arange(Y), np.diff(yarn_off))
    kinds = p_kind[order]
    has_row = np.bincount(piece_yarn, weights=(kinds == PIECE_ROW) | (kinds == PIECE_TURN),
                          minlength=Y) > 0
    all_cable = np.bincount(piece_yarn, weights=kinds != PIECE_CABLE, minlength=Y) == 0
    pt_yarn = np.repeat(np.arange(Y), np.diff(seq_yarn_off))
    course = kind_pt[seq] == NODE_COURSE
    e = node_edge[seq]
    mism = course & ((mesh.edge_flags[np.maximum(e, 0)] & FLAG_MISMATCH) != 0)
    n_course = np.bincount(pt_yarn, weights=course, minlength=Y)
    n_mism = np.bincount(pt_yarn, weights=mism, minlength=Y)
    kind = np.full(Y, KIND_NAMES.index("tied"), np.int8)
    kind[has_row] = KIND_NAMES.index("row")
    kind[all_cable] = KIND_NAMES.index("cable")
    kind[closed & (n_course > 0) & (n_mism == n_course)] = KIND_NAMES.index("mismatch")
    faces = p_face[order]
    rows = np.where(faces >= 0, mesh.face_row[np.maximum(faces, 0)], np.iinfo(np.int32).max)
    row = np.full(Y, np.iinfo(np.int32).max, np.int64)
    np.minimum.at(row, piece_yarn, rows)
    return kind, row.astype(np.int32)


def _with_end_points(y: YarnSet) -> YarnSet:
    """Open yarns get an end tangent point at each end (2 P[1] - P[2], 2 P[n-2] - P[n-3]):
    the phantom points of an open Catmull-Rom curve, so the curve reaches the tied ends."""
    off = y.yarn_offsets
    open_y = np.flatnonzero(~y.yarn_closed)
    if not len(open_y):
        return y
    lo, hi = off[:-1][open_y], off[1:][open_y]
    P = y.point_position
    start_pt = 2 * P[lo] - P[lo + 1]
    end_pt = 2 * P[hi - 1] - P[hi - 2]
    # an end point of yarn y and the start point of yarn y + 1 share an index: end first
    where = np.concatenate([hi, lo])
    order = np.argsort(where, kind="stable")
    where = where[order]
    new_pos = np.concatenate([end_pt, start_pt])[order]
    new_loop = np.concatenate([y.point_loop[hi - 1], y.point_loop[lo]])[order]
    counts = np.insert(np.diff(y.point_weight_offsets), where, 0)
    added = np.zeros(y.n_yarns, np.int64)
    added[open_y] = 2
    return dataclasses.replace(
        y, point_position=np.insert(P, where, new_pos, axis=0),
        point_face=np.insert(y.point_face, where, -1),
        point_offset=np.insert(y.point_offset, where, 0.0),
        point_loop=np.insert(y.point_loop, where, new_loop),
        point_role=np.insert(y.point_role, where, ROLE_NAMES.index("end")),
        point_radius=np.insert(y.point_radius, where, y.point_radius[lo[0]]),
        point_weight_offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        yarn_offsets=np.concatenate([[0], np.cumsum(np.diff(off) + added)]).astype(np.int64))
