"""Derivatives of the tension with respect to scenario values, through the integrator.

dT(t_k)/dq at every output time comes from forward sensitivities integrated by CVODES (or
IDAS) through CasADi: the integrator carries the directional derivatives of the state along
the named values' seeds, their sensitivity equations formed by CasADi's forward AD of the
model (``GridIntegrator.sensitivities``, :func:`tether_ocp.integrators.oracle.variational_oracle`),
and the tension's gradient in the state and the parameters (CasADi AD of the same symbolic
tension) maps them to dT/dq. Nothing is differenced. Between the outputs (the minimum, the
slack instant) the scenario's own integrator steps, as in its propagation. Whatever
integrator the scenario names, the derivatives are integrated by
:data:`DEFAULT_DERIVATIVE_INTEGRATOR` (the one-step integrators have no derivatives): CVODES
(Adams) because on fig05 and fig07 its four sensitivities cost a quarter to a fifth of
what IDAS's do at the same tolerance.

The minimum of the continuous tension (:func:`tether_ocp.tension.minimum_tension`) is
differentiated by the envelope theorem: at its time t*, either interior (dT/dt = 0) or an
end of the horizon, dT_min/dq = dT(t*)/dq at fixed t*, integrated from the output the
minimum was refined from with that output's sensitivities as seeds. The minimum's time is
good to :data:`~tether_ocp.tension.MINIMUM_TIME_TOL_S`, ample for its value (an error dt
costs T'' dt^2 / 2) but not for its derivative (it costs d^2T/dq dt dt: 3e-4 of dT_min/dalpha
on fig05, where dT/dalpha swings through zero near t*), so t* is first located to
:data:`STATIONARY_TIME_TOL_S` as the zero of dT/dt (the model's tension differentiated along
its dynamics) near the minimum's time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import casadi as ca
import numpy as np

from tether_ocp.tables import write_csv, write_netcdf
from tether_ocp.analysis.values import LIBRATION_VALUES, StudyValues
from tether_ocp.integrators.buffered import BufferedFunction
from tether_ocp.integrators.compiled import DERIVATIVE_FLAGS, all_cached, cached
from tether_ocp.dynamics.base import Scaling, TetherDynamics
from tether_ocp.dynamics.registry import MODELS
from tether_ocp.integrators.base import IntegratorSettings
from tether_ocp.integrators.integration import GridIntegrator, Stepper
from tether_ocp.integrators.oracle import physical_indices
from tether_ocp.scenario import Scenario, ScenarioError
from tether_ocp.simulation import (build_model, first_slack, integrator_settings, output_grid,
                                   require_taut)
from tether_ocp.tension import MINIMUM_TIME_TOL_S, TensionMinimum, minimum_tension

DERIVATIVE_INTEGRATORS = ("cvodes", "idas")
DEFAULT_DERIVATIVE_INTEGRATOR = "cvodes"
DEFAULT_WRT = LIBRATION_VALUES
STATIONARY_TIME_TOL_S = 1e-9
"""Accuracy (s) of the time at which the minimum tension is differentiated."""


@dataclass(frozen=True)
class DirectionalTension:
    """One propagation with k forward sensitivities.

    Attributes
    ----------
    t_s, states, tension_N : output times (n,), s, states (n, n_x) and tension (n,), N.
    derivatives : (n, k) dT(t_k) along each direction, N per unit of the direction.
    minimum : the minimum of the continuous tension.
    minimum_derivatives : (k,) its derivative along each direction.
    steps : integrator steps of the propagation; wall_s : its wall time with the minimum, s.
    advance : the plain step between outputs (for the minimum, the slack instant).
    """

    t_s: np.ndarray
    states: np.ndarray
    tension_N: np.ndarray
    derivatives: np.ndarray
    minimum: TensionMinimum
    minimum_derivatives: np.ndarray
    steps: int
    wall_s: float
    advance: Stepper


class SensitivityPropagator:
    """A scenario's model with its derivative integrators for k directions, built once.

    The derivatives are integrated along one smooth regime: an elastic line's taut one, its
    regime events not located. Up to its first slack that is the line's own run, and beyond
    it the minimum tension is 0 in both: the minimum (what the envelope needs) is exact,
    the series past a slack is not (:func:`tension_sensitivity` refuses the elastic line).

    Parameters
    ----------
    scenario : the scenario (output grid, rtol).
    directions : k, the number of directional derivatives carried.
    integrator : ``"cvodes"`` (Adams) or ``"idas"``.
    model : the scenario's model, if already built.
    """

    def __init__(self, scenario: Scenario, directions: int, *,
                 integrator: str = DEFAULT_DERIVATIVE_INTEGRATOR,
                 model: TetherDynamics | None = None):
        if integrator not in DERIVATIVE_INTEGRATORS:
            raise ValueError(f"derivative integrator {integrator!r}: must be one of "
                             + ", ".join(DERIVATIVE_INTEGRATORS))
        self.directions = directions
        self.model = model if model is not None else build_model(scenario)
        self.settings = IntegratorSettings(integrator, scenario.propagation.rtol_for(integrator),
                                           "adams")
        # between outputs (the minimum, the slack instant) the scenario's own integrator, as
        # in its propagation: fig07's dop853 takes 10 ms for the minimum where CVODES took 13
        self.plain_settings = integrator_settings(scenario, self.model)
        self.grid = output_grid(scenario.propagation.duration_s, scenario.propagation.output_step_s)
        self.cache_hit: bool | None = None
        self._integrators: tuple[GridIntegrator, Stepper, Stepper] | None = None
        self._gradient = _tension_gradient(self.model, directions)
        # the same at every output time, p and dq shared (on NumPy arrays: the DM
        # conversions of fig07's 4321 x 4 seeds took 13 ms of the 50)
        self._series = BufferedFunction(
            self._gradient.map("tension_series", "serial", len(self.grid), [2, 4], []),
            ["t", "x", "p", "dx", "dp"], ["T", "dT"])
        self._physical = physical_indices(self.model)

    def integrators(self, scaling: Scaling) -> tuple[GridIntegrator, Stepper, Stepper]:
        """(grid integrator with sensitivities, plain step, step with sensitivities) for the
        scales of one initial state; built (compiled, cached) on the first call."""
        if self._integrators is None:
            model, settings, k = self.model, self.settings, self.directions
            self._integrators = (GridIntegrator(model, settings, self.grid, scaling, directions=k),
                                 Stepper(model, self.plain_settings, scaling),
                                 Stepper(model, settings, scaling, directions=k))
            self.cache_hit = all_cached([i.build_info for i in self._integrators])
        return tuple(i.with_scaling(scaling) for i in self._integrators)

    def __call__(self, x0: np.ndarray, p: np.ndarray, dx0: np.ndarray,
                 dp: np.ndarray) -> DirectionalTension:
        """Propagate x0 (n_x,) with parameters p along the seeds dx0 (n_x, k), dp (len(p), k)."""
        n = self.model.x.numel()
        dx0 = np.asarray(dx0, dtype=float).reshape(n, -1)
        dp = np.asarray(dp, dtype=float).reshape(p.size, -1)
        grid_run, step, step_run = self.integrators(Scaling.at_initial_state(self.model, x0, p))
        start = time.perf_counter()
        states, sensitivities = grid_run.sensitivities(x0, p, dx0, dp)
        steps = int(grid_run.stats["nsteps"])
        k = dx0.shape[1]
        stacked = np.transpose(sensitivities, (1, 0, 2)).reshape(n, -1)  # output j: cols j k..
        tension, derivatives = self._series({"t": self.grid, "x": states.T, "p": p,
                                             "dx": stacked, "dp": dp[self._physical]})
        tension, derivatives = tension.ravel(), derivatives.reshape(-1, k)
        minimum = minimum_tension(self.model, p, self.grid, states, step, tension)
        t0 = float(self.grid[minimum.start])
        t_min = self._stationary_time(minimum, states[minimum.start], p, step)
        x_min, s_min = step_run.sensitivities(states[minimum.start], p, t0, t_min - t0,
                                              sensitivities[minimum.start], dp)
        minimum_derivatives = np.asarray(
            self._gradient(t_min, x_min, p, s_min, dp[self._physical])[1]).ravel()
        return DirectionalTension(self.grid, states, tension, derivatives, minimum,
                                  minimum_derivatives, steps, time.perf_counter() - start, step)

    def _stationary_time(self, minimum: TensionMinimum, x_start: np.ndarray, p: np.ndarray,
                         step: Stepper) -> float:
        """The time (s) at which the minimum is differentiated: the zero of dT/dt within
        10 MINIMUM_TIME_TOL_S of the minimum's time, or the end of the horizon the minimum
        lies at; the minimum's own time where dT/dt shows neither (a kink, round-off)."""
        from scipy.optimize import brentq  # 0.2-0.45 s to import: by the study only

        t0 = float(self.grid[minimum.start])  # x_start's time, not after the horizon's start
        low = max(minimum.t_s - 10 * MINIMUM_TIME_TOL_S, t0)
        high = min(minimum.t_s + 10 * MINIMUM_TIME_TOL_S, float(self.grid[-1]))
        no_state = np.zeros((self.model.x.numel(), self.directions))
        no_p = np.zeros((len(self._physical), self.directions))

        def rate(t: float) -> float:
            return float(self._gradient(t, step(x_start, p, t0, t - t0), p, no_state, no_p)[2])

        at_low, at_high = rate(low), rate(high)
        if at_low < 0.0 < at_high:
            return brentq(rate, low, high, xtol=STATIONARY_TIME_TOL_S)
        if at_high <= 0.0 and high == self.grid[-1]:
            return high
        if at_low >= 0.0 and low == self.grid[0]:
            return low
        return minimum.t_s


