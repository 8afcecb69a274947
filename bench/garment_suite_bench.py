"""Garment suite bench (issue 29 item 7): our own garment-like meshes (numerics.garment_shapes:
a T-shirt, a jacket open at the front, a cap with an eye slot, a closed plush toy, a thick
part with a tunnel, two flat sheets, a closed capped cylinder) each taken through the stage
kernels as a scene would take them: remesh (seeds as README and docs/stages/remesh.md
suggest), tessellate, pattern (a 2x2 rib band on the garments' first rows, stockinette
elsewhere), mesh-relax, yarn-gen, yarn-relax (at most --max-steps steps) and the independent
yarn checks (stitchmesh.checks.check_scene on the files written here), at a stitch size
chosen so that each mesh has about --faces stitch faces (the shirts at least
FACES_AT_LEAST).

Per mesh: the stage reached or the refusal (the stage's own message), stitch faces, inverted
faces after mesh-relax (mesh-relax's own count, and one made here: a face whose normal points
against the input surface's normal at the nearest input point), the two-sided Hausdorff
shape error over the input's bounding-box diagonal (numerics.surface_distance.hausdorff, of
the tessellated and of the relaxed stitch mesh), for the shirts the angle of the sleeves'
course edges to the sleeve axis (rows should be within 20 degrees of perpendicular),
yarn-relax's steps and convergence, and the check figures.

Writes to --out (build/bench): garment_suite.md, garment_suite.json, and per mesh
garment-<name>.png (contact sheet: the relaxed stitch mesh coloured by row, front and back,
and the relaxed yarns if reached) and garment-<name>/ (the yarn files the checks read).

examples:
  .venv/bin/python bench/garment_suite_bench.py --shapes capped_cylinder,two_flat_sheets
  .venv/bin/python bench/garment_suite_bench.py          # all seven (about 15 minutes)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from types import SimpleNamespace

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
ASPECT = 1.2                   # stitch width over height (6 x 5 mm, the scenes' shape)
PERPENDICULAR = 20.0           # degrees: sleeve rows within this of perpendicular to the axis
RIB_BAND = [{"op": "pattern", "pattern": "rib-2x2", "rows": [0, 6], "tiling": "partial"}]

HEM = {"lowest": "y"}
HEM_SIDE = {"lowest": "y", "extent": "side"}
# shirt_sleeve_axes' ends; time 0.24 m = hem-to-underarm (0.48) less cuff-to-underarm (0.24),
# as docs/stages/remesh.md advises, so that sleeve and body rows reach the underarm together
# (at time 0 the sleeve rows run on over the shoulders and meet the body's there: the
# generated yarns then sink 0.91 of a diameter into each other at the shoulder tops, against
# 0.785 with the times, measured at 6000 faces)
CUFFS = [{"point": [0.48, 0.528, 0.0], "time": 0.24}, {"point": [-0.48, 0.528, 0.0], "time": 0.24}]
# name: (remesh choices, tried in turn as a user would from README and docs/stages/remesh.md,
# then the fix a refusal names (tessellate's small-face refusal: a larger smoothing), until one
# reaches the checks; pattern edits). A choice is the seeds or {"seeds": [...], parameters}.
SMOOTH = 10.0
SHAPES = {
    "tshirt": ([[HEM, *CUFFS], [HEM]], RIB_BAND),
    "jacket_open_front": ([[HEM_SIDE, *CUFFS], [HEM_SIDE], [HEM, *CUFFS],
                           {"seeds": [HEM_SIDE, *CUFFS], "smoothing": SMOOTH}], RIB_BAND),
    "cap_with_slot": ([[HEM], [HEM, {"point": [0.0, 0.05, 0.1]}],
                       {"seeds": [HEM], "smoothing": SMOOTH}], RIB_BAND),
    "plush_toy": ([[HEM], [{"point": [0.0, 0.24, 0.0]}],
                   {"seeds": [{"point": [0.0, 0.24, 0.0]}], "smoothing": SMOOTH}], []),
    "tunnel_part": ([[HEM], [{"point": [-0.06, 0.04, 0.0]}],
                     {"seeds": [HEM], "smoothing": SMOOTH}], []),
    "two_flat_sheets": ([[HEM_SIDE]], []),
    "capped_cylinder": ([[HEM]], []),
}
SLEEVED = ("tshirt", "jacket_open_front")
# the shirts at --faces 1500 would have 29 mm stitches (about 35 round the body), coarser than
# any knit: tessellate refuses their collapsed underarm faces and mesh-relax stalls on the
# pleated surface there, so they take at least this many (15 mm stitches)
FACES_AT_LEAST = {"tshirt": 6000, "jacket_open_front": 6000}


# ---------------------------------------------------------------- measures

def stitch_size(v: np.ndarray, o: np.ndarray, c: np.ndarray, faces: int) -> tuple[float, float]:
    """(course width, wale height) in m, 1.2 : 1, giving about ``faces`` stitch faces over
    the mesh's area, rounded to 0.1 mm."""
    from stitchmesh.numerics.triangles import fan_triangulate

    T, _ = fan_triangulate(o, c)
    area = 0.5 * np.linalg.norm(np.cross(v[T[:, 1]] - v[T[:, 0]], v[T[:, 2]] - v[T[:, 0]]),
                                axis=1).sum()
    h = math.sqrt(area / faces / ASPECT)
    return round(ASPECT * h, 4), round(h, 4)


