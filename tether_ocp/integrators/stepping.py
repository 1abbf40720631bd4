"""The compiled step loop shared by the one-step integrators (DOP853, Taylor), with the
dense output at the output times evaluated inside it.

A method supplies one *attempt*: a CasADi Function (c, q) -> (c', record) of the carry
c = (t, h, accepted, rejected, y, ...) and the constants q = (t0, dt, t_end, rtol, p),
where the outputs are at t0 + j dt (the last at t_end). Its record is (t_old, h, payload)
of the step it took, the payload being what its dense output needs (only for accepted
steps that contain an output time, see :func:`output_needed`), and an *interpolant*
(payload, theta, h) -> y, the state at t_old + theta inside that step.

:func:`event_function` makes one *event* of them: it either takes an attempt, then
evaluates the outputs that fall in the new step, up to ``SLOTS`` of them, or, when the
last step holds more outputs than that, evaluates the next ``SLOTS`` of them from its
record; past the end it does nothing. Its carry is the method's carry, the record of the
last step and the index of the next output; it gives the index of its first output, their
count and their states. Compiled, the event and a loop in C around it (:data:`DRIVER`)
make one shared library: one call runs every event of a propagation, copies each output
into place and checks the carry; in CasADi's virtual machine (no compiler) a Python loop
calls the event instead. :class:`OneStepIntegrator` runs either.

Measured on fig05, 4320 outputs in 753 Taylor steps of order 16: an output costs 51 ns,
0.22 ms in all; the loop in C took 4 % less than chunks of 256 events unrolled in one
CasADi Function with the outputs gathered in NumPy after each (2.00 against 2.09 ms,
medians of 100 interleaved runs), whose Python was the rest.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from tether_ocp.integrators.buffered import BufferedFunction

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


def event_function(name: str, attempt: ca.Function, interpolant: ca.Function) -> ca.Function:
    """The event ``tether_<name>_event``: (c, q) -> (carry, made, states).

    c = (the method's carry, the last step's record, the next output's index j >= 1) and
    q = (the method's constants, the unit u (n,) of the outputs, the number of outputs);
    made = (j of its first output, count) and states the count states stacked, each
    multiplied by u (zeros for the rest of ``SLOTS``). The events make the outputs in order.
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
    return ca.Function(event_name(name), [c, q], [carry, made, ca.vertcat(*states)],
                       ["c", "q"], ["carry", "made", "states"])


def event_name(name: str) -> str:
    """The name of method ``name``'s event Function (and the prefix of its loop in C)."""
    return f"tether_{name}_event"


DRIVER = r"""
/* tether_ocp's step loop around {event} (tether_ocp/integrators/stepping.py) */
#include <float.h>
#include <math.h>
#include <string.h>

/* nonzeros of a generated sparsity: (rows, columns, 1) if dense, else the last column offset */
static casadi_int {event}_nnz(const casadi_int* sparsity) {{
  return sparsity[2] ? sparsity[0] * sparsity[1] : sparsity[2 + sparsity[1]];
}}

/* (carry, constants, slot states) sizes, then the event's (arg, res, iw, w) */
CASADI_SYMBOL_EXPORT void {event}_sizes(casadi_int* sizes) {{
  sizes[0] = {event}_nnz({event}_sparsity_in(0));
  sizes[1] = {event}_nnz({event}_sparsity_in(1));
  sizes[2] = {event}_nnz({event}_sparsity_out(2));
  {event}_work(sizes + 3, sizes + 4, sizes + 5, sizes + 6);
}}

/* Events from carry until every one of the outputs is made; output j's state goes to
   row j of states (n columns). Returns 0, or 1 if the time or step became non-finite,
   2 past max_attempts attempts, 3 if the step underflowed, -1 if the event failed. */
CASADI_SYMBOL_EXPORT int {event}_drive(casadi_real* carry, casadi_real* next,
    const casadi_real* q, casadi_real* states, casadi_real* slots, casadi_int outputs,
    casadi_real max_attempts, const casadi_real** arg, casadi_real** res, casadi_int* iw,
    casadi_real* w) {{
  casadi_int sizes[7], m, n;
  casadi_real made[2];
  {event}_sizes(sizes);
  m = sizes[0];
  n = sizes[2] / {slots};
  while (carry[m - 1] <= outputs) {{
    arg[0] = carry; arg[1] = q;
    res[0] = next; res[1] = made; res[2] = slots;
    if ({event}(arg, res, iw, w, 0)) return -1;
    memcpy(states + (casadi_int) made[0] * n, slots, sizeof(casadi_real) * (casadi_int) made[1] * n);
    memcpy(carry, next, sizeof(casadi_real) * m);
    if (!isfinite(carry[0]) || !isfinite(carry[1])) return 1;
    if (carry[2] + carry[3] > max_attempts) return 2;
    if (carry[1] <= 16 * DBL_EPSILON * fmax(fabs(carry[0]), 1.0)) return 3;
  }}
  return 0;
}}
"""
"""The loop in C around an event (formatted with its name and ``SLOTS``)."""


def driver_source(name: str) -> str:
    """The C of method ``name``'s loop, compiled with its event."""
    return DRIVER.format(event=event_name(name), slots=SLOTS)


class OneStepIntegrator:
    """Runs a method's events over a uniform output grid: its loop compiled with the event
    (``loop`` the shared library's path) or the event Function in CasADi's virtual machine.

    ``start(t0, y0, p, rtol, t_end) -> carry`` makes the method's first carry; ``stats``
    are reported with the step counts (e.g. the Taylor order). One run at a time (its
    buffers are its own): each worker thread has its own, as it has its own integrators.
    """

    def __init__(self, name: str, loop: ca.Function | Path, start: Callable[..., np.ndarray],
                 max_attempts: int, stats: dict | None = None):
        self.name, self.max_attempts = name, max_attempts
        self._start, self._static = start, dict(stats or {})
        self._run = (_CompiledLoop(loop, name) if isinstance(loop, Path)
                     else _InterpretedLoop(loop))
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
        carry = np.zeros(self._run.carry_size)
        method = self._start(t0, y0, p, rtol, t_end)
        carry[:method.size] = method
        carry[-1] = 1  # the next output
        q = np.concatenate(([t0, dt, t_end, rtol], p, unit, [outputs]))
        states = np.empty((outputs + 1, n))
        states[0] = y0 * unit
        status = self._run(carry, q, states, outputs, self.max_attempts)
        if status == 0 and not np.isfinite(carry).all():
            status = 1
        if status:
            raise SteppingError(_failure(self.name, status, carry, self.max_attempts, t_end))
        states[-1] = carry[HEAD:HEAD + n] * unit  # the last step ends exactly at t_end
        self._stats = {"nsteps": int(carry[2]), "n_rejected": int(carry[3]), **self._static}
        return states if with_start else states[1:]


def _failure(name: str, status: int, carry: np.ndarray, max_attempts: int,
             t_end: float) -> str:
    """The message of a loop's status (see :data:`DRIVER`)."""
    if status == 1:
        return f"{name}: the state became non-finite near t = {carry[0]:.6g} s"
    if status == 2:
        return (f"{name}: more than {max_attempts} step attempts before t = {t_end:.6g} s "
                f"(stopped at {carry[0]:.6g} s)")
    if status == 3:
        return f"{name}: step size underflow at t = {carry[0]:.6g} s"
    return f"{name}: the compiled step failed near t = {carry[0]:.6g} s"


class _CompiledLoop:
    """The loop in C of the shared library at ``path`` (see :data:`DRIVER`)."""

    def __init__(self, path: Path, name: str):
        self._library = ctypes.CDLL(str(path))  # kept: the functions live in it
        prefix = event_name(name)
        sizes = np.zeros(7, dtype=np.int64)
        getattr(self._library, f"{prefix}_sizes")(sizes.ctypes.data_as(ctypes.c_void_p))
        self.carry_size, _, slots, arg, res, iw, w = (int(v) for v in sizes)
        self._next, self._slots = np.zeros(self.carry_size), np.zeros(slots)
        self._arg, self._res = (ctypes.c_void_p * max(arg, 1))(), (ctypes.c_void_p * max(res, 1))()
        self._iw, self._w = np.zeros(max(iw, 1), dtype=np.int64), np.zeros(max(w, 1))
        array = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        self._drive = getattr(self._library, f"{prefix}_drive")
        pointers = ctypes.POINTER(ctypes.c_void_p)
        self._drive.argtypes = [array, array, array, array, array, ctypes.c_longlong,
                                ctypes.c_double, pointers, pointers,
                                np.ctypeslib.ndpointer(dtype=np.int64), array]
        self._drive.restype = ctypes.c_int

    def __call__(self, carry: np.ndarray, q: np.ndarray, states: np.ndarray, outputs: int,
                 max_attempts: int) -> int:
        return self._drive(carry, self._next, q, states, self._slots, outputs, max_attempts,
                           self._arg, self._res, self._iw, self._w)


class _InterpretedLoop:
    """The same loop in Python around the event Function (CasADi's virtual machine)."""

    def __init__(self, event: ca.Function):
        self._event = BufferedFunction(event, ["c", "q"], ["carry", "made", "states"])
        self.carry_size = event.size1_in(0)

    def __call__(self, carry: np.ndarray, q: np.ndarray, states: np.ndarray, outputs: int,
                 max_attempts: int) -> int:
        n = states.shape[1]
        while carry[-1] <= outputs:
            following, made, slots = self._event({"c": carry, "q": q})
            first, count = int(made[0, 0]), int(made[1, 0])
            states[first:first + count] = slots[:count * n, 0].reshape(count, n)
            carry[:] = following[:, 0]
            if not np.isfinite(carry[:2]).all():
                return 1
            if carry[2] + carry[3] > max_attempts:
                return 2
            if carry[1] <= 16 * _EPS * max(abs(carry[0]), 1.0):
                return 3
        return 0
