"""SUNDIALS' IDAS and CVODES through CasADi, made around the model's compiled oracle.

``idas`` integrates the model's DAE (the rigid line's tension is its algebraic variable;
a model without algebraic variables is integrated as the ODE it is); ``cvodes`` the ODE
with the algebraic variables eliminated (Adams, like the paper's ode113, or BDF). Both
control component i of the scaled state y = x / s to ``rtol |y_i| + rtol``. IDAS leaves
the tension out of its error test (``suppress_algebraic``), works on it in units of
T0/rtol (:func:`_tension_unit`) and computes consistent initial derivatives (``calc_ic``;
CasADi otherwise starts it from xdot = 0 and tight tolerances fail at t = 0). Both are made
around the model's oracle, compiled once per model (:mod:`tether_ocp.integrators.oracle`),
for any output grid and rtol.

Forward sensitivities: built with ``directions`` = k, the integrator carries k directional
derivatives of the state along with it (the sensitivity equations, formed from the
model's exact forward derivative, integrated as further states with the same steps:
:func:`~tether_ocp.integrators.oracle.variational_oracle`); see :func:`_sensitivity_options`.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import Scaling, TetherDynamics
from tether_ocp.integrators.base import DEFAULT_RTOL, IntegratorSettings, Method, numeric
from tether_ocp.integrators.buffered import BufferedFunction
from tether_ocp.integrators.compiled import BuildInfo
from tether_ocp.integrators.oracle import oracle, physical_indices, variational_oracle

RTOL_FLOOR = 1e-16
"""The tightest rtol IDAS and CVODES integrate at (at 1e-17 they stop with IDA_TOO_MUCH_ACC /
CV_TOO_MUCH_ACC on fig05)."""


class SundialsIntegrator:
    """A CasADi integrator of IDAS or CVODES on the scaled variables, outputs at the
    normalised times it was made for (t = t0 + h tau)."""

    def __init__(self, model: TetherDynamics, settings: IntegratorSettings,
                 integrator: ca.Function):
        self._model, self._settings, self._integrator = model, settings, integrator

    def stats(self) -> dict:
        return self._integrator.stats()

    def advance(self, x0, p, scaling, t0, h) -> np.ndarray:
        return numeric(self._run, ca.DM(x0), ca.DM(p), scaling, (t0, h)).T

    def sensitivities(self, x0, p, scaling, t0, h, dx0, dp):
        return seeded(lambda seeds: self._run(ca.DM(x0), ca.DM(p), scaling, (t0, h), seeds),
                      x0, p, dx0, dp, scaling)

    def symbolic(self, x0, p, scaling, t0, h) -> ca.MX:
        return self._run(x0, p, scaling, (t0, h))

    def _run(self, x0, p, scaling: Scaling, timing, seeds=None):
        """Run the scaled integrator from the SI state x0 at t0 (DM or MX arguments).

        ``timing`` is (t0, h): its time is t0 + h tau (a grid integrator's (0, 1)); ``seeds`` =
        (dx0, dp), SI seed columns of an integrator with forward sensitivities (the scales
        and the timing get none, and the algebraic variables' are found by IDAS's consistent
        initialisation)."""
        model, settings, integrator = self._model, self._settings, self._integrator
        scales = ca.DM(scaling.states)
        unit = _tension_unit(scaling, settings)
        fixed = ca.vertcat(scales, unit, scaling.constraint / settings.rtol, *timing)
        args = {"x0": x0 / scales, "p": ca.vertcat(p, fixed)}
        if _algebraic(model, settings):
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


def build(model: TetherDynamics, settings: IntegratorSettings, times: list[float],
          directions: int = 0, derivatives: bool = False
          ) -> tuple[SundialsIntegrator, BuildInfo]:
    """IDAS or CVODES on the scaled variables with outputs at the normalised ``times``, with
    ``directions`` forward sensitivities (``derivatives``: differentiable through CasADi,
    the oracle's exact forward derivative inside). A grid or rtol of its own compiles
    nothing: the oracle is compiled once per model."""
    dae, info = (variational_oracle(model, settings.method, directions) if directions
                 else oracle(model, settings.method, derivatives))
    opts = {"reltol": settings.rtol, "abstol": settings.rtol,
            "max_num_steps": settings.max_num_steps}
    if _algebraic(model, settings):
        opts.update({"suppress_algebraic": True, "calc_ic": True})
    elif settings.method == "cvodes":
        opts.update({"linear_multistep_method": settings.cvodes_method,
                     "nonlinear_solver_iteration": "newton"})
    if directions:
        opts.update(_sensitivity_options(settings, directions))
    start = time.perf_counter()
    integrator = ca.integrator(f"tether_{settings.method}", settings.method, dae, 0.0, times,
                               opts)
    if not derivatives:  # numerical only: on NumPy arrays
        integrator = BufferedFunction(integrator, ["x0", "p"] + (
            ["z0"] if _algebraic(model, settings) else []), ["xf"])
    return SundialsIntegrator(model, settings, integrator), BuildInfo(
        info.compiled, info.cache_hit, info.build_s + time.perf_counter() - start)


def seeded(run, x0: np.ndarray, p, dx0, dp, scaling: Scaling) -> tuple[np.ndarray, np.ndarray]:
    """States (m, n) and derivatives (m, n, k) from ``run(seeds)``, which integrates with
    the seed columns ``seeds`` = (dx0', dp') and returns the SI states (n (1 + k), m),
    rows n d..n d + n - 1 of column j holding output j's state (d = 0) or its derivative
    along direction d.

    Each direction's seed is scaled to size 1 (largest component of the scaled state seed or
    of the parameter seed relative to its value) and the result scaled back.
    """
    p = np.asarray(p, dtype=float).ravel()
    n = np.asarray(x0).size
    dx0 = np.asarray(dx0, dtype=float).reshape(n, -1)
    dp = np.asarray(dp, dtype=float).reshape(p.size, -1)
    relative_to = np.where(p != 0.0, np.abs(p), 1.0)[:, None]
    size = np.maximum(np.max(np.abs(dx0) / scaling.states[:, None], axis=0),
                      np.max(np.abs(dp) / relative_to, axis=0))
    factor = 1.0 / np.where(size > 0.0, size, 1.0)
    out = numeric(run, (ca.DM(dx0 * factor), ca.DM(dp * factor)))
    blocks = out.reshape(1 + dx0.shape[1], n, -1)
    return blocks[0].T, np.transpose(blocks[1:], (2, 1, 0)) / factor


def _algebraic(model: TetherDynamics, settings: IntegratorSettings) -> bool:
    """Whether the integrator carries the model's algebraic variables (IDAS on a DAE)."""
    return settings.method == "idas" and model.z.numel() > 0


def _sensitivity_options(settings: IntegratorSettings, directions: int) -> dict:
    """Tolerances of the state with ``directions`` forward sensitivities (the system of
    :func:`~tether_ocp.integrators.oracle.variational_oracle`).

    The k sensitivities are k further blocks of the state, in SUNDIALS' error test and
    Newton convergence test, whose RMS norm averages over all n (1 + k) components. Each
    direction's seed is normalised to size 1 in scaled units (see :func:`seeded`), so its
    sensitivity is held to rtol relative to the perturbation that seeds it, and the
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


def _tension_unit(scaling: Scaling, settings: IntegratorSettings) -> float:
    """The tension (N) that IDAS's algebraic variable 1 stands for: T_scale / rtol.

    With a scalar abstol = rtol on a variable of size rtol, IDAS's nonlinear solver
    tolerates tension errors of about T_scale, i.e. the tension is left to the
    differential states that carry it (it is out of the error test anyway).
    An abstolv with a loose entry would say the same, but CasADi 3.8 does not pass
    it on to IDAS's forward sensitivities (their error weights become 0).
    """
    return scaling.tension_N / settings.rtol


IDAS = Method("idas", build, DEFAULT_RTOL, RTOL_FLOOR, one_step=False, derivatives=True,
              description="SUNDIALS IDAS on the DAE (BDF, variable order)")
CVODES = Method("cvodes", build, DEFAULT_RTOL, RTOL_FLOOR, one_step=False, derivatives=True,
                description="SUNDIALS CVODES on the ODE (Adams or BDF)")
