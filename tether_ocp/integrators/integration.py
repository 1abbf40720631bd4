"""Integration of a tether model over an output grid or a step, by any registered method.

:class:`GridIntegrator` integrates from t = 0 over a fixed output grid, :class:`Stepper` from
any t0 over any h; both are made of a :class:`~tether_ocp.integrators.base.Built` integrator
of the method the settings name (:data:`~tether_ocp.integrators.registry.METHODS`: SUNDIALS'
IDAS and CVODES, the compiled DOP853 and Taylor methods). Every method integrates the
nondimensional states y = x / s with a scale s per component
(:meth:`~tether_ocp.dynamics.base.TetherDynamics.state_scales`: the state mixes 7e6 m
positions with a 10 m tether) and atol = rtol on y; the scales are parameters of the built
integrator, so a compiled integrator serves any initial state.
"""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import Scaling, TetherDynamics
from tether_ocp.integrators.base import IntegratorSettings, UnsupportedModelError
from tether_ocp.integrators.registry import METHODS


class GridIntegrator:
    """Integrates the model from t = 0 over a fixed output grid.

    Parameters
    ----------
    model, settings : the model and the integrator choice.
    grid : output times (s), starting at 0 (uniformly spaced for the one-step methods).
    scaling : variable scales, usually ``Scaling.at_initial_state``.
    directions : number k of forward sensitivities it carries (IDAS and CVODES); such an
        integrator is called through :meth:`sensitivities`.
    """

    def __init__(self, model: TetherDynamics, settings: IntegratorSettings,
                 grid: np.ndarray, scaling: Scaling, directions: int = 0):
        self.grid = np.asarray(grid, dtype=float)
        self._integrator, self.build_info = build(model, settings, list(self.grid[1:]),
                                                  directions)
        self._scaling = scaling
        self.stats: dict = {}

    def with_scaling(self, scaling: Scaling) -> "GridIntegrator":
        """The same compiled integrator for the scales of another initial state (they are
        parameters of it): nothing is built."""
        twin = copy.copy(self)
        twin._scaling, twin.stats = scaling, {}
        return twin

    def __call__(self, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States (len(grid), n) in SI units; raises IntegrationError on failure."""
        x0 = np.asarray(x0, dtype=float).ravel()
        states = np.vstack([x0, self._integrator.advance(x0, p, self._scaling, 0.0, 1.0)])
        self.stats = self._integrator.stats()
        return states

    def sensitivities(self, x0: np.ndarray, p: np.ndarray, dx0: np.ndarray,
                      dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (len(grid), n) and their derivatives (len(grid), n, k) along the k
        directions whose seeds are the columns of dx0 (n, k) and dp (len(p), k), in SI
        units per unit of each direction."""
        x0 = np.asarray(x0, dtype=float).ravel()
        states, derivatives = self._integrator.sensitivities(x0, p, self._scaling, 0.0, 1.0,
                                                             dx0, dp)
        self.stats = self._integrator.stats()
        return (np.vstack([x0, states]),
                np.concatenate([np.asarray(dx0, dtype=float).reshape(1, x0.size, -1),
                                derivatives]))


class Stepper:
    """Advances a state from any time t0 by any h (s) with the same settings.

    With ``outputs`` = K > 1 a step also returns the K - 1 intermediate states at
    t0 + h j/K. Called with numbers it integrates; :meth:`symbolic` builds the same
    step as a CasADi expression (MX) that can be chained and differentiated
    (SUNDIALS integrators only). Built with ``directions`` = k it carries k forward
    sensitivities instead (see :meth:`sensitivities`).
    """

    def __init__(self, model: TetherDynamics, settings: IntegratorSettings, scaling: Scaling,
                 outputs: int = 1, directions: int = 0):
        self._grid = [j / outputs for j in range(1, outputs + 1)]
        self._integrator, self.build_info = build(model, settings, self._grid, directions)
        self._model, self._scaling, self._settings = model, scaling, settings
        self._differentiable = None

    def with_scaling(self, scaling: Scaling) -> "Stepper":
        """The same compiled step for the scales of another initial state: nothing is built."""
        twin = copy.copy(self)
        twin._scaling = scaling
        return twin

    @property
    def stats(self) -> dict:
        """Statistics of the last numerical step."""
        return self._integrator.stats()

    @property
    def times(self) -> np.ndarray:
        """(K,) the normalised times j/K of its outputs."""
        return np.asarray(self._grid)

    def __call__(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float) -> np.ndarray:
        """State (n,) at t0 + h (s)."""
        return self.outputs(x0, p, t0, h)[-1]

    def outputs(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float) -> np.ndarray:
        """States (K, n) at t0 + h j/K, j = 1..K."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if h == 0.0:
            return x0[None, :]
        return self._integrator.advance(x0, p, self._scaling, t0, h)

    def symbolic(self, x0: ca.MX, p: ca.MX, t0: float, h: float) -> ca.MX:
        """The state at t0 + h as an MX expression of x0 and p, differentiable: made around
        the oracle with the exact forward derivative (the step's Newton matrix is an
        approximation no derivative may use, see :mod:`tether_ocp.integrators.oracle`)."""
        if self._differentiable is None:
            self._differentiable = build(self._model, self._settings, self._grid,
                                         derivatives=True)[0]
        return self._differentiable.symbolic(x0, p, self._scaling, t0, h)[:, -1]

    def sensitivities(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float,
                      dx0: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state (n,) at t0 + h (s) and its derivatives (n, k) along the directions
        with seeds dx0 (n, k), dp (len(p), k) (see :meth:`GridIntegrator.sensitivities`)."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if h == 0.0:
            return x0, np.asarray(dx0, dtype=float).reshape(x0.size, -1)
        states, derivatives = self._integrator.sensitivities(x0, p, self._scaling, t0, h,
                                                             dx0, dp)
        return states[-1], derivatives[-1]


def build(model: TetherDynamics, settings: IntegratorSettings, times: list[float],
          directions: int = 0, derivatives: bool = False):
    """The settings' method built for the model with outputs at the normalised ``times``
    (see :class:`~tether_ocp.integrators.base.Method`): (Built, BuildInfo)."""
    return METHODS[settings.method].build(model, settings, times, directions, derivatives)


def auto_method(model: TetherDynamics) -> str:
    """The integrator ``"auto"`` stands for on ``model``: ``"taylor"`` for central gravity
    alone with a Taylor recurrence for every operation (point mass; a smooth length profile),
    ``"dop853"`` otherwise.

    Measured over 12 h (README, "Choosing an integrator"; medians over 32 ulp-perturbed
    runs): on fig05 taylor at 1e-14 has a tension error of 1.6e-11 in 4 ms where IDAS at
    3e-13 has 1.7e-7 in 150 ms; on fig07 dop853 at 1e-14 has 8.8e-12 and 1.4 um (centre of
    mass) in 82 ms where IDAS has 1.4e-9 and 5.4 cm in 131 ms. On the elastic line over one
    orbit (benchmarks/elastic_integrators.py) taylor at 1e-12 is the only method within 1e-9
    of the tension on slack_snap_elastic, in 0.98 s. Taylor is kept to central
    gravity because its recurrences cost order^2 per operation: on a geopotential the
    dop853 step is the cheaper one. IDAS and CVODES remain the integrators of derivatives
    through the propagation, named explicitly.
    """
    if not model.central_forces_only:
        return "dop853"
    try:
        check_supported(model, IntegratorSettings("taylor"))
    except UnsupportedModelError:
        return "dop853"
    return "taylor"


def check_supported(model: TetherDynamics, settings: IntegratorSettings) -> None:
    """Raise UnsupportedModelError (a ValueError saying why) if the settings' method cannot
    integrate the model (its ``check``), before anything is built."""
    check = METHODS[settings.method].check
    if check is not None:
        check(model, settings)
