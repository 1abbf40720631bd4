"""The tether tension along a propagation: its series on the output grid and its minimum.

"The minimum tension over the horizon" is the minimum of the continuous tension T(t), not
of its samples: between two outputs of a tumbling or deploying tether the tension can dip
below both. :func:`minimum_tension` owns that definition; the summaries, the deployment
verification, the safe envelope and the Monte Carlo sweep all call it.

Method: every discrete local minimum of the sampled tension (an end of the horizon
included) brackets a continuous one within one output step on either side. Each bracket
whose minimum could still beat the best found so far (the parabola through the three
samples bounds how far the tension can dip between them) is refined by a bounded Brent
minimisation of T(t) evaluated on restarted integrations from the output before it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from tether_ocp.integrators.compiled import BuildInfo, cached, per_model

if TYPE_CHECKING:
    from tether_ocp.dynamics.base import TetherDynamics

MINIMUM_TIME_TOL_S = 1e-4
"""Accuracy (s) of the time of the minimum; the tension is quadratic there, so its value
is far more accurate (1e-9 relative for a tether spinning at 0.05 rad/s)."""

PEAK_TIME_TOL_S = 1e-6
"""Accuracy (s) of the time of the maximum: a snap's peak lasts a fraction of the line's
period (0.27 s for 0.5 mm Dyneema on 10 m), its curvature T omega^2, so that its value is
good to ~1e-10 relative."""

Advance = Callable[[np.ndarray, np.ndarray, float, float], np.ndarray]
"""advance(x, p, t0, h) -> the state (n,) at t0 + h from x at t0 (e.g. a ``Stepper``)."""


@dataclass(frozen=True)
class TensionMinimum:
    """The minimum of the continuous tension over a horizon.

    Attributes
    ----------
    t_s : time of the minimum, s.
    tension_N : the minimum tension, N (<= 0 if the tether goes slack).
    state : (n,) the state at ``t_s``.
    start : index of the output the state was integrated from (t_s - t[start] <= two
        output steps), so a derivative of the minimum can be formed through the same
        integration.
    """

    t_s: float
    tension_N: float
    state: np.ndarray
    start: int


def tension_series(model: "TetherDynamics", t_s: np.ndarray, states: np.ndarray,
                   p: np.ndarray) -> np.ndarray:
    """The tension (n,), N, of the states (n, n_x) at times t_s (s)."""
    t_row = np.asarray(t_s, dtype=float).reshape(1, -1)  # inputs side by side: no map made
    return np.asarray(compiled_tension(model)[0](t_row, states.T, p)).ravel()


def compiled_tension(model: "TetherDynamics") -> tuple[ca.Function, BuildInfo]:
    """``model.tension`` compiled and cached like the integrators, once per model object, and
    how it came to be: a sweep evaluates it at every output of every sample (fig07, 4321
    outputs: 0.09 s in the virtual machine, as long as the integration)."""
    inputs, names = [model.t, model.x, model.params.symbol], (["t", "x", "p"], ["T"])
    return per_model(model, ("tension",), lambda: cached(
        "tension", model.identity(model.tension), lambda jit: ca.Function(
            "tension", inputs, [model.tension_expr], *names, jit)))


@dataclass(frozen=True)
class TensionSamples:
    """The tension sampled along a propagation, and where each sample can be reached from.

    times, tension : (n,) the sample times (s) and the tension there (N).
    origin_times, origin_states : (m,) and (m, n_x): states the integration can restart from.
    origin : (n,) for each sample, the index of the last origin at or before it, so that
        every state between two samples j - 1 and j + 1 is reached by integrating from
        origin[j - 1].
    """

    times: np.ndarray
    tension: np.ndarray
    origin_times: np.ndarray
    origin_states: np.ndarray
    origin: np.ndarray

    @classmethod
    def at_outputs(cls, t_s: np.ndarray, states: np.ndarray,
                   tension: np.ndarray) -> "TensionSamples":
        """The samples of a run's outputs, each its own origin."""
        t_s = np.asarray(t_s, dtype=float)
        return cls(t_s, np.asarray(tension, dtype=float), t_s, np.asarray(states, dtype=float),
                   np.arange(t_s.size))


def minimum_tension(model: "TetherDynamics", p: np.ndarray, t_s: np.ndarray, states: np.ndarray,
                    advance: Advance, tension: np.ndarray | None = None) -> TensionMinimum:
    """The minimum of the continuous tension over [t_s[0], t_s[-1]].

    Parameters
    ----------
    model, p : the model and its parameter values.
    t_s, states : the output times (n,), s, and the states (n, n_x) there.
    advance : integrates a state from an output time (see :data:`Advance`).
    tension : (n,) the tension at the outputs, N, if the caller has it.

    Returns
    -------
    TensionMinimum
    """
    samples = tension_series(model, t_s, states, p) if tension is None else tension
    return tension_extreme(model, p, TensionSamples.at_outputs(t_s, states, samples), advance)


