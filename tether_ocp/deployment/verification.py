"""Re-simulation of a deployment profile with the full model, and what it realised.

Every designed profile is propagated again as its knots, through the normal path: the
profile written as a CSV file, the scenario's ``[tether] profile`` set to it, and
:func:`tether_ocp.simulate` with IDAS and the scenario's forces on a fine grid (Dymos'
``simulate()``). The realised minimum tension is the minimum of the continuous tension
(:func:`tether_ocp.tension.minimum_tension`, via ``Trajectory.tension_minimum``); the
libration and its rates come from :func:`tether_ocp.libration.libration_state`.
The tension must stay at or above the margin exactly; any other bound counts as violated
when the re-simulation misses it by more than :data:`VERIFY_TOLERANCE` of the bound.
"""

from __future__ import annotations

import copy
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.scenario import scenario_from_dict
from tether_ocp.simulation import simulate
from tether_ocp.tables import write_csv
from tether_ocp.trajectory import Trajectory

VERIFY_TOLERANCE = 1e-9
"""Relative amount by which a re-simulated final libration value or a spool extreme may
miss its bound (IPOPT's own accuracy); the tension may not miss the margin at all."""

DONE_TOLERANCE = 1e-3
"""A baseline has done its manoeuvre once L and L' are this close to their final values
(relative to L_f and to the rate limit)."""

OUTPUTS_PER_INTERVAL = 8
"""Re-simulation outputs per mesh interval of the optimum (at least; and at least one per
[propagation] output_step_s)."""

TRAJECTORY_COLUMNS = ("t_s", "length_m", "length_rate_m_s", "length_accel_m_s2", "tension_N",
                      "alpha_deg", "beta_deg")
"""The columns of ``tether-ocp deploy --out``, in order."""


@dataclass
class ProfileRun:
    """A profile propagated with the full model over [0, horizon].

    Attributes
    ----------
    profile : the knots propagated.
    trajectory : the re-simulation (IDAS, the scenario's forces).
    libration : (n, 4) alpha, beta (rad), alpha_dot, beta_dot (rad/s, relative to the
        local frame) at the trajectory's outputs.
    """

    profile: KnotProfile
    trajectory: Trajectory
    libration: np.ndarray

    @property
    def tension_min_N(self) -> float:
        """The minimum of the continuous tension over the run, N."""
        return self.trajectory.tension_minimum.tension_N

    def within_final_bounds(self, problem: DeploymentProblem) -> np.ndarray:
        """(n,) whether the final conditions hold at each output: abs(alpha), abs(beta),
        abs(alpha'), abs(beta') within their bounds, and the manoeuvre done (L within 1e-3
        of L_f, L' within 1e-3 of the rate limit of the final rate)."""
        s = problem.settings
        _, rate, _ = self.profile.evaluate(self.trajectory.t_s)
        done = ((np.abs(self.trajectory.length_m - s.final_length_m)
                 <= DONE_TOLERANCE * s.final_length_m)
                & (np.abs(rate - s.final_rate_m_s) <= DONE_TOLERANCE * s.max_rate_m_s))
        return done & np.all(np.abs(self.libration) <= problem.final_libration_bounds, axis=1)

    def columns(self) -> dict[str, np.ndarray]:
        """The deployment table (:data:`TRAJECTORY_COLUMNS`) on the outputs."""
        t = self.trajectory.t_s
        _, rate, accel = self.profile.evaluate(t)
        table = {"t_s": t, "length_m": self.trajectory.length_m, "length_rate_m_s": rate,
                 "length_accel_m_s2": accel, "tension_N": self.trajectory.tension_N,
                 "alpha_deg": self.trajectory.alpha_deg, "beta_deg": self.trajectory.beta_deg}
        return {name: table[name] for name in TRAJECTORY_COLUMNS}

    def to_csv(self, path) -> None:
        """Write :meth:`columns` as CSV with a header row (17 digits)."""
        write_csv(path, self.columns())


