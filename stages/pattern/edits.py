"""The ordered edit list of the pattern stage (paper 5.3): tiled patterns, alternating types,
and the low-level edits of Fig. 13, each checked before it runs.

Faces are named by their face id in the stage's input file (``face_id`` in tessellate.vtu);
faces made by an edit get new ids after the largest, logged as they are made. Edges are named
by their edge id in the input file or by their two vertex ids (point ids in ParaView).
"""

from __future__ import annotations

from stitchmesh.catalog import Catalog
from stitchmesh.errors import ConfigError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.numerics.topology import build_edges, edge_key, face_components
from stitchmesh.stages.pattern import grid, tiling
from stitchmesh.stages.pattern.sides import Faces, edge_point_weights, point_weights
from stitchmesh.stages.pattern.textformat import Pattern, Stitch

OPS = ("pattern", "alternate", "set_type", "set_cable", "split_course", "collapse_course",
       "add_wale", "remove_wale", "shift_wale")
# default stitch type of a face whose shape an edit changed: knit or purl family by shape
DEFAULTS = {(1, 1): ("k", "p"), (1, 2): ("ky", "py"), (1, 3): ("kyk", "pyp"),
            (2, 1): ("d12k", "d12p"), (3, 1): ("d213k", "d213p")}
UNTYPED = "?"


