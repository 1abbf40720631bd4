"""Direct collocation of the length manoeuvre into an NLP for IPOPT.

The transcription (a value of its own, :class:`Transcription`) on a :class:`Mesh` of N
intervals over [0, t_f]. In each interval the 12 states (r_cm, v_cm, d, d') are a
polynomial of degree ``degree`` collocated at the Gauss-Radau points (the last one is the
interval's end), and L(t) is the quintic that takes the values (L, L', L'') at the two mesh
points: the NLP's variables there are the knots of the profile, so the profile flown is the
profile optimised, exactly, and L, L', L'' are continuous by construction. Its jerk is
quadratic in each interval, so a boundary arc of the tension (the optimum rides the margin
for most of a deployment) is followed at every collocation point, not at one per interval
as a constant jerk would.

The mesh (:class:`Mesh`) starts in two parts. Right after an ejection the short tether's
rotation and tension change on the time scale t_a = L0/abs(L'(0)) (10 s for 0.5 m at
5 cm/s): a quarter of the intervals cover [0, t_1], t_1 = min(10 t_a, half the fastest
possible manoeuvre abs(L_f - L0)/max rate), in absolute time, growing geometrically
(density 1/(t + t_a)); the rest divide [t_1, t_f] equally and stretch with t_f, a variable
of a min-time problem. Every mesh point is offset + share t_f, so the refinement
(:mod:`tether_ocp.deployment.refinement`) splits intervals of either part.

Constraints: collocation defects; the tension >= the floor (the margin, or above it by the
refinement's lift) and <= the ceiling at t = 0, at every collocation point and at
CHECKS_PER_GAP points between each pair of them (:meth:`CollocationNLP._tension_between_points`);
the boundary conditions; the final libration bounds (:func:`tether_ocp.libration.libration_state`
through the dynamics). The spool bounds hold everywhere, not only at points: each piece of
L, L', L'' and the jerk is a polynomial, which lies within bounds wherever its Bernstein
coefficients do (they are linear in the knots), so min <= L <= max, abs(L') <= the rate
limit, abs(L'') <= the acceleration limit and abs(L''') <= the jerk limit are imposed on
those. Every variable and constraint is scaled to O(1): lengths by the longest allowed,
rates by the rate limit, L'' by the acceleration limit, the jerk by its limit, the states
by :attr:`DeploymentProblem.state_scale`, the tension by the margin, t_f by its guess.

Every interval's constraints and objective term are one SX Function of its own variables,
mapped over the mesh; IPOPT's derivatives are assembled from that one interval's
(:mod:`tether_ocp.deployment.assembly`).

A min-time objective t_f/t_ref gets a small regularisation, ``jerk_regularization`` (1e-3)
times the time average of (L'''/max jerk)^2: the jerk is singular wherever no constraint is
active, and the finer the mesh the more such directions IPOPT must settle. A min-effort
objective is the time average of (L''/:attr:`DeploymentProblem.effort_scale_m_s2`)^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tether_ocp.deployment.assembly import Block, assemble
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile, quintic_coefficients

GRADED_SPAN_EJECTIONS = 10.0
"""The graded first part of the mesh spans this many ejection time scales L0/L'(0)."""
FINAL_LIBRATION = ("alpha", "beta", "alpha_dot", "beta_dot")
SPOOL_BACKOFF = 1e-7
"""The spool limits are imposed this much (relative) inside: ten times IPOPT's own
relaxation of its bounds (``bound_relax_factor``, 1e-8), so the optimum meets them."""
CHECKS_PER_GAP = 3
"""Points between each pair of neighbouring collocation points where the tension is also
bounded (:meth:`CollocationNLP._tension_between_points`)."""
MIN_TIME_FLOOR = 1e-3
"""A min-time t_f is at least this share of the horizon (and at least the time the rate
limit needs for abs(L_f - L0))."""


