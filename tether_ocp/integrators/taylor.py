"""Taylor-series integration compiled with the model, for smooth right-hand sides.

The Taylor coefficients of the solution through (t, y) follow from the right-hand side
by automatic differentiation in Taylor mode: every operation of the CasADi expression
of f, walked instruction by instruction, is replaced by the recurrence of its Taylor
coefficients (Griewank & Walther, *Evaluating Derivatives*, 2nd ed., 2008, ch. 13),
and y_[k+1] = f(y)_[k] / (k + 1) for k = 0..p-1. The order and the step follow Jorba &
Zou (*Experimental Mathematics* 14, 2005) as heyoka does: p = ceil(-ln(rtol) / 2) + 1 and
h = rho / e^2 exp(-0.7 / (p - 1)), with the radius of convergence estimated from the last
two coefficients, rho = min over j = p-1, p of (A / |y_[j]|_inf)^(1/j), A = max(|y|_inf, 1).
The truncation error per step is then ~A e^(-2p), 7 to 55 times below rtol; rtol acts
through the order only (on fig05 at rtol 1e-15 both take 729 steps). Steps are never
rejected; the polynomial is the dense output. The step loop is compiled whole
(:mod:`tether_ocp.integrators.stepping`).

Recurrences exist here for +, -, *, /, sqrt, squares, constant powers, exp, sin and
cos, which cover point-mass gravity and a constant or smooth tether length. A model
with piecewise terms (atmosphere bands, shadow boundaries, ephemeris segments) or other
functions is refused, naming the operations it uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np

from tether_ocp.integrators.base import UnsupportedModelError
from tether_ocp.integrators.stepping import HEAD, OneStepIntegrator, event_function

_NAMES = {getattr(ca, name): name[3:].lower() for name in dir(ca) if name.startswith("OP_")}
_UNARY = ("neg", "sq", "sqrt", "twice", "inv", "exp", "sin", "cos")
_SUPPORTED = {"add", "sub", "mul", "div", "constpow", *_UNARY}


def taylor_order(rtol: float) -> int:
    """The order p = ceil(-ln(rtol) / 2) + 1 (Jorba & Zou), at least 4."""
    return max(4, math.ceil(-math.log(rtol) / 2) + 1)


def require_recurrences(rhs: ca.Function) -> None:
    """Raise UnsupportedModelError unless every operation of ``rhs(t, y, p)`` on t- or
    y-dependent values has a Taylor recurrence here."""
    _require(_program(rhs))


def _require(program: list) -> None:
    missing = sorted({name for name, series, _, _ in program
                      if series and name not in (*_SUPPORTED, "input", "alias")})
    if missing:
        raise UnsupportedModelError(
            f"needs a smooth right-hand side; this model uses {', '.join(missing)} "
            "(piecewise or special terms: atmosphere, shadow, ephemeris, Earth orientation "
            "over 32 days, a knot length profile); use 'dop853'")


def taylor_coefficients(rhs: ca.Function, order: int) -> ca.Function:
    """(t, y, p) -> C (n, order + 1): the Taylor coefficients of the solution of
    y' = rhs(t, y, p) through y at t, C[:, k] = y^(k)(t) / k!."""
    t, y, p = (ca.SX.sym(name, rhs.size1_in(i)) for i, name in enumerate("typ"))
    n = y.numel()
    Y = [[y[i]] for i in range(n)]  # the solution's coefficients, grown order by order
    # repeated subexpressions merged first: each product costs order^2 / 2 here
    program = _program(ca.Function("rhs", [t, y, p], [ca.cse(rhs(t, y, p))]))
    _require(program)
    expansion = _Expansion(program, [[t, 1.0] + [0.0] * order, Y, p])
    for k in range(order):
        outputs = expansion.advance(k)
        for i in range(n):
            Y[i].append(_at(outputs[i], k) / (k + 1))
    C = ca.horzcat(*(ca.vertcat(*(Y[i][k] for i in range(n))) for k in range(order + 1)))
    return ca.Function("taylor_coefficients", [t, y, p], [C], ["t", "y", "p"], ["C"])


_COMMUTATIVE = ("add", "mul")


def _program(rhs: ca.Function) -> list[tuple[str, bool, list[int], object]]:
    """rhs's instructions as (operation, depends on t or y, source instructions, extra):
    extra is (input, element) for inputs, the value of constants, the element of
    outputs and the CasADi op code otherwise. A commutative operation that repeats an
    earlier one with its operands swapped (which ``cse`` keeps) is an ``alias`` of it."""
    program, writer, series, seen = [], {}, [], {}
    for k in range(rhs.n_instructions()):
        op = rhs.instruction_id(k)
        name = _NAMES[op]
        inputs, outputs = rhs.instruction_input(k), rhs.instruction_output(k)
        if name == "input":
            entry = (name, inputs[0] in (0, 1), [], tuple(inputs))
        elif name == "const":
            entry = (name, False, [], rhs.instruction_constant(k))
        elif name == "output":
            entry = (name, False, [writer[inputs[0]]], outputs[1])
        else:
            sources = [writer[i] for i in inputs if i >= 0]
            if name in _UNARY:
                sources = sources[:1]
            entry = (name, any(series[s] for s in sources), sources, op)
            if name in _COMMUTATIVE:
                first = seen.setdefault((name, *sorted(sources)), k)
                if first != k:
                    entry = ("alias", entry[1], [first], None)
        program.append(entry)
        series.append(entry[1])
        if name != "output":
            writer[outputs[0]] = k
    return program


