"""Time-varying LQR tracking of an optimal length manoeuvre, sampled at the spool's step.

The spool is commanded every control step Delta: its jerk is the optimum's own jerk plus
a correction held over the step, L''' = L'''_ref(t) + u_k, with the correction chosen from
the measured state. The tracked state is z = (x, L, L', L''), the 12 states of
:class:`~tether_ocp.deployment.dynamics.DeploymentDynamics` and the spool's three, scaled
by the problem's state scale, the longest length, the rate and the acceleration limits.

* **The one-step map** z_{k+1} = F(z_k, u_k, t_k) is classical fourth-order Runge-Kutta
  (CasADi's ``rk`` integrator) over substeps of at most :data:`MAX_SUBSTEP_S`; the same map
  with another scenario's dynamics is the truth a closed loop flies, compiled
  (:func:`~tether_ocp.integrators.compiled.cached`) since a Monte Carlo takes it millions
  of times.
* **The linearisation** along the reference (the open loop: the optimum's jerk flown from
  the design start) is F's exact Jacobians, Phi_k = dF/dz and Gamma_k = dF/du, by
  algorithmic differentiation: the discrete model of the sampled controller, with no
  approximation of the hold.
* **The gains** minimise sum_k (y_k' W y_k + r (u_k / j_max)^2) + q_final y_N' W y_N, with
  y the tracked quantities' deviations from the reference over their units (Bryson's
  rule): alpha and beta over their final bounds, alpha' and beta' over the final rate
  bound, L over 1 % of the longest length, L' over the rate limit and L'' over the
  acceleration limit, linearised (y = C_k dz). The backward Riccati recursion
  P_k = Q_k + Phi_k' P_{k+1} (Phi_k - Gamma_k K_k), K_k = (R + Gamma_k' P_{k+1} Gamma_k)^-1
  Gamma_k' P_{k+1} Phi_k, Q_k = C_k' W C_k, gives u_k = -K_k (z_k - z_ref,k).
* **Saturation.** The command is clipped to the jerk limit, and further so that L'' ends
  the step within the acceleration limit, below the L'' at which the measured tension
  would fall to the margin (eq 19 is affine in L'', its slope the design model's), and L'
  within the rate limit (with the step's L'' held), in that order of precedence.

The feedback sees the state through the sensors (:mod:`.measurement`): without noise, the
whole state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import casadi as ca
import numpy as np

from tether_ocp.cores import local_cores
from tether_ocp.deployment.dynamics import DeploymentDynamics
from tether_ocp.deployment.measurement import Sensors
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.integrators.compiled import cached
from tether_ocp.scenario import TrackingWeights

LENGTH_UNIT_SHARE = 0.01
"""The length deviation's unit in the tracking cost: this share of the longest length."""

MAX_SUBSTEP_S = 1.0
"""The longest Runge-Kutta substep, s. On deploy_10m with every force, a step of 1 s
differs from two steps of DOP853's eighth-order formula by at most 2.5e-10 of the scaled
state (at release, where L/L' is 10 s, and at the end) and by 1e-15 elsewhere; CVODES
restarted on each step at a tolerance of 1e-10 is 1e-9 off on every step, at 16 times the
cost."""

SUBSTEPS_PER_LINE_PERIOD = 10
"""For a line with a mode of its own (the elastic line), the substeps per period of that
mode at the shortest length: RK4 then damps it by 4e-3 of its amplitude per period (its
amplification factor at omega h = 2 pi / 10), against 2 pi zeta (0.31 at zeta = 0.05) of
physical damping."""


