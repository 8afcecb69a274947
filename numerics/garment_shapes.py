"""Garment-like test meshes (issue 29's suite), in metres: a T-shirt, a jacket open at the
front, a cap with an eye slot, a closed plush toy, a thick part with a tunnel through it, two
flat sheets and a closed capped cylinder.

Every shape returns (vertices (V, 3) float64, offsets (F+1,) int64, corners (C,) int64): a
manifold polygon mesh whose faces are counter-clockwise seen from outside, +y up (the hem,
brim or lowest part at the bottom), at a few thousand faces. The garments and the toy are
Catmull-Clark surfaces (``numerics.subdivision``) of a cage of voxel faces (the outside of a
set of boxes, with the openings' faces taken out), so they are all quads; the cap is a quad
grid with a crown fan, the cylinder a quad tube with fan-triangulated caps.
"""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray, np.ndarray]


# ---------------------------------------------------------------- voxel cages

def _voxel_faces(occupied: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outside of a set of voxels as lattice quads.

    occupied: (nx, ny, nz) bool. Returns (quads (Q, 4) lattice points as (i, j, k) flattened
    into (nx+1)(ny+1)(nz+1) ids, counter-clockwise seen from the empty side; centres (Q, 3) in
    lattice units; normals (Q, 3) unit axis vectors pointing out)."""
    shape = np.array(occupied.shape)
    padded = np.pad(occupied, 1)
    dims = shape + 1
    quads, centres, normals = [], [], []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        lo = np.take(padded, np.arange(0, padded.shape[a] - 1), axis=a)
        hi = np.take(padded, np.arange(1, padded.shape[a]), axis=a)
        for sign, inside, outside in ((1, lo, hi), (-1, hi, lo)):
            cells = np.argwhere(inside & ~outside)        # padded cell index of the lo side
            if not len(cells):
                continue
            base = cells - 1                               # lattice point of the face's corner
            base[:, a] += 1                                # the plane between lo and hi
            eb, ec = np.eye(3, dtype=np.int64)[b], np.eye(3, dtype=np.int64)[c]
            pts = np.stack([base, base + eb, base + eb + ec, base + ec], axis=1)
            if sign < 0:
                pts = pts[:, ::-1]
            ids = np.ravel_multi_index(pts.reshape(-1, 3).T, dims).reshape(-1, 4)
            quads.append(ids)
            centres.append(pts.mean(axis=1))
            n = np.zeros((len(ids), 3))
            n[:, a] = sign
            normals.append(n)
    return np.vstack(quads), np.vstack(centres), np.vstack(normals)


def _cage(occupied: np.ndarray, axes: tuple[np.ndarray, np.ndarray, np.ndarray],
          keep: np.ndarray | None = None) -> Mesh:
    """A quad cage of the voxels: lattice point (i, j, k) at (axes[0][i], axes[1][j],
    axes[2][k]) in metres; keep (Q,) bool (of _voxel_faces' order) takes the openings out."""
    quads, _, _ = _voxel_faces(occupied)
    if keep is not None:
        quads = quads[keep]
    dims = tuple(len(ax) for ax in axes)
    used, inverse = np.unique(quads, return_inverse=True)
    i, j, k = np.unravel_index(used, dims)
    vertices = np.stack([axes[0][i], axes[1][j], axes[2][k]], axis=1).astype(np.float64)
    return (vertices, np.arange(0, 4 * len(quads) + 1, 4, dtype=np.int64),
            inverse.reshape(-1).astype(np.int64))


def _smooth(mesh: Mesh, levels: int) -> Mesh:
    """The level-``levels`` Catmull-Clark quads of a polygon mesh (corner order kept)."""
    from stitchmesh.numerics.subdivision import subdivide

    if levels < 1:
        return mesh
    surface = subdivide(*mesh, levels)
    g = surface.grids
    quads = np.stack([g[:, :-1, :-1], g[:, 1:, :-1], g[:, 1:, 1:], g[:, :-1, 1:]],
                     axis=-1).reshape(-1, 4)
    used, inverse = np.unique(quads, return_inverse=True)
    return (np.ascontiguousarray(surface.vertices[used], np.float64),
            np.arange(0, 4 * len(quads) + 1, 4, dtype=np.int64),
            inverse.reshape(-1).astype(np.int64))


def _check(levels: int, **lengths: float) -> None:
    if int(levels) != levels or levels < 1:
        raise ValueError(f"levels must be a positive integer, got {levels!r}")
    for name, value in lengths.items():
        if not value > 0:
            raise ValueError(f"{name} must be a positive length, got {value!r}")


# ---------------------------------------------------------------- T-shirt and jacket

TORSO_COLUMNS, TORSO_ROWS, SLEEVE_COLUMNS, SLEEVE_ROWS = 7, 8, 3, 2
NECK_COLUMNS = (2, 3, 4)        # the torso's top faces taken out for the neck
FRONT_COLUMN = 3                # the jacket's front faces taken out, hem to neck


def _shirt_cage(width: float, length: float, depth: float, sleeve_length: float,
                drop: float, open_front: bool) -> Mesh:
    """The cage of a shirt: a torso of 7 x 8 x 2 voxels, a sleeve of 3 x 2 x 2 at each side of
    its top two rows, open at the hem, the neck (the middle three top columns) and the cuffs,
    and with ``open_front`` at the front's middle column from hem to neck; the sleeves then
    sheared down ``drop`` per metre out."""
    n_s, n_t = SLEEVE_COLUMNS, TORSO_COLUMNS
    xs = np.concatenate([np.linspace(-0.5 * width - sleeve_length, -0.5 * width, n_s + 1)[:-1],
                         np.linspace(-0.5 * width, 0.5 * width, n_t + 1),
                         np.linspace(0.5 * width, 0.5 * width + sleeve_length, n_s + 1)[1:]])
    ys = np.linspace(0.0, length, TORSO_ROWS + 1)
    zs = np.linspace(-0.5 * depth, 0.5 * depth, 3)
    occ = np.zeros((n_t + 2 * n_s, TORSO_ROWS, 2), bool)
    occ[n_s:n_s + n_t] = True
    occ[:, TORSO_ROWS - SLEEVE_ROWS:] = True
    _, centre, normal = _voxel_faces(occ)
    col = np.floor(centre[:, 0]).astype(int) - n_s          # torso column (faces along x: any)
    hem = normal[:, 1] < 0
    hem &= (col >= 0) & (col < n_t) & (centre[:, 1] == 0)
    neck = (normal[:, 1] > 0) & np.isin(col, NECK_COLUMNS)
    cuffs = (normal[:, 0] != 0) & ((centre[:, 0] == 0) | (centre[:, 0] == occ.shape[0]))
    cut = hem | neck | cuffs
    if open_front:
        cut |= (normal[:, 2] > 0) & (col == FRONT_COLUMN)
    v, o, c = _cage(occ, (xs, ys, zs), ~cut)
    out = np.maximum(np.abs(v[:, 0]) - 0.5 * width, 0.0)
    v[:, 1] -= drop * out
    return v, o, c


def shirt_sleeve_axes(width: float = 0.48, length: float = 0.64, sleeve_length: float = 0.24,
                      drop: float = 0.3) -> np.ndarray:
    """(2, 2, 3) each sleeve's axis (shoulder point, cuff point) in metres, for the shirts
    made with these parameters (right sleeve first): through the middle of the sleeve cage."""
    y = length - 0.5 * SLEEVE_ROWS * length / TORSO_ROWS
    return np.array([[[0.5 * s * width, y, 0.0],
                      [s * (0.5 * width + sleeve_length), y - drop * sleeve_length, 0.0]]
                     for s in (1.0, -1.0)])


def tshirt(width: float = 0.48, length: float = 0.64, depth: float = 0.18,
           sleeve_length: float = 0.24, drop: float = 0.3, levels: int = 2) -> Mesh:
    """A T-shirt: a flattened torso tube ``width`` x ``depth`` from the hem (y = 0, open) up
    ``length`` to the shoulders, open at the neck, with a sleeve leaving each side of the
    shoulders, ``sleeve_length`` long, sloping down ``drop`` per metre out, open at the cuff.
    Four borders (hem, neck, two cuffs), genus 0; Catmull-Clark ``levels`` of its cage (2:
    about 3,000 quads)."""
    _check(levels, width=width, length=length, depth=depth, sleeve_length=sleeve_length,
           drop=drop)
    return _smooth(_shirt_cage(width, length, depth, sleeve_length, drop, False), levels)


def jacket_open_front(width: float = 0.48, length: float = 0.64, depth: float = 0.18,
                      sleeve_length: float = 0.24, drop: float = 0.3, levels: int = 2) -> Mesh:
    """The T-shirt cut open up the front's middle (a seventh of the width) from the hem to the
    neck: one border loop runs round the hem, up a front edge, round the neck and down the
    other front edge; with the two cuffs three borders, genus 0."""
    _check(levels, width=width, length=length, depth=depth, sleeve_length=sleeve_length,
           drop=drop)
    return _smooth(_shirt_cage(width, length, depth, sleeve_length, drop, True), levels)


# ---------------------------------------------------------------- plush toy and tunnel part

def _boxes(shape: tuple[int, int, int], boxes: list[tuple[int, int, int, int, int, int]]
           ) -> np.ndarray:
    """(shape) bool: the union of boxes (x0, x1, y0, y1, z0, z1), half-open voxel ranges."""
    occ = np.zeros(shape, bool)
    for x0, x1, y0, y1, z0, z1 in boxes:
        occ[x0:x1, y0:y1, z0:z1] = True
    return occ


PLUSH_BOXES = [(2, 8, 2, 7, 0, 4),          # body
               (2, 4, 0, 2, 1, 3), (6, 8, 0, 2, 1, 3),     # legs
               (0, 2, 4, 6, 1, 3), (8, 10, 4, 6, 1, 3),    # arms
               (3, 7, 7, 10, 0, 4),         # head
               (3, 4, 10, 12, 1, 3), (6, 7, 10, 12, 1, 3)]  # ears
PLUSH_VOXELS = (10, 12, 4)


def plush_toy(unit: float = 0.02, levels: int = 2) -> Mesh:
    """A closed toy (a teddy): a body, two legs, two arms, a head and two ears, boxes of
    ``unit``-sized voxels (10 x 12 x 4 in all: 0.2 x 0.24 x 0.08 m at the default), smoothed
    by Catmull-Clark ``levels`` into quads; genus 0, no border, its feet at y = 0."""
    _check(levels, unit=unit)
    occ = _boxes(PLUSH_VOXELS, PLUSH_BOXES)
    axes = tuple(unit * np.arange(n + 1, dtype=np.float64) for n in occ.shape)
    axes = (axes[0] - 5 * unit, axes[1], axes[2] - 2 * unit)
    return _smooth(_cage(occ, axes), levels)


def tunnel_part(width: float = 0.12, height: float = 0.08, depth: float = 0.06,
                levels: int = 2) -> Mesh:
    """A thick closed block ``width`` x ``height`` x ``depth`` (6 x 4 x 3 voxels) with a
    tunnel of a third of its width by half its height straight through it along z: genus 1,
    no border, smoothed by Catmull-Clark ``levels`` (rounded edges)."""
    _check(levels, width=width, height=height, depth=depth)
    occ = _boxes((6, 4, 3), [(0, 6, 0, 4, 0, 3)])
    occ[2:4, 1:3, :] = False
    axes = (np.linspace(-0.5 * width, 0.5 * width, 7), np.linspace(0.0, height, 5),
            np.linspace(-0.5 * depth, 0.5 * depth, 4))
    return _smooth(_cage(occ, axes), levels)


# ---------------------------------------------------------------- grids: cap, sheets, cylinder

def _grid(n_rows: int, n_cols: int, wrap: bool, start: int = 0) -> np.ndarray:
    """(n_rows * n_cols, 4) quads of a (n_rows + 1) x ring vertex grid, row-major from
    ``start``; counter-clockwise when rows go up and columns go round anticlockwise."""
    ring = n_cols if wrap else n_cols + 1
    i, j = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    j1 = (j + 1) % ring if wrap else j + 1
    q = np.stack([i * ring + j, i * ring + j1, (i + 1) * ring + j1, (i + 1) * ring + j], -1)
    return start + q.reshape(-1, 4).astype(np.int64)


def _polygons(faces: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    sizes = np.array([len(f) for f in faces], dtype=np.int64)
    return (np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
            np.concatenate(faces).astype(np.int64))


def _cap_grid(radius: float, band: float, segments: int, band_rows: int, crown_rows: int
              ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(vertices (V, 3) with the crown last, quads (Q, 4) row by row, the crown fan's
    triangles) of a cap: an open cylinder band of ``radius`` from the rim (y = 0) up ``band``,
    closed by a hemisphere; theta runs from +x towards -z, so the front (+z) is at 270 deg."""
    theta = 2 * np.pi * np.arange(segments) / segments
    phi = 0.5 * np.pi * np.arange(1, crown_rows) / crown_rows
    heights = np.concatenate([np.linspace(0.0, band, band_rows + 1), band + radius * np.sin(phi)])
    ring_r = np.concatenate([np.full(band_rows + 1, radius), radius * np.cos(phi)])
    r, th = np.meshgrid(ring_r, theta, indexing="ij")
    y = np.repeat(heights, segments).reshape(len(heights), segments)
    vertices = np.stack([(r * np.cos(th)).ravel(), y.ravel(), (-r * np.sin(th)).ravel()], 1)
    rows = len(heights) - 1
    quads = _grid(rows, segments, wrap=True)
    crown = len(vertices)
    vertices = np.vstack([vertices, [[0.0, band + radius, 0.0]]])
    top = rows * segments
    fan = [np.array([top + j, top + (j + 1) % segments, crown]) for j in range(segments)]
    return vertices, quads, fan


def _kept(vertices: np.ndarray, faces: list[np.ndarray]) -> Mesh:
    """The mesh of ``faces`` over the vertices they use (the others, inside holes, go)."""
    offsets, corners = _polygons(faces)
    used, inverse = np.unique(corners, return_inverse=True)
    return vertices[used], offsets, inverse.reshape(-1).astype(np.int64)


def _check_cap(segments: int, band_rows: int, crown_rows: int, radius: float,
               band: float) -> None:
    for name, n in (("segments", segments), ("band_rows", band_rows),
                    ("crown_rows", crown_rows)):
        if int(n) != n or n < 1:
            raise ValueError(f"{name} must be a positive integer, got {n!r}")
    if segments < 12 or band_rows < 5:
        raise ValueError("an eye slot needs 12 segments and 5 band rows or more")
    _check(1, radius=radius, band=band)


def cap_with_slot(radius: float = 0.1, band: float = 0.1, segments: int = 48,
                  band_rows: int = 10, crown_rows: int = 12) -> Mesh:
    """A cap (a hood): an open cylinder band of ``radius`` from the rim (y = 0) up ``band``,
    closed by a hemisphere (a fan of triangles at the crown), with an eye slot through the
    band's front (+z): the quads of a sixth of the way round and of the band's middle fifth
    of rows to half taken out. Two borders (rim and slot), genus 0."""
    _check_cap(segments, band_rows, crown_rows, radius, band)
    vertices, quads, fan = _cap_grid(radius, band, segments, band_rows, crown_rows)
    row, col = np.divmod(np.arange(len(quads)), segments)
    front = round(0.75 * segments)                      # theta = 270 deg: +z
    half = max(1, segments // 12)
    lo_row, hi_row = round(0.4 * band_rows), round(0.6 * band_rows)
    slot = (((col - front + segments) % segments + half) % segments < 2 * half) \
        & (row >= lo_row) & (row < max(hi_row, lo_row + 1))
    return _kept(vertices, list(quads[~slot]) + fan)


def cap_with_hole(angle: float, a: float, b: float, centre: float, radius: float = 0.1,
                  band: float = 0.1, segments: int = 96, band_rows: int = 40,
                  crown_rows: int = 20) -> tuple[Mesh, int]:
    """(the cap of cap_with_slot with the quads whose centres lie inside an ellipse taken out
    of its front instead: half axes ``a`` along the band and ``b`` up (m), turned by ``angle``
    degrees, centred at height ``centre``; the number of quads taken out). A button hole, a
    slanted slot or an eye slot, finer than cap_with_slot's grid so that small holes show."""
    _check_cap(segments, band_rows, crown_rows, radius, band)
    vertices, quads, fan = _cap_grid(radius, band, segments, band_rows, crown_rows)
    cen = vertices[quads].mean(axis=1)
    arc, up = radius * np.arctan2(cen[:, 0], cen[:, 2]), cen[:, 1] - centre
    ca, sa = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    hole = ((ca * arc + sa * up) / a) ** 2 + ((-sa * arc + ca * up) / b) ** 2 < 1
    return _kept(vertices, list(quads[~hole]) + fan), int(hole.sum())


def two_flat_sheets(width: float = 0.2, height: float = 0.15, gap: float = 0.05,
                    columns: int = 16, rows: int = 12) -> Mesh:
    """Two separate flat quad sheets ``width`` x ``height`` in the z = 0 plane (front +z),
    side by side ``gap`` apart along x, their bottoms on y = 0: two pieces, two borders."""
    _check(1, width=width, height=height, gap=gap)
    for name, n in (("columns", columns), ("rows", rows)):
        if int(n) != n or n < 1:
            raise ValueError(f"{name} must be a positive integer, got {n!r}")
    x, y = np.meshgrid(np.linspace(0, width, columns + 1), np.linspace(0, height, rows + 1))
    one = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    two = one + np.array([width + gap, 0.0, 0.0])
    quads = np.vstack([_grid(rows, columns, False), _grid(rows, columns, False, len(one))])
    return (np.vstack([one, two]) - np.array([width + 0.5 * gap, 0.0, 0.0]),
            *_polygons(list(quads)))


def capped_cylinder(radius: float = 0.05, height: float = 0.15, segments: int = 32,
                    rings: int = 12) -> Mesh:
    """A closed cylinder round the y axis from y = 0 to ``height``: a quad tube and two flat
    caps, each a fan of triangles round its centre vertex; genus 0, no border."""
    _check(1, radius=radius, height=height)
    if int(segments) != segments or segments < 3 or int(rings) != rings or rings < 1:
        raise ValueError("segments must be an integer of 3 or more, rings a positive integer")
    theta = 2 * np.pi * np.arange(segments) / segments
    ys = np.linspace(0.0, height, rings + 1)
    y, th = np.meshgrid(ys, theta, indexing="ij")
    vertices = np.stack([(radius * np.cos(th)).ravel(), y.ravel(),
                         (-radius * np.sin(th)).ravel()], axis=1)
    bottom, top = len(vertices), len(vertices) + 1
    vertices = np.vstack([vertices, [[0.0, 0.0, 0.0], [0.0, height, 0.0]]])
    last = rings * segments
    faces = list(_grid(rings, segments, wrap=True))
    faces += [np.array([(j + 1) % segments, j, bottom]) for j in range(segments)]
    faces += [np.array([last + j, last + (j + 1) % segments, top]) for j in range(segments)]
    return (vertices, *_polygons(faces))


GENERATORS = {"tshirt": tshirt, "jacket_open_front": jacket_open_front,
              "cap_with_slot": cap_with_slot, "plush_toy": plush_toy,
              "tunnel_part": tunnel_part, "two_flat_sheets": two_flat_sheets,
              "capped_cylinder": capped_cylinder}

# (genus, borders, pieces) of each shape at its defaults: Euler characteristic
# V - E + F = sum over pieces of (2 - 2 genus) - borders
TOPOLOGY = {"tshirt": (0, 4, 1), "jacket_open_front": (0, 3, 1), "cap_with_slot": (0, 2, 1),
            "plush_toy": (0, 0, 1), "tunnel_part": (1, 0, 1), "two_flat_sheets": (0, 2, 2),
            "capped_cylinder": (0, 0, 1)}
