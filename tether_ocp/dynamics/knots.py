"""Tether length profiles given by knots: the exchange format of deployment profiles.

A profile is a table of knots (t_k, L_k, L'_k, L''_k) (CSV columns ``t_s, length_m,
length_rate_m_s, length_accel_m_s2``). Between consecutive knots L(t) is the quintic that
matches L, L' and L'' at both ends (the convention of scipy's ``BPoly.from_derivatives``),
so L, L' and L'' are continuous (the tension depends on L''; a jump in it is a jump in the
tension no spool motor makes). Before the first knot (t = 0) nothing is defined; after the
last knot L stays at its last value.

:class:`KnotProfile` implements :class:`tether_ocp.dynamics.length.LengthProfile` as one symbolic
CasADi expression of t: the model differentiates it for L' and L'', and IDAS, CVODES, the
one-step integrators, the state correction and the tension take it like any profile.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from os import PathLike

import casadi as ca
import numpy as np
from numpy.polynomial import polynomial

from tether_ocp.parameters import Parameter
from tether_ocp.tables import write_csv

PROFILE_COLUMNS = ("t_s", "length_m", "length_rate_m_s", "length_accel_m_s2")
"""The columns of a profile file, in the order they are written."""

_UNITS = ("s", "m", "m/s", "m/s^2")


class ProfileError(ValueError):
    """A profile table breaks a rule; the message is one line."""


class KnotProfile:
    """L(t), m, from knots: quintic Hermite pieces, constant after the last knot.

    Parameters
    ----------
    t_s : (K,) knot times, s since the scenario's epoch, strictly increasing from 0.
    length_m : (K,) tether length at the knots, m, > 0 (and > 0 between them).
    length_rate_m_s : (K,) L' at the knots, m/s.
    length_accel_m_s2 : (K,) L'' at the knots, m/s^2.

    Raises
    ------
    ProfileError : fewer than two knots, a time that does not increase, a first knot not
        at t = 0, a value that is not finite, or a length <= 0 at or between knots.
    """

    def __init__(self, t_s, length_m, length_rate_m_s, length_accel_m_s2):
        columns = [np.asarray(c, dtype=float).ravel() for c in
                   (t_s, length_m, length_rate_m_s, length_accel_m_s2)]
        if len({c.size for c in columns}) != 1:
            raise ProfileError("the four knot columns must have the same length")
        for name, column in zip(PROFILE_COLUMNS, columns):
            bad = np.flatnonzero(~np.isfinite(column))
            if bad.size:
                raise ProfileError(f"{name} at knot {bad[0] + 1} is not a finite number")
        t, length, rate, accel = columns
        if t.size < 2:
            raise ProfileError(f"needs at least two knots, got {t.size}")
        if t[0] != 0.0:
            raise ProfileError(f"the first knot must be at t_s = 0 (the scenario's epoch), "
                               f"got {t[0]:g}")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise ProfileError(f"t_s must increase from knot to knot: knot {k + 2} "
                               f"(t_s = {t[k + 1]:g}) is not after knot {k + 1} (t_s = {t[k]:g})")
        if np.any(length <= 0):
            k = int(np.flatnonzero(length <= 0)[0])
            raise ProfileError(f"length_m at knot {k + 1} is {length[k]:g}: must be > 0")
        self._knots = np.column_stack(columns)
        self._knots.setflags(write=False)
        self._coefficients = np.column_stack(quintic_coefficients(
            t[:-1], t[1:], length[:-1], length[1:], rate[:-1], rate[1:], accel[:-1], accel[1:]))
        # the knots are parameters, so a compiled model serves every profile of as many knots
        self.parameters = tuple(
            Parameter(_knot_name(k, column), float(value), unit, f"{column} of knot {k}")
            for k, row in enumerate(self._knots)
            for column, value, unit in zip(PROFILE_COLUMNS, row, _UNITS))
        (lowest, where), _ = self._extremes(0)
        if lowest <= 0:
            raise ProfileError(f"the quintic between knots dips to L = {lowest:.4g} m at "
                               f"t = {where:.6g} s: the length must stay > 0 (add knots or "
                               "change the rates there)")
        t_sym = ca.SX.sym("t")
        length_expr = self.length(t_sym, {par.name: par.nominal for par in self.parameters})
        rate_expr = ca.jacobian(length_expr, t_sym)
        self._function = ca.Function(
            "knot_profile", [t_sym],
            [length_expr, rate_expr, ca.jacobian(rate_expr, t_sym)],
            ["t"], ["L", "Ldot", "Lddot"])

    # ------------------------------------------------------------------ the profile
    @property
    def knots(self) -> np.ndarray:
        """(K, 4) the knots: t_s, length_m, length_rate_m_s, length_accel_m_s2 (read-only)."""
        return self._knots

    @property
    def final_length_m(self) -> float:
        """The length at the last knot, m, kept ever after."""
        return float(self._knots[-1, 1])

    @property
    def end_s(self) -> float:
        """Time of the last knot, s."""
        return float(self._knots[-1, 0])

    def settles(self) -> bool:
        """Whether the last knot is at rest (L' = L'' = 0), so that L, L' and L'' stay
        continuous as L becomes constant after it."""
        return bool(self._knots[-1, 2] == 0.0 and self._knots[-1, 3] == 0.0)

    def length(self, t: ca.SX, p: Mapping[str, ca.SX], within: ca.SX | None = None) -> ca.SX:
        """L(t), m, from the knot parameters in p: the piece containing t (or the time
        ``within``, s) is picked by comparisons (exactly: each ``if_else`` adds a zero), so
        its derivatives in t are the piece's own."""
        within = t if within is None else within
        t0, length, rate, accel = ([p[_knot_name(k, column)] for k in range(len(self._knots))]
                                   for column in PROFILE_COLUMNS)
        pieces = [quintic_coefficients(t0[k], t0[k + 1], length[k], length[k + 1], rate[k],
                                        rate[k + 1], accel[k], accel[k + 1])
                  for k in range(len(t0) - 1)]
        # the pieces, then the constant after the last knot
        starts = [*t0[:-1], t0[-1]]
        inverse_steps = [*(1 / (t0[k + 1] - t0[k]) for k in range(len(t0) - 1)), 0]
        coefficients = [*pieces, (length[-1], 0, 0, 0, 0, 0)]

        def selected(values):
            value = ca.SX(values[0])
            for k in range(1, len(values) - 1):
                value = ca.if_else(within >= t0[k], values[k], value)
            return ca.if_else(within > t0[-1], values[-1], value)  # the last knot ends a piece

        s = (t - selected(starts)) * selected(inverse_steps)
        result = selected([piece[5] for piece in coefficients])
        for j in range(4, -1, -1):
            result = result * s + selected([piece[j] for piece in coefficients])
        return result

    def symbolic(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """L (m), L' (m/s), L'' (m/s^2) at a symbolic time t (s), knots as numbers."""
        return tuple(self._function(t))

    def jerk(self, t: ca.SX, within: ca.SX) -> ca.SX:
        """The jerk (m/s^3) at a symbolic time t (s) of the piece that holds the time
        ``within`` (s): a step that ends on a knot takes its own piece's jerk to its end."""
        length = self.length(t, {par.name: par.nominal for par in self.parameters}, within)
        return ca.jacobian(ca.jacobian(ca.jacobian(length, t), t), t)

    def evaluate(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """L (m), L' (m/s), L'' (m/s^2) at the times t_s (s), from the symbolic profile."""
        t_s = np.atleast_1d(np.asarray(t_s, dtype=float))
        values = self._function.map(t_s.size)(t_s)
        return tuple(np.asarray(v).ravel() for v in values)

    def derivative_range(self, order: int) -> tuple[float, float]:
        """(min, max) over [0, end_s] of the derivative of the given order (0: L in m,
        1: L' in m/s, 2: L'' in m/s^2, 3: the jerk L''' in m/s^3), exact: at the pieces'
        ends and the real roots of the next derivative inside them."""
        (low, _), (high, _) = self._extremes(order)
        return low, high

    def _extremes(self, order: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """((min, its time), (max, its time)) of the derivative of the given order."""
        low, high = (math.inf, 0.0), (-math.inf, 0.0)
        for coefficients, t0, h in zip(self._coefficients, self._knots[:-1, 0],
                                       np.diff(self._knots[:, 0])):
            piece = polynomial.polyder(coefficients, order) / h**order
            candidates = [0.0, 1.0]
            slope = np.trim_zeros(polynomial.polyder(piece), "b")
            if slope.size > 1:
                candidates += [r.real for r in polynomial.polyroots(slope)
                               if abs(r.imag) < 1e-12 and 0.0 < r.real < 1.0]
            values = polynomial.polyval(np.array(candidates), piece)
            i, j = int(np.argmin(values)), int(np.argmax(values))
            if values[i] < low[0]:
                low = (float(values[i]), float(t0 + h * candidates[i]))
            if values[j] > high[0]:
                high = (float(values[j]), float(t0 + h * candidates[j]))
        return low, high

    # ------------------------------------------------------------------ files
    def to_csv(self, path: str | PathLike) -> None:
        """Write the knots as CSV (header row :data:`PROFILE_COLUMNS`, 17 digits, so
        reading the file back gives the same profile)."""
        write_csv(path, dict(zip(PROFILE_COLUMNS, self._knots.T)))


def read_profile(path: str | PathLike) -> KnotProfile:
    """Read a profile CSV: a header row naming :data:`PROFILE_COLUMNS` (in any order),
    then one knot per row; lines starting with ``#`` and blank lines are skipped.

    Raises
    ------
    ProfileError : the file cannot be read, has other columns, a value that is not a
        number, or knots that break a rule of :class:`KnotProfile`.
    """
    try:
        with open(path, newline="") as handle:
            rows = [row for row in csv.reader(handle)
                    if row and any(cell.strip() for cell in row)
                    and not row[0].lstrip().startswith("#")]
    except OSError as exc:
        raise ProfileError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ProfileError(f"not a UTF-8 text file ({exc.reason})") from None
    if not rows:
        raise ProfileError(f"the file is empty; expected a header row "
                           f"{','.join(PROFILE_COLUMNS)} and one knot per row")
    header = [cell.strip() for cell in rows[0]]
    if sorted(header) != sorted(PROFILE_COLUMNS):
        raise ProfileError(f"columns {','.join(header)}: expected exactly "
                           f"{','.join(PROFILE_COLUMNS)}")
    values = np.empty((len(rows) - 1, len(PROFILE_COLUMNS)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ProfileError(f"row {i + 2} has {len(row)} values, the header "
                               f"{len(header)}")
        for j, cell in enumerate(row):
            try:
                values[i, j] = float(cell)
            except ValueError:
                raise ProfileError(f"row {i + 2}, column {header[j]}: {cell.strip()!r} is "
                                   "not a number") from None
    order = [header.index(name) for name in PROFILE_COLUMNS]
    return KnotProfile(*values[:, order].T)


def _knot_name(k: int, column: str) -> str:
    return f"knot{k}_{column}"


def quintic_coefficients(t0, t1, l0, l1, d0, d1, a0, a1) -> tuple:
    """The coefficients a0..a5 of the quintic in s = (t - t0)/(t1 - t0) with the values,
    first and second derivatives (l, d, a) at both ends; elementwise arithmetic only, so
    it takes numbers, numpy arrays (one piece per element) or CasADi symbols."""
    h = t1 - t0
    c0, c1, c2 = l0, h * d0, 0.5 * h**2 * a0
    # the conditions at s = 1 on a3..a5, [[1, 1, 1], [3, 4, 5], [6, 12, 20]], inverted
    r0, r1, r2 = l1 - c0 - c1 - c2, h * d1 - c1 - 2 * c2, h**2 * a1 - 2 * c2
    return (c0, c1, c2, 10 * r0 - 4 * r1 + 0.5 * r2, -15 * r0 + 7 * r1 - r2,
            6 * r0 - 3 * r1 + 0.5 * r2)
