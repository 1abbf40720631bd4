"""Initial points for the local solver: a profile, propagated, becomes a consistent guess.

The built-in starts (DESIGN.md: a local solver needs a sensible start, and a second one
if the first fails). For a min-time deployment: the constant-deceleration baseline (brake
from the ejection speed to rest at L_f, then hold) laid over one in-plane libration period
2 pi / (sqrt(3) n) (the optimum uses about half of one to turn the tether's lag into a
swing and brake it), then over half of that. For min-effort, whose t_f is fixed: the same
profile, then Rupp's tension-law deployment (:mod:`tether_ocp.deployment.baselines`).
Without an ejection speed, and for damping, the profile is a smoothstep from (L0, L'(0)) to
(L_f, L'(t_f)) over that period. A retrieval starts from a smoothstep in log L over the
horizon: it reels in at a rate proportional to the length, so the Coriolis term's push on
the libration, -2 (L'/L)(alpha' + n), stays small and nearly steady and the line follows an
equilibrium a few degrees off the vertical instead of spinning up (a smoothstep in L over
one period ends at 0.5 m still reeling in and tumbles); then Rupp's law in reverse. The
states of a guess
are those its profile produces under the problem's dynamics, so only the final libration
(and whatever bound the profile breaks) is infeasible at the start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tether_ocp.deployment.baselines import LAW_KNOT_STEP_S, constant_deceleration, rupp_law
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile, quintic_coefficients
from tether_ocp.deployment.transcription import CollocationNLP, Guess


@dataclass(frozen=True)
class Start:
    """A built-in start: its name, the profile it follows (built when needed) and its t_f."""

    name: str
    profile: Callable[[], KnotProfile]
    t_f_s: float


def built_in_starts(problem: DeploymentProblem) -> list[Start]:
    """The starts of the module docstring, in the order they are tried."""
    s = problem.settings
    if s.manoeuvre == "deployment" and s.initial_rate_m_s > 0:
        braking, name = (lambda: constant_deceleration(problem)), "constant deceleration, then hold"
    else:
        period = _libration_period(problem)
        braking, name = (lambda: KnotProfile([0.0, period], [s.initial_length_m, s.final_length_m],
                                             [s.initial_rate_m_s, s.final_rate_m_s],
                                             [0.0, 0.0])), "smoothstep"
    if s.manoeuvre == "retrieval":
        horizon = problem.horizon_s
        law = rupp_law(problem)
        settled = _settled_time(problem, law)
        return [Start(f"smoothstep in log L, over {horizon:.0f} s",
                      lambda: logarithmic_smoothstep(problem, horizon), horizon),
                Start(f"Rupp's tension law in reverse, over {settled:.0f} s",
                      lambda: law, settled)]
    if not problem.min_time:
        horizon = problem.horizon_s
        return [Start(f"{name}, over {horizon:.0f} s", braking, horizon),
                Start(f"Rupp's tension law, over {horizon:.0f} s",
                      lambda: rupp_law(problem), horizon)]
    first = min(_libration_period(problem), problem.horizon_s)
    return [Start(f"{name}, over {first:.0f} s", braking, first),
            Start(f"{name}, over {first / 2:.0f} s", braking, first / 2)]


def logarithmic_smoothstep(problem: DeploymentProblem, t_f_s: float) -> KnotProfile:
    """The profile whose log L is the quintic from (log L0, L'(0)/L0, 0) to
    (log L_f, L'(t_f)/L_f, 0) over t_f (s), sampled into knots every LAW_KNOT_STEP_S."""
    s = problem.settings
    coefficients = quintic_coefficients(0.0, t_f_s, math.log(s.initial_length_m),
                                        math.log(s.final_length_m),
                                        s.initial_rate_m_s / s.initial_length_m,
                                        s.final_rate_m_s / s.final_length_m, 0.0, 0.0)
    times = np.linspace(0.0, t_f_s, int(math.ceil(t_f_s / LAW_KNOT_STEP_S)) + 1)
    log_length = np.polynomial.Polynomial(coefficients, domain=[0.0, t_f_s], window=[0.0, 1.0])
    growth, curvature = log_length.deriv(1)(times), log_length.deriv(2)(times)
    length = np.exp(log_length(times))
    return KnotProfile(times, length, length * growth, length * (curvature + growth**2))


def _settled_time(problem: DeploymentProblem, profile: KnotProfile) -> float:
    """The first knot time from which a profile stays within 1e-3 of the manoeuvre's
    length change of L_f (the horizon if it never does)."""
    s = problem.settings
    times, lengths = profile.knots[:, 0], profile.knots[:, 1]
    near = np.abs(lengths - s.final_length_m) <= 1e-3 * abs(s.final_length_m
                                                            - s.initial_length_m)
    if not near[-1]:
        return problem.horizon_s
    return float(times[np.flatnonzero(~near)[-1] + 1]) if not near.all() else float(times[-1])


def _libration_period(problem: DeploymentProblem) -> float:
    """2 pi / (sqrt(3) n), s: the small in-plane libration's period."""
    return 2 * math.pi / (math.sqrt(3) * problem.dynamics.mean_motion_rad_s)


def initial_guess(problem: DeploymentProblem, nlp: CollocationNLP, start: Start) -> Guess:
    """The NLP point of a start: its profile followed up to t_f (held after its last knot),
    the states propagated to the collocation points and (L, L', L'') at the mesh."""
    profile = start.profile()
    points = nlp.point_times(start.t_f_s)
    states, lengths = problem.propagate(points,
                                        lambda t, x, length, rate: profile.symbolic(t)[2])
    return Guess(start.name, start.t_f_s, states.T, lengths[nlp.mesh_indices].T)
