"""Convergence histories as netCDF (CF conventions): one variable per quantity along an
unlimited ``iteration`` dimension, readable by xarray, netCDF tools and ParaView."""

from __future__ import annotations

import numpy as np

from stitchmesh.formats.atomic import atomic_path

# name: (units, long name)
HISTORY_VARIABLES = {
    "wall_time": ("s", "wall-clock time since the first step began"),
    "step": ("1", "step number"),
    "residual": ("1", "RMS of the filtered force (forces are dimensionless, lengths in stitch sizes)"),
    "energy": ("1", "total energy of the spring model"),
    "max_motion": ("1", "largest vertex motion in the step, in stitch sizes (course rest lengths)"),
    "max_shape_change": ("1", "largest change of an edge length in the step, in stitch sizes"),
    "cg_iterations": ("1", "conjugate gradient iterations of the step"),
    "cg_residual": ("1", "relative preconditioned residual the conjugate gradient method reached"),
}


def write_history(path: str, history: dict, attributes: dict) -> None:
    """history: name -> (n,) array; attributes: global attributes (str, int or float)."""
    import netCDF4

    with atomic_path(path) as tmp:
        with netCDF4.Dataset(tmp, "w", format="NETCDF4_CLASSIC") as ds:
            ds.Conventions = "CF-1.8"
            for key, value in attributes.items():
                if isinstance(value, bool):
                    value = np.int32(value)
                elif isinstance(value, int):
                    value = np.int32(value)
                setattr(ds, key, value)
            n = len(next(iter(history.values()))) if history else 0
            ds.createDimension("iteration", None)
            for name, (units, long_name) in HISTORY_VARIABLES.items():
                if name not in history:
                    continue
                values = np.asarray(history[name])
                dtype = "i4" if name in ("step", "cg_iterations") else "f8"
                var = ds.createVariable(name, dtype, ("iteration",))
                var.units = units
                var.long_name = long_name
                var[:n] = values.astype(dtype)


def read_history(path: str) -> tuple[dict, dict]:
    import netCDF4

    with netCDF4.Dataset(path) as ds:
        data = {name: np.asarray(ds.variables[name][:]) for name in ds.variables}
        attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
    return data, attrs
