"""yarn-relax checkpoints (``<output>-checkpoint.h5``): whether one fits this run, and resuming
from it.

The file format (layout, version, the type and shape of every attribute and dataset, atomic
writes) is stitchmesh.formats.checkpoint's (formats/SCHEMA.md, "Checkpoints"); read() and
write() are its. Here a read checkpoint is checked against the input and the settings (check),
so a resumed run never starts from a state no run could have reached:

- its fingerprint: the hash of the input and the settings that change results (fingerprint());
- ``step`` 0 to max_steps; ``records`` one history record per step (``step``) or none
  (history was off); ``quiet_steps`` 0 to min(step, patience);
- ``positions`` (P, 3) of the input's P control points, every point within tau * step of its
  place in the input (no step moves a point more than tau);
- ``contact_reference`` (Q, 3) or (0, 3), the samples within 1.25 tau * step of theirs, and
  ``contact_margin`` from kernel.NEIGHBOUR_SKIN to the largest margin a build uses;
- ``damping_scale`` within kernel.NEWTON_DAMPING_RANGE;
- (solver = "lbfgs") ``lbfgs``: ``s``, ``y`` (k, 3P), k <= lbfgs_memory, every pair of
  positive curvature and each s moving no point more than tau; ``last_x``, ``last_g`` (3P,)
  or (0,), last_x within tau of the positions;

and (history = true) the partial history must hold the checkpoint's records (load()).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass

import numpy as np

from stitchmesh.errors import SchemaError
from stitchmesh.formats.checkpoint import FIX, Checkpoint, read, write
from stitchmesh.formats.history import check_partial, partial_path
from stitchmesh.stages.yarn_relax.spec import STAGE

__all__ = ["Checkpoint", "Expected", "check", "fingerprint", "load", "read", "restore",
           "resume_point", "write"]

RUN_KEYS_IGNORED = ("checkpoint_every", "checkpoint_minutes", "history")  # do not change results
SLACK = 1e-6          # relative and absolute slack of the motion bounds (rounding)


@dataclass
class Expected:
    """What a checkpoint must fit: the generated positions X_gen (P, 3) radii, the settings,
    and the contact samples' generated positions (Q, 3) (None: the contact list unchecked)."""

    X_gen: np.ndarray
    params: dict
    samples_gen: np.ndarray | None = None


def fingerprint(input_sha: str, params: dict) -> str:
    """What a checkpoint must match: the input file and every setting that changes results
    (max_steps only caps the run, so a run may be continued with a larger one)."""
    keep = {k: v for k, v in params.items() if k not in (*RUN_KEYS_IGNORED, "max_steps")}
    return hashlib.sha256(json.dumps([input_sha, keep], sort_keys=True).encode()).hexdigest()


def _bad(path: str, element: str | None, message: str) -> SchemaError:
    return SchemaError(message, path=path, element=element, fix=FIX)


def _one_line(err: SchemaError) -> str:
    return ": ".join(str(p) for p in (err.path, err.element, err.message) if p)


def resume_point(args, log, checkpoint_path: str, history_path: str, setup, params: dict,
                 print_: str) -> Checkpoint | None:
    """The checkpoint to continue from (its L-BFGS memory and contact list put into the model
    of ``setup``, the command's Setup), or None to start afresh. --resume: a checkpoint that
    cannot be continued is refused; --auto-resume: the log says why and the run starts
    afresh."""
    if not (args.resume or args.auto_resume):
        return None
    if not os.path.exists(checkpoint_path):
        if args.resume:
            raise SchemaError("there is no checkpoint to resume", path=checkpoint_path,
                              fix="run without --resume")
        return None
    try:
        ck = load(checkpoint_path, history_path, setup, params, print_)
    except SchemaError as err:
        if args.resume:
            raise
        log.warning("%s; starting afresh", _one_line(err))
        return None
    restore(ck, setup, params)
    return ck


