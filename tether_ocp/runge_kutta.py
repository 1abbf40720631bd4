"""Adaptive explicit Runge-Kutta integration compiled with the model: DOP853.

Dormand and Prince's 8(5,3) pair (Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I*, 2nd ed., 1993, sec. II.10), with the tableau as published
by ``scipy.integrate.DOP853``, its combined 5th/3rd-order error estimate and the
usual step-size control (safety 0.9, factor in [0.2, 10], exponent -1/8). On smooth
orbital problems at tight tolerances a one-step method of order 8 takes several times
fewer steps than SUNDIALS' variable-order multistep methods, and it restarts for free.

The whole loop runs in compiled C. One CasADi Function makes ``CHUNK`` step attempts
(a ``mapaccum`` over an attempt that a Switch turns into a no-op once the end is
reached, so unused attempts cost no stages). Outputs come from DOP853's continuous
extension of order 7 (three more stages, computed, by a second Switch, only for steps
that contain an output time); the last step ends exactly at the end time. Python calls
the chunk until the end and evaluates the interpolants at the output times.

Outputs must be uniform in time (t0 + j dt, j = 1..n): the grids of
:func:`tether_ocp.simulation.output_grid` and of a Stepper are.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import DOP853 as _SCIPY_DOP853

CHUNK = 256
"""Step attempts per call of the compiled Function."""

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
_EXPONENT = -1.0 / 8.0  # 1 / (error estimator order + 1)
_HEAD = 4  # carry = (t, h, accepted, rejected, y, f)
_POWERS = 7  # the continuous extension's coefficient vectors


class RungeKuttaError(RuntimeError):
    """The step size underflowed, the state became non-finite or the attempts ran out."""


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
        s = _SCIPY_DOP853
        n = s.n_stages
        return cls(*(np.asarray(v) for v in (s.C[:n], s.A[:n, :n], s.B, s.E5, s.E3,
                                             s.C_EXTRA, s.A_EXTRA, s.D)))


def _combination(weights, vectors):
    """sum_j weights[j] vectors[j] over the nonzero weights."""
    return sum(w * v for w, v in zip(weights, vectors) if w != 0)


def dop853_chunk(rhs: ca.Function, jit_options: dict) -> ca.Function:
    """The compiled chunk of attempts for ``rhs(t, y, p) -> dy/dt`` (y scaled to O(1)).

    Carry c = (t, h, accepted, rejected, y, f(t, y)); q = (t0, dt, t_end, rtol, p) with
    the outputs at t0 + j dt. ``chunk(c, q) -> (C, D)``: C the carry after each of the
    ``CHUNK`` attempts (columns), D per attempt (1 if it holds an interpolant, t_old, h,
    y_old, F_0..F_6) for the steps that contain an output. Tolerance: each step's error
    estimate, scaled by rtol (1 + max(|y|, |y_new|)) per component, has RMS <= 1.
    """
    tab = Tableau.dop853()
    n = rhs.size1_in(1)
    # MX: the stages call rhs (generated once) instead of inlining 16 copies of it
    c = ca.MX.sym("c", _HEAD + 2 * n)
    q = ca.MX.sym("q", 4 + rhs.size1_in(2))
    t, h, accepted, rejected = ca.vertsplit(c[:_HEAD])
    y, f0 = c[_HEAD:_HEAD + n], c[_HEAD + n:]
    t0, dt, t_end, rtol = ca.vertsplit(q[:4])
    p = q[4:]

    clipped = h >= t_end - t
    step = ca.if_else(clipped, t_end - t, h)
    stages = [f0]
    for i in range(1, len(tab.c)):
        stages.append(rhs(t + tab.c[i] * step, y + step * _combination(tab.a[i], stages), p))
    y_new = y + step * _combination(tab.b, stages)
    t_new = ca.if_else(clipped, t_end, t + step)
    stages.append(rhs(t_new, y_new, p))
    scale = rtol * (1 + ca.fmax(ca.fabs(y), ca.fabs(y_new)))
    err5 = ca.sumsqr(_combination(tab.e5, stages) / scale)
    err3 = ca.sumsqr(_combination(tab.e3, stages) / scale)
    error = ca.fabs(step) * err5 / ca.sqrt(ca.fmax(err5 + 0.01 * err3, 1e-300) * n)
    error = ca.if_else(error <= 1e300, error, 1e300)  # NaN or inf (a wild trial step): reject
    accept = error <= 1
    factor = ca.fmin(MAX_FACTOR, ca.fmax(MIN_FACTOR, SAFETY * ca.power(error + 1e-300, _EXPONENT)))
    carry = ca.vertcat(
        ca.if_else(accept, t_new, t),
        # a step cut short to land on t_end says nothing against the longer h
        ca.if_else(ca.logic_and(accept, clipped), ca.fmax(h, step * factor), step * factor),
        accepted + accept, rejected + (1 - accept),
        ca.if_else(accept, y_new, y), ca.if_else(accept, stages[-1], f0))

    # an output time in [t, t_new], generously (rounding): the interpolant is needed
    first, last = ca.ceil((t - t0) / dt - 1e-9), ca.floor((t_new - t0) / dt + 1e-9)
    needed = ca.logic_and(accept, ca.logic_or(first <= last, clipped))
    k_in, y_end = ca.MX.sym("k", n, len(stages)), ca.MX.sym("y_new", n)
    extra = [k_in[:, j] for j in range(len(stages))]
    for a, c_extra in zip(tab.a_extra, tab.c_extra):
        extra.append(rhs(t + c_extra * step, y + step * _combination(a, extra), p))
    delta = y_end - y
    coefficients = [delta, step * f0 - delta, 2 * delta - step * (extra[len(stages) - 1] + f0),
                    *(step * _combination(row, extra) for row in tab.d)]
    interpolant = ca.vertcat(1, t, step, y, *coefficients)
    inputs = [c, q, k_in, y_end]
    dense = ca.Function.conditional("dop853_dense", [ca.Function(
        "dop853_no_dense", inputs, [ca.MX.zeros(interpolant.shape)])], ca.Function(
        "dop853_interpolant", inputs, [interpolant]))
    attempt = ca.Function("dop853_attempt", [c, q], [
        carry, dense(needed, c, q, ca.horzcat(*stages), y_new)])
    idle = ca.Function("dop853_idle", [c, q], [c, ca.MX.zeros(interpolant.shape)])
    switch = ca.Function.conditional("dop853_switch", [idle], attempt)
    body = ca.Function("dop853_body", [c, q], switch(t < t_end, c, q))
    chunk = body.mapaccum("dop853_chunk", CHUNK)
    return ca.Function("tether_dop853", [c, q], chunk(c, ca.repmat(q, 1, CHUNK)),
                       ["c", "q"], ["carries", "interpolants"], jit_options)


class Dop853:
    """A compiled DOP853 propagator of ``rhs(t, y, p)`` (y scaled to O(1)).

    ``chunk`` comes from :func:`dop853_chunk` (compiled or not); ``rhs`` gives the
    first derivative. Calls go through CasADi's buffer interface (no copies).
    """

    def __init__(self, chunk: ca.Function, rhs: ca.Function, max_attempts: int):
        self._chunk, self._rhs, self.max_attempts = chunk, rhs, max_attempts
        self._buffer, self._evaluate = chunk.buffer()
        self._carry = np.zeros(chunk.size1_in(0))
        self._q = np.zeros(chunk.size1_in(1))
        self._carries = np.zeros((CHUNK, chunk.size1_out(0)))  # row-major = CasADi's columns
        self._interpolants = np.zeros((CHUNK, chunk.size1_out(1)))
        for i, array in enumerate((self._carry, self._q)):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate((self._carries, self._interpolants)):
            self._buffer.set_res(i, memoryview(array))
        self._stats: dict = {}

    def stats(self) -> dict:
        """{"nsteps": accepted steps, "n_rejected": rejected attempts} of the last run."""
        return dict(self._stats)

    def __call__(self, y0: np.ndarray, p: np.ndarray, rtol: float, t0: float, dt: float,
                 outputs: int, t_end: float) -> np.ndarray:
        """Scaled states (outputs, n) at t0 + j dt, j = 1..outputs (the last taken as t_end)."""
        y0 = np.asarray(y0, dtype=float).ravel()
        n = y0.size
        p = np.asarray(p, dtype=float).ravel()
        f0 = np.asarray(self._rhs(t0, y0, p)).ravel()
        self._carry[:] = np.concatenate(([t0, _initial_step(y0, f0, rtol, t_end - t0), 0, 0],
                                         y0, f0))
        self._q[:] = np.concatenate(([t0, dt, t_end, rtol], p))
        pieces = []
        while self._carry[0] < t_end:
            self._evaluate()
            pieces.append(self._interpolants[self._interpolants[:, 0] == 1])
            self._carry[:] = self._carries[-1]
            self._check(t_end)
        steps = np.vstack(pieces).T
        t_old, h = steps[1], steps[2]
        times = t0 + dt * np.arange(1, outputs + 1)
        times[-1] = t_end
        owner = np.searchsorted(t_old + h, times, side="left")  # first step ending at or after t
        owner = np.minimum(owner, steps.shape[1] - 1)
        if np.any(times < t_old[owner]) or np.any(times > t_old[owner] + h[owner] * (1 + 1e-12)):
            raise RungeKuttaError("dop853: an output time fell outside the interpolated steps")
        x = (times - t_old[owner]) / h[owner]
        y_old = steps[3:3 + n, owner]
        y = np.zeros_like(y_old)
        for i, f in enumerate(steps[3 + n:, owner].reshape(_POWERS, n, -1)[::-1]):
            y = (y + f) * (x if i % 2 == 0 else 1 - x)  # Horner in x and 1 - x (scipy's form)
        states = (y + y_old).T
        states[-1] = self._carry[_HEAD:_HEAD + n]  # the last step ends exactly at t_end
        self._stats = {"nsteps": int(self._carry[2]), "n_rejected": int(self._carry[3])}
        return states

    def _check(self, t_end: float) -> None:
        carry = self._carry
        if not np.all(np.isfinite(carry)):
            raise RungeKuttaError(f"dop853: the state became non-finite near t = {carry[0]:.6g} s")
        if carry[2] + carry[3] > self.max_attempts:
            raise RungeKuttaError(f"dop853: more than {self.max_attempts} step attempts before "
                                  f"t = {t_end:.6g} s (stopped at {carry[0]:.6g} s)")
        if carry[1] <= 16 * np.finfo(float).eps * max(abs(carry[0]), 1.0):
            raise RungeKuttaError(f"dop853: step size underflow at t = {carry[0]:.6g} s")


def _initial_step(y0: np.ndarray, f0: np.ndarray, rtol: float, span: float) -> float:
    """First trial step (s): 1 % of |y|/|y'| in the error norm (Hairer et al. II.4, step a)."""
    scale = rtol * (1 + np.abs(y0))
    d0 = np.sqrt(np.mean((y0 / scale) ** 2))
    d1 = np.sqrt(np.mean((f0 / scale) ** 2))
    h = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    return float(min(h, abs(span)))
