"""yarn-relax checkpoints (``<output>-checkpoint.h5``): the file format (formats/SCHEMA.md,
"Checkpoints"), version CHECKPOINT_VERSION. Imports no stage.

Written whole: the state is validated (the checks a reader makes), the HDF5 file is built in
memory and written through formats.atomic's ``atomic_path`` with plain writes, so a reader never
sees half a checkpoint, a full disk is ``no space left on device: <file>`` (exit 2) with nothing
left behind, and a writer killed outright leaves a temporary file with the swept name (the next
write, or the next run, removes it). A checkpoint is renamed into place even with a signal
pending: it is what the signal asks for.

Read back (read()) only after the version and the type and shape of every attribute and
dataset are checked; a refusal is a SchemaError naming the file and the element. Whether the
state fits the input and the settings (its ranges) is the stage's check
(stitchmesh.stages.yarn_relax.checkpoint.check).

Layout (root attributes; datasets; P control points, Q contact samples, k L-BFGS pairs,
n = 3P):

- ``schema`` (str): CHECKPOINT_SCHEMA; ``schema_version`` (str): ``MAJOR.MINOR.PATCH``, major
  CHECKPOINT_MAJOR;
- ``fingerprint`` (str): the hash of the input and the settings that change results;
- ``step``, ``records``, ``quiet_steps`` (int64): steps made, history records, the last steps
  that counted toward convergence (``quiet_steps`` absent: 0);
- ``damping_scale`` (float64, absent: 1): solver = "newton"'s Levenberg-Marquardt factor, > 0;
- dataset ``positions`` (P, 3) float64, yarn radii, finite;
- dataset ``contact_reference`` (Q, 3) or (0, 3) float64 with attribute ``contact_margin``
  (float64, radii): the contact list's last build (both absent: none kept);
- group ``lbfgs`` (solver = "lbfgs"): datasets ``s``, ``y`` (k, n) and ``last_x``, ``last_g``
  (n,) or (0,), float64, finite, the two pairs of one shape (and one n where both hold some).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import h5py
import numpy as np

from stitchmesh import interrupt
from stitchmesh.errors import SchemaError
from stitchmesh.formats.atomic import atomic_path, write_all

CHECKPOINT_SCHEMA = "stitchmesh-yarn-relax-checkpoint"
CHECKPOINT_VERSION = "1.0.0"
CHECKPOINT_MAJOR = 1
FIX = ("remove it, or run with --auto-resume (what make passes) or without --resume to start "
       "afresh")
LBFGS_KEYS = ("s", "y", "last_x", "last_g")
LBFGS_AXES = {"s": 2, "y": 2, "last_x": 1, "last_g": 1}


@dataclass
class Checkpoint:
    """A checkpoint's content, its types and shapes checked (not its ranges).

    path: the file; fingerprint: the input's and settings' hash; step, records, quiet: steps
    made, history records, quiet steps; X: positions (P, 3) in yarn radii; neighbours: None or
    {"reference": (Q, 3) or (0, 3) radii, "margin": float radii}; lbfgs: None or {"s", "y":
    (k, 3P), "last_x", "last_g": (3P,) or (0,)}; damping_scale: the Newton damping factor."""

    path: str
    fingerprint: str
    step: int
    records: int
    quiet: int
    X: np.ndarray
    neighbours: dict | None
    lbfgs: dict | None
    damping_scale: float = 1.0


# ---- writing --------------------------------------------------------------------------------

def write(path: str, X: np.ndarray, step: int, records: int, print_: str,
          memory: dict | None = None, quiet: int = 0, neighbours: dict | None = None,
          damping_scale: float = 1.0) -> None:
    """Validate and write the relaxation's state: positions X (P, 3) radii, steps made, history
    records, the fingerprint ``print_``, the L-BFGS memory's arrays (LbfgsMemory.state(), or
    None), the quiet steps, the contact list's last build (NeighbourList.state(), or None) and
    the Newton damping factor. A state that breaks the format is a SchemaError naming ``path``
    and the element, and nothing is written."""
    ck = Checkpoint(path, print_, step, records, quiet, X, neighbours, memory,
                    float(damping_scale))
    validate(ck)
    image = _image(ck)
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


def _image(ck: Checkpoint) -> bytes:
    """The checkpoint's HDF5 bytes, built in memory (the core driver, no backing store)."""
    import uuid

    fh = h5py.File(f"yarn-relax-checkpoint-{uuid.uuid4().hex}.h5", "w", driver="core",
                   backing_store=False, libver=("earliest", "v110"))
    try:
        fh.attrs["schema"] = CHECKPOINT_SCHEMA
        fh.attrs["schema_version"] = CHECKPOINT_VERSION
        fh.attrs["fingerprint"] = ck.fingerprint
        fh.attrs["step"] = np.int64(ck.step)
        fh.attrs["records"] = np.int64(ck.records)
        fh.attrs["quiet_steps"] = np.int64(ck.quiet)
        fh.attrs["damping_scale"] = float(ck.damping_scale)
        fh.create_dataset("positions", data=ck.X)
        if ck.neighbours is not None:
            fh.create_dataset("contact_reference", data=ck.neighbours["reference"])
            fh.attrs["contact_margin"] = float(ck.neighbours["margin"])
        if ck.lbfgs is not None:
            group = fh.create_group("lbfgs")
            for key, value in ck.lbfgs.items():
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
        write_all(fd, image)
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# ---- the checks both sides make ---------------------------------------------------------------