@dataclass(frozen=True)
class Transcription:
    """How the problem is discretised.

    Parameters
    ----------
    intervals : mesh intervals N of the first mesh (the [deployment] ``intervals`` key).
    degree : degree of the state polynomials (Gauss-Radau IIA collocation points per
        interval: the last is the interval's end, where the next interval starts).
    graded_share : the share of the intervals in the graded first part of the mesh.
    jerk_regularization : weight of the mean of (L'''/max jerk)^2 added to a min-time
        objective t_f / t_ref.
    """

    intervals: int = 80
    degree: int = 5
    graded_share: float = 0.25
    jerk_regularization: float = 1e-3

    def __post_init__(self):
        if self.intervals < 4:
            raise ValueError(f"intervals = {self.intervals}: must be >= 4")
        if not 1 <= self.degree <= 9:
            raise ValueError(f"degree = {self.degree}: must be in [1, 9]")
        if not 0 <= self.graded_share < 1:
            raise ValueError(f"graded_share = {self.graded_share}: must be in [0, 1)")
        if self.jerk_regularization < 0:
            raise ValueError(f"jerk_regularization = {self.jerk_regularization}: must be >= 0")


class Mesh:
    """Mesh points t_k = offset_k + share_k t_f, s (see the module docstring).

    Attributes
    ----------
    offset, share : (N+1,) the two parts of each mesh time.
    """

    def __init__(self, offset, share):
        self.offset = np.asarray(offset, dtype=float)
        self.share = np.asarray(share, dtype=float)

    @classmethod
    def first(cls, problem: DeploymentProblem, transcription: Transcription) -> "Mesh":
        """The starting mesh of the module docstring."""
        n, s = transcription.intervals, problem.settings
        t_a = problem.ejection_time_s
        graded = round(transcription.graded_share * n) if t_a is not None else 0
        first = np.zeros(1)
        first_part_s = 0.0  # t_1, the end of the graded part
        if graded:
            fastest = abs(s.final_length_m - s.initial_length_m) / s.max_rate_m_s
            first_part_s = GRADED_SPAN_EJECTIONS * t_a
            if fastest > 0:
                first_part_s = min(first_part_s, 0.5 * fastest)
            first = t_a * np.expm1(np.log1p(first_part_s / t_a)
                                   * np.arange(graded + 1) / graded)
            first[-1] = first_part_s
        u = np.linspace(0.0, 1.0, n - graded + 1)[1:]
        return cls(np.concatenate([first, first_part_s * (1 - u)]),
                   np.concatenate([np.zeros(graded + 1), u]))

    @property
    def intervals(self) -> int:
        return self.offset.size - 1

    def split(self, pieces) -> "Mesh":
        """The mesh with interval i divided into pieces[i] >= 1 equal parts."""
        offset, share = [self.offset[:1]], [self.share[:1]]
        for i, count in enumerate(np.asarray(pieces, dtype=int)):
            where = self.inside(i, np.arange(1, count + 1) / count)
            offset.append(where[0])
            share.append(where[1])
        return Mesh(np.concatenate(offset), np.concatenate(share))

    def times(self, t_f):
        """The mesh times (N+1,), s, for a t_f (s; a number or a CasADi symbol)."""
        return self.at(self.offset, self.share, t_f)

    @staticmethod
    def at(offset, share, t_f):
        """offset + share t_f for arrays of offsets and shares (numbers or symbols)."""
        if isinstance(t_f, (ca.MX, ca.SX)):
            return ca.DM(offset) + ca.DM(share) * t_f
        return np.asarray(offset) + np.asarray(share) * t_f

    def inside(self, interval: int, tau) -> tuple[np.ndarray, np.ndarray]:
        """(offset, share) of the points tau (in [0, 1]) of an interval."""
        tau = np.asarray(tau, dtype=float)
        k = interval
        return (self.offset[k] + tau * (self.offset[k + 1] - self.offset[k]),
                self.share[k] + tau * (self.share[k + 1] - self.share[k]))