def require_rigid(scenario: Scenario) -> None:
    """ScenarioError unless the scenario's tether ends at slack (the rigid line): the
    derivatives are integrated along one smooth regime, and the slack and retaut events of a
    line that carries on would need the derivatives' jumps there, which are not provided."""
    if not MODELS[scenario.tether.model].slack_is_terminal:
        raise ScenarioError(
            f"{scenario.source}: derivatives through the {scenario.tether.model} line's slack "
            "and retaut events are not provided: use [tether] model = \"rigid\" for the "
            "sensitivities, or difference runs of the elastic line")


def _tension_gradient(model: TetherDynamics, directions: int) -> ca.Function:
    """(t, x, p, dx (n_x, k), dq (m, k)) -> (T, dT (1, k) = dT/dx dx + dT/dq dq, dT/dt along
    the dynamics), q the m physical parameters (a study varies no environment data),
    compiled and cached like the integrators (fig07: 0.5 s a propagation in the virtual
    machine). The gradient by one reverse sweep, times the seeds, and without the
    environment's ~370 parameters: fig07's 23 400 instructions instead of 94 700 for the
    Jacobians in forward mode (0.1 s to convert at 4321 outputs, 0.16 s to evaluate)."""
    t, x, p, tension = model.t, model.x, model.params.symbol, model.tension_expr
    physical = ca.vertcat(*[model.params.symbols[name] for name in model.params.physical_names])
    n = x.numel()
    dx, dp = ca.SX.sym("dx", n, directions), ca.SX.sym("dp", physical.numel(), directions)
    gradient = ca.jacobian(tension, ca.vertcat(t, x, physical))  # one reverse sweep
    outputs = [tension, ca.mtimes(gradient[:, 1:], ca.vertcat(dx, dp)),
               gradient[0] + ca.mtimes(gradient[:, 1:n + 1], model.ode_expr)]
    names = (["t", "x", "p", "dx", "dp"], ["T", "dT", "dT_dt"])
    symbolic = ca.Function(f"tension_gradient{directions}", [t, x, p, dx, dp], outputs, *names)
    function, _ = cached(symbolic.name(), model.identity(symbolic), lambda jit: ca.Function(
        symbolic.name(), [t, x, p, dx, dp], outputs, *names, jit), DERIVATIVE_FLAGS)
    return function


