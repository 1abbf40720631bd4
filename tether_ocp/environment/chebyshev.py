"""Chebyshev series of the model time as casadi expressions: fits, Clenshaw, segments.

The environment's slowly varying data (the DE405 ephemeris, the celestial pole's
coordinates) enter the model as polynomials of t: on each segment of time a series
sum_k c_k T_k(x) in the normalised time x = scale t + shift (x in [-1, 1] on the
segment), evaluated by Clenshaw's recurrence, and consecutive segments switched by
``casadi.if_else`` at their boundaries. A single segment has no switch at all, so it
stays a smooth expression of t (the Taylor integrator can take it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.polynomial import chebyshev

from tether_ocp.parameters import Parameter

OVERSHOOT_PAD_S = 600.0
"""Time (s) past either end of a span over which the expressions stay exact (an
integrator may step past its last output and interpolate back)."""

_SHORTEST_SEGMENT_S = 60.0


@dataclass(frozen=True)
class ChebyshevSegment:
    """k series on one segment of model time.

    Attributes
    ----------
    coefficients : (k, n) array, row i holding the Chebyshev coefficients of series i.
    scale : dx/dt (1/s), the normalised time's rate.
    shift : x at t = 0 (-).
    """

    coefficients: np.ndarray
    scale: float
    shift: float

    @classmethod
    def on_interval(cls, coefficients: np.ndarray, start_s: float, end_s: float
                    ) -> ChebyshevSegment:
        """The segment whose x runs from -1 at ``start_s`` to 1 at ``end_s`` (s)."""
        return cls(np.asarray(coefficients, dtype=float), 2.0 / (end_s - start_s),
                   -(start_s + end_s) / (end_s - start_s))


def clenshaw(coefficients: ca.DM, x):
    """sum_k c_k T_k(x) for the columns c_k of ``coefficients`` (k, n): a (k, 1) value."""
    rows, n = coefficients.shape
    b1 = ca.DM.zeros(rows)
    b2 = ca.DM.zeros(rows)
    for k in range(n - 1, 0, -1):
        b1, b2 = coefficients[:, k] + 2 * x * b1 - b2, b1
    return coefficients[:, 0] + x * b1 - b2


class PiecewiseChebyshev:
    """Consecutive Chebyshev segments as one casadi expression of t.

    Parameters
    ----------
    segments : the segments in time order.
    boundaries_s : the model times (s) where segment i + 1 takes over from segment i,
        one fewer than the segments.
    factor : a constant the series are multiplied by (e.g. a unit conversion).

    Attributes
    ----------
    parameters, symbols : empty unless :meth:`parametrise` made the data parameters.
    """

    def __init__(self, segments: Sequence[ChebyshevSegment], boundaries_s: Sequence[float],
                 factor: float = 1.0):
        if len(boundaries_s) != len(segments) - 1:
            raise ValueError(f"{len(segments)} segments need {len(segments) - 1} boundaries, "
                             f"got {len(boundaries_s)}")
        self.segments = tuple(segments)
        self.boundaries_s = tuple(float(b) for b in boundaries_s)
        self._coefficients = [ca.DM(factor * s.coefficients) for s in self.segments]
        self.parameters: tuple[Parameter, ...] = ()
        self.symbols: dict[str, ca.SX] = {}
        self._symbolic: list | None = None  # per slot: (coefficients, scale, shift, start)

    def parametrise(self, name: str, slots: int, unit: str) -> None:
        """Make the data parameters: a symbolic expression of t (SX) then holds ``slots``
        segments whose coefficients, scale, shift and start time are
        :class:`~tether_ocp.parameters.Parameter` symbols (``tabulated``), their nominal
        values this span's; the slots past the span's segments start at +huge and are zero.
        So every span with at most ``slots`` segments has the same expression, and one
        compiled model serves them all. Numeric t still evaluates the numbers.

        name : the parameters' prefix; unit : the series' unit.
        """
        if slots < len(self.segments):
            raise ValueError(f"{len(self.segments)} segments do not fit {slots} slots")
        rows, degree = self._coefficients[0].shape
        parameters, slot_symbols = [], []
        for k in range(slots):
            real = k < len(self.segments)
            values = (np.asarray(self._coefficients[k]) if real else np.zeros((rows, degree)))
            segment = self.segments[k] if real else ChebyshevSegment(values, 0.0, 0.0)
            start = (-_NEVER if k == 0 else self.boundaries_s[k - 1] if real else _NEVER)
            named = [(f"{name}_{k}_c{i}_{j}", values[i, j], unit)
                     for i in range(rows) for j in range(degree)]
            named += [(f"{name}_{k}_scale", segment.scale, "1/s"),
                      (f"{name}_{k}_shift", segment.shift, "-"), (f"{name}_{k}_start", start, "s")]
            symbols = [ca.SX.sym(label) for label, _, _ in named]
            parameters += [Parameter(label, float(value), u, f"{name} series, slot {k}",
                                     tabulated=True) for label, value, u in named]
            self.symbols.update({label: symbol for (label, _, _), symbol
                                 in zip(named, symbols)})
            coefficients = ca.reshape(ca.vertcat(*symbols[:rows * degree]), degree, rows).T
            slot_symbols.append((coefficients, *symbols[rows * degree:]))
        self.parameters = tuple(parameters)
        self._symbolic = slot_symbols

    def __call__(self, t):
        """The k series at t (a (k, 1) casadi value of the type of t)."""
        if self._symbolic is not None and isinstance(t, ca.SX):
            pieces = [(clenshaw(coefficients, scale * t + shift), start)
                      for coefficients, scale, shift, start in self._symbolic]
        else:
            pieces = [(clenshaw(coefficients, segment.scale * t + segment.shift), start)
                      for coefficients, segment, start in zip(
                          self._coefficients, self.segments, (None, *self.boundaries_s))]
        value = pieces[-1][0]
        for (piece, _), (_, start) in zip(reversed(pieces[:-1]), reversed(pieces[1:])):
            value = ca.if_else(t < start, piece, value)
        return value


_NEVER = 1e300
"""The start (s) of a slot no segment fills, and before the first: never reached."""


def slots_for(count: int, least: int = 1) -> int:
    """The slots a series of ``count`` segments is compiled with: the next power of two, at
    least ``least`` (few distinct models as the span grows)."""
    return max(least, 1 << max(0, count - 1).bit_length())


def fit_segments(function: Callable[[np.ndarray], np.ndarray], start_s: float, end_s: float,
                 *, tolerance: float, longest_s: float, degrees: Sequence[int]
                 ) -> PiecewiseChebyshev:
    """Chebyshev fits of ``function`` over [start_s, end_s] to within ``tolerance``.

    The interval is cut into equal segments no longer than ``longest_s``; on each,
    the lowest degree of ``degrees`` whose interpolant at the Chebyshev points of the
    first kind is within ``tolerance`` of ``function`` at the points halfway between
    them (and at the ends) is kept; a segment no degree fits is halved.

    Parameters
    ----------
    function : t (m,) in s -> values (k, m), vectorised.
    start_s, end_s : the interval (s), end_s > start_s.
    tolerance : largest error allowed at the check points, in the unit of the values.
    longest_s : the longest segment (s).
    degrees : the degrees to try, increasing.
    """
    count = max(1, math.ceil((end_s - start_s) / longest_s))
    edges = np.linspace(start_s, end_s, count + 1)
    pieces: list[tuple[float, ChebyshevSegment]] = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        pieces.extend(_fit(function, lo, hi, tolerance, degrees))
    return PiecewiseChebyshev([segment for _, segment in pieces],
                              [start for start, _ in pieces[1:]])


def _fit(function, lo: float, hi: float, tolerance: float, degrees
         ) -> list[tuple[float, ChebyshevSegment]]:
    """[(start, segment)] covering [lo, hi]: one segment, or those of its two halves."""
    for degree in degrees:
        nodes = np.cos(math.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
        coefficients = chebyshev.chebfit(nodes, function(_time(nodes, lo, hi)).T, degree).T
        edges = np.concatenate(([1.0], nodes, [-1.0]))
        between = 0.5 * (edges[:-1] + edges[1:])
        checks = np.concatenate((between, [-1.0, 1.0]))
        error = np.abs(chebyshev.chebval(checks, coefficients.T)
                       - function(_time(checks, lo, hi))).max()
        if error <= tolerance:
            return [(lo, ChebyshevSegment.on_interval(coefficients, lo, hi))]
    if hi - lo < 2 * _SHORTEST_SEGMENT_S:
        raise RuntimeError(f"no Chebyshev fit to {tolerance:g} on [{lo}, {hi}] s: the "
                           "function is not smooth at that level")
    middle = 0.5 * (lo + hi)
    return (_fit(function, lo, middle, tolerance, degrees)
            + _fit(function, middle, hi, tolerance, degrees))


def _time(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return lo + (x + 1.0) * (0.5 * (hi - lo))


class Span:
    """Mixin of the models whose expressions hold on the model times [0, span_s].

    Subclasses set ``span_s`` (s) and the class attribute ``span_label``.
    """

    span_s: float
    span_label: str

    def check_duration(self, duration_s: float) -> None:
        """Raise ValueError unless a run of ``duration_s`` seconds from t = 0 fits the span."""
        if not 0 <= float(duration_s) <= self.span_s:
            raise ValueError(
                f"a run of {duration_s} s does not fit the {self.span_label} span "
                f"[0, {self.span_s}] s; build the {type(self).__name__} with a longer span_s")

    def _shared(self, what: str, t, compute):
        """compute(t), built once per symbol t: every force of a model asks for the
        environment at the model's one t, and an SX graph would otherwise hold a copy
        of the series for each."""
        if not isinstance(t, (ca.SX, ca.MX)):
            return compute(t)
        built = self.__dict__.setdefault("_built", {})  # what -> (symbol t, expression)
        symbol, value = built.get(what, (None, None))
        if symbol is not t:
            value = compute(t)
            built[what] = (t, value)
        return value

    def _check_time(self, t) -> None:
        """Raise ValueError for a numeric t outside [0, span_s] (symbols pass)."""
        if isinstance(t, (ca.SX, ca.MX)):
            return
        values = np.asarray(ca.DM(t)).ravel()
        if values.size != 1:
            raise ValueError(f"t must be a scalar, got {values.size} values")
        if not 0 <= values[0] <= self.span_s:
            raise ValueError(f"t = {values[0]} s is outside the {self.span_label} span "
                             f"[0, {self.span_s}] s")