def lagrange(points: np.ndarray, at: np.ndarray, derivative: bool = False) -> np.ndarray:
    """(len(at), len(points)): the Lagrange basis on ``points`` (or its derivative)
    evaluated at ``at``."""
    at = np.atleast_1d(np.asarray(at, dtype=float))
    basis = np.empty((at.size, points.size))
    for r in range(points.size):
        others = np.delete(points, r)
        polynomial = np.poly1d(others, r=True) / np.prod(points[r] - others)
        basis[:, r] = (np.polyder(polynomial) if derivative else polynomial)(at)
    return basis


def _bernstein(degree: int) -> np.ndarray:
    """(degree+1, degree+1): power coefficients in s on [0, 1] to Bernstein coefficients."""
    return np.array([[math.comb(k, j) / math.comb(degree, j) if j <= k else 0.0
                      for j in range(degree + 1)] for k in range(degree + 1)])


def _derivative_coefficients(coefficients, order: int) -> list:
    """The power coefficients (in s) of the order-th s-derivative of a polynomial."""
    return [math.perm(j, order) * coefficients[j] for j in range(order, len(coefficients))]


def _integral_of_square(coefficients) -> object:
    """The integral over s in [0, 1] of the squared polynomial (power coefficients)."""
    return sum(coefficients[i] * coefficients[j] / (i + j + 1)
               for i in range(len(coefficients)) for j in range(len(coefficients)))


def profile_at(left, right, h, tau):
    """(L, L', L'') (3, len(tau)) at the points tau in [0, 1] of an interval of length h
    (s) whose ends have the values ``left`` and ``right`` (3,): the quintic of the knots
    (numbers or CasADi symbols)."""
    c = quintic_coefficients(0.0, h, left[0], right[0], left[1], right[1], left[2], right[2])
    if isinstance(h, (ca.MX, ca.SX)) or isinstance(left, (ca.MX, ca.SX)):
        tau = ca.DM(np.atleast_1d(tau)).T
        rows = []
        for order in range(3):
            d = _derivative_coefficients(c, order)
            value = d[-1]
            for coefficient in reversed(d[:-1]):
                value = value * tau + coefficient
            rows.append(value / h**order)
        return ca.vertcat(*rows)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    return np.vstack([np.polynomial.polynomial.polyval(tau, _derivative_coefficients(c, order))
                      / h**order for order in range(3)])


@dataclass(frozen=True)
class Tightening:
    """How far inside the problem's bounds the NLP imposes them, relative to each bound:
    the tension floor in interval i at margin (1 + ``tension[i]``) (an empty tuple: at the
    margin everywhere), the ceiling at (1 - ``ceiling``) and each final libration bound at
    (1 - ``final[k]``). The refinement sets them from what the optimum and its
    re-simulation miss (:mod:`tether_ocp.deployment.refinement`)."""

    tension: tuple[float, ...] = ()
    ceiling: float = 0.0
    final: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def floor_lift(self, intervals: int) -> np.ndarray:
        """(intervals,) the tension floor's lift in each interval, relative to the margin."""
        return np.asarray(self.tension, dtype=float) if self.tension else np.zeros(intervals)


@dataclass
class Guess:
    """An initial point in SI units: t_f (s), the states (12, 1 + N degree) at t = 0 and
    the collocation points, and (L, L', L'') (3, N+1) at the mesh points."""

    name: str
    t_f_s: float
    states: np.ndarray
    profile: np.ndarray


@dataclass
class Solution:
    """A point of the NLP in SI units (see :meth:`CollocationNLP.unpack`).

    Attributes
    ----------
    t_f_s : the final time, s.
    mesh_s : (N+1,) the mesh times, s.
    times_s : (1 + N degree,) t = 0 and the collocation points, s.
    states : (12, 1 + N degree) the states there (relative layout, SI units).
    profile : (3, N+1) L (m), L' (m/s), L'' (m/s^2) at the mesh points: the knots.
    """

    t_f_s: float
    mesh_s: np.ndarray
    times_s: np.ndarray
    states: np.ndarray
    profile: np.ndarray

    def knots(self) -> KnotProfile:
        """The profile as knots at the mesh points."""
        return KnotProfile(self.mesh_s, *self.profile)

    def interval_of(self, times_s) -> np.ndarray:
        """The mesh interval of each time (s): the last for t_f and after, the first before 0."""
        mesh = self.mesh_s
        return np.clip(np.searchsorted(mesh, times_s, side="right") - 1, 0, mesh.size - 2)


