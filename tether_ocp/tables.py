"""Output tables: named columns of equal length written as CSV or netCDF."""

from __future__ import annotations

import json
from collections.abc import Mapping
from os import PathLike
from typing import Any

import numpy as np


def write_csv(path: str | PathLike, columns: Mapping[str, np.ndarray]) -> None:
    """Write the columns as CSV: a header row of their names, then full-precision rows."""
    np.savetxt(path, np.column_stack([np.asarray(v, dtype=float) for v in columns.values()]),
               delimiter=",", header=",".join(columns), comments="", fmt="%.17g")


def write_netcdf(path: str | PathLike, columns: Mapping[str, np.ndarray],
                 units: Mapping[str, str], attrs: Mapping[str, Any],
                 others: Mapping[str, tuple[str, np.ndarray, str]] | None = None) -> None:
    """Write the columns as netCDF variables along the first column (the coordinate), with
    their ``units``, the variables ``others`` (name -> (dimension, values, units)) along
    dimensions of their own, and the global ``attrs`` (dicts and lists stored as JSON);
    xarray with scipy's netCDF3 writer."""
    import xarray as xr

    names = list(columns)
    dim = names[0]
    data = {name: (dim, np.asarray(columns[name]), {"units": units.get(name, "1")})
            for name in names[1:]}
    data.update({name: (other_dim, np.asarray(values), {"units": unit})
                 for name, (other_dim, values, unit) in (others or {}).items()})
    coords = {dim: (dim, np.asarray(columns[dim]), {"units": units.get(dim, "1")})}
    attrs = {key: json.dumps(value) if isinstance(value, (dict, list)) else value
             for key, value in attrs.items()}
    xr.Dataset(data, coords=coords, attrs=attrs).to_netcdf(path, engine="scipy")