def propagate_profile(problem: DeploymentProblem, profile: KnotProfile, horizon_s: float,
                      output_step_s: float, progress=None) -> ProfileRun:
    """Propagate the knots with the full model through :func:`tether_ocp.simulate` (IDAS,
    no state correction, carried on past a slack tether so a violation is measured, not
    hidden) on the uniform grid k * output_step_s up to horizon_s."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "profile.csv"
        profile.to_csv(path)
        # the scenario's tables, its tether replaced by the file (a profile need not end
        # at the [deployment] final length: a baseline's does not)
        raw = copy.deepcopy(problem.scenario.raw)
        raw["tether"] = {"profile": str(path)}
        for table in ("deployment", "uncertainty", "control"):  # a plain run of the knots
            raw.pop(table, None)
        propagation = {key: value for key, value in raw["propagation"].items()
                       if key not in ("duration_orbits", "correction_interval_s")}
        raw["propagation"] = {**propagation, "duration_s": horizon_s,
                              "output_step_s": output_step_s, "integrator": "idas",
                              "state_correction": "off", "on_slack": "continue"}
        trajectory = simulate(scenario_from_dict(raw, problem.scenario.source),
                              progress=progress)
    return ProfileRun(profile, trajectory, libration_history(problem, trajectory))


def libration_history(problem: DeploymentProblem, trajectory: Trajectory) -> np.ndarray:
    """(n, 4) alpha, beta, alpha', beta' (rad, rad/s) of a trajectory's outputs, from
    :func:`tether_ocp.libration.libration_state` through the problem's dynamics (d from
    the satellites' positions, to ~1e-9 m: the angles to ~1e-10 rad, the trajectory's own
    ``alpha_deg``, ``beta_deg`` are exact)."""
    s = problem.scenario.satellites
    m = s.m1_kg + s.m2_kg
    r_cm = (s.m1_kg * trajectory.r1_m + s.m2_kg * trajectory.r2_m) / m
    v_cm = (s.m1_kg * trajectory.v1_m_s + s.m2_kg * trajectory.v2_m_s) / m
    states = np.hstack([r_cm, v_cm, trajectory.r2_m - trajectory.r1_m,
                        trajectory.v2_m_s - trajectory.v1_m_s])
    n = trajectory.t_s.size
    q = np.column_stack([trajectory.length_m, np.zeros(n), np.zeros(n)])
    _, _, libration = problem.dynamics.function.map(n)(trajectory.t_s, states.T, q.T)
    return np.asarray(libration).T


@dataclass(frozen=True)
class Miss:
    """A bound the re-simulation misses: the bound's name (``"tension"``, ``"ceiling"``,
    ``"final alpha"``, ..., or a spool key), by how much relative to the bound, and the
    phrase for the user."""

    bound: str
    excess_rel: float
    phrase: str


@dataclass
class Verification:
    """What the re-simulation of an optimum realised, against the problem's bounds.

    Attributes
    ----------
    run : the re-simulation over [0, t_f].
    final_libration : alpha, beta (rad), alpha_dot, beta_dot (rad/s) at t_f.
    tension_difference_rel : the largest abs(optimiser - re-simulated tension) over the
        outputs, divided by the peak re-simulated tension.
    optimiser : the optimiser's history at the re-simulation's outputs (``tension_N``, ...).
    spool : the profile's exact extremes: ``length_min_m``, ``length_max_m`` and the
        largest magnitudes ``rate_max_m_s``, ``accel_max_m_s2``, ``jerk_max_m_s3``.
    misses : every bound the re-simulation misses (empty: verified).
    """

    run: ProfileRun
    final_libration: np.ndarray
    tension_difference_rel: float
    optimiser: dict[str, np.ndarray]
    spool: dict[str, float]
    misses: list[Miss] = field(default_factory=list)

    @property
    def verified(self) -> bool:
        return not self.misses

    @property
    def violations(self) -> list[str]:
        """One phrase per missed bound."""
        return [miss.phrase for miss in self.misses]

    @property
    def worst_excess_rel(self) -> float:
        """The largest relative miss of a bound (0 if every bound holds)."""
        return max((miss.excess_rel for miss in self.misses), default=0.0)


def verify(problem: DeploymentProblem, profile: KnotProfile, intervals: int,
           optimiser_history, progress=None) -> Verification:
    """Re-simulate an optimal profile over [0, t_f] and check every bound: the continuous
    tension against the margin exactly and against the ceiling, the final libration, and
    the profile's exact extremes against the spool limits, those within VERIFY_TOLERANCE.

    Parameters
    ----------
    problem : the problem the profile was designed for.
    profile : its knots; t_f is the last knot's time.
    intervals : the optimum's mesh intervals (sets the output density).
    optimiser_history : callable, times (s) -> the optimiser's history there, a dict with
        at least ``tension_N`` (N).
    progress : optional callback for one-line messages.
    """
    s, t_f = problem.settings, profile.end_s
    outputs = max(OUTPUTS_PER_INTERVAL * intervals,
                  math.ceil(t_f / problem.scenario.propagation.output_step_s))
    run = propagate_profile(problem, profile, t_f, t_f / outputs, progress)
    trajectory = run.trajectory
    final = np.concatenate([np.radians([trajectory.alpha_deg[-1], trajectory.beta_deg[-1]]),
                            run.libration[-1, 2:]])
    optimiser = optimiser_history(trajectory.t_s)
    difference = np.max(np.abs(optimiser["tension_N"] - trajectory.tension_N))
    spool = dict(zip(("length_min_m", "length_max_m"), profile.derivative_range(0)))
    for order, key in ((1, "rate_max_m_s"), (2, "accel_max_m_s2"), (3, "jerk_max_m_s3")):
        spool[key] = max(abs(value) for value in profile.derivative_range(order))
    verification = Verification(run, final, float(difference / trajectory.tension_N.max()),
                                optimiser, spool)
    misses = verification.misses
    minimum, peak = trajectory.tension_minimum, trajectory.tension_peak
    if minimum.tension_N < s.tension_margin_N:
        misses.append(Miss("tension", 1 - minimum.tension_N / s.tension_margin_N,
                           f"the tension falls to {minimum.tension_N:.7g} N at t = "
                           f"{minimum.t_s:.2f} s, below the margin {s.tension_margin_N:g} N"))
    if s.max_tension_N is not None and peak.tension_N > s.max_tension_N:
        misses.append(Miss("ceiling", peak.tension_N / s.max_tension_N - 1,
                           f"the tension rises to {peak.tension_N:.7g} N at t = "
                           f"{peak.t_s:.2f} s, above the ceiling {s.max_tension_N:g} N"))
    slack = 1 + VERIFY_TOLERANCE
    names = ("alpha", "beta", "alpha_dot", "beta_dot")
    for name, value, bound in zip(names, final, problem.final_libration_bounds):
        if abs(value) > bound * slack:
            shown = (f"{math.degrees(value):.7g} deg (bound {math.degrees(bound):g})"
                     if name in ("alpha", "beta") else f"{value:.7g} rad/s (bound {bound:g})")
            misses.append(Miss(f"final {name}", abs(value) / bound - 1,
                               f"final {name} is {shown}"))
    if spool["length_min_m"] < s.min_length_m / slack:
        misses.append(Miss("length_min_m", 1 - spool["length_min_m"] / s.min_length_m,
                           f"the profile's length_min_m is {spool['length_min_m']:.7g} (limit "
                           f"{s.min_length_m:g})"))
    for key, bound in (("length_max_m", s.max_length_m), ("rate_max_m_s", s.max_rate_m_s),
                       ("accel_max_m_s2", s.max_accel_m_s2), ("jerk_max_m_s3", s.max_jerk_m_s3)):
        if spool[key] > bound * slack:
            misses.append(Miss(key, spool[key] / bound - 1, f"the profile's {key} is "
                               f"{spool[key]:.7g} (limit {bound:g})"))
    return verification