def shape_error(v, o, c, X: np.ndarray, sm, per_diagonal: int = 600) -> float:
    """Two-sided Hausdorff distance between the input (v, o, c) and the stitch mesh sm's faces
    at positions X (V', 3), over the input's bounding-box diagonal (tests/test_remesh.py's),
    sampled diagonal / per_diagonal apart (it overestimates by at most that)."""
    from stitchmesh.numerics import triangles
    from stitchmesh.numerics.surface_distance import hausdorff

    diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
    T1, _ = triangles.fan_triangulate(o, c)
    T2, _ = triangles.fan_triangulate(sm.face_offsets, sm.face_vertices)
    return hausdorff(v, T1, X, T2, diagonal / per_diagonal) / diagonal


def _samples_with_triangles(V: np.ndarray, T: np.ndarray, spacing: float
                            ) -> tuple[np.ndarray, np.ndarray]:
    """((k, 3) points on the triangles T (m, 3) at most ``spacing`` apart, (k,) their
    triangle)."""
    P0, P1, P2 = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    longest = np.max([np.linalg.norm(P1 - P0, axis=1), np.linalg.norm(P2 - P1, axis=1),
                      np.linalg.norm(P0 - P2, axis=1)], axis=0)
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    pts, tri = [], []
    for n in np.unique(steps):
        sel = np.flatnonzero(steps == n)
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        a, b = i[keep] / n, j[keep] / n
        p = (P0[sel, None, :] + a[None, :, None] * (P1[sel] - P0[sel])[:, None, :]
             + b[None, :, None] * (P2[sel] - P0[sel])[:, None, :])
        pts.append(p.reshape(-1, 3))
        tri.append(np.repeat(sel, len(a)))
    return np.concatenate(pts), np.concatenate(tri)