@dataclass
class TensionSensitivity:
    """dT/dq at the output times and the derivative of the minimum tension.

    Attributes
    ----------
    t_s, tension_N : output times (n,), s, and the tension there (n,), N.
    wrt : the named scenario values q; units : name -> the unit of q.
    derivatives : name -> (n,) dT(t_k)/dq, N per unit of q (per degree for the angles,
        per rad/s for the rates, per kg for a mass, per m for the length).
    minimum : the minimum of the continuous tension (time, value, state).
    minimum_derivatives : name -> dT_min/dq.
    slack_t_s : first time the tension reaches zero, s, or None (the rigid model carries
        on: later derivatives are the rigid model's).
    info : scenario, integrator, rtol, steps, wall_s (integration and minimum), build_s,
        cache_hit.
    """

    t_s: np.ndarray
    tension_N: np.ndarray
    wrt: tuple[str, ...]
    units: dict[str, str]
    derivatives: dict[str, np.ndarray]
    minimum: TensionMinimum
    minimum_derivatives: dict[str, float]
    slack_t_s: float | None
    info: dict[str, Any] = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        """The output table: ``t_s, tension_N`` then ``dT_d<name>`` for each named value."""
        return {"t_s": self.t_s, "tension_N": self.tension_N,
                **{f"dT_d{name}": self.derivatives[name] for name in self.wrt}}

    def to_csv(self, path: str | PathLike) -> None:
        write_csv(path, self.columns())

    def to_netcdf(self, path: str | PathLike) -> None:
        units = {"t_s": "s", "tension_N": "N",
                 **{f"dT_d{name}": f"N per {self.units[name]}" for name in self.wrt}}
        write_netcdf(path, self.columns(), units, {"summary": self.summary()})

    def summary(self) -> dict[str, Any]:
        """Key figures as a JSON-ready dict."""
        return {
            "scenario": self.info.get("scenario"),
            "wrt": list(self.wrt),
            "tension_min_N": self.minimum.tension_N,
            "tension_min_t_s": self.minimum.t_s,
            **{f"dTmin_d{name}": value for name, value in self.minimum_derivatives.items()},
            **{f"dT_d{name}_max_abs": float(np.max(np.abs(values)))
               for name, values in self.derivatives.items()},
            "slack_t_s": self.slack_t_s,
            **{k: v for k, v in self.info.items() if k != "scenario"},
        }


