"""Realism bench (issue 28 item 3): the realism-* scenes of pipeline.toml (flat stockinette,
1x1 and 2x2 rib, garter, seed, braid cable; one yarn) made into yarn by the stage kernels,
relaxed FREELY (the scene's yarn-relax parameters: Newton steps, no Eq. 5, no patches), proven
at rest by continuing the same Model for 25 % more steps (tolerance 1e-12, so it cannot stop
early) and measuring the largest control-point displacement over them (pass: < 0.1 radii),
and measured with stitchmesh.fabric before and after against real fabric's targets (rib
pull-in, garter packing, Munden's constants, curl, yarns in contact).

Writes to --out (build/bench): realism.md (the tables), realism.json (every number),
realism-<scene>.npz (generated and relaxed control points in metres, the yarn arrays, so
pictures can be remade) and realism-<scene>.png (contact sheet: generated and relaxed, whole
front, front close-up and edge-on, side by side).

examples:
  .venv/bin/python bench/realism_bench.py --size 10 --max-steps 200 --scenes stockinette,rib-2x2
  .venv/bin/python bench/realism_bench.py             # all six at 20 x 20 (slow: many minutes)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from types import SimpleNamespace

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SCENES = ("stockinette", "rib-1x1", "rib-2x2", "garter", "seed", "cable")
PROOF_FRACTION = 0.25      # continue this fraction of the steps made ...
PROOF_TOLERANCE = 1e-12    # ... with a tolerance no step reaches
PROOF_LIMIT = 0.1          # radii: the largest control-point motion over them at rest
MEASURES = ("width", "height", "thickness", "wale_spacing", "course_spacing",
            "stitches_per_10cm", "rows_per_10cm", "loop_length", "k_c", "k_w", "R",
            "loop_length_over_diameter", "curl_left", "curl_right", "curl_bottom", "curl_top",
            "crossing_distance", "crossings", "diameter")
CURLS = ("curl_left", "curl_right", "curl_bottom", "curl_top")


# ---------------------------------------------------------------- swatches

def scene_input(scene, size: int) -> dict:
    """The generator keywords of a realism scene for a swatch of ``size`` x ``size`` stitches
    (the scene's own input when it is that size; sheet: width, height in m, columns, rows)."""
    kw = {k: v for k, v in scene.input.items() if k != "generator"}
    sw, sh = scene.stitch_size
    if round(kw["width"] / sw) == size and round(kw["height"] / sh) == size:
        return kw
    quads = max(1, math.ceil(size / 5))
    return dict(kw, width=size * sw, height=size * sh, columns=quads, rows=quads)


def build_yarns(pipeline, scene, size: int):
    """The scene's stages up to yarn-gen, by their kernels and the scene's parameters:
    (YarnSet, stitch mesh) in metres."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.numerics import generators
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_gen.kernel import face_models, generate

    v, o, c = generators.GENERATORS[scene.input["generator"]](**scene_input(scene, size))
    labelled = label_mesh(v, o, c, pipeline.stage_parameters(scene, "label")).mesh
    res = tessellate(labelled, tuple(scene.stitch_size),
                     pipeline.stage_parameters(scene, "tessellate"))
    mesh, cat = res.mesh, load_catalog()
    if "pattern" in scene.stages:
        edits = pipeline.stage_parameters(scene, "pattern")["edits"]
        mesh = run_edits(mesh, res.input_mesh, edits, cat, PatternLibrary(cat)).mesh
    models, face_model = face_models(mesh, cat)
    radius = float(pipeline.stage_parameters(scene, "yarn-gen")["radius"])
    return generate(mesh, models, face_model, radius), mesh


def stage_file(yarns, mesh, X_m: np.ndarray | None = None):
    """A StageFile-like object for stitchmesh.fabric and the renderer: .yarns (positions
    replaced by X_m (P, 3) in metres if given), .mesh, .attrs {"units": "m"}."""
    if X_m is not None:
        yarns = dataclasses.replace(yarns, point_position=np.asarray(X_m, np.float64))
    return SimpleNamespace(yarns=yarns, mesh=mesh, attrs={"units": "m"}, kind="yarn")


# ---------------------------------------------------------------- relaxation and proof

def relax_free(yarns, mesh, params: dict) -> dict:
    """Relax with ``params`` (the stage's own setup: stages.yarn_relax.setup.set_up), then the
    equilibrium proof: the same Model continued for 25 % more steps (at least one) with
    tolerance 1e-12. Returns steps, seconds, converged, stop_reason, proof_steps,
    proof_seconds, proof_max_motion (radii: largest control-point displacement from the
    relaxed state to the end of the continuation), proof_max_step_motion (radii: largest
    per-step motion in it), proof_median_motion and proof_p95_motion (radii: of the points'
    displacements), proof_force (the RMS force at its end), radius (m), X (P, 3) relaxed and X_proof (P, 3) in metres."""
    from stitchmesh.stages.yarn_relax.setup import set_up
    from stitchmesh.stages.yarn_relax.kernel import relax

    setup = set_up(stage_file(yarns, mesh), params)
    t0 = time.perf_counter()
    res = relax(setup.X_gen, setup.topo, params, setup.constraint, shape=setup.shape,
                model=setup.model)
    seconds = time.perf_counter() - t0
    more = max(1, math.ceil(PROOF_FRACTION * res.steps))
    proof_params = dict(params, tolerance=PROOF_TOLERANCE, max_steps=res.steps + more)
    t1 = time.perf_counter()
    proof = relax(res.X, setup.topo, proof_params, setup.constraint, start_step=res.steps,
                  shape=setup.shape, model=setup.model)
    proof_seconds = time.perf_counter() - t1
    motion = np.linalg.norm(proof.X - res.X, axis=1)
    moved = float(motion.max())
    step_motion = proof.history["max_motion"]
    return dict(steps=res.steps, seconds=seconds, converged=bool(res.converged),
                stop_reason=res.stop_reason, proof_steps=proof.steps - res.steps,
                proof_seconds=proof_seconds, proof_max_motion=moved,
                proof_max_step_motion=float(step_motion.max()) if len(step_motion) else math.nan,
                proof_median_motion=float(np.median(motion)),
                proof_p95_motion=float(np.percentile(motion, 95)),
                proof_force=float(proof.history["residual"][-1]),
                proof_pass=bool(moved < PROOF_LIMIT), radius=setup.radius,
                X=res.X * setup.radius, X_proof=proof.X * setup.radius)


def run_scene(pipeline, name: str, size: int, max_steps: int | None) -> dict:
    """One realism scene: build, measure generated, relax, prove, measure relaxed. The dict
    has the relaxation's figures, 'generated' and 'relaxed' measures (FabricMeasures as
    dicts), the yarns, mesh and positions for files and pictures, or 'error' (text)."""
    from stitchmesh.fabric import measure_fabric

    scene = pipeline.scene(f"realism-{name}")
    params = pipeline.stage_parameters(scene, "yarn-relax")
    if max_steps is not None:
        params = dict(params, max_steps=int(max_steps))
    yarns, mesh = build_yarns(pipeline, scene, size)
    out = dict(scene=name, size=size, points=int(yarns.n_points), yarns=yarns, mesh=mesh,
               params={k: params[k] for k in ("solver", "tau", "free", "max_steps",
                                              "tolerance", "force_tolerance", "patience")})
    out["generated"] = measure_fabric(stage_file(yarns, mesh)).as_dict()
    out.update(relax_free(yarns, mesh, params))
    out["relaxed"] = measure_fabric(stage_file(yarns, mesh, out["X"])).as_dict()
    return out


# ---------------------------------------------------------------- targets

def _verdict(ok: bool, by: float, unit: str = "") -> str:
    return "PASS" if ok else f"MISS by {by:.3g}{unit}"


def _within(value: float, target: float, tol: float) -> tuple[bool, float]:
    """(|value / target - 1| <= tol, the excess of that relative error over tol)."""
    rel = abs(value / target - 1.0)
    return rel <= tol, rel - tol


def targets(relaxed: dict[str, dict]) -> list[dict]:
    """The issue's targets on the relaxed measures of the scenes run (scene -> measures
    dict): each {"target", "value", "goal", "verdict"}; verdict "n/a (...)" where a scene it
    needs was not run or failed."""
    out = []

    def add(target: str, needs: list[str], fn) -> None:
        missing = [s for s in needs if s not in relaxed]
        if missing:
            out.append(dict(target=target, value=math.nan, goal="",
                            verdict=f"n/a ({', '.join(missing)} not measured)"))
            return
        value, goal, ok, by = fn()
        out.append(dict(target=target, value=value, goal=goal,
                        verdict="n/a (NaN)" if not np.isfinite(value) else _verdict(ok, by)))

    st = relaxed.get("stockinette", {})
    for rib in ("rib-1x1", "rib-2x2"):
        def width_ratio(rib=rib):
            r = relaxed[rib]["width"] / st["width"]
            return r, "<= 0.8", r <= 0.8, r - 0.8
        add(f"{rib} width / stockinette width", [rib, "stockinette"], width_ratio)

    def garter_height():
        r = relaxed["garter"]["height"] / st["height"]
        return r, "<= 0.85", r <= 0.85, r - 0.85
    add("garter height / stockinette height", ["garter", "stockinette"], garter_height)

    for key, goal, tol in (("R", 1.3, 0.10), ("k_c", 5.0, 0.15), ("k_w", 3.8, 0.15)):
        def munden(key=key, goal=goal, tol=tol):
            v = st[key]
            ok, by = _within(v, goal, tol)
            return v, f"{goal} +- {tol:.0%}", ok, by
        add(f"stockinette {key}", ["stockinette"], munden)

    def l_over_d():
        v = st["loop_length_over_diameter"]
        return v, "18 .. 26", 18.0 <= v <= 26.0, max(18.0 - v, v - 26.0)
    add("stockinette l / d", ["stockinette"], l_over_d)

    for key, sign in zip(CURLS, (-1, -1, 1, 1)):
        def curl(key=key, sign=sign):
            v = st[key]
            return v, "< 0 (purl side)" if sign < 0 else "> 0 (knit side)", sign * v > 0, abs(v)
        add(f"stockinette {key}", ["stockinette"], curl)

    for flat in ("garter", "seed"):
        def flatness(flat=flat):
            mean = lambda m: float(np.mean([abs(m[k]) for k in CURLS]))   # noqa: E731
            r = mean(relaxed[flat]) / mean(st)
            return r, "< 0.25 (|curl| mean / stockinette's)", r < 0.25, r - 0.25
        add(f"{flat} |curl| mean / stockinette's", [flat, "stockinette"], flatness)

    for name, m in relaxed.items():
        def contact(m=m):
            v = m["crossing_distance"]
            ok, by = _within(v, 1.0, 0.05)
            return v, "1 d +- 5%", ok, by
        add(f"{name} median crossing distance (d)", [name], contact)
    return out


# ---------------------------------------------------------------- tables and files

def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float) and not np.isfinite(v):
        return "nan"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def tables(results: list[dict], target_rows: list[dict]) -> str:
    """The markdown text: the relaxation and proof per scene, every measure generated ->
    relaxed per scene, the targets."""
    from stitchmesh.fabric import UNITS

    ok = [r for r in results if "error" not in r]
    lines = ["# Realism bench (issue 28): free relaxation of the realism-* scenes", ""]
    lines += ["| scene | size | points | solver | steps | seconds | converged | proof steps "
              "| proof max motion (radii) | median | 95th pct | RMS force after | proof < 0.1 |",
              "|---" * 13 + "|"]
    for r in ok:
        lines.append(f"| {r['scene']} | {r['size']}x{r['size']} | {r['points']} | "
                     f"{r['params']['solver']} | {r['steps']} | {r['seconds']:.1f} | "
                     f"{_fmt(r['converged'])} | {r['proof_steps']} | "
                     f"{r['proof_max_motion']:.3g} | {r['proof_median_motion']:.3g} | "
                     f"{r['proof_p95_motion']:.3g} | {r['proof_force']:.2e} | "
                     f"{'PASS' if r['proof_pass'] else 'MISS'} |")
    for r in results:
        if "error" in r:
            lines.append(f"| {r['scene']} | failed: {r['error']} |")
    lines += ["", "Measures (stitchmesh.fabric), generated -> relaxed:", ""]
    lines += ["| measure | unit | " + " | ".join(r["scene"] for r in ok) + " |",
              "|---" * (2 + len(ok)) + "|"]
    for key in MEASURES:
        cells = [f"{_fmt(r['generated'][key])} -> {_fmt(r['relaxed'][key])}" for r in ok]
        lines.append(f"| {key} | {UNITS[key]} | " + " | ".join(cells) + " |")
    lines += ["", "Targets (relaxed):", "", "| target | value | goal | verdict |",
              "|---|---|---|---|"]
    for t in target_rows:
        lines.append(f"| {t['target']} | {_fmt(t['value'])} | {t['goal']} | {t['verdict']} |")
    return "\n".join(lines) + "\n"


def _jsonable(r: dict) -> dict:
    skip = ("yarns", "mesh", "X", "X_proof")
    return {k: v for k, v in r.items() if k not in skip}


def save_npz(r: dict, path: str) -> None:
    """Generated and relaxed control points (P, 3) in metres and the yarn arrays."""
    y = r["yarns"]
    np.savez_compressed(path, generated=y.point_position, relaxed=r["X"],
                        continued=r["X_proof"], yarn_offsets=y.yarn_offsets,
                        yarn_closed=y.yarn_closed, point_radius=y.point_radius,
                        point_loop=y.point_loop, point_face=y.point_face)


# ---------------------------------------------------------------- pictures

def _panel(sf, view: str, zoom: float, title: str, size: int) -> np.ndarray:
    """(size, size, 3) uint8: the yarn tubes, coloured by their face's stitch type as
    stitchmesh-render draws them, seen from the fabric frame's front (along -n, wales up) or
    edge-on (along the wale axis v, the knit side up), parallel projection, ``zoom`` about the
    swatch's centre (no stitch mesh drawn: a free relaxation leaves it behind)."""
    import pyvista as pv
    import vtk

    from stitchmesh.fabric import fabric_frame
    from stitchmesh.render import yarn_tubes

    vtk.vtkObject.GlobalWarningDisplayOff()
    origin_mm, frame = fabric_frame(sf)
    centre = origin_mm / 1000.0
    _, v, n = frame
    direction, up = (n, v) if view == "front" else (-v, n)
    tubes = yarn_tubes(sf)
    mesh = sf.mesh
    k = len(mesh.stitch_type_names)
    rgb = (mesh.stitch_type_colours if mesh.stitch_type_colours is not None
           else np.full((k, 3), 200)).astype(np.uint8)
    st = np.asarray(tubes.point_data["stitch_type"])
    tubes.point_data["stitch_rgb"] = rgb[np.clip(st, 0, k - 1)]
    pl = pv.Plotter(off_screen=True, window_size=(size, size), border=False)
    pl.set_background("white")
    pl.add_mesh(tubes, scalars="stitch_rgb", rgb=True, smooth_shading=True)
    pl.add_text(title, font_size=9, color="black")
    reach = float(np.linalg.norm(np.ptp(sf.yarns.point_position, axis=0)))
    pl.camera_position = [tuple(centre + direction * 3 * reach), tuple(centre), tuple(up)]
    pl.enable_parallel_projection()
    pl.reset_camera()
    pl.camera.zoom(zoom)
    try:
        img = np.asarray(pl.screenshot(return_img=True))
    finally:
        pl.close()
    return np.ascontiguousarray(img[:, :, :3]).astype(np.uint8)


