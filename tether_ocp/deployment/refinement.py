"""Mesh refinement of the collocation, until the re-simulated optimum meets every bound and
t_f has settled.

After each solve the optimum is re-simulated (:func:`~tether_ocp.deployment.verification.verify`)
and judged interval by interval (as Dymos and GPOPS-II refine):

* the collocation's own error: the residual of the dynamics between the collocation points,
  abs(dx/dt - f(t, x, L)) of the interval's state polynomial, times the interval's length,
  in units of :attr:`DeploymentProblem.state_scale` (it vanishes at the points). An
  interval above the residual tolerance (first :data:`RESIDUAL_TOLERANCE`) is split into 2
  to :data:`MAX_PIECES` parts, as many as a residual of order h^SWITCH_ORDER says would
  bring it under the tolerance;
* the path bounds between the points: an interval where the re-simulated tension falls
  below the margin, or rises above the ceiling, by more than :data:`PATH_TOLERANCE` of the
  bound is split into :data:`MAX_PIECES` (the spool bounds hold everywhere by
  construction: :mod:`tether_ocp.deployment.transcription`).

Whenever the re-simulation misses a bound, that bound is also imposed further inside
(:class:`~tether_ocp.deployment.transcription.Tightening`): the tension floor of an interval
whose lowest re-simulated tension is below the margin by TIGHTENING_FACTOR times its dip
(carried onto the interval's parts when it is split), any other bound by that factor times
the miss; the mesh is then solved again. The refinement ends when the re-simulation meets every bound
(the tension at or above the margin exactly) and t_f changed by at most
:data:`SETTLED_REL` between the last two solves; when t_f has not settled although no
interval needs splitting, the residual tolerance is divided by ten. Each solve starts from
the last optimum, laid on the new mesh (:meth:`CollocationNLP.guess_from`). A min-effort
manoeuvre, whose t_f is fixed, has settled when its objective (the effort) has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tether_ocp.deployment.transcription import FINAL_LIBRATION, CollocationNLP, Solution, Tightening
from tether_ocp.deployment.verification import Verification

RESIDUAL_TOLERANCE = 1e-6
"""The largest residual of the dynamics between the points, state scales, that an
interval may keep."""
PATH_TOLERANCE = 1e-4
"""A miss of the margin or the ceiling by more than this, relative, splits its interval;
a smaller one is left to the tightening."""
MAX_PIECES = 4
"""An interval is split into at most this many parts at once; one where a path bound
breaks, into this many (the miss shrinks in proportion to the interval's length, where
the jerk switches inside it)."""
SWITCH_ORDER = 2
"""The order in the interval's length assumed for the residual: the optimum is smooth
between switches of its jerk (order degree + 1 there), but a switch inside an interval
leaves the states only as smooth as L''."""
SETTLED_REL = 1e-4
"""t_f has settled once it changes by at most this much, relative, between two solves."""
TIGHTENING_FACTOR = 2.0
"""A bound the re-simulation misses is imposed further inside by this many times the miss."""
RESIDUAL_FLOOR = 1e-12
"""The residual tolerance is not divided below this."""
MAX_SOLVES = 20
"""The refinement stops, unsettled, after this many solves."""
SAMPLES = 4
"""Residual samples between each pair of neighbouring points of an interval."""


@dataclass(frozen=True)
class Refinement:
    """One solve of the refinement and what its re-simulation found.

    Attributes
    ----------
    intervals : the mesh's intervals.
    t_f_s : its optimum's t_f, s.
    worst_violation_rel : the re-simulation's largest miss of a bound, relative to the
        bound (0: every bound met).
    ipopt_status, iterations, solve_s : IPOPT's return status, iterations and wall time (s).
    residual_max : the largest residual of the dynamics between the points (state scales).
    tightening : how far inside the bounds this solve imposed them.
    objective : IPOPT's objective at the optimum (min-effort: the mean of
        (L''/:attr:`DeploymentProblem.effort_scale_m_s2`)^2).
    """

    intervals: int
    t_f_s: float
    worst_violation_rel: float
    ipopt_status: str
    iterations: int
    solve_s: float
    residual_max: float
    tightening: Tightening
    objective: float

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {"intervals": self.intervals, "t_f_s": self.t_f_s,
                "worst_violation_rel": self.worst_violation_rel,
                "ipopt_status": self.ipopt_status, "iterations": self.iterations,
                "solve_s": self.solve_s, "residual_max": self.residual_max,
                "tension_lift_max_rel": max(self.tightening.tension, default=0.0),
                "objective": self.objective}


def residuals(nlp: CollocationNLP, solution: Solution) -> np.ndarray:
    """(N,) each interval's largest residual of the dynamics between its points (state
    scales, times the interval's length; see the module docstring)."""
    fractions = np.arange(1, SAMPLES + 1) / (SAMPLES + 1)
    tau = np.concatenate([a + fractions * (b - a) for a, b in zip(nlp.points[:-1],
                                                                   nlp.points[1:])])
    mesh = solution.mesh_s
    h = np.diff(mesh)
    times = (mesh[:-1, None] + h[:, None] * tau[None, :]).ravel()
    values = nlp.polynomials(solution, times)
    xdot = nlp.problem.dynamics.function.map(times.size)(
        times, values["states"].T, values["profile"].T)[0]
    scaled = np.abs(values["rates"] - np.asarray(xdot).T) / nlp.problem.state_scale
    return (scaled.max(axis=1) * np.repeat(h, tau.size)).reshape(h.size, -1).max(axis=1)


