"""make bench: timings of the stages that exist, on built-in meshes of growing size.

Prints, per mesh size, the seconds of each part of the label stage and of file output, and the
ratio of the whole label kernel to a floor measured in the same run: building the edge topology
once (one sort of all half-edges), which any labeller has to do.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np

from stitchmesh.config import LABEL_DEFAULTS
from stitchmesh.formats import StageFile, read_stage_file, write_stage_file
from stitchmesh.formats.hdf5 import KIND_LABELLED, provenance
from stitchmesh.formats.vtk import edges_grid, faces_grid, write_vtu
from stitchmesh.numerics import generators
from stitchmesh.numerics.topology import build_edges
from stitchmesh.stages.label.kernel import label_prepared, prepare


def best_of(fn, repeats: int = 3):
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def bench_label(segments: int, rings: int, folder: str) -> dict:
    v, o, c = generators.tube(0.5, 2.0, segments=segments, rings=rings)
    floor, _ = best_of(lambda: build_edges(o, c, len(v)))
    t_prep, p = best_of(lambda: prepare(v, o, c, pair=True))
    t_label, res = best_of(lambda: label_prepared(p, dict(LABEL_DEFAULTS)))
    path = os.path.join(folder, "label.h5")
    sf = StageFile(KIND_LABELLED, res.mesh, provenance("label", {}, "bench", "m"))
    t_write, _ = best_of(lambda: write_stage_file(path, sf), 2)
    t_read, _ = best_of(lambda: read_stage_file(path), 2)
    t_vtk, _ = best_of(lambda: (write_vtu(os.path.join(folder, "f.vtu"), faces_grid(res.mesh)),
                                write_vtu(os.path.join(folder, "e.vtu"), edges_grid(res.mesh))), 2)
    return {"faces": len(o) - 1, "rows": rings, "floor": floor, "prepare": t_prep, "label": t_label,
            "write_h5": t_write, "read_h5": t_read, "vtk": t_vtk,
            "h5_MB": os.path.getsize(path) / 1e6}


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
    return 0


if __name__ == "__main__":
    sys.exit(main())
