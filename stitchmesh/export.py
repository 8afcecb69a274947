"""stitchmesh-export: write the VTK views of any stage file for ParaView.

For FILE.h5 it writes FILE.vtu (faces as polygon cells: face_id, row, bottom_count, top_count,
wale_direction, input_face, and stitch_type with the field array stitch_type_names on stitch
meshes) and FILE-edges.vtu (edges as line cells: edge_id, label 1 wale / 2 course, border,
mismatch, seam, cable). Stitch-mesh files also get FILE-input.vtu (the labelled input mesh), yarn-model files FILE.vtp
(the yarns as poly-lines with radius, yarn, stitch face, stitch type and loop ids).
"""

from __future__ import annotations

import contextlib
import os
import sys

from stitchmesh import cli
from stitchmesh.catalog import read_checked
from stitchmesh.formats.atomic import write_bytes
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.vtk import edges_grid, faces_grid

PROG = "stitchmesh-export"


def views(sf, stem: str) -> list[tuple[str, bytes]]:
    """(path, bytes) of every view of a read stage file, all made in memory, so that nothing
    is written before every view could be made."""
    import vtk

    from stitchmesh.formats.vtk import xml_bytes

    grids = [(f"{stem}.vtu", faces_grid(sf.mesh)), (f"{stem}-edges.vtu", edges_grid(sf.mesh))]
    if sf.input_mesh is not None:
        grids.append((f"{stem}-input.vtu", faces_grid(sf.input_mesh)))
    out = [(p, xml_bytes(vtk.vtkXMLUnstructuredGridWriter(), g, p)) for p, g in grids]
    if sf.yarns is not None:
        from stitchmesh.formats.vtk import yarns_polydata

        samples = int(sf.stage_parameters.get("samples", 4))    # checked by the reader: 1..64
        poly = yarns_polydata(sf.yarns, samples, sf.mesh.face_stitch_type,
                              sf.mesh.stitch_type_names)
        out.append((f"{stem}.vtp", xml_bytes(vtk.vtkXMLPolyDataWriter(), poly, f"{stem}.vtp")))
    return out


def export_file(path: str, prefix: str | None = None, check_types: bool = True) -> list[str]:
    """Write the .vtu (and .vtp) views of ``path``; returns the paths written. The file is
    validated (with its stitch types against the catalog, unless ``check_types`` is False: a
    stage writing the views of the file it has just checked) and every view made before the
    first is written; the views are one unit: when one cannot be written (a full disk), none
    is left, not even one of an earlier run."""
    sf = read_checked(path) if check_types else read_stage_file(path)
    made = views(sf, prefix or os.path.splitext(path)[0])
    try:
        for out, data in made:
            write_bytes(out, data)
    except BaseException:
        for out, _ in made:
            with contextlib.suppress(FileNotFoundError):
                os.remove(out)
        raise
    return [out for out, _ in made]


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
