"""The interface of a tether model, and the parts of the pair every model shares.

The integrators, the tension's extremes, the studies and the outputs see a tether model
only as a :class:`TetherDynamics`: its state and algebraic variables, its equations as
CasADi SX of (t, x, z, p), its tension, the scales of its states, its invariants, its
initial state and its regimes. A model is one module of this wing; it is registered by name
in :data:`tether_ocp.dynamics.MODELS`.

The pair (DESIGN.md "The model"): masses m1, m2 at r1, r2, the centre of mass r_cm and the
tether vector d = r2 - r1 (from satellite 1 to 2); every force of the scenario acts on
each body, and the tether's tension pulls them together along d. What the forces give the
pair (the centre of mass's acceleration, the relative one without cancellation, the
potential, the forces' kinks and transitions) is computed here once for every model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

import casadi as ca
import numpy as np

from tether_ocp.dynamics.length import LengthProfile
from tether_ocp.forces.base import Force
from tether_ocp.forces.point_mass import central_pair, point_mass_acceleration
from tether_ocp.parameters import Parameter


@dataclass(frozen=True)
class Invariant:
    """A quantity the exact motion keeps, whose drift measures the integration's accuracy.

    name : its key in the outputs (e.g. ``length_error_m``).
    unit : its unit.
    limit : the drift (relative to the tether length L(t) if ``per_length``) beyond which
        the run's tension and libration are not trusted
        (:class:`tether_ocp.simulation.InaccurateRunWarning`); inf: not judged.
    description : one line.
    per_length : whether its drift is judged relative to L(t).
    """

    name: str
    unit: str
    limit: float
    description: str
    per_length: bool = False


class TetherDynamics(Protocol):
    """A tether model as the rest of the package sees it.

    Attributes
    ----------
    name : its scenario name (``[tether] model``).
    t, x, z : SX symbols of time (s), the differential states and the algebraic variables
        (empty for an ODE).
    params : the declared parameters; ``params.symbol`` their vector.
    xdot, alg : the DAE, functions of (t, x, z, p): the state derivative and the algebraic
        residual (empty for an ODE).
    ode_expr : the state derivative with z eliminated, a function of (t, x, p).
    tension_expr : the tension (N) of (t, x, p) that the outputs and studies report (at
        satellite 1's end).
    transition_expr, transition_rate_expr, kinks_expr : the forces' and the line's narrow
        transitions and kinks, for the one-step integrators
        (:mod:`tether_ocp.integrators.runge_kutta`).
    invariants : what :meth:`invariant_errors` returns, in order.
    tension_resolution : relative tension differences the extremes of the continuous tension
        need not resolve (:func:`tether_ocp.tension.tension_extreme`).
    slack_is_terminal : True if the model stops being physics at T <= 0 (the rigid line):
        slack is then an error or a stop; False if it carries on through slack (the
        elastic line, whose slack and retaut are ordinary events of ``regime_expr``).
    regime_expr : the function of (t, x, p) whose sign changes are the regime events
        (slack where it falls through 0, retaut where it rises), None if the model has none.
        A model that carries on through them holds its regime in its state:
        ``in_regime(x, taut)`` is x switched to the regime taut or slack, ``snap_speed(x)``
        the speed (m/s) at which the line is being stretched at x (at a retaut: the snap's).
        ``regime_from_line(expr)`` is expr with the regime the state holds replaced by the
        one the line's own ``regime_expr`` gives (for a fixed-step map that does not stop
        at the events), ``regime_period_s(p)`` the time scale of a slack and snap (s),
        None for a line that has none.
    central_forces_only, conservative : whether angular momentum and energy are conserved.
    structure_key : the key of :attr:`core` in the model cache, or None.
    core : the model as one Function, from which everything else is derived (saved in and
        loaded from the cache).

    Functions of the model (CasADi): ``tension(t, x, p)``, ``ode(t, x, p)``,
    ``to_satellites(t, x, p)`` (r1, v1, r2, v2), ``to_relative(t, x, p)`` (r_cm, v_cm, d, d'),
    ``length(t, p)`` (L, L'), ``cm_acceleration(t, x, p)``, ``invariant_errors(t, x, p)``,
    ``energy(t, x, p)`` (None unless conservative).
    """

    name: ClassVar[str]
    slack_is_terminal: ClassVar[bool]
    tension_resolution: ClassVar[float]
    invariants: tuple[Invariant, ...]

    def identity(self, function: ca.Function) -> str:
        """What determines a Function the package makes from this model alone (its key)."""
        ...

    def central_equations(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(xdot, alg, ode) of the model's central-gravity twin (the integrators' Newton
        matrix)."""
        ...

    def state_scales(self, x0: np.ndarray, p: np.ndarray) -> "Scaling":
        """The size of each state (and of the tension and residual) at x0, for the
        integrators' tolerances."""
        ...

    @staticmethod
    def scenario_options(scenario) -> dict:
        """The model's constructor options (keyword arguments) from a scenario."""
        ...

    @staticmethod
    def line_parameters(**options) -> list[Parameter]:
        """The parameters the line declares after the forces', for those options."""
        ...

    def initial_state(self, r_cm, v_cm, a_cm, libration, p):
        """The state of the centre of mass (r_cm, v_cm; a_cm its acceleration) with the
        tether at the libration (alpha, beta, alpha_dot, beta_dot) (rad, rad/s)."""
        ...


@dataclass(frozen=True)
class Scaling:
    """Sizes that make a model's variables O(1) for the integrators.

    states : (n,) scale of each state, in its SI unit.
    taylor_states : (n,) those the Taylor integrator takes (:meth:`for_method`).
    tension_N : the tension's scale, N.
    constraint : the algebraic residual's scale (its slope in z times ``tension_N``; 1 for
        an ODE).
    tether_m, tether_rate_m_s : the tether's length and rate scales.
    """

    states: np.ndarray
    taylor_states: np.ndarray
    tension_N: float
    constraint: float
    tether_m: float
    tether_rate_m_s: float

    @classmethod
    def at_initial_state(cls, model: "TetherDynamics", x0: np.ndarray, p: np.ndarray
                         ) -> "Scaling":
        """The model's scales at x0 (:meth:`TetherDynamics.state_scales`)."""
        return model.state_scales(x0, p)

    def for_method(self, method: str) -> np.ndarray:
        """The state scales ``method`` integrates with (n,).

        taylor's step rule (Jorba & Zou) takes rho from (A / |y_[j]|_inf)^(1/j) with
        A = max(|y|_inf, 1): relative to the largest component, or absolute below 1. With
        every block scaled to size 1 the floor decides, and the steps of a tumbling tether
        came out 1.7 % longer than heyoka's at equal order (fig05 order 16: 741 steps and a
        tension error of 1.4e-10 against heyoka's 753 and 7.8e-11). In heyoka's units the
        tether rate is |d'| / (L n) ~ 4.5 there, A is relative to the fast component, and
        the steps are heyoka's. The other methods control errors per component, with
        every component of size 1."""
        return self.taylor_states if method == "taylor" else self.states


def declarations(m1_kg: float, m2_kg: float, forces1: Sequence[Force], forces2: Sequence[Force],
                 length: LengthProfile, environment: Sequence = (),
                 line: Sequence[Parameter] = ()) -> tuple[list[Parameter], dict[str, ca.SX]]:
    """The parameters a model of these parts declares, in its order (the masses, the
    length's, the forces', the line's own ``line``, the environment's), and the symbols the
    environment's expressions hold already (nothing symbolic is built)."""
    declared = [
        Parameter("m1_kg", float(m1_kg), "kg", "mass of satellite 1 (below at equilibrium)"),
        Parameter("m2_kg", float(m2_kg), "kg", "mass of satellite 2 (above at equilibrium)"),
        *length.parameters,
    ]
    for force in (*forces1, *forces2):
        declared.extend(force.parameters)
    declared.extend(line)
    symbols = {}
    for part in environment:
        declared.extend(part.parameters)
        symbols.update(part.symbols)
    return declared, symbols


@dataclass(frozen=True)
class Pair:
    """The two bodies of a model's state (SX): the centre of mass, the tether vector, the
    satellites, their masses (parameter symbols) and the forces on each."""

    r_cm: ca.SX
    v_cm: ca.SX
    d: ca.SX
    d_dot: ca.SX
    r1: ca.SX
    v1: ca.SX
    r2: ca.SX
    v2: ca.SX
    m1: ca.SX
    m2: ca.SX
    forces1: tuple[Force, ...]
    forces2: tuple[Force, ...]

    @classmethod
    def from_relative(cls, r_cm, v_cm, d, d_dot, m1, m2, forces1, forces2) -> "Pair":
        r1, v1, r2, v2 = relative_to_satellites(ca.vertcat(r_cm, v_cm, d, d_dot), m2 / (m1 + m2))
        return cls(r_cm, v_cm, d, d_dot, r1, v1, r2, v2, m1, m2, tuple(forces1), tuple(forces2))

    @classmethod
    def from_satellites(cls, r1, v1, r2, v2, m1, m2, forces1, forces2) -> "Pair":
        m = m1 + m2
        return cls((m1 * r1 + m2 * r2) / m, (m1 * v1 + m2 * v2) / m, r2 - r1, v2 - v1,
                   r1, v1, r2, v2, m1, m2, tuple(forces1), tuple(forces2))

    @property
    def reduced_mass(self) -> ca.SX:
        return self.m1 * self.m2 / (self.m1 + self.m2)

    def split(self, t, p) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """(GM_1, rest_1, GM_2, rest_2): each body's forces as -GM r/|r|^3 + rest."""
        return (*_split_accelerations(self.forces1, self.r1, self.v1, t, p),
                *_split_accelerations(self.forces2, self.r2, self.v2, t, p))

    def accelerations(self, gm1, gm2, rest1, rest2, relative: bool
                      ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """(a1, a2, a2 - a1, a_cm) of the forces alone (m/s^2), for bodies accelerated by
        -GM_k r_k/|r_k|^3 + rest_k. With ``relative`` (a layout carrying d as a state) and
        one GM, a2 - a1 and a_cm are formed without cancellation
        (:func:`~tether_ocp.forces.point_mass.central_pair`): a2 - a1 is ~1e-6 of either."""
        m1, m2 = self.m1, self.m2
        m = m1 + m2
        a1 = point_mass_acceleration(gm1, self.r1) + rest1
        a2 = point_mass_acceleration(gm2, self.r2) + rest2
        if relative and ca.is_equal(gm1, gm2, 2):
            central1, tidal = central_pair(gm1, self.r_cm, self.d, m2 / m)
            return (a1, a2, tidal + (rest2 - rest1),
                    central1 + (m2 / m) * tidal + (m1 * rest1 + m2 * rest2) / m)
        return a1, a2, a2 - a1, (m1 * a1 + m2 * a2) / m

    def potential(self, t, p) -> ca.SX | None:
        """m1 U(r1) + m2 U(r2) (J) of the forces, None unless every force has a potential."""
        potentials = [_potential(self.forces1, self.r1, t, p),
                      _potential(self.forces2, self.r2, t, p)]
        if any(u is None for u in potentials):
            return None
        return self.m1 * potentials[0] + self.m2 * potentials[1]

    def transitions(self, t, p) -> ca.SX:
        """The forces' transition arguments on both bodies, stacked (may be empty)."""
        return ca.vertcat(ca.SX(0, 1), *(
            force.transition(r, t, p) for forces, r in ((self.forces1, self.r1),
                                                        (self.forces2, self.r2))
            for force in forces if hasattr(force, "transition")))

    def kinks(self, t, p) -> ca.SX:
        """The forces' kinks on both bodies, stacked (may be empty)."""
        return ca.vertcat(ca.SX(0, 1), *(
            force.kinks(r, t, p) for forces, r in ((self.forces1, self.r1),
                                                   (self.forces2, self.r2))
            for force in forces if hasattr(force, "kinks")))


def all_central(forces: Sequence[Force]) -> bool:
    """Whether every force is central (then angular momentum about the Earth is kept)."""
    return all(getattr(force, "central", False) for force in forces)


def relative_to_satellites(y, mu):
    """(r1, v1, r2, v2) from y = (r_cm, v_cm, d, d'), mu = m2/m."""
    r_cm, v_cm, d, d_dot = y[0:3], y[3:6], y[6:9], y[9:12]
    return r_cm - mu * d, v_cm - mu * d_dot, r_cm + (1 - mu) * d, v_cm + (1 - mu) * d_dot


def time_derivative(expr: ca.SX, t: ca.SX, x: ca.SX, xdot: ca.SX) -> ca.SX:
    """The total time derivative of expr(t, x) along xdot."""
    return ca.jtimes(expr, x, xdot) + ca.jacobian(expr, t)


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


def _potential(forces, r, t, p):
    total = 0
    for force in forces:
        u = force.potential(r, t, p)
        if u is None:
            return None
        total += u
    return total