def _bad(path: str, element: str | None, message: str) -> SchemaError:
    return SchemaError(message, path=path, element=element, fix=FIX)


def _describe(value) -> str:
    """A short account of a wrong value: ``3.7``, ``an array of shape (2,)``, ``a str``."""
    if isinstance(value, np.ndarray) and value.shape != ():
        return f"an array of shape {value.shape}"
    text = repr(value.item() if isinstance(value, np.generic) else value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _whole(path: str, name: str, value) -> int:
    """An integer attribute's value (not a bool, a float or an array)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not a whole number")
    return int(value)


def _real(path: str, name: str, value) -> float:
    """A finite real attribute's value."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                     np.floating)):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not a number")
    if not np.isfinite(value):
        raise _bad(path, f"attribute {name}", f"is {value}, not a finite number")
    return float(value)


def _text(path: str, name: str, value) -> str:
    if not isinstance(value, str):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not text")
    return value


def _form(path: str, name: str, dtype: np.dtype, shape: tuple, ndim: int,
          columns: int | None = None) -> None:
    """A dataset's dtype (floating-point), number of axes and (columns) last axis."""
    element = f"dataset {name}"
    if dtype.kind != "f":
        raise _bad(path, element, f"holds {dtype}, not floating-point numbers")
    if len(shape) != ndim:
        raise _bad(path, element, f"has shape {shape}, not {ndim} axes")
    if columns is not None and shape[-1] != columns:
        raise _bad(path, element, f"has shape {shape}, not (rows, {columns})")


def _finite(path: str, name: str, data: np.ndarray) -> None:
    if not np.isfinite(data).all():
        raise _bad(path, f"dataset {name}", "holds NaN or infinite values")


def _check_array(path: str, name: str, data, ndim: int, columns: int | None = None) -> None:
    """An array to write: floating-point, ``ndim`` axes, ``columns`` columns, finite."""
    data = np.asarray(data)
    _form(path, name, data.dtype, data.shape, ndim, columns)
    _finite(path, name, data)


def validate(ck: Checkpoint) -> None:
    """Every element's type and shape, the checks read() makes; raises SchemaError naming
    ``ck.path`` and the element."""
    path = ck.path
    _text(path, "fingerprint", ck.fingerprint)
    for name, value in (("step", ck.step), ("records", ck.records), ("quiet_steps", ck.quiet)):
        _whole(path, name, value)
    _check_array(path, "positions", ck.X, 2, 3)
    if ck.neighbours is not None:
        _check_array(path, "contact_reference", ck.neighbours["reference"], 2, 3)
        _real(path, "contact_margin", ck.neighbours["margin"])
    if ck.lbfgs is not None:
        if sorted(ck.lbfgs) != sorted(LBFGS_KEYS):
            raise _bad(path, "group lbfgs", f"holds {sorted(ck.lbfgs)}, not {list(LBFGS_KEYS)}")
        for key in LBFGS_KEYS:
            _check_array(path, f"lbfgs/{key}", ck.lbfgs[key], LBFGS_AXES[key])
        _lbfgs_shapes(path, ck.lbfgs)
    _positive(path, "damping_scale", ck.damping_scale)


def _lbfgs_shapes(path: str, m: dict) -> None:
    """The L-BFGS arrays agree: s and y (k, n) alike, last_x and last_g (n,) or (0,) alike, and
    n the same in both where there are pairs and a last point (n = 3P is the stage's check)."""
    s, y, x, g = (np.shape(m[key]) for key in LBFGS_KEYS)
    if s != y:
        raise _bad(path, "dataset lbfgs/s", f"has shape {s} and lbfgs/y {y}; both are "
                                            "(pairs, n)")
    if x != g:
        raise _bad(path, "dataset lbfgs/last_x", f"has shape {x} and lbfgs/last_g {g}; both "
                                                 "are (n,) or (0,)")
    if s[0] and x[0] and s[1] != x[0]:
        raise _bad(path, "dataset lbfgs/s", f"has shape {s} and lbfgs/last_x {x}; the pairs "
                                            "and the last point have the same n")


def _positive(path: str, name: str, value) -> float:
    if not (isinstance(value, (float, np.floating)) and np.isfinite(value) and value > 0):
        raise _bad(path, f"attribute {name}", f"is {_describe(value)}, not a finite positive "
                                              "number")
    return float(value)


# ---- reading --------------------------------------------------------------------------------

def _reason(exc: BaseException) -> str:
    """The first line of a library's error, short (HDF5's run over several lines)."""
    text = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return text if len(text) <= 100 else f"{text[:97]}..."


def _attribute(fh: h5py.File, path: str, name: str, required: bool = True):
    """A root attribute's value (None where an optional one is absent)."""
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


def _array(fh: h5py.Group, path: str, name: str, ndim: int,
           columns: int | None = None) -> np.ndarray | None:
    """A finite floating-point dataset of ``ndim`` axes (None where there is none); ``name``
    from the file's root."""
    element = f"dataset {name}"
    try:
        obj = fh.get(name)
        if obj is None:
            return None
        if not isinstance(obj, h5py.Dataset):
            raise _bad(path, element, "is not a dataset")
        _form(path, name, obj.dtype, obj.shape, ndim, columns)
        data = np.asarray(obj[()], np.float64)
    except SchemaError:
        raise
    except Exception as exc:
        raise _bad(path, element, f"cannot be read ({_reason(exc)})") from None
    _finite(path, name, data)
    return data


def _version(fh: h5py.File, path: str) -> None:
    """The file's schema and major version: CHECKPOINT_SCHEMA, CHECKPOINT_MAJOR."""
    schema = _attribute(fh, path, "schema")
    if schema != CHECKPOINT_SCHEMA:
        raise _bad(path, "attribute schema", f"is {_describe(schema)}, not "
                                             f"{CHECKPOINT_SCHEMA!r}")
    version = _text(path, "schema_version", _attribute(fh, path, "schema_version"))
    major = version.split(".")[0]
    if major != str(CHECKPOINT_MAJOR):
        raise _bad(path, "attribute schema_version",
                   f"is {version!r}; this reader reads version {CHECKPOINT_MAJOR}.x "
                   f"({CHECKPOINT_VERSION})")


def read(path: str) -> Checkpoint:
    """The checkpoint at ``path`` with its version and the type and shape of every attribute
    and dataset checked; raises SchemaError naming the file and the element."""
    try:
        fh = h5py.File(path, "r")
    except Exception as exc:
        raise _bad(path, None,
                   f"is not a readable yarn-relax checkpoint ({_reason(exc)})") from None
    with fh:
        _version(fh, path)
        fingerprint = _text(path, "fingerprint", _attribute(fh, path, "fingerprint"))
        step = _whole(path, "step", _attribute(fh, path, "step"))
        records = _whole(path, "records", _attribute(fh, path, "records"))
        quiet = _attribute(fh, path, "quiet_steps", required=False)
        quiet = 0 if quiet is None else _whole(path, "quiet_steps", quiet)
        X = _array(fh, path, "positions", 2, 3)
        if X is None:
            raise _bad(path, "dataset positions", "is missing")
        damping = _attribute(fh, path, "damping_scale", required=False)
        ck = Checkpoint(path, fingerprint, step, records, quiet, X, _read_neighbours(fh, path),
                        _read_lbfgs(fh, path),
                        1.0 if damping is None else _positive(path, "damping_scale", damping))
    return ck


def _read_neighbours(fh: h5py.File, path: str) -> dict | None:
    reference = _array(fh, path, "contact_reference", 2, 3)
    margin = _attribute(fh, path, "contact_margin", required=False)
    if reference is None and margin is None:
        return None
    if reference is None:
        raise _bad(path, "dataset contact_reference", "is missing (contact_margin is there)")
    if margin is None:
        raise _bad(path, "attribute contact_margin", "is missing")
    return {"reference": reference, "margin": _real(path, "contact_margin", margin)}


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
        out[key] = _array(fh, path, f"lbfgs/{key}", LBFGS_AXES[key])
        if out[key] is None:
            raise _bad(path, f"dataset lbfgs/{key}", "is missing")
    _lbfgs_shapes(path, out)
    return out
