"""The compiled one-step integrators: Dormand and Prince's DOP853 and a Taylor method.

``dop853`` integrates the model's ODE with the explicit 8(5,3) pair
(:mod:`tether_ocp.integrators.runge_kutta`), stepping onto the forces' kinks and never
leaping their narrow transitions; ``taylor`` with a Taylor method of order ~20 for smooth
models such as point-mass gravity (:mod:`tether_ocp.integrators.taylor`). Both are compiled
whole, step loop included (:mod:`tether_ocp.integrators.stepping`): the fastest at tight
tolerances, numerical only (no CasADi derivatives through them; use idas or cvodes for
sensitivities). rtol and the output grid are inputs of the compiled loop, so one build
serves every grid and (dop853) every tolerance, (taylor) every tolerance of the same order.
"""

from __future__ import annotations

from functools import lru_cache, partial
from pathlib import Path

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import Scaling, TetherDynamics
from tether_ocp.integrators import runge_kutta, stepping
from tether_ocp.integrators import taylor as taylor_module
from tether_ocp.integrators.base import IntegratorSettings, Method, numeric
from tether_ocp.integrators.compiled import (HOST_FLAGS, PORTABLE_FLAGS, BuildInfo, cached,
                                             compiled_library, per_model)
from tether_ocp.integrators.runge_kutta import dop853, dop853_event, transition_step_limit
from tether_ocp.integrators.stepping import OneStepIntegrator, driver_source, event_name
from tether_ocp.integrators.taylor import (require_recurrences, taylor, taylor_event,
                                           taylor_order)

ONE_STEP_RTOL = 1e-14
"""Relative tolerance of dop853 and taylor when none is named. 12 h against the package's
best reference (dop853 at 1e-15 for fig07, taylor at 1e-16 for fig05), worst of 16 starts a
few ulps apart on both libm paths: dop853 fig07 tension 3.5e-11, centre of mass 4.7 um;
taylor fig05 tension 3.8e-11 (README table)."""

RTOL_FLOOR = 1e-18
"""The tightest rtol of the one-step methods (the benchmarks' tightest; taylor's order, 22
there, grows as -ln rtol, and its build time with the square of it)."""


class CompiledStepper:
    """A one-step method's compiled loop, its outputs at t0 + h tau_j for K uniformly spaced
    normalised times tau_j = j tau_K / K (the last one exactly)."""

    def __init__(self, integrator: OneStepIntegrator, settings: IntegratorSettings,
                 times: list[float]):
        self._integrator, self._settings = integrator, settings
        self._outputs, self._span = len(times), float(times[-1])

    def stats(self) -> dict:
        return self._integrator.stats()

    def advance(self, x0, p, scaling: Scaling, t0, h) -> np.ndarray:
        scales = scaling.for_method(self._settings.method)
        p_all = np.concatenate((np.asarray(p, dtype=float).ravel(), scales))
        span = h * self._span
        return numeric(self._integrator, np.asarray(x0, dtype=float) / scales, p_all,
                       self._settings.rtol, t0, span / self._outputs, self._outputs,
                       t0 + span, False, scales)

    def sensitivities(self, *args):
        raise ValueError(_numerical_only(self._settings.method))

    def symbolic(self, *args):
        raise ValueError(_numerical_only(self._settings.method))


def build(model: TetherDynamics, settings: IntegratorSettings, times: list[float],
          directions: int = 0, derivatives: bool = False
          ) -> tuple[CompiledStepper, BuildInfo]:
    """The compiled step loop of dop853 or taylor on the scaled ODE, made once per model
    object and process (a grid integrator and a stepper share it), its outputs the
    ``len(times)`` uniformly spaced ones of a step."""
    if directions or derivatives:
        raise ValueError(_numerical_only(settings.method))
    uniform = np.arange(1, len(times) + 1) / len(times)
    if not np.allclose(times, uniform * times[-1], rtol=0, atol=1e-12 * abs(times[-1])):
        # to rounding: k * 0.1 s is not k times the double nearest 0.1 s
        raise ValueError(f"{settings.method} needs a uniform output grid")
    n = model.x.numel()
    scales, y = ca.SX.sym("scales", n), ca.SX.sym("y", n)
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
    return CompiledStepper(wrap(loop), settings, times), info


def check_taylor(model: TetherDynamics, settings: IntegratorSettings) -> None:
    """UnsupportedModelError unless every operation of the model's ODE has a Taylor
    recurrence (building a taylor integrator checks the same; this answers before)."""
    require_recurrences(ca.Function("ode", [model.t, model.x, model.params.symbol],
                                    [model.ode_expr]))


def _numerical_only(method: str) -> str:
    return (f"{method} integrates numerically only: no forward sensitivities and no CasADi "
            "derivatives through it; use integrator 'idas' or 'cvodes' for derivatives")


@lru_cache(maxsize=1)
def _one_step_code() -> str:
    """The source of the modules that build dop853's and taylor's compiled loops (read once:
    a change to them must not load a stale compiled loop from the cache)."""
    return "".join(Path(module.__file__).read_text() for module in (stepping, runge_kutta,
                                                                    taylor_module))


def _scaled_rhs(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function:
    """rhs(t, y, (p, scales)) = ode(t, s y, p) / s: the ODE on y = x / s."""
    t = ca.SX.sym("t")
    ode = ca.substitute(model.ode_expr, ca.vertcat(model.t, model.x),
                        ca.vertcat(t, scales * y)) / scales
    return ca.Function("rhs", [t, y, ca.vertcat(model.params.symbol, scales)], [ode])


def _scaled_step_limit(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function | None:
    """limit(t, y, (p, scales)), s: :func:`~tether_ocp.integrators.runge_kutta.
    transition_step_limit` of the model's transitions at (t, x = s y); None if it has none."""
    if model.transition_expr.numel() == 0:
        return None
    t = ca.SX.sym("t")
    argument, rate = ca.substitute([model.transition_expr, model.transition_rate_expr],
                                   [model.t, model.x], [t, scales * y])
    return ca.Function("step_limit", [t, y, ca.vertcat(model.params.symbol, scales)],
                       [transition_step_limit(argument, rate)])


def _scaled_kinks(model: TetherDynamics, scales: ca.SX, y: ca.SX) -> ca.Function | None:
    """kinks(t, y, (p, scales)): ``model.kinks_expr`` at x = s y; None if it is empty."""
    if model.kinks_expr.numel() == 0:
        return None
    t = ca.SX.sym("t")
    kinks = ca.substitute(model.kinks_expr, ca.vertcat(model.t, model.x),
                          ca.vertcat(t, scales * y))
    return ca.Function("kinks", [t, y, ca.vertcat(model.params.symbol, scales)], [kinks])


DOP853 = Method("dop853", build, ONE_STEP_RTOL, RTOL_FLOOR, one_step=True, derivatives=False,
                description="Dormand-Prince 8(5,3), compiled, on the ODE")
TAYLOR = Method("taylor", build, ONE_STEP_RTOL, RTOL_FLOOR, one_step=True, derivatives=False,
                description="Taylor series of order ~20, compiled, for smooth models",
                check=check_taylor)
