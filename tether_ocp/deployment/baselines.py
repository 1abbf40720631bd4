"""The classic length manoeuvres to judge the optimum against, each propagated with the full
model.

* **Constant deceleration** (deployment) from the ejection speed to rest at L_f: L'' = -a
  with a = L'(0)^2 / (2 (L_f - L0)) nearly (the jerk limit adds a ramp of L'' back to zero at
  the end, solved for so that L stops exactly at L_f). It keeps the tension up (braking
  pulls the tether taut) but ends with the tether lagging and turning backwards at about
  -n: tens of degrees of libration that then never decay.
* **Constant rate** (retrieval): reel in at the rate limit, with smoothstep ramps from and
  to rest within the acceleration and jerk limits. As L shrinks the Coriolis term spins the
  line up (its angular momentum about the centre of mass, (alpha' + n) L^2, is nearly
  kept over a fast retrieval), the instability retrieval is known for.
* **Rupp's tension control law** (C. C. Rupp, "A tether tension control law for tethered
  subsatellites deployed along local vertical", NASA TM X-64963, 1975): the spool holds the
  tension at T = m_red n^2 [a (L - L_c) + b L'/n + 3 L_c], commanded length L_c = L_f,
  m_red = m1 m2 / m. 3 m_red n^2 L_c is the equilibrium tension, a > 3 and b > 0 make L = L_c
  stable and couple the libration into the length so that it is damped; the same law run
  in reverse (L_c below L0) retrieves, and with L_c = L0 it damps a libration. Tuned to the
  same limits here: the length loop is critically damped with the rate that just stops the
  initial rate at L_f without overshoot in the linear model,
  omega = max(abs(L'(0)) / (abs(L_f - L0) n), 1), a = 3 + omega^2, b = 2 omega (in units
  of n). The closed loop is integrated with the length as a state (L'' is what makes the
  tether carry the commanded tension, :meth:`DeploymentDynamics.acceleration_for_tension`),
  sampled into knots, and those are propagated like any profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.deployment.verification import ProfileRun, propagate_profile
from tether_ocp.simulation import SlackTetherError

LAW_KNOT_STEP_S = 30.0
"""Spacing of the knots sampled from the closed-loop tension-law deployment, s (its quintic
pieces follow the closed-loop L(t), whose time scale is ~1/n, to ~1e-8 m)."""


def constant_deceleration(problem: DeploymentProblem) -> KnotProfile:
    """The constant-deceleration profile from the ejection speed to rest at L_f, with a
    ramp of L'' at the jerk limit at the end (three knots: exact cubic pieces).

    Raises
    ------
    ValueError : no ejection speed, or the deceleration it needs exceeds the limit, or the
        jerk limit cannot end it within the distance.
    """
    s = problem.settings
    v0, distance, jerk = s.initial_rate_m_s, s.final_length_m - s.initial_length_m, s.max_jerk_m_s3
    if v0 <= 0:
        raise ValueError("no ejection speed: nothing to decelerate")

    # Decelerating at a, then ramping L'' from -a back to 0 at the jerk limit (ramp a/j,
    # entered at v1 = a^2 / (2 j)), covers (v0^2 - v1^2) / (2 a) + a^3 / (6 j^2); equal to the
    # distance D where g(a) = a^4 / (12 j^2) - 2 D a + v0^2 = 0: the smallest positive root
    # (near v0^2 / (2 D), the ramp's share being small), polished by Newton's method.
    quartic = np.array([1 / (12 * jerk**2), 0.0, 0.0, -2 * distance, v0**2])
    positive = [r.real for r in np.roots(quartic) if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0]
    if not positive:
        raise ValueError(f"no constant deceleration stops {v0:g} m/s within {distance:g} m "
                         f"with the jerk limited to {jerk:g} m/s^3")
    a = float(min(positive))
    for _ in range(2):
        a -= np.polyval(quartic, a) / np.polyval(np.polyder(quartic), a)
    if a > s.max_accel_m_s2:
        raise ValueError(f"stopping from {v0:g} m/s within {distance:g} m needs a deceleration "
                         f"of {a:.3g} m/s^2, above max_accel_m_s2 = {s.max_accel_m_s2:g}")
    ramp = a / jerk
    v1 = 0.5 * a * ramp
    t1 = (v0 - v1) / a
    l1 = s.initial_length_m + (v0**2 - v1**2) / (2 * a)
    return KnotProfile([0.0, t1, t1 + ramp], [s.initial_length_m, l1, s.final_length_m],
                       [v0, v1, 0.0], [-a, -a, 0.0])


def constant_rate(problem: DeploymentProblem) -> KnotProfile:
    """The constant-rate retrieval of the module docstring: from rest at L0 to rest at L_f
    at the rate limit, each ramp the quintic smoothstep whose peak acceleration
    (15/8 v/t_r) and jerk (10 v/t_r^2) are within the limits.

    Raises
    ------
    ValueError : not a retrieval from rest to rest, or too short for the two ramps.
    """
    s = problem.settings
    if s.manoeuvre != "retrieval" or s.initial_rate_m_s != 0 or s.final_rate_m_s != 0:
        raise ValueError("a constant-rate retrieval goes from rest to rest, inwards")
    v = s.max_rate_m_s
    ramp = max(15 / 8 * v / s.max_accel_m_s2, math.sqrt(10 * v / s.max_jerk_m_s3))
    cruise = (s.initial_length_m - s.final_length_m - v * ramp) / v
    if cruise < 0:
        raise ValueError(f"the {s.initial_length_m - s.final_length_m:g} m retrieval is "
                         f"shorter than its two ramps to {v:g} m/s")
    times = np.cumsum([0.0, ramp, cruise, ramp])
    lengths = [s.initial_length_m, s.initial_length_m - 0.5 * v * ramp,
               s.final_length_m + 0.5 * v * ramp, s.final_length_m]
    return KnotProfile(times, lengths, [0.0, -v, -v, 0.0], [0.0] * 4)


@dataclass(frozen=True)
class RuppGains:
    """The gains of Rupp's law, dimensionless (length in m, rate in units of n)."""

    a: float
    b: float

    @classmethod
    def critically_damped(cls, problem: DeploymentProblem) -> "RuppGains":
        """The gains of the module docstring: critical damping at the rate that stops the
        ejection at L_f."""
        s = problem.settings
        distance = abs(s.final_length_m - s.initial_length_m)
        omega = (abs(s.initial_rate_m_s) / (distance * problem.dynamics.mean_motion_rad_s)
                 if distance > 0 else 0.0)
        omega = max(omega, 1.0)  # at least the orbital rate, so that a > 3 holds
        return cls(3.0 + omega**2, 2.0 * omega)


