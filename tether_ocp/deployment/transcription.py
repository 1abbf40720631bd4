"""Direct collocation of the deployment problem into an NLP for IPOPT.

The transcription (a value of its own, :class:`Transcription`): N mesh intervals on
[0, t_f]; in each, the 12 states (r_cm, v_cm, d, d') are a polynomial of degree ``degree``
collocated at the Gauss-Radau points (the last one is the interval's end), and the jerk
L''' is constant, so L, L', L'' are exactly cubic, quadratic and linear there: their
values at the mesh points are the variables, and the knots of the profile, whose quintic
Hermite pieces reproduce those cubics exactly.

The mesh (:class:`Mesh`) has two parts. Right after the ejection the short tether's
rotation and tension change on the time scale t_a = L0/L'(0) (10 s for 0.5 m at 5 cm/s):
a quarter of the intervals cover [0, t_1], t_1 = min(10 t_a, half the fastest possible
deployment (L_f - L0)/max rate), in absolute time, growing geometrically (density
1/(t + t_a)); the rest divide [t_1, t_f] equally and stretch with t_f, a variable of a
min-time problem. Doubling N halves every interval.

Constraints: collocation defects; continuity of (L, L', L''); the tension >= the margin at
every collocation point and at t = 0; 0 < L <= L_f and abs(L') <= the rate limit at the
collocation points inside the intervals (the interval ends are mesh variables with these
bounds); abs(L'') <= the acceleration limit at the mesh points (it is linear in between);
abs(L''') <= the jerk limit; the boundary conditions; the final libration bounds
(:func:`tether_ocp.libration.libration_state` through the dynamics). Between the points
nothing is imposed: the re-simulation measures what that leaves (deploy_10m, 80
intervals: the tension dips to 6.4e-4 of the margin below it, L passes L_f by 1.1e-4 of
it). Every variable and constraint is scaled to O(1): lengths by L_f, rates by the rate
limit, L'' by the acceleration limit, the jerk by its limit, the states by
:attr:`DeploymentProblem.state_scale`, the tension by the margin, t_f by its guess.

A min-time objective t_f/t_ref gets a small regularisation, ``jerk_regularization`` (1e-3)
times the time average of (L'''/max jerk)^2: the jerk is singular wherever no constraint is
active, and the finer the mesh the more such directions IPOPT must settle. Measured on
deploy_10m from the first start: at 320 intervals 600 iterations without a solution
without it, 53 iterations (17 s) with it; at 80 and 160 intervals the same iterations
either way, and t_f is the same to 1e-6 of itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile

LENGTH_FLOOR = 1e-3
"""0 < L is imposed as L >= LENGTH_FLOOR * L0."""
GRADED_SPAN_EJECTIONS = 10.0
"""The graded first part of the mesh spans this many ejection time scales L0/L'(0)."""
FINAL_LIBRATION = ("alpha", "beta", "alpha_dot", "beta_dot")


@dataclass(frozen=True)
class Transcription:
    """How the problem is discretised.

    Parameters
    ----------
    intervals : mesh intervals N (the [deployment] ``intervals`` key).
    degree : degree of the state polynomials (Gauss-Radau IIA collocation points per
        interval: the last is the interval's end, where the next interval starts).
    graded_share : the share of the intervals in the graded first part of the mesh.
    jerk_regularization : weight of the mean of (L'''/max jerk)^2 added to a min-time
        objective t_f / t_ref.
    """

    intervals: int = 80
    degree: int = 3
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

    def __init__(self, problem: DeploymentProblem, transcription: Transcription):
        n, s = transcription.intervals, problem.settings
        t_a = problem.ejection_time_s
        graded = round(transcription.graded_share * n) if t_a is not None else 0
        first = np.zeros(1)
        first_part_s = 0.0  # t_1, the end of the graded part
        if graded:
            fastest = (s.final_length_m - s.initial_length_m) / s.max_rate_m_s
            first_part_s = min(GRADED_SPAN_EJECTIONS * t_a, 0.5 * fastest)
            first = t_a * np.expm1(np.log1p(first_part_s / t_a)
                                   * np.arange(graded + 1) / graded)
            first[-1] = first_part_s
        u = np.linspace(0.0, 1.0, n - graded + 1)[1:]
        self.offset = np.concatenate([first, first_part_s * (1 - u)])
        self.share = np.concatenate([np.zeros(graded + 1), u])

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


