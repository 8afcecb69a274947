"""Run histories as netCDF (CF conventions): one variable per quantity along an unlimited
``iteration`` dimension, readable by xarray, netCDF tools and ParaView.

Any stage's history: the stage declares its variables (name -> units, long name, dtype), and a
:class:`HistoryWriter` appends one record per step and flushes it to disk, so a run that is
interrupted keeps its history so far. While the run goes on the file is
``<stem>.partial.nc``; :meth:`HistoryWriter.commit` renames it to its final name when the run
has written its output, so a finished history never stands beside another run's output. A
resumed run reopens the partial file and continues it (``resume=True``).

The files are netCDF classic (64-bit offset): records are appended in place and the record
count in the header is rewritten on every flush, so a killed writer leaves a readable file that
holds every record flushed before it died (an HDF5-based netCDF-4 file can be left unreadable).
A partial file that was truncated or garbled all the same is refused whole
(:func:`check_partial`, which :class:`HistoryWriter` runs before it continues one), never read
as zeros. A full disk ends the writer with "no space left on device: <partial file>" (exit 2),
its partial file removed.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator, Mapping

import numpy as np

from stitchmesh.errors import SchemaError, StitchMeshError

DIMENSION = "iteration"
FORMAT = "NETCDF3_64BIT_OFFSET"
DTYPES = {"f8": np.float64, "i4": np.int32}


def partial_path(path: str) -> str:
    """``run-history.nc`` -> ``run-history.partial.nc``: where a run's history grows."""
    stem, ext = os.path.splitext(path)
    return f"{stem}.partial{ext or '.nc'}"


