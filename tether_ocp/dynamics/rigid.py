"""The symbolic model of the tethered pair: index-reduced DAE and its ODE form.

Two point masses m1, m2 joined by a rigid, massless tether of prescribed length
L(t) (AIAA 2004-5311 eqs 2-19; DESIGN.md "The model"):

    m1 r1'' = F1 + T d / L,    m2 r2'' = F2 - T d / L,    d = r2 - r1,

with the tension T the algebraic variable and the acceleration-level constraint
(obtained here by differentiating 1/2 (d.d - L^2) = 0 twice, symbolically) the
algebraic equation. It is linear in T, so eliminating T gives eq 19 and the ODE.

State layouts (12 differential states):
    ``relative``   x = (r_cm, v_cm, d, d')  -- the default, well conditioned;
    ``satellites`` x = (r1, v1, r2, v2)     -- the paper's layout.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import (Invariant, Pair, Scaling, all_central, declarations,
                                      relative_to_satellites, time_derivative)
from tether_ocp.dynamics.length import LengthProfile
from tether_ocp.forces.base import Force
from tether_ocp.libration import tether_vector
from tether_ocp.parameters import ParameterSet

LAYOUTS = ("relative", "satellites")

LENGTH_DRIFT_LIMIT = 1e-4
"""Largest drift of the tether length from L(t), as a fraction of L, before a run's tension
and libration are flagged as unreliable (1 mm on a 10 m tether; the default rtol keeps it
at 1e-11-1e-8, rtol 1e-3 lets it reach 0.2-0.8 and fakes a slack tether)."""


class RigidTether:
    """Symbolic DAE of the pair, built once and shared by every numerical layer.

    Parameters
    ----------
    m1_kg, m2_kg : satellite masses (kg), the nominal values of parameters
        ``m1_kg`` and ``m2_kg``.
    forces1, forces2 : forces acting on satellite 1 and 2 (summed).
    length : the prescribed tether length profile L(t).
    layout : ``"relative"`` or ``"satellites"`` (see module docstring).
    environment : the parametrised environment models the forces use (ephemeris, Earth
        orientation): their tabulated data join the parameters, so that the model's
        expressions do not depend on the span and epoch they were made for.
    core : this model's :attr:`core` from an earlier build (e.g. loaded from the cache,
        :mod:`tether_ocp.model_cache`): the expressions are derived from it instead of
        being built from the forces (fig07's build_model 0.04 s instead of 0.125 s).

    Attributes
    ----------
    t, x, z : SX symbols for time (s), the 12 differential states and the tension (N).
    params : the declared parameters and their symbol vector ``params.symbol``.
    core : the model as one Function (t, x, z, p, y) -> (xdot, alg, d alg/dz, the tension
        solved from alg = 0, the ODE with it, a_cm, 1/2 (d.d - L^2), L, the satellites'
        states, the relative states, the state of the relative y, the central twin's xdot
        and alg, the energy or nothing, the transitions, their rates and the kinks):
        everything else is derived from it, whether it was just built or loaded.
    structure_key : the key of :attr:`core` in :mod:`tether_ocp.model_cache` when it was
        keyed there (it then determines every expression of the model), else None.
    xdot : state derivative as a function of (t, x, z, p).
    alg : acceleration-level constraint residual (m^2/s^2), linear in z.
    tension_expr : T solved from ``alg`` = 0, a function of (t, x, p).
    energy, energy_change : total energy (J) of (t, x, p) and its first-order change
        for a small state change dx; None unless the system is conservative.
    transition_expr, transition_rate_expr : (k,) the arguments of the forces' narrow
        transitions (a force's ``transition``: the shadow's edge), a function of (t, x, p)
        whose magnitude falls below 1 inside one, and their time derivatives (1/s); k = 0
        when no force has one.
    kinks_expr : the forces' ``kinks`` of (t, x, p) stacked, functions that change sign
        where a force's formula switches (empty when none does).
    constraint_position, constraint_velocity : 1/2 (d.d - L^2) and d.d' - L L'.
    invariant_errors : (t, x, p) -> (|d| - L, d.d'/L - L'), the constraints' errors.
    """

    name: ClassVar[str] = "rigid"
    tension_resolution: ClassVar[float] = 1e-12
    """Tension differences (relative) that are round-off: the extremes are exact to this."""
    slack_is_terminal: ClassVar[bool] = True
    invariants = (
        Invariant("length_error_m", "m", LENGTH_DRIFT_LIMIT, "the tether length |d| - L(t)",
                  per_length=True),
        Invariant("rate_error_m_s", "m s-1", float("inf"), "d.d'/L - L'"),
    )

    def __init__(
        self,
        m1_kg: float,
        m2_kg: float,
        forces1: Sequence[Force],
        forces2: Sequence[Force],
        length: LengthProfile,
        layout: str = "relative",
        environment: Sequence = (),
        core: ca.Function | None = None,
    ):
        if layout not in LAYOUTS:
            raise ValueError(f"unknown layout {layout!r}; valid: {', '.join(LAYOUTS)}")
        self.layout = layout
        self.forces1 = tuple(forces1)
        self.forces2 = tuple(forces2)
        self.params = ParameterSet(*declarations(m1_kg, m2_kg, self.forces1, self.forces2,
                                                 length, environment))
        self.t = ca.SX.sym("t")
        self.x = ca.SX.sym("x", 12)
        self.z = ca.SX.sym("T")
        self.central_forces_only = all_central((*self.forces1, *self.forces2))
        self.core = self._build_core(length) if core is None else core
        self.structure_key: str | None = None
        self._derive()

    columns = (("length_error_m", "m"), ("rate_error_m_s", "m s-1"))
    """The model's own output columns: its constraints' errors."""

    @staticmethod
    def scenario_options(scenario) -> dict:
        """The constructor's options from a scenario: its ``[propagation] layout``."""
        return {"layout": scenario.propagation.layout}

    @staticmethod
    def line_parameters(layout: str = "relative") -> list:
        """The parameters the line declares beyond the masses, length and forces: none."""
        return []

    def identity(self, function: ca.Function) -> str:
        """What determines ``function``, one the package's code makes from this model alone
        under its own name (the ODE on scaled states, the tension): the model's
        :attr:`structure_key` and the name; without a key, the serialized function (8 ms for
        fig07's ODE). For the keys of compiled Functions."""
        if self.structure_key is None:
            return function.serialize()
        return f"model {self.structure_key}: {function.name()}"

    @staticmethod
    def regime_from_line(expr: ca.SX) -> ca.SX:
        """expr itself: the rigid line holds no regime in its state."""
        return expr

    @staticmethod
    def regime_period_s(p: np.ndarray) -> None:
        """None: the rigid line has no mode of its own (its slack is terminal)."""
        return None

    def central_equations(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(xdot, alg, ode) of the model's central-gravity twin: the same pair, tether and
        length with every force but the central -GM r/|r|^3 left out.

        Its Jacobian is the Newton matrix of the SUNDIALS integrators
        (:mod:`tether_ocp.integrators.oracle`): the forces left out change the gravity
        gradient by ~1e-3 (J2) and less, which changes how fast Newton's iteration
        converges, never what it converges to, and the Jacobian of fig07's DAE costs 856
        instructions instead of 52 000 (its compilation 1.5 s instead of 12)."""
        xdot, alg = self._central
        return xdot, alg, _eliminate_tension(xdot, alg, self.z)[2]

    def state_scales(self, x0: np.ndarray, p: np.ndarray) -> Scaling:
        """Position ~|r|, velocity ~|v|, tether ~L, tether rate ~L max(n, |d'|/L) (n the
        orbit rate), per block of the layout; the tension its initial value, the algebraic
        residual its sensitivity to T times that. The Taylor integrator's tether rate is in
        units of L n (heyoka's units; see ``Scaling.for_method``)."""
        y0 = np.asarray(self.to_relative(0.0, x0, p)).ravel()
        r_cm, v_cm, d, d_dot = y0[0:3], y0[3:6], y0[6:9], y0[9:12]
        length = np.linalg.norm(d)
        orbit_rate = np.linalg.norm(np.cross(r_cm, v_cm)) / np.dot(r_cm, r_cm)
        rate = length * max(orbit_rate, np.linalg.norm(d_dot) / length)
        if self.layout == "relative":
            blocks = (np.linalg.norm(r_cm), np.linalg.norm(v_cm), length, rate)
            taylor_blocks = (*blocks[:3], length * orbit_rate)
        else:
            x = np.asarray(x0, dtype=float).ravel()
            blocks = taylor_blocks = tuple(np.linalg.norm(x[i:i + 3]) for i in (0, 3, 6, 9))
        tension = abs(float(self.tension(0.0, x0, p)))
        slope = abs(float(self.constraint_slope(0.0, x0, p)))
        return Scaling(np.repeat(blocks, 3), np.repeat(taylor_blocks, 3), tension,
                           slope * tension, length, rate)

    def initial_state(self, r_cm, v_cm, a_cm, libration, p):
        """The state of the centre of mass (r_cm, v_cm; a_cm its acceleration, which turns
        the local frame) with the tether at the libration (alpha, beta, alpha_dot, beta_dot)
        (rad, rad/s), of length L(0) and relative rate L'(0) (numbers or symbols)."""
        length, length_rate = self.length(0.0, p)
        d, d_dot = tether_vector(r_cm, v_cm, a_cm, length, length_rate, *libration)
        return self.from_relative(ca.vertcat(r_cm, v_cm, d, d_dot), p)

    # ----------------------------------------------------------------- helpers
    def _build_core(self, length: LengthProfile) -> ca.Function:
        """:attr:`core` from the forces and the length profile."""
        t, x, z, p = self.t, self.x, self.z, self.params.symbols
        m1, m2 = p["m1_kg"], p["m2_kg"]
        m = m1 + m2
        length_expr = length.length(t, p)
        if self.layout == "relative":
            # the centre of mass and the tether vector are states: no cancellation
            pair = Pair.from_relative(x[0:3], x[3:6], x[6:9], x[9:12], m1, m2,
                                      self.forces1, self.forces2)
        else:
            pair = Pair.from_satellites(x[0:3], x[3:6], x[6:9], x[9:12], m1, m2,
                                        self.forces1, self.forces2)
        gm1, rest1, gm2, rest2 = pair.split(t, p)
        constraint_position = 0.5 * (ca.dot(pair.d, pair.d) - length_expr**2)
        xdot, a_cm = self._state_derivative(pair, length_expr, gm1, gm2, rest1, rest2)
        zero = ca.SX.zeros(3)
        central_xdot = self._state_derivative(pair, length_expr, gm1, gm2, zero, zero)[0]
        algebraic = [self._time_derivative(self._time_derivative(constraint_position, rate),
                                           rate) for rate in (xdot, central_xdot)]
        potential = pair.potential(t, p)
        energy = ca.SX(0, 1)
        if potential is not None and not ca.depends_on(length_expr, t):
            energy = (0.5 * m * ca.dot(pair.v_cm, pair.v_cm)
                      + 0.5 * (m1 * m2 / m) * ca.dot(pair.d_dot, pair.d_dot) + potential)
        slope, tension, ode = _eliminate_tension(xdot, algebraic[0], z)
        transition = pair.transitions(t, p)
        transition_rate = ca.substitute(self._time_derivative(transition, xdot), z, tension)
        kinks = pair.kinks(t, p)
        y = ca.SX.sym("y", 12)  # read as (r_cm, v_cm, d, d')
        from_relative = (y if self.layout == "relative"
                         else ca.vertcat(*relative_to_satellites(y, m2 / m)))
        return ca.Function(
            "tether_model", [t, x, z, self.params.symbol, y],
            [xdot, algebraic[0], slope, tension, ode, a_cm,
             constraint_position, length_expr,
             ca.vertcat(pair.r1, pair.v1, pair.r2, pair.v2),
             ca.vertcat(pair.r_cm, pair.v_cm, pair.d, pair.d_dot), from_relative, central_xdot,
             algebraic[1], energy, transition, transition_rate, kinks],
            ["t", "x", "z", "p", "y"],
            ["xdot", "alg", "dalg_dT", "T", "ode", "a_cm", "constraint_position", "L",
             "satellites", "relative", "from_relative", "central_xdot", "central_alg",
             "energy", "transition", "transition_rate", "kinks"])

    def _derive(self) -> None:
        """The expressions and Functions of the model, from :attr:`core`."""
        t, x, tension, p = self.t, self.x, self.z, self.params.symbol
        y = ca.SX.sym("y", 12)
        (self.xdot, self.alg, slope, self.tension_expr, self.ode_expr, a_cm,
         self.constraint_position, self.length_expr, satellites, relative, from_relative,
         central_xdot, central_alg, energy, self.transition_expr,
         self.transition_rate_expr, self.kinks_expr) = self.core(t, x, tension, p, y)
        self._central = (central_xdot, central_alg)
        length_rate = ca.jacobian(self.length_expr, t)
        self.constraint_velocity = self._time_derivative(self.constraint_position)

        tp = [self.t, self.x, self.params.symbol]
        names = ["t", "x", "p"]
        self.constraint_slope = ca.Function("constraint_slope", tp, [slope], names, ["dalg_dT"])
        self.tension = ca.Function("tension", tp, [self.tension_expr], names, ["T"])
        self.ode = ca.Function("ode", tp, [self.ode_expr], names, ["xdot"])
        self.length = ca.Function(
            "length", [self.t, self.params.symbol],
            [self.length_expr, length_rate], ["t", "p"], ["L", "Ldot"],
        )
        self.invariant_errors = ca.Function(
            "invariant_errors", tp,
            [ca.norm_2(relative[6:9]) - self.length_expr,
             self.constraint_velocity / self.length_expr],
            names, [invariant.name for invariant in self.invariants],
        )
        self.extra_columns = self.invariant_errors
        self.regime_expr = self.tension_expr  # slack where it falls through 0
        self.to_satellites = ca.Function("to_satellites", tp, [satellites], names, ["s"])
        self.to_relative = ca.Function("to_relative", tp, [relative], names, ["y"])
        self.from_relative = ca.Function("from_relative", [y, self.params.symbol],
                                         [from_relative], ["y", "p"], ["x"])
        self.cm_acceleration = ca.Function(
            "cm_acceleration", tp, [a_cm], names, ["a_cm"]
        )
        self.conservative = energy.numel() > 0
        self.energy = self.energy_change = None
        if self.conservative:
            dx = ca.SX.sym("dx", 12)
            self.energy = ca.Function("energy", tp, [energy], names, ["E"])
            self.energy_change = ca.Function(  # first order, for small changes dx
                "energy_change", [t, x, dx, self.params.symbol], [ca.jtimes(energy, x, dx)],
                ["t", "x", "dx", "p"], ["dE"],
            )

    def _state_derivative(self, pair: Pair, length_expr, gm1, gm2, rest1, rest2
                          ) -> tuple[ca.SX, ca.SX]:
        """(xdot, a_cm): the state derivative (a function of the tension z) and the centre of
        mass's acceleration, for satellite accelerations -GM_k r_k/|r_k|^3 + rest_k."""
        m1, m2 = pair.m1, pair.m2
        relative = self.layout == "relative"
        a1, a2, relative_gravity, a_cm = pair.accelerations(gm1, gm2, rest1, rest2, relative)
        pull = self.z * pair.d / length_expr  # tether force on m1, N
        if relative:
            # The centre-of-mass equation has no T (the tether is internal), and the
            # relative one adds the tension to the small gravity difference only.
            return ca.vertcat(pair.v_cm, a_cm, pair.d_dot,
                              relative_gravity - pull * (1 / m1 + 1 / m2)), a_cm
        return ca.vertcat(pair.v1, a1 + pull / m1, pair.v2, a2 - pull / m2), a_cm

    def _time_derivative(self, expr: ca.SX, xdot: ca.SX | None = None) -> ca.SX:
        """Total time derivative of expr(t, x) along ``xdot`` (default the DAE's)."""
        return time_derivative(expr, self.t, self.x, self.xdot if xdot is None else xdot)


def _eliminate_tension(xdot: ca.SX, alg: ca.SX, z: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(d alg/dT, T, the ODE): the tension solved from the algebraic equation, linear in T
    (its slope -|d|^2/(L m mu (1-mu)) is never 0 for L > 0), and put into xdot."""
    slope = ca.jacobian(alg, z)
    tension = -ca.substitute(alg, z, 0) / slope
    return slope, tension, ca.substitute(xdot, z, tension)