class CollocationNLP:
    """The NLP of a manoeuvre on a mesh, ready for ``nlpsol``.

    Parameters
    ----------
    problem, transcription : the statement and its discretisation.
    mesh : the mesh (default: :meth:`Mesh.first`).
    t_f_scale_s : the scale of t_f, s (its first guess).
    tightening : how far inside the bounds they are imposed (default: not at all).

    Attributes
    ----------
    nlp : ``{"x", "f", "g"}`` (MX) for :func:`casadi.nlpsol`.
    lbx, ubx, lbg, ubg : bounds (numpy).
    mesh : the :class:`Mesh`.
    groups : per constraint row, the name of its group (for the infeasibility report).
    """

    def __init__(self, problem: DeploymentProblem, transcription: Transcription,
                 t_f_scale_s: float, mesh: Mesh | None = None,
                 tightening: Tightening = Tightening()):
        self.problem, self.transcription = problem, transcription
        self.mesh = mesh if mesh is not None else Mesh.first(problem, transcription)
        s, n, deg = problem.settings, self.mesh.intervals, transcription.degree
        self.tightening = tightening
        self._t_ref = t_f_scale_s
        self._tau = np.array(ca.collocation_points(deg, "radau"))
        self.points = np.concatenate([[0.0], self._tau])
        self._state_scale = problem.state_scale
        self._profile_scale = np.array([s.max_length_m, s.max_rate_m_s, s.max_accel_m_s2])
        self._npoints = 1 + n * deg
        self._sizes = (1, 12 * self._npoints, 3 * (n + 1))
        self._ceiling = (np.inf if s.max_tension_N is None else  # scaled by the margin
                         s.max_tension_N * (1 - tightening.ceiling) / s.tension_margin_N)
        interval, interval_rows = self._interval_block()
        boundary = self._boundary_block()
        linear = np.zeros(sum(self._sizes))
        linear[0] = 1.0 if problem.min_time else 0.0
        self.nlp, self.derivatives = assemble([interval, boundary], linear.size, linear)
        self._row_bounds(interval_rows)
        self.lbx, self.ubx = self._bounds()

    # ---------------------------------------------------------------- one interval
    def _interval_block(self) -> tuple[Block, list[tuple[str, float, float, float]]]:
        """The constraints and objective term of one interval, as a :class:`Block` of
        z = (its states at the start and its points, scaled, column by column; its two
        knots, scaled; t_f / t_ref) and part = (the offsets and shares of its two ends),
        and per constraint row (group, low, high, tau: where in the interval)."""
        problem, s = self.problem, self.problem.settings
        deg, function = self.transcription.degree, problem.dynamics.function
        z = ca.SX.sym("z", 12 * (deg + 1) + 7)
        part = ca.SX.sym("part", 4)
        states = ca.reshape(z[:12 * (deg + 1)], 12, deg + 1)
        knots = ca.reshape(z[12 * (deg + 1):-1], 3, 2) * ca.DM(self._profile_scale)
        t_f = z[-1] * self._t_ref
        start = part[0] + part[2] * t_f
        h = part[1] + part[3] * t_f - start
        x_si = states * ca.DM(self._state_scale)
        q = profile_at(knots[:, 0], knots[:, 1], h, self._tau)
        times = start + h * ca.DM(self._tau).T
        xdot, tension, _ = function.map(deg)(times, x_si[:, 1:], q)
        collocation = ca.DM(lagrange(self.points, self._tau, derivative=True).T)
        rows = [(ca.vec(ca.mtimes(states, collocation) - h * xdot / ca.DM(self._state_scale)),
                 [("dynamics", 0.0, 0.0, tau) for tau in np.repeat(self._tau, 12)])]
        ceiling = self._ceiling
        rows.append((ca.vec(tension) / s.tension_margin_N,
                     [("tension", 1.0, ceiling, tau) for tau in self._tau]))
        checks, between = self._tension_between_points(start, h, x_si, knots, q, times, tension)
        rows.append((ca.vec(between) / s.tension_margin_N,
                     [("tension", 1.0, ceiling, tau) for tau in checks]))
        rows.extend(self._spool_bounds(knots, h))
        if problem.min_time:
            jerk = [c / s.max_jerk_m_s3 for c in self._piece_derivatives(knots, h, 3)]
            objective = self.transcription.jerk_regularization * _integral_of_square(jerk) * h / t_f
        else:  # the mean of (L''/its scale)^2
            accel = [c / problem.effort_scale_m_s2 for c in self._piece_derivatives(knots, h, 2)]
            objective = _integral_of_square(accel) * h / t_f
        n, m = self.mesh.intervals, self.mesh
        columns = np.arange(deg + 1)[None, :] + deg * np.arange(n)[:, None]  # (n, deg + 1)
        state_index = 1 + 12 * columns[:, :, None] + np.arange(12)[None, None, :]
        knot_index = (self._sizes[0] + self._sizes[1] + 3 * (np.arange(n)[:, None, None]
                      + np.arange(2)[None, :, None]) + np.arange(3)[None, None, :])
        index = np.hstack([state_index.reshape(n, -1), knot_index.reshape(n, -1),
                           np.zeros((n, 1), dtype=int)]).T
        parts = np.vstack([m.offset[:-1], m.offset[1:], m.share[:-1], m.share[1:]])
        layout = [row for _, labels in rows for row in labels]
        block = Block(ca.Function("interval", [z, part],
                                  [ca.vertcat(*(expr for expr, _ in rows)), objective]),
                      index, parts)
        return block, layout

    def _boundary_block(self) -> Block:
        """The tension at t = 0 and the final libration, as a :class:`Block` of z = (t_f /
        t_ref, the final states, the first and the last knot), all scaled."""
        problem, s = self.problem, self.problem.settings
        function, n = problem.dynamics.function, self.mesh.intervals
        z = ca.SX.sym("z", 19)
        first, last = (z[13:16] * ca.DM(self._profile_scale),
                       z[16:19] * ca.DM(self._profile_scale))
        tension_0 = function(0.0, ca.DM(problem.initial_state), first)[1]
        libration = function(z[0] * self._t_ref, z[1:13] * ca.DM(self._state_scale), last)[2]
        g = ca.vertcat(tension_0 / s.tension_margin_N,
                       libration / ca.DM(problem.final_libration_bounds))
        knots = self._sizes[0] + self._sizes[1]
        index = np.concatenate([[0], 1 + 12 * (self._npoints - 1) + np.arange(12),
                                knots + np.arange(3), knots + 3 * n + np.arange(3)])
        return Block(ca.Function("boundary", [z, ca.SX.sym("part", 0)], [g, 0]),
                     index[:, None], np.zeros((0, 1)))

    def _row_bounds(self, interval_rows) -> None:
        """lbg, ubg and each row's group and place (offset, share), in the assembled order:
        every interval's rows, then the boundary's; the tension floor lifted by the
        tightening in each interval."""
        n = self.mesh.intervals
        lift = self.tightening.floor_lift(n)
        groups, low, high, tau = zip(*interval_rows)
        low = np.asarray(low)[None, :] + np.where(np.array(groups) == "tension", 1.0, 0.0)[
            None, :] * lift[:, None]
        where = [self.mesh.inside(i, tau) for i in range(n)]
        inside = 1 - np.asarray(self.tightening.final)
        self.lbg = np.concatenate([low.ravel(), [1 + lift[0]], -inside])
        self.ubg = np.concatenate([np.tile(high, n), [self._ceiling], inside])
        self.groups = [*groups * n, "tension", *(f"final {name}" for name in FINAL_LIBRATION)]
        self._row_offset = np.concatenate([*(w[0] for w in where), [0.0], np.zeros(4)])
        self._row_share = np.concatenate([*(w[1] for w in where), [0.0], np.ones(4)])

    # ---------------------------------------------------------------- the tension
    def _tension_between_points(self, start, h, x_si, knots, q, times, tension):
        """(tau, tensions): the tension also at CHECKS_PER_GAP points tau between each pair
        of neighbouring points of the interval. The tension is affine in L'' (eq 19):
        T = R + c L'', with R and c = dT/dL'' smooth functions of the states; R and c are
        interpolated from the interval's points by its Lagrange basis (to the
        collocation's own accuracy) and L'' is the exact quintic there. A min-time optimum
        rides the margin, and a tension held only at the points dips between them, where
        L'' is a cubic the points do not see."""
        function, deg = self.problem.dynamics.function, self.transcription.degree
        t, x, q_sym = ca.SX.sym("t"), ca.SX.sym("x", 12), ca.SX.sym("q", 3)
        slope = ca.Function("tension_slope", [t, x, q_sym],
                            [ca.jacobian(function(t, x, q_sym)[1], q_sym[2])])
        point_tension = ca.horzcat(function(start, x_si[:, 0], knots[:, 0])[1], tension)
        point_slope = ca.horzcat(slope(start, x_si[:, 0], knots[:, 0]),
                                 slope.map(deg)(times, x_si[:, 1:], q))
        rest = point_tension - point_slope * ca.horzcat(knots[2, 0], q[2, :])
        fractions = np.arange(1, CHECKS_PER_GAP + 1) / (CHECKS_PER_GAP + 1)
        checks = np.concatenate([a + fractions * (b - a) for a, b in zip(self.points[:-1],
                                                                          self.points[1:])])
        basis = ca.DM(lagrange(self.points, checks).T)
        between = profile_at(knots[:, 0], knots[:, 1], h, checks)[2, :]
        return checks, (ca.mtimes(rest, basis) + ca.mtimes(point_slope, basis) * between)

    # ---------------------------------------------------------------- the spool
    @staticmethod
    def _piece_derivatives(knots, h, order: int) -> list:
        """Per power of s, the coefficient of the interval's order-th time derivative of L
        (knots (3, 2) in SI units, h the interval's length)."""
        c = quintic_coefficients(0.0, h, knots[0, 0], knots[0, 1], knots[1, 0], knots[1, 1],
                                 knots[2, 0], knots[2, 1])
        return [term / h**order for term in _derivative_coefficients(c, order)]

    def _spool_limits(self) -> tuple[tuple[float, float, str], ...]:
        """(low, high, group) of the length, its rate, acceleration and jerk, moved inside
        the limits by SPOOL_BACKOFF (IPOPT meets a bound only to its own tolerance), except
        a length limit that L0 or L_f sits on."""
        s, inside = self.problem.settings, 1 - SPOOL_BACKOFF
        ends = (s.initial_length_m, s.final_length_m)
        low = s.min_length_m if s.min_length_m in ends else s.min_length_m / inside
        high = s.max_length_m if s.max_length_m in ends else s.max_length_m * inside
        return ((low, high, "length"),
                (-s.max_rate_m_s * inside, s.max_rate_m_s * inside, "rate"),
                (-s.max_accel_m_s2 * inside, s.max_accel_m_s2 * inside, "acceleration"),
                (-s.max_jerk_m_s3 * inside, s.max_jerk_m_s3 * inside, "jerk"))

    def _spool_bounds(self, knots, h) -> list:
        """(rows, labels): L within its bounds, abs(L'), abs(L'') and the jerk within the
        limits, everywhere in the interval: on the Bernstein coefficients of its pieces
        (those at the ends are the knots, bounded as variables, except the jerk's)."""
        rows = []
        for order, (low, high, group) in enumerate(self._spool_limits()):
            power = self._piece_derivatives(knots, h, order)
            bernstein = _bernstein(len(power) - 1)
            scale = max(abs(low), abs(high))
            for k in (range(1, len(power) - 1) if order < 3 else range(len(power))):
                coefficient = sum(bernstein[k, j] * power[j] for j in range(k + 1))
                rows.append((coefficient / scale, [(group, low / scale, high / scale,
                                                    k / (len(power) - 1))]))
        return rows

    # ---------------------------------------------------------------- layout
    def _point_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """(offset, share) of t = 0 and the collocation points, (1 + N degree,) each."""
        parts = [self.mesh.inside(i, self._tau) for i in range(self.mesh.intervals)]
        return (np.concatenate([[0.0], *(p[0] for p in parts)]),
                np.concatenate([[0.0], *(p[1] for p in parts)]))

    @property
    def mesh_indices(self) -> np.ndarray:
        """(N+1,) the indices of the mesh points among the points (t = 0 and the
        collocation points, the last of each interval being its end)."""
        return np.arange(self.mesh.intervals + 1) * self.transcription.degree

    def point_times(self, t_f_s: float) -> np.ndarray:
        """(1 + N degree,) t = 0 and the collocation points, s, for a t_f."""
        return Mesh.at(*self._point_parts(), t_f_s)

    def _fixed_profile(self) -> tuple[list, list]:
        """(L, L') at t = 0 and (L, L', L'') at t_f as the bounds fix them (None: free)."""
        s = self.problem.settings
        return ([s.initial_length_m, s.initial_rate_m_s, None],
                [s.final_length_m, s.final_rate_m_s, 0.0])

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        s, n = self.problem.settings, self.mesh.intervals
        horizon = self.problem.horizon_s / self._t_ref
        if self.problem.min_time:  # no manoeuvre is faster than at the rate limit
            fastest = abs(s.final_length_m - s.initial_length_m) / s.max_rate_m_s
            t_f = (max(fastest, MIN_TIME_FLOOR * self.problem.horizon_s) / self._t_ref, horizon)
        else:
            t_f = (horizon, horizon)
        x_low = np.full((12, self._npoints), -np.inf)
        x_high = np.full((12, self._npoints), np.inf)
        x_low[:, 0] = x_high[:, 0] = self.problem.initial_state / self._state_scale
        limits = self._spool_limits()[:3]
        p_low = np.vstack([np.full(n + 1, low) for low, _, _ in limits])
        p_high = np.vstack([np.full(n + 1, high) for _, high, _ in limits])
        p_low, p_high = p_low / self._profile_scale[:, None], p_high / self._profile_scale[:, None]
        for column, values in zip((0, -1), self._fixed_profile()):
            for row, value in enumerate(values):
                if value is not None:
                    p_low[row, column] = p_high[row, column] = value / self._profile_scale[row]
        return (self._pack_scaled(t_f[0], x_low, p_low), self._pack_scaled(t_f[1], x_high, p_high))

    @staticmethod
    def _pack_scaled(t_f, states, profile) -> np.ndarray:
        return np.concatenate([[t_f], np.ravel(states, order="F"), np.ravel(profile, order="F")])

    def pack(self, guess: Guess) -> np.ndarray:
        """The scaled NLP vector of a guess (SI units), within the variables' bounds."""
        point = self._pack_scaled(guess.t_f_s / self._t_ref,
                                  guess.states / self._state_scale[:, None],
                                  guess.profile / self._profile_scale[:, None])
        return np.clip(point, self.lbx, self.ubx)

    def unpack(self, w) -> Solution:
        """The SI solution of an NLP vector; the values the bounds fix are set exactly."""
        w = np.asarray(w, dtype=float).ravel()
        ends = np.cumsum(self._sizes)
        t_f = float(w[0]) * self._t_ref
        states = (w[ends[0]:ends[1]].reshape((12, self._npoints), order="F")
                  * self._state_scale[:, None])
        profile = w[ends[1]:ends[2]].reshape((3, -1), order="F") * self._profile_scale[:, None]
        for column, values in zip((0, -1), self._fixed_profile()):
            for row, value in enumerate(values):
                if value is not None:
                    profile[row, column] = value
        states[:, 0] = self.problem.initial_state
        return Solution(t_f, self.mesh.times(t_f), self.point_times(t_f), states, profile)

    # ---------------------------------------------------------------- evaluation
    def polynomials(self, solution: Solution, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """The NLP's own continuous solution at times in [0, t_f]: the states and their
        time derivatives from each interval's collocation polynomial and (L, L', L'')
        from its quintic. Keys ``interval`` (n,), ``states``, ``rates`` (n, 12) and
        ``profile`` (n, 3)."""
        times_s = np.asarray(times_s, dtype=float)
        deg = self.transcription.degree
        mesh = solution.mesh_s
        interval = solution.interval_of(times_s)
        h = np.diff(mesh)
        tau = (times_s - mesh[interval]) / h[interval]
        states = np.empty((times_s.size, 12))
        rates = np.empty((times_s.size, 12))
        profile = np.empty((times_s.size, 3))
        for i in np.unique(interval):
            at = interval == i
            block = solution.states[:, i * deg: i * deg + deg + 1]
            states[at] = lagrange(self.points, tau[at]) @ block.T
            rates[at] = lagrange(self.points, tau[at], derivative=True) @ block.T / h[i]
            profile[at] = profile_at(solution.profile[:, i], solution.profile[:, i + 1], h[i],
                                     tau[at]).T
        return {"interval": interval, "states": states, "rates": rates, "profile": profile}

    def history(self, solution: Solution, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`polynomials` at the times, with the tension and libration the dynamics
        give for them. Keys ``states`` (n, 12), ``profile`` (n, 3), ``tension_N`` (n,),
        ``libration`` (n, 4)."""
        times_s = np.asarray(times_s, dtype=float)
        values = self.polynomials(solution, times_s)
        _, tension, libration = self.problem.dynamics.function.map(times_s.size)(
            times_s, values["states"].T, values["profile"].T)
        return {"states": values["states"], "profile": values["profile"],
                "tension_N": np.asarray(tension).ravel(), "libration": np.asarray(libration).T}

    def guess_from(self, solution: Solution, name: str) -> Guess:
        """The point of a solution found on a coarser mesh (one this mesh divides): its
        polynomials at this mesh's points, so the profile is the same quintics."""
        values = self.polynomials(solution, self.point_times(solution.t_f_s))
        return Guess(name, solution.t_f_s, values["states"].T,
                     values["profile"][self.mesh_indices].T)

    def worst_violation(self, g: np.ndarray, t_f_s: float,
                        bounds_only: bool = False) -> tuple[str, float, float, bool]:
        """(group, violation, time s, above) of the constraint row farthest outside its
        bounds (in the scaled units, where 1 is the size of the bound), ``above`` when it
        is over its upper bound; among the bounds alone (every group but the dynamics)
        if ``bounds_only``."""
        g = np.asarray(g, dtype=float).ravel()
        violation = np.maximum(self.lbg - g, g - self.ubg)
        if bounds_only:
            violation = np.where(np.array(self.groups) == "dynamics", -np.inf, violation)
        k = int(np.argmax(violation))
        return (self.groups[k], float(violation[k]),
                float(self._row_offset[k] + self._row_share[k] * t_f_s), bool(g[k] > self.ubg[k]))

    def at_ceiling(self, g: np.ndarray) -> bool:
        """Whether a tension row is at (or above) the tension ceiling."""
        g = np.asarray(g, dtype=float).ravel()
        tension = np.array(self.groups) == "tension"
        return bool(np.isfinite(self._ceiling)
                    and (g[tension] >= self.ubg[tension] * (1 - 1e-6)).any())
