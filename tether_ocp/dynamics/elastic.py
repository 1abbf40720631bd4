"""The elastic tether: a massless line that carries tension only, between the satellites.

With unstretched length L(t), stretch s = l - L (l = |r2 - r1|), axial stiffness EA and
damping ratio zeta (DESIGN.md "Tether models"):

    k = EA / L,   c = 2 zeta sqrt(k m_red),   g = k s + c s',   T = max(0, g),

m_red = m1 m2 / (m1 + m2). The tension pulls each satellite toward the other along the line;
where g <= 0 the line is slack and the satellites fly free. Slack (g falling through 0) and
retaut (g rising through 0) are the model's regime events; the run carries on through both.

The regime is a state of its own, q (1 taut, 0 slack, constant between events), and each
regime's equations are smooth: taut, the line pulls with g of either sign; slack, not at
all. The events (tether_ocp.events) switch q where g changes sign. With max(0, g) in the
equations instead, a step ending within its stages' prediction error of the kink evaluates
a stage on the wrong side: at rtol 1e-14 a snap's rebound speed came out 4e-12 wrong.

State (15): x = (r_cm, v_cm, u, w, s, s', q), the line's direction u (a unit vector), its
inertial rate w = u', the stretch and its rate, and the regime. d = (L + s) u: the static stretch is
~1e-7 m on 10 m, and formed from |d| - L it would keep 8 of its 16 digits (noise an error
controlled integrator chases); carried as a state it keeps all. With l = L + s and the
forces' relative acceleration a (:meth:`~tether_ocp.dynamics.base.Pair.accelerations`,
without cancellation), d'' = a - (T / m_red) u splits into the line and across it:

    s'' = u.a - T / m_red + l |w|^2 - L'',
    w'  = (a - (u.a) u - 2 l' w) / l - |w|^2 u,      l' = L' + s',

which keep |u| = 1 and u.w = 0 (the model's invariants, whose drift measures the run).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import casadi as ca
import numpy as np

from tether_ocp.dynamics.base import (Invariant, Pair, Scaling, all_central, declarations,
                                      time_derivative)
from tether_ocp.dynamics.length import LengthProfile
from tether_ocp.forces.base import Force
from tether_ocp.libration import tether_vector
from tether_ocp.parameters import Parameter, ParameterSet

DIRECTION_DRIFT_LIMIT = 1e-4
"""Largest drift of |u| from 1 before a run's tension and libration are flagged as
unreliable (the rigid line's LENGTH_DRIFT_LIMIT, relative to L)."""


def snap_peak_ratio(damping_ratio: float) -> float:
    """The peak tension of a snap over v sqrt(k m_red), v the speed at which the line is pulled
    taut, for the line alone (no other force during the snap, which lasts half its period):
    the linear damped oscillator started where g = 0 with s' = v peaks at
    exp(-zeta arccos(zeta) / sqrt(1 - zeta^2)) of it (1 undamped; zeta < 1)."""
    zeta = float(damping_ratio)
    if not 0.0 <= zeta < 1.0:
        raise ValueError(f"damping ratio {zeta!r}: the closed form holds for 0 <= zeta < 1")
    return math.exp(-zeta * math.acos(zeta) / math.sqrt(1.0 - zeta * zeta))


class ElasticTether:
    """The symbolic ODE of the pair joined by a tension-only spring-damper line.

    Parameters
    ----------
    m1_kg, m2_kg : satellite masses (kg).
    forces1, forces2 : forces acting on satellite 1 and 2 (summed).
    length : the unstretched length profile L(t).
    stiffness_N : the axial stiffness EA (N), > 0 (parameter ``stiffness_N``).
    damping_ratio : zeta (-), >= 0 (parameter ``damping_ratio``), of the line's own mode.
    initial_stretch_m : l(0) - L(0) (m, parameter ``initial_stretch_m``); None: the static
        stretch T0 / k, T0 the rigid line's tension at the same initial state.
    environment, core : as for :class:`~tether_ocp.dynamics.rigid.RigidTether`.

    Attributes
    ----------
    t, x, z : time (s), the 15 states, no algebraic variable.
    tension_expr : T = q max(0, g) (N), a function of (t, x, p).
    regime_expr : g (N): the line is slack where g <= 0.
    stretch_expr : s (m).
    """

    name: ClassVar[str] = "elastic"
    tension_resolution: ClassVar[float] = 1e-6
    """Tension differences (relative to the largest) the extremes need not resolve: a taut
    undamped line rings at its mode, with two near-equal extremes per period (fig03 with
    the default static stretch: 2e-12 N of ripple on 1.4e-4 N, 4400 brackets in 600 s, 15 s
    to refine at 1e-12 instead of 0.1 s); 1e-6 of a load is far below any design margin."""
    slack_is_terminal: ClassVar[bool] = False
    layout = "elastic"
    invariants = (
        Invariant("direction_error", "1", DIRECTION_DRIFT_LIMIT,
                  "the line's direction |u| - 1"),
        Invariant("orthogonality_error_s", "s-1", float("inf"), "u.w"),
    )
    columns = (("stretch_m", "m"),)
    """The model's own output columns: the stretch l - L."""

    def __init__(
        self,
        m1_kg: float,
        m2_kg: float,
        forces1: Sequence[Force],
        forces2: Sequence[Force],
        length: LengthProfile,
        stiffness_N: float,
        damping_ratio: float = 0.0,
        initial_stretch_m: float | None = None,
        *,
        environment: Sequence = (),
        core: ca.Function | None = None,
    ):
        self.forces1, self.forces2 = tuple(forces1), tuple(forces2)
        self._static_stretch = initial_stretch_m is None
        line = self.line_parameters(stiffness_N, damping_ratio, initial_stretch_m)
        self.params = ParameterSet(*declarations(m1_kg, m2_kg, self.forces1, self.forces2,
                                                 length, environment, line))
        self.t, self.x, self.z = ca.SX.sym("t"), ca.SX.sym("x", 15), ca.SX.sym("z", 0)
        self.central_forces_only = all_central((*self.forces1, *self.forces2))
        self.conservative_line = float(damping_ratio) == 0.0
        self.core = self._build_core(length) if core is None else core
        self.structure_key: str | None = None
        self._derive()

    @staticmethod
    def scenario_options(scenario) -> dict:
        """The constructor's line options from a scenario's ``[tether]`` table."""
        tether = scenario.tether
        return {"stiffness_N": tether.stiffness_N, "damping_ratio": tether.damping_ratio,
                "initial_stretch_m": tether.initial_stretch_m}

    @staticmethod
    def line_parameters(stiffness_N: float, damping_ratio: float = 0.0,
                        initial_stretch_m: float | None = None) -> list[Parameter]:
        """The parameters the line declares (after the forces'): ``stiffness_N``,
        ``damping_ratio`` and, if given, ``initial_stretch_m``."""
        line = [Parameter("stiffness_N", float(stiffness_N), "N", "axial stiffness EA"),
                Parameter("damping_ratio", float(damping_ratio), "-",
                          "damping ratio of the line's own mode")]
        if initial_stretch_m is not None:
            line.append(Parameter("initial_stretch_m", float(initial_stretch_m), "m",
                                  "l(0) - L(0)"))
        return line

    def identity(self, function: ca.Function) -> str:
        """As :meth:`tether_ocp.dynamics.rigid.RigidTether.identity`."""
        if self.structure_key is None:
            return function.serialize()
        return f"model {self.structure_key}: {function.name()}"

    def central_equations(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(xdot, alg, ode) of the central-gravity twin (the line included): the SUNDIALS
        integrators' Newton matrix."""
        return self._central, ca.SX(0, 1), self._central

    def state_scales(self, x0: np.ndarray, p: np.ndarray) -> Scaling:
        """|r| and |v| for the centre of mass (at least l and |d'|: a pair in free space);
        1 for u and the regime; for w the largest of the orbit rate n, |w| and |l'| / l; for the stretch
        T_ref / k and for its rate that times the line's frequency omega = sqrt(k / m_red),
        or |s'| if larger. T_ref is the largest of the rigid line's tension at x0, its
        gravity-gradient equilibrium 3 n^2 L m_red, the initial stretch's k |s| and a snap's
        peak |s'| sqrt(k m_red)."""
        x0 = np.asarray(x0, dtype=float).ravel()
        r_cm, v_cm, w, s, s_dot = x0[0:3], x0[3:6], x0[9:12], x0[12], x0[13]
        length, length_rate = (float(v) for v in self.length(0.0, p))
        line, line_rate = length + s, length_rate + s_dot
        d_dot = np.linalg.norm(np.asarray(self.to_relative(0.0, x0, p)).ravel()[9:12])
        orbit_rate = (np.linalg.norm(np.cross(r_cm, v_cm)) / np.dot(r_cm, r_cm)
                      if np.any(v_cm) else 0.0)
        values = dict(zip(self.params.names, np.asarray(p, dtype=float)))
        m1, m2 = values["m1_kg"], values["m2_kg"]
        m_red = m1 * m2 / (m1 + m2)
        k = values["stiffness_N"] / length
        omega = np.sqrt(k / m_red)
        tension = max(abs(float(self.static_tension(0.0, x0, p))),
                      3 * orbit_rate**2 * length * m_red, k * abs(s),
                      abs(s_dot) * np.sqrt(k * m_red))
        rate = max(orbit_rate, np.linalg.norm(w), abs(line_rate) / line)
        stretch = tension / k
        blocks = (max(np.linalg.norm(r_cm), line), max(np.linalg.norm(v_cm), d_dot), 1.0, rate)
        states = np.concatenate([np.repeat(blocks, 3),
                                 [stretch, max(stretch * omega, abs(s_dot)), 1.0]])
        return Scaling(states, states, tension, 1.0, length, length * rate)

    @staticmethod
    def in_regime(x: np.ndarray, taut: bool) -> np.ndarray:
        """The state x (15,) with its regime set: taut (the line pulls) or slack."""
        x = np.array(x, dtype=float)
        x[14] = 1.0 if taut else 0.0
        return x

    @staticmethod
    def snap_speed(x: np.ndarray) -> float:
        """The speed (m/s) at which the satellites stretch the line at state x: s'."""
        return float(np.asarray(x).ravel()[13])

    def regime_from_line(self, expr: ca.SX) -> ca.SX:
        """expr with the regime state replaced by the line's own: taut where g > 0, so
        T = max(0, g) (for a fixed-step map that does not stop at the regime's events)."""
        return ca.substitute(expr, self.x[14], ca.if_else(self.regime_expr > 0, 1.0, 0.0))

    def regime_period_s(self, p: np.ndarray) -> float:
        """The period of the line's longitudinal mode 2 pi sqrt(m_red / k) at L(0), s: the
        time scale on which it can go slack and snap taut again."""
        values = dict(zip(self.params.names, np.asarray(p, dtype=float)))
        m1, m2 = values["m1_kg"], values["m2_kg"]
        k = values["stiffness_N"] / float(self.length(0.0, p)[0])
        return 2 * np.pi * np.sqrt(m1 * m2 / (m1 + m2) / k)

    def initial_state(self, r_cm, v_cm, a_cm, libration, p):
        """The line along the libration's direction e with its rate (rad, rad/s), stretched
        by ``initial_stretch_m`` or the static stretch T0 / k, its stretch rate 0
        (l'(0) = L'(0)), taut if stretched; numbers or symbols."""
        length, length_rate = self.length(0.0, p)

        def state(stretch):
            d, d_dot = tether_vector(r_cm, v_cm, a_cm, length + stretch, length_rate,
                                     *libration)
            u = d / (length + stretch)
            w = (d_dot - length_rate * u) / (length + stretch)
            return ca.vertcat(r_cm, v_cm, u, w, stretch, 0.0, ca.if_else(stretch > 0, 1.0, 0.0))

        if not self._static_stretch:
            return state(p[self.params.names.index("initial_stretch_m")])
        stiffness = p[self.params.names.index("stiffness_N")] / length
        return state(self.static_tension(0.0, state(0.0), p) / stiffness)

    # ----------------------------------------------------------------- helpers
    def _build_core(self, length: LengthProfile) -> ca.Function:
        t, x, p = self.t, self.x, self.params.symbols
        m1, m2 = p["m1_kg"], p["m2_kg"]
        m = m1 + m2
        m_red = m1 * m2 / m
        length_expr = length.length(t, p)
        length_rate = ca.jacobian(length_expr, t)
        length_accel = ca.jacobian(length_rate, t)
        r_cm, v_cm, u, w, s, s_dot, taut = (x[0:3], x[3:6], x[6:9], x[9:12], x[12], x[13],
                                            x[14])
        line = length_expr + s
        line_rate = length_rate + s_dot
        pair = Pair.from_relative(r_cm, v_cm, line * u, line_rate * u + line * w, m1, m2,
                                  self.forces1, self.forces2)
        stiffness = p["stiffness_N"] / length_expr
        damping = 2 * p["damping_ratio"] * ca.sqrt(stiffness * m_red)
        regime = stiffness * s + damping * s_dot
        pull = taut * regime  # the regime's own, smooth, force law
        tension = taut * ca.fmax(regime, 0.0)
        gm1, rest1, gm2, rest2 = pair.split(t, p)
        zero = ca.SX.zeros(3)

        def xdot(rest1, rest2, pull):
            _, _, relative, a_cm = pair.accelerations(gm1, gm2, rest1, rest2, True)
            along = ca.dot(u, relative)
            spin = ca.dot(w, w)
            return ca.vertcat(
                v_cm, a_cm, w,
                (relative - along * u - 2 * line_rate * w) / line - spin * u,
                s_dot, along - pull / m_red + line * spin - length_accel, 0.0), a_cm

        ode, a_cm = xdot(rest1, rest2, pull)
        central = xdot(zero, zero, pull)[0]
        static = m_red * (ca.dot(u, pair.accelerations(gm1, gm2, rest1, rest2, True)[2])
                          + line * ca.dot(w, w) - length_accel)
        potential = pair.potential(t, p)
        energy = ca.SX(0, 1)
        if potential is not None and not ca.depends_on(length_expr, t) and self.conservative_line:
            energy = (0.5 * m * ca.dot(pair.v_cm, pair.v_cm)
                      + 0.5 * m_red * ca.dot(pair.d_dot, pair.d_dot) + potential
                      + 0.5 * taut * stiffness * s**2)
        transition = pair.transitions(t, p)
        transition_rate = time_derivative(transition, t, x, ode)
        kinks = pair.kinks(t, p)
        return ca.Function(
            "elastic_tether", [t, x, self.params.symbol],
            [ode, tension, regime, static, a_cm, length_expr, length_rate,
             ca.vertcat(pair.r1, pair.v1, pair.r2, pair.v2),
             ca.vertcat(pair.r_cm, pair.v_cm, pair.d, pair.d_dot), central,
             ca.vertcat(ca.norm_2(u) - 1, ca.dot(u, w)), energy, transition,
             transition_rate, kinks],
            ["t", "x", "p"],
            ["ode", "T", "g", "static_T", "a_cm", "L", "Ldot", "satellites", "relative",
             "central_ode", "invariants", "energy", "transition", "transition_rate", "kinks"])

    def _derive(self) -> None:
        t, x, p = self.t, self.x, self.params.symbol
        (self.ode_expr, self.tension_expr, self.regime_expr, static, a_cm, self.length_expr,
         length_rate, satellites, relative, self._central, invariants, energy,
         self.transition_expr, self.transition_rate_expr, self.kinks_expr) = self.core(t, x, p)
        self.xdot, self.alg = self.ode_expr, ca.SX(0, 1)
        self.stretch_expr = x[12]
        tp, names = [t, x, p], ["t", "x", "p"]
        self.tension = ca.Function("tension", tp, [self.tension_expr], names, ["T"])
        self.ode = ca.Function("ode", tp, [self.ode_expr], names, ["xdot"])
        self.regime = ca.Function("regime", tp, [self.regime_expr], names, ["g"])
        self.static_tension = ca.Function("static_tension", tp, [static], names, ["T"])
        self.length = ca.Function("length", [t, p], [self.length_expr, length_rate],
                                  ["t", "p"], ["L", "Ldot"])
        self.invariant_errors = ca.Function("invariant_errors", tp, ca.vertsplit(invariants),
                                            names, [i.name for i in self.invariants])
        self.extra_columns = ca.Function("extra_columns", tp, [x[12]], names,
                                         [name for name, _ in self.columns])
        self.to_satellites = ca.Function("to_satellites", tp, [satellites], names, ["s"])
        self.to_relative = ca.Function("to_relative", tp, [relative], names, ["y"])
        self.cm_acceleration = ca.Function("cm_acceleration", tp, [a_cm], names, ["a_cm"])
        self.conservative = energy.numel() > 0
        self.energy = (ca.Function("energy", tp, [energy], names, ["E"])
                       if self.conservative else None)
