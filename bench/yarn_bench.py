"""yarn-gen benchmark: a sweater-sized stitch mesh (the paper's sweater: 21,568 faces, 407,746
control points) made into yarn, against the time to write the same arrays to HDF5 measured in
the same run. Target: the kernel under 2 s on one of these 2-core machines."""

from __future__ import annotations

import os
import tempfile

import sys

import h5py
import numpy as np

from stitchmesh.catalog import load_catalog
from stitchmesh.formats.hdf5 import KIND_YARN, StageFile, provenance, write_stage_file
from stitchmesh.numerics import generators
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.tessellate.kernel import tessellate
from stitchmesh.stages.yarn_gen.kernel import auto_radius
from stitchmesh.stages.yarn_gen.kernel import face_models, generate

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timing import best_of  # noqa: E402

TARGET_S = 2.0


def sweater(pattern: str):
    """The sweater body (a tapered tube) tessellated and patterned."""
    v, o, c = generators.tapered_tube(0.2, 0.18, 0.6, 40, 14)
    lm = label_mesh(v, o, c, stage_defaults("label")).mesh
    res = tessellate(lm, (0.0052, 0.0045), stage_defaults("tessellate"))
    cat = load_catalog()
    edits = [{"op": "pattern", "pattern": pattern, "tiling": "partial"}]
    out = run_edits(res.mesh, res.input_mesh, edits, cat, PatternLibrary(cat))
    return out.mesh, out.input_mesh, cat


def raw_write(path: str, y) -> None:
    """The yarn arrays alone, gzip + shuffle as the schema writes them (the I/O floor)."""
    with h5py.File(path, "w", libver=("earliest", "v110")) as fh:
        for name in ("point_position", "point_radius", "point_face", "point_weight_offsets",
                     "point_weights", "point_offset", "point_loop", "point_role", "yarn_offsets"):
            arr = np.ascontiguousarray(getattr(y, name))
            fh.create_dataset(name, data=arr, compression="gzip", compression_opts=4, shuffle=True)


def report() -> None:
    print("yarn-gen on a sweater-sized stitch mesh (seconds, best of 3; kernel = stitch models "
          "+ embedding + chaining; write = the same yarn arrays to HDF5, gzip 4 + shuffle)")
    print(f"{'pattern':<16} {'faces':>7} {'points':>8} {'yarns':>6} {'models':>7} {'kernel':>7} "
          f"{'write':>7} {'kernel/write':>12} {'file':>7}  target")
    generate(*_tiny())                                   # compile the numba kernels first
    with tempfile.TemporaryDirectory() as folder:
        for pattern in ("stockinette", "rib-2x2", "flame-ribbing", "braid-cable"):
            mesh, input_mesh, cat = sweater(pattern)
            radius = auto_radius(mesh)

            def run():
                models, face_model = face_models(mesh, cat)
                return generate(mesh, models, face_model, radius), len(models)

            t_kernel, (y, n_models) = best_of(run)
            path = os.path.join(folder, "yarn.h5")
            t_write, _ = best_of(lambda: raw_write(path, y))
            sf = StageFile(KIND_YARN, mesh, dict(provenance("yarn-gen", {}, "bench", "m"),
                                                 yarn_embedding_exact=np.int32(1)),
                           input_mesh, y)
            t_file, _ = best_of(lambda: write_stage_file(os.path.join(folder, "file.h5"), sf), 1)
            ok = "yes" if t_kernel < TARGET_S else "NO"
            print(f"{pattern:<16} {mesh.n_faces:>7} {y.n_points:>8} {y.n_yarns:>6} "
                  f"{n_models:>7} {t_kernel:>7.3f} {t_write:>7.3f} {t_kernel / t_write:>12.2f} "
                  f"{t_file:>7.2f}  < {TARGET_S:.0f} s: {ok}")
    print("(file = the whole yarn-model file written by the stage, validation included)")


def _tiny():
    from stitchmesh.stages.yarn_gen.atlas import single_face_mesh

    mesh = single_face_mesh("k", 1, 1)
    models, face_model = face_models(mesh, load_catalog())
    return mesh, models, face_model, 1.0


if __name__ == "__main__":
    report()
