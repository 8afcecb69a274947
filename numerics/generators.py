"""Built-in input meshes, so a scene needs no file. Units are the scene's units.

All generators return (vertices (V, 3) float64, offsets (F+1,) int64, corners (C,) int64) with
faces counter-clockwise seen from the front (the outside of tubes and hats); +y is "up", the
direction the garment is knitted in when it is seeded at its lowest border.
"""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray, np.ndarray]


def _grid_quads(n_rows: int, n_cols: int, wrap: bool) -> np.ndarray:
    """(n_rows * n_cols', 4) quads over a (n_rows+1) x n_ring vertex grid, row-major."""
    ring = n_cols if wrap else n_cols + 1
    i, j = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    j1 = (j + 1) % ring if wrap else j + 1
    v00 = i * ring + j
    v01 = i * ring + j1
    v11 = (i + 1) * ring + j1
    v10 = (i + 1) * ring + j
    return np.stack([v00, v01, v11, v10], axis=-1).reshape(-1, 4).astype(np.int64)


def _as_polygons(quads: np.ndarray, extra: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    faces = [q for q in quads] + (extra or [])
    sizes = np.array([len(f) for f in faces], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    corners = np.concatenate(faces).astype(np.int64) if faces else np.zeros(0, np.int64)
    return offsets, corners


def _check_counts(**counts: int) -> None:
    for name, value in counts.items():
        if int(value) != value or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")


def sheet(width: float = 1.0, height: float = 1.0, columns: int = 8, rows: int = 8) -> Mesh:
    """Flat quad sheet in the z = 0 plane, x in [0, width], y in [0, height], front towards +z."""
    _check_counts(columns=columns, rows=rows)
    x, y = np.meshgrid(np.linspace(0, width, columns + 1), np.linspace(0, height, rows + 1))
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    return (vertices, *_as_polygons(_grid_quads(rows, columns, wrap=False)))


def tapered_tube(radius_bottom: float = 0.5, radius_top: float = 0.5, height: float = 1.0,
                 segments: int = 16, rings: int = 8) -> Mesh:
    """Open tube (cone frustum when the radii differ) around the y axis, y in [0, height]."""
    _check_counts(segments=segments, rings=rings)
    if segments < 3:
        raise ValueError("segments must be at least 3")
    t = np.linspace(0.0, 1.0, rings + 1)
    radius = radius_bottom + (radius_top - radius_bottom) * t
    theta = 2 * np.pi * np.arange(segments) / segments
    r, th = np.meshgrid(radius, theta, indexing="ij")
    y = np.repeat(t * height, segments).reshape(rings + 1, segments)
    vertices = np.stack([(r * np.cos(th)).ravel(), y.ravel(), (-r * np.sin(th)).ravel()], axis=1)
    return (vertices, *_as_polygons(_grid_quads(rings, segments, wrap=True)))


def tube(radius: float = 0.5, height: float = 1.0, segments: int = 16, rings: int = 8) -> Mesh:
    """Open cylinder of the given radius around the y axis, y in [0, height]."""
    return tapered_tube(radius, radius, height, segments, rings)


def hat(radius: float = 0.5, segments: int = 16, rings: int = 6) -> Mesh:
    """Hemisphere with its open brim on y = 0, closing at the crown (0, radius, 0).

    Rings of quads up to the last ring, then a fan of triangles around the crown vertex.
    """
    _check_counts(segments=segments, rings=rings)
    if segments < 3:
        raise ValueError("segments must be at least 3")
    phi = 0.5 * np.pi * np.arange(rings) / rings
    theta = 2 * np.pi * np.arange(segments) / segments
    p, th = np.meshgrid(phi, theta, indexing="ij")
    ring_r = radius * np.cos(p)
    vertices = np.stack([(ring_r * np.cos(th)).ravel(), (radius * np.sin(p)).ravel(),
                         (-ring_r * np.sin(th)).ravel()], axis=1)
    crown = len(vertices)
    vertices = np.vstack([vertices, [[0.0, radius, 0.0]]])
    quads = _grid_quads(rings - 1, segments, wrap=True) if rings > 1 else np.zeros((0, 4), np.int64)
    top = (rings - 1) * segments
    fan = [np.array([top + j, top + (j + 1) % segments, crown], dtype=np.int64)
           for j in range(segments)]
    return (vertices, *_as_polygons(quads, fan))


def _triangles(points: np.ndarray, tris: np.ndarray) -> Mesh:
    return (np.ascontiguousarray(points, np.float64),
            np.arange(0, 3 * len(tris) + 1, 3, dtype=np.int64), tris.ravel().astype(np.int64))


def ellipsoid(radius_x: float = 0.1, radius_y: float = 0.15, radius_z: float = 0.1,
              segments: int = 24) -> Mesh:
    """A closed triangle mesh (an irregular one: VTK's latitude-longitude sphere, poles on the y
    axis) of the ellipsoid with these radii, centred at the origin, front outwards."""
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    _check_counts(segments=segments)
    if segments < 4:
        raise ValueError("segments must be at least 4")
    src = vtk.vtkSphereSource()
    src.SetThetaResolution(segments)
    src.SetPhiResolution(max(segments // 2, 3))
    src.SetRadius(1.0)
    src.Update()
    out = src.GetOutput()
    P = vtk_to_numpy(out.GetPoints().GetData()).astype(np.float64)
    T = vtk_to_numpy(out.GetPolys().GetConnectivityArray()).reshape(-1, 3).astype(np.int64)
    P = np.stack([P[:, 0] * radius_x, P[:, 2] * radius_y, -P[:, 1] * radius_z], axis=1)
    return _outwards(P, T, np.zeros((1, 3)), np.zeros((1, 3)))


def _outwards(P: np.ndarray, T: np.ndarray, a: np.ndarray, b: np.ndarray) -> Mesh:
    """The triangles turned so that their normals point away from the nearest of the segments
    a[i] -> b[i] (the shape's skeleton)."""
    n = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    c = P[T].mean(axis=1)
    ab = b - a
    f = np.clip(np.einsum("csi,si->cs", c[:, None, :] - a[None], ab)
                / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
    near = a[None] + f[:, :, None] * ab[None]
    d = np.linalg.norm(c[:, None, :] - near, axis=2)
    out = c - near[np.arange(len(c)), np.argmin(d, axis=1)]
    if np.einsum("ij,ij->i", n, out).sum() < 0:
        T = T[:, ::-1]
    return _triangles(P, T)


def _skeleton_surface(a: np.ndarray, b: np.ndarray, radii: np.ndarray, lo: np.ndarray,
                      hi: np.ndarray, cells: int, blend: float) -> tuple[np.ndarray, np.ndarray]:
    """(P (n, 3), T (m, 3)): the isosurface (marching cubes, so its triangles are irregular)
    of a smooth union of capsules round the bones a[i] -> b[i] (k, 3) of radii (k,), blended
    over ``blend`` (an exponential smooth minimum), on a grid of ``cells`` across the box lo
    to hi (3,), whose planes cut the shape open where it leaves the box; triangles oriented
    away from the bones."""
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

    step = (hi - lo).max() / cells
    dims = np.ceil((hi - lo) / step).astype(int) + 1
    axes = [lo[k] + step * np.arange(dims[k]) for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    p = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    field = np.empty(len(p))
    ab = b - a
    for lo_i in range(0, len(p), 200_000):                # bounded memory per block
        q = p[lo_i:lo_i + 200_000]
        f = np.clip(np.einsum("psi,si->ps", q[:, None, :] - a[None], ab) / (ab * ab).sum(1),
                    0, 1)
        d = np.linalg.norm(q[:, None, :] - (a[None] + f[:, :, None] * ab[None]), axis=2) - radii
        m = d.min(axis=1, keepdims=True)
        field[lo_i:lo_i + 200_000] = m[:, 0] - blend * np.log(np.exp(-(d - m) / blend).sum(axis=1))
    img = vtk.vtkImageData()
    img.SetDimensions(*dims)
    img.SetOrigin(*lo)
    img.SetSpacing(step, step, step)
    img.GetPointData().SetScalars(numpy_to_vtk(field.reshape(dims[::-1].tolist()[::-1],
                                                             order="C").ravel(order="F"),
                                               deep=True))
    mc = vtk.vtkFlyingEdges3D()
    mc.SetInputData(img)
    mc.SetValue(0, 0.0)
    mc.ComputeNormalsOff()
    clean = vtk.vtkCleanPolyData()
    clean.SetInputConnection(mc.GetOutputPort())
    clean.Update()
    out = clean.GetOutput()
    P = vtk_to_numpy(out.GetPoints().GetData()).astype(np.float64)
    T = vtk_to_numpy(out.GetPolys().GetConnectivityArray()).reshape(-1, 3).astype(np.int64)
    area = np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1)
    T = T[area > 1e-12 * step * step]
    used = np.unique(T)
    remap = np.full(len(P), -1)
    remap[used] = np.arange(len(used))
    return P[used], remap[T]


def branching_tube(radius: float = 0.05, trunk: float = 0.2, branch: float = 0.2,
                   spread: float = 0.12, cells: int = 48) -> Mesh:
    """An open triangle mesh of a tube that splits into two (trousers, a sleeve into fingers):
    the isosurface (marching cubes on a grid of ``cells`` across, so its triangles are
    irregular) of a smooth union of a trunk along y from -trunk to 0 and two branches from
    the origin to (+-spread, branch), cut open by the grid's bottom and top planes."""
    _check_counts(cells=cells)
    if not (radius > 0 and trunk > radius and branch > radius and spread > radius):
        raise ValueError("the trunk, branch and spread must be longer than the radius")
    a = np.array([[0.0, -trunk - radius, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([[0.0, 0.0, 0.0], [spread, branch + radius, 0.0], [-spread, branch + radius, 0.0]])
    lo = np.array([-spread - 2 * radius, -trunk, -2 * radius])
    hi = np.array([spread + 2 * radius, branch, 2 * radius])
    P, T = _skeleton_surface(a, b, np.full(3, radius), lo, hi, cells, 0.5 * radius)
    return _outwards(P, T, a, b)


def glove(finger: float = 0.009, palm: float = 0.09, cells: int = 96) -> Mesh:
    """An open triangle mesh of a glove: a flat palm (three capsules side by side, blended)
    open at the wrist (y = 0), four fingers of radius ``finger`` whose bases and lengths
    differ as a hand's do, and a thumb leaving the palm's side lower down, angled out; the
    tips are closed. ``palm``: the palm's height, wrist to the finger bases; the hand is about
    ``palm`` wide."""
    _check_counts(cells=cells)
    if not (finger > 0 and palm > 4 * finger):
        raise ValueError("the palm must be more than four finger radii tall")
    w = palm / 4                                   # finger spacing across the palm
    thick = 1.6 * finger                           # the palm's half thickness
    a = [[x, -thick, 0.0] for x in (-1.2 * w, 0.0, 1.2 * w)]
    b = [[x, palm, 0.0] for x in (-1.2 * w, 0.0, 1.2 * w)]
    radii = [thick] * 3
    for x, base, length in ((-1.5 * w, 0.96, 0.62), (-0.5 * w, 1.0, 0.8), (0.5 * w, 0.98, 0.74),
                            (1.5 * w, 0.92, 0.56)):        # little, ring, middle, index
        a.append([x, base * palm, 0.0])
        b.append([x * 1.08, (base + length) * palm, 0.0])
        radii.append(finger)
    a.append([1.5 * w, 0.35 * palm, 0.0])                  # the thumb
    b.append([2.9 * w, 0.8 * palm, 0.0])
    radii.append(1.1 * finger)
    a, b, radii = np.asarray(a), np.asarray(b), np.asarray(radii)
    ends = np.vstack([a, b])
    lo = np.array([ends[:, 0].min() - 2 * thick, 0.0, -2 * thick])
    hi = np.array([ends[:, 0].max() + 2 * thick, ends[:, 1].max() + 2 * finger, 2 * thick])
    P, T = _skeleton_surface(a, b, radii, lo, hi, cells, 0.4 * finger)
    return _outwards(P, T, a, b)


SWEATER_BLEND = 0.8                    # the sweater's armpits, blended over this many sleeve radii


def sweater(body: float = 0.16, length: float = 0.5, sleeve: float = 0.05,
            sleeve_length: float = 0.45, neck: float = 0.07, drop: float = 0.3,
            cells: int = 110) -> Mesh:
    """An open triangle mesh of a sweater: a body (two capsules side by side, a flattened
    tube of half width ``body``) from the hem (y = 0) up to the shoulders, open at the hem,
    the neck (a short collar of radius ``neck`` on top) and the cuffs of two sleeves of
    radius ``sleeve`` that leave the shoulders sloping down and out (``drop`` per unit out),
    blended into the body over a sleeve's radius (a smooth armpit)."""
    _check_counts(cells=cells)
    if not (body > sleeve > 0 and neck > 0 and length > 2 * body and sleeve_length > body):
        raise ValueError("the body must be wider than a sleeve and longer than it is wide")
    thick = 0.55 * body
    top = length - thick
    a = np.array([[-0.45 * body, -thick, 0.0], [0.45 * body, -thick, 0.0],
                  [0.0, top, 0.0],
                  [-0.75 * body, length - 1.2 * sleeve, 0.0], [0.75 * body, length - 1.2 * sleeve, 0.0]])
    b = np.array([[-0.45 * body, top, 0.0], [0.45 * body, top, 0.0],
                  [0.0, length + 0.6 * neck, 0.0],
                  [-0.75 * body - sleeve_length, length - 1.2 * sleeve - drop * sleeve_length, 0.0],
                  [0.75 * body + sleeve_length, length - 1.2 * sleeve - drop * sleeve_length, 0.0]])
    radii = np.array([thick, thick, neck, sleeve, sleeve])
    lo = np.array([-0.75 * body - 0.9 * sleeve_length, 0.0, -2 * thick])
    hi = np.array([0.75 * body + 0.9 * sleeve_length, length + 0.45 * neck, 2 * thick])
    P, T = _skeleton_surface(a, b, radii, lo, hi, cells, SWEATER_BLEND * sleeve)
    return _outwards(P, T, a, b)


def poncho(width: float = 0.8, neck: float = 0.12, slope: float = 0.7, segments: int = 96,
           rings: int = 24) -> Mesh:
    """A poncho: a square of side ``width`` with a round neck hole of radius ``neck`` at its
    centre, draped as a cone from the neck (falling ``slope`` per unit out); quads between
    ``segments`` rays from the neck to the square's border and ``rings`` steps along each."""
    _check_counts(segments=segments, rings=rings)
    if not (0 < neck < 0.4 * width and slope >= 0 and segments >= 8):
        raise ValueError("the neck must be narrower than the poncho, with 8 segments or more")
    theta = 2 * np.pi * np.arange(segments) / segments
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    border = 0.5 * width / np.abs(d).max(axis=1)             # the ray's distance to the square
    u = np.linspace(0.0, 1.0, rings + 1)
    r = neck + u[:, None] * (border - neck)[None]            # (rings + 1, segments)
    x, z = r * d[None, :, 0], r * d[None, :, 1]
    y = -slope * (r - neck)
    vertices = np.stack([x.ravel(), y.ravel(), -z.ravel()], axis=1)
    quads = _grid_quads(rings, segments, wrap=True)
    return (vertices, *_as_polygons(quads))


GENERATORS = {"sheet": sheet, "tube": tube, "tapered_tube": tapered_tube, "hat": hat,
              "ellipsoid": ellipsoid, "branching_tube": branching_tube, "glove": glove,
              "sweater": sweater, "poncho": poncho}

from stitchmesh.numerics import garment_shapes  # noqa: E402  (issue 29's suite; imports none of these)

GENERATORS.update(garment_shapes.GENERATORS)
