"""make bench: timings of the stages that exist, on built-in meshes of growing size.

label: per mesh size, the seconds of each part of the label stage and of file output, and the
ratio of the whole label kernel to a floor measured in the same run: building the edge topology
once (one sort of all half-edges), which any labeller has to do.

tessellate: garment-sized stitch meshes (the paper's sweater has 21,568 faces, its dress 65,732)
made from built-in inputs: faces, vertices, seconds of the kernel and of the whole stage with
file input and output, against the same topology floor on the stitch mesh. Targets: a
sweater-sized mesh (>= 20,000 faces) under 2 s, a dress-sized one (>= 65,000) under 6 s.

mesh-relax (relax_bench.py), yarn-gen (yarn_bench.py: a sweater-sized stitch mesh into yarn
under 2 s, beside the time to write the same arrays to HDF5), yarn-relax (yarn_relax_bench.py:
error against run time) and its pull-through detection (pullthrough_bench.py: against ipctk,
and the safe bounds) and remesh (remesh_bench.py: a 50,000-triangle input under 10 s, and the
shape kept on every mesh issue 14 names) follow, then two yarn relaxations side by side
(threads_bench.py: the thread governor against the start-up race and one thread each), and
last the realism swatches (realism_bench.py: the realism-* scenes relaxed freely, proven at
rest, measured against real fabric; slow: six 20 x 20 free relaxations of up to 3000 steps),
and the garment fit (garment_fit_bench.py: the default tube built by make, its relaxed yarns'
distance to the mesh-relax surface and its 2x2 rib's knit wale spacing, relaxed / generated),
and the garment suite (garment_suite_bench.py: numerics.garment_shapes' seven garment meshes
through every stage to the yarn checks, or the refusal that stopped each; about 15 minutes).
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timing import best_of  # noqa: E402

from stitchmesh.registry import stage_defaults
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_LABELLED, KIND_STITCH, provenance
from stitchmesh.formats.vtk import edges_grid, faces_grid, write_vtu
from stitchmesh.numerics import generators
from stitchmesh.numerics.topology import build_edges
from stitchmesh.stages.label.kernel import label_mesh, label_prepared, prepare
from stitchmesh.stages.tessellate.kernel import tessellate

# name: (generator, parameters, label seeds, stitch size (course width, wale height), target s)
GARMENTS = {
    "sweater body": ("tapered_tube", dict(radius_bottom=0.2, radius_top=0.18, height=0.6,
                                          segments=32, rings=12), [{"lowest": "y"}],
                     (0.006, 0.005), 2.0),
    "hat": ("hat", dict(radius=0.3, segments=48, rings=16),
            [{"lowest": "y", "extent": "loop"}], (0.005, 0.004), None),
    "dress": ("tapered_tube", dict(radius_bottom=0.42, radius_top=0.16, height=1.1, segments=48,
                                   rings=24), [{"lowest": "y"}], (0.006, 0.005), 6.0),
    "fine input (1 stitch/face)": ("tube", dict(radius=0.3, height=1.0, segments=250, rings=200),
                                   [{"lowest": "y"}], (0.0075, 0.005), None),
}


def bench_label(segments: int, rings: int, folder: str) -> dict:
    v, o, c = generators.tube(0.5, 2.0, segments=segments, rings=rings)
    floor, _ = best_of(lambda: build_edges(o, c, len(v)))
    t_prep, p = best_of(lambda: prepare(v, o, c, pair=True))
    t_label, res = best_of(lambda: label_prepared(p, stage_defaults("label")))
    path = os.path.join(folder, "label.h5")
    sf = StageFile(KIND_LABELLED, res.mesh, provenance("label", {}, "bench", "m"))
    t_write, _ = best_of(lambda: write_stage_file(path, sf), 2)
    t_read, _ = best_of(lambda: read_stage_file(path), 2)
    t_vtk, _ = best_of(lambda: (write_vtu(os.path.join(folder, "f.vtu"), faces_grid(res.mesh)),
                                write_vtu(os.path.join(folder, "e.vtu"), edges_grid(res.mesh))), 2)
    return {"faces": len(o) - 1, "rows": rings, "floor": floor, "prepare": t_prep, "label": t_label,
            "write_h5": t_write, "read_h5": t_read, "vtk": t_vtk,
            "h5_MB": os.path.getsize(path) / 1e6}


def bench_tessellate(name: str, folder: str) -> dict:
    gen, kw, seeds, size, target = GARMENTS[name]
    v, o, c = generators.GENERATORS[gen](**kw)
    params = dict(stage_defaults("label"), seeds=seeds)
    lm = label_mesh(v, o, c, params).mesh
    label_path = os.path.join(folder, "label.h5")
    write_stage_file(label_path, StageFile(KIND_LABELLED, lm, provenance("label", {}, "bench", "m")))
    t_kernel, res = best_of(lambda: tessellate(lm, size, stage_defaults("tessellate")))
    sm = res.mesh
    out = os.path.join(folder, "tessellate.h5")

    def stage():
        sf = read_stage_file(label_path)
        r = tessellate(sf.mesh, size, stage_defaults("tessellate"))
        write_stage_file(out, StageFile(KIND_STITCH, r.mesh, provenance("tessellate", {}, "b", "m"),
                                        r.input_mesh))

    t_stage, _ = best_of(stage)
    floor, _ = best_of(lambda: build_edges(sm.face_offsets, sm.face_vertices, sm.n_vertices))
    return {"name": name, "input": lm.n_faces, "faces": sm.n_faces, "vertices": sm.n_vertices,
            "kernel": t_kernel, "stage": t_stage, "floor": floor, "target": target}


def bench_pattern() -> list[tuple[str, int, int, float]]:
    """The pattern stage's kernel on the sweater body: a type-only and a topology pattern."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary

    gen, kw, seeds, size, _ = GARMENTS["sweater body"]
    v, o, c = generators.GENERATORS[gen](**kw)
    lm = label_mesh(v, o, c, dict(stage_defaults("label"), seeds=seeds)).mesh
    res = tessellate(lm, size, stage_defaults("tessellate"))
    cat = load_catalog()
    lib = PatternLibrary(cat)
    out = []
    for name in ("rib-2x2", "flame-ribbing", "braid-cable"):
        edits = [{"op": "pattern", "pattern": name, "tiling": "partial"}]
        t, r = best_of(lambda: run_edits(res.mesh, res.input_mesh, edits, cat, lib), 2)
        out.append((name, res.mesh.n_faces, r.mesh.n_faces, t))
    return out


