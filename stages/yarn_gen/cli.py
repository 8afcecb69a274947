"""stitchmesh-yarn-gen: yarn curves from a stitch mesh (paper 4, 4.3 to 4.5, 6.2).

Reads a stitch-mesh file (from pattern or mesh-relax) and the [yarn-gen] parameters. Every face
gets the yarn model of its stitch type (generated from the stitch-type catalog: shape, actions,
stacking order, twist; or the type's own yarn table), embedded with mean value coordinates over
its corners and an offset along the surface normal; cable edges become cable faces; the pieces
are chained into whole yarns (one per row, closed around tubes; on flat pieces the yarn turns
at the row ends or is tied). Writes a yarn-model file (schema 2.0, /yarns), and with --vtk the
views including <output>.vtp (poly-lines with radius: ParaView's Tube filter draws the yarn);
bcc = true and obj = true add <output>.bcc and <output>.obj.

examples:
  stitchmesh-yarn-gen build/tube/mesh-relax.h5 --config pipeline.toml --scene tube -o yarns.h5
  stitchmesh-yarn-gen stitches.h5 -o yarns.h5 --set radius=0.0004 --set bcc=true --vtk
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from stitchmesh import cli, interrupt
from stitchmesh.catalog import load_catalog
from stitchmesh.formats.atomic import remove_files, removed_on_failure
from stitchmesh.formats.hdf5 import (KIND_STITCH, KIND_YARN, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)
from stitchmesh.stages.yarn_gen.spec import STAGE

PROG = "stitchmesh-yarn-gen"


def _catalog_folders(sf: StageFile, params, base: str) -> list[str]:
    """Folders of stitch types: those the input's pattern stage recorded, then our own."""
    recorded = []
    if sf.attrs.get("stage") in ("pattern", "mesh-relax"):
        recorded = sf.stage_parameters.get("stitch_types", []) or []
    folders = [f for f in [*recorded, *params.stitch_types] if isinstance(f, str)]
    return [f if os.path.isabs(f) else os.path.join(base, f) for f in folders]


def generate_file(source: str, params: dict, base: str, log) -> tuple[StageFile, dict]:
    """(the yarn-model file's content, figures for the log) from a stitch-mesh file;
    ``params``: a mapping of every [yarn-gen] parameter (recorded in the file as given)."""
    from stitchmesh.catalog import check_mesh_types
    from stitchmesh.stages.yarn_gen.kernel import KIND_NAMES, auto_radius, face_models, generate

    p = STAGE.params(params)
    sf = read_stage_file(source, expect=(KIND_STITCH,))
    mesh = sf.mesh
    catalog = load_catalog(_catalog_folders(sf, p, base))
    check_mesh_types(mesh, catalog, source)
    models, face_model = face_models(mesh, catalog, source)
    radius = p.radius or auto_radius(mesh)
    if not np.isfinite(radius) or radius <= 0:
        from stitchmesh.errors import SchemaError

        raise SchemaError("the stitch mesh has no course edge of positive length to size the "
                          "yarn by", path=source, element="/mesh edges",
                          fix="set [yarn-gen] radius in scene units")
    interrupt.check()
    t0 = time.perf_counter()
    y = generate(mesh, models, face_model, radius)
    seconds = time.perf_counter() - t0
    yarns = y
    kinds = {KIND_NAMES[k]: int(np.count_nonzero(y.yarn_kind == k)) for k in np.unique(y.yarn_kind)}
    figures = {"faces": mesh.n_faces, "models": len(models), "yarns": y.n_yarns,
               "closed": int(np.count_nonzero(y.yarn_closed)), "control_points": y.n_points,
               "loops": int(y.point_loop.max()) + 1 if len(y.point_loop) else 0, "kinds": kinds,
               "radius": radius, "seconds": seconds}
    recorded = dict(params, radius_used=radius, yarns=y.n_yarns,
                    closed_yarns=figures["closed"], control_points=figures["control_points"])
    attrs = provenance("yarn-gen", recorded, source, sf.attrs.get("units", "unitless"),
                       sf.attrs.get("scene", ""), file_sha256(source),
                       vertices_exact=bool(sf.attrs.get("vertex_parent_exact", 1)))
    attrs["yarn_embedding_exact"] = np.int32(1)
    return StageFile(KIND_YARN, mesh, attrs, sf.input_mesh, yarns), figures


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, "yarn-gen")
    params, output = run.params, run.output
    sides = [cli.sibling(output, ".bcc"), cli.sibling(output, ".obj")]
    remove_files(*sides)      # the outputs are one unit: nothing of an earlier run stays
    t0 = time.perf_counter()
    sf, fig = generate_file(run.source, params, run.base, log)
    log.info("input %s: %d stitch faces, %d stitch models", run.source, fig["faces"], fig["models"])
    log.info("%d yarns (%d closed; %s), %d control points, %d yarn loops, radius %.4g %s, "
             "generated in %.3f s", fig["yarns"], fig["closed"],
             ", ".join(f"{v} {k}" for k, v in fig["kinds"].items()), fig["control_points"],
             fig["loops"], fig["radius"], sf.attrs["units"], fig["seconds"])
    interrupt.check()
    with removed_on_failure(output, *sides):
        write_stage_file(output, sf)
        if params["bcc"]:
            from stitchmesh.formats.bcc import curves_from_yarns, write_bcc

            write_bcc(sides[0], curves_from_yarns(sf.yarns, info=f"stitchmesh {sf.attrs['scene']}"))
            log.info("wrote %s", sides[0])
        if params["obj"]:
            from stitchmesh.formats.vtk import write_obj_lines

            write_obj_lines(sides[1], sf.yarns, int(params["samples"]))
            log.info("wrote %s", sides[1])
    log.info("wrote %s in %.2f s", output, time.perf_counter() - t0)
    if args.vtk:
        cli.write_views(output, log)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("yarn-gen", __doc__,
                              "stitch-mesh file (default: the scene's mesh-relax or pattern output)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
