"""stitchmesh-yarn-relax: relax the yarns of a yarn-model file (paper 6.3).

The command's --help text is made by description() from the stage's declaration (spec.STAGE),
so the solver and the stopping rule it calls the defaults are the declared ones. This module
runs the stage: it reads the input, resumes from a checked checkpoint (checkpoint.py; the file
format is stitchmesh.formats.checkpoint's) or starts afresh, relaxes (kernel.relax), writes the
checkpoints, the history and the output, and on a refusal (a diverging relaxation, bad input,
a full disk) removes what the run wrote.
"""

from __future__ import annotations

import sys
import textwrap
import time
from dataclasses import dataclass

import numpy as np

from stitchmesh import cli, interrupt
from stitchmesh.catalog import read_checked
from stitchmesh.errors import RelaxError, StitchMeshError
from stitchmesh.formats.atomic import remove_files, remove_stale, removed_on_failure
from stitchmesh.formats.hdf5 import (KIND_YARN, StageFile, file_sha256, provenance,
                                     write_stage_file)
from stitchmesh.formats.history import HistoryWriter, partial_path
from stitchmesh.stages.yarn_relax import checkpoint
from stitchmesh.stages.yarn_relax.setup import set_up
from stitchmesh.stages.yarn_relax.spec import STAGE

PROG = "stitchmesh-yarn-relax"

# how --help names each choice of the declared solver and stopping rule (description())
SOLVERS = {"lbfgs": "L-BFGS steps, limited-memory BFGS whose initial inverse Hessian is the "
                    "preconditioner of the implicit step's matrix",
           "newton": "damped Newton steps: the whole Hessian (along the yarns and every contact) "
                     "factored by a sparse LU each step, its mass-term damping adapted "
                     "(Levenberg-Marquardt)",
           "implicit": "the paper's implicit, heavily damped backward Euler steps, solved by "
                       "conjugate gradients"}
STOPPING = {"rms": "the RMS motion of the control points in a step as the solver proposes it",
            "max": "the largest motion of a control point in a step as the solver proposes it"}

EXAMPLES = """examples:
  stitchmesh-yarn-relax build/sheet/yarn-gen.h5 --config pipeline.toml --scene sheet -o relaxed.h5
  stitchmesh-yarn-relax yarns.h5 -o relaxed.h5 --set max_steps=500 --resume
"""


def description(spec=STAGE) -> str:
    """The --help text, naming the solver and the stopping rule that ``spec`` declares as the
    defaults (and the other choices as such)."""
    declared = {p.name: p for p in spec.parameters}
    solver, stop = declared["solver"], declared["stop_on"]
    others = "; ".join(f'with solver = "{c}", {SOLVERS[c]}' for c in solver.choices
                       if c != solver.default)
    other_stops = "; ".join(f'"{c}": {STOPPING[c]}' for c in stop.choices if c != stop.default)
    paragraphs = [
        "Reads a yarn-model file (from yarn-gen) and the [yarn-relax] parameters, and relaxes "
        "the yarns: stiff length springs (rest length per yarn loop: rest_scale times its "
        "generated length), isotropic bending with a straight rest shape and yarn-yarn contact "
        "(Kaldor et al. 2008), no gravity, every border yarn loop holding the sum of its points "
        "(Eq. 5).",
        f'Steps: {SOLVERS[solver.default]} (solver = "{solver.default}", the default); or, '
        f"{others}. No point moves more than tau yarn radii in a step, a step that would pull "
        "a yarn through another is cut, and a line search ends it. It stops when "
        f'{STOPPING[stop.default]} (stop_on = "{stop.default}", the default; {other_stops}) '
        "stays below `tolerance` radii for `patience` steps in a row, or at max_steps, and "
        "says which. Writes the relaxed yarns (same schema; yarn_embedding_exact = 0) and, "
        "with history = true, <output>-history.nc.",
        "Long runs: a checkpoint (<output>-checkpoint.h5) every checkpoint_every steps and "
        "checkpoint_minutes minutes, and on SIGINT or SIGTERM, which then end the run (exit 130 "
        "or 143) saying how to resume; the checkpoint and the partial history stay. --resume "
        "continues from the checkpoint and its history, every attribute and dataset of both "
        "checked first, and refuses (exit 2, naming the file and what is wrong) one written for "
        "other settings or another input, one that does not fit the input, or a history that "
        "does not hold the checkpoint's records; --auto-resume (what make passes) continues "
        "where it can and otherwise says why and starts afresh. A refused run (a diverging "
        "relaxation, bad input, a full disk) removes its checkpoint and partial history.",
    ]
    head = f"{PROG}: relax the yarns of a yarn-model file (paper {spec.paper})."
    body = "\n\n".join(textwrap.fill(p, width=95) for p in paragraphs)
    return f"{head}\n\n{body}\n\n{EXAMPLES}"