def contact_sheet(r: dict, path: str, size: int = 500) -> str:
    """realism-<scene>.png: rows generated and relaxed, columns the whole front, a front
    close-up (zoom 2.5) and edge-on (whole swatch, seen along its wales), each in that
    state's own fabric frame (stitchmesh.fabric.fabric_frame)."""
    from stitchmesh.contact_sheet import tile, write_png

    images = []
    for label, X in (("generated", None), ("relaxed", r["X"])):
        sf = stage_file(r["yarns"], r["mesh"], X)
        images.append(_panel(sf, "front", 1.0, f"{r['scene']} {label}: front", size))
        images.append(_panel(sf, "front", 2.5, f"{r['scene']} {label}: front close-up", size))
        images.append(_panel(sf, "edge", 1.0, f"{r['scene']} {label}: edge-on (along wales)",
                             size))
    write_png(tile(images, columns=3), path)
    return path


# ---------------------------------------------------------------- driver

def bench(scenes: list[str], size: int, max_steps: int | None, folder: str,
          pictures: bool = True, config: str = os.path.join(ROOT, "pipeline.toml"),
          log=print) -> dict:
    """Run, measure, judge and write every file; returns the JSON payload."""
    from stitchmesh.config import load_pipeline
    from stitchmesh.errors import StitchMeshError

    pipeline = load_pipeline(config)
    os.makedirs(folder, exist_ok=True)
    results = []
    for name in scenes:
        log(f"realism-{name}: {size} x {size} stitches ...")
        try:
            r = run_scene(pipeline, name, size, max_steps)
        except StitchMeshError as exc:      # a refused scene is reported, not fatal
            results.append(dict(scene=name, size=size, error=f"{type(exc).__name__}: {exc}"))
            log(f"  failed: {results[-1]['error']}")
            continue
        log(f"  {r['steps']} steps in {r['seconds']:.1f} s, converged {r['converged']}; "
            f"+{r['proof_steps']} steps moved <= {r['proof_max_motion']:.3g} radii")
        save_npz(r, os.path.join(folder, f"realism-{name}.npz"))
        if pictures:
            r["picture"] = contact_sheet(r, os.path.join(folder, f"realism-{name}.png"))
        results.append(r)
    relaxed = {r["scene"]: r["relaxed"] for r in results if "error" not in r}
    target_rows = targets(relaxed)
    text = tables(results, target_rows)
    payload = dict(size=size, max_steps=max_steps, scenes=[_jsonable(r) for r in results],
                   targets=target_rows)
    with open(os.path.join(folder, "realism.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(folder, "realism.json"), "w") as fh:
        json.dump(payload, fh, indent=1, default=float)
    log(text)
    return payload


def report(folder: str) -> None:
    """make bench's entry: every realism scene at its own size and parameters."""
    bench(list(SCENES), 20, None, folder)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=",".join(SCENES),
                    help="comma-separated of " + ", ".join(SCENES))
    ap.add_argument("--size", type=int, default=20, help="stitches across and up (default 20)")
    ap.add_argument("--max-steps", type=int, default=None,
                    help="override the scenes' yarn-relax max_steps")
    ap.add_argument("--out", default=os.path.join("build", "bench"))
    ap.add_argument("--no-pictures", action="store_true")
    args = ap.parse_args(argv)
    names = [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in names if s not in SCENES]
    if bad:
        ap.error(f"unknown scenes {', '.join(bad)} (use {', '.join(SCENES)})")
    bench(names, args.size, args.max_steps, args.out, pictures=not args.no_pictures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