def rupp_law(problem: DeploymentProblem) -> KnotProfile:
    """The deployment Rupp's law makes over the horizon, as knots every LAW_KNOT_STEP_S."""
    s = problem.settings
    gains = RuppGains.critically_damped(problem)
    dynamics, n = problem.dynamics, problem.dynamics.mean_motion_rad_s
    reduced_mass, commanded = problem.scenario.satellites.reduced_mass_kg, s.final_length_m
    horizon = problem.horizon_s
    count = max(2, math.ceil(horizon / LAW_KNOT_STEP_S))
    times = np.linspace(0.0, horizon, count + 1)

    def acceleration(t, x, length, rate):
        tension = reduced_mass * n**2 * (gains.a * (length - commanded) + gains.b * rate / n
                                         + 3 * commanded)
        return dynamics.acceleration_for_tension(t, x, length, rate, tension)

    _, profile = problem.propagate(times, acceleration)
    return KnotProfile(times, *profile.T)


@dataclass
class BaselineResult:
    """A baseline propagated over the horizon, with the figures the issue asks for.

    Attributes
    ----------
    name : the baseline's name (:func:`baselines`).
    run : the propagation (None if the baseline cannot be built: see ``message``).
    tension_min_N : the minimum of the continuous tension over the horizon, N.
    bounds_met_t_s : the first output time at which the final conditions hold at once
        (:meth:`ProfileRun.within_final_bounds`: deployed, the four libration bounds), s,
        or None within the horizon.
    settled_t_s : the time from which they hold up to the horizon, s, or None.
    message : one line.
    """

    name: str
    run: ProfileRun | None
    tension_min_N: float | None
    bounds_met_t_s: float | None
    settled_t_s: float | None
    message: str

    def summary(self) -> dict:
        """JSON-ready figures (also the profile's extremes)."""
        figures = {"name": self.name, "tension_min_N": self.tension_min_N,
                   "bounds_met_t_s": self.bounds_met_t_s, "settled_t_s": self.settled_t_s,
                   "message": self.message}
        if self.run is not None:
            libration = np.degrees(np.abs(self.run.libration[:, 0:2]))
            figures.update(length_max_m=self.run.profile.derivative_range(0)[1],
                           alpha_max_deg=float(libration[:, 0].max()),
                           beta_max_deg=float(libration[:, 1].max()))
        return figures


def baselines(problem: DeploymentProblem) -> tuple[tuple[str, object], ...]:
    """(name, profile builder) of the manoeuvre's baselines."""
    manoeuvre = problem.settings.manoeuvre
    if manoeuvre == "deployment":
        return ("constant deceleration", constant_deceleration), ("Rupp tension law", rupp_law)
    if manoeuvre == "retrieval":
        return (("constant rate", constant_rate),
                ("Rupp tension law in reverse", rupp_law))
    return (("Rupp tension law", rupp_law),)


def evaluate_baselines(problem: DeploymentProblem, progress=None) -> list[BaselineResult]:
    """Both baselines over the problem's horizon (at the scenario's output step), each with
    its figures."""
    step = problem.scenario.propagation.output_step_s
    horizon = problem.horizon_s
    results = []
    for name, build in baselines(problem):
        try:  # a baseline the limits rule out, or whose tether is slack from the start
            profile = build(problem)
            run = propagate_profile(problem, profile, horizon, step, progress)
        except SlackTetherError:  # (a ValueError too)
            results.append(BaselineResult(name, None, None, None, None,
                                          f"{name}: the tether is slack from t = 0"))
            continue
        except ValueError as err:
            results.append(BaselineResult(name, None, None, None, None, f"{name}: {err}"))
            continue
        within = run.within_final_bounds(problem)
        t = run.trajectory.t_s
        met = float(t[np.argmax(within)]) if within.any() else None
        settled = float(t[np.flatnonzero(~within)[-1] + 1]) if (
            within[-1] and not within.all()) else (float(t[0]) if within.all() else None)
        orbits = horizon / (2 * math.pi / problem.dynamics.mean_motion_rad_s)
        when = (f"meets the final libration bounds at t = {met:.0f} s" if met is not None else
                f"never meets the final libration bounds within {orbits:.3g} orbits")
        results.append(BaselineResult(
            name, run, run.tension_min_N, met, settled,
            f"{name}: {when}; minimum tension {run.tension_min_N:.4g} N"))
    return results