def main() -> int:
    sizes = [(32, 32), (100, 100), (200, 250), (300, 330)]
    print("label stage on open tubes (seconds, best of 3; floor = edge topology build)")
    head = f"{'faces':>8} {'rows':>5} {'floor':>7} {'prepare':>8} {'label':>7} {'(p+l)/floor':>11} " \
           f"{'write h5':>8} {'read h5':>8} {'vtk':>7} {'h5 MB':>6}"
    print(head)
    with tempfile.TemporaryDirectory() as folder:
        for seg, rings in sizes:
            r = bench_label(seg, rings, folder)
            ratio = (r["prepare"] + r["label"]) / r["floor"]
            print(f"{r['faces']:>8} {r['rows']:>5} {r['floor']:>7.3f} {r['prepare']:>8.3f} "
                  f"{r['label']:>7.3f} {ratio:>11.1f} {r['write_h5']:>8.3f} {r['read_h5']:>8.3f} "
                  f"{r['vtk']:>7.3f} {r['h5_MB']:>6.2f}")
            sys.stdout.flush()
    print()
    print("tessellate stage on garment-sized inputs (seconds, best of 3; stage = read label.h5 + "
          "kernel + validate + write; floor = edge topology build of the stitch mesh)")
    print(f"{'mesh':<28} {'input':>6} {'faces':>8} {'vertices':>8} {'kernel':>7} {'stage':>7} "
          f"{'floor':>6} {'kern/floor':>10}  target")
    with tempfile.TemporaryDirectory() as folder:
        for name in GARMENTS:
            r = bench_tessellate(name, folder)
            verdict = ""
            if r["target"] is not None:
                ok = r["stage"] < r["target"]
                verdict = f"stage < {r['target']:.0f} s: {'yes' if ok else 'NO'}"
            print(f"{r['name']:<28} {r['input']:>6} {r['faces']:>8} {r['vertices']:>8} "
                  f"{r['kernel']:>7.3f} {r['stage']:>7.3f} {r['floor']:>6.3f} "
                  f"{r['kernel'] / r['floor']:>10.1f}  {verdict}")
            sys.stdout.flush()
    print()
    print("pattern stage kernel on the sweater body (seconds, best of 2; includes the rebuild and "
          "every invariant check)")
    print(f"{'pattern':<16} {'faces in':>8} {'faces out':>9} {'seconds':>8}")
    for name, f_in, f_out, t in bench_pattern():
        print(f"{name:<16} {f_in:>8} {f_out:>9} {t:>8.2f}")
    print()
    sys.stdout.flush()
    import relax_bench

    relax_bench.report(os.path.join("build", "bench"))
    print()
    sys.stdout.flush()
    import yarn_bench

    yarn_bench.report()
    print()
    sys.stdout.flush()
    import yarn_relax_bench

    yarn_relax_bench.report(os.path.join("build", "bench"))
    print()
    sys.stdout.flush()
    import pullthrough_bench

    pullthrough_bench.report()
    print()
    sys.stdout.flush()
    import remesh_bench

    remesh_bench.report()
    print()
    sys.stdout.flush()
    import threads_bench

    threads_bench.report()
    print()
    sys.stdout.flush()
    import realism_bench

    realism_bench.report(os.path.join("build", "bench"))
    print()
    sys.stdout.flush()
    import garment_fit_bench

    garment_fit_bench.report(os.path.join("build", "bench"))
    print()
    sys.stdout.flush()
    import garment_suite_bench

    garment_suite_bench.report(os.path.join("build", "bench"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