def _at(a, k: int):
    """Coefficient k of a series (list) or of a time-constant value."""
    return a[k] if isinstance(a, list) else (a if k == 0 else 0.0)


class _Expansion:
    """The Taylor coefficients of every instruction of a program, one order at a time.

    A value is a number or SX constant in time, or the list of its coefficients so far.
    When a value is a series scaled by time constants (negated, doubled, multiplied or
    divided by constants) it keeps that series and the scalings: a product of two
    scalings of one series (the model's d'.d' and |d|^2 come as d' (2 d') and
    (2 d) (c d / L) from differentiating the constraint) is then its square, scaled the
    same way: half the work, and roundings that vary from step to step as before. (A
    factor precomputed once instead, such as 2 c / L, rounds the same way at every step:
    measured, that bias breaks the invariant d.d' = 0 and made fig05's 12 h tension error
    3-6e-11 in every start tried, against 0.6-3e-11.) Sine and cosine of one argument are
    computed together.
    """

    def __init__(self, program: list, inputs: list):
        self.program, self.inputs = program, inputs  # inputs: t's coefficients, Y, p
        self.value: list = [None] * len(program)
        self.scaling: dict[int, tuple] = {}  # index -> (base, ((op, constant), ...))
        self.squares: dict[int, list] = {}  # base -> coefficients of its square
        self.pairs: dict[int, tuple[list, list]] = {}

    def advance(self, k: int) -> list:
        """Compute coefficient k of every series; returns the outputs' values."""
        value, outputs = self.value, {}
        for index, (name, series, sources, extra) in enumerate(self.program):
            if name == "output":
                outputs[extra] = value[sources[0]]
            elif k == 0 and name == "input":
                which, element = extra
                value[index] = self.inputs[which][element] if which else self.inputs[0]
            elif k == 0 and name == "const":
                value[index] = extra
            elif k == 0 and name == "alias":
                value[index] = value[sources[0]]
                if sources[0] in self.scaling:
                    self.scaling[index] = self.scaling[sources[0]]
            elif k == 0 and not series:
                args = [value[s] for s in sources]
                value[index] = (ca.SX.unary(extra, args[0]) if len(args) == 1
                                else ca.SX.binary(extra, *args))
            elif series and name not in ("input", "alias"):
                if k == 0:
                    value[index] = []
                value[index].append(self._coefficient(index, name, sources, k))
        return [outputs[i] for i in range(len(outputs))]

    def _scaled(self, index: int, source: int, op: int, constant) -> None:
        """Record value[index] = value[source] op constant (op: multiply or divide)."""
        base, steps = self.scaling.get(source, (source, ()))
        self.scaling[index] = (base, (*steps, (op, constant)))

    def _square(self, base: int, k: int):
        """Coefficient k of value[base]^2 (computed once per base and order)."""
        a, squares = self.value[base], self.squares.setdefault(base, [])
        if len(squares) <= k:
            half = sum(a[j] * a[k - j] for j in range((k + 1) // 2))
            squares.append(2 * half + (a[k // 2] * a[k // 2] if k % 2 == 0 else 0))
        return squares[k]

    def _product(self, sources: list, k: int):
        """Coefficient k of value[sources[0]] * value[sources[1]], both series."""
        a, b = (self.value[s] for s in sources)
        (base, steps), (base_b, steps_b) = (self.scaling.get(s, (s, ())) for s in sources)
        if base != base_b:
            return sum(a[j] * b[k - j] for j in range(k + 1))
        c = self._square(base, k)  # (s u) (s' u) = s s' u^2
        for op, constant in (*steps, *steps_b):
            c = ca.SX.binary(op, c, constant)
        return c

    def _coefficient(self, index: int, name: str, sources: list, k: int):
        """Coefficient k of instruction ``index``, from its arguments' coefficients 0..k."""
        args = [self.value[s] for s in sources]
        a, c = args[0], self.value[index]
        if name in ("add", "sub"):
            b = args[1]
            return _at(a, k) + _at(b, k) if name == "add" else _at(a, k) - _at(b, k)
        if name in ("neg", "twice"):
            factor = -1.0 if name == "neg" else 2.0
            if k == 0:
                self._scaled(index, sources[0], ca.OP_MUL, factor)
            return factor * a[k]
        if name == "mul":
            if isinstance(a, list) and isinstance(args[1], list):
                return self._product(sources, k)
            constant, s = (a, 1) if not isinstance(a, list) else (args[1], 0)
            if k == 0:
                self._scaled(index, sources[s], ca.OP_MUL, constant)
            return constant * args[s][k]
        if name == "sq":
            return self._square(sources[0], k)
        if name == "div":
            b = args[1]
            if not isinstance(b, list):
                if k == 0:
                    self._scaled(index, sources[0], ca.OP_DIV, b)
                return a[k] / b
            return (_at(a, k) - sum(b[j] * c[k - j] for j in range(1, k + 1))) / b[0]
        if name == "inv":
            if k == 0:
                return 1 / a[0]
            return -sum(a[j] * c[k - j] for j in range(1, k + 1)) / a[0]
        if name == "sqrt":
            if k == 0:
                return ca.sqrt(a[0])
            return (a[k] - sum(c[j] * c[k - j] for j in range(1, k))) / (2 * c[0])
        if name == "constpow":
            e = args[1]
            if isinstance(e, list):
                raise ValueError("the taylor integrator needs constant exponents")
            if k == 0:
                return a[0] ** e
            return sum((e * (k - j) - j) * a[k - j] * c[j] for j in range(k)) / (k * a[0])
        if name == "exp":
            if k == 0:
                return ca.exp(a[0])
            return sum(j * a[j] * c[k - j] for j in range(1, k + 1)) / k
        # sin and cos: s' = cos(u) u', c' = -sin(u) u', both kept per argument
        sines, cosines = self.pairs.setdefault(sources[0], ([], []))
        if len(sines) <= k:
            if k == 0:
                sines.append(ca.sin(a[0]))
                cosines.append(ca.cos(a[0]))
            else:
                sines.append(sum(j * a[j] * cosines[k - j] for j in range(1, k + 1)) / k)
                cosines.append(-sum(j * a[j] * sines[k - j] for j in range(1, k + 1)) / k)
        return sines[k] if name == "sin" else cosines[k]


def taylor_event(rhs: ca.Function, order: int) -> ca.Function:
    """The event of Taylor steps of ``order`` for ``rhs(t, y, p)``.

    Carry (t, h, steps, 0, y); record (t_old, h, C) with the coefficients C (n, order + 1)
    stacked by order, the polynomial the interpolant evaluates (see
    :mod:`tether_ocp.integrators.stepping`).
    """
    coefficients = taylor_coefficients(rhs, order)
    n = rhs.size1_in(1)
    # SX: the step is one flat function (an MX graph of vector operations costs ~4 us
    # per step in calls and copies, as much as the order-13 coefficients themselves)
    c = ca.SX.sym("c", HEAD + n)
    q = ca.SX.sym("q", 4 + rhs.size1_in(2))
    t, steps, y = c[0], c[2], c[HEAD:]
    t_end, p = q[2], q[4:]  # q[3], rtol, has chosen the order
    C = coefficients(t, y, p)
    scale = ca.fmax(ca.mmax(ca.fabs(y)), 1)
    rho = ca.fmin(ca.power(scale / ca.mmax(ca.fabs(C[:, order - 1])), 1.0 / (order - 1)),
                  ca.power(scale / ca.mmax(ca.fabs(C[:, order])), 1.0 / order))
    h = rho * math.exp(-2.0 - 0.7 / (order - 1))
    clipped = h >= t_end - t
    step = ca.if_else(clipped, t_end - t, h)
    t_new = ca.if_else(clipped, t_end, t + step)
    carry = ca.vertcat(t_new, step, steps + 1, 0, _horner(C, step))
    attempt = ca.Function("taylor_attempt", [c, q], [carry, ca.vertcat(t, step, ca.vec(C))])
    payload = ca.SX.sym("C", n * (order + 1))
    theta = ca.SX.sym("theta")
    interpolant = ca.Function("taylor_interpolant", [payload, theta, ca.SX.sym("h")],
                              [_horner(ca.reshape(payload, n, order + 1), theta)])
    return event_function("taylor", attempt, interpolant)


def _horner(C, theta):
    """sum_k C[:, k] theta^k."""
    y = C[:, -1]
    for k in range(C.shape[1] - 2, -1, -1):
        y = y * theta + C[:, k]
    return y


def taylor(loop: ca.Function | Path, order: int, max_attempts: int) -> OneStepIntegrator:
    """The integrator of a :func:`taylor_event` of ``order`` (or of its compiled loop's
    library)."""

    def start(t0, y0, p, rtol, t_end):
        return np.concatenate(([t0, t_end - t0, 0, 0], y0))

    return OneStepIntegrator("taylor", loop, start, max_attempts, {"order": order})
