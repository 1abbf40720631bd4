"""Numerical integration of the model: SUNDIALS through CasADi, and a compiled DOP853.

``idas`` integrates the index-1 DAE (tension as algebraic variable); ``cvodes``
the ODE with the tension eliminated (Adams, like the paper's ode113, or BDF);
``dop853`` the same ODE with Dormand and Prince's explicit 8th-order pair
(:mod:`tether_ocp.integrators.runge_kutta`), ``taylor`` with a Taylor method of order ~20 for
smooth models such as point-mass gravity (:mod:`tether_ocp.integrators.taylor`). These two are
compiled whole, step loop included (:mod:`tether_ocp.integrators.stepping`): the fastest at tight
tolerances, numerical only (no CasADi derivatives through them; use idas or cvodes for
sensitivities).

The integrators control component i to ``rtol |y_i| + atol``. The state mixes 7e6 m
positions with a 10 m tether, so all integrators work on nondimensional states
y = x / s with a scale s per component (position ~|r|, velocity ~|v|, tether ~L,
tether rate ~L max(n, |d'|/L)) and atol = rtol on y. IDAS leaves the tension out
of its error test (``suppress_algebraic``), works on it in units of T0/rtol (see
``_tension_unit``) and computes consistent initial derivatives (``calc_ic``; CasADi
otherwise starts it from xdot = 0 and tight tolerances fail at t = 0). The scales
are parameters of the integrator, so a compiled integrator serves any initial state.
IDAS and CVODES are made around the model's oracle, compiled once per model
(:mod:`tether_ocp.integrators.oracle`), for any output grid and rtol; the one-step
methods take both as inputs of their compiled loop.

Forward sensitivities (IDAS and CVODES only): built with ``directions`` = k, the integrator
carries k directional derivatives of the state along with it (the sensitivity equations,
formed from the model's exact forward derivative, integrated as further states with the
same steps: :func:`~tether_ocp.integrators.oracle.variational_oracle`); see
:func:`_sensitivity_options`.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path

import casadi as ca
import numpy as np

from tether_ocp.integrators.buffered import BufferedFunction
from tether_ocp.integrators.compiled import (HOST_FLAGS, PORTABLE_FLAGS, BuildInfo, cached,
                                             compiled_library, per_model)
from tether_ocp.dynamics.base import Scaling, TetherDynamics
from tether_ocp.integrators import runge_kutta, stepping
from tether_ocp.integrators import taylor as taylor_module
from tether_ocp.integrators.oracle import oracle, physical_indices, variational_oracle
from tether_ocp.integrators.runge_kutta import dop853, dop853_event, transition_step_limit
from tether_ocp.integrators.stepping import OneStepIntegrator, driver_source, event_name
from tether_ocp.integrators.taylor import (UnsupportedModelError, require_recurrences, taylor,
                                           taylor_event, taylor_order)

INTEGRATORS = ("idas", "cvodes", "dop853", "taylor")
ONE_STEP = ("dop853", "taylor")
AUTO = "auto"
"""The scenario's default integrator: the most accurate per unit of time, :func:`auto_method`."""
CVODES_METHODS = ("adams", "bdf")
DEFAULT_RTOL = 3e-13
"""Relative tolerance of IDAS and CVODES when none is named (they agree on fig05 with margin)."""
ONE_STEP_RTOL = 1e-14
"""Relative tolerance of dop853 and taylor when none is named. 12 h against the package's
best reference (dop853 at 1e-15 for fig07, taylor at 1e-16 for fig05), worst of 16 starts a
few ulps apart on both libm paths: dop853 fig07 tension 1.4e-11, centre of mass 3.9 um;
taylor fig05 tension 3.8e-11 (README table)."""


class IntegrationError(RuntimeError):
    """SUNDIALS failed (too much work, step size underflow, ...)."""