def face_normals(X: np.ndarray, offsets: np.ndarray, corners: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """((F, 3) Newell normals (area-weighted, not unit), (F, 3) centroids) of polygons."""
    from stitchmesh.numerics.topology import corner_faces, next_corner

    f = corner_faces(offsets)
    p, q = X[corners], X[corners[next_corner(offsets)]]
    n = np.stack([np.bincount(f, weights=np.cross(p, q)[:, k], minlength=len(offsets) - 1)
                  for k in range(3)], axis=1)
    sizes = np.diff(offsets)[:, None]
    centre = np.stack([np.bincount(f, weights=p[:, k], minlength=len(offsets) - 1)
                       for k in range(3)], axis=1) / sizes
    return n, centre


def inverted_against_input(v, o, c, X: np.ndarray, sm) -> int:
    """Stitch faces (at positions X) whose normal points against the input surface's normal
    at the input point nearest their centroid: an independent count of inverted faces."""
    from scipy.spatial import cKDTree

    from stitchmesh.numerics.triangles import fan_triangulate

    T, _ = fan_triangulate(o, c)
    n_in = np.cross(v[T[:, 1]] - v[T[:, 0]], v[T[:, 2]] - v[T[:, 0]])
    diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
    pts, tri = _samples_with_triangles(v, T, diagonal / 300)
    n_out, centre = face_normals(X, sm.face_offsets, sm.face_vertices)
    _, near = cKDTree(pts).query(centre, workers=-1)
    return int((np.einsum("ij,ij->i", n_out, n_in[tri[near]]) < 0).sum())


def sleeve_row_angles(X: np.ndarray, sm, axes: np.ndarray, radius: float) -> dict:
    """How far the sleeves' course edges (at positions X) are from perpendicular to the sleeve
    axes (2, 2, 3): edges whose midpoints lie from 30 % to 100 % of the way from shoulder to
    cuff and within 1.5 ``radius`` of the axis. Returns edges, median and 90th percentile
    deviation from perpendicular (degrees), and the fraction within PERPENDICULAR."""
    from stitchmesh.formats.schema import EDGE_COURSE

    e = sm.edges[sm.edge_label == EDGE_COURSE]
    a, b = X[e[:, 0]], X[e[:, 1]]
    mid, d = 0.5 * (a + b), b - a
    dev = []
    for start, end in axes:
        axis = end - start
        length = float(np.linalg.norm(axis))
        u = axis / length
        t = (mid - start) @ u / length
        off = np.linalg.norm(mid - start - np.outer(t * length, u), axis=1)
        sel = (t > 0.3) & (t <= 1.0) & (off < 1.5 * radius)
        cos = np.abs(d[sel] @ u) / np.maximum(np.linalg.norm(d[sel], axis=1), 1e-300)
        dev.append(90.0 - np.degrees(np.arccos(np.clip(cos, 0, 1))))
    dev = np.concatenate(dev)
    if not len(dev):
        return dict(edges=0)
    return dict(edges=int(len(dev)), median=float(np.median(dev)),
                p90=float(np.percentile(dev, 90)),
                within=float(np.mean(dev <= PERPENDICULAR)))


# ---------------------------------------------------------------- the stages

def _stage_file(kind: str, mesh, yarns, input_mesh, params: dict, name: str):
    from stitchmesh.formats.hdf5 import StageFile, provenance

    attrs = provenance(kind, params, "garment_suite_bench", "m", name, vertices_exact=False)
    attrs["yarn_embedding_exact"] = np.int32(kind == "yarn-gen")   # yarn-relax moves them
    return StageFile("yarn-model", mesh, attrs, input_mesh, yarns)


STAGES = ("remesh", "tessellate", "pattern", "mesh-relax", "yarn-gen", "yarn-relax", "checks")


def run_stages(name: str, seeds: list[dict], size: tuple[float, float], max_steps: int,
               folder: str, remesh_extra: dict | None = None) -> dict:
    """The stages for one choice of seeds: 'reached' (the last stage done), 'refused' or
    'crashed' ("stage: Error: message"), 'seconds' per stage and the stages' results under
    the names remesh, tessellate (its result), pattern (the stitch mesh), mesh_relax (the
    kernel's result), relaxed (the relaxed stitch mesh), yarns, yarn_relax, relaxed_yarns,
    checks (check_scene's dict)."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.checks.__main__ import check_scene
    from stitchmesh.errors import StitchMeshError
    from stitchmesh.formats import write_stage_file
    from stitchmesh.numerics import garment_shapes
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.mesh_relax.kernel import relax as mesh_relax
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary
    from stitchmesh.stages.remesh.kernel import remesh
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_gen.kernel import auto_radius, face_models, generate
    from stitchmesh.stages.yarn_relax.setup import set_up
    from stitchmesh.stages.yarn_relax.kernel import relax as yarn_relax

    edits = SHAPES[name][1]
    v, o, c = garment_shapes.GENERATORS[name]()
    out = dict(reached="input", seconds={})
    cat = load_catalog()
    where = os.path.join(folder, f"garment-{name}")

    def remesh_():
        return remesh(v, o, c, dict(stage_defaults("remesh"), seeds=seeds, **(remesh_extra or {})),
                      size)

    def tessellate_():
        return tessellate(out["remesh"].mesh, size, stage_defaults("tessellate"))

    def pattern_():
        res = out["tessellate"]
        return (run_edits(res.mesh, res.input_mesh, edits, cat, PatternLibrary(cat)).mesh
                if edits else res.mesh)

    def mesh_relax_():
        res = mesh_relax(out["pattern"], out["tessellate"].input_mesh,
                         stage_defaults("mesh-relax"))
        out["relaxed"] = res.relaxed_mesh(out["pattern"])
        return res

    def yarn_gen_():
        m = out["relaxed"]
        models, face_model = face_models(m, cat)
        yarns = generate(m, models, face_model, auto_radius(m))
        os.makedirs(where, exist_ok=True)
        for stale in ("yarn-gen.h5", "yarn-relax.h5"):
            if os.path.exists(os.path.join(where, stale)):
                os.remove(os.path.join(where, stale))
        write_stage_file(os.path.join(where, "yarn-gen.h5"),
                         _stage_file("yarn-gen", m, yarns, out["tessellate"].input_mesh,
                                     stage_defaults("yarn-gen"), name))
        return yarns

    def yarn_relax_():
        import dataclasses

        params = dict(stage_defaults("yarn-relax"), max_steps=int(max_steps))
        m, yarns = out["relaxed"], out["yarn-gen"]
        setup = set_up(SimpleNamespace(yarns=yarns, mesh=m, attrs={"units": "m"}), params)
        res = yarn_relax(setup.X_gen, setup.topo, params, setup.constraint, shape=setup.shape,
                         model=setup.model)
        out["relaxed_yarns"] = dataclasses.replace(yarns, point_position=res.X * setup.radius)
        write_stage_file(os.path.join(where, "yarn-relax.h5"),
                         _stage_file("yarn-relax", m, out["relaxed_yarns"],
                                     out["tessellate"].input_mesh, params, name))
        return res

    steps = dict(zip(STAGES, (remesh_, tessellate_, pattern_, mesh_relax_, yarn_gen_,
                              yarn_relax_, lambda: check_scene(where))))
    stage = "remesh"
    try:
        for stage, fn in steps.items():
            t0 = time.perf_counter()
            out[stage] = fn()
            out["seconds"][stage] = round(time.perf_counter() - t0, 2)
            out["reached"] = stage
    except Exception as exc:                  # a refusal (or a crash) is reported, not fatal
        kind = "refused" if isinstance(exc, StitchMeshError) else "crashed"
        out[kind] = f"{stage}: {type(exc).__name__}: {exc}"
        if kind == "crashed":
            out["traceback"] = traceback.format_exc(limit=6)
    return out


def far_vertices(v, o, c, X: np.ndarray, distance: float) -> int:
    """Vertices X (n, 3) farther than ``distance`` from the input surface (sampled)."""
    from scipy.spatial import cKDTree

    from stitchmesh.numerics.triangles import fan_triangulate

    T, _ = fan_triangulate(o, c)
    pts, _ = _samples_with_triangles(v, T, 0.25 * distance)
    d, _ = cKDTree(pts).query(X, workers=-1)
    return int((d > distance).sum())


def measure(name: str, run: dict, v, o, c, size) -> dict:
    """The figures of a run (see the module docstring)."""
    from stitchmesh.numerics import garment_shapes

    rec = {}
    if "remesh" in run:
        rec.update(rows=int(run["remesh"].mesh.face_row.max()) + 1,
                   remesh_faces=int(run["remesh"].mesh.n_faces))
    if "tessellate" in run:
        sm = run["tessellate"].mesh
        rec.update(stitch_faces=int(sm.n_faces),
                   shape_error_tessellate=shape_error(v, o, c, sm.vertices, sm),
                   far_vertices_tessellate=far_vertices(v, o, c, sm.vertices, size[0]))
    if "pattern" in run:
        rec["stitch_faces"] = int(run["pattern"].n_faces)
    if "mesh-relax" in run:
        mr, m = run["mesh-relax"], run["relaxed"]
        rec.update(mesh_relax_steps=len(mr.history["step"]), mesh_relax_converged=mr.converged,
                   mesh_relax_stop=mr.stop_reason, inverted_mesh_relax=int(len(mr.inverted)),
                   inverted_independent=inverted_against_input(v, o, c, m.vertices, m),
                   shape_error_relaxed=shape_error(v, o, c, m.vertices, m, 300))
    if name in SLEEVED and "pattern" in run:    # on mesh-relax's surface, else tessellate's
        m = run["relaxed"] if "relaxed" in run else run["pattern"]
        rec["sleeve_rows"] = dict(sleeve_row_angles(m.vertices, m,
                                                    garment_shapes.shirt_sleeve_axes(), 0.08),
                                  on="mesh-relax" if "relaxed" in run else "tessellate")
    if "yarn-gen" in run:
        rec["control_points"] = int(run["yarn-gen"].n_points)
    if "yarn-relax" in run:
        yr = run["yarn-relax"]
        rec.update(yarn_relax_steps=int(yr.steps), yarn_relax_converged=bool(yr.converged),
                   yarn_relax_stop=yr.stop_reason)
    if "checks" in run:
        chk = run["checks"]
        rec["checks"] = {k: chk[k] for k in ("ok", "deepest_penetration", "crossings_checked",
                                             "crossings_flipped", "problems") if k in chk}
        rec["checks"]["longest_segment_radii"] = _longest_segment(run["relaxed_yarns"])
    return rec


def run_shape(name: str, faces: int, max_steps: int, folder: str, log=print) -> dict:
    """One shape through the stages with each of its seed choices in turn, as a user would
    try them, until one reaches the checks; the figures are those of the choice that got
    furthest (the first of equals), 'attempts' what each choice reached or the message that
    stopped it; 'artefacts' the arrays for the pictures."""
    from stitchmesh.numerics import garment_shapes

    choices, edits = SHAPES[name]
    v, o, c = garment_shapes.GENERATORS[name]()
    size = stitch_size(v, o, c, max(faces, FACES_AT_LEAST.get(name, 0)))
    best, attempts = None, []
    for choice in choices:
        # a choice is the seeds, or {"seeds": [...], other remesh parameters} (a fix a refusal
        # named, such as a larger smoothing)
        seeds = choice if isinstance(choice, list) else choice["seeds"]
        extra = {} if isinstance(choice, list) else {k: v for k, v in choice.items() if k != "seeds"}
        run = run_stages(name, seeds, size, max_steps, folder, extra)
        stop = run.get("refused") or run.get("crashed")
        attempts.append(dict(seeds=seeds, remesh=extra, reached=run["reached"], stopped=stop,
                             seconds=run["seconds"]))
        log(f"  seeds {seeds}{f' remesh {extra}' if extra else ''}: reached {run['reached']}"
            + (f"; {stop[:300]}" if stop else ""))
        rank = STAGES.index(run["reached"]) if run["reached"] in STAGES else -1
        if best is None or rank > best[0]:
            best = (rank, choice, run)
        if run["reached"] == "checks":
            break
    _, choice, run = best
    seeds = choice if isinstance(choice, list) else choice["seeds"]
    rec = dict(name=name, input_faces=int(len(o) - 1), stitch_size_mm=[1e3 * s for s in size],
               seeds=seeds, pattern=edits[0]["pattern"] if edits else "stockinette",
               reached=run["reached"], seconds=run["seconds"], attempts=attempts)
    for key in ("refused", "crashed", "traceback"):
        if key in run:
            rec[key] = run[key]
    rec.update(measure(name, run, v, o, c, size))
    art = dict(v=v, o=o, c=c)
    if "tessellate" in run:
        art["tessellated"] = run["pattern"] if "pattern" in run else run["tessellate"].mesh
    if "relaxed" in run:
        art["mesh"] = run["relaxed"]
    if "relaxed_yarns" in run:
        art["yarns"] = run["relaxed_yarns"]
    return dict(rec, artefacts=art)


def _longest_segment(yarns) -> float:
    """The longest control-polygon segment of the yarns, in yarn radii."""
    from stitchmesh.checks.yarns import segment_lengths

    seg = segment_lengths(np.asarray(yarns.point_position), np.asarray(yarns.yarn_offsets),
                          np.asarray(yarns.yarn_closed, bool))
    return float(seg.max() / np.median(yarns.point_radius)) if len(seg) else math.nan


# ---------------------------------------------------------------- pictures

def _panel(polydata, scalars: str | None, cmap: str, rgb: bool, direction, up, title: str,
           size: int) -> np.ndarray:
    """(size, size, 3) uint8: one off-screen pyvista view along -direction."""
    import pyvista as pv

    pl = pv.Plotter(off_screen=True, window_size=(size, size), border=False)
    pl.set_background("white")
    pl.add_mesh(polydata, scalars=scalars, cmap=cmap, rgb=rgb, show_edges=not rgb,
                edge_color="#444444", line_width=0.5, smooth_shading=rgb, show_scalar_bar=False)
    pl.add_text(title, font_size=9, color="black")
    centre = np.asarray(polydata.center)
    reach = float(np.linalg.norm(np.ptp(np.asarray(polydata.points), axis=0)))
    pl.camera_position = [tuple(centre + np.asarray(direction, float) * 3 * reach),
                          tuple(centre), tuple(up)]
    pl.enable_parallel_projection()
    pl.reset_camera()
    try:
        img = np.asarray(pl.screenshot(return_img=True))
    finally:
        pl.close()
    return np.ascontiguousarray(img[:, :, :3]).astype(np.uint8)


def _faces_polydata(X: np.ndarray, offsets: np.ndarray, corners: np.ndarray):
    import pyvista as pv

    sizes = np.diff(offsets)
    cells = np.insert(corners, offsets[:-1], sizes)
    return pv.PolyData(np.asarray(X, np.float64), cells.astype(np.int64))


def contact_sheet(r: dict, path: str, size: int = 420) -> str | None:
    """garment-<name>.png: the input, the relaxed stitch mesh (the tessellated one where
    mesh-relax refused) coloured by row (front and back, three-quarter view) and the relaxed
    yarns by stitch type, as far as the shape got."""
    import vtk

    from stitchmesh.contact_sheet import tile, write_png

    vtk.vtkObject.GlobalWarningDisplayOff()
    art, name = r["artefacts"], r["name"]
    views = (((0.0, 0.25, 1.0), "front"), ((0.6, 0.4, -0.8), "back, three-quarter"))
    images = [_panel(_faces_polydata(art["v"], art["o"], art["c"]), None, "gray", False,
                     views[0][0], (0, 1, 0), f"{name}: input", size)]
    shown = ("mesh", "mesh-relax") if "mesh" in art else ("tessellated", "tessellate")
    if shown[0] in art:                     # mesh-relax's surface, else tessellate's (refused)
        m = art[shown[0]]
        pd = _faces_polydata(m.vertices, m.face_offsets, m.face_vertices)
        pd.cell_data["row"] = (np.asarray(m.face_row) % 20).astype(np.float64)
        for d, label in views:
            images.append(_panel(pd, "row", "tab20", False, d, (0, 1, 0),
                                 f"{name}: {shown[1]} by row, {label}", size))
    if "yarns" in art:
        from stitchmesh.render import yarn_tubes

        sf = SimpleNamespace(yarns=art["yarns"], mesh=art["mesh"], attrs={"units": "m"},
                             kind="yarn")
        tubes = yarn_tubes(sf)
        m = art["mesh"]
        k = len(m.stitch_type_names)
        rgb = (m.stitch_type_colours if m.stitch_type_colours is not None
               else np.full((k, 3), 200)).astype(np.uint8)
        st = np.asarray(tubes.point_data["stitch_type"])
        tubes.point_data["stitch_rgb"] = rgb[np.clip(st, 0, k - 1)]
        images.append(_panel(tubes, "stitch_rgb", "gray", True, views[0][0], (0, 1, 0),
                             f"{name}: relaxed yarns", size))
    write_png(tile(images, columns=2), path)
    return path


# ---------------------------------------------------------------- report

def _pct(x) -> str:
    return f"{100 * x:.2f} %" if isinstance(x, float) else "-"


def code_state() -> str:
    """The commit benched, and the stage files changed in the working tree beside it."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout

    head = git("rev-parse", "--short", "HEAD").strip()
    changed = [line[3:] for line in git("status", "--porcelain", "--", "stages",
                                        "numerics").splitlines() if line[:2].strip() == "M"]
    return f"commit {head}" + (f", uncommitted changes in {', '.join(changed)}" if changed
                               else "")


def table(results: list[dict], faces: int, max_steps: int) -> str:
    lines = [f"# Garment suite (issue 29 item 7): numerics.garment_shapes through the stages",
             "",
             f"Stitch size per mesh for about {faces} stitch faces (1.2 : 1); remesh defaults "
             f"but the seeds shown; stage defaults elsewhere; yarn-relax at most {max_steps} "
             "steps; checks: stitchmesh.checks.check_scene on the files written. Shape error: "
             "two-sided Hausdorff over the input's bounding-box diagonal, tessellated (sampled "
             "diagonal / 600 apart, as tests/test_remesh.py) / relaxed (diagonal / 300: it "
             "may overestimate by up to 0.33 %). "
             "Inverted: mesh-relax's count / an independent count (face normal against the "
             "input's at the nearest point).", "",
             f"Code: {code_state()}.", "",
             "| mesh | input faces | stitch (mm) | reached | rows | stitch faces | shape error "
             "| tessellate vertices off the surface by > a stitch "
             "| inverted | mesh-relax | sleeve rows off perpendicular (median, p90, within 20 deg) "
             "| yarn-relax | checks |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        sz = "x".join(f"{s:.1f}" for s in r["stitch_size_mm"])
        shape = (f"{_pct(r.get('shape_error_tessellate'))} / {_pct(r.get('shape_error_relaxed'))}"
                 if "shape_error_tessellate" in r else "-")
        inv = (f"{r['inverted_mesh_relax']} / {r['inverted_independent']}"
               if "inverted_mesh_relax" in r else "-")
        mrel = (f"{r['mesh_relax_steps']} steps, {'converged' if r['mesh_relax_converged'] else 'not converged'}"
                if "mesh_relax_steps" in r else "-")
        sl = r.get("sleeve_rows")
        sleeve = (f"{sl['median']:.0f}, {sl['p90']:.0f} deg, {100 * sl['within']:.0f} % of "
                  f"{sl['edges']} ({sl['on']})"
                  if sl and sl.get("edges") else ("no sleeve edges" if sl else "-"))
        yr = (f"{r['yarn_relax_steps']} steps, {'converged' if r['yarn_relax_converged'] else 'not converged'}"
              if "yarn_relax_steps" in r else "-")
        ch = r.get("checks")
        checks = (f"{'pass' if ch['ok'] else 'FAIL'}: penetration {ch.get('deepest_penetration', math.nan):.2f}, "
                  f"flipped {ch.get('crossings_flipped', '-')}/{ch.get('crossings_checked', '-')}, "
                  f"longest segment {ch['longest_segment_radii']:.1f} r" if ch else "-")
        lines.append(f"| {r['name']} | {r['input_faces']} | {sz} | {r['reached']} | "
                     f"{r.get('rows', '-')} | {r.get('stitch_faces', '-')} | {shape} | "
                     f"{r.get('far_vertices_tessellate', '-')} | {inv} | "
                     f"{mrel} | {sleeve} | {yr} | {checks} |")
    lines += ["", "## Seed (and remesh) choices tried (in turn, until one reached the checks)", ""]
    for r in results:
        for a in r["attempts"]:
            lines.append(f"- {r['name']} seeds {json.dumps(a['seeds'])}"
                         + (f" remesh {json.dumps(a['remesh'])}" if a.get("remesh") else "")
                         + f": reached {a['reached']}"
                         + (f"; {a['stopped'].splitlines()[0]}" if a["stopped"] else ""))
    lines += ["", "## Refusals and failures (of the choice shown)", ""]
    for r in results:
        for key in ("refused", "crashed"):
            if key in r:
                lines.append(f"- **{r['name']}** {key} at {r[key]}")
        if r.get("checks") and not r["checks"]["ok"]:
            lines.append(f"- **{r['name']}** checks: " + "; ".join(
                p.split(": ", 1)[-1] for p in r["checks"]["problems"]))
        if "mesh_relax_stop" in r and not r["mesh_relax_converged"]:
            lines.append(f"- **{r['name']}** mesh-relax: {r['mesh_relax_stop']}")
    return "\n".join(lines) + "\n"


def bench(shapes: list[str], faces: int, max_steps: int, folder: str, pictures: bool = True,
          log=print) -> list[dict]:
    """Run every shape, write garment_suite.md / .json and the contact sheets."""
    os.makedirs(folder, exist_ok=True)
    results = []
    for name in shapes:
        log(f"{name}: ...")
        t0 = time.perf_counter()
        r = run_shape(name, faces, max_steps, folder, log)
        r["total_seconds"] = round(time.perf_counter() - t0, 1)
        log(f"  reached {r['reached']} in {r['total_seconds']} s")
        if pictures:
            try:
                r["picture"] = contact_sheet(r, os.path.join(folder, f"garment-{name}.png"))
            except Exception as exc:          # a picture that fails is named, not fatal
                r["picture_error"] = f"{type(exc).__name__}: {exc}"
                log(f"  picture failed: {r['picture_error']}")
        results.append(r)
    clean = [{k: v for k, v in r.items() if k != "artefacts"} for r in results]
    text = table(clean, faces, max_steps)
    with open(os.path.join(folder, "garment_suite.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(folder, "garment_suite.json"), "w") as fh:
        json.dump(dict(faces=faces, max_steps=max_steps, shapes=clean), fh, indent=1,
                  default=lambda x: x.item() if hasattr(x, "item") else str(x))
    log(text)
    return clean


def report(folder: str) -> None:
    """make bench's entry: all seven shapes at the defaults."""
    bench(list(SHAPES), 1500, 60, folder)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", default=",".join(SHAPES),
                    help="comma-separated of " + ", ".join(SHAPES))
    ap.add_argument("--faces", type=int, default=1500, help="stitch faces to aim for (1500)")
    ap.add_argument("--max-steps", type=int, default=60, help="yarn-relax steps at most (60)")
    ap.add_argument("--out", default=os.path.join("build", "bench"))
    ap.add_argument("--no-pictures", action="store_true")
    args = ap.parse_args(argv)
    names = [s.strip() for s in args.shapes.split(",") if s.strip()]
    bad = [s for s in names if s not in SHAPES]
    if bad:
        ap.error(f"unknown shapes {', '.join(bad)} (use {', '.join(SHAPES)})")
    bench(names, args.faces, args.max_steps, args.out, pictures=not args.no_pictures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
