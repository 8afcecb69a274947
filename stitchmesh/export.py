"""stitchmesh-export: write the VTK views of any stage file for ParaView.

For FILE.h5 it writes FILE.vtu (faces as polygon cells: face_id, row, bottom_count, top_count,
wale_direction, input_face, and stitch_type with the field array stitch_type_names on stitch
meshes) and FILE-edges.vtu (edges as line cells: edge_id, label 1 wale / 2 course, border,
mismatch, seam, cable). Stitch-mesh files also get FILE-input.vtu (the labelled input mesh), yarn-model files FILE.vtp
(the yarns as poly-lines with radius, yarn, stitch face, stitch type and loop ids).
"""

from __future__ import annotations

import os
import sys

from stitchmesh import cli
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.vtk import edges_grid, faces_grid, write_vtu

PROG = "stitchmesh-export"


def export_file(path: str, prefix: str | None = None) -> list[str]:
    """Write the .vtu views of ``path``; returns the paths written."""
    sf = read_stage_file(path)
    stem = prefix or os.path.splitext(path)[0]
    written = []
    for out, grid in ((f"{stem}.vtu", faces_grid(sf.mesh)), (f"{stem}-edges.vtu", edges_grid(sf.mesh))):
        write_vtu(out, grid)
        written.append(out)
    if sf.input_mesh is not None:
        out = f"{stem}-input.vtu"
        write_vtu(out, faces_grid(sf.input_mesh))
        written.append(out)
    if sf.yarns is not None:
        from stitchmesh.formats.vtk import write_vtp, yarns_polydata

        out = f"{stem}.vtp"
        samples = int(sf.stage_parameters.get("samples", 4))
        write_vtp(out, yarns_polydata(sf.yarns, max(1, min(samples, 64)),
                                      sf.mesh.face_stitch_type, sf.mesh.stitch_type_names))
        written.append(out)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = cli.make_parser(PROG, __doc__)
    parser.add_argument("files", nargs="+", help="stage files (.h5)")
    parser.add_argument("-o", "--prefix", help="output path prefix (one input file only)")
    args = parser.parse_args(argv)
    log = cli.setup_logging(PROG, args.quiet, args.verbose)

    def body() -> int:
        if args.prefix and len(args.files) > 1:
            parser.error("--prefix takes one input file")
        for f in args.files:
            for out in export_file(f, args.prefix):
                log.info("wrote %s", out)
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