def tension_extreme(model: "TetherDynamics", p: np.ndarray, samples: TensionSamples,
                    advance: Advance, largest: bool = False) -> TensionMinimum:
    """The minimum (or, ``largest``, the maximum) of the continuous tension over the samples'
    span, refined from the samples as the module docstring says; its ``start`` is the index
    of the origin its state was integrated from. A bracket is refined only if it could beat
    the best found by more than the model's ``tension_resolution`` (relative to the largest
    sample)."""
    sign = -1.0 if largest else 1.0
    values = sign * np.asarray(samples.tension, dtype=float)
    k_low = int(np.argmin(values))
    best = _at_sample(p, samples, advance, k_low)
    flat = model.tension_resolution * float(np.max(np.abs(values)))
    for k, lowest in sorted(_brackets(values), key=lambda bracket: bracket[1]):
        if lowest >= sign * best.tension_N - flat:
            continue
        refined = _refine(model, p, samples, advance, k, sign,
                          PEAK_TIME_TOL_S if largest else MINIMUM_TIME_TOL_S)
        if sign * refined.tension_N < sign * best.tension_N:
            best = refined
    return best


def _at_sample(p, samples: TensionSamples, advance, k: int) -> TensionMinimum:
    """The extreme at sample k itself (its state from its origin)."""
    origin = int(samples.origin[k])
    t0, t = float(samples.origin_times[origin]), float(samples.times[k])
    state = samples.origin_states[origin] if t == t0 else np.asarray(
        advance(samples.origin_states[origin], p, t0, t - t0))
    return TensionMinimum(t, float(samples.tension[k]), state, origin)


def _brackets(samples: np.ndarray) -> list[tuple[int, float]]:
    """(k, lowest): each discrete local minimum k with a lower bound on the continuous
    tension within one output step of it (twice the dip of the parabola through the
    samples k-1, k, k+1; at an end of the horizon the drop to its neighbour)."""
    n = samples.size
    found = []
    for k in range(n):
        left = samples[k - 1] if k > 0 else np.inf
        right = samples[k + 1] if k < n - 1 else np.inf
        if not (samples[k] <= left and samples[k] <= right) or n == 1:
            continue
        if 0 < k < n - 1:
            curvature = 0.5 * (left - 2 * samples[k] + right)
            lowest = samples[k] - 0.5 * curvature
        else:  # the continuous minimum may lie inside the end interval, below the end sample
            lowest = samples[k] - abs((right if k == 0 else left) - samples[k])
        found.append((k, float(lowest)))
    return found


def _refine(model, p, samples: TensionSamples, advance, k: int, sign: float,
            tolerance_s: float) -> TensionMinimum:
    """Bounded Brent minimisation of sign T(t) on [t_(k-1), t_(k+1)] (clipped to the span),
    integrating from the origin of sample k - 1."""
    n = samples.times.size
    left, right = max(k - 1, 0), min(k + 1, n - 1)
    origin = int(samples.origin[left])
    t0, x0 = float(samples.origin_times[origin]), samples.origin_states[origin]
    start, end = float(samples.times[left]), float(samples.times[right])

    def tension_at(t: float) -> float:
        return sign * float(model.tension(t, advance(x0, p, t0, t - t0), p))

    t_min, value = _bounded_minimum(tension_at, start, end, tolerance_s)
    return TensionMinimum(t_min, sign * value, np.asarray(advance(x0, p, t0, t_min - t0)),
                          origin)


_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))
_SQRT_EPS = math.sqrt(2.2e-16)  # SciPy's (not quite the machine epsilon's)


def _bounded_minimum(f: Callable[[float], float], a: float, b: float, xatol: float
                     ) -> tuple[float, float]:
    """(x, f(x)): a local minimum of f on [a, b] to about ``xatol``, by Brent's method
    (golden sections, and parabolic steps where the parabola through the three best points
    can be trusted; Brent, *Algorithms for Minimization without Derivatives*, 1973, ch. 5).

    The steps of SciPy's ``minimize_scalar(method="bounded")``, point for point
    (``tests/test_tension.py``), without importing scipy.optimize (0.2-0.8 s here, more
    than a warm run of fig07 itself).
    """
    x = w = v = a + _GOLDEN * (b - a)
    fx = fw = fv = f(x)
    d = e = 0.0
    while True:
        middle = 0.5 * (a + b)
        tol = _SQRT_EPS * abs(x) + xatol / 3.0
        if abs(x - middle) <= 2.0 * tol - 0.5 * (b - a):
            return x, fx
        parabolic = False
        if abs(e) > tol:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            p, q = (-p, q) if q > 0.0 else (p, -q)
            if abs(p) < abs(0.5 * q * e) and q * (a - x) < p < q * (b - x):
                e, d = d, p / q
                parabolic = True
                if (x + d) - a < 2.0 * tol or b - (x + d) < 2.0 * tol:
                    d = tol if x <= middle else -tol
        if not parabolic:
            e = (b if x < middle else a) - x
            d = _GOLDEN * e
        u = x + (d if abs(d) >= tol else (tol if d >= 0.0 else -tol))
        fu = f(u)
        if fu <= fx:
            a, b = (a, x) if u < x else (x, b)
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            a, b = (u, b) if u < x else (a, u)
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
