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
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from stitchmesh.errors import SchemaError

DIMENSION = "iteration"
FORMAT = "NETCDF3_64BIT_OFFSET"
DTYPES = {"f8": np.float64, "i4": np.int32}


def partial_path(path: str) -> str:
    """``run-history.nc`` -> ``run-history.partial.nc``: where a run's history grows."""
    stem, ext = os.path.splitext(path)
    return f"{stem}.partial{ext or '.nc'}"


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
    attributes (str, int, float, bool); resume: continue an existing partial file (its
    variables must be the same), else start a new one.
    """

    def __init__(self, path: str, variables: Mapping, attributes: Mapping | None = None, *,
                 resume: bool = False) -> None:
        import netCDF4

        self.path, self.partial = path, partial_path(path)
        self.fields = _variable_fields(variables)
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        if resume and os.path.exists(self.partial):
            self.ds = netCDF4.Dataset(self.partial, "a")
            missing = set(self.fields) - set(self.ds.variables)
            if missing:
                self.ds.close()
                raise SchemaError(f"the history to resume has no variable {sorted(missing)[0]!r}",
                                  path=self.partial, fix="start the run afresh (without resume)")
        else:
            self.ds = netCDF4.Dataset(self.partial, "w", format=FORMAT)
            self.ds.Conventions = "CF-1.8"
            self.ds.createDimension(DIMENSION, None)
            for name, (units, long_name, dtype) in self.fields.items():
                var = self.ds.createVariable(name, dtype, (DIMENSION,))
                var.units = units
                var.long_name = long_name
        for key, value in (attributes or {}).items():
            self.ds.setncattr(key, _attribute(value))
        self.ds.sync()

    def __len__(self) -> int:
        return len(self.ds.dimensions[DIMENSION])

    def last(self) -> dict:
        """The last record written (empty when there is none): what a resumed run starts from."""
        n = len(self)
        return {name: self.ds.variables[name][n - 1].item() for name in self.fields} if n else {}

    def truncate(self, records: int) -> None:
        """Keep the first ``records`` records (those a resumed run's checkpoint has): the
        classic format cannot shrink its record dimension, so the partial file is rewritten."""
        import netCDF4

        if records >= len(self):
            return
        attrs = {k: self.ds.getncattr(k) for k in self.ds.ncattrs()}
        data = {name: np.asarray(self.ds.variables[name][:records]) for name in self.fields}
        self.ds.close()
        os.remove(self.partial)
        self.ds = netCDF4.Dataset(self.partial, "w", format=FORMAT)
        for key, value in attrs.items():
            self.ds.setncattr(key, value)
        self.ds.createDimension(DIMENSION, None)
        for name, (units, long_name, dtype) in self.fields.items():
            var = self.ds.createVariable(name, dtype, (DIMENSION,))
            var.units = units
            var.long_name = long_name
            var[:] = data[name]
        self.ds.sync()

    def append(self, record: Mapping) -> None:
        """Write one record (name -> number; a variable left out is stored as its fill value)
        and flush it to disk."""
        n = len(self)
        for name, value in record.items():
            if name not in self.fields:
                raise KeyError(f"{name!r} is not a declared history variable")
            self.ds.variables[name][n] = DTYPES[self.fields[name][2]](value)
        self.ds.sync()

    def commit(self, attributes: Mapping | None = None) -> str:
        """Set the final attributes, close, and move the file to its final name."""
        for key, value in (attributes or {}).items():
            self.ds.setncattr(key, _attribute(value))
        self.ds.close()
        os.replace(self.partial, self.path)
        return self.path

    def close(self) -> None:
        """Close without committing: the partial file stays (an interrupted or failed run)."""
        if self.ds.isopen():
            self.ds.close()

    def discard(self) -> None:
        """Close and remove the partial file (a run that failed before its first step)."""
        self.close()
        if os.path.exists(self.partial):
            os.remove(self.partial)

    def __enter__(self) -> HistoryWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_history(path: str) -> tuple[dict, dict]:
    """(name -> (n,) array, global attributes) of a history file."""
    import netCDF4

    with netCDF4.Dataset(path) as ds:
        data = {name: np.asarray(ds.variables[name][:]) for name in ds.variables}
        attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
    return data, attrs
