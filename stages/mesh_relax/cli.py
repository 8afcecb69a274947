"""stitchmesh-mesh-relax: relax a stitch mesh on the subdivision surface of its input mesh
(paper section 6.1).

Reads a stitch-mesh file (from tessellate or pattern) and the [mesh-relax] parameters, moves the
stitch vertices onto the Catmull-Clark surface of the input mesh and relaxes them there with the
stretch, shear and wale-strut springs of the paper by backward Euler steps (modified conjugate
gradients), until the largest change of an edge length in a step (stop_on = "shape", or the
largest vertex motion with "motion") is below `tolerance` stitch sizes or `max_steps` is
reached; it says which. Writes the relaxed stitch mesh (with per-face stretch and compression
ratios: face_stretch_area, _course, _wale) and, with history = true, <output>-history.nc: one
record per step (wall time, residual, energy, largest motion, CG iterations), netCDF with CF
conventions, written as <output>-history.partial.nc step by step and renamed at the end. `constrained = false` relaxes without the surface: the natural shape of a swatch.

examples:
  stitchmesh-mesh-relax build/tube/pattern.h5 --config pipeline.toml --scene tube -o relaxed.h5
  stitchmesh-mesh-relax stitches.h5 -o swatch.h5 --set constrained=false --set max_steps=500
"""

from __future__ import annotations

import os
import sys
import time

from stitchmesh import cli, interrupt
from stitchmesh.catalog import check_mesh_types, load_catalog
from stitchmesh.formats.atomic import DiskFullError, remove_files, removed_on_failure
from stitchmesh.formats.hdf5 import (KIND_STITCH, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)
from stitchmesh.errors import RelaxError
from stitchmesh.formats.history import HistoryWriter
from stitchmesh.numerics.threads import ThreadGovernor, use_free_cores
from stitchmesh.stages.mesh_relax.spec import STAGE

PROG = "stitchmesh-mesh-relax"


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, "mesh-relax")
    source, params, scene, output = run.source, run.params, run.scene_name, run.output
    history_path = cli.sibling(output, "-history.nc")
    # the outputs are one unit: no history of an earlier run stays beside this run's output
    remove_files(history_path)
    with removed_on_failure(output):      # a failed run leaves no output behind
        _relax(args, log, source, params, scene, output, history_path, run.base)
    return 0


def _listing(faces, limit: int = 12) -> str:
    shown = ", ".join(str(int(f)) for f in faces[:limit])
    return f"faces {shown}" + (f" and {len(faces) - limit} more" if len(faces) > limit else "")


def _open_history(path: str, source: str, units: str) -> HistoryWriter:
    return HistoryWriter(path, STAGE.history, {
        "title": "stitchmesh mesh-relax convergence history", "source": source, "units": units})


def _relax(args, log, source, params, scene, output, history_path, base) -> None:
    from stitchmesh.stages.mesh_relax.kernel import relax

    t0 = time.perf_counter()
    sf = read_stage_file(source, expect=(KIND_STITCH,))
    sm = sf.mesh
    # the catalog the input was patterned with: the built-in one, entry points, the environment
    # and the folders its pattern stage recorded (relative to pipeline.toml)
    folders = sf.stage_parameters.get("stitch_types", []) if sf.attrs.get("stage") == "pattern" else []
    check_mesh_types(sm, load_catalog([os.path.join(base, f) for f in folders
                                       if isinstance(f, str)]), source)
    units = sf.attrs.get("units", "unitless")
    log.info("input %s: %d stitch faces, %d vertices", source, sm.n_faces, sm.n_vertices)
    threads = use_free_cores()
    log.info("%d thread(s): the cores free of other work (%s overrides)", threads,
             "STITCHMESH_THREADS")
    history = _open_history(history_path, source, units) if params["history"] else None
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=int(params["max_steps"]), desc="mesh-relax", file=sys.stderr, leave=False)

    governor = ThreadGovernor(threads)

    def on_step(step, record, _positions):
        changed = governor.update()
        if changed:
            log.info("step %d: %d thread(s) now, the cores other work leaves free", step,
                     changed)
        interrupt.check()                     # a signal stops the run between steps
        if history is not None:
            history.append(record)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(motion=f"{record['max_motion']:.2e}", cg=record["cg_iterations"])

    try:
        result = relax(sm, sf.input_mesh, params, on_step=on_step, log=log.info)
    except BaseException as err:
        if isinstance(err, RelaxError) and not err.path:
            err.path = source                  # the message names the file it relaxed
        if history is not None:
            steps = len(history)
            if steps:
                history.close()
                log.warning("the history so far (%d steps) is in %s", steps, history.partial)
            else:
                history.discard()
        raise
    finally:
        if bar is not None:
            bar.close()
    h = result.history
    n = len(h["step"])
    log.info("%d steps in %.2f s (%.1f ms per step), residual %.3g -> %.3g, energy %.6g -> %.6g, "
             "CG iterations %.1f per step", n, h["wall_time"][-1], 1e3 * h["wall_time"][-1] / n,
             h["residual"][0], h["residual"][-1], h["energy"][0], h["energy"][-1],
             h["cg_iterations"].mean())
    (log.info if result.converged else log.warning)(result.stop_reason)
    n_inverted, n_degenerate = len(result.inverted), len(result.degenerate)
    (log.warning if n_inverted else log.info)(
        "faces: %d inverted (normal turned against its normal before relaxing), %d degenerate "
        "(under a tenth of the median area)%s", n_inverted, n_degenerate,
        f"; inverted: {_listing(result.inverted)}" if n_inverted else "")
    mesh = result.relaxed_mesh(sm)
    recorded = dict(params, rest_lengths_used=list(result.rest), converged=result.converged,
                    stop_reason=result.stop_reason, threads=threads, inverted_faces=n_inverted,
                    degenerate_faces=n_degenerate)
    attrs = provenance("mesh-relax", recorded, source, units, scene, file_sha256(source),
                       vertices_exact=False)        # on the subdivision surface, or free
    try:
        write_stage_file(output, StageFile(KIND_STITCH, mesh, attrs, sf.input_mesh))
    except BaseException as err:
        if history is not None and isinstance(err, DiskFullError):
            history.discard()              # a full disk keeps nothing of the run
        elif history is not None:
            history.close()                # kept to look at
        raise
    if history is not None:
        history.commit({"converged": bool(result.converged), "stop_reason": result.stop_reason,
                        "rest_length_course": result.rest[0],
                        "rest_length_wale": result.rest[1], "inverted_faces": n_inverted,
                        "degenerate_faces": n_degenerate})
        log.info("wrote %s", history_path)
    log.info("wrote %s in %.2f s", output, time.perf_counter() - t0)
    if args.vtk:
        cli.write_views(output, log)


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("mesh-relax", __doc__,
                              "stitch-mesh file (default: the scene's pattern or tessellate output)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
