"""The toy stage's command: stitch mesh in, scaled stitch mesh out."""

import dataclasses
import sys

from stitchmesh import cli
from stitchmesh.formats.hdf5 import (KIND_STITCH, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)


def main(argv=None) -> int:
    parser = cli.stage_parser("toy", __doc__, "stitch-mesh file")
    args = parser.parse_args(argv)

    def body() -> int:
        run = cli.resolve_stage(args, "toy")
        sf = read_stage_file(run.source, expect=(KIND_STITCH,))
        centre = sf.mesh.vertices.mean(axis=0)
        mesh = dataclasses.replace(sf.mesh, vertices=centre + run.params["scale"]
                                   * (sf.mesh.vertices - centre))
        attrs = provenance("toy", run.params, run.source, sf.attrs["units"], run.scene_name,
                           file_sha256(run.source), vertices_exact=False)   # it moved them
        write_stage_file(run.output, StageFile(KIND_STITCH, mesh, attrs, sf.input_mesh))
        return 0

    return cli.run("toy", body)


if __name__ == "__main__":
    sys.exit(main())