def load(path: str, history_path: str, setup, params: dict, print_: str) -> Checkpoint:
    """The checkpoint at ``path``, every attribute and dataset checked against ``setup`` (the
    generated positions X_gen (P, 3) radii and the model's contact samples), ``params`` and
    the fingerprint ``print_``, and (history = true) the partial history it continues; raises
    SchemaError naming the file and the element."""
    from stitchmesh.numerics.yarn_contact import sample_positions

    ck = read(path)
    if ck.fingerprint != print_:
        raise SchemaError("the checkpoint was written for other settings or another input file",
                          path=path, fix="run with the settings and input it was made with, or "
                                         "without --resume to start afresh")
    samples_gen = sample_positions(setup.X_gen, setup.model.samples)
    check(ck, Expected(setup.X_gen, params, samples_gen))
    if params["history"]:
        _check_history(ck, history_path)
    return ck


def _check_history(ck: Checkpoint, history_path: str) -> None:
    """The partial history must hold the checkpoint's records, numbered 1, 2, ..."""
    fix = ("remove it and the checkpoint, or run with --auto-resume or without --resume to start "
           "afresh, or set history = false to continue without a history")
    if ck.records == 0:
        if ck.step > 0:
            raise SchemaError(f"is 0 at step {ck.step}: the run it continues kept no history "
                              "(history = false), and history = true now", path=ck.path,
                              element="attribute records", fix=fix)
        return
    try:
        check_partial(partial_path(history_path), STAGE.history, ck.records, counter="step")
    except SchemaError as err:
        err.fix = fix
        raise


def restore(ck: Checkpoint, setup, params: dict) -> None:
    """Put the checkpoint's L-BFGS memory, contact list and damping into ``setup.model``."""
    from stitchmesh.numerics.lbfgs import LbfgsMemory

    model = setup.model
    if params["solver"] == "lbfgs":
        model.memory = LbfgsMemory.from_state(params["lbfgs_memory"], ck.lbfgs)
    if ck.neighbours is not None:
        model.neighbours.restore(ck.neighbours)
    model.damping_scale = ck.damping_scale


def check(ck: Checkpoint, expected: Expected) -> None:
    """The ranges of a read checkpoint against the input and the settings: raises SchemaError
    naming the file and the element."""
    p = expected.params
    path = ck.path
    if not 0 <= ck.step <= p["max_steps"]:
        raise _bad(path, "attribute step", f"is {ck.step}; a run makes 0 to max_steps = "
                                           f"{p['max_steps']} steps")
    if ck.records not in (0, ck.step):
        raise _bad(path, "attribute records", f"is {ck.records} at step {ck.step}: a run keeps "
                                              "one history record per step, or none (history = "
                                              "false)")
    if not 0 <= ck.quiet <= min(ck.step, p["patience"]):
        raise _bad(path, "attribute quiet_steps", f"is {ck.quiet}; at step {ck.step} with "
                                                  f"patience = {p['patience']} it is 0 to "
                                                  f"{min(ck.step, p['patience'])}")
    P = len(expected.X_gen)
    if ck.X.shape != (P, 3):
        raise _bad(path, "dataset positions", f"has shape {ck.X.shape}; the input has {P} "
                                              f"control points ({P}, 3)")
    reach = p["tau"] * ck.step
    _within(path, "dataset positions", ck.X, expected.X_gen, reach, "its place in the input",
            f"{ck.step} steps of at most tau = {p['tau']:g} radii")
    if ck.neighbours is not None and expected.samples_gen is not None:
        _check_neighbours(ck, expected, reach)
    if p["solver"] == "lbfgs":
        _check_lbfgs(ck, p)
    _check_damping(ck)


def _check_damping(ck: Checkpoint) -> None:
    """damping_scale within the kernel's Levenberg-Marquardt range."""
    from stitchmesh.stages.yarn_relax.kernel import NEWTON_DAMPING_RANGE

    lo, hi = NEWTON_DAMPING_RANGE
    if not lo <= ck.damping_scale <= hi:
        raise _bad(ck.path, "attribute damping_scale",
                   f"is {ck.damping_scale!r}, not a number from {lo:g} to {hi:g}")


