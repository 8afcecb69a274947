"""stitchmesh-remesh: remesh any manifold polygon mesh into knitting rows (in place of label).

Reads a scene's input mesh (any polygon mesh meshio reads, or a built-in generator), its
stitch size and the [remesh] parameters from pipeline.toml, and writes a labelled-mesh HDF5
file (formats/SCHEMA.md) that tessellate takes as it is: a coarse quad-dominant mesh whose
course edges follow the level sets of a time function (geodesic distance from the seeds) and
whose wale edges run across them. Where no rows can be made it exits 2, names the place and
writes <output>-error.vtu marking the input faces (cell array "offending"); no .h5 is left.
After the rows are made it measures how far the knitted surface strays from the input
(stages/remesh/shape_check.py: two-sided Hausdorff distance); past 1 % of the input's
bounding-box diagonal it logs a WARNING naming the place, the feature there that is small
against the faces and a stitch size that would do, and records it in the file (root attribute
remesh_shape_warning; the figures always in remesh_shape, JSON); it still exits 0.

examples:
  stitchmesh-remesh --config pipeline.toml --scene branching --output build/branching/remesh.h5
  stitchmesh-remesh pants.obj -o pants-remesh.h5 --stitch-size 0.006 0.005 --vtk
"""

from __future__ import annotations

import json
import sys

from stitchmesh import cli
from stitchmesh.errors import ConfigError
from stitchmesh.formats.atomic import remove_files, removed_on_failure
from stitchmesh.formats.hdf5 import KIND_LABELLED, StageFile, provenance, write_stage_file
from stitchmesh.formats.schema import UNITS
from stitchmesh.sources import load_source
from stitchmesh.stages.remesh.kernel import RemeshError, prepare, remesh
from stitchmesh.stages.remesh.shape_check import check_shape

PROG = "stitchmesh-remesh"


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, "remesh")
    if run.scene is not None:
        units, size = run.scene.units, run.scene.stitch_size
    else:
        if args.units not in UNITS:
            raise ConfigError(f"unknown units {args.units!r}", element="--units",
                              fix=f"use one of {', '.join(UNITS)}")
        if not args.stitch_size:
            raise ConfigError("--stitch-size is required when no --config is given",
                              element="command line", fix="add --stitch-size WIDTH HEIGHT")
        units, size = args.units, tuple(args.stitch_size)
    if args.stitch_size:
        size = tuple(args.stitch_size)
    if not all(s > 0 for s in size):
        raise ConfigError(f"the stitch size {size} must be positive", element="--stitch-size",
                          fix="give a course width and a wale height, e.g. 0.006 0.005")
    with removed_on_failure(run.output):      # a failed run leaves no output behind
        return _remesh(args, log, run, units, size)


def _remesh(args, log, run, units, size) -> int:
    error_vtu = cli.sibling(run.output, "-error.vtu")
    mesh, digest = load_source(run.source, named_on_command_line=args.input is not None)
    log.info("input %s: %d vertices, %d faces", mesh.source, len(mesh.vertices),
             len(mesh.offsets) - 1)
    try:
        result = remesh(mesh.vertices, mesh.offsets, mesh.corners, run.params, size,
                        path=mesh.source, config_path=run.config, keys=run.keys)
    except RemeshError as err:
        if err.faces:
            from stitchmesh.formats.vtk import marked_faces_grid

            err.fix = (err.fix or "") + "; " + cli.mark_faces(error_vtu, marked_faces_grid(
                mesh.vertices, mesh.offsets, mesh.corners, err.faces))
        if err.path is None:
            err.path = mesh.source
        raise
    for note in result.notes:
        log.info(note)
    attrs = provenance("remesh", run.params, mesh.source, units, run.scene_name, digest)
    attrs.update(_shape_attrs(mesh, result.mesh, size, run.params, units, log))
    write_stage_file(run.output, StageFile(KIND_LABELLED, result.mesh, attrs))
    remove_files(error_vtu)
    log.info("wrote %s", run.output)
    if args.vtk:
        cli.write_views(run.output, log)
    return 0


def _shape_attrs(mesh, labelled, size, params, units, log) -> dict:
    """The shape check's root attributes (remesh_shape: its figures as JSON;
    remesh_shape_warning: the warning, only past the tolerance), the warning logged."""
    T, parent, _ = prepare(mesh.vertices, mesh.offsets, mesh.corners, mesh.source)
    check = check_shape(mesh.vertices, T, parent, labelled.vertices, labelled.face_offsets,
                        labelled.face_vertices, size, tuple(params["face_stitches"]))
    attrs = {"remesh_shape": json.dumps(check.record(), sort_keys=True)}
    if check.over:
        attrs["remesh_shape_warning"] = "WARNING: " + check.message(units)
        log.warning(attrs["remesh_shape_warning"])
    else:
        log.info("shape: the stitches lie within %.2f %% of the bounding-box diagonal of the "
                 "input", 100 * check.ratio)
    return attrs


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("remesh", __doc__, "input mesh file (default: the scene's input)")
    parser.add_argument("--units", default="m", help="units of a mesh given without --config")
    parser.add_argument("--stitch-size", type=float, nargs=2, metavar=("WIDTH", "HEIGHT"),
                        help="course width and wale height (default: the scene's stitch_size)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
