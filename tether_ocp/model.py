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
import casadi as ca

from tether_ocp.forces.base import Force
from tether_ocp.forces.point_mass import central_pair, point_mass_acceleration
from tether_ocp.length import LengthProfile
from tether_ocp.parameters import Parameter, ParameterSet

LAYOUTS = ("relative", "satellites")

class TetherModel:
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
    """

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
        self.central_forces_only = all(
            getattr(force, "central", False) for force in (*self.forces1, *self.forces2)
        )
        self.core = self._build_core(length) if core is None else core
        self.structure_key: str | None = None
        self._derive()

    def identity(self, function: ca.Function) -> str:
        """What determines ``function``, one the package's code makes from this model alone
        under its own name (the ODE on scaled states, the tension): the model's
        :attr:`structure_key` and the name; without a key, the serialized function (8 ms for
        fig07's ODE). For the keys of compiled Functions."""
        if self.structure_key is None:
            return function.serialize()
        return f"model {self.structure_key}: {function.name()}"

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

    # ----------------------------------------------------------------- helpers
    def _build_core(self, length: LengthProfile) -> ca.Function:
        """:attr:`core` from the forces and the length profile."""
        t, x, z, p = self.t, self.x, self.z, self.params.symbols
        m1, m2 = p["m1_kg"], p["m2_kg"]
        m = m1 + m2
        length_expr = length.length(t, p)
        if self.layout == "relative":
            # the centre of mass and the tether vector are states: no cancellation
            r_cm, v_cm, d, d_dot = x[0:3], x[3:6], x[6:9], x[9:12]
            r1, v1, r2, v2 = _relative_to_satellites(x, m2 / m)
        else:
            r1, v1, r2, v2 = x[0:3], x[3:6], x[6:9], x[9:12]
            r_cm, v_cm = (m1 * r1 + m2 * r2) / m, (m1 * v1 + m2 * v2) / m
            d, d_dot = r2 - r1, v2 - v1
        gm1, rest1 = self._split_accelerations(self.forces1, r1, v1, t, p)
        gm2, rest2 = self._split_accelerations(self.forces2, r2, v2, t, p)
        bodies = (r_cm, v_cm, d, d_dot, r1, v1, r2, v2, gm1, gm2, m1, m2, length_expr)
        constraint_position = 0.5 * (ca.dot(d, d) - length_expr**2)
        xdot, a_cm = self._state_derivative(bodies, rest1, rest2)
        zero = ca.SX.zeros(3)
        central_xdot = self._state_derivative(bodies, zero, zero)[0]
        algebraic = [self._time_derivative(self._time_derivative(constraint_position, rate),
                                           rate) for rate in (xdot, central_xdot)]
        potentials = [self._potential(self.forces1, r1, t, p),
                      self._potential(self.forces2, r2, t, p)]
        energy = ca.SX(0, 1)
        if all(u is not None for u in potentials) and not ca.depends_on(length_expr, t):
            energy = (0.5 * m * ca.dot(v_cm, v_cm) + 0.5 * (m1 * m2 / m) * ca.dot(d_dot, d_dot)
                      + m1 * potentials[0] + m2 * potentials[1])
        slope, tension, ode = _eliminate_tension(xdot, algebraic[0], z)
        transition = ca.vertcat(ca.SX(0, 1), *(
            force.transition(r, t, p) for forces, r in ((self.forces1, r1), (self.forces2, r2))
            for force in forces if hasattr(force, "transition")))
        transition_rate = ca.substitute(self._time_derivative(transition, xdot), z, tension)
        kinks = ca.vertcat(ca.SX(0, 1), *(
            force.kinks(r, t, p) for forces, r in ((self.forces1, r1), (self.forces2, r2))
            for force in forces if hasattr(force, "kinks")))
        y = ca.SX.sym("y", 12)  # read as (r_cm, v_cm, d, d')
        from_relative = (y if self.layout == "relative"
                         else ca.vertcat(*_relative_to_satellites(y, m2 / m)))
        return ca.Function(
            "tether_model", [t, x, z, self.params.symbol, y],
            [xdot, algebraic[0], slope, tension, ode, a_cm,
             constraint_position, length_expr, ca.vertcat(r1, v1, r2, v2),
             ca.vertcat(r_cm, v_cm, d, d_dot), from_relative, central_xdot, algebraic[1],
             energy, transition, transition_rate, kinks],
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
        self.constraint_errors = ca.Function(
            "constraint_errors", tp,
            [ca.norm_2(relative[6:9]) - self.length_expr,
             self.constraint_velocity / self.length_expr],
            names, ["length_error", "rate_error"],
        )
        xp, xn = [self.x, self.params.symbol], ["x", "p"]
        self.to_satellites = ca.Function("to_satellites", xp, [satellites], xn, ["s"])
        self.to_relative = ca.Function("to_relative", xp, [relative], xn, ["y"])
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

    def _state_derivative(self, bodies: tuple, rest1: ca.SX, rest2: ca.SX
                          ) -> tuple[ca.SX, ca.SX]:
        """(xdot, a_cm): the state derivative (a function of the tension z) and the centre of
        mass's acceleration, for satellite accelerations -GM_k r_k/|r_k|^3 + rest_k."""
        r_cm, v_cm, d, d_dot, r1, v1, r2, v2, gm1, gm2, m1, m2, length_expr = bodies
        m = m1 + m2
        a1 = point_mass_acceleration(gm1, r1) + rest1
        a2 = point_mass_acceleration(gm2, r2) + rest2
        if self.layout == "relative" and ca.is_equal(gm1, gm2, 2):
            # a2 - a1 is ~1e-6 of either; its central part is formed without cancellation
            central1, tidal = central_pair(gm1, r_cm, d, m2 / m)
            relative_gravity = tidal + (rest2 - rest1)
            a_cm = central1 + (m2 / m) * tidal + (m1 * rest1 + m2 * rest2) / m
        else:
            relative_gravity = a2 - a1
            a_cm = (m1 * a1 + m2 * a2) / m
        pull = self.z * d / length_expr  # tether force on m1, N
        if self.layout == "relative":
            # The centre-of-mass equation has no T (the tether is internal), and the
            # relative one adds the tension to the small gravity difference only.
            return ca.vertcat(v_cm, a_cm, d_dot,
                              relative_gravity - pull * (1 / m1 + 1 / m2)), a_cm
        return ca.vertcat(v1, a1 + pull / m1, v2, a2 - pull / m2), a_cm

    def _time_derivative(self, expr: ca.SX, xdot: ca.SX | None = None) -> ca.SX:
        """Total time derivative of expr(t, x) along ``xdot`` (default the DAE's)."""
        return (ca.jtimes(expr, self.x, self.xdot if xdot is None else xdot)
                + ca.jacobian(expr, self.t))

    @staticmethod
    def _split_accelerations(forces, r, v, t, p) -> tuple[ca.SX, ca.SX]:
        """(GM, rest): the forces' sum is -GM r/|r|^3 + rest (see ``Force.split_central``)."""
        gm, rest = ca.SX(0), ca.SX.zeros(3)
        for force in forces:
            if hasattr(force, "split_central"):
                gm_k, rest_k = force.split_central(r, v, t, p)
                gm, rest = gm + gm_k, rest + rest_k
            else:
                rest += force.acceleration(r, v, t, p)
        return gm, rest

    @staticmethod
    def _potential(forces, r, t, p):
        total = 0
        for force in forces:
            u = force.potential(r, t, p)
            if u is None:
                return None
            total += u
        return total


def declarations(m1_kg: float, m2_kg: float, forces1: Sequence[Force], forces2: Sequence[Force],
                 length: LengthProfile, environment: Sequence = ()
                 ) -> tuple[list[Parameter], dict[str, ca.SX]]:
    """The parameters a :class:`TetherModel` of these parts declares, in its order, and the
    symbols the environment's expressions hold already (nothing symbolic is built)."""
    declared = [
        Parameter("m1_kg", float(m1_kg), "kg", "mass of satellite 1 (below at equilibrium)"),
        Parameter("m2_kg", float(m2_kg), "kg", "mass of satellite 2 (above at equilibrium)"),
        *length.parameters,
    ]
    for force in (*forces1, *forces2):
        declared.extend(force.parameters)
    symbols = {}
    for part in environment:
        declared.extend(part.parameters)
        symbols.update(part.symbols)
    return declared, symbols


def _eliminate_tension(xdot: ca.SX, alg: ca.SX, z: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(d alg/dT, T, the ODE): the tension solved from the algebraic equation, linear in T
    (its slope -|d|^2/(L m mu (1-mu)) is never 0 for L > 0), and put into xdot."""
    slope = ca.jacobian(alg, z)
    tension = -ca.substitute(alg, z, 0) / slope
    return slope, tension, ca.substitute(xdot, z, tension)


def _relative_to_satellites(y, mu):
    """(r1, v1, r2, v2) from y = (r_cm, v_cm, d, d'), mu = m2/m."""
    r_cm, v_cm, d, d_dot = y[0:3], y[3:6], y[6:9], y[9:12]
    return r_cm - mu * d, v_cm - mu * d_dot, r_cm + (1 - mu) * d, v_cm + (1 - mu) * d_dot
