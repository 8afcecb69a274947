"""VTK views of stage files for ParaView 5.11 and newer (XML .vtu, format version 0.1/1.0,
binary + zlib). Polygon faces with cell data, and edges as line cells with their labels."""

from __future__ import annotations

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

from stitchmesh.formats.atomic import write_bytes, write_text
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import (EDGE_LABEL_NAMES, FLAG_CABLE, FLAG_MISMATCH, FLAG_SEAM,
                                       SHAPE_NAMES)

FACE_ARRAYS = ("face_id", "row", "bottom_count", "top_count", "shape", "wale_direction",
               "input_face")
STITCH_FACE_ARRAYS = ("stitch_type",)
EDGE_ARRAYS = ("edge_id", "label", "border", "mismatch", "seam", "cable")


def _add_array(data: vtk.vtkDataSetAttributes | vtk.vtkFieldData, name: str, values) -> None:
    arr = np.ascontiguousarray(values)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    v = numpy_to_vtk(arr, deep=True)
    v.SetName(name)
    data.AddArray(v)


def _add_strings(fd: vtk.vtkFieldData, name: str, strings: list[str]) -> None:
    s = vtk.vtkStringArray()
    s.SetName(name)
    for text in strings:
        s.InsertNextValue(text)
    fd.AddArray(s)


def cell_grid(points: np.ndarray, offsets: np.ndarray, connectivity: np.ndarray,
              cell_type: int, cell_data: dict | None = None, point_data: dict | None = None,
              field_strings: dict | None = None) -> vtk.vtkUnstructuredGrid:
    """An unstructured grid of one cell type (VTK_POLYGON, VTK_LINE or VTK_POLY_LINE).

    points: (V, 3) float64; offsets: (N+1,) int64; connectivity: (offsets[-1],) int64.
    """
    grid = vtk.vtkUnstructuredGrid()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=True))
    grid.SetPoints(pts)
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.ascontiguousarray(offsets, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(np.ascontiguousarray(connectivity, dtype=np.int64), deep=True))
    types = np.full(len(offsets) - 1, cell_type, dtype=np.uint8)
    grid.SetCells(numpy_to_vtk(types, deep=True, array_type=vtk.VTK_UNSIGNED_CHAR), cells)
    for name, values in (cell_data or {}).items():
        _add_array(grid.GetCellData(), name, values)
    for name, values in (point_data or {}).items():
        _add_array(grid.GetPointData(), name, values)
    for name, strings in (field_strings or {}).items():
        _add_strings(grid.GetFieldData(), name, strings)
    return grid


def faces_grid(mesh: KnitMesh) -> vtk.vtkUnstructuredGrid:
    """Faces as polygon cells with the cell arrays listed in SCHEMA.md (section VTK files)."""
    sizes = mesh.face_sizes()
    cell_data = {
        "face_id": np.arange(mesh.n_faces, dtype=np.int64),
        "row": mesh.face_row.astype(np.int32),
        "bottom_count": mesh.face_bottom_count.astype(np.int32),
        "top_count": (sizes - 2 - mesh.face_bottom_count).astype(np.int32),
        "shape": mesh.face_shape(),
        "wale_direction": mesh.wale_direction(),
        "input_face": (mesh.face_parent if mesh.face_parent is not None
                       else np.arange(mesh.n_faces)).astype(np.int64),
    }
    strings = {"shape_names": list(SHAPE_NAMES)}
    if mesh.is_stitch_mesh:
        cell_data["stitch_type"] = mesh.face_stitch_type.astype(np.int32)
        for name in ("face_stretch_area", "face_stretch_course", "face_stretch_wale"):
            value = getattr(mesh, name)
            if value is not None:
                cell_data[name[len("face_"):]] = value
        if mesh.stitch_type_colours is not None:
            cell_data["stitch_colour"] = mesh.stitch_type_colours[mesh.face_stitch_type]
        strings["stitch_type_names"] = list(mesh.stitch_type_names)
    return cell_grid(mesh.vertices, mesh.face_offsets, mesh.face_vertices, vtk.VTK_POLYGON,
                     cell_data, field_strings=strings)


