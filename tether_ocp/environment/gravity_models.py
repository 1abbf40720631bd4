"""Earth gravity field models: fully normalized spherical-harmonic coefficients.

The package ships two models in ``tether_ocp/environment/data`` (one CSV each, columns
``n,m,C,S``, with a ``#`` header that records the model, GM, reference radius,
tide system, maximum degree and the exact source of the numbers):

* ``"GGM01C"``: GRACE Gravity Model 01C (UT/CSR 2003), degree 90, zero-tide,
  the paper's model and the package default;
* ``"EGM96"``: EGM96 (Lemoine et al. 1998) truncated to degree 70, tide-free.

A path to any CSV in the same format may be given instead of a name.
"""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

_PACKAGED = {"GGM01C": "GGM01C.csv", "EGM96": "EGM96.csv"}
"""Model name -> file name in ``tether_ocp/environment/data``."""

GRAVITY_MODELS: tuple[str, ...] = tuple(sorted(_PACKAGED))
"""Names accepted by :func:`load_gravity_model`."""


@dataclass(frozen=True, eq=False)
class GravityModel:
    """A spherical-harmonic gravity field, fully normalized (4 pi) coefficients.

    Parameters
    ----------
    name : short name used in messages, e.g. ``"GGM01C"``.
    gm_m3_s2 : gravitational parameter the coefficients refer to, m^3/s^2.
    radius_m : reference radius the coefficients refer to, m.
    tide_system : permanent-tide convention of C20, e.g. ``"zero-tide"``, ``"tide-free"``.
    max_degree : highest degree N held.
    C, S : (N+1, N+1) arrays, ``C[n, m]`` and ``S[n, m]`` for 0 <= m <= n <= N
        (dimensionless; zero above the diagonal). Stored as read-only copies.
    header : the file's ``#`` header (provenance), empty for models built in code.

    Notes
    -----
    Instances compare and hash by identity (loaded models are cached, so one name
    gives one object); this lets compiled functions be cached per model.
    """

    name: str
    gm_m3_s2: float
    radius_m: float
    tide_system: str
    max_degree: int
    C: np.ndarray
    S: np.ndarray
    header: str = ""

    def __post_init__(self) -> None:
        size = self.max_degree + 1
        if self.max_degree < 0:
            raise ValueError(f"max_degree must be >= 0, got {self.max_degree}")
        if not (self.gm_m3_s2 > 0 and self.radius_m > 0):
            raise ValueError(
                f"{self.name}: GM and radius must be positive, got {self.gm_m3_s2}, {self.radius_m}"
            )
        for label in ("C", "S"):
            array = np.array(getattr(self, label), dtype=float)
            if array.shape != (size, size):
                raise ValueError(
                    f"{self.name}: {label} has shape {array.shape}, expected ({size}, {size}) "
                    f"for max_degree {self.max_degree}"
                )
            if np.any(np.triu(array, 1) != 0.0):
                raise ValueError(f"{self.name}: {label}[n, m] must be zero for m > n")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{self.name}: {label} has non-finite entries")
            array.setflags(write=False)
            object.__setattr__(self, label, array)


def load_gravity_model(name: str | os.PathLike) -> GravityModel:
    """Load a gravity field model shipped with the package, or from a CSV file.

    Parameters
    ----------
    name : a packaged model name (``"GGM01C"``, ``"EGM96"``; case-insensitive) or
        the path of a CSV with columns ``n,m,C,S`` and a ``#`` header giving
        ``GM [m^3/s^2]:``, ``reference radius [m]:``, ``normalization: fully normalized``,
        ``tide system:`` and ``max degree:`` (the format of ``tether_ocp/environment/data``).

    Returns
    -------
    GravityModel
        Cached: loading the same name (or the same resolved path) again returns
        the same object.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones) or a malformed file.
    """
    if isinstance(name, str) and name.upper() in _PACKAGED:
        return _load_packaged(name.upper())
    path = Path(name)
    if path.is_file():
        return _load_path(str(path.resolve()))
    raise ValueError(
        f"unknown gravity model {str(name)!r}: valid names are {', '.join(GRAVITY_MODELS)}, "
        "or give the path of a CSV file with columns n,m,C,S"
    )


