"""The integrators by name: one line each. A new integrator is a module that defines its
:class:`~tether_ocp.integrators.base.Method` and a line here."""

from __future__ import annotations

from tether_ocp.integrators.base import Method
from tether_ocp.integrators.one_step import DOP853, TAYLOR
from tether_ocp.integrators.sundials import CVODES, IDAS

METHODS: dict[str, Method] = {method.name: method for method in (
    IDAS,
    CVODES,
    DOP853,
    TAYLOR,
)}

AUTO = "auto"
"""The scenario's default integrator: the most accurate per unit of time
(:func:`tether_ocp.integrators.integration.auto_method`)."""


def default_rtol(name: str) -> float:
    """The rtol integrator ``name`` (or ``"auto"``, which picks a one-step method where it
    can) runs at when none is named."""
    return METHODS["dop853" if name == AUTO else name].default_rtol


def rtol_floor(name: str) -> float:
    """The tightest rtol integrator ``name`` (or ``"auto"``) integrates at."""
    return METHODS["dop853" if name == AUTO else name].rtol_floor