write_checkpoint = checkpoint.write          # the names the tests and tools know
fingerprint = checkpoint.fingerprint
_load = checkpoint.load


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    run = cli.resolve_stage(args, "yarn-relax")
    source, params, output = run.source, run.params, run.output
    history_path = cli.sibling(output, "-history.nc")
    checkpoint_path = cli.sibling(output, "-checkpoint.h5")
    sf = read_checked(source, expect=(KIND_YARN,))   # stitch types against the catalog too
    sha = file_sha256(source)
    print_ = fingerprint(sha, params)
    setup = set_up(sf, params)
    remove_stale(checkpoint_path)           # the temporary file of a writer killed outright
    ck = checkpoint.resume_point(args, log, checkpoint_path, history_path, setup, params,
                                 print_)
    if ck is None:
        remove_files(checkpoint_path, history_path, partial_path(history_path))
    elif not params["history"]:
        remove_files(partial_path(history_path))
    # interrupted, the checkpoint and partial history stay; refused, nothing of this run stays;
    # failed otherwise, the output goes
    with removed_on_failure(output, unless=(interrupt.Interrupted,)), \
            removed_on_failure(checkpoint_path, partial_path(history_path), on=(StitchMeshError,)):
        _relax(_Run(log, sf, setup, source, sha, params, args.vtk, output, history_path,
                    checkpoint_path, print_, ck))
    return 0


@dataclass
class _Run:
    """One yarn-relax run's files and settings: the input stage file, the model set up from it
    (``setup``), where it came from (``source``, its sha256), the resolved parameters, the
    outputs, the checkpoint's fingerprint (``print_``) and the checkpoint resumed (``ck``)."""

    log: object
    sf: object
    setup: object
    source: str
    sha: str
    params: dict
    vtk: bool
    output: str
    history_path: str
    checkpoint_path: str
    print_: object
    ck: object


class _Watcher:
    """What happens between the kernel's steps: the history record, the progress bar, the
    threads the free cores allow, checkpoints every ``checkpoint_every`` steps or
    ``checkpoint_minutes``, and a signal (checkpoint written, then stop)."""

    def __init__(self, run: _Run, history, threads: int, X0: np.ndarray, start: int):
        from stitchmesh.numerics.threads import ThreadGovernor

        self.run, self.history = run, history
        self.governor = ThreadGovernor(threads)
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=int(run.params["max_steps"]), initial=start,
                            desc="yarn-relax", file=sys.stderr, leave=False)
        self.last_save = time.monotonic()
        self.X, self.step, self.quiet = X0, start, run.ck.quiet if run.ck else 0

    def save(self) -> None:
        model = self.run.setup.model
        checkpoint.write(self.run.checkpoint_path, self.X, self.step,
                         len(self.history) if self.history is not None else 0, self.run.print_,
                         model.memory.state() if model.memory is not None else None,
                         self.quiet, model.neighbours.state(), model.damping_scale)
        self.last_save = time.monotonic()

    def on_step(self, step: int, record: dict, X: np.ndarray) -> None:
        run, log, params = self.run, self.run.log, self.run.params
        self.X, self.step, self.quiet = X, step, record["quiet_steps"]
        changed = self.governor.update()
        if changed:
            log.info("step %d: %d thread(s) now, the cores other work leaves free", step,
                     changed)
        if self.history is not None:
            self.history.append(record)
        log.debug("step %d: RMS motion %.3g, energy %.6g, CG iterations or L-BFGS pairs %d; "
                  "pull-through: %d candidate "
                  "pairs, %d tested, %d skipped (safe bounds), %d hits, step fraction %.3g",
                  step, record["rms_motion"], record["energy"], record["cg_iterations"],
                  record["pullthrough_candidates"], record["pullthrough_tested"],
                  record["pullthrough_skipped"], record["pullthrough_hits"],
                  record["pullthrough_fraction"])
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(residual=f"{record['residual']:.2e}",
                                 motion=f"{record['max_motion']:.2e}")
        every = params["checkpoint_every"]
        if (every and step % every == 0) or \
                time.monotonic() - self.last_save > 60 * params["checkpoint_minutes"]:
            self.save()
        if interrupt.pending() is not None:    # a signal: keep the state, then stop
            self.save()
            if self.history is not None:
                self.history.close()
            log.warning("%s at step %d: checkpoint %s written; run again with --resume (make "
                        "does) to continue", interrupt.pending_name(), step,
                        run.checkpoint_path)
            interrupt.check()


