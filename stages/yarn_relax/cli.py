"""stitchmesh-yarn-relax: relax the yarns of a yarn-model file (paper 6.3).

Reads a yarn-model file (from yarn-gen) and the [yarn-relax] parameters, and relaxes the yarns
in implicit, heavily damped steps: stiff length springs (rest length per yarn loop:
rest_scale times its generated length), isotropic bending with a straight rest shape and
yarn-yarn contact (Kaldor et al. 2008), no gravity, every border yarn loop holding the sum of
its points (Eq. 5), no point moving more than tau yarn radii in a step. It stops when no point
moves more than `tolerance` radii in a step, or at max_steps, and says which. Writes the relaxed
yarns (same schema; yarn_embedding_exact = 0) and, with history = true, <output>-history.nc.

Long runs: a checkpoint (<output>-checkpoint.h5) every checkpoint_every steps and
checkpoint_minutes minutes, and on SIGINT or SIGTERM, which then end the run (exit 130 or
143) saying how to resume. --resume continues from the checkpoint and refuses one written for
other settings or another input; --auto-resume (what make passes) continues from a matching
checkpoint and otherwise starts afresh.

examples:
  stitchmesh-yarn-relax build/sheet/yarn-gen.h5 --config pipeline.toml --scene sheet -o relaxed.h5
  stitchmesh-yarn-relax yarns.h5 -o relaxed.h5 --set max_steps=500 --resume
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import time

import h5py
import numpy as np

from stitchmesh import cli, interrupt
from stitchmesh.errors import RelaxError, SchemaError
from stitchmesh.formats.hdf5 import (KIND_YARN, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)
from stitchmesh.formats.history import HistoryWriter
from stitchmesh.stages.yarn_relax.spec import STAGE

PROG = "stitchmesh-yarn-relax"
RUN_KEYS_IGNORED = ("checkpoint_every", "checkpoint_minutes", "history")  # do not change results


def fingerprint(input_sha: str, params: dict) -> str:
    """What a checkpoint must match: the input file and every setting that changes results
    (max_steps only caps the run, so a run may be continued with a larger one)."""
    keep = {k: v for k, v in params.items() if k not in (*RUN_KEYS_IGNORED, "max_steps")}
    return hashlib.sha256(json.dumps([input_sha, keep], sort_keys=True).encode()).hexdigest()


def write_checkpoint(path: str, X: np.ndarray, step: int, records: int, print_: str,
                     memory: dict | None = None, quiet: int = 0,
                     neighbours: dict | None = None) -> None:
    """The relaxation's state: positions (radii), steps made, history records, the last steps
    that counted toward convergence, the contact list's last build (NeighbourList.state) and
    (solver = "lbfgs") the L-BFGS memory's arrays, so a resumed run takes the steps the
    uninterrupted one would have. Written to a
    temporary file and renamed, even with a signal pending (the checkpoint is what a signal
    asks for), so a checkpoint on disk is always whole."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with h5py.File(tmp, "w", libver=("earliest", "v110")) as fh:
            fh.attrs["fingerprint"] = print_
            fh.attrs["step"] = np.int64(step)
            fh.attrs["records"] = np.int64(records)
            fh.attrs["quiet_steps"] = np.int64(quiet)
            fh.create_dataset("positions", data=X)
            if neighbours is not None:
                fh.create_dataset("contact_reference", data=neighbours["reference"])
                fh.attrs["contact_margin"] = float(neighbours["margin"])
            if memory is not None:
                group = fh.create_group("lbfgs")
                for key, value in memory.items():
                    group.create_dataset(key, data=value)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)


