"""stitchmesh-tessellate: turn a labelled mesh into a stitch mesh (paper sections 4.1 and 5.2).

Reads a labelled-mesh file (from stitchmesh-label) and the [tessellate] parameters and the
scene's stitch_size (course width, wale height, in scene units) from pipeline.toml, and writes
a stitch-mesh file (formats/SCHEMA.md): every input edge cut into its tessellation value n of
stitch edges, interior vertices placed with mean value coordinates, increases and decreases
next to the wale edges (or along wale edges marked as seams), stitch types knit, cast-on and
bind-off. Where the stitch size cannot be met it exits 2 and names the faces, writing
<output>-error.vtu with them marked (cell array "offending"); no .h5 is left.

examples:
  stitchmesh-tessellate --config pipeline.toml --scene tube --output build/tube/tessellate.h5
  stitchmesh-tessellate label.h5 -o stitches.h5 --stitch-size 0.005 0.004 --vtk
  stitchmesh-tessellate --scene taper --set 'seams=[{edge=12}]' --set max_faces=100000
"""

from __future__ import annotations

import os
import sys
import time

import h5py

from stitchmesh import cli
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError, SchemaError, TessellateError
from stitchmesh.formats.atomic import remove_files, removed_on_failure
from stitchmesh.formats.hdf5 import (KIND_LABELLED, KIND_STITCH, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)
from stitchmesh.stages.tessellate.kernel import tessellate

PROG = "stitchmesh-tessellate"


def _resolve(args) -> tuple[cli.StageRun, tuple[float, float]]:
    run = cli.resolve_stage(args, "tessellate")
    if args.stitch_size:
        return run, tuple(args.stitch_size)
    if run.scene is None:
        raise ConfigError("--stitch-size is required when no --config is given",
                          element="command line", fix="add --stitch-size WIDTH HEIGHT")
    return run, run.scene.stitch_size


def _read_labelled(source: str) -> StageFile:
    if os.path.isfile(source) and not h5py.is_hdf5(source):
        raise SchemaError("this is not an HDF5 stage file, so it carries no knitting labels",
                          path=source, fix="label the mesh first: stitchmesh-label "
                                           f"{source} -o label.h5, then tessellate label.h5")
    return read_stage_file(source, expect=(KIND_LABELLED,))


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run, size = _resolve(args)
    source, params, scene, output, config = (run.source, run.params, run.scene_name, run.output,
                                             run.config)
    error_vtu = cli.sibling(output, "-error.vtu")
    with removed_on_failure(output):      # a failed run leaves no output, not even an older one
        _tessellate(args, log, source, params, size, scene, output, config, error_vtu, run.keys)
    return 0


def _tessellate(args, log, source, params, size, scene, output, config, error_vtu, keys) -> None:
    t0 = time.perf_counter()
    sf = _read_labelled(source)
    lm = sf.mesh
    log.info("input %s: %d faces in %d rows, %d edges", source, lm.n_faces, lm.n_rows(), lm.n_edges)
    try:
        result = tessellate(lm, size, params, path=source, config_path=config, keys=keys)
    except TessellateError as err:
        if err.faces:
            from stitchmesh.formats.vtk import marked_faces_grid

            err.fix = (err.fix or "") + "; " + cli.mark_faces(error_vtu, marked_faces_grid(
                lm.vertices, lm.face_offsets, lm.face_vertices, err.faces),
                "the input faces are marked in")
        raise
    for note in result.notes:
        (log.warning if note.startswith("WARNING") else log.info)(note)
    result.mesh.stitch_type_colours = load_catalog().colours(result.mesh.stitch_type_names)
    recorded = dict(params, stitch_size=list(size))
    attrs = provenance("tessellate", recorded, source, sf.attrs.get("units", "unitless"), scene,
                       file_sha256(source))
    write_stage_file(output, StageFile(KIND_STITCH, result.mesh, attrs, result.input_mesh))
    remove_files(error_vtu)
    log.info("wrote %s in %.2f s", output, time.perf_counter() - t0)
    if args.vtk:
        cli.write_views(output, log)


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("tessellate", __doc__,
                              "labelled-mesh file (default: <build>/<scene>/label.h5)")
    parser.add_argument("--stitch-size", nargs=2, type=float, metavar=("WIDTH", "HEIGHT"),
                        help="course width and wale height in scene units (default: the "
                             "scene's stitch_size)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
