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
    tabulated : environment data fitted or read for the run (the Chebyshev series of the
        ephemeris and of the Earth orientation), a parameter so that one compiled model
        serves every span and epoch, not a physical value to vary in a study.
    """

    name: str
    nominal: float
    unit: str
    description: str = ""
    tabulated: bool = False


class ParameterSet:
    """An ordered, duplicate-free collection of parameters with a symbolic vector.

    The same parameter may be declared by several model parts (for instance the
    Earth's GM by the gravity acting on each satellite); it is kept once, and
    two declarations of one name with different nominal values are an error.
    """

    def __init__(self, parameters: Iterable[Parameter],
                 symbols: Mapping[str, ca.SX] | None = None):
        """``symbols``: the scalar SX symbol of parameters whose expressions exist already
        (environment data, see :class:`tether_ocp.environment.chebyshev.PiecewiseChebyshev`);
        the others get new ones."""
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
        given = dict(symbols or {})
        fresh = ca.vertsplit(ca.SX.sym("p", len(self.parameters)), 1)  # one call, not one each
        self.symbol = ca.vertcat(ca.SX(0, 1), *[given.get(par.name, fresh[i])
                                             for i, par in enumerate(self.parameters)])
        self.symbols: dict[str, ca.SX] = dict(zip(self.names, ca.vertsplit(self.symbol, 1)))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(par.name for par in self.parameters)

    @property
    def physical_names(self) -> tuple[str, ...]:
        """The names of the parameters that are not tabulated environment data."""
        return tuple(par.name for par in self.parameters if not par.tabulated)

    def values(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric parameter vector: nominal values, replaced by ``overrides``."""
        overrides = dict(overrides or {})
        unknown = set(overrides) - set(self.names)
        if unknown:
            raise KeyError(
                f"unknown parameter(s) {sorted(unknown)}; valid: {', '.join(self.names)}"
            )
        return np.array([float(overrides.get(par.name, par.nominal)) for par in self.parameters])
