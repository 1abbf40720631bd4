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
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tether_ocp.deployment.guess import built_in_starts, initial_guess
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.deployment.transcription import CollocationNLP, Solution, Transcription
from tether_ocp.deployment.verification import Verification, verify
from tether_ocp.scenario import Scenario

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses taken as a solution."""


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
    ipopt : further IPOPT options by name, passed through unchanged (IPOPT refuses
        names it does not know); the names above may not be repeated here.
    """

    max_iter: int = 1500
    tol: float = 1e-8
    print_level: int = 0
    expand: bool = True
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


_SPOOL = "profile continuity", "length", "rate"
"""Constraint groups that only the profile enters: their violation means the spool limits
cannot take the tether from its start to rest at L_f in the time."""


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

    @property
    def solved(self) -> bool:
        return self.status in ("verified", "violated", "solved")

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
            "intervals": self.transcription.intervals, "degree": self.transcription.degree,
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
        point = nlp.pack(initial_guess(problem, nlp, start))
        ipopt = _ipopt(nlp, solver)
        say(f"{scenario.name}: IPOPT from start {k + 1}, {start.name} ({nlp.lbx.size} "
            f"variables, {nlp.lbg.size} constraints)")
        began = time.perf_counter()
        answer = ipopt(x0=point, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        stats = ipopt.stats()
        attempts.append(Attempt(start.name, stats["return_status"], int(stats["iter_count"]),
                                time.perf_counter() - began))
        say(f"  {attempts[-1].ipopt_status} after {attempts[-1].iterations} iterations in "
            f"{attempts[-1].solve_s:.1f} s")
        if attempts[-1].success:
            break
    solution = nlp.unpack(answer["x"])
    if not attempts[-1].success:
        return _unsolved(problem, transcription, solver, attempts, nlp, answer, solution, stats)
    profile = solution.knots()
    verification = None
    if verify_optimum:
        say(f"re-simulating the optimum with IDAS over {solution.t_f_s:.1f} s")
        verification = verify(problem, profile, transcription.intervals,
                              lambda t: nlp.history(solution, t), say)
        times, optimiser = verification.run.trajectory.t_s, verification.optimiser
    else:
        times = solution.times_s
        optimiser = nlp.history(solution, times)
    history = {"t_s": times, **{k: v for k, v in optimiser.items() if k != "states"}}
    status, message = _verdict(problem, solution, verification)
    return DeploymentResult(status, message, problem, transcription, solver, attempts,
                            solution, profile, verification, history, stats)


def _ipopt(nlp: CollocationNLP, solver: SolverOptions) -> ca.Function:
    """The nlpsol Function; an option IPOPT does not know is a ValueError naming it."""
    try:
        return ca.nlpsol("deployment", "ipopt", nlp.nlp, solver.nlpsol_options())
    except RuntimeError as err:
        raise ValueError(f"SolverOptions: {str(err).strip().splitlines()[-1].split(': ', 1)[-1]}"
                         ) from None


def _verdict(problem, solution, verification) -> tuple[str, str]:
    found = f"t_f = {solution.t_f_s:.1f} s"
    if verification is None:
        return "solved", f"{found} (not re-simulated)"
    minimum = verification.run.trajectory.tension_minimum
    if verification.verified:
        return "verified", (f"{found}, verified by re-simulation: minimum tension "
                            f"{minimum.tension_N:.4g} N (margin "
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
                                                         s.ejection_speed_m_s,
                                                         -s.max_accel_m_s2])[1])
    if braking < s.tension_margin_N:
        return (f"the tension margin {s.tension_margin_N:g} N cannot be met at t = 0: the "
                f"hardest braking the spool allows (L'' = -{s.max_accel_m_s2:g} m/s^2) gives "
                f"{braking:.3g} N")
    distance = s.final_length_m - s.initial_length_m
    stopping = s.ejection_speed_m_s**2 / (2 * distance)
    if stopping > s.max_accel_m_s2:
        return (f"the spool cannot stop the ejection before L_f: stopping from "
                f"{s.ejection_speed_m_s:g} m/s within {distance:g} m needs {stopping:.3g} m/s^2, "
                f"above max_accel_m_s2 = {s.max_accel_m_s2:g}")
    return None


def _unsolved(problem, transcription, solver, attempts, nlp, answer, solution,
              stats) -> DeploymentResult:
    s = problem.settings
    group, violation, at = nlp.worst_violation(np.asarray(answer["g"]), solution.t_f_s)
    status = "infeasible" if attempts[-1].ipopt_status in (
        "Infeasible_Problem_Detected", "Restoration_Failed") or violation > 1e-6 else "failed"
    if group == "tension":
        sentence = (f"the tension margin {s.tension_margin_N:g} N could not be met (the "
                    f"tension stays at {s.tension_margin_N * (1 - violation):.3g} N at "
                    f"t = {at:.1f} s)")
    elif group.startswith("final"):
        name = group.split()[1]
        sentence = (f"the final {name} bound could not be met (missed by {violation:.3g} of "
                    f"the bound at t_f = {solution.t_f_s:.1f} s)")
    elif group in _SPOOL:
        sentence = (f"the spool limits could not take the tether from {s.initial_length_m:g} m "
                    f"at {s.ejection_speed_m_s:g} m/s to rest at {s.final_length_m:g} m "
                    f"within t_f = {solution.t_f_s:.1f} s ({group} violated by "
                    f"{violation:.3g} at t = {at:.1f} s)")
    else:
        sentence = (f"the equations of motion could not be met (violated by {violation:.3g} "
                    f"at t = {at:.1f} s)")
    if status == "failed":
        sentence = f"no start converged; at the last iterate {sentence.replace('could not be', 'is not')}"
    message = f"IPOPT {attempts[-1].ipopt_status} from {len(attempts)} starts: {sentence}"
    return DeploymentResult(status, message, problem, transcription, solver, attempts,
                            solution, None, None, None, stats)
