"""Adaptive explicit Runge-Kutta integration compiled with the model: DOP853.

Dormand and Prince's 8(5,3) pair (Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I*, 2nd ed., 1993, sec. II.10), with the tableau as published
by ``scipy.integrate.DOP853``, its combined 5th/3rd-order error estimate and the
usual step-size control (safety 0.9, factor in [0.2, 10], exponent -1/8). On smooth
orbital problems at tight tolerances a one-step method of order 8 takes several times
fewer steps than SUNDIALS' variable-order multistep methods, and it restarts for free.

The step loop is compiled whole (:mod:`tether_ocp.integrators.stepping`). Outputs come from
DOP853's continuous extension of order 7: three more stages, computed (by a Switch) only
for steps that contain an output time; the last step ends exactly at the end time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from tether_ocp.integrators.stepping import HEAD, OneStepIntegrator, event_function, output_needed

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
_EXPONENT = -1.0 / 8.0  # 1 / (error estimator order + 1)
_POWERS = 7  # the continuous extension's coefficient vectors


@dataclass(frozen=True)
class Tableau:
    """Dormand-Prince 8(5,3): nodes c, matrix a, weights b, error weights e5 and e3 over
    the 12 stages plus f(t + h, y_new), and the continuous extension's three more stages
    (a_extra, c_extra) and weights d."""

    c: np.ndarray
    a: np.ndarray
    b: np.ndarray
    e5: np.ndarray
    e3: np.ndarray
    c_extra: np.ndarray
    a_extra: np.ndarray
    d: np.ndarray

    @classmethod
    def dop853(cls) -> "Tableau":
        from scipy.integrate import DOP853 as s  # read when a loop is built, not on a run

        n = s.n_stages
        return cls(*(np.asarray(v) for v in (s.C[:n], s.A[:n, :n], s.B, s.E5, s.E3,
                                             s.C_EXTRA, s.A_EXTRA, s.D)))


def _combination(weights, vectors):
    """sum_j weights[j] vectors[j] over the nonzero weights."""
    return sum(w * v for w, v in zip(weights, vectors) if w != 0)


STEP_FRACTION = 0.5
"""The furthest one step may carry a force's transition argument x (a force's
``transition``, e.g. the shadow's edge) at its present rate: this fraction of |x|, and of 1
within the transition (|x| < 1). A step longer than the transition can hold it between
two stages, where the error estimate does not see it: on fig07 (a penumbra of ~8 s, steps
of ~69 s) one step in 1500 was accepted with a local error 1e5 times the tolerance."""

KINK_FRACTION = 1e-12
"""How close to a force's kink (``kinks``) an accepted step may begin or end if it holds one,
as a fraction of the step the error control asks for. Across a kink of the acceleration's
slope the solution is not smooth, which the 8th-order error estimate does not see: on
fig07, one step of 61 s across a table height of the Harris-Priester density was accepted
with a local error 1e5 times the tolerance. The error of a step that holds a kink falls with
the shorter part on either side of it (a stage on the far side of the kink by d misses the
slope's jump over d): on a ramp-driven oscillator the crossing adds 2e-14 at rtol 1e-14 with
d = 1e-12 of the step, 2e-12 with 1e-8 (tests/test_runge_kutta.py)."""

MAX_LANDINGS = 4
"""Attempts to land on one kink before the step across it is taken as it is (the kink
function's own round-off can hold the crossing's time to no better than ~1e-12 of a step)."""

CROSSING_NEWTON_STEPS = 3
"""Newton steps on a kink's cubic interpolant (from the linear root: each squares its error)."""


def dop853_event(rhs: ca.Function, step_limit: ca.Function | None = None,
                 kinks: ca.Function | None = None) -> ca.Function:
    """The event of DOP853 attempts for ``rhs(t, y, p) -> dy/dt`` (y scaled to O(1)).

    Carry (t, h, accepted, rejected, y, f(t, y), t_land, landing tries); record payload
    (y_old, F_0..F_6) for the steps that contain an output (see :mod:`tether_ocp.integrators.stepping`). Tolerance: each
    step's error estimate, scaled by rtol (1 + max(|y|, |y_new|)) per component, has
    RMS <= 1. ``step_limit(t, y, p)``, if given, is the longest step (s) allowed from
    (t, y): a step it shortens, like one shortened to end at t_end, keeps the longer
    step size for the next attempt unless the error asks for less. ``kinks(t, y, p)``, if
    given, are functions that change sign where the right-hand side's slope jumps: an
    attempt that crosses one further than :data:`KINK_FRACTION` of h from either end is
    rejected, and the steps after it end at the latest just past the first crossing
    (linearly interpolated; the carry's last entry, t_end if no kink is ahead) until one
    lands there; then the step size h is taken up again.
    """
    tab = Tableau.dop853()
    n = rhs.size1_in(1)
    # MX: the stages call rhs (generated once) instead of inlining 16 copies of it
    c = ca.MX.sym("c", HEAD + 2 * n + 2)
    q = ca.MX.sym("q", 4 + rhs.size1_in(2))
    t, h, accepted, rejected = ca.vertsplit(c[:HEAD])
    y, f0 = c[HEAD:HEAD + n], c[HEAD + n:HEAD + 2 * n]
    land, tries = c[HEAD + 2 * n], c[HEAD + 2 * n + 1]
    t_end, rtol, p = q[2], q[3], q[4:]

    allowed = h if step_limit is None else ca.fmin(h, step_limit(t, y, p))
    reach = ca.fmin(t_end, land)  # the step ends there at the latest, exactly
    clipped = allowed >= reach - t
    step = ca.if_else(clipped, reach - t, allowed)
    stages = [f0]
    for i in range(1, len(tab.c)):
        stages.append(rhs(t + tab.c[i] * step, y + step * _combination(tab.a[i], stages), p))
    y_new = y + step * _combination(tab.b, stages)
    t_new = ca.if_else(clipped, reach, t + step)
    stages.append(rhs(t_new, y_new, p))
    scale = rtol * (1 + ca.fmax(ca.fabs(y), ca.fabs(y_new)))
    err5 = ca.sumsqr(_combination(tab.e5, stages) / scale)
    err3 = ca.sumsqr(_combination(tab.e3, stages) / scale)
    error = ca.fabs(step) * err5 / ca.sqrt(ca.fmax(err5 + 0.01 * err3, 1e-300) * n)
    error = ca.if_else(error <= 1e300, error, 1e300)  # NaN or inf (a wild trial step): reject
    accept = error <= 1
    factor = ca.fmin(MAX_FACTOR, ca.fmax(MIN_FACTOR, SAFETY * ca.power(error + 1e-300, _EXPONENT)))
    # a step cut short (to land on t_end or a kink, or by the limit) says nothing against
    # the longer h
    following = ca.if_else(ca.logic_and(accept, step < h), ca.fmax(h, step * factor),
                           step * factor)
    # a kink ahead stays the latest end of the steps until one lands on it
    next_land = ca.if_else(ca.logic_and(accept, clipped), t_end, land)
    next_tries = ca.MX(0)
    if kinks is not None:
        fraction = _first_crossing(kinks)(t, y, f0, t_new, y_new, stages[-1], p)
        # after MAX_LANDINGS tries the crossing is as close as its round-off lets it be:
        # the step across it is taken (the tries count until a step is not cut short)
        across = ca.logic_and(step * ca.fmin(fraction, 1 - fraction) > KINK_FRACTION * h,
                              tries < MAX_LANDINGS)
        next_tries = ca.if_else(across, tries + 1,
                                ca.if_else(ca.logic_and(accept, ca.logic_not(clipped)), 0,
                                           tries))
        next_land = ca.if_else(across, t + step * fraction + 0.5 * KINK_FRACTION * h,
                               next_land)
        # across a kink the error estimate says nothing of the step that lands on it: the
        # step size stays (if the estimate rejected the step, it shrinks as usual: a step
        # that long may have made its end, and so the crossing, up)
        following = ca.if_else(ca.logic_and(across, accept), h, following)
        accept = ca.logic_and(accept, ca.logic_not(across))
    carry = ca.vertcat(
        ca.if_else(accept, t_new, t),
        following,
        accepted + accept, rejected + (1 - accept),
        ca.if_else(accept, y_new, y), ca.if_else(accept, stages[-1], f0), next_land,
        next_tries)

    k_in, y_end = ca.MX.sym("k", n, len(stages)), ca.MX.sym("y_new", n)
    extra = [k_in[:, j] for j in range(len(stages))]
    for a, c_extra in zip(tab.a_extra, tab.c_extra):
        extra.append(rhs(t + c_extra * step, y + step * _combination(a, extra), p))
    delta = y_end - y
    coefficients = [delta, step * f0 - delta, 2 * delta - step * (extra[len(stages) - 1] + f0),
                    *(step * _combination(row, extra) for row in tab.d)]
    record = ca.vertcat(t, step, y, *coefficients)
    inputs = [c, q, k_in, y_end]
    dense = ca.Function.conditional("dop853_dense", [ca.Function(
        "dop853_no_dense", inputs, [ca.MX.zeros(record.shape)])], ca.Function(
        "dop853_interpolant", inputs, [record]))
    needed = ca.logic_and(accept, output_needed(t, t_new, q))
    attempt = ca.Function("dop853_attempt", [c, q], [
        carry, dense(needed, c, q, ca.horzcat(*stages), y_new)])
    return event_function("dop853", attempt, _interpolant(n))


def transition_step_limit(argument: ca.SX, rate: ca.SX) -> ca.SX:
    """The longest step (s) that carries no transition argument x_i (``argument``, rates
    ``rate`` in 1/s) further than :data:`STEP_FRACTION` of max(|x_i|, 1): a step limit for
    :func:`dop853_event` (inf where every rate is 0)."""
    return ca.mmin(STEP_FRACTION * ca.fmax(ca.fabs(argument), 1.0) / ca.fabs(rate))


def _first_crossing(kinks: ca.Function) -> ca.Function:
    """(t0, y0, f0, t1, y1, f1, p) -> the fraction of the way from (t0, y0) to (t1, y1) at
    which the first of ``kinks`` changes sign (inf if none does), f0, f1 the state's rates
    there: the root of each kink's cubic Hermite interpolant in time (its values and rates at
    both ends; Newton's method from the linear interpolation's root). A kink function is
    smooth where the right-hand side is not, so the cubic finds the crossing of a long step
    to ~1e-3 of it where the line's own root found it to a few per cent."""
    n, k = kinks.size1_in(1), kinks.size1_in(2)
    t0, t1, y0, y1, f0, f1, p = (ca.SX.sym(name, size) for name, size in (
        ("t0", 1), ("t1", 1), ("y0", n), ("y1", n), ("f0", n), ("f1", n), ("p", k)))
    t, y, f = ca.SX.sym("t"), ca.SX.sym("y", n), ca.SX.sym("f", n)
    g = kinks(t, y, p)
    rate = ca.Function("kink_rate", [t, y, f, p], [ca.jtimes(g, y, f) + ca.jacobian(g, t)])
    h = t1 - t0
    before, after = kinks(t0, y0, p), kinks(t1, y1, p)
    slope0, slope1 = h * rate(t0, y0, f0, p), h * rate(t1, y1, f1, p)
    theta = before / (before - after)
    for _ in range(CROSSING_NEWTON_STEPS):
        a, b = 1 - theta, theta
        value = (a * a * (1 + 2 * b) * before + b * b * (1 + 2 * a) * after
                 + a * a * b * slope0 - b * b * a * slope1)
        derivative = (6 * a * b * (after - before) + a * (a - 2 * b) * slope0
                      + b * (b - 2 * a) * slope1)
        theta = ca.fmin(ca.fmax(theta - value / derivative, 0.0), 1.0)
    fraction = ca.if_else(before * after < 0, theta, ca.inf)
    return ca.Function("first_kink", [t0, y0, f0, t1, y1, f1, p], [ca.mmin(fraction)])


def _interpolant(n: int) -> ca.Function:
    """Hairer's continuous extension of the payload (y_old, F_0..F_6) at t_old + theta,
    Horner in x = theta / h and 1 - x (scipy's form)."""
    payload, theta, h = ca.SX.sym("P", n * (_POWERS + 1)), ca.SX.sym("theta"), ca.SX.sym("h")
    P = ca.reshape(payload, n, _POWERS + 1)
    x = theta / h
    y = ca.SX.zeros(n)
    for i in range(_POWERS, 0, -1):
        y = (y + P[:, i]) * (x if (_POWERS - i) % 2 == 0 else 1 - x)
    return ca.Function("dop853_dense_output", [payload, theta, h], [y + P[:, 0]])


def dop853(loop: ca.Function | Path, rhs: ca.Function, max_attempts: int) -> OneStepIntegrator:
    """The integrator of a :func:`dop853_event` (or of its compiled loop's library);
    ``rhs`` gives the first derivative."""

    def start(t0, y0, p, rtol, t_end):
        f0 = np.asarray(rhs(t0, y0, p)).ravel()
        return np.concatenate(([t0, _initial_step(y0, f0, rtol, t_end - t0), 0, 0], y0, f0,
                               [t_end, 0]))

    return OneStepIntegrator("dop853", loop, start, max_attempts)


def _initial_step(y0: np.ndarray, f0: np.ndarray, rtol: float, span: float) -> float:
    """First trial step (s): 1 % of |y|/|y'| in the error norm (Hairer et al. II.4, step a)."""
    scale = rtol * (1 + np.abs(y0))
    d0 = np.sqrt(np.mean((y0 / scale) ** 2))
    d1 = np.sqrt(np.mean((f0 / scale) ** 2))
    h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    return float(min(h, abs(span)))
