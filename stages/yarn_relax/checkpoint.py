"""yarn-relax checkpoints (``<output>-checkpoint.h5``): the relaxation's state between steps.

Written whole: the HDF5 file is built in memory and written through formats.atomic's
``atomic_path`` with plain writes, so a reader never sees half a checkpoint, a full disk is
``no space left on device: <file>`` (exit 2) with nothing left behind, and a writer killed
outright leaves a temporary file with the swept name (the next write, or the next run, removes
it). A checkpoint is renamed into place even with a signal pending: it is what the signal asks
for.

Read back only after every attribute and dataset has been checked (type, shape, finiteness,
range) against the input and the settings, so a resumed run never starts from a state no run
could have reached:

- attribute ``fingerprint`` (str): the hash of the input and the settings that change results;
- ``step`` (int): steps made, 0 to max_steps;
- ``records`` (int): history records, one per step (``step``) or none (history was off);
- ``quiet_steps`` (int): the last steps that counted toward convergence, 0 to
  min(step, patience);
- dataset ``positions`` (P, 3) radii, finite, every point within tau * step of its place in
  the input (no step moves a point more than tau);
- ``contact_reference`` (Q, 3) or (0, 3) with attribute ``contact_margin``: the contact list's
  last build (NeighbourList.state), the samples within 1.25 tau * step of theirs;
- ``damping_scale`` (float, optional: 1 where absent): solver = "newton"'s Levenberg-Marquardt
  factor, finite, within kernel.NEWTON_DAMPING_RANGE;
- group ``lbfgs`` (solver = "lbfgs"): ``s``, ``y`` (k, 3P), k <= lbfgs_memory, every pair of
  positive curvature and each s moving no point more than tau; ``last_x``, ``last_g`` (3P,) or
  (0,), last_x within tau of the positions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import h5py
import numpy as np

from stitchmesh import interrupt
from stitchmesh.errors import SchemaError
from stitchmesh.formats.atomic import atomic_path

FIX = ("remove it, or run with --auto-resume (what make passes) or without --resume to start "
       "afresh")
LBFGS_KEYS = ("s", "y", "last_x", "last_g")
SLACK = 1e-6          # relative and absolute slack of the motion bounds (rounding)
CHUNK = 1 << 20


@dataclass
class Checkpoint:
    """A checkpoint as read (read()): its types and shapes checked, its ranges not yet."""

    path: str
    fingerprint: str
    step: int
    records: int
    quiet: int
    X: np.ndarray
    neighbours: dict | None
    lbfgs: dict | None
    damping_scale: float = 1.0


@dataclass
class Expected:
    """What a checkpoint must fit: the generated positions X_gen (P, 3) radii, the settings,
    and the contact samples' generated positions (Q, 3) (None: the contact list unchecked)."""

    X_gen: np.ndarray
    params: dict
    samples_gen: np.ndarray | None = None


def write(path: str, X: np.ndarray, step: int, records: int, print_: str,
          memory: dict | None = None, quiet: int = 0, neighbours: dict | None = None,
          damping_scale: float = 1.0) -> None:
    """The relaxation's state: positions (radii), steps made, history records, the last steps
    that counted toward convergence, the contact list's last build (NeighbourList.state) and
    (solver = "lbfgs") the L-BFGS memory's arrays, so a resumed run takes the steps the
    uninterrupted one would have."""
    image = _image(X, step, records, print_, memory, quiet, neighbours, damping_scale)
    renamed = False
    try:
        with atomic_path(path) as tmp:
            _write_image(tmp, image)
            if interrupt.pending() is not None:
                # atomic_path renames nothing into place with a signal pending; the
                # checkpoint is what the signal asks for
                os.chmod(tmp, 0o666 & ~_umask())
                os.replace(tmp, path)
                renamed = True
    except interrupt.Interrupted:
        if not renamed:
            raise


def _image(X, step, records, print_, memory, quiet, neighbours, damping_scale=1.0) -> bytes:
    """The checkpoint's HDF5 bytes, built in memory (the core driver, no backing store)."""
    import uuid

    fh = h5py.File(f"yarn-relax-checkpoint-{uuid.uuid4().hex}.h5", "w", driver="core",
                   backing_store=False, libver=("earliest", "v110"))
    try:
        fh.attrs["fingerprint"] = print_
        fh.attrs["step"] = np.int64(step)
        fh.attrs["records"] = np.int64(records)
        fh.attrs["quiet_steps"] = np.int64(quiet)
        fh.attrs["damping_scale"] = float(damping_scale)
        fh.create_dataset("positions", data=X)
        if neighbours is not None:
            fh.create_dataset("contact_reference", data=neighbours["reference"])
            fh.attrs["contact_margin"] = float(neighbours["margin"])
        if memory is not None:
            group = fh.create_group("lbfgs")
            for key, value in memory.items():
                group.create_dataset(key, data=value)
        fh.flush()
        return fh.id.get_file_image()
    finally:
        fh.close()


def _write_image(tmp: str, image: bytes) -> None:
    """Write ``image`` to the temporary file ``tmp`` with plain os writes (a full disk is an
    OSError that atomic_path reports)."""
    fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
    try:
        view = memoryview(image)
        while len(view):
            view = view[os.write(fd, view[:CHUNK]):]
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _reason(exc: BaseException) -> str:
    """The first line of a library's error, short (HDF5's run over several lines)."""
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return text if len(text) <= 100 else f"{text[:97]}..."


