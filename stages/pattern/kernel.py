"""The pattern kernel: a stitch mesh and its ordered edit list in, the edited stitch mesh out.

Edits run in order on an editable copy (sides.py). The result is rebuilt once and checked:
the schema's invariants, the tessellate invariants (no new mismatched course edge, so no stitch
is lost between rows) and the pattern stage's own (every face's stitch type fits its bottom and
top counts). When a check fails, the edits are replayed one at a time to name the first edit
that breaks it.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from stitchmesh.catalog import Catalog
from stitchmesh.errors import ConfigError, StitchMeshError
from stitchmesh.formats.hdf5 import KIND_STITCH, StageFile, validate_stage_file
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import FLAG_CABLE
from stitchmesh.stages.pattern import grid
from stitchmesh.stages.pattern.edits import UNTYPED, Editor
from stitchmesh.stages.pattern.sides import Faces, from_mesh, to_mesh
from stitchmesh.stages.pattern.textformat import Pattern, Stitch


@dataclass
class PatternResult:
    mesh: KnitMesh
    input_mesh: KnitMesh
    notes: list[str] = field(default_factory=list)


def type_names(fs: Faces, existing: list[str]) -> list[str]:
    names = list(existing)
    for t in fs.types:
        if t not in names:
            names.append(t)
    return names


def check_types(fs: Faces, catalog: Catalog, path: str | None) -> None:
    """Every face's stitch type exists and fits its bottom and top counts."""
    for f in range(fs.n_faces):
        b, t = len(fs.bottom[f]) - 1, len(fs.top[f]) - 1
        st = catalog.find(fs.types[f])
        if fs.types[f] == UNTYPED or st is None or not st.fits(b, t):
            what = "has no stitch type" if fs.types[f] == UNTYPED else \
                f"has stitch type {fs.types[f]!r}, which does not fit"
            raise ConfigError(f"invariant 'stitch type matches counts' broken: face {fs.fid[f]} "
                              f"is {b}-{t} and {what}", path=path, element=f"face {fs.fid[f]}",
                              fix=f"give it one of: {', '.join(catalog.for_shape(b, t)) or 'none exists for that shape'}"
                                  " (edit types = [...] or a set_type edit)")


def _drop_cut_cables(out: KnitMesh, note) -> None:
    """A partial tiling can cut a cable repeat at a region's side, leaving a run of cable
    edges whose loops would leave the run (4.5): those edges become plain course edges."""
    from stitchmesh.numerics.cables import broken_runs

    cable = (out.edge_flags & FLAG_CABLE) != 0
    if not cable.any() or out.edge_cable_shift is None:
        return
    cut = broken_runs(out, cable, out.edge_cable_shift)
    for edges, _ in cut:
        out.edge_flags[edges] &= ~np.uint8(FLAG_CABLE)
        out.edge_cable_shift[edges] = 0
        out.edge_cable_order[edges] = 0
    if cut and note is not None:
        note(f"{len(cut)} cable run(s) cut by the tiling (loops would leave the run) made plain: "
             f"edges {', '.join(str(e) for e in cut[0][0])}{' ...' if len(cut) > 1 else ''}")


