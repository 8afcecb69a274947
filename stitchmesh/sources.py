"""Input polygon meshes: files (OBJ and OFF read here, keeping face order; every other format
through meshio) and the built-in generators of ``stitchmesh.numerics.generators``."""

from __future__ import annotations

import inspect
import os
from dataclasses import dataclass

import numpy as np

from stitchmesh.errors import MeshError
from stitchmesh.formats.schema import MAX_COORDINATE
from stitchmesh.numerics import generators

POLYGON_CELL_TYPES = ("triangle", "quad", "polygon")


@dataclass(frozen=True)
class PolygonMesh:
    """vertices: (V, 3) float64; offsets: (F+1,) int64; corners: (C,) int64; source: description."""

    vertices: np.ndarray
    offsets: np.ndarray
    corners: np.ndarray
    source: str


def _pack(faces: list[list[int]], path: str = "") -> tuple[np.ndarray, np.ndarray]:
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    try:
        corners = np.fromiter((v for f in faces for v in f), dtype=np.int64, count=int(offsets[-1]))
    except OverflowError:
        f = next(i for i, face in enumerate(faces) if any(abs(v) >= 2 ** 63 for v in face))
        raise MeshError(f"face {f} names a vertex index too large for any mesh", path=path,
                        element=f"face {f}", fix="repair the face's vertex indices") from None
    return offsets, corners


def read_obj(path: str) -> PolygonMesh:
    """Wavefront OBJ: ``v`` and ``f`` records (``f a/b/c``; negative indices allowed)."""
    vertices: list[list[float]] = []
    faces: list[list[int]] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line_no, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                try:
                    vertices.append([float(x) for x in parts[1:4]])
                except ValueError:
                    raise MeshError("vertex coordinates are not numbers", path=path,
                                    element=f"line {line_no}, column {line.find(parts[1]) + 1}",
                                    fix="write 'v x y z' with three numbers") from None
                if len(vertices[-1]) != 3:
                    raise MeshError("a vertex needs three coordinates", path=path,
                                    element=f"line {line_no}, column 1", fix="write 'v x y z'")
            elif parts[0] == "f":
                face = []
                for tok in parts[1:]:
                    col = line.find(tok) + 1
                    try:
                        idx = int(tok.split("/")[0])
                    except ValueError:
                        raise MeshError(f"face index {tok!r} is not an integer", path=path,
                                        element=f"line {line_no}, column {col}",
                                        fix="write 'f i j k ...' with 1-based vertex indices") from None
                    if idx == 0:
                        raise MeshError("OBJ vertex indices start at 1; got 0", path=path,
                                        element=f"line {line_no}, column {col}",
                                        fix="use 1-based indices")
                    face.append(idx - 1 if idx > 0 else len(vertices) + idx)
                faces.append(face)
    if not faces:
        raise MeshError("the file holds no faces", path=path, fix="export the mesh with its polygons")
    offsets, corners = _pack(faces, path)
    return PolygonMesh(np.asarray(vertices, dtype=np.float64).reshape(-1, 3), offsets, corners, path)


