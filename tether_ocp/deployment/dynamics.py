"""The propagation model with the tether length as a control: what the NLP integrates.

The optimiser decides L(t) through its jerk, so L, L' and L'' are NLP variables, not a
fixed profile. :class:`NodeLength` is a :class:`tether_ocp.dynamics.length.LengthProfile` whose
value, rate and acceleration at a node time are parameters; the scenario's own
:class:`tether_ocp.dynamics.rigid.RigidTether` (every force, the relative layout) is built on it,
and the node time is then set to t. The result is the same DAE and the same eq 19
tension that propagation uses, as functions of (t, x, q) with q = (L, L', L''):
nothing of the dynamics is written again here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import casadi as ca
import numpy as np

from tether_ocp.libration import libration_state
from tether_ocp.parameters import Parameter
from tether_ocp.scenario import Scenario
from tether_ocp.simulation import build_model, initial_state

_NODE = ("node_length_m", "node_length_rate_m_s", "node_length_accel_m_s2")


class NodeLength:
    """L(t) = L + L' (t - t_node) + L'' (t - t_node)^2 / 2 with (L, L', L'', t_node) as
    the parameters ``node_length_m``, ``node_length_rate_m_s``, ``node_length_accel_m_s2``
    and ``node_time_s``: at t = t_node the model sees the length, rate and acceleration
    given, whatever profile they come from."""

    def __init__(self, length_m: float):
        self.parameters = (
            Parameter(_NODE[0], float(length_m), "m", "tether length at the node"),
            Parameter(_NODE[1], 0.0, "m/s", "length rate at the node"),
            Parameter(_NODE[2], 0.0, "m/s^2", "length acceleration at the node"),
            Parameter("node_time_s", 0.0, "s", "time of the node"),
        )

    def length(self, t: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
        tau = t - p["node_time_s"]
        return p[_NODE[0]] + p[_NODE[1]] * tau + 0.5 * p[_NODE[2]] * tau**2


class DeploymentDynamics:
    """A scenario's tether model (relative layout) driven by q = (L, L', L'').

    Parameters
    ----------
    scenario : the scenario; its forces, masses and orbit are used as they are.
    tether_model : the line: ``"rigid"`` (the design model, whatever the scenario's) or
        ``"scenario"`` (its [tether] model: the truth a closed loop flies).

    Attributes
    ----------
    function : ``(t, x, q) -> (xdot, T, libration)``: the state derivative, the tension
        (N; eq 19 for the rigid line, the spring-damper's for the elastic one, its regime
        from the line's own stretch) and (alpha, beta, alpha_dot, beta_dot) in rad and
        rad/s (:func:`tether_ocp.libration.libration_state`), for t in s, x the model's
        states in SI units (the rigid line's 12: r_cm, v_cm, d, d') and q (3,) in m, m/s,
        m/s^2.
    relative : ``(t, x, q) -> (r_cm, v_cm, d, d')`` (12,): what GPS measures.
    state_size : the model's states (12 rigid, 15 elastic).
    model : the tether model built on :class:`NodeLength`.
    mean_motion_rad_s : the orbit's mean motion at the initial state.
    """

    def __init__(self, scenario: Scenario, tether_model: str = "rigid"):
        relative = scenario.updated({"propagation": {"layout": "relative"}})
        model = build_model(relative, length=NodeLength(scenario.tether.length_m),
                            tether_model=None if tether_model == "scenario" else tether_model)
        self.model, self._scenario = model, relative
        self.state_size = model.x.numel()
        names = model.params.names
        p_values = model.params.values()
        t, x, q = model.t, model.x, ca.SX.sym("q", 3)
        node = [model.params.symbols[name] for name in _NODE]
        node_time = model.params.symbols["node_time_s"]
        others = [i for i, name in enumerate(names) if name not in (*_NODE, "node_time_s")]
        fixed = ca.vertcat(*[model.params.symbol[i] for i in others])
        old = ca.vertcat(*node, node_time, fixed)
        new = ca.vertcat(q, t, ca.DM(p_values[others]))
        p = model.params.symbol
        xdot, tension, a_cm, pair = ca.substitute(
            [model.regime_from_line(model.ode_expr), model.regime_from_line(model.tension_expr),
             model.cm_acceleration(t, x, p), model.to_relative(t, x, p)], [old], [new])
        r_cm, v_cm, d, d_dot = pair[0:3], pair[3:6], pair[6:9], pair[9:12]
        self.function = ca.Function(
            "deployment_dynamics", [t, x, q],
            [xdot, tension, ca.vertcat(*libration_state(r_cm, v_cm, a_cm, d, d_dot))],
            ["t", "x", "q"], ["xdot", "T", "libration"])
        self.relative = ca.Function("relative", [t, x, q], [pair], ["t", "x", "q"], ["y"])
        # eq 19 is linear in L'': T = T(L'' = 0) + dT/dL'' L''
        self._tension_parts = ca.Function(
            "tension_parts", [t, x, q],
            [ca.substitute(tension, q[2], 0), ca.jacobian(tension, q[2])])
        self._p_values, self._names = p_values, names
        x0 = self.initial_state(scenario.tether.length_m, 0.0)
        self.mean_motion_rad_s = float(np.linalg.norm(np.cross(x0[0:3], x0[3:6]))
                                       / np.dot(x0[0:3], x0[0:3]))

    def line_period_s(self, length_m: float) -> float | None:
        """The period of the line's own mode at the length given (s), None for the rigid
        line: the time scale a one-step map of the model must resolve or damp."""
        p = self._p_values.copy()
        p[self._names.index(_NODE[0])] = length_m
        return self.model.regime_period_s(p)

    def state_scale(self, length_m: float, swing_m_s: float) -> np.ndarray:
        """The size of each state at the initial state: |r_cm|, |v_cm|, and for the
        rigid line ``length_m`` for d and ``swing_m_s`` for d'; for another line its own
        scales (:meth:`~tether_ocp.dynamics.base.TetherDynamics.state_scales`)."""
        x0 = self.initial_state(self._scenario.tether.length_m, 0.0)
        if self.model.name == "rigid":
            return np.repeat([np.linalg.norm(x0[0:3]), np.linalg.norm(x0[3:6]), length_m,
                              swing_m_s], 3)
        return np.asarray(self.model.state_scales(x0, self._p_values).states, dtype=float)

    def acceleration_for_tension(self, t, x, length, rate, tension):
        """The L'' (m/s^2) at which the rigid tether carries the given tension (N): what a
        tension-controlled spool does (symbols or numbers)."""
        free, slope = self._tension_parts(t, x, ca.vertcat(length, rate, 0))
        return (tension - free) / slope

    def propagate(self, x0: np.ndarray, times_s: np.ndarray,
                  acceleration: Callable[[ca.SX, ca.SX, ca.SX, ca.SX], ca.SX],
                  length_m: float, rate_m_s: float, scale: np.ndarray,
                  rtol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
        """Integrate the dynamics with the length as two more states, driven by
        L'' = acceleration(t, x, L, L') (a CasADi expression builder), from x0 (12,),
        L(0), L'(0) over increasing times from 0 (s).

        CVODES (BDF) on the states divided by ``scale`` (14,: the 12 states, L, L');
        used for initial guesses and for the closed-loop baseline, not for verification
        (that is :func:`tether_ocp.simulate`'s job).

        Returns
        -------
        states (n, 12) in SI units, and (n, 3) L (m), L' (m/s), L'' (m/s^2).
        """
        t, y = ca.SX.sym("t"), ca.SX.sym("y", 14)
        s = ca.DM(scale)
        x, length, rate = y[:12] * s[:12], y[12] * s[12], y[13] * s[13]
        accel = acceleration(t, x, length, rate)
        xdot = self.function(t, x, ca.vertcat(length, rate, accel))[0]
        ode = ca.vertcat(xdot, rate, accel) / s
        times_s = np.asarray(times_s, dtype=float)
        integrator = ca.integrator("deployment_propagation", "cvodes",
                                   {"x": y, "t": t, "ode": ode}, float(times_s[0]),
                                   list(times_s[1:]),
                                   {"reltol": rtol, "abstol": rtol, "max_num_steps": 200_000,
                                    "linear_multistep_method": "bdf"})
        y0 = np.concatenate([x0, [length_m, rate_m_s]]) / np.asarray(scale)
        out = np.column_stack([y0, np.asarray(integrator(x0=y0)["xf"])]).T * np.asarray(scale)
        accel_of = ca.Function("acceleration", [t, y], [accel]).map(times_s.size)
        accels = np.asarray(accel_of(times_s, (out / np.asarray(scale)).T)).ravel()
        return out[:, :12], np.column_stack([out[:, 12:14], accels])

    def initial_state(self, length_m: float, rate_m_s: float,
                      libration: tuple[float, float, float, float] | None = None,
                      accel_m_s2: float = 0.0) -> np.ndarray:
        """x0: the scenario's orbit and libration (or the one given: alpha, beta in rad,
        their rates in rad/s) with |d| = L(0), relative rate L'(0)
        (:func:`tether_ocp.simulation.initial_state`); an elastic line at the static
        stretch of the tension it carries with L''(0) = ``accel_m_s2``."""
        p = self._p_values.copy()
        for name, value in zip(_NODE, (length_m, rate_m_s, accel_m_s2)):
            p[self._names.index(name)] = value
        return initial_state(self._scenario, self.model, p, libration)