class SpoolStep:
    """The one-step map of a model over a control step, the jerk correction held.

    Parameters
    ----------
    dynamics : the model (design or truth).
    problem : the statement: its scales and limits.
    reference : the optimal knots, whose jerk is commanded under the correction.
    control_step_s : the longest step the map is taken over, s: it sets the substeps.

    Attributes
    ----------
    scale : (n + 3,) the units of z: the model's state scale, the longest length, the rate
        and acceleration limits.
    substeps : the Runge-Kutta substeps of every step.
    """

    def __init__(self, dynamics: DeploymentDynamics, problem: DeploymentProblem,
                 reference: KnotProfile, control_step_s: float):
        s = problem.settings
        n = dynamics.state_size
        self.scale = np.concatenate([problem.state_scale_of(dynamics),
                                     [s.max_length_m, s.max_rate_m_s, s.max_accel_m_s2]])
        period = dynamics.line_period_s(min(s.initial_length_m, s.final_length_m))
        longest = (MAX_SUBSTEP_S if period is None
                   else min(MAX_SUBSTEP_S, period / SUBSTEPS_PER_LINE_PERIOD))
        self.substeps = max(1, math.ceil(control_step_s / longest - 1e-9))
        z, tau = ca.SX.sym("z", n + 3), ca.SX.sym("tau")
        u, t0, h, t = ca.SX.sym("u"), ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("t")
        scale = ca.DM(self.scale)
        z_si = z * scale
        x, spool = z_si[:n], z_si[n:]
        xdot, tension, libration = dynamics.function(t, x, spool)
        jerk_ref = reference.jerk(t, t0 + 0.5 * h)  # the step's own piece (it ends on knots)
        ode = h * ca.substitute(ca.vertcat(xdot, spool[1], spool[2], jerk_ref + u) / scale,
                                t, t0 + h * tau)  # tau in [0, 1] over a step of h s
        self.dae = {"x": z, "p": ca.vertcat(u, t0, h), "t": tau, "ode": ode}
        """The step's ODE in CasADi's integrator form: dz/dtau over tau in [0, 1], the
        parameters (u, t_k, h)."""
        integrator = ca.integrator("spool_step", "rk", self.dae, 0.0, 1.0,
                                   {"number_of_finite_elements": self.substeps,
                                    "simplify": True})
        z0, correction = ca.MX.sym("z0", n + 3), ca.MX.sym("u")
        start, length = ca.MX.sym("t0"), ca.MX.sym("h")
        z1 = integrator(x0=z0, p=ca.vertcat(correction, start, length))["xf"]
        self.map = ca.Function("step", [z0, correction, start, length], [z1])
        """(z_k, u, t_k, h) -> z_{k+1}: scaled states, the jerk correction (m/s^3) held over
        the step from t_k (s) of h (s)."""
        self.jacobians = ca.Function("step_jacobians", [z0, correction, start, length],
                                     [z1, ca.jacobian(z1, z0), ca.jacobian(z1, correction)])
        tracked = ca.vertcat(libration, spool)
        self.outputs = ca.Function("tracked", [t, z], [tracked, tension])
        """(t, z) -> the tracked quantities and the tension (:meth:`tracked`), symbolic."""
        observed = ca.vertcat(dynamics.relative(t, x, spool), spool)
        self._observed = ca.Function("observed", [t, z], [observed])
        self._dynamics, self._margin = dynamics, s.tension_margin_N
        self._advance_symbols = ([z0, correction, start, length],
                                 [z1, *self.outputs(start + length, z1),
                                  self._observed(start + length, z1)])

    @cached_property
    def _advance(self) -> ca.Function:
        """The map and the next state's outputs as one compiled Function (built on the
        first flight: a law's design needs only the map and its Jacobians)."""
        inputs, outputs = self._advance_symbols
        names = (["z", "u", "t0", "h"], ["z_next", "tracked", "tension", "observed"])
        key = ca.Function("spool_advance", inputs, outputs, *names).serialize()
        return cached("spool_advance", key, lambda jit: ca.Function(
            "spool_advance", inputs, outputs, *names, jit))[0]

    @cached_property
    def _taut(self) -> ca.Function:
        """(t, z, T) -> the L'' (m/s^2) at which the rigid design line carries the margin."""
        n = self._dynamics.state_size
        t, z, measured = ca.SX.sym("t"), ca.SX.sym("z", n + 3), ca.SX.sym("tension")
        z_si = z * ca.DM(self.scale)
        length_for = [self._dynamics.acceleration_for_tension(t, z_si[:n], z_si[n], z_si[n + 1],
                                                              level)
                      for level in (self._margin, measured)]
        return ca.Function("taut_accel", [t, z, measured],
                           [z_si[n + 2] + length_for[0] - length_for[1]])

    @cached_property
    def _tracked_jacobian(self) -> ca.Function:
        t, z = ca.SX.sym("t"), ca.SX.sym("z", self.scale.size)
        return ca.Function("tracked_jacobian", [t, z],
                           [ca.jacobian(self.outputs(t, z)[0], z)])

    def advance(self, z: np.ndarray, u: float, t_s: float, step_s: float
                ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """One step of the map from a scaled state at t_s (s) over step_s (s) with the
        correction u (m/s^3), compiled: the next state, its tracked quantities and tension
        (:meth:`tracked`) and what it shows the sensors (:meth:`observed`)."""
        z_next, tracked, tension, observed = self._advance(z, u, t_s, step_s)
        return (z_next.full().ravel(), tracked.full().ravel(), float(tension),
                observed.full().ravel())

    def observed(self, t_s: float, z: np.ndarray) -> np.ndarray:
        """(15,) what a scaled state shows the sensors, SI: r_cm, v_cm, d, d' (the relative
        layout of the rigid design model, whatever this model's line) and L, L', L''."""
        return self._observed(t_s, z).full().ravel()

    def tracked(self, t_s: float, z: np.ndarray) -> tuple[np.ndarray, float]:
        """(alpha, beta, alpha', beta' in rad and rad/s, L, L', L'' in SI) and the tension (N)
        of a scaled state at a time."""
        values, tension = self.outputs(t_s, z)
        return values.full().ravel(), float(tension)

    def taut_accel(self, t_s: float, z: np.ndarray, tension_N: float) -> float:
        """The L'' (m/s^2) at which the tether would carry the tension margin, given the
        tension (N) it carries at a scaled state (the slope dT/dL'' this model's): any
        larger L'' lowers the tension below the margin."""
        return float(self._taut(t_s, z, tension_N))

    def tracked_jacobian(self, t_s: float, z: np.ndarray) -> np.ndarray:
        """(7, n + 3) d(tracked quantities)/dz at a scaled state."""
        return self._tracked_jacobian(t_s, z).full()


class CorrectionPolicy(Protocol):
    """What chooses a step's jerk correction: a law (:class:`TrackingLaw`, or
    :class:`~tether_ocp.deployment.predictive.PredictiveLaw` around one)."""

    def correction(self, k: int, seen: np.ndarray, tension_seen_N: float,
                   jerk_limit_m_s3: float) -> float:
        ...


@dataclass(frozen=True)
class TrackingLaw:
    """A TVLQR law along a reference.

    Attributes
    ----------
    times_s : (N + 1,) the control instants, s: every Delta and every knot (the
        reference's jerk jumps there, so no step straddles one), the last t_f.
    reference : (N + 1, 15) the reference's scaled states there.
    gains : (N, 15) K_k, in jerk-limit units per scaled state.
    step : the design model's one-step map.
    cost_to_go : (N + 1, 15, 15) P_k (None for a law rebuilt from its gains alone).
    """

    times_s: np.ndarray
    reference: np.ndarray
    gains: np.ndarray
    step: SpoolStep
    cost_to_go: np.ndarray | None = None

    @cached_property
    def reference_tracked(self) -> np.ndarray:
        """(N + 1, 7) the tracked quantities of the reference at the instants (the
        deviations of a flight are measured from them), evaluated once per law."""
        return np.array([self.step.tracked(t, z)[0]
                         for t, z in zip(self.times_s, self.reference)])

    @cached_property
    def reference_jerk(self) -> np.ndarray:
        """(N,) the reference's mean jerk over each step, m/s^3 (its L'' change over the
        step): what the saturation and the predictive law bound the correction around."""
        return np.diff(self.reference[:, 14]) * self.step.scale[14] / np.diff(self.times_s)

    def correction(self, k: int, seen: np.ndarray, tension_seen_N: float,
                   jerk_limit_m_s3: float) -> float:
        """The jerk correction (m/s^3) over step k from the measured scaled state,
        -K_k (z_k - z_ref,k) (the tension is for laws that use it)."""
        return -float(self.gains[k] @ (seen - self.reference[k])) * jerk_limit_m_s3

    def start(self, dynamics: DeploymentDynamics, length_m: float, rate_m_s: float,
              libration: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """A flight's start on a model, SI: its initial state (:meth:`DeploymentDynamics.
        initial_state`, the libration given or the scenario's), L(0), L'(0) and the
        reference's own L''(0) (the spool's command at release)."""
        accel = self.reference[0][14] * self.step.scale[14]
        x0 = dynamics.initial_state(length_m, rate_m_s, libration, accel)
        return np.concatenate([x0, [length_m, rate_m_s, accel]])



def weight_diagonal(weights: TrackingWeights) -> np.ndarray:
    """(7,) the weights of (alpha, beta, alpha', beta', L, L', L'')."""
    return np.array([weights.q_alpha, weights.q_beta, weights.q_alpha_dot, weights.q_beta_dot,
                     weights.q_length, weights.q_rate, weights.q_accel])


def tracked_units(problem: DeploymentProblem) -> np.ndarray:
    """(7,) the units of (alpha, beta, alpha', beta', L, L', L'') in the cost (rad, rad/s,
    m, m/s, m/s^2): the final bounds, 1 % of the longest length and the spool limits."""
    s = problem.settings
    return np.array([s.final_alpha_max_rad, s.final_beta_max_rad, s.final_rate_max_rad_s,
                     s.final_rate_max_rad_s, LENGTH_UNIT_SHARE * s.max_length_m,
                     s.max_rate_m_s, s.max_accel_m_s2])


def design_law(problem: DeploymentProblem, reference: KnotProfile, t_f_s: float,
               control_step_s: float, weights: TrackingWeights = TrackingWeights()
               ) -> TrackingLaw:
    """The TVLQR law of the module docstring along the reference knots, flown by the
    design model from the design start over t_f (s).

    The instants are every control step up to t_f and the knots between.
    """
    if not control_step_s > 0:
        raise ValueError(f"control_step_s = {control_step_s}: must be > 0")
    step = SpoolStep(problem.dynamics, problem, reference, control_step_s)
    grid = np.append(np.arange(0.0, t_f_s, control_step_s), t_f_s)
    times = np.unique(np.concatenate([grid, reference.knots[:, 0]]).clip(0.0, t_f_s))
    times = times[np.concatenate([[True], np.diff(times) > 1e-6 * control_step_s])]
    times[-1] = t_f_s
    count = times.size - 1
    s = problem.settings
    z = np.concatenate([problem.initial_state, [s.initial_length_m, s.initial_rate_m_s,
                                                reference.evaluate(0.0)[2][0]]]) / step.scale
    reference_states = np.empty((count + 1, 15))
    reference_states[0] = z
    steps = np.diff(times)
    for k in range(count):  # the map a closed loop flies, so that no error stays zero
        reference_states[k + 1] = step.map(reference_states[k], 0.0, times[k],
                                           steps[k]).full().ravel()
    _, phi, gamma = step.jacobians.map(count, "thread", local_cores())(
        reference_states[:-1].T, np.zeros(count), times[:-1], steps)
    transitions = phi.full().reshape(15, count, 15).transpose(1, 0, 2)
    inputs = gamma.full().T * s.max_jerk_m_s3  # per jerk-limit unit
    weight = np.diag(weight_diagonal(weights) / tracked_units(problem)**2)

    def running(k):
        c = step.tracked_jacobian(times[k], reference_states[k])
        return c.T @ weight @ c

    cost = np.empty((count + 1, 15, 15))
    cost[-1] = weights.q_final * running(count)
    gains = np.empty((count, 15))
    for k in range(count - 1, -1, -1):
        phi, gamma, p = transitions[k], inputs[k], cost[k + 1]
        gains[k] = (gamma @ p @ phi) / (weights.r + gamma @ p @ gamma)
        p_k = running(k) + phi.T @ p @ (phi - np.outer(gamma, gains[k]))
        cost[k] = 0.5 * (p_k + p_k.T)
    return TrackingLaw(times, reference_states, gains, step, cost)


@dataclass(frozen=True)
class ClosedLoopRun:
    """A closed loop flown at the control instants.

    Attributes
    ----------
    times_s : (N + 1,) the instants, s.
    states : (N + 1, 15) what the truth showed the sensors, SI (:meth:`SpoolStep.observed`).
    tracked : (N + 1, 7) alpha, beta, alpha', beta' (rad, rad/s), L, L', L''.
    tension_N : (N + 1,) the tension at the instants, N.
    correction : (N,) the jerk correction held over each step, m/s^3.
    saturated : (N,) whether a limit clipped it.
    cost : the tracking cost of the module docstring, flown.
    """

    times_s: np.ndarray
    states: np.ndarray
    tracked: np.ndarray
    tension_N: np.ndarray
    correction: np.ndarray
    saturated: np.ndarray
    cost: float


def fly(law: TrackingLaw, truth: SpoolStep, start: np.ndarray, problem: DeploymentProblem,
        weights: TrackingWeights = TrackingWeights(), *, feedback: bool = True,
        saturate: bool = True, sensors: Sensors | None = None,
        policy: CorrectionPolicy | None = None) -> ClosedLoopRun:
    """Fly the truth's one-step map from ``start`` (its n + 3 states, SI) under the law:
    u_k = -K_k (z_k - z_ref,k) with z_k what the truth shows the sensors
    (:meth:`SpoolStep.observed`) as they measure it (exactly without them), or the
    correction of ``policy`` (a receding-horizon law around this one), clipped to the
    limits (module docstring) if ``saturate``; with ``feedback`` False the open loop: the
    optimum's jerk program, uncorrected (u = 0)."""
    s = problem.settings
    count = law.gains.shape[0]
    units = tracked_units(problem)
    weight = weight_diagonal(weights) / units**2
    unit = law.step.scale  # the design model's: the law's
    z = np.asarray(start, dtype=float) / truth.scale
    states, tracked = np.empty((count + 1, 15)), np.empty((count + 1, 7))
    tension = np.empty(count + 1)
    correction, saturated = np.zeros(count), np.zeros(count, dtype=bool)
    reference_tracked = law.reference_tracked
    cost = 0.0
    tracked[0], tension[0] = truth.tracked(law.times_s[0], z)
    observed = truth.observed(law.times_s[0], z)
    for k in range(count + 1):
        states[k] = observed
        deviation = tracked[k] - reference_tracked[k]
        cost += (weights.q_final if k == count else 1.0) * float(deviation**2 @ weight)
        if k == count:
            break
        step = law.times_s[k + 1] - law.times_s[k]
        u = 0.0
        if feedback:
            seen, tension_seen = (sensors.measure(observed / unit, tension[k]) if sensors
                                  else (observed / unit, tension[k]))
            u = (policy or law).correction(k, seen, tension_seen, s.max_jerk_m_s3)
            if saturate:
                taut = law.step.taut_accel(law.times_s[k], seen, tension_seen)
                clipped = _within_limits(u, seen[13] * unit[13], observed[14], problem, step,
                                         law.reference_jerk[k],
                                         max(taut, law.reference[k + 1][14] * unit[14]))
                saturated[k], u = clipped != u, clipped
        correction[k] = u
        cost += weights.r * (u / s.max_jerk_m_s3)**2
        z, tracked[k + 1], tension[k + 1], observed = truth.advance(z, u, law.times_s[k], step)
    return ClosedLoopRun(law.times_s, states, tracked, tension, correction, saturated, cost)


def _within_limits(u: float, rate: float, accel: float, problem: DeploymentProblem,
                   step_s: float, jerk_ref: float, taut_accel: float) -> float:
    """The correction u (m/s^3) clipped so that the jerk stays within its limit, then, as
    far as that allows, L'' ends the step within its limit, then below ``taut_accel`` (the
    L'' that keeps the measured tension at the margin, or the reference's own where that
    rides the margin), then L' within its limit: each
    later limit only narrows what the earlier ones leave, and when it cannot be met the
    nearest value that keeps the earlier ones is taken."""
    s = problem.settings
    limits = [(-s.max_jerk_m_s3, s.max_jerk_m_s3),
              ((-s.max_accel_m_s2 - accel) / step_s, (s.max_accel_m_s2 - accel) / step_s),
              (-math.inf, (taut_accel - accel) / step_s),
              (2 * (-s.max_rate_m_s - rate - accel * step_s) / step_s**2,
               2 * (s.max_rate_m_s - rate - accel * step_s) / step_s**2)]
    low, high = -math.inf, math.inf
    for limit_low, limit_high in limits:
        limit_low, limit_high = limit_low - jerk_ref, limit_high - jerk_ref
        if limit_low > high or limit_high < low:  # out of reach: as near as the others allow
            low = high = min(max(limit_low if limit_low > high else limit_high, low), high)
            break
        low, high = max(low, limit_low), min(high, limit_high)
    return min(max(u, low), high)
