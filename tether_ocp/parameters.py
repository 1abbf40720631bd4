"""Model parameters declared once, drawn on by propagation, sensitivity and optimisation."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Parameter:
    """A named model parameter.

    Parameters
    ----------
    name : identifier used as key in parameter mappings, e.g. ``"m1_kg"``.
    nominal : value used unless a caller overrides it, in ``unit``.
    unit : SI unit of the value.
    description : one line for documentation and error messages.
    """

    name: str
    nominal: float
    unit: str
    description: str = ""


class ParameterSet:
    """An ordered, duplicate-free collection of parameters with a symbolic vector.

    The same parameter may be declared by several model parts (for instance the
    Earth's GM by the gravity acting on each satellite); it is kept once, and
    two declarations of one name with different nominal values are an error.
    """

    def __init__(self, parameters: Iterable[Parameter]):
        unique: dict[str, Parameter] = {}
        for par in parameters:
            known = unique.get(par.name)
            if known is not None and known != par:
                raise ValueError(
                    f"parameter {par.name!r} declared twice with different values: "
                    f"{known} and {par}"
                )
            unique[par.name] = par
        self.parameters: tuple[Parameter, ...] = tuple(unique.values())
        self.symbol = ca.SX.sym("p", len(self.parameters))
        self.symbols: dict[str, ca.SX] = {
            par.name: self.symbol[i] for i, par in enumerate(self.parameters)
        }

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(par.name for par in self.parameters)

    def values(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric parameter vector: nominal values, replaced by ``overrides``."""
        overrides = dict(overrides or {})
        unknown = set(overrides) - set(self.names)
        if unknown:
            raise KeyError(
                f"unknown parameter(s) {sorted(unknown)}; valid: {', '.join(self.names)}"
            )
        return np.array([float(overrides.get(par.name, par.nominal)) for par in self.parameters])