@lru_cache(maxsize=None)
def _load_packaged(name: str) -> GravityModel:
    text = (resources.files("tether_ocp.environment") / "data" / _PACKAGED[name]).read_text(encoding="utf-8")
    return _parse(text, name)


@lru_cache(maxsize=None)
def _load_path(path: str) -> GravityModel:
    return _parse(Path(path).read_text(encoding="utf-8"), Path(path).stem)


_HEADER_FIELDS = {  # key: (the header line it comes from, pattern of its value)
    "gm_m3_s2": ("GM [m^3/s^2]:", r"^GM\s*\[m\^3/s\^2\]\s*:\s*(\S+)"),
    "radius_m": ("reference radius [m]:", r"^reference radius\s*\[m\]\s*:\s*(\S+)"),
    "tide_system": ("tide system:", r"^tide system\s*:\s*(\S+)"),
    "max_degree": ("max degree:", r"^max degree\s*:\s*(\d+)"),
    "normalization": ("normalization:", r"^normalization\s*:\s*(.*)$"),
}


def _parse(text: str, name: str) -> GravityModel:
    """Parse the CSV format of ``tether_ocp/environment/data`` (header, then ``n,m,C,S`` rows)."""
    lines = text.splitlines()
    header_lines = [line for line in lines if line.startswith("#")]
    header = "\n".join(header_lines)
    fields = "\n".join(line[1:].strip() for line in header_lines)
    found = {}
    for key, (label, pattern) in _HEADER_FIELDS.items():
        match = re.search(pattern, fields, re.MULTILINE)
        if match is None:
            raise ValueError(f"{name}: the '#' header has no {label!r} line")
        found[key] = match.group(1).strip()
    if "fully normalized" not in found["normalization"]:
        raise ValueError(
            f"{name}: coefficients must be fully normalized, header says {found['normalization']!r}"
        )
    max_degree = int(found["max_degree"])
    size = max_degree + 1
    body = [line for line in lines if line.strip() and not line.startswith("#")]
    columns = next(csv.reader(body[:1]), [])
    if [column.strip() for column in columns] != ["n", "m", "C", "S"]:
        raise ValueError(f"{name}: expected columns n,m,C,S, got {','.join(columns)}")
    # the rows at once (a row at a time in Python took 11 ms for GGM01C's 4186)
    table = (np.loadtxt(body[1:], delimiter=",", ndmin=2) if body[1:] else np.zeros((0, 4)))
    n, m = table[:, 0].astype(int), table[:, 1].astype(int)
    if np.any((n != table[:, 0]) | (m != table[:, 1])):
        raise ValueError(f"{name}: the degrees and orders n, m must be integers")
    outside = np.flatnonzero(~((0 <= m) & (m <= n) & (n <= max_degree)))
    if outside.size:
        k = outside[0]
        raise ValueError(f"{name}: row (n={n[k]}, m={m[k]}) outside 0 <= m <= n <= {max_degree}")
    flat = n * size + m
    repeated = np.ones(flat.size, dtype=bool)
    repeated[np.unique(flat, return_index=True)[1]] = False
    if repeated.any():
        k = np.argmax(repeated)
        raise ValueError(f"{name}: row (n={n[k]}, m={m[k]}) appears twice")
    C, S = np.zeros((size, size)), np.zeros((size, size))
    seen = np.zeros((size, size), dtype=bool)
    C[n, m], S[n, m], seen[n, m] = table[:, 2], table[:, 3], True
    missing = [(int(i), int(j)) for i, j in np.argwhere(np.tril(~seen))]  # by n, then m
    if missing:
        raise ValueError(f"{name}: {len(missing)} coefficient rows missing, first {missing[:3]}")
    return GravityModel(
        name=name,
        gm_m3_s2=float(found["gm_m3_s2"]),
        radius_m=float(found["radius_m"]),
        tide_system=found["tide_system"],
        max_degree=max_degree,
        C=C,
        S=S,
        header=header,
    )