def _finish(fs: Faces, mesh: KnitMesh, input_mesh: KnitMesh, catalog: Catalog,
            path: str | None, note=None) -> tuple[KnitMesh, KnitMesh]:
    check_types(fs, catalog, path)
    fs.resolve_weights(input_mesh)
    names = type_names(fs, mesh.stitch_type_names)
    out = to_mesh(fs, names, path)
    _drop_cut_cables(out, note)
    out.stitch_type_colours = catalog.colours(names)
    new_input = input_mesh
    parent = out.edge_parent_edge
    on = np.flatnonzero(parent >= 0)
    if on.size:
        # a stitch edge stays on its input edge only while its faces lie in that edge's faces
        ef = out.edge_faces[on]
        sides = np.sort(np.where(ef >= 0, out.face_parent[np.maximum(ef, 0)], -1), axis=1)
        want = np.sort(input_mesh.edge_faces[parent[on]], axis=1)
        parent[on[(sides != want).any(axis=1)]] = -1
    if input_mesh.edge_tessellation is not None:
        n = np.bincount(parent[parent >= 0], minlength=input_mesh.n_edges).astype(np.int32)
        new_input = dataclasses.replace(input_mesh, edge_tessellation=n)
    validate_stage_file(StageFile(KIND_STITCH, out, {}, new_input), path)
    before, after = len(mesh.mismatched_edges()), len(out.mismatched_edges())
    if after > before:
        raise ConfigError(f"invariant 'every interior course edge is the top of one face and the "
                          f"bottom of another' broken: {after - before} new mismatched course "
                          "edge(s), so stitches would be lost between rows", path=path,
                          element="edits", fix="check the edit's faces and edges")
    return out, new_input


def run_edits(mesh: KnitMesh, input_mesh: KnitMesh, edits: list[dict], catalog: Catalog,
              find_pattern, tags: dict | None = None, path: str | None = None,
              log=None, key: str = "pattern.edits") -> PatternResult:
    """Apply ``edits`` (validated tables of pipeline.toml) to a stitch mesh; key: the dotted key
    the edit list came from, for messages."""
    notes: list[str] = []
    fs = from_mesh(mesh)
    editor = Editor(fs, catalog, input_mesh, mesh, find_pattern, tags or {}, path, notes.append,
                    key)
    for i, edit in enumerate(edits):
        notes.append(f"edit {i} ({edit['op']}): {editor.run(i, edit)}")
    try:
        out, new_input = _finish(fs, mesh, input_mesh, catalog, path, notes.append)
    except StitchMeshError as err:
        if len(edits) > 1:
            _blame(mesh, input_mesh, edits, catalog, find_pattern, tags or {}, path, err, key)
        if edits:
            err.message = f"edit 0 ({edits[0]['op']}) breaks an invariant: {err.message}"
        raise
    return PatternResult(out, new_input, notes)


def _blame(mesh, input_mesh, edits, catalog, find_pattern, tags, path, err, key) -> None:
    """Replay the edits, checking after each, and re-raise naming the first that breaks."""
    fs = from_mesh(mesh)
    editor = Editor(fs, catalog, input_mesh, mesh, find_pattern, tags, path, key=key)
    for i, edit in enumerate(edits):
        editor.run(i, edit)
        try:
            _finish(copy.deepcopy(fs), mesh, input_mesh, catalog, path)
        except StitchMeshError as exc:
            if "stitch type matches counts" in exc.message and i < len(edits) - 1:
                continue    # a later edit may still set the type
            exc.message = f"edit {i} ({edit['op']}) breaks an invariant: {exc.message}"
            exc.element = f"key pattern.edits[{i}]"
            raise exc from None
    raise err


def region_pattern(mesh: KnitMesh, rows: tuple[int, int], columns: tuple[int, int] | None = None,
                   name: str = "extracted", tiling: str = "full") -> Pattern:
    """The pattern a band of stitch rows holds: its faces' types and cable edges, as text rows."""
    fs = from_mesh(mesh)
    chains = grid.row_chains(fs)
    out = []
    for r in range(*rows):
        chain = chains.chains[r]
        if columns is not None:
            chain = chain[columns[0]:columns[1]]
        row = []
        for f in chain:
            b, t = len(fs.bottom[f]) - 1, len(fs.top[f]) - 1
            shift = order = 0
            if b == 1:
                _, shift, order, _ = fs.edge_attrs.get(tuple(sorted(fs.bottom[f])), (0, 0, 0, -1))
            row.append(Stitch(fs.types[f], b, t, shift, order))
        out.append(row)
    return Pattern(name, out, tiling)
