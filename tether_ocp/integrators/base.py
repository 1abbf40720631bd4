"""What every integrator of the package shares: its settings, what a built one does, and how
its failures reach the user.

An integrator is a :class:`~tether_ocp.integrators.registry.Method` (one module each,
registered in :data:`tether_ocp.integrators.registry.METHODS`); built for a model, a grid of
normalised output times tau_j and k forward sensitivities, it is a :class:`Built`, which
integrates the scaled variables y = x / s (:class:`~tether_ocp.dynamics.base.Scaling`) from
t0 over h, its outputs at t0 + h tau_j.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import Scaling


class IntegrationError(RuntimeError):
    """The integration failed (too much work, step size underflow, ...)."""


class UnsupportedModelError(ValueError):
    """The integrator cannot integrate this model (the message says why)."""


CVODES_METHODS = ("adams", "bdf")
DEFAULT_RTOL = 3e-13
"""Relative tolerance of IDAS and CVODES when none is named (they agree on fig05 with
margin), and of :class:`IntegratorSettings` made without one."""


@dataclass(frozen=True)
class IntegratorSettings:
    """Choice and tolerances of the integrator.

    Parameters
    ----------
    method : a name of :data:`~tether_ocp.integrators.registry.METHODS` (``"idas"``,
        ``"cvodes"``, ``"dop853"``, ``"taylor"``).
    rtol : relative tolerance; the absolute tolerance is rtol times each state's scale.
    cvodes_method : ``"adams"`` or ``"bdf"`` (CVODES only).
    max_num_steps : step limit per output interval (SUNDIALS); for the one-step methods,
        the limit on step attempts of one whole integration is 100 times this.
    """

    method: str = "idas"
    rtol: float = DEFAULT_RTOL
    cvodes_method: str = "adams"
    max_num_steps: int = 100_000

    def __post_init__(self):
        from tether_ocp.integrators.registry import METHODS  # the registry builds on this

        if self.method not in METHODS:
            raise ValueError(f"unknown integrator {self.method!r}; valid: {', '.join(METHODS)}")
        if self.cvodes_method not in CVODES_METHODS:
            raise ValueError(
                f"unknown cvodes_method {self.cvodes_method!r}; valid: {', '.join(CVODES_METHODS)}"
            )
        if not 0 < self.rtol < 1:
            raise ValueError(f"rtol = {self.rtol} must be in (0, 1)")


class Built(Protocol):
    """An integrator built for one model, grid of normalised times and sensitivity count.

    ``states`` arrays are in SI units; ``scaling`` gives the run's state scales (parameters
    of the built integrator: another initial state rebuilds nothing)."""

    def stats(self) -> dict:
        """Statistics of the last run (``nsteps``, ...)."""
        ...

    def advance(self, x0: np.ndarray, p: np.ndarray, scaling: Scaling, t0: float,
                h: float) -> np.ndarray:
        """The states (m, n) at t0 + h tau_j, j = 1..m, from x0 (n,) at t0."""
        ...

    def sensitivities(self, x0: np.ndarray, p: np.ndarray, scaling: Scaling, t0: float,
                      h: float, dx0: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The states (m, n) and their derivatives (m, n, k) along the seed columns
        dx0 (n, k), dp (len(p), k)."""
        ...

    def symbolic(self, x0: ca.MX, p: ca.MX, scaling: Scaling, t0: float, h: float) -> ca.MX:
        """The states (n, m) as a differentiable MX expression of x0 and p."""
        ...


@dataclass(frozen=True)
class Method:
    """An integrator the package offers (one module each, registered by name in
    :data:`tether_ocp.integrators.registry.METHODS`).

    name : its name (``[propagation] integrator``).
    build : (model, settings, times, directions, derivatives) -> (Built, BuildInfo): the
        integrator with outputs at the normalised ``times`` (tau in (0, 1] of a step, or the
        absolute grid with t0 = 0, h = 1), ``directions`` forward sensitivities,
        differentiable through CasADi if ``derivatives``.
    default_rtol : the rtol it runs at when a scenario names none.
    rtol_floor : the tightest rtol it integrates at.
    one_step : a compiled one-step method: uniform output grids only, numerical only.
    derivatives : it gives forward sensitivities and CasADi derivatives.
    description : one line.
    check : (model, settings) -> None, raising UnsupportedModelError if it cannot integrate
        the model (answered before any build).
    """

    name: str
    build: Callable
    default_rtol: float
    rtol_floor: float
    one_step: bool
    derivatives: bool
    description: str
    check: Callable | None = None


def numeric(function, *args) -> np.ndarray:
    """A numerical call whose failure (CasADi's RuntimeError) becomes IntegrationError with
    the failing solver's own line."""
    try:
        return np.asarray(function(*args))
    except RuntimeError as err:
        raise IntegrationError(_reason(str(err))) from None


def _reason(message: str) -> str:
    from tether_ocp.integrators.registry import METHODS

    for line in message.splitlines():
        if "IDA_ERR_FAIL" in line or "CV_ERR_FAILURE" in line:
            return (f"integration failed: {line.strip()}: the error test failed repeatedly or "
                    "the step fell to its minimum; loosen [propagation] rtol or choose "
                    "another [propagation] integrator")
        if "IDA_" in line or "CV_" in line or line.startswith(tuple(f"{m}:" for m in METHODS)):
            return f"integration failed: {line.strip()}"
    return "integration failed: " + message.strip().splitlines()[-1]