class Editor:
    """Runs edits on ``fs``; ``source`` is the stage's input mesh (ids in edits refer to it)."""

    def __init__(self, fs: Faces, catalog: Catalog, input_mesh: KnitMesh, source: KnitMesh,
                 patterns, tags: dict, path: str | None, log=None,
                 key: str = "pattern.edits") -> None:
        self.fs, self.catalog, self.input_mesh, self.source = fs, catalog, input_mesh, source
        self.patterns, self.tags, self.path, self.key = patterns, tags, path, key
        self.log = log or (lambda msg: None)

    # ---- naming things -------------------------------------------------------------------------
    def face(self, fid: int, key: str) -> int:
        f = self.fs.index_of(fid)
        if f is None:
            raise ConfigError(f"face {fid} does not exist (any more)", path=self.path,
                              element=f"key {key}",
                              fix="use a face_id of the input file, or of a face an earlier edit made")
        return f

    def edge(self, item: dict, key: str) -> tuple[int, int]:
        if "edge" in item:
            e = item["edge"]
            if not 0 <= e < self.source.n_edges:
                raise ConfigError(f"edge {e} does not exist (the input has {self.source.n_edges})",
                                  path=self.path, element=f"key {key}.edge",
                                  fix="use an edge_id shown in the input's -edges.vtu")
            a, b = self.source.edges[e]
            return int(a), int(b)
        a, b = item["vertices"]
        return int(a), int(b)

    def _sides_with(self, a: int, b: int):
        """[(face, 'bottom'|'top', index k)] where a-b is course edge k of that side."""
        out = []
        for f in range(self.fs.n_faces):
            for name in ("bottom", "top"):
                side = getattr(self.fs, name)[f]
                for k in range(len(side) - 1):
                    if edge_key(side[k], side[k + 1]) == edge_key(a, b):
                        out.append((f, name, k))
        return out

    def _wale_faces(self, a: int, b: int) -> tuple[int | None, int | None]:
        """(face with a-b as its right wale edge, face with it as its left wale edge)."""
        left = right = None
        k = edge_key(a, b)
        for f in range(self.fs.n_faces):
            if edge_key(self.fs.bottom[f][-1], self.fs.top[f][-1]) == k:
                left = f
            if edge_key(self.fs.bottom[f][0], self.fs.top[f][0]) == k:
                right = f
        return left, right

    def default_type(self, old: str, f: int) -> str:
        b, t = len(self.fs.bottom[f]) - 1, len(self.fs.top[f]) - 1
        st = self.catalog.find(old)
        if st is not None and st.fits(b, t):
            return old
        pair = DEFAULTS.get((b, t))
        if pair is None:
            return UNTYPED
        return pair[1] if st is not None and st.is_purl else pair[0]

    def _set_types(self, faces: list[int], given, key: str) -> None:
        for i, f in enumerate(faces):
            if given is not None:
                self.fs.types[f] = given[i]
            else:
                self.fs.types[f] = self.default_type(self.fs.types[f], f)

    def _new_vertex(self, a: int, b: int, t: float = 0.5) -> int:
        fs = self.fs
        p = (1 - t) * fs.position(a) + t * fs.position(b)
        parent_edge = fs.edge_attrs.get(edge_key(a, b), (0, 0, 0, -1))[3]
        if parent_edge >= 0:
            pf, w = edge_point_weights(self.input_mesh, parent_edge, p)
        else:
            pf = fs.parent_of(a)
            w = point_weights(self.input_mesh, pf, p)
        v = fs.add_vertex(p, pf, w)
        for end in (a, b):
            fs.edge_attrs.setdefault(edge_key(v, end), (0, 0, 0, parent_edge))
        return v

    # ---- the edits -------------------------------------------------------------------------------
    def run(self, i: int, edit: dict) -> str:
        key = f"{self.key}[{i}]"
        op = edit["op"]
        return getattr(self, f"_{op}")(edit, key)

    def piece_rows(self) -> list[tuple[int, int]]:
        """[start, stop) stitch rows of each piece of the mesh (label numbers a piece's rows
        consecutively), pieces in the order of their first face."""
        if not hasattr(self, "_pieces"):
            m = self.source
            comp = face_components(build_edges(m.face_offsets, m.face_vertices, m.n_vertices),
                                   m.n_faces)
            spans = {}
            for c, r in zip(comp.tolist(), m.face_row.tolist()):
                lo, hi = spans.get(c, (r, r + 1))
                spans[c] = (min(lo, r), max(hi, r + 1))
            self._pieces = sorted(spans.values())
        return self._pieces

    def _in_piece(self, edit: dict, key: str) -> dict:
        """An edit naming ``piece``: its rows counted from the piece's first row."""
        if "piece" not in edit:
            return edit
        pieces = self.piece_rows()
        k = edit["piece"]
        if k >= len(pieces):
            raise ConfigError(f"piece {k} does not exist: the mesh has {len(pieces)} piece(s)",
                              path=self.path, element=f"key {key}.piece",
                              fix=f"use piece = 0..{len(pieces) - 1}")
        lo, hi = pieces[k]
        a, b = edit.get("rows", [0, hi - lo])
        if lo + b > hi:
            raise ConfigError(f"rows {a}..{b} reach past the {hi - lo} rows of piece {k}",
                              path=self.path, element=f"key {key}.rows",
                              fix=f"use rows within 0..{hi - lo} of the piece")
        return {**{k2: v for k2, v in edit.items() if k2 != "piece"}, "rows": [lo + a, lo + b]}

    def _region(self, edit: dict, key: str) -> tuple[dict, bool]:
        rows = grid.row_chains(self.fs, self.path)
        spec = dict(self._in_piece(edit, key))
        spec["_input_row"] = self.input_mesh.face_row
        region = grid.select(self.fs, rows, spec, self.tags, key, self.path)
        closed = all(rows.closed[r] and len(fs_) == len(rows.chains[r]) for r, fs_ in region.items())
        return region, closed

    def _pattern(self, edit: dict, key: str) -> str:
        pattern: Pattern = self.patterns(edit["pattern"], key, edit.get("repeats", 0))
        mode = edit.get("tiling", pattern.tiling)
        regionless = not any(k in edit for k in ("rows", "tag", "input_faces", "input_rows",
                                                 "piece", "columns", "box"))
        if regionless and len(self.piece_rows()) > 1:
            # without a region a pattern covers the whole mesh: every piece, each on its own
            return "; ".join(f"piece {k}: " + self._pattern(dict(edit, piece=k), key)
                             for k in range(len(self.piece_rows())))
        if pattern.changes_topology and not any(k in edit for k in ("rows", "tag", "input_faces",
                                                                     "input_rows", "box")):
            edit = dict(edit, rows=self._plain_rows(pattern, key, edit.get("piece")))
        region, closed = self._region(edit, key)
        if pattern.changes_topology:
            stats = tiling.replace_region(self.fs, region, closed, pattern, mode, self.input_mesh,
                                          key, self.path)
        else:
            stats = tiling.apply_types(self.fs, region, pattern, self.catalog, mode, key, self.path)
        rows = sorted(region)
        return (f"pattern {pattern.name!r} on stitch rows {rows[0]}..{rows[-1]}: "
                + ", ".join(f"{k} {v}" for k, v in stats.items() if v))

    def _plain_rows(self, pattern: Pattern, key: str, piece: int | None = None) -> list[int]:
        """The longest band of rows of plain stitches (of one piece), cut to whole repeats of the
        pattern; counted from the piece's first row when a piece is named."""
        fs = self.fs
        lo, hi = self.piece_rows()[piece] if piece is not None else (0, max(fs.row) + 1)
        plain = {}
        for f in range(fs.n_faces):
            if not lo <= fs.row[f] < hi:
                continue
            ok = (len(fs.bottom[f]), len(fs.top[f])) == (2, 2) and fs.types[f] not in tiling.BORDER_TYPES
            plain[fs.row[f]] = plain.get(fs.row[f], True) and ok
        best, start = (0, 0), None
        for r in sorted(plain) + [None]:
            if r is not None and plain[r]:
                start = r if start is None else start
                continue
            if start is not None:
                end = r if r is not None else max(plain) + 1
                if end - start > best[1] - best[0]:
                    best = (start, end)
                start = None
        n = (best[1] - best[0]) // pattern.height * pattern.height
        if n == 0:
            raise ConfigError(f"no band of {pattern.height} rows of plain stitches for pattern "
                              f"{pattern.name!r}", path=self.path, element=f"key {key}",
                              fix="give rows = [start, stop) explicitly")
        if n < best[1] - best[0]:
            self.log(f"pattern {pattern.name!r}: {best[1] - best[0] - n} plain row(s) above the "
                     "last whole repeat stay as they are")
        return [best[0] - lo, best[0] - lo + n] if piece is not None else [best[0], best[0] + n]

    def _alternate(self, edit: dict, key: str) -> str:
        names = edit["types"]
        period = edit.get("period", 1)
        over = edit.get("over", "rows")
        stitches = [self.catalog.get(n, self.path, f"key {key}.types") for n in names]
        region, _ = self._region(edit, key)
        changed = 0
        for i, r in enumerate(sorted(region)):
            for c, f in enumerate(region[r]):
                index = (i if over == "rows" else c) // period % len(names)
                st = stitches[index]
                b, t = len(self.fs.bottom[f]) - 1, len(self.fs.top[f]) - 1
                if self.fs.types[f] in tiling.BORDER_TYPES:
                    continue
                if st.fits(b, t):
                    self.fs.types[f] = st.name
                    changed += 1
                else:
                    other = tiling.shape_variant(self.fs.types[f], Stitch(st.name, 1, 1),
                                                 self.catalog, b, t)
                    if other:
                        self.fs.types[f] = other
                        changed += 1
        return f"alternate {names} over {over}: {changed} face(s)"

    def _set_type(self, edit: dict, key: str) -> str:
        st = self.catalog.get(edit["type"], self.path, f"key {key}.type")
        for fid in edit["faces"]:
            f = self.face(fid, f"{key}.faces")
            b, t = len(self.fs.bottom[f]) - 1, len(self.fs.top[f]) - 1
            if not st.fits(b, t):
                raise ConfigError(f"stitch type {st.name!r} has shape(s) {list(st.shapes)} but "
                                  f"face {fid} is {b}-{t}", path=self.path,
                                  element=f"key {key}.type",
                                  fix=f"types for {b}-{t} faces: "
                                      f"{', '.join(self.catalog.for_shape(b, t)) or 'none'}")
            self.fs.types[f] = st.name
        return f"set {len(edit['faces'])} face(s) to {st.name}"

    def _set_cable(self, edit: dict, key: str) -> str:
        pairs = [self.edge({"edge": e} if isinstance(e, int) else {"vertices": e},
                           f"{key}.edges[{i}]") for i, e in enumerate(edit["edges"])]
        shifts, orders = edit["shifts"], edit["orders"]
        if not len(pairs) == len(shifts) == len(orders):
            raise ConfigError("edges, shifts and orders need one entry each", path=self.path,
                              element=f"key {key}", fix="give as many shifts and orders as edges")
        tops = []
        for (a, b), i in zip(pairs, range(len(pairs))):
            hits = [h for h in self._sides_with(a, b) if h[1] == "top"]
            if not hits:
                raise ConfigError(f"edge {a}-{b} is not the top course edge of a face", path=self.path,
                                  element=f"key {key}.edges[{i}]",
                                  fix="cable edges are course edges between two rows")
            tops.append(hits[0])
        row = {self.fs.row[f] for f, _, _ in tops}
        chain_ok = all(tops[i][0] == tops[i + 1][0] and tops[i][2] + 1 == tops[i + 1][2]
                       or self.fs.top[tops[i][0]][-1] == self.fs.top[tops[i + 1][0]][0]
                       for i in range(len(tops) - 1))
        if len(row) != 1 or not chain_ok:
            raise ConfigError("cable edges must be consecutive course edges of one row, left to "
                              "right", path=self.path, element=f"key {key}.edges",
                              fix="list connected course edges in order")
        targets = [i + s for i, s in enumerate(shifts)]
        if sorted(targets) != list(range(len(pairs))):
            raise ConfigError(f"shifts {shifts} do not rearrange the {len(pairs)} loops",
                              path=self.path, element=f"key {key}.shifts",
                              fix="e.g. shifts = [2, 2, -2, -2] for a four-stitch cable")
        for (a, b), s, o in zip(pairs, shifts, orders):
            o = {"f": 1, "b": -1}.get(o, o)
            tiling.set_cable(self.fs, a, b, int(s), int(o))
        return f"set {len(pairs)} cable edge(s)"

    def _course_edge(self, edit: dict, key: str, op: str):
        """(a, b, sides that hold a-b) of the course edge an edit names; refused otherwise."""
        a, b = self.edge(edit, key)
        hits = self._sides_with(a, b)
        if not hits:
            raise ConfigError(f"edge {a}-{b} is not a course edge", path=self.path,
                              element=f"key {key}", fix=f"{op} takes a course edge")
        return a, b, hits

    def _split_course(self, edit: dict, key: str) -> str:
        a, b, hits = self._course_edge(edit, key, "split_course")
        v = self._new_vertex(a, b)
        faces = []
        for f, side, k in hits:
            getattr(self.fs, side)[f].insert(k + 1, v)
            faces.append(f)
        self._set_types(faces, edit.get("types"), key)
        return f"split course edge {a}-{b} at new vertex {v}"

    def _collapse_course(self, edit: dict, key: str) -> str:
        a, b, hits = self._course_edge(edit, key, "collapse_course")
        v = self._new_vertex(a, b)
        for f in range(self.fs.n_faces):
            for side in (self.fs.bottom, self.fs.top):
                if a in side[f] or b in side[f]:
                    merged = []
                    for x in side[f]:
                        x = v if x in (a, b) else x
                        if not merged or merged[-1] != x:
                            merged.append(x)
                    side[f] = merged
        self._set_types([f for f, _, _ in hits], edit.get("types"), key)
        return f"collapsed course edge {a}-{b} into vertex {v}"

    def _add_wale(self, edit: dict, key: str) -> str:
        f = self.face(edit["face"], f"{key}.face")
        fs = self.fs
        i, j = edit["bottom"], edit["top"]
        b, t = len(fs.bottom[f]) - 1, len(fs.top[f]) - 1
        if not (0 < i < b and 0 < j < t):
            raise ConfigError(f"face {edit['face']} is {b}-{t}: a new wale edge needs a bottom "
                              f"vertex 1..{b - 1} and a top vertex 1..{t - 1} (got {i}, {j})",
                              path=self.path, element=f"key {key}",
                              fix="add_wale splits faces with at least two bottom and two top edges")
        old = fs.types[f]
        bottom, top = fs.bottom[f], fs.top[f]
        fs.bottom[f], fs.top[f] = bottom[:i + 1], top[:j + 1]
        g = fs.append_face(bottom[i:], top[j:], old, fs.row[f], fs.parent[f])
        self._set_types([f, g], edit.get("types"), key)
        return f"split face {edit['face']} by a wale edge; the right part is face {fs.fid[g]}"

    def _inner_wale_edge(self, edit: dict, key: str, op: str):
        """(a, b, face on its left, face on its right) of the interior wale edge an edit names."""
        a, b = self.edge(edit, key)
        left, right = self._wale_faces(a, b)
        if left is None or right is None:
            raise ConfigError(f"edge {a}-{b} is not an interior wale edge", path=self.path,
                              element=f"key {key}", fix=f"{op} takes a wale edge between two faces")
        return a, b, left, right

    def _remove_wale(self, edit: dict, key: str) -> str:
        a, b, left, right = self._inner_wale_edge(edit, key, "remove_wale")
        fs = self.fs
        fs.bottom[left] = fs.bottom[left] + fs.bottom[right][1:]
        fs.top[left] = fs.top[left] + fs.top[right][1:]
        fid = fs.fid[right]
        fs.keep_faces([f for f in range(fs.n_faces) if f != right])
        left = left if left < right else left - 1
        self._set_types([left], [edit["type"]] if "type" in edit else None, key)
        return f"removed wale edge {a}-{b}: face {fid} merged into face {fs.fid[left]}"

    def _shift_wale(self, edit: dict, key: str) -> str:
        a, b, left, right = self._inner_wale_edge(edit, key, "shift_wale")
        fs = self.fs
        side = fs.top if edit.get("end", "top") == "top" else fs.bottom
        by = edit.get("by", 1)
        if by == 1:
            if len(side[right]) < 3:
                raise ConfigError("the face on the right has one course edge on that side; "
                                  "shifting would leave it none", path=self.path,
                                  element=f"key {key}", fix="shift the other way or the other end")
            side[left] = side[left] + [side[right][1]]
            side[right] = side[right][1:]
        else:
            if len(side[left]) < 3:
                raise ConfigError("the face on the left has one course edge on that side; "
                                  "shifting would leave it none", path=self.path,
                                  element=f"key {key}", fix="shift the other way or the other end")
            side[right] = [side[left][-2]] + side[right]
            side[left] = side[left][:-1]
        self._set_types([left, right], edit.get("types"), key)
        return f"shifted the {edit.get('end', 'top')} of wale edge {a}-{b} by {by}"