def tension_sensitivity(scenario: Scenario, wrt: Sequence[str] = DEFAULT_WRT, *,
                        integrator: str = DEFAULT_DERIVATIVE_INTEGRATOR,
                        progress: Callable[[str], None] | None = None) -> TensionSensitivity:
    """Derivatives of the tension with respect to scenario values, by forward sensitivities.

    Parameters
    ----------
    scenario : the scenario; its output grid and rtol are used.
    wrt : scenario values q to differentiate with respect to: the initial libration
        (``alpha_deg``, ``beta_deg`` per degree, ``alpha_dot_rad_s``, ``beta_dot_rad_s``
        per rad/s) and any parameter of the model (``m1_kg``, ``m2_kg``, ``length_m``,
        ``area1_m2``, ``cd1``, ...).
    integrator : ``"cvodes"`` (default) or ``"idas"``, whatever the scenario names.
    progress : optional callback receiving one-line progress messages.

    Returns
    -------
    TensionSensitivity

    Raises
    ------
    ValueError : a name the scenario's model does not have.
    tether_ocp.ScenarioError : the scenario's tether is not the rigid line.
    tether_ocp.SlackTetherError : the tether is slack at the initial state.
    """
    say = progress or (lambda message: None)
    start = time.perf_counter()
    require_rigid(scenario)
    model = build_model(scenario)
    values = StudyValues(scenario, model)
    wrt = values.require(wrt)
    x0, p, dx0, dp = values.linearised(wrt)
    require_taut(scenario, model, x0, p)  # before the derivative Functions are compiled
    propagator = SensitivityPropagator(scenario, len(wrt), integrator=integrator, model=model)
    say(f"{scenario.name}: {len(wrt)} forward sensitivities with {integrator} rtol "
        f"{propagator.settings.rtol:g}, {len(propagator.grid)} outputs")
    run = propagator(x0, p, dx0, dp)
    slack = first_slack(propagator.model, run.advance, run.t_s, run.states, p, run.tension_N)
    return TensionSensitivity(
        t_s=run.t_s, tension_N=run.tension_N, wrt=wrt,
        units={name: values.parameter(name).unit
               for name in wrt},
        derivatives={name: run.derivatives[:, j] for j, name in enumerate(wrt)},
        minimum=run.minimum,
        minimum_derivatives={name: float(run.minimum_derivatives[j])
                             for j, name in enumerate(wrt)},
        slack_t_s=None if slack is None else slack[0],
        info={"scenario": scenario.name, "integrator": integrator,
              "rtol": propagator.settings.rtol, "steps": run.steps, "wall_s": run.wall_s,
              "build_s": time.perf_counter() - start - run.wall_s,
              "cache_hit": propagator.cache_hit},
    )
