"""The optimal deployment: IPOPT on the collocation NLP from the built-in starts, then the
re-simulation of the optimum, as one result object.

``optimize_deployment(scenario)`` keeps the three values apart (DESIGN.md): the problem
statement (:class:`~tether_ocp.deployment.problem.DeploymentProblem`, from the scenario),
the transcription (:class:`~tether_ocp.deployment.transcription.Transcription`) and the
solver options (:class:`SolverOptions`, passed through to IPOPT). A start that IPOPT does
not solve is followed by the next built-in one (:mod:`tether_ocp.deployment.guess`); when
none succeeds, the result says IPOPT's status and, in one sentence, which constraint was
farthest from being met at its last iterate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from tether_ocp.deployment import refinement
from tether_ocp.deployment.guess import built_in_starts, initial_guess
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.deployment.transcription import CollocationNLP, Solution, Transcription
from tether_ocp.deployment.verification import Verification, verify
from tether_ocp.scenario import Scenario

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses taken as a solution."""


WARM_START = {"mu_init": 1e-6, "warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
              "warm_start_mult_bound_push": 1e-9}
"""IPOPT options for a solve from the last optimum, laid on a finer mesh: a small barrier
parameter, so the iterates stay near that point instead of moving to the central path."""

MUMPS_OPTIONS = {"mumps_scaling": 0}
"""IPOPT's linear solver without its own scaling of the KKT matrix: the NLP is scaled to
O(1) already (:mod:`tether_ocp.deployment.transcription`), and MUMPS's automatic scaling
(77) cost deploy_10m 8.7 s in 73 iterations, against 1.1 s in 45 without it (the same t_f
to 1e-11), most of it in factorizations repeated while IPOPT corrected the inertia."""


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT through CasADi's ``nlpsol``.

    Parameters
    ----------
    max_iter, tol : IPOPT's iteration limit and convergence tolerance (of the scaled NLP).
    print_level : IPOPT's output level (0: silent).
    expand : evaluate the NLP as one SX graph (faster for small force models).
    assembled_derivatives : give IPOPT the derivatives assembled from one interval's
        (:mod:`tether_ocp.deployment.assembly`); False: CasADi derives them from the whole
        NLP graph (the benchmark's baseline).
    ipopt : further IPOPT options by name, passed through unchanged (IPOPT refuses
        names it does not know); the names above may not be repeated here.
    """

    max_iter: int = 1500
    tol: float = 1e-8
    print_level: int = 0
    expand: bool = True
    assembled_derivatives: bool = True
    ipopt: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.max_iter < 1:
            raise ValueError(f"max_iter = {self.max_iter}: must be >= 1")
        if not 0 < self.tol < 1:
            raise ValueError(f"tol = {self.tol}: must be in (0, 1)")
        repeated = {"max_iter", "tol", "print_level"} & set(self.ipopt)
        if repeated:
            raise ValueError(f"ipopt options {sorted(repeated)}: set them as SolverOptions "
                             "fields instead")

    def nlpsol_options(self) -> dict:
        return {"expand": self.expand, "print_time": False,
                "ipopt": {"max_iter": self.max_iter, "tol": self.tol,
                          "print_level": self.print_level, "sb": "yes",
                          **MUMPS_OPTIONS, **self.ipopt}}


@dataclass(frozen=True)
class Attempt:
    """One IPOPT run: its start, status, iterations and wall time (s)."""

    guess: str
    ipopt_status: str
    iterations: int
    solve_s: float

    @property
    def success(self) -> bool:
        return self.ipopt_status in SUCCESS


_SPOOL = "length", "rate", "acceleration", "jerk"
"""Constraint groups that only the profile enters: their violation means the spool limits
cannot take the tether from its start to its end state in the time."""


@dataclass
class DeploymentResult:
    """The outcome of :func:`optimize_deployment`, inspectable whatever happened.

    Attributes
    ----------
    status : ``"verified"`` (IPOPT solved it and the re-simulation meets every bound),
        ``"violated"`` (solved, but the re-simulation misses a bound), ``"solved"``
        (not re-simulated: ``verify_optimum=False``), ``"infeasible"`` or ``"failed"``
        (no start solved; see ``message``).
    message : one line for the user.
    problem, transcription, solver : the three values the result came from.
    attempts : the IPOPT runs, in order.
    solution : the optimum (or the last iterate if none was found), SI units.
    profile : the optimal knots (None without a solution).
    verification : the re-simulation (None without a solution or when not asked for).
    optimiser_history : the NLP's own solution on the re-simulation's outputs: ``t_s``,
        ``tension_N``, ``libration`` (n, 4), ``profile`` (n, 3).
    stats : IPOPT's statistics of the last run.
    """

    status: str
    message: str
    problem: DeploymentProblem
    transcription: Transcription
    solver: SolverOptions
    attempts: list[Attempt]
    solution: Solution | None
    profile: KnotProfile | None
    verification: Verification | None
    optimiser_history: dict[str, np.ndarray] | None
    stats: dict
    refinements: list = field(default_factory=list)

    @property
    def solved(self) -> bool:
        return self.status in ("verified", "violated", "solved", "max_intervals", "unsettled")

    @property
    def ipopt_status(self) -> str:
        return self.attempts[-1].ipopt_status

    def summary(self) -> dict[str, Any]:
        """Key figures as a JSON-ready dict (None where a figure does not apply)."""
        last = self.attempts[-1]
        figures: dict[str, Any] = {
            "scenario": self.problem.scenario.name, "status": self.status,
            "message": self.message, "objective": self.problem.settings.objective,
            "ipopt_status": last.ipopt_status, "iterations": last.iterations,
            "solve_s": last.solve_s, "solve_total_s": sum(a.solve_s for a in self.attempts),
            "starts": [{"guess": a.guess, "ipopt_status": a.ipopt_status,
                        "iterations": a.iterations, "solve_s": a.solve_s}
                       for a in self.attempts],
            "initial_intervals": self.transcription.intervals,
            "intervals": (self.solution.mesh_s.size - 1 if self.solution is not None
                          else self.transcription.intervals),
            "degree": self.transcription.degree,
            "refinements": [r.summary() for r in self.refinements],
        }
        keys = ("t_f_s", "tension_min_N", "final_alpha_deg", "final_beta_deg",
                "final_alpha_dot_rad_s", "final_beta_dot_rad_s")
        figures.update(dict.fromkeys(keys))
        if self.solved:
            history = self.optimiser_history
            final = history["libration"][-1]
            figures.update(t_f_s=self.solution.t_f_s,
                           tension_min_N=float(history["tension_N"].min()),
                           **_final_figures("", final))
        verified_keys = ("verified_tension_min_N", "verified_tension_min_t_s",
                         "verified_final_alpha_deg", "verified_final_beta_deg",
                         "verified_final_alpha_dot_rad_s", "verified_final_beta_dot_rad_s",
                         "tension_difference_rel", "violations")
        figures.update(dict.fromkeys(verified_keys))
        figures["verified"] = False
        if self.verification is not None:
            v = self.verification
            minimum = v.run.trajectory.tension_minimum
            figures.update(verified_tension_min_N=minimum.tension_N,
                           verified_tension_min_t_s=minimum.t_s,
                           **_final_figures("verified_", v.final_libration),
                           tension_difference_rel=v.tension_difference_rel,
                           violations=list(v.violations), verified=v.verified, **v.spool)
        return figures

    def to_csv(self, path) -> None:
        """The re-simulated deployment table (``t_s, length_m, length_rate_m_s,
        length_accel_m_s2, tension_N, alpha_deg, beta_deg``)."""
        if self.verification is None:
            raise ValueError("no re-simulation to write: " + self.message)
        self.verification.run.to_csv(path)


def _final_figures(prefix: str, libration) -> dict[str, float]:
    alpha, beta, alpha_dot, beta_dot = (float(v) for v in libration)
    return {f"{prefix}final_alpha_deg": math.degrees(alpha),
            f"{prefix}final_beta_deg": math.degrees(beta),
            f"{prefix}final_alpha_dot_rad_s": alpha_dot,
            f"{prefix}final_beta_dot_rad_s": beta_dot}


def optimize_deployment(scenario: Scenario, transcription: Transcription | None = None,
                        solver: SolverOptions | None = None, *, verify_optimum: bool = True,
                        progress: Callable[[str], None] | None = None) -> DeploymentResult:
    """Design the scenario's deployment ([deployment]) with IPOPT and re-simulate it.

    Parameters
    ----------
    scenario : a scenario with a [deployment] table.
    transcription : the discretisation; default: ``intervals`` from the scenario.
    solver : IPOPT options; default :class:`SolverOptions`.
    verify_optimum : re-simulate the optimum (always, unless a study only wants t_f).
    progress : optional callback for one-line progress messages.

    Returns
    -------
    DeploymentResult

    Raises
    ------
    tether_ocp.ScenarioError : the scenario has no [deployment] table.
    """
    say = progress or (lambda message: None)
    problem = DeploymentProblem.from_scenario(scenario)
    transcription = transcription or Transcription(intervals=problem.settings.intervals)
    solver = solver or SolverOptions()
    conflict = statement_conflict(problem)
    if conflict is not None:
        attempts = [Attempt("none: the statement is infeasible", "Not_Run", 0, 0.0)]
        return DeploymentResult("infeasible", f"IPOPT not run: {conflict}", problem,
                                transcription, solver, attempts, None, None, None, None, {})
    attempts: list[Attempt] = []
    for k, start in enumerate(built_in_starts(problem)):
        nlp = CollocationNLP(problem, transcription, start.t_f_s)
        say(f"{scenario.name}: IPOPT from start {k + 1}, {start.name} ({nlp.lbx.size} "
            f"variables, {nlp.lbg.size} constraints)")
        answer, stats = _solve(nlp, nlp.pack(initial_guess(problem, nlp, start)), solver,
                               start.name, attempts, say)
        if attempts[-1].success:
            break
    solution = nlp.unpack(answer["x"])
    if not attempts[-1].success:
        return _unsolved(problem, transcription, solver, attempts, nlp, answer, solution, stats)
    if not verify_optimum:
        history = {"t_s": solution.times_s,
                   **{k: v for k, v in nlp.history(solution, solution.times_s).items()
                      if k != "states"}}
        return DeploymentResult("solved", f"t_f = {solution.t_f_s:.1f} s (not re-simulated)",
                                problem, transcription, solver, attempts, solution,
                                solution.knots(), None, history, stats)
    return _refine(problem, transcription, solver, attempts, nlp, answer, stats, say)


def _solve(nlp: CollocationNLP, point: np.ndarray, solver: SolverOptions, name: str,
           attempts: list[Attempt], say, warm: bool = False) -> tuple[dict, dict]:
    """One IPOPT run from a point, recorded in ``attempts``."""
    options = replace(solver, ipopt={**WARM_START, **solver.ipopt}) if warm else solver
    ipopt = _ipopt(nlp, options)
    began = time.perf_counter()
    answer = ipopt(x0=point, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = ipopt.stats()
    attempts.append(Attempt(name, stats["return_status"], int(stats["iter_count"]),
                            time.perf_counter() - began))
    say(f"  {attempts[-1].ipopt_status} after {attempts[-1].iterations} iterations in "
        f"{attempts[-1].solve_s:.1f} s")
    return answer, stats


def _refine(problem, transcription, solver, attempts, nlp, answer, stats,
            say) -> DeploymentResult:
    """The refinement loop of :mod:`tether_ocp.deployment.refinement`, from a first optimum."""
    s = problem.settings
    solution = nlp.unpack(answer["x"])
    refinements: list[refinement.Refinement] = []
    tolerance = refinement.RESIDUAL_TOLERANCE
    status = None
    while True:
        say(f"re-simulating the optimum on {nlp.mesh.intervals} intervals with IDAS over "
            f"{solution.t_f_s:.1f} s")
        verification = verify(problem, solution.knots(), nlp.mesh.intervals,
                              lambda t, nlp=nlp, solution=solution: nlp.history(solution, t),
                              say)
        residual = refinement.residuals(nlp, solution)
        lowest = refinement.lowest_tension(solution, verification)
        last = attempts[-1]
        refinements.append(refinement.Refinement(
            nlp.mesh.intervals, solution.t_f_s, verification.worst_excess_rel,
            last.ipopt_status, last.iterations, last.solve_s, float(residual.max()),
            nlp.tightening, float(answer["f"])))
        say(f"  t_f = {solution.t_f_s:.3f} s, worst miss {verification.worst_excess_rel:.2e} "
            f"of its bound, largest residual {residual.max():.2e}")
        if not last.success:
            status = "failed"
            break
        count = refinement.pieces(nlp, solution, residual, lowest, verification, tolerance)
        tightening = (nlp.tightening if verification.verified
                      else refinement.tightened(nlp, lowest, verification))
        if not (count > 1).any() and verification.verified:
            if refinement.settled(refinements, problem.min_time):
                break
            while not (count > 1).any() and tolerance > refinement.RESIDUAL_FLOOR:
                tolerance /= 10  # every interval within the tolerance, but t_f still moving
                count = refinement.pieces(nlp, solution, residual, lowest, verification,
                                          tolerance)
            if not (count > 1).any():
                status = "unsettled"
                break
        mesh = nlp.mesh.split(count)
        tightening = refinement.split_tightening(tightening, count)
        split = np.flatnonzero(count > 1)
        if split.size:
            say(f"  splitting {split.size} intervals, at t = "
                + ", ".join(f"{solution.mesh_s[i]:.0f}" for i in split) + " s")
        if mesh.intervals > s.max_intervals:
            status = "max_intervals"
            break
        if len(refinements) >= refinement.MAX_SOLVES:
            status = "unsettled"
            break
        nlp = CollocationNLP(problem, transcription, solution.t_f_s, mesh, tightening)
        say(f"{problem.scenario.name}: IPOPT on {mesh.intervals} intervals from the last "
            f"optimum ({nlp.lbx.size} variables, {nlp.lbg.size} constraints)")
        point = nlp.pack(nlp.guess_from(solution, "the last optimum"))
        answer, stats = _solve(nlp, point, solver, "the last optimum", attempts, say, warm=True)
        if not attempts[-1].success:  # the warm start's small barrier can stall IPOPT
            answer, stats = _solve(nlp, point, solver, "the last optimum, cold", attempts, say)
        solution = nlp.unpack(answer["x"])
    times, optimiser = verification.run.trajectory.t_s, verification.optimiser
    history = {"t_s": times, **{k: v for k, v in optimiser.items() if k != "states"}}
    verdict, message = _verdict(problem, solution, verification, status, refinements)
    return DeploymentResult(verdict, message, problem, transcription, solver, attempts,
                            solution, solution.knots(), verification, history, stats,
                            refinements)


def _ipopt(nlp: CollocationNLP, solver: SolverOptions) -> ca.Function:
    """The nlpsol Function; an option IPOPT does not know is a ValueError naming it."""
    options = solver.nlpsol_options()
    if solver.assembled_derivatives:
        options.update(nlp.derivatives)
    try:
        return ca.nlpsol("deployment", "ipopt", nlp.nlp, options)
    except RuntimeError as err:
        raise ValueError(f"SolverOptions: {str(err).strip().splitlines()[-1].split(': ', 1)[-1]}"
                         ) from None


def _verdict(problem, solution, verification, status, refinements) -> tuple[str, str]:
    found = (f"t_f = {solution.t_f_s:.1f} s after {len(refinements)} solves on "
             f"{refinements[-1].intervals} intervals")
    if status == "max_intervals":
        return "max_intervals", (f"{found}: the refinement stopped at [deployment] "
                                 f"max_intervals = {problem.settings.max_intervals} with a "
                                 f"bound missed by {refinements[-1].worst_violation_rel:.2e} of "
                                 "it or t_f unsettled; raise max_intervals")
    if status == "failed":
        return "failed", (f"{found}: IPOPT {refinements[-1].ipopt_status} on the refined mesh")
    if status == "unsettled":
        measure = "t_f" if problem.min_time else "the effort"
        return "unsettled", (f"{found}: {measure} did not settle to {refinement.SETTLED_REL:g} "
                             "within the refinement's limits")
    minimum = verification.run.trajectory.tension_minimum
    if verification.verified:
        return "verified", (f"{found}, verified by re-simulation: minimum tension "
                            f"{minimum.tension_N:.7g} N (margin "
                            f"{problem.settings.tension_margin_N:g} N), every bound met")
    return "violated", (f"{found}, but the re-simulation breaks a bound: "
                        + "; ".join(verification.violations))


def statement_conflict(problem: DeploymentProblem) -> str | None:
    """A sentence naming a requirement that no profile can meet, found from the statement
    alone (before IPOPT, whose restoration phase can take thousands of iterations to
    give up on these), or None."""
    s = problem.settings
    x0 = problem.initial_state
    braking = float(problem.dynamics.function(0.0, x0, [s.initial_length_m,
                                                         s.initial_rate_m_s,
                                                         -s.max_accel_m_s2])[1])
    if braking < s.tension_margin_N:
        return (f"the tension margin {s.tension_margin_N:g} N cannot be met at t = 0: the "
                f"hardest braking the spool allows (L'' = -{s.max_accel_m_s2:g} m/s^2) gives "
                f"{braking:.3g} N")
    n, w = problem.dynamics.mean_motion_rad_s, s.final_rate_max_rad_s
    final = (problem.scenario.satellites.reduced_mass_kg * s.final_length_m
             * ((n + w)**2 + w**2 + 2 * n**2))
    if final < s.tension_margin_N:
        return (f"the tension margin {s.tension_margin_N:g} N cannot be met at t_f: at "
                f"L_f = {s.final_length_m:g} m, the spool coasting (L'' = 0) and the "
                f"libration within its final bounds, the tension is at most {final:.3g} N "
                "(3 m1 m2/(m1 + m2) n^2 L_f on the local vertical); lower tension_margin_N "
                "or end at a longer final_length_m")
    distance = s.final_length_m - s.initial_length_m
    if distance * s.initial_rate_m_s > 0 and abs(s.initial_rate_m_s) > abs(s.final_rate_m_s):
        stopping = (s.initial_rate_m_s**2 - s.final_rate_m_s**2) / (2 * abs(distance))
        if stopping > s.max_accel_m_s2:
            return (f"the spool cannot slow the tether from {s.initial_rate_m_s:g} to "
                    f"{s.final_rate_m_s:g} m/s within the {abs(distance):g} m to L_f: that "
                    f"needs {stopping:.3g} m/s^2, above max_accel_m_s2 = {s.max_accel_m_s2:g}")
    return None


def _unsolved(problem, transcription, solver, attempts, nlp, answer, solution,
              stats) -> DeploymentResult:
    s = problem.settings
    g = np.asarray(answer["g"])
    group, violation, at, above = nlp.worst_violation(g, solution.t_f_s)
    status = "infeasible" if attempts[-1].ipopt_status in (
        "Infeasible_Problem_Detected", "Restoration_Failed") or violation > 1e-6 else "failed"
    bound = nlp.worst_violation(g, solution.t_f_s, bounds_only=True)
    if bound[1] > 1e-6:  # any profile has a trajectory: a broken bound is what binds
        group, violation, at, above = bound
    if group == "tension" and above:
        sentence = (f"the tension ceiling max_tension_N = {s.max_tension_N:g} N could not be "
                    f"kept (the tension reaches {s.max_tension_N + s.tension_margin_N * violation:.3g} "
                    f"N at t = {at:.1f} s)")
    elif group == "tension":
        sentence = (f"the tension margin {s.tension_margin_N:g} N could not be met (the "
                    f"tension stays at {s.tension_margin_N * (1 - violation):.3g} N at "
                    f"t = {at:.1f} s)")
    elif group.startswith("final"):
        name = group.split()[1]
        sentence = (f"the final {name} bound could not be met (missed by {violation:.3g} of "
                    f"the bound at t_f = {solution.t_f_s:.1f} s)")
    elif group in _SPOOL:
        sentence = (f"the spool limits could not take the tether from {s.initial_length_m:g} m "
                    f"at {s.initial_rate_m_s:g} m/s to {s.final_length_m:g} m at "
                    f"{s.final_rate_m_s:g} m/s within t_f = {solution.t_f_s:.1f} s ({group} "
                    f"limit violated by {violation:.3g} at t = {at:.1f} s)")
    else:
        sentence = (f"the equations of motion could not be met (violated by {violation:.3g} "
                    f"at t = {at:.1f} s)")
    if group != "tension" and nlp.at_ceiling(g):
        sentence += f", with the tension at its ceiling {s.max_tension_N:g} N"
    if status == "failed":
        sentence = f"no start converged; at the last iterate {sentence.replace('could not be', 'is not')}"
    message = f"IPOPT {attempts[-1].ipopt_status} from {len(attempts)} starts: {sentence}"
    return DeploymentResult(status, message, problem, transcription, solver, attempts,
                            solution, None, None, None, stats)