def lowest_tension(solution: Solution, verification: Verification) -> np.ndarray:
    """(N,) each interval's lowest re-simulated tension (its outputs and the continuous
    minimum), N."""
    trajectory = verification.run.trajectory
    minimum = trajectory.tension_minimum
    times = np.append(trajectory.t_s, minimum.t_s)
    values = np.append(trajectory.tension_N, minimum.tension_N)
    lowest = np.full(solution.mesh_s.size - 1, np.inf)
    np.minimum.at(lowest, solution.interval_of(times), values)
    return lowest


def pieces(nlp: CollocationNLP, solution: Solution, residual: np.ndarray,
           lowest_N: np.ndarray, verification: Verification, tolerance: float) -> np.ndarray:
    """(N,) how many parts each interval is split into (1: kept)."""
    ratio = np.maximum(residual / tolerance, 1.0)
    count = np.where(residual > tolerance,
                     np.clip(np.ceil(ratio ** (1.0 / SWITCH_ORDER)), 2, MAX_PIECES), 1)
    s = nlp.problem.settings
    dipping = lowest_N < s.tension_margin_N * (1 - PATH_TOLERANCE)
    if s.max_tension_N is not None:
        peak = verification.run.trajectory.tension_peak
        if peak.tension_N > s.max_tension_N * (1 + PATH_TOLERANCE):
            dipping[solution.interval_of([peak.t_s])] = True
    count[dipping] = MAX_PIECES
    return count.astype(int)


def tightened(nlp: CollocationNLP, lowest_N: np.ndarray,
              verification: Verification) -> Tightening:
    """The tightening with each bound the optimum or its re-simulation misses moved
    further inside: the tension floor of an interval whose lowest tension falls below the
    margin lifted by TIGHTENING_FACTOR times its dip below the floor, every other bound by
    that factor times the re-simulation's miss."""
    tightening, s = nlp.tightening, nlp.problem.settings
    lift = tightening.floor_lift(nlp.mesh.intervals)
    dip = np.maximum(1 + lift - lowest_N / s.tension_margin_N, 0.0)
    lift = np.where(lowest_N < s.tension_margin_N,
                    np.maximum(lift, TIGHTENING_FACTOR * dip), lift)
    misses = {miss.bound: miss.excess_rel for miss in verification.misses}

    def moved(current: float, bound: str) -> float:
        return current + TIGHTENING_FACTOR * misses[bound] if bound in misses else current

    return replace(tightening, tension=tuple(lift),
                   ceiling=moved(tightening.ceiling, "ceiling"),
                   final=tuple(moved(value, f"final {name}")
                               for value, name in zip(tightening.final, FINAL_LIBRATION)))


def split_tightening(tightening: Tightening, count: np.ndarray) -> Tightening:
    """The tightening carried onto the mesh split into ``count`` parts per interval."""
    lift = tightening.floor_lift(count.size)
    return replace(tightening, tension=tuple(np.repeat(lift, count)))


def settled(history: list[Refinement], min_time: bool) -> bool:
    """Whether t_f (min-time) or the objective (min-effort) changed by at most SETTLED_REL
    between the last two solves."""
    measure = (lambda r: r.t_f_s) if min_time else (lambda r: r.objective)
    return len(history) >= 2 and math.isclose(measure(history[-1]), measure(history[-2]),
                                              rel_tol=SETTLED_REL)