def read_checkpoint(path: str, n_points: int) -> dict:
    try:
        with h5py.File(path, "r") as fh:
            X = fh["positions"][()]
            out = {"fingerprint": str(fh.attrs["fingerprint"]), "step": int(fh.attrs["step"]),
                   "records": int(fh.attrs["records"]), "X": X,
                   "quiet": int(fh.attrs.get("quiet_steps", 0)),
                   "neighbours": ({"reference": fh["contact_reference"][()],
                                   "margin": float(fh.attrs["contact_margin"])}
                                  if "contact_reference" in fh else None),
                   "lbfgs": ({k: fh["lbfgs"][k][()] for k in ("s", "y", "last_x", "last_g")}
                             if "lbfgs" in fh else None)}
    except (OSError, KeyError, ValueError) as exc:
        raise SchemaError(f"not a readable yarn-relax checkpoint ({exc})", path=path,
                          fix="remove it and run again without --resume") from None
    memory = out["lbfgs"]
    if memory is not None and not (
            memory["s"].shape == memory["y"].shape and memory["s"].ndim == 2
            and memory["s"].shape[1] in (0, 3 * n_points)
            and memory["last_x"].shape == memory["last_g"].shape
            and memory["last_x"].shape in ((0,), (3 * n_points,))
            and all(np.isfinite(v).all() for v in memory.values())
            and (np.einsum("ij,ij->i", memory["s"], memory["y"]) > 0).all()):
        raise SchemaError("the checkpoint's L-BFGS memory does not fit its positions", path=path,
                          fix="remove it and run again without --resume")
    if out["X"].shape != (n_points, 3) or not np.isfinite(out["X"]).all():
        raise SchemaError(f"the checkpoint holds {out['X'].shape} positions; the input has "
                          f"{n_points} control points", path=path,
                          fix="remove it and run again without --resume")
    return out


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, "yarn-relax")
    source, params, output = run.source, run.params, run.output
    history_path = cli.sibling(output, "-history.nc")
    checkpoint_path = cli.sibling(output, "-checkpoint.h5")
    sf = read_stage_file(source, expect=(KIND_YARN,))
    sha = file_sha256(source)
    print_ = fingerprint(sha, params)
    ck = None
    if os.path.exists(checkpoint_path) and (args.resume or args.auto_resume):
        ck = read_checkpoint(checkpoint_path, sf.yarns.n_points)
        if ck["fingerprint"] != print_:
            if args.resume:
                raise SchemaError("the checkpoint was written for other settings or another "
                                  "input file", path=checkpoint_path,
                                  fix="run with the settings and input it was made with, or "
                                      "without --resume to start afresh")
            log.info("the checkpoint %s is of other settings or another input: starting afresh",
                     checkpoint_path)
            ck = None
    elif args.resume:
        raise SchemaError("there is no checkpoint to resume", path=checkpoint_path,
                          fix="run without --resume")
    if ck is None:
        for path in (checkpoint_path, history_path):
            with contextlib.suppress(FileNotFoundError):
                os.remove(path)
    try:
        _relax(log, sf, source, sha, params, args.vtk, output, history_path, checkpoint_path,
               print_, ck)
    except interrupt.Interrupted:
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(output)
        raise
    return 0