def edges_grid(mesh: KnitMesh) -> vtk.vtkUnstructuredGrid:
    """Edges as line cells: label (1 wale, 2 course) and flag arrays for colouring."""
    n = mesh.n_edges
    flags = mesh.edge_flags
    cell_data = {
        "edge_id": np.arange(n, dtype=np.int64),
        "label": mesh.edge_label.astype(np.int8),
        "border": (mesh.edge_faces[:, 1] < 0).astype(np.uint8),
        "mismatch": ((flags & FLAG_MISMATCH) != 0).astype(np.uint8),
        "seam": ((flags & FLAG_SEAM) != 0).astype(np.uint8),
        "cable": ((flags & FLAG_CABLE) != 0).astype(np.uint8),
    }
    names = [EDGE_LABEL_NAMES[k] for k in sorted(EDGE_LABEL_NAMES)]
    offsets = np.arange(0, 2 * n + 1, 2, dtype=np.int64)
    return cell_grid(mesh.vertices, offsets, mesh.edges.ravel(), vtk.VTK_LINE, cell_data,
                     field_strings={"label_names": names})


def marked_faces_grid(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                      marked: np.ndarray, reason: np.ndarray | None = None) -> vtk.vtkUnstructuredGrid:
    """Polygon cells with ``offending`` (1 on the faces at fault) for a stage's failure report."""
    n_faces = len(offsets) - 1
    flag = np.zeros(n_faces, dtype=np.uint8)
    flag[np.asarray(marked, dtype=np.int64)] = 1
    cell_data = {"face_id": np.arange(n_faces, dtype=np.int64), "offending": flag}
    if reason is not None:
        cell_data["reason"] = np.asarray(reason, dtype=np.int32)
    return cell_grid(vertices, offsets, corners, vtk.VTK_POLYGON, cell_data)


def xml_bytes(writer, data, path: str = "") -> bytes:
    """The binary, zlib-compressed XML that ``writer`` makes of ``data``, built in memory (the
    same bytes it would write to a file); OSError naming ``path`` where VTK fails."""
    writer.WriteToOutputStringOn()
    writer.SetInputData(data)
    writer.SetDataModeToBinary()
    writer.SetCompressorTypeToZLib()
    if writer.Write() != 1 or writer.GetErrorCode() != 0:
        raise OSError(f"VTK could not write {path or 'the view'} (error code "
                      f"{writer.GetErrorCode()})")
    text = writer.GetOutputString()
    return text if isinstance(text, bytes) else text.encode("utf-8", "surrogateescape")


def _write_xml(path: str, writer, data) -> None:
    """Write VTK data atomically as binary, zlib-compressed XML with ``writer``: the bytes are
    made in memory and written with plain os writes (a full disk: DiskFullError, nothing
    left behind)."""
    write_bytes(path, xml_bytes(writer, data, path))


def write_vtu(path: str, grid: vtk.vtkUnstructuredGrid) -> None:
    """Write an unstructured grid atomically as binary, zlib-compressed XML (.vtu)."""
    _write_xml(path, vtk.vtkXMLUnstructuredGridWriter(), grid)


YARN_POINT_ARRAYS = ("radius", "yarn_id", "stitch_face", "stitch_type", "loop_id")
YARN_CELL_ARRAYS = ("yarn_id", "closed", "kind", "row")


def sample_yarns(yarns, per_segment: int = 4):
    """(points (S, 3), parameter (S,) control-point index + t within its yarn, yarn (S,),
    lines: list of point-id arrays, one per yarn, closed ones ending at their first point):
    every yarn sampled from its uniform Catmull-Rom curve (numerics.splines)."""
    from stitchmesh.numerics.splines import sample

    pts, par, yarn, lines = [], [], [], []
    start = 0
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        lo, hi = int(off[y]), int(off[y + 1])
        closed = bool(yarns.yarn_closed[y])
        p, t = sample(yarns.point_position[lo:hi], closed, per_segment)
        pts.append(p)
        par.append(t)
        yarn.append(np.full(len(p), y))
        ids = np.arange(start, start + len(p))
        lines.append(np.append(ids, start) if closed else ids)
        start += len(p)
    cat = lambda a, d: np.concatenate(a).astype(d) if a else np.zeros((0,) if d != "p" else (0, 3))
    return (np.concatenate(pts) if pts else np.zeros((0, 3)), cat(par, np.float64),
            cat(yarn, np.int64), lines)