def _within(path: str, element: str, A: np.ndarray, B, reach: float, where: str,
            why: str) -> None:
    """Every row of A within ``reach`` (plus rounding slack) of B's (``where``)."""
    with np.errstate(over="ignore"):
        far = np.linalg.norm(A - B, axis=-1)
    worst = int(np.argmax(far)) if far.size else 0
    if far.size and not far[worst] <= reach * (1 + SLACK) + SLACK:
        raise _bad(path, element, f"point {worst} lies {far[worst]:.4g} radii from {where}; "
                                  f"{why} move it {reach:.4g} at most")


def _check_neighbours(ck: Checkpoint, expected: Expected, reach: float) -> None:
    from stitchmesh.numerics.splines import BASIS_ABS_SUM
    from stitchmesh.stages.yarn_relax.kernel import NEIGHBOUR_SKIN

    path, reference = ck.path, ck.neighbours["reference"]
    Q = len(expected.samples_gen)
    if reference.shape not in ((Q, 3), (0, 3)):
        raise _bad(path, "dataset contact_reference", f"has shape {reference.shape}; the input "
                                                      f"has {Q} contact samples ({Q}, 3)")
    if not len(reference):
        return
    margin = ck.neighbours["margin"]
    high = max(NEIGHBOUR_SKIN, 2 * BASIS_ABS_SUM * expected.params["tau"])
    if not NEIGHBOUR_SKIN <= margin <= high * (1 + SLACK):
        raise _bad(path, "attribute contact_margin", f"is {margin:g}; the contact list is built "
                                                     f"{NEIGHBOUR_SKIN:g} to {high:g} radii "
                                                     "beyond a diameter")
    _within(path, "dataset contact_reference", reference, expected.samples_gen,
            BASIS_ABS_SUM * reach, "its place in the input",
            f"{ck.step} steps of at most tau (times {BASIS_ABS_SUM:g} along the curve)")


def _check_lbfgs(ck: Checkpoint, p: dict) -> None:
    path, m = ck.path, ck.lbfgs
    if m is None:
        raise _bad(path, "group lbfgs", "is missing (solver = \"lbfgs\" keeps its memory)")
    n = 3 * len(ck.X)
    k = len(m["s"])
    if m["s"].shape != m["y"].shape or m["s"].shape[1] not in ((0, n) if k == 0 else (n,)):
        raise _bad(path, "dataset lbfgs/s", f"has shape {m['s'].shape} and lbfgs/y "
                                            f"{m['y'].shape}; both are (pairs, {n})")
    if k > p["lbfgs_memory"]:
        raise _bad(path, "dataset lbfgs/s", f"holds {k} pairs; lbfgs_memory = "
                                            f"{p['lbfgs_memory']} keeps that many at most")
    if m["last_x"].shape != m["last_g"].shape or m["last_x"].shape not in ((0,), (n,)):
        raise _bad(path, "dataset lbfgs/last_x", f"has shape {m['last_x'].shape} and "
                                                 f"lbfgs/last_g {m['last_g'].shape}; both are "
                                                 f"({n},) or (0,)")
    curvature = np.einsum("ij,ij->i", m["s"], m["y"])
    if k and not (curvature > 0).all():
        bad = int(np.flatnonzero(~(curvature > 0))[0])
        raise _bad(path, "dataset lbfgs/y", f"pair {bad} has curvature s.y = "
                                            f"{curvature[bad]:.3g}; a stored pair's is positive")
    tau = p["tau"]
    for j in range(k):
        _within(path, f"dataset lbfgs/s (pair {j})", m["s"][j].reshape(-1, 3), 0.0, tau,
                "where it was a step before", f"one step of at most tau = {tau:g} would")
    if len(m["last_x"]):
        _within(path, "dataset lbfgs/last_x", m["last_x"].reshape(-1, 3), ck.X, tau,
                "the positions", f"one step of at most tau = {tau:g} would")
