"""Stitch rows as chains of faces, left to right, and the regions that patterns and edits select.

Faces of a stitch row are joined by wale edges: the right wale edge of one face is the left wale
edge of the next. A row is open (a sheet: it starts at a face whose left wale edge is on the
border) or closed (a tube). Columns count faces from the row's start; a closed row starts at the
face above the previous row's start when there is one, so that columns line up along wales.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.errors import ConfigError
from stitchmesh.numerics.topology import edge_key
from stitchmesh.stages.pattern.sides import Faces


@dataclass
class Rows:
    """chains[r]: faces of stitch row r, left to right; closed[r]: the row is a ring."""

    chains: dict[int, list[int]]
    closed: dict[int, bool]

    def position(self) -> dict[int, tuple[int, int]]:
        """face -> (row, column)."""
        return {f: (r, c) for r, chain in self.chains.items() for c, f in enumerate(chain)}


def row_chains(fs: Faces, path: str | None = None) -> Rows:
    left_of = {}
    for f in range(fs.n_faces):
        left_of[edge_key(fs.bottom[f][0], fs.top[f][0])] = f
    right = {}
    has_left = set()
    for f in range(fs.n_faces):
        g = left_of.get(edge_key(fs.bottom[f][-1], fs.top[f][-1]))
        if g is not None and g != f and fs.row[g] == fs.row[f]:
            right[f] = g
            has_left.add(g)
    bottom_edge = {}
    for f in range(fs.n_faces):
        b = fs.bottom[f]
        for k in range(len(b) - 1):
            bottom_edge[edge_key(b[k], b[k + 1])] = f
    by_row: dict[int, list[int]] = {}
    for f in range(fs.n_faces):
        by_row.setdefault(fs.row[f], []).append(f)
    chains, closed = {}, {}
    previous_start = None
    for r in sorted(by_row):
        faces = by_row[r]
        starts = [f for f in faces if f not in has_left]
        if len(starts) > 1:
            raise ConfigError(f"stitch row {r} falls apart into {len(starts)} pieces (faces "
                              f"{starts[:6]} start one each)", path=path, element=f"row {r}",
                              fix="patterns and edits need each stitch row to be one chain")
        if starts:
            start, ring = starts[0], False
        else:
            start, ring = min(faces), True
            if previous_start is not None:
                t = fs.top[previous_start]
                g = bottom_edge.get(edge_key(t[0], t[1])) if len(t) > 1 else None
                if g is not None and fs.row[g] == r:
                    start = g
        chain = [start]
        seen = {start}
        while chain[-1] in right and right[chain[-1]] not in seen:
            chain.append(right[chain[-1]])
            seen.add(chain[-1])
        if len(chain) != len(faces):
            raise ConfigError(f"stitch row {r} is not one chain of faces ({len(chain)} of "
                              f"{len(faces)} reached from face {start})", path=path,
                              element=f"row {r}", fix="check the wale edges of that row")
        chains[r], closed[r] = chain, ring
        previous_start = start
    return Rows(chains, closed)


def select(fs: Faces, rows: Rows, spec: dict, tags: dict, key: str, path: str | None) -> dict[int, list[int]]:
    """The faces a pattern or edit applies to, per stitch row, left to right (contiguous).

    spec may hold rows = [start, stop) stitch rows, columns = [start, stop), input_faces = [...],
    input_rows = [start, stop) (rows of the input mesh: needs input_row), tag = name (a table in
    [pattern] tags holding input_faces or input_rows), box = [[x0, y0, z0], [x1, y1, z1]] (the
    faces whose centre, the mean of their corners, lies in it: a panel on a remeshed garment,
    whose face ids are not known beforehand). Without any, the whole mesh.
    """
    n_rows = max(rows.chains) + 1
    r_lo, r_hi = spec.get("rows", [min(rows.chains), n_rows])
    if r_hi > n_rows:
        raise ConfigError(f"rows {r_lo}..{r_hi} reach past the {n_rows} stitch rows", path=path,
                          element=f"key {key}.rows", fix=f"use rows within 0..{n_rows}")
    c_range = spec.get("columns")
    wanted_inputs = None
    if "tag" in spec:
        if spec["tag"] not in tags:
            raise ConfigError(f"no tag named {spec['tag']!r}", path=path, element=f"key {key}.tag",
                              fix=f"define it in [pattern] tags (tags: {', '.join(tags) or 'none'})")
        spec = {**tags[spec["tag"]], **{k: v for k, v in spec.items() if k != "tag"}}
    if "input_faces" in spec:
        wanted_inputs = set(spec["input_faces"])
    if "input_rows" in spec:
        lo, hi = spec["input_rows"]
        ir = spec["_input_row"]
        if hi > ir.max() + 1:
            raise ConfigError(f"input_rows {lo}..{hi} reach past the {ir.max() + 1} rows of the "
                              "input mesh", path=path, element=f"key {key}.input_rows",
                              fix=f"use input rows within 0..{ir.max() + 1}")
        wanted_inputs = {f for f in range(len(ir)) if lo <= ir[f] < hi} & (wanted_inputs or set(range(len(ir))))
    out: dict[int, list[int]] = {}
    for r, chain in rows.chains.items():
        if not r_lo <= r < r_hi:
            continue
        picked = list(range(len(chain)))
        if c_range is not None:
            lo, hi = c_range
            if hi > len(chain):
                raise ConfigError(f"columns {lo}..{hi} reach past the {len(chain)} faces of stitch "
                                  f"row {r}", path=path, element=f"key {key}.columns",
                                  fix=f"use columns within 0..{len(chain)}")
            picked = list(range(lo, hi))
        if wanted_inputs is not None:
            picked = [c for c in picked if fs.parent[chain[c]] in wanted_inputs]
        if "box" in spec:
            lo_corner, hi_corner = (np.asarray(c, np.float64) for c in spec["box"])
            picked = [c for c in picked
                      if _inside(_centre(fs, chain[c]), lo_corner, hi_corner)]
        if not picked:
            continue
        if rows.closed[r] and len(picked) < len(chain):
            # a segment of a ring may wrap past the start: rotate it to be contiguous
            gaps = [i for i in range(len(picked)) if (picked[i] - picked[i - 1]) % len(chain) != 1]
            if len(gaps) == 1:
                picked = picked[gaps[0]:] + picked[:gaps[0]]
        if any((b - a) % len(chain) != 1 for a, b in zip(picked, picked[1:])):
            raise ConfigError(f"the selection is not one contiguous run of faces in stitch row "
                              f"{r}", path=path, element=f"key {key}",
                              fix="select whole rows, a column range, or input faces that "
                                  "form a band")
        out[r] = [chain[c] for c in picked]
    if not out:
        raise ConfigError("the selection is empty", path=path, element=f"key {key}",
                          fix="check rows, columns, input_faces or tag")
    return out


def _centre(fs: Faces, face: int) -> np.ndarray:
    """(3,) the mean of a face's corners."""
    return fs.vertices[np.asarray(fs.bottom[face] + fs.top[face])].mean(axis=0)


def _inside(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool(np.all(p >= lo) and np.all(p <= hi))
