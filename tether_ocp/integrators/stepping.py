"""The compiled step loop shared by the one-step integrators (DOP853, Taylor), with the
dense output at the output times evaluated inside it.

A method supplies one *attempt*: a CasADi Function (c, q) -> (c', record) of the carry
c = (t, h, accepted, rejected, y, ...) and the constants q = (t0, dt, t_end, rtol, p),
where the outputs are at t0 + j dt (the last at t_end). Its record is (t_old, h, payload)
of the step it took, the payload being what its dense output needs (only for accepted
steps that contain an output time, see :func:`output_needed`), and an *interpolant*
(payload, theta, h) -> y, the state at t_old + theta inside that step.

:func:`chunk_function` makes ``CHUNK`` *events* one Function. An event either takes an
attempt, then evaluates the outputs that fall in the new step, up to ``SLOTS`` of them,
or, when the last step holds more outputs than that, evaluates the next ``SLOTS`` of
them from its record; past the end it does nothing. Its carry is the method's carry,
the record of the last step and the index of the next output; it gives the index of its
first output, their count and their states. :class:`ChunkedIntegrator` calls the chunk
through CasADi's buffer interface until every output is made and copies the states into
place.

Measured on fig05, 4320 outputs in 741 Taylor steps of order 16: an output costs 51 ns
here, 0.22 ms in all; the NumPy dense output this replaces took 1.2-2.4 ms, gathering each
output's coefficients from memory after the loop.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

CHUNK = 256
"""Events per call of the compiled Function."""

SLOTS = 8
"""Outputs evaluated per event (a finer grid takes more events per step)."""

HEAD = 4  # carry = (t, h, accepted, rejected, y, ...)
_EPS = np.finfo(float).eps


class SteppingError(RuntimeError):
    """The step size underflowed, the state became non-finite or the attempts ran out."""


def output_needed(t, t_new, q):
    """Whether [t, t_new] holds an output time t0 + j dt, generously (rounding) or is the
    last step (MX or SX)."""
    t0, dt, t_end = q[0], q[1], q[2]
    first, last = ca.ceil((t - t0) / dt - 1e-9), ca.floor((t_new - t0) / dt + 1e-9)
    return ca.logic_or(first <= last, t_new >= t_end)


def _output_time(j, Q):
    """Output j of Q = (t0, dt, t_end, ..., outputs): t0 + j dt, the last one t_end."""
    return ca.if_else(j >= Q[-1], Q[2], Q[0] + j * Q[1])


def chunk_function(name: str, attempt: ca.Function, interpolant: ca.Function,
                   jit_options: dict) -> ca.Function:
    """``CHUNK`` events as one Function (c, q) -> (carry, made, states).

    c = (the method's carry, the last step's record, the next output's index j >= 1) and
    q = (the method's constants, the unit u (n,) of the outputs, the number of outputs);
    made and states have one column per event: (j of its first output, count), and the
    count states stacked, each multiplied by u (zeros for the rest of ``SLOTS``). The
    events make the outputs in order.
    """
    X = ca.SX if attempt.is_a("SXFunction") else ca.MX
    m, r, k = attempt.size1_out(0), attempt.size1_out(1), attempt.size1_in(1)
    n = interpolant.size1_out(0)
    C, Q = X.sym("c", m + r + 1), X.sym("q", k + n + 1)
    j = C[m + r]

    def advanced(carry, record):
        """The event's new carry, and (first output, count) of the outputs it makes: those
        at or before the carry's time, which is the end of the recorded step."""
        made = [ca.logic_and(j + i <= Q[-1], _output_time(j + i, Q) <= carry[0])
                for i in range(SLOTS)]
        count = sum(made[1:], made[0])
        return [ca.vertcat(carry, record, j + count), ca.vertcat(j, count)]

    # one flat function each (an SX attempt is inlined: no copies between the parts)
    step = ca.Function(f"{name}_step", [C, Q], advanced(*attempt(C[:m], Q[:k])))
    wait = ca.Function(f"{name}_wait", [C, Q], advanced(C[:m], C[m:m + r]))
    payload, index = interpolant.size1_in(0), X.sym("j")
    output = ca.Function(f"{name}_output", [C, Q, index], [Q[k:k + n] * interpolant(
        C[m + 2:m + 2 + payload], _output_time(index, Q) - C[m], C[m + 1])])
    none = ca.Function(f"{name}_no_output", [C, Q, index],
                       [ca.DM.zeros(output.size1_out(0))])
    advance = ca.Function.conditional(f"{name}_advance", [wait], step)
    evaluate = ca.Function.conditional(f"{name}_evaluate", [none], output)

    c, q = ca.MX.sym("c", C.numel()), ca.MX.sym("q", Q.numel())
    t, next_output = c[0], c[m + r]
    pending = ca.logic_and(next_output <= q[-1], _output_time(next_output, q) <= t)
    carry, made = advance(ca.logic_and(ca.logic_not(pending), t < q[2]), c, q)
    states = [evaluate(i < made[1], carry, q, made[0] + i) for i in range(SLOTS)]
    event = ca.Function(f"{name}_event", [c, q], [carry, made, ca.vertcat(*states)])

    c0, q0 = ca.MX.sym("c", C.numel()), ca.MX.sym("q", Q.numel())
    carry, made, states = c0, [], []
    for _ in range(CHUNK):
        carry, made_k, states_k = event(carry, q0)
        made.append(made_k)
        states.append(states_k)
    return ca.Function(f"tether_{name}", [c0, q0],
                       [carry, ca.horzcat(*made), ca.horzcat(*states)],
                       ["c", "q"], ["carry", "made", "states"], jit_options)


class ChunkedIntegrator:
    """Runs a compiled chunk (from :func:`chunk_function`) over a uniform output grid.

    ``start(t0, y0, p, rtol, t_end) -> carry`` makes the method's first carry; ``stats``
    are reported with the step counts (e.g. the Taylor order).
    """

    def __init__(self, name: str, chunk: ca.Function, start: Callable[..., np.ndarray],
                 max_attempts: int, stats: dict | None = None):
        self.name, self.max_attempts = name, max_attempts
        self._start, self._static = start, dict(stats or {})
        self._buffer, self._evaluate = chunk.buffer()
        self._carry = np.zeros(chunk.size1_in(0))
        self._q = np.zeros(chunk.size1_in(1))
        self._last = np.zeros(chunk.size1_out(0))
        self._made = np.zeros((CHUNK, 2))  # row-major = CasADi's columns
        self._states = np.zeros((CHUNK * SLOTS, chunk.size1_out(2) // SLOTS))
        for i, array in enumerate((self._carry, self._q)):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate((self._last, self._made, self._states)):
            self._buffer.set_res(i, memoryview(array))
        self._stats: dict = {}

    def stats(self) -> dict:
        """{"nsteps": accepted steps, "n_rejected": rejected attempts} of the last run."""
        return dict(self._stats)

    def __call__(self, y0: np.ndarray, p: np.ndarray, rtol: float, t0: float, dt: float,
                 outputs: int, t_end: float, with_start: bool = False,
                 unit: np.ndarray | None = None) -> np.ndarray:
        """States (outputs, n) at t0 + j dt, j = 1..outputs (the last taken as t_end), in the
        integrated variables times ``unit`` (n,) (default 1: the variables themselves);
        ``with_start``: (outputs + 1, n), y0 first (no copy to prepend it)."""
        y0 = np.asarray(y0, dtype=float).ravel()
        p = np.asarray(p, dtype=float).ravel()
        n = y0.size
        unit = np.ones(n) if unit is None else np.asarray(unit, dtype=float)
        self._carry[:] = 0.0
        method = self._start(t0, y0, p, rtol, t_end)
        self._carry[:method.size] = method
        self._carry[-1] = 1  # the next output
        self._q[:] = np.concatenate(([t0, dt, t_end, rtol], p, unit, [outputs]))
        states = np.empty((outputs + 1, n))
        states[0] = y0 * unit
        slots = np.arange(SLOTS)
        while self._carry[-1] <= outputs:
            self._evaluate()
            first, last = int(self._carry[-1]), int(self._last[-1])
            made = (slots < self._made[:, 1:]).ravel()  # (events x slots)
            np.compress(made, self._states, axis=0, out=states[first:last])
            self._carry[:] = self._last
            self._check(t_end)
        states[-1] = self._carry[HEAD:HEAD + n] * unit  # the last step ends exactly at t_end
        self._stats = {"nsteps": int(self._carry[2]), "n_rejected": int(self._carry[3]),
                       **self._static}
        return states if with_start else states[1:]

    def _check(self, t_end: float) -> None:
        carry, name = self._carry, self.name
        if not np.isfinite(carry).all():
            raise SteppingError(f"{name}: the state became non-finite near t = {carry[0]:.6g} s")
        if carry[2] + carry[3] > self.max_attempts:
            raise SteppingError(f"{name}: more than {self.max_attempts} step attempts before "
                                f"t = {t_end:.6g} s (stopped at {carry[0]:.6g} s)")
        if carry[1] <= 16 * _EPS * max(abs(carry[0]), 1.0):
            raise SteppingError(f"{name}: step size underflow at t = {carry[0]:.6g} s")
