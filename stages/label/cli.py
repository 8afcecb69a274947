"""stitchmesh-label: label an input polygon mesh into knitting rows (paper section 5.1).

Reads a scene's input mesh (any polygon mesh meshio reads, or a built-in generator) and the
[label] parameters from pipeline.toml, and writes a labelled-mesh HDF5 file (formats/SCHEMA.md).
Where the mesh cannot be separated into rows it exits 2, names the faces and the reason, and
writes <output>-error.vtu marking them (cell array "offending") for ParaView; no .h5 is left.

examples:
  stitchmesh-label --config pipeline.toml --scene tube --output build/tube/label.h5
  stitchmesh-label garment.obj -o garment-label.h5 --set 'seeds=[{point=[0,0,0]}]' --vtk
"""

from __future__ import annotations

import os
import sys

import numpy as np

from stitchmesh import cli
from stitchmesh.formats.schema import UNITS
from stitchmesh.errors import ConfigError, LabelError
from stitchmesh.formats.atomic import remove_files, removed_on_failure
from stitchmesh.formats.hdf5 import KIND_LABELLED, StageFile, provenance, write_stage_file
from stitchmesh.sources import load_source
from stitchmesh.stages.label.kernel import label_mesh

PROG = "stitchmesh-label"


def _resolve(args):
    """(input spec, params, units, scene name, output path, config path, base folder, keys)."""
    run = cli.resolve_stage(args, "label")
    if run.scene is not None:
        units = run.scene.units
    else:
        if args.units not in UNITS:
            raise ConfigError(f"unknown units {args.units!r}", element="--units",
                              fix=f"use one of {', '.join(UNITS)}")
        units = args.units
    return (run.source, run.params, units, run.scene_name, run.output, run.config, run.base,
            run.keys)


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    spec, params, units, scene, output, config, base, keys = _resolve(args)
    with removed_on_failure(output):      # a failed run leaves no output, not even an older one
        return _label(args, log, spec, params, units, scene, output, config, base, keys)


def _label(args, log, spec, params, units, scene, output, config, base, keys) -> int:
    error_vtu = cli.sibling(output, "-error.vtu")
    mesh, digest = load_source(spec, named_on_command_line=args.input is not None)
    log.info("input %s: %d vertices, %d faces", mesh.source, len(mesh.vertices), len(mesh.offsets) - 1)
    labels_path = (os.path.normpath(os.path.join(base, params["labels_file"]))
                   if params["labels_file"] else None)
    try:
        result = label_mesh(mesh.vertices, mesh.offsets, mesh.corners, params,
                            labels_path=labels_path, path=mesh.source, config_path=config,
                            keys=keys)
    except LabelError as err:
        prepared = getattr(err, "prepared", None)
        if prepared is not None and err.faces:
            from stitchmesh.formats.vtk import marked_faces_grid

            reason = getattr(err, "reason", None)
            if reason is not None and np.ndim(reason) == 0:
                codes = np.zeros(len(prepared.offsets) - 1, dtype=np.int32)
                codes[err.faces] = reason
                reason = codes
            err.fix = (err.fix or "") + "; " + cli.mark_faces(error_vtu, marked_faces_grid(
                prepared.vertices, prepared.offsets, prepared.corners, err.faces, reason))
        raise
    for note in result.notes:
        (log.warning if note.startswith("WARNING") else log.info)(note)
    attrs = provenance("label", params, mesh.source, units, scene, digest)
    write_stage_file(output, StageFile(KIND_LABELLED, result.mesh, attrs))
    remove_files(error_vtu)
    log.info("wrote %s", output)
    if args.vtk:
        cli.write_views(output, log)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("label", __doc__, "input mesh file (default: the scene's input)")
    parser.add_argument("--units", default="m", help="units of a mesh given without --config")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