def read_off(path: str) -> PolygonMesh:
    """OFF: header, counts, vertex lines, face lines ``n i0 ... in-1`` (0-based)."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = [(i, ln.split("#")[0].split()) for i, ln in enumerate(fh, 1)]
    lines = [(i, p) for i, p in lines if p]
    if not lines or not lines[0][1][0].endswith("OFF"):
        raise MeshError("missing the OFF header", path=path, element="line 1, column 1",
                        fix="start the file with 'OFF'")
    body = lines[1:] if len(lines[0][1]) == 1 else [(lines[0][0], lines[0][1][1:])] + lines[1:]
    try:
        n_v, n_f = int(body[0][1][0]), int(body[0][1][1])
        short = next(((ln, p) for ln, p in body[1:1 + n_v] if len(p) < 3), None)
        if short is not None:
            raise MeshError(f"the vertex line has {len(short[1])} coordinates, not 3", path=path,
                            element=f"line {short[0]}, column 1",
                            fix="write x y z on every vertex line (OFF is 3-D)")
        vertices = np.array([[float(x) for x in p[:3]] for _, p in body[1:1 + n_v]], dtype=np.float64)
        faces = []
        for line_no, p in body[1 + n_v:1 + n_v + n_f]:
            k = int(p[0])
            if len(p) < k + 1:
                raise MeshError(f"face line lists fewer than {k} vertices", path=path,
                                element=f"line {line_no}, column 1", fix="repair the face line")
            faces.append([int(x) for x in p[1:k + 1]])
    except (ValueError, IndexError):
        raise MeshError("malformed OFF body (counts, vertex or face lines)", path=path,
                        fix="check the counts line and the numbers of vertex and face lines") from None
    if len(vertices) != n_v or len(faces) != n_f:
        raise MeshError(f"the header promises {n_v} vertices and {n_f} faces; the file is shorter",
                        path=path, fix="the file looks truncated: export it again")
    offsets, corners = _pack(faces, path)
    return PolygonMesh(vertices.reshape(-1, 3), offsets, corners, path)


def read_meshio(path: str) -> PolygonMesh:
    """Any polygon mesh that meshio reads; polygon cell blocks are concatenated in file order."""
    import meshio

    try:
        mesh = meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio raises many types, and sys.exit in places
        raise MeshError(f"meshio cannot read the file: {exc}", path=path,
                        fix="convert it to OBJ, OFF, PLY or VTU") from None
    faces: list[list[int]] = []
    for block in mesh.cells:
        if block.type in POLYGON_CELL_TYPES or block.type.startswith("polygon"):
            faces.extend(np.asarray(block.data).tolist())
        elif block.type not in ("vertex", "line"):
            raise MeshError(f"cells of type {block.type!r} are not polygons", path=path,
                            fix="extract the surface of the volume mesh first")
    if not faces:
        raise MeshError("the file holds no polygon faces", path=path,
                        fix="export the surface mesh with its polygons")
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.shape[1] == 2:
        points = np.hstack([points, np.zeros((len(points), 1))])
    offsets, corners = _pack(faces, path)
    return PolygonMesh(points, offsets, corners, path)


VTK_POLYGON_TYPES = (5, 7, 9)       # VTK_TRIANGLE, VTK_POLYGON, VTK_QUAD
VTK_SKIPPED_TYPES = (0, 1, 2, 3, 4)  # empty, vertex, poly-vertex, line, poly-line


def _cell_types(grid):
    """(N,) VTK cell type of every cell (GetCellTypes() in VTK 9.6+, GetCellTypesArray before)."""
    from vtk.util.numpy_support import vtk_to_numpy

    try:
        array = grid.GetCellTypes()
    except TypeError:
        array = None
    if array is None or not hasattr(array, "GetNumberOfTuples"):
        array = grid.GetCellTypesArray()
    return vtk_to_numpy(array)


def read_vtk(path: str) -> PolygonMesh:
    """A .vtu / .vtp (VTK XML) or legacy .vtk file, read with VTK itself (meshio cannot read
    polygon cells), polygon cells in file order."""
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    errors: list[str] = []
    ext = os.path.splitext(path)[1].lower()
    reader = {".vtu": vtk.vtkXMLUnstructuredGridReader, ".vtp": vtk.vtkXMLPolyDataReader,
              ".vtk": vtk.vtkGenericDataObjectReader}[ext]()
    if ext != ".vtk" and not reader.CanReadFile(path):
        raise MeshError("not a VTK XML file, or truncated or corrupt", path=path,
                        fix="export it again, or convert it to OBJ or PLY")
    for obj in (reader, reader.GetExecutive()):
        obj.AddObserver("ErrorEvent", lambda caller, event: errors.append(event))
    vtk.vtkObject.GlobalWarningDisplayOff()
    reader.SetFileName(path)
    reader.Update()
    data = reader.GetOutput()
    if data is not None and not isinstance(data, (vtk.vtkPolyData, vtk.vtkUnstructuredGrid)):
        raise MeshError(f"the file holds a {data.GetClassName()}, not a polygon mesh", path=path,
                        fix="extract its surface as polygons (ParaView: Extract Surface) and save "
                            "that")
    if errors or data is None or data.GetNumberOfPoints() == 0:
        raise MeshError("VTK cannot read the file (truncated, corrupt, or without points)",
                        path=path, fix="export it again, or convert it to OBJ or PLY")
    points = vtk_to_numpy(data.GetPoints().GetData()).astype(np.float64).reshape(-1, 3)
    if isinstance(data, vtk.vtkPolyData):
        cells, types = data.GetPolys(), None
        if data.GetStrips().GetNumberOfCells():
            raise MeshError("the file holds triangle strips", path=path,
                            fix="triangulate the strips (ParaView: Triangulate) and save again")
    else:
        cells = data.GetCells()
        types = _cell_types(data) if data.GetNumberOfCells() else None
    offsets = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64)
    conn = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64)
    if types is not None:
        bad = np.flatnonzero(~np.isin(types, VTK_POLYGON_TYPES + VTK_SKIPPED_TYPES))
        if bad.size:
            raise MeshError(f"cell {bad[0]} is of VTK type {types[bad[0]]}, not a polygon", path=path,
                            element=f"cell {bad[0]}", fix="extract the surface of the volume mesh first")
        keep = np.isin(types, VTK_POLYGON_TYPES)
        sizes = np.diff(offsets)[keep]
        starts = offsets[:-1][keep]
        conn = conn[np.repeat(starts, sizes) + np.arange(sizes.sum()) - np.repeat(np.cumsum(sizes) - sizes, sizes)]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    if len(offsets) < 2:
        raise MeshError("the file holds no polygon faces", path=path,
                        fix="export the surface mesh with its polygons")
    bad = np.flatnonzero((conn < 0) | (conn >= len(points)))
    if bad.size:
        raise MeshError(f"a cell names point {conn[bad[0]]}, but there are {len(points)}", path=path,
                        fix="export the mesh again")
    return PolygonMesh(points, offsets, conn, path)


READERS = {".obj": read_obj, ".off": read_off, ".vtu": read_vtk, ".vtp": read_vtk, ".vtk": read_vtk}


def read_mesh_file(path: str, named_on_command_line: bool = False) -> PolygonMesh:
    """Read a polygon mesh file, choosing the reader by extension; its coordinates must be
    finite and within MAX_COORDINATE."""
    if not os.path.isfile(path):
        raise MeshError("input mesh file not found", path=path,
                        fix="check the path given on the command line" if named_on_command_line
                        else "check the scene's input path in pipeline.toml (relative to that file)")
    if os.path.getsize(path) == 0:
        raise MeshError("the file is empty", path=path, fix="export the mesh again")
    reader = READERS.get(os.path.splitext(path)[1].lower(), read_meshio)
    mesh = reader(path)
    bad = np.flatnonzero(~(np.abs(mesh.vertices) <= MAX_COORDINATE).all(axis=1))
    if bad.size:
        raise MeshError(f"vertex position {mesh.vertices[bad[0]].tolist()} is not finite or lies "
                        f"beyond {MAX_COORDINATE:g} units", path=path, element=f"vertex {bad[0]}",
                        fix="scale the model to a garment's size (and set the scene's units)")
    return mesh


def load_source(spec, named_on_command_line: bool = False) -> tuple[PolygonMesh, str]:
    """(the mesh, its file's SHA-256 or "" for a generator) of a stage's input: a file path,
    or a scene's { generator = ..., ... } table."""
    if isinstance(spec, dict):
        return generate(spec["generator"], {k: v for k, v in spec.items() if k != "generator"}), ""
    from stitchmesh.formats.hdf5 import file_sha256

    return read_mesh_file(spec, named_on_command_line), file_sha256(spec)


def generate(name: str, params: dict) -> PolygonMesh:
    """Run a built-in generator by name with keyword parameters."""
    gen = generators.GENERATORS[name]
    v, o, c = gen(**params)
    described = ", ".join(f"{k}={params[k]}" for k in sorted(params))
    return PolygonMesh(v, o, c, f"generator:{name}({described})")


def generator_parameters(name: str) -> dict[str, object]:
    """Default keyword parameters of a generator, for validating pipeline.toml."""
    sig = inspect.signature(generators.GENERATORS[name])
    return {k: p.default for k, p in sig.parameters.items()}