def _bad(path: str, element: str | None, message: str) -> SchemaError:
    return SchemaError(message, path=path, element=element, fix=FIX)


def _describe(value) -> str:
    """A short account of a wrong value: ``3.7``, ``an array of shape (2,)``, ``a str``."""
    if isinstance(value, np.ndarray) and value.shape != ():
        return f"an array of shape {value.shape}"
    text = repr(value.item() if isinstance(value, np.generic) else value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _attribute(fh: h5py.File, path: str, name: str, required: bool = True):
    element = f"attribute {name}"
    try:
        if name not in fh.attrs:
            if required:
                raise _bad(path, element, "is missing")
            return None
        value = fh.attrs[name]
    except SchemaError:
        raise
    except Exception as exc:            # a damaged file fails inside h5py in many ways
        raise _bad(path, element, f"cannot be read ({_reason(exc)})") from None
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    return value


def _whole(fh: h5py.File, path: str, name: str, required: bool = True) -> int | None:
    """An integer attribute (not a bool, a float or an array)."""
    value = _attribute(fh, path, name, required)
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not a whole number")
    return int(value)


def _real(fh: h5py.File, path: str, name: str) -> float:
    """A finite real attribute."""
    value = _attribute(fh, path, name)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                     np.floating)):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not a number")
    if not np.isfinite(value):
        raise _bad(path, f"attribute {name}", f"is {value}, not a finite number")
    return float(value)


def _array(fh: h5py.Group, path: str, name: str, ndim: int) -> np.ndarray | None:
    """A finite floating-point dataset of ``ndim`` axes (None where there is none); ``name``
    from the file's root."""
    element = f"dataset {name}"
    try:
        obj = fh.get(name)
        if obj is None:
            return None
        if not isinstance(obj, h5py.Dataset):
            raise _bad(path, element, "is not a dataset")
        if obj.dtype.kind != "f":
            raise _bad(path, element, f"holds {obj.dtype}, not floating-point numbers")
        if obj.ndim != ndim:
            raise _bad(path, element, f"has shape {obj.shape}, not {ndim} axes")
        data = np.asarray(obj[()], np.float64)
    except SchemaError:
        raise
    except Exception as exc:
        raise _bad(path, element, f"cannot be read ({_reason(exc)})") from None
    if not np.isfinite(data).all():
        raise _bad(path, element, "holds NaN or infinite values")
    return data


def read(path: str) -> Checkpoint:
    """The checkpoint at ``path`` with the type and shape of every attribute and dataset
    checked; raises SchemaError naming the file and the element."""
    try:
        fh = h5py.File(path, "r")
    except Exception as exc:
        raise _bad(path, None,
                   f"is not a readable yarn-relax checkpoint ({_reason(exc)})") from None
    with fh:
        fingerprint = _attribute(fh, path, "fingerprint")
        if not isinstance(fingerprint, str):
            raise _bad(path, "attribute fingerprint", f"is {_describe(fingerprint)}, not text")
        step = _whole(fh, path, "step")
        records = _whole(fh, path, "records")
        quiet = _whole(fh, path, "quiet_steps", required=False)
        X = _array(fh, path, "positions", 2)
        if X is None:
            raise _bad(path, "dataset positions", "is missing")
        return Checkpoint(path, fingerprint, step, records, 0 if quiet is None else quiet, X,
                          _read_neighbours(fh, path), _read_lbfgs(fh, path),
                          _damping_scale(fh, path))


def _damping_scale(fh: h5py.File, path: str) -> float:
    """The attribute damping_scale (1 where absent), a finite number within the kernel's
    Levenberg-Marquardt range."""
    from stitchmesh.stages.yarn_relax.kernel import NEWTON_DAMPING_RANGE

    if "damping_scale" not in fh.attrs:
        return 1.0
    value = fh.attrs["damping_scale"]
    lo, hi = NEWTON_DAMPING_RANGE
    if not (isinstance(value, (float, np.floating)) and np.isfinite(value) and lo <= value <= hi):
        raise _bad(path, "attribute damping_scale",
                   f"is {_describe(value)}, not a number from {lo:g} to {hi:g}")
    return float(value)


def _read_neighbours(fh: h5py.File, path: str) -> dict | None:
    reference = _array(fh, path, "contact_reference", 2)
    has_margin = "contact_margin" in fh.attrs
    if reference is None and not has_margin:
        return None
    if reference is None:
        raise _bad(path, "dataset contact_reference", "is missing (contact_margin is there)")
    return {"reference": reference, "margin": _real(fh, path, "contact_margin")}


def _read_lbfgs(fh: h5py.File, path: str) -> dict | None:
    try:
        group = fh.get("lbfgs")
    except Exception as exc:
        raise _bad(path, "group lbfgs", f"cannot be read ({_reason(exc)})") from None
    if group is None:
        return None
    if not isinstance(group, h5py.Group):
        raise _bad(path, "group lbfgs", "is not a group")
    out = {}
    for key in LBFGS_KEYS:
        out[key] = _array(fh, path, f"lbfgs/{key}", 2 if key in ("s", "y") else 1)
        if out[key] is None:
            raise _bad(path, f"dataset lbfgs/{key}", "is missing")
    return out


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
