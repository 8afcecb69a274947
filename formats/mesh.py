"""In-memory form of the schema's mesh and yarn groups: plain arrays, no behaviour beyond
derived views. Shapes: V vertices, F faces, C face corners (= face slots), E edges."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from stitchmesh.formats.schema import (EDGE_COURSE, EDGE_WALE, SHAPE_NAMES, SIDE_BOTTOM,
                                       SIDE_LEFT_WALE, SIDE_RIGHT_WALE, SIDE_TOP)
from stitchmesh.numerics.topology import corner_faces, face_sizes, next_corner


@dataclass
class KnitMesh:
    """A labelled input mesh or a stitch mesh (schema group ``/mesh`` or ``/input_mesh``).

    vertices: (V, 3) float64 positions in scene units.
    face_offsets: (F+1,) int64; face_vertices: (C,) int64 corners, counter-clockwise from the
        front, in canonical order: slots [bottom course.., right wale, top course.., left wale].
    edges: (E, 2) int64 sorted unique vertex pairs; edge_faces: (E, 2) int64 (-1 on the border);
    face_edges: (C,) int64 edge in each slot (slot k joins corners k and k+1).
    edge_label: (E,) int8 1 wale, 2 course; edge_flags: (E,) uint8 bit set (FLAG_*).
    face_row: (F,) int32 knitting row; face_bottom_count: (F,) int32 bottom course edges.
    Stitch meshes also carry face_stitch_type (F,) int16 indexing stitch_type_names, face_parent
    (F,) int64 input face, vertex_parent_face (V,) int64 and the vertex's mean value coordinates
    over that input face's corners in vertex_parent_offsets (V+1,) / vertex_parent_weights (W,).
    Optional: edge_cable_shift / edge_cable_order (E,) int8; edge_parent_edge (E,) int64 the input
    edge a stitch edge lies on (-1 inside an input face); edge_tessellation (E,) int32 stitch
    edges per edge of a labelled input mesh; stitch_type_colours (T, 3) uint8 display colours;
    face_stretch_area / _course / _wale (F,) float64 ratios to rest (written by mesh-relax).
    """

    vertices: np.ndarray
    face_offsets: np.ndarray
    face_vertices: np.ndarray
    edges: np.ndarray
    edge_faces: np.ndarray
    face_edges: np.ndarray
    edge_label: np.ndarray
    edge_flags: np.ndarray
    face_row: np.ndarray
    face_bottom_count: np.ndarray
    face_stitch_type: np.ndarray | None = None
    stitch_type_names: list[str] | None = None
    face_parent: np.ndarray | None = None
    vertex_parent_face: np.ndarray | None = None
    vertex_parent_offsets: np.ndarray | None = None
    vertex_parent_weights: np.ndarray | None = None
    edge_cable_shift: np.ndarray | None = None
    edge_cable_order: np.ndarray | None = None
    edge_parent_edge: np.ndarray | None = None
    edge_tessellation: np.ndarray | None = None
    stitch_type_colours: np.ndarray | None = None
    face_stretch_area: np.ndarray | None = None
    face_stretch_course: np.ndarray | None = None
    face_stretch_wale: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def is_stitch_mesh(self) -> bool:
        return self.face_stitch_type is not None

    def face_sizes(self) -> np.ndarray:
        """(F,) int64 corners per face."""
        return face_sizes(self.face_offsets)

    def face_top_count(self) -> np.ndarray:
        """(F,) int64 top course edges per face."""
        return self.face_sizes() - 2 - self.face_bottom_count

    def slot_faces(self) -> np.ndarray:
        """(C,) int64 face of each slot."""
        return corner_faces(self.face_offsets)

    def slot_sides(self) -> np.ndarray:
        """(C,) int8 side of each slot (SIDE_BOTTOM, SIDE_RIGHT_WALE, SIDE_TOP, SIDE_LEFT_WALE)."""
        f = self.slot_faces()
        local = np.arange(len(self.face_vertices)) - self.face_offsets[f]
        b = self.face_bottom_count[f]
        last = self.face_sizes()[f] - 1
        side = np.full(len(local), SIDE_TOP, dtype=np.int8)
        side[local < b] = SIDE_BOTTOM
        side[local == b] = SIDE_RIGHT_WALE
        side[local == last] = SIDE_LEFT_WALE
        return side

    def wale_direction(self) -> np.ndarray:
        """(F, 3) float64 unit vectors from the bottom side's centre to the top side's centre.

        A side without course edges (a triangle's apex) is represented by its corner.
        """
        nxt = next_corner(self.face_offsets)
        mid = 0.5 * (self.vertices[self.face_vertices] + self.vertices[self.face_vertices[nxt]])
        side = self.slot_sides()
        f = self.slot_faces()
        # the corner between the two wale edges stands in for an empty side
        apex_bottom = self.vertices[self.face_vertices[self.face_offsets[:-1]]]
        right = self.face_offsets[:-1] + self.face_bottom_count
        apex_top = self.vertices[self.face_vertices[nxt[right]]]
        centre = {}
        for code, apex in ((SIDE_BOTTOM, apex_bottom), (SIDE_TOP, apex_top)):
            sel = side == code
            count = np.bincount(f[sel], minlength=self.n_faces)
            total = np.stack([np.bincount(f[sel], weights=mid[sel, k], minlength=self.n_faces)
                              for k in range(3)], axis=1)
            c = apex.copy()
            has = count > 0
            c[has] = total[has] / count[has, None]
            centre[code] = c
        d = centre[SIDE_TOP] - centre[SIDE_BOTTOM]
        n = np.linalg.norm(d, axis=1, keepdims=True)
        return np.divide(d, n, out=np.zeros_like(d), where=n > 0)

    def face_shape(self) -> np.ndarray:
        """(F,) int32 codes into SHAPE_NAMES: 1-1, 1-2, 1-3, 2-1, 3-1 (bottom-top course edges),
        row end (no bottom or no top edge), other."""
        b, t = self.face_bottom_count, self.face_top_count()
        code = np.full(self.n_faces, SHAPE_NAMES.index("other"), dtype=np.int32)
        for k, name in enumerate(SHAPE_NAMES[:5]):
            nb, nt = (int(x) for x in name.split("-"))
            code[(b == nb) & (t == nt)] = k
        code[(b == 0) | (t == 0)] = SHAPE_NAMES.index("row end")
        return code

    def mismatched_edges(self) -> np.ndarray:
        """Interior course edges that are the top of both faces or the bottom of both (4.4)."""
        side = self.slot_sides()
        course = (side == SIDE_BOTTOM) | (side == SIDE_TOP)
        e = self.face_edges[course]
        tops = np.bincount(e, weights=side[course] == SIDE_TOP, minlength=self.n_edges)
        bottoms = np.bincount(e, weights=side[course] == SIDE_BOTTOM, minlength=self.n_edges)
        interior = self.edge_faces[:, 1] >= 0
        return np.flatnonzero(interior & ((tops == 2) | (bottoms == 2)))

    def n_rows(self) -> int:
        return int(self.face_row.max()) + 1 if self.n_faces else 0

    def n_wale(self) -> int:
        return int(np.count_nonzero(self.edge_label == EDGE_WALE))

    def n_course(self) -> int:
        return int(np.count_nonzero(self.edge_label == EDGE_COURSE))

    def array_items(self):
        """(name, value) of every field that is set."""
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None:
                yield f.name, value


@dataclass
class YarnSet:
    """Yarn curves (schema group ``/yarns``, 2.0), uniform Catmull-Rom splines. P control
    points, Y yarns, W weights.

    point_position: (P, 3) float64 scene units; point_radius: (P,) float64 scene units;
    point_face: (P,) int64 stitch face (-1: an end tangent point); point_weight_offsets (P+1,)
    int64 and point_weights (W,) float64: mean value coordinates over the face's corners;
    point_offset: (P,) float64 along the normal, in yarn radii; point_loop: (P,) int64 yarn-loop
    id; point_role: (P,) int8 into POINT_ROLE_NAMES; yarn_offsets: (Y+1,) int64 (yarn y owns
    points yarn_offsets[y]:yarn_offsets[y+1]); yarn_closed: (Y,) bool; yarn_kind: (Y,) int8 into
    YARN_KIND_NAMES; yarn_row: (Y,) int32 lowest stitch row.
    """

    point_position: np.ndarray
    point_radius: np.ndarray
    point_face: np.ndarray
    point_weight_offsets: np.ndarray
    point_weights: np.ndarray
    point_offset: np.ndarray
    point_loop: np.ndarray
    point_role: np.ndarray
    yarn_offsets: np.ndarray
    yarn_closed: np.ndarray
    yarn_kind: np.ndarray
    yarn_row: np.ndarray

    @property
    def n_yarns(self) -> int:
        return len(self.yarn_offsets) - 1

    @property
    def n_points(self) -> int:
        return len(self.point_position)