@dataclass(frozen=True)
class IntegratorSettings:
    """Choice and tolerances of the integrator.

    Parameters
    ----------
    method : ``"idas"`` (DAE), ``"cvodes"``, ``"dop853"`` or ``"taylor"`` (ODE).
    rtol : relative tolerance; the absolute tolerance is rtol times each state's scale.
    cvodes_method : ``"adams"`` or ``"bdf"`` (CVODES only).
    max_num_steps : step limit per output interval (SUNDIALS); for dop853 and taylor,
        the limit on step attempts of one whole integration is 100 times this.
    """

    method: str = "idas"
    rtol: float = DEFAULT_RTOL
    cvodes_method: str = "adams"
    max_num_steps: int = 100_000

    def __post_init__(self):
        if self.method not in INTEGRATORS:
            raise ValueError(f"unknown integrator {self.method!r}; valid: {', '.join(INTEGRATORS)}")
        if self.cvodes_method not in CVODES_METHODS:
            raise ValueError(
                f"unknown cvodes_method {self.cvodes_method!r}; valid: {', '.join(CVODES_METHODS)}"
            )
        if not 0 < self.rtol < 1:
            raise ValueError(f"rtol = {self.rtol} must be in (0, 1)")


class GridIntegrator:
    """Integrates the model from t = 0 over a fixed output grid.

    Parameters
    ----------
    model, settings : the model and the integrator choice.
    grid : output times (s), starting at 0.
    scaling : variable scales, usually ``Scaling.at_initial_state``.
    directions : number k of forward sensitivities it carries (IDAS and CVODES); such an
        integrator is called through :meth:`sensitivities`.
    """

    def __init__(self, model: TetherDynamics, settings: IntegratorSettings,
                 grid: np.ndarray, scaling: Scaling, directions: int = 0):
        self.grid = np.asarray(grid, dtype=float)
        self._integrator, self.build_info = _build(model, settings, list(self.grid[1:]),
                                                   directions)
        self._model, self._scaling, self._settings = model, scaling, settings
        self.stats: dict = {}
        if isinstance(self._integrator, OneStepIntegrator):
            count = len(self.grid) - 1
            self._step = (self.grid[-1] - self.grid[0]) / count
            uniform = self.grid[0] + self._step * np.arange(count + 1)
            # to rounding: k * 0.1 s is not k times the double nearest 0.1 s
            if not np.allclose(self.grid, uniform, rtol=0, atol=1e-12 * abs(self.grid[-1])):
                raise ValueError(f"{settings.method} needs a uniform output grid")

    def with_scaling(self, scaling: Scaling) -> "GridIntegrator":
        """The same compiled integrator for the scales of another initial state (they are
        parameters of it): nothing is built."""
        twin = copy.copy(self)
        twin._scaling, twin.stats = scaling, {}
        return twin

    def __call__(self, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States (len(grid), n) in SI units; raises IntegrationError on failure."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if isinstance(self._integrator, OneStepIntegrator):
            states = _numeric(_advance_one_step, self._integrator, self._scaling, self._settings,
                              x0, p, self.grid[0], self._step, len(self.grid) - 1,
                              self.grid[-1])
        else:
            states = np.vstack([x0, _numeric(_advance, self._integrator, self._model,
                                             self._scaling, self._settings, ca.DM(x0),
                                             ca.DM(p), (0.0, 1.0)).T])
        self.stats = self._integrator.stats()
        return states

    def sensitivities(self, x0: np.ndarray, p: np.ndarray, dx0: np.ndarray,
                      dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (len(grid), n) and their derivatives (len(grid), n, k) along the k
        directions whose seeds are the columns of dx0 (n, k) and dp (len(p), k), in SI
        units per unit of each direction."""
        x0 = np.asarray(x0, dtype=float).ravel()
        states, derivatives = _sensitivities(
            lambda seeds: _advance(self._integrator, self._model, self._scaling,
                                   self._settings, ca.DM(x0), ca.DM(p), (0.0, 1.0), seeds),
            x0, p, dx0, dp, self._scaling)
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
        self._outputs = outputs
        self._grid = [j / outputs for j in range(1, outputs + 1)]
        self._integrator, self.build_info = _build(model, settings, self._grid, directions)
        self._model, self._scaling, self._settings = model, scaling, settings
        self._differentiable: ca.Function | None = None

    def with_scaling(self, scaling: Scaling) -> "Stepper":
        """The same compiled step for the scales of another initial state: nothing is built."""
        twin = copy.copy(self)
        twin._scaling = scaling
        return twin

    @property
    def stats(self) -> dict:
        """SUNDIALS statistics of the last numerical step."""
        return self._integrator.stats()

    def __call__(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float) -> np.ndarray:
        """State (n,) at t0 + h (s)."""
        return self.outputs(x0, p, t0, h)[-1]

    def outputs(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float) -> np.ndarray:
        """States (K, n) at t0 + h j/K, j = 1..K."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if h == 0.0:
            return x0[None, :]
        if isinstance(self._integrator, OneStepIntegrator):
            return _numeric(_advance_one_step, self._integrator, self._scaling, self._settings,
                            x0, p, t0, h / self._outputs, self._outputs, t0 + h)[1:]
        return _numeric(_advance, self._integrator, self._model, self._scaling,
                        self._settings, ca.DM(x0), ca.DM(p), (t0, h)).T

    def symbolic(self, x0: ca.MX, p: ca.MX, t0: float, h: float) -> ca.MX:
        """The state at t0 + h as an MX expression of x0 and p, differentiable: made around
        the oracle with the exact forward derivative (the step's Newton matrix is an
        approximation no derivative may use, see :mod:`tether_ocp.integrators.oracle`)."""
        if isinstance(self._integrator, OneStepIntegrator):
            raise ValueError(f"{self._settings.method} integrates numerically only: CasADi "
                             "cannot differentiate through it; use integrator 'idas' or "
                             "'cvodes' for derivatives")
        if self._differentiable is None:
            self._differentiable = _build(self._model, self._settings, self._grid,
                                          derivatives=True)[0]
        out = _advance(self._differentiable, self._model, self._scaling, self._settings, x0, p,
                       (t0, h))
        return out[:, -1]

    def sensitivities(self, x0: np.ndarray, p: np.ndarray, t0: float, h: float,
                      dx0: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state (n,) at t0 + h (s) and its derivatives (n, k) along the directions
        with seeds dx0 (n, k), dp (len(p), k) (see :meth:`GridIntegrator.sensitivities`)."""
        x0 = np.asarray(x0, dtype=float).ravel()
        if h == 0.0:
            return x0, np.asarray(dx0, dtype=float).reshape(x0.size, -1)
        states, derivatives = _sensitivities(
            lambda seeds: _advance(self._integrator, self._model, self._scaling,
                                   self._settings, ca.DM(x0), ca.DM(p), (t0, h), seeds),
            x0, p, dx0, dp, self._scaling)
        return states[-1], derivatives[-1]


def _build(model: TetherDynamics, settings: IntegratorSettings, grid: list[float],
           directions: int = 0, derivatives: bool = False
           ) -> tuple[ca.Function | OneStepIntegrator, BuildInfo]:
    """The integrator of ``settings`` on the scaled variables, outputs at the normalised
    times ``grid`` (t = t0 + h tau), with ``directions`` forward sensitivities
    (``derivatives``: differentiable, see :meth:`Stepper.symbolic`).

    IDAS and CVODES are made around the model's oracle, compiled once per model
    (:mod:`tether_ocp.integrators.oracle`): a grid or rtol of its own compiles nothing.
    """
    if settings.method in ONE_STEP:
        if directions:
            raise ValueError(f"{settings.method} integrates numerically only: no forward "
                             "sensitivities; use integrator 'idas' or 'cvodes' for derivatives")
        # The scales are parameters, not constants: one compiled model serves every
        # initial state (Monte Carlo, sensitivities) without a rebuild.
        n = model.x.numel()
        return _build_one_step(model, settings, ca.SX.sym("scales", n + 2), ca.SX.sym("y", n))
    dae, info = (variational_oracle(model, settings.method, directions) if directions
                 else oracle(model, settings.method, derivatives))
    opts = {"reltol": settings.rtol, "abstol": settings.rtol,
            "max_num_steps": settings.max_num_steps}
    if settings.method == "idas" and model.z.numel():
        opts.update({"suppress_algebraic": True, "calc_ic": True})
    else:
        opts.update({"linear_multistep_method": settings.cvodes_method,
                     "nonlinear_solver_iteration": "newton"})
    if directions:
        opts.update(_sensitivity_options(settings, directions))
    start = time.perf_counter()
    integrator = ca.integrator(f"tether_{settings.method}", settings.method, dae, 0.0, grid,
                               opts)
    if not derivatives:  # numerical only: on NumPy arrays
        integrator = BufferedFunction(integrator, ["x0", "p"] + (
            ["z0"] if settings.method == "idas" and model.z.numel() else []), ["xf"])
    return integrator, BuildInfo(info.compiled, info.cache_hit,
                                 info.build_s + time.perf_counter() - start)


def _build_one_step(model: TetherDynamics, settings: IntegratorSettings, scales: ca.SX,
                    y: ca.SX) -> tuple[OneStepIntegrator, BuildInfo]:
    """The compiled step loop of dop853 or taylor on the scaled ODE. rtol and the grid are
    its inputs, so one build serves every output grid and (dop853) every tolerance, (taylor)
    every tolerance of the same order; a model's loop is made once per process (the grid
    integrator and the stepper share it; its key serializes the model, 8 ms for fig07)."""
    dop = settings.method == "dop853"
    order = 8 if dop else taylor_order(settings.rtol)

    def make():
        rhs = _scaled_rhs(model, scales, y)
        guards = [_scaled_step_limit(model, scales, y), _scaled_kinks(model, scales, y)]
        # dop853 not for the host: its fused multiply-adds made fig07 at rtol 1e-13 end with
        # a tension error of 1.9e-9 instead of 1.4e-10 (the perturbations' differences)
        flags = PORTABLE_FLAGS if dop else HOST_FLAGS
        event = (partial(dop853_event, rhs, *guards) if dop
                 else partial(taylor_event, rhs, order))
        # the key: the model, the method and its order, and the code that builds the loop
        key = "\n".join([settings.method, str(order), model.identity(rhs),
                         *(model.identity(g) for g in guards if g is not None),
                         _one_step_code()])
        name = event_name(settings.method)
        library, info = compiled_library(name, key, lambda: [event()], flags,
                                         driver_source(settings.method))
        if library is None:  # the virtual machine: the event, kept in this process by its key
            return (rhs, *cached(name, key, lambda _: event(), flags))
        return rhs, library, info

    rhs, loop, info = per_model(model, ("one step", settings.method, order), make)
    limit = 100 * settings.max_num_steps
    wrap = (partial(dop853, rhs=rhs, max_attempts=limit) if dop
            else partial(taylor, order=order, max_attempts=limit))
    return wrap(loop), info


def default_rtol(method: str) -> float:
    """The rtol ``method`` (one of :data:`INTEGRATORS` or ``"auto"``) runs at when none is
    named: :data:`ONE_STEP_RTOL` for the one-step methods, :data:`DEFAULT_RTOL` for SUNDIALS."""
    return ONE_STEP_RTOL if method in (*ONE_STEP, AUTO) else DEFAULT_RTOL


def rtol_floor(method: str) -> float:
    """The tightest rtol ``method`` (or ``"auto"``) integrates at: 1e-16 for IDAS and CVODES
    (at 1e-17 they stop with IDA_TOO_MUCH_ACC / CV_TOO_MUCH_ACC on fig05), 1e-18 for the
    one-step methods (the benchmarks' tightest; taylor's order, 22 there, grows as -ln rtol,
    and its build time with the square of it)."""
    return 1e-18 if method in (*ONE_STEP, AUTO) else 1e-16


def auto_method(model: TetherDynamics) -> str:
    """The integrator ``"auto"`` stands for on ``model``: ``"taylor"`` for central gravity
    alone with a Taylor recurrence for every operation (point mass; a smooth length profile),
    ``"dop853"`` otherwise.

    Measured over 12 h (README, "Choosing an integrator"; medians over 32 ulp-perturbed
    runs): on fig05 taylor at 1e-14 has a tension error of 1.6e-11 in 4 ms where IDAS at
    3e-13 has 1.7e-7 in 150 ms; on fig07 dop853 at 1e-14 has 7e-12 and 1.6 um (centre of
    mass) in 93 ms where IDAS has 1.4e-9 and 5.4 cm in 131 ms. Taylor
    is kept to central gravity because its recurrences cost order^2 per operation: on a
    geopotential the dop853 step is the cheaper one. IDAS and CVODES remain the integrators
    of derivatives through the propagation, named explicitly.
    """
    if not model.central_forces_only:
        return "dop853"
    try:
        check_supported(model, IntegratorSettings("taylor"))
    except UnsupportedModelError:
        return "dop853"
    return "taylor"


def _sensitivity_options(settings: IntegratorSettings, directions: int) -> dict:
    """Tolerances of the state with ``directions`` forward sensitivities (the system of
    :func:`~tether_ocp.integrators.oracle.variational_oracle`).

    The k sensitivities are k further blocks of the state, in SUNDIALS' error test and
    Newton convergence test, whose RMS norm averages over all 12 (1 + k) components. Each
    direction's seed is normalised to size 1 in scaled units (see :func:`_sensitivities`),
    so its sensitivity is held to rtol relative to the perturbation that seeds it, and the
    tolerances are divided by sqrt(1 + k), so the state alone is held at least as tightly as
    in the propagation.

    Measured on fig05 (3 orbits, rtol 3e-13): CVODES takes 4400 steps for the state and four
    sensitivities against 3159 for the state; seeds of size 1e-8, which leave the
    sensitivities out of both tests, saved 30 % of the steps but left the Newton
    corrections of the sensitivities unconverged (measured with CasADi's ``nfwd``, the same
    system): 0.1-30 % error in the minimum's derivatives, against 1e-7-1e-6 here.
    """
    shrink = math.sqrt(1 + directions)
    return {"reltol": settings.rtol / shrink, "abstol": settings.rtol / shrink}


def _sensitivities(run, x0: np.ndarray, p, dx0, dp, scaling: Scaling
                   ) -> tuple[np.ndarray, np.ndarray]:
    """States (m, n) and derivatives (m, n, k) from ``run(seeds)``, which integrates with
    the seed columns ``seeds`` = (dx0', dp') and returns the SI states (n (1 + k), m),
    rows n d..n d + n - 1 of column j holding output j's state (d = 0) or its derivative
    along direction d.

    Each direction's seed is scaled to size 1 (largest component of the scaled state seed or
    of the parameter seed relative to its value) and the result scaled back.
    """
    p = np.asarray(p, dtype=float).ravel()
    n = x0.size
    dx0 = np.asarray(dx0, dtype=float).reshape(n, -1)
    dp = np.asarray(dp, dtype=float).reshape(p.size, -1)
    relative_to = np.where(p != 0.0, np.abs(p), 1.0)[:, None]
    size = np.maximum(np.max(np.abs(dx0) / scaling.states[:, None], axis=0),
                      np.max(np.abs(dp) / relative_to, axis=0))
    factor = 1.0 / np.where(size > 0.0, size, 1.0)
    out = _numeric(run, (ca.DM(dx0 * factor), ca.DM(dp * factor)))
    blocks = out.reshape(1 + dx0.shape[1], n, -1)
    return blocks[0].T, np.transpose(blocks[1:], (2, 1, 0)) / factor


def check_supported(model: TetherDynamics, settings: IntegratorSettings) -> None:
    """Raise UnsupportedModelError (a ValueError saying why) if the integrator cannot
    integrate the model: taylor needs a Taylor recurrence for every operation of the ODE.
    Building a taylor integrator checks the same; this answers before any build."""
    if settings.method == "taylor":
        require_recurrences(ca.Function("ode", [model.t, model.x, model.params.symbol],
                                        [model.ode_expr]))


@lru_cache(maxsize=1)
def _one_step_code() -> str:
    """The source of the modules that build dop853's and taylor's compiled loops (read once:
    a change to them must not load a stale compiled loop from the cache)."""
    return "".join(Path(module.__file__).read_text() for module in (stepping, runge_kutta,
                                                                    taylor_module))


def _scaled_rhs(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function:
    """rhs(t, y, (p, scales)) = ode(t, s y, p) / s, s = scales[:n]: the ODE on y = x / s."""
    t = ca.SX.sym("t")
    s = scales[:y.numel()]
    ode = ca.substitute(model.ode_expr, ca.vertcat(model.t, model.x), ca.vertcat(t, s * y)) / s
    return ca.Function("rhs", [t, y, ca.vertcat(model.params.symbol, scales)], [ode])


def _scaled_step_limit(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function | None:
    """limit(t, y, (p, scales)), s: :func:`~tether_ocp.integrators.runge_kutta.
    transition_step_limit` of the forces' transitions at (t, x = s y); None if no force has
    one."""
    if model.transition_expr.numel() == 0:
        return None
    t = ca.SX.sym("t")
    argument, rate = ca.substitute([model.transition_expr, model.transition_rate_expr],
                                   [model.t, model.x], [t, scales[:y.numel()] * y])
    return ca.Function("step_limit", [t, y, ca.vertcat(model.params.symbol, scales)],
                       [transition_step_limit(argument, rate)])


def _scaled_kinks(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function | None:
    """kinks(t, y, (p, scales)): ``model.kinks_expr`` at x = s y; None if it is empty."""
    if model.kinks_expr.numel() == 0:
        return None
    t = ca.SX.sym("t")
    kinks = ca.substitute(model.kinks_expr, ca.vertcat(model.t, model.x),
                          ca.vertcat(t, scales[:y.numel()] * y))
    return ca.Function("kinks", [t, y, ca.vertcat(model.params.symbol, scales)], [kinks])


def _advance_one_step(integrator: OneStepIntegrator, scaling: Scaling,
                      settings: IntegratorSettings, x0: np.ndarray, p, t0: float, dt: float,
                      outputs: int, t_end: float) -> np.ndarray:
    """SI states (outputs + 1, n) at t0 + j dt, j = 0..outputs (the last at t_end, the
    first x0 itself)."""
    scales = scaling.for_method(settings.method)
    p_all = np.concatenate((np.asarray(p, dtype=float).ravel(), scales,
                            [_tension_unit(scaling, settings), scaling.constraint]))
    states = integrator(x0 / scales, p_all, settings.rtol, t0, dt, outputs, t_end,
                        with_start=True, unit=scales)
    states[0] = x0
    return states


def _advance(integrator: ca.Function | BufferedFunction, model: TetherDynamics, scaling: Scaling,
             settings: IntegratorSettings, x0, p, timing, seeds=None):
    """Run the scaled integrator from the SI state x0 at t0 (DM or MX arguments).

    ``timing`` is (t0, h): its time is t0 + h tau (a grid integrator's (0, 1)); ``seeds`` =
    (dx0, dp), SI seed columns of an integrator with forward sensitivities (the scales and
    the timing get none, and the algebraic tension's are found by IDAS's consistent
    initialisation).
    """
    scales = ca.DM(scaling.states)
    unit = _tension_unit(scaling, settings)
    fixed = ca.vertcat(scales, unit, scaling.constraint / settings.rtol, *timing)
    args = {"x0": x0 / scales, "p": ca.vertcat(p, fixed)}
    if settings.method == "idas" and model.z.numel():
        args["z0"] = model.tension(timing[0], x0, p) / unit
    if seeds is not None:  # the variational system's state, parameters and tension
        dx0, dp = seeds
        k = dx0.size2()
        physical = physical_indices(model)
        if np.any(np.delete(np.asarray(dp), physical, axis=0)):
            raise ValueError("forward sensitivities seed the physical parameters only ("
                             + ", ".join(model.params.physical_names) + ")")
        args["x0"] = ca.vertcat(args["x0"], ca.vec(dx0 / ca.repmat(scales, 1, k)))
        args["p"] = ca.vertcat(args["p"], ca.vec(dp[physical, :]))
        if "z0" in args:
            args["z0"] = ca.vertcat(args["z0"], ca.DM.zeros(k, 1))
    if isinstance(integrator, BufferedFunction):
        (xf,) = integrator({name: np.asarray(value) for name, value in args.items()})
        return xf * np.tile(scaling.states, xf.shape[0] // scaling.states.size)[:, None]
    xf = integrator(**args)["xf"]
    return xf * ca.repmat(scales, 1, xf.size2())


def _tension_unit(scaling: Scaling, settings: IntegratorSettings) -> float:
    """The tension (N) that IDAS's algebraic variable 1 stands for: T_scale / rtol.

    With a scalar abstol = rtol on a variable of size rtol, IDAS's nonlinear solver
    tolerates tension errors of about T_scale, i.e. the tension is left to the
    differential states that carry it (it is out of the error test anyway).
    An abstolv with a loose entry would say the same, but CasADi 3.8 does not pass
    it on to IDAS's forward sensitivities (their error weights become 0).
    """
    return scaling.tension_N / settings.rtol


def _numeric(function, *args) -> np.ndarray:
    """Numerical call that turns SUNDIALS failures into IntegrationError."""
    try:
        return np.asarray(function(*args))
    except RuntimeError as err:
        raise IntegrationError(_sundials_reason(str(err))) from None


def _sundials_reason(message: str) -> str:
    for line in message.splitlines():
        if "IDA_" in line or "CV_" in line or line.startswith(tuple(f"{m}:" for m in ONE_STEP)):
            return f"integration failed: {line.strip()}"
    return "integration failed: " + message.strip().splitlines()[-1]
