"""stitchmesh-knitout: machine knitting instructions (knitout 2) for a stitch mesh.

Reads a stitch-mesh file (pattern or mesh-relax; a yarn-model file's stitch mesh too) of a flat
piece or a tube and the [knitout] parameters; schedules every row as carriage passes (knit and
purl by bed, with transfers; cast-on by alternating tucks; a chain bind-off; the carrier in and
out with the yarn-inserting hook) and, with verify = true, runs the program on
knitout-interpreter's virtual machine with full validation, refusing it unless it runs without
a violation and its knit graph is ours. Writes the input's stitch mesh with a /knitout group
(every loop's face, course edge, row, bed, needle and carriage pass) and <output stem>.k, the
program. A face type or a row with no machine plan is refused naming it, the faces marked in
<output>-error.vtu.

examples:
  stitchmesh-knitout build/hat/pattern.h5 -o build/hat/knitout.h5
  stitchmesh-knitout sheet.h5 -o sheet-knit.h5 --set width=200 --set rack_limit=1
"""

from __future__ import annotations

import importlib.util
import time

import numpy as np

from stitchmesh import cli, interrupt
from stitchmesh.errors import CheckFailed, ConfigError
from stitchmesh.formats.atomic import remove_files, removed_on_failure, write_text
from stitchmesh.formats.hdf5 import (KIND_STITCH, KIND_YARN, StageFile, file_sha256, provenance,
                                     read_stage_file)
from stitchmesh.stages.knitout.spec import STAGE

PROG = "stitchmesh-knitout"
GROUP = "knitout"
LOOP_DATASETS = {"loop_face": np.int64, "loop_edge": np.int64, "loop_row": np.int32,
                 "loop_pull": np.int8, "loop_bed": np.int8, "loop_needle": np.int32,
                 "loop_pass": np.int32}


def knit_file(source: str, params: dict, scene: str = ""):
    """(the output's stage file, the kernel's result, the verification or None) for a
    stitch-mesh file; ``params``: every [knitout] parameter. A program the virtual machine
    rejects is refused (CheckFailed, exit 1)."""
    from stitchmesh.stages.knitout.kernel import KnitoutError, knitout, machine_from_params
    from stitchmesh.stages.knitout.verify import verify

    p = STAGE.params(params)
    sf = read_stage_file(source, expect=(KIND_STITCH, KIND_YARN))
    machine = machine_from_params(params)
    try:
        res = knitout(sf.mesh, machine)
    except KnitoutError as err:
        err.path = err.path or source
        raise
    check = None
    if p.verify:
        interrupt.check()
        if importlib.util.find_spec("knitout_interpreter") is None:
            raise ConfigError("verify = true runs the program on knitout-interpreter's virtual "
                              "machine, which is not installed", element="key knitout.verify",
                              fix="pip install -e '.[knitout]' (or set verify = false)")
        check = verify(res.model, res.program, machine)
        if not check.ok:
            raise CheckFailed("the virtual machine does not knit the program as planned: "
                              + "; ".join((check.violations + check.differences)[:3]),
                              path=source, element="knitout program",
                              fix="report it as a bug, with the input file")
    recorded = dict(params, **res.figures(), violations=len(check.violations) if check else -1)
    attrs = provenance(STAGE.name, recorded, source, sf.attrs.get("units", "unitless"), scene,
                       file_sha256(source), vertices_exact=bool(sf.attrs.get("vertex_parent_exact",
                                                                              1)))
    return StageFile(KIND_STITCH, sf.mesh, attrs, sf.input_mesh), res, check


def _loop_arrays(res) -> dict[str, np.ndarray]:
    """The /knitout datasets: L loops."""
    m, p = res.model, res.program
    values = {"loop_face": m.loop_face, "loop_edge": m.loop_edge, "loop_row": m.loop_row,
              "loop_pull": m.loop_pull, "loop_bed": p.loop_bed, "loop_needle": p.loop_needle,
              "loop_pass": p.loop_pass}
    return {k: np.ascontiguousarray(v, dtype=LOOP_DATASETS[k]) for k, v in values.items()}


def write_outputs(output: str, sf: StageFile, res, program_name: str) -> None:
    """The program (``program_name``), then the stage file with its /knitout group, each
    written atomically (built in memory)."""
    import h5py

    from stitchmesh.formats import hdf5
    from stitchmesh.formats.schema import SCHEMA_NAME, SCHEMA_VERSION

    hdf5.validate_stage_file(sf, output)
    write_text(program_name, res.text)
    attrs = dict(sf.attrs, schema=SCHEMA_NAME, schema_version=SCHEMA_VERSION, kind=sf.kind)

    def fill(fh) -> None:
        hdf5._fill_stage_file(fh, sf, attrs)
        g = fh.create_group(GROUP)
        g.attrs["program"] = program_name
        g.attrs["bed_names"] = np.array(["front", "back"], dtype=h5py.string_dtype("utf-8"))
        for key, value in res.figures().items():
            g.attrs[key] = np.int32(value)
        for name, arr in _loop_arrays(res).items():
            big = arr.size >= 4096
            g.create_dataset(name, data=arr, compression="gzip" if big else None,
                             compression_opts=4 if big else None, shuffle=big)

    hdf5.write_hdf5(output, fill)


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, STAGE.name)
    output = run.output
    program, error_vtu = cli.sibling(output, ".k"), cli.sibling(output, "-error.vtu")
    remove_files(program, error_vtu)
    t0 = time.perf_counter()
    with removed_on_failure(output, program):
        sf, res, check = _knit(run, error_vtu)
        f = res.figures()
        log.info("%d loops in %d rows (%s), %d passes, %d transfers, %d racks (largest %d)",
                 f["loops"], f["rows"], "tube" if f["tube"] else "flat", f["passes"],
                 f["transfers"], f["racks"], f["max_rack"])
        if check is not None:
            log.info("virtual machine: no violations, %d loops, %d carriage passes, the knit "
                     "graph equals ours", check.loops, check.passes)
        interrupt.check()
        write_outputs(output, sf, res, program)
    log.info("wrote %s and %s in %.2f s", output, program, time.perf_counter() - t0)
    if args.vtk:
        cli.write_views(output, log)
    return 0


def _knit(run, error_vtu: str):
    """knit_file, marking the faces of a refusal in ``error_vtu``."""
    from stitchmesh.stages.knitout.kernel import KnitoutError

    try:
        return knit_file(run.source, run.params, run.scene_name)
    except KnitoutError as err:
        if err.faces:
            from stitchmesh.formats.vtk import marked_faces_grid

            m = read_stage_file(run.source, expect=(KIND_STITCH, KIND_YARN)).mesh
            err.fix = (err.fix or "") + "; " + cli.mark_faces(error_vtu, marked_faces_grid(
                m.vertices, m.face_offsets, m.face_vertices, err.faces))
        raise


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser(STAGE.name, __doc__, "stitch-mesh file (default: the scene's "
                              "latest stitch-mesh or yarn-model output before knitout)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))