def _relax(log, sf, source, sha, params, vtk, output, history_path, checkpoint_path, print_, ck):
    from stitchmesh.numerics import yarn_energy as ye
    from stitchmesh.numerics.threads import ThreadGovernor, use_free_cores
    from stitchmesh.numerics.lbfgs import LbfgsMemory
    from stitchmesh.stages.yarn_relax.kernel import Constraint, Model, border_groups, relax

    y, mesh = sf.yarns, sf.mesh
    radius = float(np.median(y.point_radius))
    X_gen = y.point_position / radius
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X_gen, params["rest_scale"])
    border_faces = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    groups = (border_groups(y.point_loop, y.point_face, border_faces)
              if params["border_constraint"] and len(border_faces) else [])
    constraint = Constraint(groups)
    shape = make_shape(y, mesh, X_gen, params) if params["patches"] else None
    X0 = ck["X"] if ck else X_gen
    start = ck["step"] if ck else 0
    log.info("input %s: %d yarns, %d control points, radius %.4g %s; %d border loops held "
             "(Eq. 5)%s; %d threads for compiled kernels", source, y.n_yarns, y.n_points,
             radius, sf.attrs.get("units", ""), len(groups),
             f"; resuming at step {start} from {checkpoint_path}" if ck else "",
             threads := use_free_cores())
    history = None
    if params["history"]:
        history = HistoryWriter(history_path, STAGE.history, {
            "title": "stitchmesh yarn-relax history", "source": source,
            "units": "yarn radii"}, resume=ck is not None)
        if ck is not None:
            history.truncate(ck["records"])
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=int(params["max_steps"]), initial=start, desc="yarn-relax",
                   file=sys.stderr, leave=False)
    last_save = [time.monotonic()]
    state = {"X": X0, "step": start, "quiet": ck["quiet"] if ck else 0}
    memory = None
    if params["solver"] == "lbfgs":
        memory = (LbfgsMemory.from_state(params["lbfgs_memory"], ck["lbfgs"])
                  if ck and ck["lbfgs"] is not None else LbfgsMemory(params["lbfgs_memory"]))

    model = Model.build(topo, params, constraint, shape, memory)
    if ck and ck["neighbours"] is not None:
        try:
            model.neighbours.restore(ck["neighbours"])
        except ValueError as exc:
            raise SchemaError(f"the checkpoint's contact list does not fit the input ({exc})",
                              path=checkpoint_path,
                              fix="remove it and run again without --resume") from None

    def save():
        write_checkpoint(checkpoint_path, state["X"], state["step"],
                         len(history) if history is not None else 0, print_,
                         memory.state() if memory is not None else None, state["quiet"],
                         model.neighbours.state())
        last_save[0] = time.monotonic()

    governor = ThreadGovernor(threads)

    def on_step(step, record, X):
        state["X"], state["step"], state["quiet"] = X, step, record["quiet_steps"]
        changed = governor.update()
        if changed:
            log.info("step %d: %d thread(s) now, the cores other work leaves free", step,
                     changed)
        if history is not None:
            history.append(record)
        log.debug("step %d: RMS motion %.3g, energy %.6g, CG iterations or L-BFGS pairs %d; "
                  "pull-through: %d candidate "
                  "pairs, %d tested, %d skipped (safe bounds), %d hits, step fraction %.3g",
                  step, record["rms_motion"], record["energy"], record["cg_iterations"],
                  record["pullthrough_candidates"], record["pullthrough_tested"],
                  record["pullthrough_skipped"], record["pullthrough_hits"],
                  record["pullthrough_fraction"])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(residual=f"{record['residual']:.2e}",
                            motion=f"{record['max_motion']:.2e}")
        every = params["checkpoint_every"]
        if (every and step % every == 0) or \
                time.monotonic() - last_save[0] > 60 * params["checkpoint_minutes"]:
            save()
        if interrupt.pending() is not None:    # a signal: keep the state, then stop
            save()
            if history is not None:
                history.close()
            log.warning("%s at step %d: checkpoint %s written; run again with --resume (make "
                        "does) to continue", interrupt.pending_name(), step, checkpoint_path)
            interrupt.check()

    t0 = time.perf_counter()
    try:
        result = relax(X0, topo, params, constraint, start_step=start, on_step=on_step,
                       shape=shape, memory=memory, start_quiet=state["quiet"], model=model)
    except RelaxError as err:
        if not err.path:
            err.path = source
        if history is not None:
            history.close()
        raise
    finally:
        if bar is not None:
            bar.close()
    h = result.history
    n = len(h["step"])
    if n:
        log.info("%d steps in %.2f s (%.0f ms per step), residual %.3g -> %.3g, energy %.6g -> "
                 "%.6g, %.1f %s per step, %d contacts at the end", n,
                 time.perf_counter() - t0, 1e3 * (time.perf_counter() - t0) / n,
                 h["residual"][0], h["residual"][-1], h["energy"][0], h["energy"][-1],
                 h["cg_iterations"].mean(),
                 "L-BFGS pairs" if params["solver"] == "lbfgs" else "CG iterations",
                 h["contacts"][-1])
        if params["pullthrough"]:
            log.info("pull-through detection: %d segment pairs tested, %d skipped through safe "
                     "bounds, %d steps cut (%d pairs would have pulled through)",
                     h["pullthrough_tested"].sum(), h["pullthrough_skipped"].sum(),
                     int((h["pullthrough_fraction"] < 1).sum()), h["pullthrough_hits"].sum())
    (log.info if result.converged else log.warning)(result.stop_reason)
    yarns = _moved(y, result.X * radius)
    recorded = dict(params, converged=result.converged, stop_reason=result.stop_reason,
                    steps=result.steps, border_loops=len(groups))
    attrs = provenance("yarn-relax", recorded, source, sf.attrs.get("units", "unitless"),
                       sf.attrs.get("scene", ""), sha,
                       vertices_exact=bool(sf.attrs.get("vertex_parent_exact", 1)))
    attrs["yarn_embedding_exact"] = np.int32(0)
    interrupt.check()
    write_stage_file(output, StageFile(KIND_YARN, mesh, attrs, sf.input_mesh, yarns))
    if history is not None:
        history.commit({"converged": bool(result.converged), "stop_reason": result.stop_reason,
                        "steps": int(result.steps)})
        log.info("wrote %s", history_path)
    with contextlib.suppress(FileNotFoundError):
        os.remove(checkpoint_path)
    log.info("wrote %s", output)
    if vtk:
        cli.write_views(output, log)


def make_shape(y, mesh, X_gen: np.ndarray, params: dict):
    """The patch forces of Eq. 6 and 7 on this yarn file's loops (kernel.Shape)."""
    import scipy.sparse as sp

    from stitchmesh.numerics import yarn_patches as yp
    from stitchmesh.numerics.face_quality import vector_areas
    from stitchmesh.stages.yarn_relax.kernel import Shape, loop_faces

    inner = mesh.edge_faces[:, 1] >= 0
    a, b = mesh.edge_faces[inner, 0], mesh.edge_faces[inner, 1]
    F = mesh.n_faces
    adjacency = sp.csr_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(F, F))
    areas = vector_areas(mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    normal = areas / np.maximum(np.linalg.norm(areas, axis=1, keepdims=True), 1e-300)
    patches = yp.build_patches(y.point_loop, y.point_face, loop_faces(y.point_loop, y.point_face),
                               adjacency, normal, int(params["patch_ring"]))
    return Shape(patches, X_gen)


def _moved(y, positions):
    import dataclasses

    return dataclasses.replace(y, point_position=positions)


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("yarn-relax", __doc__, "yarn-model file (default: the scene's "
                              "yarn-gen output)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true",
                       help="continue from <output>-checkpoint.h5 (refused if it was written "
                            "for other settings or another input)")
    group.add_argument("--auto-resume", action="store_true",
                       help="continue from a checkpoint of the same settings and input if there "
                            "is one, else start afresh (what make passes)")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
