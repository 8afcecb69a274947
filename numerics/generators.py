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


GENERATORS = {"sheet": sheet, "tube": tube, "tapered_tube": tapered_tube, "hat": hat}
