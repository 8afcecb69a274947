"""The label kernel: arrays in, a labelled KnitMesh and a report out (no file I/O here)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stitchmesh.errors import LabelError, MeshError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import FLAG_MISMATCH
from stitchmesh.numerics.face_quality import vector_areas
from stitchmesh.numerics.quads import pair_triangles
from stitchmesh.numerics.topology import (EdgeTopology, build_edges, check_faces, corner_faces,
                                          face_components, orient_consistently,
                                          require_manifold_vertices)
from stitchmesh.stages.label import direction
from stitchmesh.stages.label.rows import grow_rows
from stitchmesh.stages.label.seeds import resolve_seeds
from stitchmesh.stages.label.spec import STAGE


ZERO_AREA = 1e-14            # a face below this area over the mesh's size squared has none


@dataclass
class Prepared:
    """The input mesh after checks, orientation and triangle pairing."""

    vertices: np.ndarray
    offsets: np.ndarray
    corners: np.ndarray
    topo: EdgeTopology
    notes: list[str] = field(default_factory=list)


@dataclass
class LabelResult:
    mesh: KnitMesh
    notes: list[str]
    mismatched_edges: np.ndarray
    auto_flipped_rows: list[int]


def prepare(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray, *,
            pair: bool, path: str | None = None) -> Prepared:
    """Check faces and manifoldness, orient consistently, optionally pair triangles into quads."""
    n_v = len(vertices)
    if not np.isfinite(vertices).all():
        v = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
        raise MeshError("vertex position is NaN or infinite", path=path, element=f"vertex {v}",
                        fix="repair the vertex coordinates")
    check_faces(offsets, corners, n_v, path=path)
    areas = np.linalg.norm(vector_areas(vertices, offsets, corners), axis=1)
    size = float(np.ptp(vertices, axis=0).max()) if n_v else 0.0
    flat = np.flatnonzero(areas <= ZERO_AREA * size * size)
    if flat.size:
        raise MeshError(f"{flat.size} face(s) have no area (all corners on a line or a point): "
                        f"{_listing(flat)}", path=path, element=f"face {flat[0]}",
                        fix="remove or remodel the degenerate faces (in Blender: Mesh > Clean Up "
                            "> Degenerate Dissolve)")
    notes = []
    topo = build_edges(offsets, corners, n_v, path=path)
    corners, n_flipped = orient_consistently(offsets, corners, n_v, path=path, topo=topo)
    if n_flipped:
        notes.append(f"flipped {n_flipped} face(s) to give the mesh one consistent front side")
        topo = build_edges(offsets, corners, n_v, path=path)
    require_manifold_vertices(offsets, corners, topo, n_v, path=path)
    if pair:
        n_tri = int(np.count_nonzero(np.diff(offsets) == 3))
        offsets, corners, n_pairs = pair_triangles(vertices, offsets, corners, topo)
        if n_pairs:
            topo = build_edges(offsets, corners, n_v, path=path)
            notes.append(f"paired {2 * n_pairs} of {n_tri} triangles into {n_pairs} quads")
    return Prepared(vertices, offsets, corners, topo, notes)


def coincident_vertices(vertices: np.ndarray, tolerance: float = 1e-9) -> int:
    """How many vertices lie on another vertex (to ``tolerance`` of the mesh's size): the sign
    of an unwelded mesh, whose faces are not joined by shared vertices."""
    if len(vertices) < 2:
        return 0
    size = max(float(np.ptp(vertices, axis=0).max()), 1e-300)
    keys = np.round(vertices / (tolerance * size)).astype(np.int64)
    return len(vertices) - len(np.unique(keys, axis=0))


def _canonical(offsets: np.ndarray, corners: np.ndarray, face_edges: np.ndarray,
               left_slot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotate every face so that its first slot follows its left wale edge."""
    slot_face = corner_faces(offsets)
    sizes = np.diff(offsets)
    start = left_slot + 1 - offsets[:-1]
    local = np.arange(len(corners)) - offsets[slot_face]
    new_pos = offsets[slot_face] + (local - start[slot_face]) % sizes[slot_face]
    out_c = np.empty_like(corners)
    out_e = np.empty_like(face_edges)
    out_c[new_pos] = corners
    out_e[new_pos] = face_edges
    return out_c, out_e


def _seed_advice(seeds: list[dict], p: Prepared) -> str:
    """What to change about the seeds: whole loops when some seed takes a side, more seeds
    when every seed already takes its whole loop, a path when the mesh has no border."""
    if not (p.topo.edge_faces[:, 1] < 0).any():
        return ("the mesh is closed: seed with vertices = [...] along a closed path, or cut the "
                "mesh open")
    if any("vertices" not in s and s.get("extent", "side") == "side" for s in seeds):
        return "seed the whole border (extent = \"loop\"), or add seeds"
    return "add a seed on the border the remaining rows grow from"


def _orphan_error(n_faces: int, comp: np.ndarray, orphan: np.ndarray,
                  reason: np.ndarray) -> LabelError:
    """The error for faces (n,) on pieces (comp (F,) piece of each face) that no seed reaches;
    marks them in reason (F,) int32."""
    reason[orphan] = direction.REASON_UNREACHED
    err = LabelError(f"{orphan.size} face(s) lie on {len(np.unique(comp[orphan]))} separate "
                     f"piece(s) that no seed reaches: " + _listing(orphan),
                     faces=orphan.tolist(), element=f"face {orphan[0]}",
                     fix="add a seed on every piece (or set per_piece = true on a lowest "
                         "seed)")
    err.reason = reason
    return err


def _dead_ends(p: Prepared, edge_label: np.ndarray, level: np.ndarray,
               slot_bottom: np.ndarray) -> np.ndarray:
    """(n,) int64 labelled faces next to unreached ones that have no top course edge (rows end
    there)."""
    n_faces = len(p.offsets) - 1
    slot_face = corner_faces(p.offsets)
    course = edge_label[p.topo.face_edges] == 2
    tops = np.bincount(slot_face[course & ~slot_bottom], minlength=n_faces)
    ef = p.topo.edge_faces
    inner = ef[:, 1] >= 0
    a, b = ef[inner, 0], ef[inner, 1]
    edge_of_missed = (level[a] < 0) != (level[b] < 0)
    stop = np.unique(np.where(level[a] >= 0, a, b)[edge_of_missed])
    return stop[tops[stop] == 0]


def _row_end_error(p: Prepared, missed: np.ndarray, dead_end: np.ndarray,
                   reason: np.ndarray) -> LabelError:
    """The error for rows that end at the faces dead_end (n,) before reaching missed (m,):
    which of them are triangles, and the irregular vertices where rows meet."""
    faces = np.concatenate([dead_end, missed])
    sizes = np.diff(p.offsets)
    n_tri = int(np.count_nonzero(sizes[dead_end] == 3))
    if n_tri:
        why = (f"{n_tri} of them triangles whose two other edges both touch the row below, the "
               "rest")
    else:
        why = "all of them"
    irregular = _irregular_vertices(p, dead_end)
    why += (" polygons whose other edges all touch the row below where rows meet at irregular "
            f"vertices ({_vertex_listing(p, irregular)})" if irregular.size else
            " polygons whose other edges all touch the row below")
    err = LabelError(
        f"the rows stop before {missed.size} face(s) ({_listing(missed)}): "
        f"{dead_end.size} labelled face(s) next to them have no top course edge ({why}): "
        f"{_listing(dead_end)}",
        faces=faces.tolist(), element=f"face {faces[0]}",
        fix="remodel the mesh there with quads in rows (unpaired triangles end rows), or seed "
            "from another border; the faces are marked in the -error.vtu file (cell array "
            "'reason': 4 not reached, 6 row ends)")
    err.reason = reason
    return err


def _unreached_error(p: Prepared, edge_label: np.ndarray, level: np.ndarray,
                     slot_bottom: np.ndarray, missed: np.ndarray,
                     seeds: list[dict] | None = None) -> LabelError:
    """Explain why rows did not reach every face: a piece without a seed, or rows that end."""
    n_faces = len(p.offsets) - 1
    comp = face_components(p.topo, n_faces)
    reached_comp = np.unique(comp[level >= 0])
    orphan = missed[~np.isin(comp[missed], reached_comp)]
    reason = np.zeros(n_faces, dtype=np.int32)
    if orphan.size:
        return _orphan_error(n_faces, comp, orphan, reason)
    dead_end = _dead_ends(p, edge_label, level, slot_bottom)
    reason[missed] = direction.REASON_UNREACHED
    reason[dead_end] = direction.REASON_ROW_ENDS
    if dead_end.size == 0:
        err = LabelError(
            f"the rows stop before {missed.size} face(s) ({_listing(missed)}), which meet the "
            f"labelled rows only across wale edges or corners: the seed does not span the "
            f"whole border they grow from", faces=missed.tolist(), element=f"face {missed[0]}",
            fix=f"{_seed_advice(seeds or [], p)}; the faces are marked in the -error.vtu file "
                "(cell array 'reason' = 4)")
        err.reason = reason
        return err
    return _row_end_error(p, missed, dead_end, reason)


def _irregular_vertices(p: Prepared, faces: np.ndarray) -> np.ndarray:
    """Interior vertices of ``faces`` whose valence is not 4 (where rows of quads cannot go on)."""
    valence = np.bincount(p.topo.edges.ravel(), minlength=len(p.vertices))
    border = np.zeros(len(p.vertices), dtype=bool)
    border[p.topo.edges[p.topo.edge_faces[:, 1] < 0].ravel()] = True
    vs = np.unique(np.concatenate([p.corners[p.offsets[f]:p.offsets[f + 1]] for f in faces])
                   if len(faces) else np.zeros(0, np.int64))
    return vs[(valence[vs] != 4) & ~border[vs]]


def _vertex_listing(p: Prepared, vertices: np.ndarray, limit: int = 8) -> str:
    valence = np.bincount(p.topo.edges.ravel(), minlength=len(p.vertices))
    shown = ", ".join(f"{int(v)} (valence {int(valence[v])})" for v in vertices[:limit])
    return shown + (f" and {len(vertices) - limit} more" if len(vertices) > limit else "")


def _listing(faces: np.ndarray, limit: int = 12) -> str:
    return ", ".join(str(f) for f in faces[:limit]) + (" ..." if len(faces) > limit else "")


def label_prepared(p: Prepared, params, *, labels: np.ndarray | None = None,
                   config_path: str | None = None, keys: dict | None = None) -> LabelResult:
    """Label a prepared mesh from the label parameters (declared in stages/label/spec.py).

    labels: (E,) int8 edge labels given from a file (then seeds only fix the wale direction);
    keys: parameter name -> the dotted key it came from, for messages; params: a Params or a
    mapping of every [label] parameter.
    """
    params = STAGE.params(params)
    seeds, notes = resolve_seeds(params.seeds, p.vertices, p.offsets, p.corners, p.topo,
                                 float(params.corner_angle), config_path,
                                 (keys or {}).get("seeds", "label.seeds"))
    notes = p.notes + notes
    slot_edge_is_seed = np.zeros(len(p.topo.edges), dtype=bool)
    slot_edge_is_seed[seeds] = True
    if labels is None:
        edge_label, level, slot_bottom = grow_rows(p.offsets, p.corners, p.topo,
                                                   len(p.vertices), seeds)
        missed = np.flatnonzero(level < 0)
        if missed.size:
            raise _unreached_error(p, edge_label, level, slot_bottom, missed, params.seeds)
        hint = slot_bottom
    else:
        edge_label, level = labels, None
        hint = slot_edge_is_seed[p.topo.face_edges]
    d = direction.orient_rows(p.offsets, p.topo, edge_label, hint, level,
                              bool(params.auto_flip), list(params.flip_rows))
    corners, face_edges = _canonical(p.offsets, p.corners, p.topo.face_edges, d.left_slot)
    mesh = KnitMesh(
        vertices=np.asarray(p.vertices, dtype=np.float64),
        face_offsets=p.offsets.astype(np.int64),
        face_vertices=corners,
        edges=p.topo.edges,
        edge_faces=p.topo.edge_faces,
        face_edges=face_edges,
        edge_label=edge_label.astype(np.int8),
        edge_flags=np.zeros(len(p.topo.edges), dtype=np.uint8),
        face_row=d.face_row,
        face_bottom_count=d.bottom_count,
    )
    mismatched = mesh.mismatched_edges()
    mesh.edge_flags[mismatched] |= FLAG_MISMATCH
    notes.append(f"{mesh.n_rows()} rows, {mesh.n_wale()} wale and {mesh.n_course()} course edges")
    if d.auto_flipped:
        notes.append(f"flipped rows {d.auto_flipped} automatically: mismatched course edges "
                     f"{d.mismatch_before_auto} -> {len(mismatched)}")
    if d.user_flipped:
        notes.append(f"flipped rows {d.user_flipped} as flip_rows asks")
    if len(mismatched):
        shown = ", ".join(f"{mesh.edges[e, 0]}-{mesh.edges[e, 1]}" for e in mismatched[:10])
        notes.append(f"WARNING {len(mismatched)} course edge(s) keep mismatched wale directions "
                     f"(flagged in edge_flags; paper 4.4): {shown}")
    return LabelResult(mesh, notes, mismatched, d.auto_flipped)


def label_mesh(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray, params, *,
               labels_path: str | None = None, path: str | None = None,
               config_path: str | None = None, keys: dict | None = None) -> LabelResult:
    """Prepare and label. Faces keep the input order (triangle pairs merge into the lower id);
    params: a Params or a mapping of every [label] parameter."""
    from stitchmesh.stages.label.labels_file import read_labels_file

    params = STAGE.params(params)
    pair = bool(params.pair_triangles) and not labels_path
    p = prepare(vertices, offsets, corners, pair=pair, path=path)
    try:
        labels = read_labels_file(labels_path, p.topo, len(vertices)) if labels_path else None
        return label_prepared(p, params, labels=labels, config_path=config_path, keys=keys)
    except LabelError as err:
        err.prepared = p
        if err.path is None:
            err.path = path
        doubled = coincident_vertices(p.vertices)
        if doubled:
            err.fix = (f"{doubled} vertices lie on another vertex: the mesh looks unwelded (its "
                       "faces do not share vertices); merge vertices by distance in your modeller "
                       "and try again; else " + (err.fix or ""))
        raise