def yarns_polydata(yarns, per_segment: int = 4, face_stitch_type=None,
                   stitch_type_names=None) -> vtk.vtkPolyData:
    """The yarns as poly-lines (one cell per yarn) sampled from their Catmull-Rom curves
    (per_segment points per segment), for ParaView's Tube filter with "Vary Radius: By Absolute
    Scalar" on the point array ``radius``. Point arrays: radius (linear between control
    points), yarn_id, stitch_face, stitch_type (face_stitch_type of the stitch face; the cable
    face's pieces get the extra name "cable") and loop_id (of the segment's first control point);
    cell arrays: yarn_id, closed, kind (names in the field array yarn_kind_names), row."""
    from stitchmesh.formats.schema import POINT_ROLE_NAMES, YARN_KIND_NAMES

    points, par, yarn, lines = sample_yarns(yarns, per_segment)
    off = yarns.yarn_offsets
    lo = off[:-1][yarn]
    n = np.diff(off)[yarn]
    i0 = lo + np.floor(par).astype(np.int64) % np.maximum(n, 1)
    i1 = lo + (np.floor(par).astype(np.int64) + 1) % np.maximum(n, 1)
    frac = par - np.floor(par)
    r = yarns.point_radius
    radius = (1 - frac) * r[i0] + frac * r[i1] if len(par) else np.zeros(0)
    poly = vtk.vtkPolyData()
    vpts = vtk.vtkPoints()
    vpts.SetData(numpy_to_vtk(points, deep=True))
    poly.SetPoints(vpts)
    cells = vtk.vtkCellArray()
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in lines])]).astype(np.int64)
    conn = np.concatenate(lines).astype(np.int64) if lines else np.zeros(0, np.int64)
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(conn, deep=True))
    poly.SetLines(cells)
    face = yarns.point_face[i0] if len(par) else np.zeros(0, np.int64)
    arrays = [("radius", radius.astype(np.float64)), ("yarn_id", yarn.astype(np.int32)),
              ("stitch_face", face.astype(np.int32))]
    names = list(stitch_type_names or [])
    if face_stitch_type is not None:
        st = np.where(face >= 0, np.asarray(face_stitch_type)[np.maximum(face, 0)], -1)
        cable = yarns.point_role[i0] == POINT_ROLE_NAMES.index("cable")
        st[cable] = len(names)
        arrays.append(("stitch_type", st.astype(np.int32)))
        _add_strings(poly.GetFieldData(), "stitch_type_names", names + ["cable"])
    arrays.append(("loop_id", yarns.point_loop[i0].astype(np.int32) if len(par)
                   else np.zeros(0, np.int32)))
    for name, values in arrays:
        _add_array(poly.GetPointData(), name, values)
    _add_array(poly.GetCellData(), "yarn_id", np.arange(yarns.n_yarns, dtype=np.int32))
    _add_array(poly.GetCellData(), "closed", np.asarray(yarns.yarn_closed, dtype=np.uint8))
    _add_array(poly.GetCellData(), "kind", np.asarray(yarns.yarn_kind, dtype=np.int32))
    _add_array(poly.GetCellData(), "row", np.asarray(yarns.yarn_row, dtype=np.int32))
    _add_strings(poly.GetFieldData(), "yarn_kind_names", list(YARN_KIND_NAMES))
    return poly


def write_obj_lines(path: str, yarns, per_segment: int = 4) -> None:
    """The sampled yarn centre lines as OBJ poly-lines (``v`` and one ``l`` per yarn), written
    atomically."""
    import io

    points, _, _, lines = sample_yarns(yarns, per_segment)
    out = io.StringIO()
    out.write(f"# stitchmesh yarn centre lines: {yarns.n_yarns} yarns\n")
    np.savetxt(out, points, fmt="v %.9g %.9g %.9g")
    for ids in lines:
        out.write("l " + " ".join(map(str, ids + 1)) + "\n")
    write_text(path, out.getvalue())


def write_vtp(path: str, poly: vtk.vtkPolyData) -> None:
    """Write poly data atomically as binary, zlib-compressed XML (.vtp)."""
    _write_xml(path, vtk.vtkXMLPolyDataWriter(), poly)