def _lagrange(points: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(len(at), len(points)): the Lagrange basis on ``points`` evaluated at ``at``."""
    basis = np.ones((at.size, points.size))
    for r, p_r in enumerate(points):
        for s, p_s in enumerate(points):
            if s != r:
                basis[:, r] *= (at - p_s) / (p_r - p_s)
    return basis


def _lagrange_derivative(points: np.ndarray) -> np.ndarray:
    """(len(points), len(points)): C[r, j] = derivative of basis r at points[j]."""
    matrix = np.zeros((points.size, points.size))
    for r in range(points.size):
        others = np.delete(points, r)
        polynomial = np.poly1d(others, r=True) / np.prod(points[r] - others)
        matrix[r] = np.polyder(polynomial)(points)
    return matrix


@dataclass
class Guess:
    """An initial point in SI units: t_f (s), the states (12, 1 + N degree) at t = 0 and
    the collocation points, (L, L', L'') (3, N+1) at the mesh points, the jerk (N,)."""

    name: str
    t_f_s: float
    states: np.ndarray
    profile: np.ndarray
    jerk: np.ndarray


@dataclass
class Solution:
    """A point of the NLP in SI units (see :meth:`CollocationNLP.unpack`).

    Attributes
    ----------
    t_f_s : the final time, s.
    mesh_s : (N+1,) the mesh times, s.
    times_s : (1 + N degree,) t = 0 and the collocation points, s.
    states : (12, 1 + N degree) the states there (relative layout, SI units).
    profile : (3, N+1) L (m), L' (m/s), L'' (m/s^2) at the mesh points.
    jerk : (N,) L''' in each interval, m/s^3.
    """

    t_f_s: float
    mesh_s: np.ndarray
    times_s: np.ndarray
    states: np.ndarray
    profile: np.ndarray
    jerk: np.ndarray

    def knots(self) -> KnotProfile:
        """The profile as knots at the mesh points (their quintic pieces are the cubics)."""
        return KnotProfile(self.mesh_s, *self.profile)


class CollocationNLP:
    """The NLP of a deployment problem in a transcription, ready for ``nlpsol``.

    Parameters
    ----------
    problem, transcription : the statement and its discretisation.
    t_f_scale_s : the scale of t_f, s (its first guess).

    Attributes
    ----------
    nlp : ``{"x", "f", "g"}`` (MX) for :func:`casadi.nlpsol`.
    lbx, ubx, lbg, ubg : bounds (numpy).
    mesh : the :class:`Mesh`.
    groups : per constraint row, the name of its group (for the infeasibility report).
    """

    def __init__(self, problem: DeploymentProblem, transcription: Transcription,
                 t_f_scale_s: float):
        self.problem, self.transcription = problem, transcription
        s, n, deg = problem.settings, transcription.intervals, transcription.degree
        self._t_ref = t_f_scale_s
        self.mesh = Mesh(problem, transcription)
        self._tau = np.array(ca.collocation_points(deg, "radau"))
        self._points = np.concatenate([[0.0], self._tau])
        self._state_scale = problem.state_scale
        self._profile_scale = np.array([s.final_length_m, s.max_rate_m_s, s.max_accel_m_s2])
        self._npoints = 1 + n * deg
        point_offset, point_share = self._point_parts()

        t_f_scaled = ca.MX.sym("t_f")
        states = ca.MX.sym("X", 12, self._npoints)
        profile = ca.MX.sym("P", 3, n + 1)
        jerk = ca.MX.sym("U", 1, n)
        self._sizes = (1, 12 * self._npoints, 3 * (n + 1), n)
        t_f = t_f_scaled * self._t_ref
        steps = ca.diff(self.mesh.times(t_f))
        x_si = states * ca.repmat(ca.DM(self._state_scale), 1, self._npoints)
        p_si = profile * ca.repmat(ca.DM(self._profile_scale), 1, n + 1)
        u_si = jerk * s.max_jerk_m_s3

        rows, lower, upper, self.groups, offsets, shares = [], [], [], [], [], []

        def constrain(expr, low, high, group, where):
            expr = ca.vec(expr)
            size = expr.numel()
            rows.append(expr)
            lower.append(np.broadcast_to(low, (size,)).astype(float))
            upper.append(np.broadcast_to(high, (size,)).astype(float))
            self.groups.extend([group] * size)
            offsets.append(np.broadcast_to(where[0], (size,)))
            shares.append(np.broadcast_to(where[1], (size,)))

        q_points = []  # (L, L', L'') at the collocation points
        for i in range(n):
            q_points.append(_cubic(p_si[:, i], u_si[i], steps[i] * ca.DM(self._tau).T))
            end = _cubic(p_si[:, i], u_si[i], steps[i])
            constrain((end - p_si[:, i + 1]) / ca.DM(self._profile_scale), 0.0, 0.0,
                      "profile continuity", self.mesh.inside(i, 1.0))
        q_all = ca.horzcat(*q_points)
        times = Mesh.at(point_offset[1:], point_share[1:], t_f).T
        xdot, tension, libration = problem.dynamics.function.map(n * deg)(
            times, x_si[:, 1:], q_all)
        collocation = ca.DM(_lagrange_derivative(self._points)[:, 1:])
        scale = ca.repmat(ca.DM(self._state_scale), 1, deg)
        for i in range(n):
            block = states[:, i * deg: i * deg + deg + 1]
            rates = xdot[:, i * deg: (i + 1) * deg] / scale
            where = self.mesh.inside(i, self._tau)
            constrain(ca.mtimes(block, collocation) - steps[i] * rates, 0.0, 0.0, "dynamics",
                      (np.repeat(where[0], 12), np.repeat(where[1], 12)))
        tension_0 = problem.dynamics.function(0.0, ca.DM(problem.initial_state), p_si[:, 0])[1]
        constrain(ca.horzcat(tension_0, tension) / s.tension_margin_N, 1.0, np.inf, "tension",
                  (point_offset, point_share))
        # the interval ends are mesh variables with these bounds: not imposed twice
        interior = [i * deg + j for i in range(n) for j in range(deg - 1)]
        profile_at = q_all[0:2, interior]
        where = (point_offset[1:][interior], point_share[1:][interior])
        constrain(profile_at[0, :] / s.final_length_m,
                  LENGTH_FLOOR * s.initial_length_m / s.final_length_m, 1.0, "length", where)
        constrain(profile_at[1, :] / s.max_rate_m_s, -1.0, 1.0, "rate", where)
        for k, name in enumerate(FINAL_LIBRATION):
            constrain(libration[k, -1] / problem.final_libration_bounds[k], -1.0, 1.0,
                      f"final {name}", (0.0, 1.0))

        widths = steps.T / t_f  # each interval's share of the horizon
        if problem.min_time:
            objective = t_f_scaled + transcription.jerk_regularization * ca.sum2(jerk**2 * widths)
        else:  # the mean of (L''/max accel)^2, exact for L'' linear in each interval
            a, b = profile[2, :-1], profile[2, 1:]
            objective = ca.sum2((a**2 + a * b + b**2) * widths) / 3
        self.nlp = {"x": ca.veccat(t_f_scaled, states, profile, jerk), "f": objective,
                    "g": ca.vertcat(*rows)}
        self.lbg, self.ubg = np.concatenate(lower), np.concatenate(upper)
        self._row_offset, self._row_share = np.concatenate(offsets), np.concatenate(shares)
        self.lbx, self.ubx = self._bounds()

    # ---------------------------------------------------------------- layout
    def _point_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """(offset, share) of t = 0 and the collocation points, (1 + N degree,) each."""
        parts = [self.mesh.inside(i, self._tau) for i in range(self.transcription.intervals)]
        return (np.concatenate([[0.0], *(p[0] for p in parts)]),
                np.concatenate([[0.0], *(p[1] for p in parts)]))

    @property
    def mesh_indices(self) -> np.ndarray:
        """(N+1,) the indices of the mesh points among the points (t = 0 and the
        collocation points, the last of each interval being its end)."""
        return np.arange(self.transcription.intervals + 1) * self.transcription.degree

    def point_times(self, t_f_s: float) -> np.ndarray:
        """(1 + N degree,) t = 0 and the collocation points, s, for a t_f."""
        return Mesh.at(*self._point_parts(), t_f_s)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        s, n = self.problem.settings, self.transcription.intervals
        horizon = self.problem.horizon_s / self._t_ref
        if self.problem.min_time:  # no deployment is faster than at the rate limit
            t_f = ((s.final_length_m - s.initial_length_m) / s.max_rate_m_s / self._t_ref,
                   horizon)
        else:
            t_f = (horizon, horizon)
        x_low = np.full((12, self._npoints), -np.inf)
        x_high = np.full((12, self._npoints), np.inf)
        x_low[:, 0] = x_high[:, 0] = self.problem.initial_state / self._state_scale
        p_low = np.vstack([np.full(n + 1, LENGTH_FLOOR * s.initial_length_m / s.final_length_m),
                           -np.ones(n + 1), -np.ones(n + 1)])
        p_high = np.ones((3, n + 1))
        start = [s.initial_length_m / s.final_length_m, s.ejection_speed_m_s / s.max_rate_m_s]
        p_low[0:2, 0] = p_high[0:2, 0] = start
        p_low[:, -1] = p_high[:, -1] = [1.0, 0.0, 0.0]
        return (self._pack_scaled(t_f[0], x_low, p_low, -np.ones(n)),
                self._pack_scaled(t_f[1], x_high, p_high, np.ones(n)))

    @staticmethod
    def _pack_scaled(t_f, states, profile, jerk) -> np.ndarray:
        return np.concatenate([[t_f], np.ravel(states, order="F"), np.ravel(profile, order="F"),
                               np.ravel(jerk)])

    def pack(self, guess: Guess) -> np.ndarray:
        """The scaled NLP vector of a guess (SI units)."""
        return self._pack_scaled(guess.t_f_s / self._t_ref,
                                 guess.states / self._state_scale[:, None],
                                 guess.profile / self._profile_scale[:, None],
                                 guess.jerk / self.problem.settings.max_jerk_m_s3)

    def unpack(self, w) -> Solution:
        """The SI solution of an NLP vector; the values the bounds fix are set exactly."""
        w = np.asarray(w, dtype=float).ravel()
        ends = np.cumsum(self._sizes)
        s = self.problem.settings
        t_f = float(w[0]) * self._t_ref
        states = (w[ends[0]:ends[1]].reshape((12, self._npoints), order="F")
                  * self._state_scale[:, None])
        profile = w[ends[1]:ends[2]].reshape((3, -1), order="F") * self._profile_scale[:, None]
        profile[0:2, 0] = s.initial_length_m, s.ejection_speed_m_s
        profile[:, -1] = s.final_length_m, 0.0, 0.0
        states[:, 0] = self.problem.initial_state
        jerk = w[ends[2]:ends[3]] * s.max_jerk_m_s3
        return Solution(t_f, self.mesh.times(t_f), self.point_times(t_f), states, profile, jerk)

    # ---------------------------------------------------------------- evaluation
    def history(self, solution: Solution, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """The NLP's own continuous solution at times in [0, t_f]: the states from each
        interval's collocation polynomial, (L, L', L'') from its cubic, and the tension
        and libration the dynamics give for them. Keys ``states`` (n, 12), ``profile``
        (n, 3), ``tension_N`` (n,), ``libration`` (n, 4)."""
        times_s = np.asarray(times_s, dtype=float)
        deg = self.transcription.degree
        mesh = solution.mesh_s
        interval = np.clip(np.searchsorted(mesh, times_s, side="right") - 1, 0, mesh.size - 2)
        tau = (times_s - mesh[interval]) / np.diff(mesh)[interval]
        states = np.empty((times_s.size, 12))
        profile = np.empty((times_s.size, 3))
        for i in np.unique(interval):
            at = interval == i
            block = solution.states[:, i * deg: i * deg + deg + 1]
            states[at] = _lagrange(self._points, tau[at]) @ block.T
            profile[at] = np.asarray(_cubic(solution.profile[:, i], solution.jerk[i],
                                            tau[at] * (mesh[i + 1] - mesh[i]))).T
        _, tension, libration = self.problem.dynamics.function.map(times_s.size)(
            times_s, states.T, profile.T)
        return {"states": states, "profile": profile,
                "tension_N": np.asarray(tension).ravel(), "libration": np.asarray(libration).T}

    def worst_violation(self, g: np.ndarray, t_f_s: float) -> tuple[str, float, float]:
        """(group, violation, time s) of the constraint row farthest outside its bounds
        (in the scaled units, where 1 is the size of the bound)."""
        g = np.asarray(g, dtype=float).ravel()
        violation = np.maximum(self.lbg - g, g - self.ubg)
        k = int(np.argmax(violation))
        return (self.groups[k], float(violation[k]),
                float(self._row_offset[k] + self._row_share[k] * t_f_s))


def _cubic(start, jerk, s):
    """(L, L', L'') at the offsets s (s, a row) from a mesh point with the values ``start``
    (3,) and a constant jerk: a (3, len(s)) matrix (casadi symbols or numbers)."""
    if not isinstance(s, (ca.MX, ca.SX, ca.DM)):
        s = ca.DM(np.atleast_1d(s)).T
    length = start[0] + start[1] * s + 0.5 * start[2] * s**2 + jerk * s**3 / 6
    rate = start[1] + start[2] * s + 0.5 * jerk * s**2
    accel = start[2] + jerk * s
    return ca.vertcat(length, rate, accel)