def _open_history(run: _Run):
    """The history writer (None without history), resuming the checkpoint's records."""
    if not run.params["history"]:
        return None
    ck = run.ck
    resumed = ck is not None and ck.records > 0
    history = HistoryWriter(run.history_path, STAGE.history, {
        "title": "stitchmesh yarn-relax history", "source": run.source,
        "units": "yarn radii"}, resume=resumed)
    if resumed:
        history.truncate(ck.records)
    return history


def _write_result(run: _Run, result, history) -> None:
    """The relaxed yarns' stage file, the history's final attributes, the checkpoint gone, the
    views."""
    sf, setup, params, log = run.sf, run.setup, run.params, run.log
    yarns = _moved(sf.yarns, result.X * setup.radius)
    recorded = dict(params, converged=result.converged, stop_reason=result.stop_reason,
                    steps=result.steps, border_loops=len(setup.groups))
    attrs = provenance("yarn-relax", recorded, run.source, sf.attrs.get("units", "unitless"),
                       sf.attrs.get("scene", ""), run.sha,
                       vertices_exact=bool(sf.attrs.get("vertex_parent_exact", 1)))
    attrs["yarn_embedding_exact"] = np.int32(0)
    interrupt.check()
    try:
        write_stage_file(run.output, StageFile(KIND_YARN, sf.mesh, attrs, sf.input_mesh, yarns))
    except BaseException:
        if history is not None:
            history.close()
        raise
    if history is not None:
        history.commit({"converged": bool(result.converged), "stop_reason": result.stop_reason,
                        "steps": int(result.steps)})
        log.info("wrote %s", run.history_path)
    remove_files(run.checkpoint_path)
    log.info("wrote %s", run.output)
    if run.vtk:
        cli.write_views(run.output, log)


def _relax(run: _Run) -> None:
    """Relax the input's yarns (resuming the checkpoint ``run.ck``) and write the output."""
    from stitchmesh.numerics.threads import use_free_cores
    from stitchmesh.stages.yarn_relax.kernel import relax

    log, sf, setup, ck = run.log, run.sf, run.setup, run.ck
    y, model = sf.yarns, setup.model
    X0 = ck.X if ck else setup.X_gen
    start = ck.step if ck else 0
    log.info("input %s: %d yarns, %d control points, radius %.4g %s; %d border loops held "
             "(Eq. 5)%s; %d threads for compiled kernels", run.source, y.n_yarns, y.n_points,
             setup.radius, sf.attrs.get("units", ""), len(setup.groups),
             f"; resuming at step {start} from {run.checkpoint_path}" if ck else "",
             threads := use_free_cores())
    history = _open_history(run)
    watch = _Watcher(run, history, threads, X0, start)
    t0 = time.perf_counter()
    try:
        result = relax(X0, setup.topo, run.params, setup.constraint, start_step=start,
                       on_step=watch.on_step, shape=setup.shape, memory=model.memory,
                       start_quiet=watch.quiet, model=model)
    except BaseException as err:
        if isinstance(err, RelaxError) and not err.path:
            err.path = run.source
        if history is not None:
            history.close()
        raise
    finally:
        if watch.bar is not None:
            watch.bar.close()
    _log_result(log, result, run.params, t0)
    _write_result(run, result, history)


def _log_result(log, result, params: dict, t0: float) -> None:
    """The run's summary: steps, time per step, residual and energy, pull-through counts, and
    why it stopped."""
    h = result.history
    n = len(h["step"])
    if n:
        log.info("%d steps in %.2f s (%.0f ms per step), residual %.3g -> %.3g, energy %.6g -> "
                 "%.6g, %.1f %s per step, %d contacts at the end", n,
                 time.perf_counter() - t0, 1e3 * (time.perf_counter() - t0) / n,
                 h["residual"][0], h["residual"][-1], h["energy"][0], h["energy"][-1],
                 h["cg_iterations"].mean(),
                 {"lbfgs": "L-BFGS pairs", "newton": "LU solves"}.get(params["solver"],
                                                                      "CG iterations"),
                 h["contacts"][-1])
        if params["pullthrough"]:
            log.info("pull-through detection: %d segment pairs tested, %d skipped through safe "
                     "bounds, %d steps cut (%d pairs would have pulled through)",
                     h["pullthrough_tested"].sum(), h["pullthrough_skipped"].sum(),
                     int((h["pullthrough_fraction"] < 1).sum()), h["pullthrough_hits"].sum())
    (log.info if result.converged else log.warning)(result.stop_reason)


def _moved(y, positions):
    import dataclasses

    return dataclasses.replace(y, point_position=positions)


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("yarn-relax", description(), "yarn-model file (default: the "
                              "scene's yarn-gen output)")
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
