"""Tiling a pattern over a selected region (paper 5.3).

A pattern of 1-1 stitches only sets stitch types (and cable edges). A pattern with increases or
decreases replaces the region's faces by the tiled pattern's faces: the region's outer border
(its bottom and top course edges and the wale edges at its sides) is kept, the course lines
inside it are resampled to the pattern's stitch counts, and new faces are made between them, so
the faces around the region are untouched and every stitch-mesh invariant is kept.

Tiling "full" needs the region's width to be a multiple of the pattern's; "partial" centres as
many whole repeats as fit and leaves the columns on either side as an untiled border. Patterns
that change topology must also fit the region's height exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stitchmesh.catalog import Catalog
from stitchmesh.errors import ConfigError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import FLAG_CABLE
from stitchmesh.numerics.topology import edge_key
from stitchmesh.stages.pattern.sides import Faces, edge_point_weights
from stitchmesh.stages.pattern.textformat import Pattern, Stitch

BORDER_TYPES = ("cast-on", "bind-off")


def columns_for(pattern: Pattern, width: int, tiling: str, row: int, key: str,
                path: str | None, narrow_ok: bool = False) -> tuple[int, int]:
    """(repeats, left border columns) of a pattern across a region row of ``width`` faces;
    ``narrow_ok``: a row narrower than the pattern gets no repeat (all border) instead of an
    error (the rows above a region's first, which narrow towards a cone tip or a border)."""
    w = pattern.width
    if tiling == "full":
        if width % w:
            raise ConfigError(f"pattern {pattern.name!r} is {w} stitches wide, which does not "
                              f"divide the region's {width} stitches (stitch row {row})", path=path,
                              element=f"key {key}",
                              fix=f"select a multiple of {w} columns, or set tiling = \"partial\" "
                                  "to leave untiled border columns")
        return width // w, 0
    if width < w and narrow_ok:
        return 0, width // 2
    if width < w:
        raise ConfigError(f"pattern {pattern.name!r} is {w} stitches wide but the region has only "
                          f"{width} in stitch row {row}", path=path, element=f"key {key}",
                          fix="select a wider region")
    n = width // w
    return n, (width - n * w) // 2


def set_cable(fs: Faces, a: int, b: int, shift: int, order: int) -> None:
    k = edge_key(a, b)
    flags, _, _, parent = fs.edge_attrs.get(k, (0, 0, 0, -1))
    fs.edge_attrs[k] = (flags | FLAG_CABLE, shift, order, parent)


def shape_variant(current: str, stitch: Stitch, catalog: Catalog, b: int, t: int) -> str | None:
    """For a face whose shape is not the pattern stitch's: its own type in the pattern stitch's
    family (knit or purl), if the catalog has one that fits."""
    want = catalog.find(stitch.name)
    swap = ("k", "p") if want.is_purl else ("p", "k")
    candidate = current.replace(swap[0], swap[1]) if current not in BORDER_TYPES else None
    st = catalog.find(candidate) if candidate else None
    return candidate if st is not None and st.fits(b, t) else None


def wale_columns(fs: Faces, region: dict[int, list[int]], pattern: Pattern, tiling: str,
                 key: str, path: str | None) -> dict[int, int]:
    """face -> pattern column. The region's first row is tiled by position; above it each face
    takes the column of the face its loop is pulled through (the face below its first bottom
    course edge), so the pattern follows the wales as a knitter's does: across an increase
    both new loops keep their parent's column, and no column shifts. A face whose parent is
    outside the region (or in an untiled border column) is placed by position."""
    below = {}
    for f in range(fs.n_faces):
        t = fs.top[f]
        for k in range(len(t) - 1):
            below[edge_key(t[k], t[k + 1])] = f
    col: dict[int, int] = {}
    # partial tiling: a narrow first row (the few stitches of a front edge) is all border, as
    # long as some row of the region takes a repeat; a region no row of which does is refused
    fits = tiling == "partial" and any(len(f) >= pattern.width for f in region.values())
    for i, r in enumerate(sorted(region)):
        faces = region[r]
        n, left = columns_for(pattern, len(faces), tiling if i == 0 else "partial", r, key, path,
                              narrow_ok=i > 0 or fits)
        for k, f in enumerate(faces):
            b = fs.bottom[f]
            parent = below.get(edge_key(b[0], b[1])) if i > 0 and len(b) > 1 else None
            if parent in col:
                col[f] = col[parent]
            elif left <= k < left + n * pattern.width:
                col[f] = k - left
    return col


def apply_types(fs: Faces, region: dict[int, list[int]], pattern: Pattern, catalog: Catalog,
                tiling: str, key: str, path: str | None) -> dict:
    """Set stitch types (and cable edges) of the region from a 1-1 pattern, its columns
    following the wales (wale_columns); returns counts."""
    stats = {"set": 0, "kept border": 0, "mapped shape": 0, "cables": 0}
    col = wale_columns(fs, region, pattern, tiling, key, path)
    for i, r in enumerate(sorted(region)):
        row = pattern.rows[i % pattern.height]
        for f in region[r]:
            if f not in col:
                continue
            s = row[col[f] % pattern.width]
            b, t = len(fs.bottom[f]) - 1, len(fs.top[f]) - 1
            if fs.types[f] in BORDER_TYPES:
                stats["kept border"] += 1
                continue
            if (b, t) == (s.bottom, s.top):
                fs.types[f] = s.name
                stats["set"] += 1
            else:
                other = shape_variant(fs.types[f], s, catalog, b, t)
                if other:
                    fs.types[f] = other
                    stats["mapped shape"] += 1
            if s.cable_shift and b == 1:
                set_cable(fs, fs.bottom[f][0], fs.bottom[f][1], s.cable_shift, s.cable_order)
                stats["cables"] += 1
    return stats


def _level(fs: Faces, faces: list[int], top: bool, closed: bool) -> list[int]:
    side = fs.top if top else fs.bottom
    verts = [side[f][0] for f in faces]
    return verts if closed else verts + [side[faces[-1]][-1]]


@dataclass(frozen=True)
class _Tiles:
    """Where the pattern's repeats go in a region: rows, the region's stitch rows (consecutive);
    width, faces per row; n, whole repeats across; left, the first tiled column; span, the
    tiled columns (n * pattern width)."""

    rows: list[int]
    width: int
    n: int
    left: int
    span: int


def _check_plain_rectangle(fs: Faces, region: dict[int, list[int]], rows: list[int],
                           pattern: Pattern, key: str, path: str | None) -> int:
    """Faces per row; refuses a region that is not plain 1-1 stitches or not rectangular."""
    width = len(region[rows[0]])
    for r in rows:
        for f in region[r]:
            b, t = len(fs.bottom[f]) - 1, len(fs.top[f]) - 1
            if (b, t) != (1, 1) or fs.types[f] in BORDER_TYPES:
                raise ConfigError(
                    f"pattern {pattern.name!r} changes the stitch count, so its region must be "
                    f"plain stitches; face {f} in stitch row {r} is a {b}-{t} {fs.types[f]} face",
                    path=path, element=f"key {key}",
                    fix="leave cast-on and bind-off rows and existing increases or decreases out "
                        "of the region (rows = [start, stop))")
        if len(region[r]) != width:
            raise ConfigError(f"the region is not rectangular: stitch row {rows[0]} has {width} "
                              f"faces, row {r} has {len(region[r])}", path=path,
                              element=f"key {key}", fix="select the same columns on every row")
    return width


def _tiles(fs: Faces, region: dict[int, list[int]], pattern: Pattern, tiling: str, key: str,
           path: str | None) -> _Tiles:
    """Checks that the region can take a pattern that changes the stitch count (consecutive
    rows of stacked plain stitches, a multiple of the pattern's height) and places its
    repeats."""
    rows = sorted(region)
    if rows != list(range(rows[0], rows[0] + len(rows))):
        raise ConfigError("the region's stitch rows are not consecutive", path=path,
                          element=f"key {key}", fix="select a band of consecutive rows")
    width = _check_plain_rectangle(fs, region, rows, pattern, key, path)
    for lo, hi in zip(rows, rows[1:]):
        for f, g in zip(region[lo], region[hi]):
            if fs.top[f] != fs.bottom[g]:
                raise ConfigError(f"faces {f} (row {lo}) and {g} (row {hi}) are not stacked: the "
                                  "region's columns do not follow its wales", path=path,
                                  element=f"key {key}",
                                  fix="select a region of plain stitches without increases or "
                                      "decreases inside")
    if len(rows) % pattern.height:
        raise ConfigError(f"pattern {pattern.name!r} is {pattern.height} rows high, which does not "
                          f"divide the region's {len(rows)} rows", path=path, element=f"key {key}",
                          fix=f"select a multiple of {pattern.height} rows")
    n, left = columns_for(pattern, width, tiling, rows[0], key, path)
    return _Tiles(rows, width, n, left, n * pattern.width)


def _seg_parent(fs: Faces, old: list[int], j: int) -> int:
    """Input edge under the course segment old[j]-old[j+1] of a level (-1: none)."""
    return fs.edge_attrs.get(edge_key(old[j], old[j + 1]), (0, 0, 0, -1))[3]


def _resampled(fs: Faces, old: list[int], tiles: _Tiles, count: int,
               input_mesh: KnitMesh) -> list[int]:
    """The level ``old`` (vertex ids left to right) with its tiled part resampled to ``count``
    stitches per repeat: new vertices spaced uniformly along the old course segments, each
    placed on its input edge or face, and the new segments' input edges recorded."""
    left, span, n = tiles.left, tiles.span, tiles.n
    mid = [old[left]]
    on_edges = [{_seg_parent(fs, old, left - 1), _seg_parent(fs, old, left)} if left > 0
                else {_seg_parent(fs, old, left)}]
    m = n * count
    for k in range(1, m + 1):
        s = left + k * span / m
        j = min(int(math.floor(s)), left + span)
        t = s - j
        if t < 1e-12:
            mid.append(old[j])
            on_edges.append({_seg_parent(fs, old, j - 1),
                             _seg_parent(fs, old, j) if j < len(old) - 1 else -1})
            continue
        a, b = old[j], old[j + 1]
        p = (1 - t) * fs.position(a) + t * fs.position(b)
        parent_edge = _seg_parent(fs, old, j)
        if parent_edge >= 0:
            pf, w = edge_point_weights(input_mesh, parent_edge, p)
        else:
            pf, w = fs.parent_of(a if t <= 0.5 else b), None   # weights: resolve_weights
        mid.append(fs.add_vertex(p, pf, w))
        on_edges.append({parent_edge})
    # a new course segment lies on an input edge when both of its ends do
    for k in range(m):
        common = (on_edges[k] & on_edges[k + 1]) - {-1}
        kk = edge_key(mid[k], mid[k + 1])
        if kk not in fs.edge_attrs:
            fs.edge_attrs[kk] = (0, 0, 0, common.pop() if len(common) == 1 else -1)
    return old[:left] + mid + old[left + span + 1:]


def _new_levels(fs: Faces, region: dict[int, list[int]], closed: bool, pattern: Pattern,
                tiles: _Tiles, input_mesh: KnitMesh) -> list[list[int]]:
    """The len(rows) + 1 course lines of the region (vertex ids, the first repeated at the end
    when closed), the inner ones resampled where the pattern's row changes the count."""
    rows = tiles.rows
    levels_old = [_level(fs, region[r], False, closed) for r in rows]
    levels_old.append(_level(fs, region[rows[-1]], True, closed))
    if closed:
        levels_old = [lv + [lv[0]] for lv in levels_old]
    new_levels = [levels_old[0]]
    for i in range(1, len(rows)):
        old = levels_old[i]
        count = sum(s.bottom for s in pattern.rows[i % pattern.height])
        if count == pattern.width:
            new_levels.append(old)
            continue
        new_levels.append(_resampled(fs, old, tiles, count, input_mesh))
    new_levels.append(levels_old[-1])
    return new_levels


def _tiled_faces(fs: Faces, region: dict[int, list[int]], pattern: Pattern, tiles: _Tiles,
                 new_levels: list[list[int]]) -> tuple[set[int], list[tuple]]:
    """(faces to remove, faces to add as (bottom ids, top ids, type, row, parent)) of the tiled
    part; sets the pattern's cable edges."""
    left, span, n = tiles.left, tiles.span, tiles.n
    removed = set()
    added = []
    for i, r in enumerate(tiles.rows):
        faces = region[r]
        removed.update(faces[left:left + span])
        lo_lv, hi_lv = new_levels[i], new_levels[i + 1]
        bpos, tpos = left, left
        count_here = sum(s.bottom for s in pattern.rows[i % pattern.height]) * n
        for _ in range(n):
            for s in pattern.rows[i % pattern.height]:
                bottom = lo_lv[bpos:bpos + s.bottom + 1]
                top = hi_lv[tpos:tpos + s.top + 1]
                centre = bpos - left + 0.5 * max(s.bottom, 1)
                column = left + int(centre * span / max(count_here, 1))
                parent = fs.parent[faces[min(column, len(faces) - 1)]]
                added.append((bottom, top, s.name, r, parent))
                if s.cable_shift:
                    set_cable(fs, bottom[0], bottom[1], s.cable_shift, s.cable_order)
                bpos += s.bottom
                tpos += s.top
    return removed, added


def replace_region(fs: Faces, region: dict[int, list[int]], closed: bool, pattern: Pattern,
                   tiling: str, input_mesh: KnitMesh, key: str, path: str | None) -> dict:
    """Replace the region's faces by the tiled pattern's (see the module docstring)."""
    tiles = _tiles(fs, region, pattern, tiling, key, path)
    new_levels = _new_levels(fs, region, closed, pattern, tiles, input_mesh)
    removed, added = _tiled_faces(fs, region, pattern, tiles, new_levels)
    fs.keep_faces([f for f in range(fs.n_faces) if f not in removed])
    for bottom, top, name, r, parent in added:
        fs.append_face(bottom, top, name, r, parent)
    return {"faces removed": len(removed), "faces added": len(added), "repeats": tiles.n,
            "border columns": tiles.width - tiles.span}