def no_space(exc: BaseException) -> bool:
    """Whether ``exc`` says the disk is full: an OSError with errno ENOSPC or EDQUOT, or the
    RuntimeError netCDF-C raises from a flush that cannot write."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(exc).lower()
    return isinstance(exc, (OSError, RuntimeError)) and (
        "no space left on device" in text or "disk quota exceeded" in text)


def _failed_header_write(exc: BaseException, path: str) -> bool:
    """Whether ``exc`` is netCDF's complaint that the file is still in define mode while the
    disk of ``path`` is all but full: netCDF4 ignores the error of the header write (enddef)
    that ends each define-mode call, so a full disk there surfaces only at the next call."""
    if not (isinstance(exc, RuntimeError) and "define mode" in str(exc)):
        return False
    stat = os.statvfs(os.path.dirname(os.path.abspath(path)))
    return stat.f_bavail * stat.f_frsize < 1 << 20


def _disk_full(path: str) -> StitchMeshError:
    """``no space left on device: <path>`` (exit 2), as every atomic writer reports it."""
    from stitchmesh.formats.atomic import DiskFullError

    return DiskFullError(path)


def check_partial(path: str, variables: Mapping, records: int = 0,
                  counter: str | None = None) -> int:
    """The record count of the partial history ``path``, which must be whole: a netCDF classic
    file whose every record is complete (read by scipy's strict reader: netCDF-C reads the
    records a truncated file lacks as zeros), holding every declared variable along
    ``iteration`` with its declared type and at least ``records`` records, and, with
    ``counter``, that variable numbering the first ``records`` of them 1, 2, ... Raises
    SchemaError naming the file and what is wrong."""
    from scipy.io import netcdf_file

    fields = _variable_fields(variables)
    fix = "remove it and start the run afresh"
    if not os.path.exists(path):
        raise SchemaError("there is no history to continue", path=path, fix=fix)
    try:
        with netcdf_file(path, "r", mmap=False) as nc:
            found = {name: (var.dimensions, np.dtype(var.data.dtype).newbyteorder("="),
                            np.array(var.data)) for name, var in nc.variables.items()}
    except Exception as exc:            # a damaged file breaks the reader in many ways
        raise SchemaError(f"the history is not a whole netCDF classic file ({type(exc).__name__}"
                          f": {str(exc)[:80]})", path=path, fix=fix) from None
    missing = sorted(set(fields) - set(found))
    if missing:
        raise SchemaError(f"the history has no variable {missing[0]!r}", path=path, fix=fix)
    count = len(found[next(iter(fields))][2])
    for name, (_, _, dtype) in fields.items():
        dims, kind, data = found[name]
        if dims != (DIMENSION,) or kind != np.dtype(DTYPES[dtype]) or len(data) != count:
            raise SchemaError(f"the history's variable {name!r} is not one {dtype} value per "
                              f"{DIMENSION}", path=path, fix=fix)
    if count < records:
        raise SchemaError(f"the history holds {count} records; the checkpoint counts {records}",
                          path=path, fix=fix)
    if counter is not None and records:
        numbers = found[counter][2][:records]
        bad = np.flatnonzero(numbers != np.arange(1, records + 1))
        if len(bad):
            raise SchemaError(f"the history's record {bad[0] + 1} has {counter} "
                              f"{numbers[bad[0]]}, not {bad[0] + 1}", path=path, fix=fix)
    return count


def _attribute(value):
    if isinstance(value, bool):
        return np.int32(value)
    if isinstance(value, (int, np.integer)):
        return np.int32(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    return str(value)


def _variable_fields(variables: Mapping) -> dict[str, tuple[str, str, str]]:
    """name -> (units, long_name, dtype) from HistoryVariable-like objects or tuples."""
    out = {}
    for name, v in variables.items():
        units, long_name, dtype = ((v.units, v.long_name, v.dtype) if hasattr(v, "units")
                                   else (tuple(v) + ("f8",))[:3])
        if dtype not in DTYPES:
            raise ValueError(f"history variable {name}: dtype {dtype!r} is not f8 or i4")
        out[name] = (units, long_name, dtype)
    return out


class HistoryWriter:
    """Appends records to ``partial_path(path)``; ``commit()`` moves it to ``path``.

    variables: name -> HistoryVariable (units, long_name, dtype); attributes: global
    attributes (str, int, float, bool); resume: continue an existing partial file, which must
    be whole (check_partial: every declared variable, every record complete), else start a new
    one. A full disk at any write closes the file, removes it and raises
    ``no space left on device: <partial file>``.
    """

    def __init__(self, path: str, variables: Mapping, attributes: Mapping | None = None, *,
                 resume: bool = False) -> None:
        import netCDF4

        self.path, self.partial = path, partial_path(path)
        self.fields = _variable_fields(variables)
        self.ds = None
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        given = {key: _attribute(value) for key, value in (attributes or {}).items()}
        with self._writing():
            if resume and os.path.exists(self.partial):
                check_partial(self.partial, variables)
                self.ds = netCDF4.Dataset(self.partial, "a")
                for key, value in given.items():
                    self.ds.setncattr(key, value)
                self.ds.sync()
            else:                               # the header written once, by the first flush
                self.ds = _create(self.partial, self.fields,
                                  {"Conventions": "CF-1.8", **given}, {})

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """Turn a full disk inside into DiskFullError, the partial file closed and removed."""
        try:
            yield
        except (OSError, RuntimeError) as exc:
            if not (no_space(exc) or _failed_header_write(exc, self.partial)):
                raise
            self._abandon()
            raise _disk_full(self.partial) from None

    def _abandon(self) -> None:
        """Close without flushing (a flush that failed cannot be retried) and remove the file."""
        if self.ds is not None and self.ds.isopen():
            # Dataset.close() raises on a flush that fails but leaves the handle marked open,
            # and the Dataset's finaliser then closes it again, which crashed the interpreter
            # (netCDF4 1.7, a full tmpfs); _close(False) closes once, ignoring the error
            self.ds._close(False)
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.partial)

    def __len__(self) -> int:
        return len(self.ds.dimensions[DIMENSION])

    def last(self) -> dict:
        """The last record written (empty when there is none): what a resumed run starts from."""
        n = len(self)
        return {name: self.ds.variables[name][n - 1].item() for name in self.fields} if n else {}

    def truncate(self, records: int) -> None:
        """Keep the first ``records`` records (those a resumed run's checkpoint has): the
        classic format cannot shrink its record dimension, so the partial file is rewritten,
        atomically (a run killed meanwhile leaves the longer file, still whole)."""
        import netCDF4

        from stitchmesh.formats.atomic import atomic_path

        if records >= len(self):
            return
        attrs = {k: self.ds.getncattr(k) for k in self.ds.ncattrs()}
        data = {name: np.asarray(self.ds.variables[name][:records]) for name in self.fields}
        with self._writing():
            _close(self.ds)
            try:
                with atomic_path(self.partial) as tmp:
                    _close(_create(tmp, self.fields, attrs, data))
            except StitchMeshError:             # a full disk, reported by atomic_path
                self.ds = None
                self._abandon()
                raise
            self.ds = netCDF4.Dataset(self.partial, "a")

    def append(self, record: Mapping) -> None:
        """Write one record (name -> number; a variable left out is stored as its fill value)
        and flush it to disk."""
        n = len(self)
        for name in record:
            if name not in self.fields:
                raise KeyError(f"{name!r} is not a declared history variable")
        with self._writing():
            for name, value in record.items():
                self.ds.variables[name][n] = DTYPES[self.fields[name][2]](value)
            self.ds.sync()

    def commit(self, attributes: Mapping | None = None) -> str:
        """Set the final attributes, close, and move the file to its final name."""
        with self._writing():
            for key, value in (attributes or {}).items():
                self.ds.setncattr(key, _attribute(value))
            _close(self.ds)
        os.replace(self.partial, self.path)
        return self.path

    def close(self) -> None:
        """Close without committing: the partial file stays (an interrupted or failed run)."""
        if self.ds is not None and self.ds.isopen():
            with self._writing():
                _close(self.ds)

    def discard(self) -> None:
        """Close and remove the partial file (a run that failed before its first step)."""
        self._abandon()

    def __enter__(self) -> HistoryWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _create(path: str, fields: dict, attributes: Mapping, data: Mapping):
    """A new classic netCDF file at ``path`` with the unlimited dimension, the variables
    ``fields`` (their first records ``data``: name -> array) and ``attributes``; left open."""
    import netCDF4

    ds = netCDF4.Dataset(path, "w", format=FORMAT)
    try:
        for key, value in attributes.items():
            ds.setncattr(key, value)
        ds.createDimension(DIMENSION, None)
        for name, (units, long_name, dtype) in fields.items():
            var = ds.createVariable(name, dtype, (DIMENSION,))
            var.units = units
            var.long_name = long_name
            if name in data:
                var[:] = data[name]
        ds.sync()
    except BaseException:
        ds._close(False)                        # see HistoryWriter._abandon
        raise
    return ds


def _close(ds) -> None:
    """Flush, then close: a flush that fails (a full disk) raises with the handle still usable,
    and is then closed once without flushing (Dataset.close() raising would leave it to be
    closed twice, which crashes netCDF4)."""
    try:
        ds.sync()
    except BaseException:
        ds._close(False)
        raise
    ds.close()


def read_history(path: str) -> tuple[dict, dict]:
    """(name -> (n,) array, global attributes) of a history file."""
    import netCDF4

    with netCDF4.Dataset(path) as ds:
        data = {name: np.asarray(ds.variables[name][:]) for name in ds.variables}
        attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
    return data, attrs
