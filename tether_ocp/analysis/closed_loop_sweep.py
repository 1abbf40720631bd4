"""Monte Carlo of a deployment's closed loop: every sample's ejection and libration errors
flown open loop and closed loop on the scenario's own model, each flight judged by the
scenario's bounds (:class:`~tether_ocp.deployment.closed_loop.Flight`), and the probability
of success with its Clopper-Pearson interval given for both.

The optimum and its TVLQR law are designed once, here
(:func:`~tether_ocp.deployment.closed_loop.design_scenario`); a worker rebuilds the two
one-step maps (the design model's and the truth's) once per process and flies its samples.
Sample k is drawn from the seed and k alone (:mod:`.uncertainty`): its libration, its
ejection speed and the ejection's angle off the tether line, whose along-track and
cross-track parts over L0 add to alpha' and beta', and its measurement noise.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_ocp.analysis.executors import LocalExecutor
from tether_ocp.analysis.sweep import CONFIDENCE, SweepError, binomial_interval
from tether_ocp.analysis.uncertainty import draw, draw_release, noise_seed
from tether_ocp.analysis.values import LIBRATION_VALUES, nominal_libration
from tether_ocp.deployment.closed_loop import (Flight, design_scenario, predictive_law,
                                               tracking_law, verified_design)
from tether_ocp.deployment.dynamics import DeploymentDynamics
from tether_ocp.deployment.measurement import Sensors
from tether_ocp.deployment.predictive import PredictiveLaw
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.deployment.solve import DeploymentResult
from tether_ocp.deployment.tracking import SpoolStep, TrackingLaw, fly
from tether_ocp.dynamics.knots import KnotProfile
from tether_ocp.scenario import Scenario
from tether_ocp.tables import write_csv

LOOPS = ("open", "closed")
FIGURES = ("success", "final_alpha_deg", "final_beta_deg", "final_alpha_dot_rad_s",
           "final_beta_dot_rad_s", "tension_min_N", "tension_max_N", "spool_effort_rms_m_s2")
COLUMNS = ("sample", "ejection_speed_m_s", "ejection_direction_deg", *LIBRATION_VALUES,
           *(f"{loop}_{figure}" for loop in LOOPS for figure in FIGURES))
"""The table's columns: the sample's errors, then each loop's figures."""

WORST_CASES = 5
"""How many of the worst samples of each loop the summary lists."""


@dataclass(frozen=True)
class ClosedLoopJob:
    """What a worker needs: the scenario (the truth, with its [uncertainty] and [control])
    and the design's knots and law, as arrays."""

    scenario: Scenario
    knots: np.ndarray
    times_s: np.ndarray
    reference: np.ndarray
    gains: np.ndarray
    cost_to_go: np.ndarray | None  # the receding-horizon law's terminal cost (law = "nmpc")


def prepare(scenario: Scenario, design: DeploymentResult | None = None,
            progress: Callable[[str], None] | None = None) -> ClosedLoopJob:
    """Design the optimum on :func:`design_scenario` (unless given: one found there) and
    its law for the scenario's sweep.

    Raises
    ------
    SweepError : the scenario has no [uncertainty]; DesignNotVerifiedError : no verified
        optimum to track.
    """
    if scenario.uncertainty is None:
        raise SweepError(f"{scenario.source}: no [uncertainty] table: nothing to sample")
    design = design or verified_design(scenario, progress)
    law = tracking_law(scenario, design)
    return ClosedLoopJob(scenario, design.profile.knots, law.times_s, law.reference, law.gains,
                         law.cost_to_go if scenario.control.law == "nmpc" else None)


@dataclass(frozen=True)
class _Worker:
    law: TrackingLaw
    policy: PredictiveLaw | None
    truth: SpoolStep
    truth_dynamics: DeploymentDynamics
    design: DeploymentProblem
    judged: DeploymentProblem


_WORKERS: dict[tuple, _Worker] = {}


def _worker(job: ClosedLoopJob) -> _Worker:
    """The job's one-step maps and law, built once per process."""
    key = (job.scenario.source, job.scenario.raw["name"], job.knots.tobytes())
    if key not in _WORKERS:
        profile = KnotProfile(*job.knots.T)
        control_step = job.scenario.control.control_step_s
        design = DeploymentProblem.from_scenario(design_scenario(job.scenario))
        step = SpoolStep(design.dynamics, design, profile, control_step)
        truth_dynamics = DeploymentDynamics(job.scenario, "scenario")
        law = TrackingLaw(job.times_s, job.reference, job.gains, step, job.cost_to_go)
        truth = SpoolStep(truth_dynamics, design, profile, control_step)
        _WORKERS[key] = _Worker(law, predictive_law(job.scenario, law, design), truth,
                                truth_dynamics, design,
                                DeploymentProblem.from_scenario(job.scenario))
    return _WORKERS[key]


def sample_flights(job: ClosedLoopJob, index: int) -> tuple[dict[str, float], dict[str, Flight]]:
    """Sample ``index``'s errors (the first columns of :data:`COLUMNS`) and its flights,
    open and closed loop (by :data:`LOOPS`), each judged by the scenario's bounds."""
    worker = _worker(job)
    scenario, s = job.scenario, worker.judged.settings
    libration = draw(scenario.uncertainty, nominal_libration(scenario), index)
    speed, cone, azimuth = draw_release(scenario.uncertainty, s.initial_rate_m_s, index)
    sideways = speed * math.sin(cone) / s.initial_length_m  # rad/s about the release point
    rate = speed * math.cos(cone)
    start_libration = (math.radians(libration["alpha_deg"]), math.radians(libration["beta_deg"]),
                       libration["alpha_dot_rad_s"] + sideways * math.cos(azimuth),
                       libration["beta_dot_rad_s"] + sideways * math.sin(azimuth))
    law = worker.law
    start = law.start(worker.truth_dynamics, s.initial_length_m, rate, start_libration)
    errors = {"sample": index, "ejection_speed_m_s": speed,
              "ejection_direction_deg": math.degrees(cone), **libration}
    flights = {}
    for loop in LOOPS:
        sensors = Sensors(scenario.control.noise, law.step.scale,
                          noise_seed(scenario.uncertainty, index))
        run = fly(law, worker.truth, start, worker.design, scenario.control.weights,
                  feedback=loop == "closed", sensors=sensors, policy=worker.policy)
        flights[loop] = Flight(loop, run, worker.judged)
    return errors, flights


def evaluate_sample(job: ClosedLoopJob, index: int) -> dict[str, float]:
    """Sample ``index`` flown open and closed loop: one row of :data:`COLUMNS`."""
    row, flights = sample_flights(job, index)
    for loop, flight in flights.items():
        figures = flight.summary()
        row.update({f"{loop}_{figure}": float(figures[figure]) for figure in FIGURES})
    return row


@dataclass(frozen=True)
class ClosedLoopSweepResult:
    """Every sample's row (:data:`COLUMNS`), in sample order, and where they ran."""

    scenario: Scenario
    rows: list[dict[str, float]]
    executor: str
    workers: int

    def summary(self) -> dict[str, Any]:
        """The success probability of each loop with its Clopper-Pearson interval, and its
        worst samples (those that fail, by the largest final abs(alpha))."""
        level = round(100 * CONFIDENCE)
        figures: dict[str, Any] = {"scenario": self.scenario.name, "samples": len(self.rows),
                                   "executor": self.executor, "workers": self.workers}
        for loop in LOOPS:
            success = np.array([row[f"{loop}_success"] for row in self.rows]) > 0.5
            low, high = binomial_interval(int(success.sum()), success.size)
            failed = [row for row in self.rows if row[f"{loop}_success"] < 0.5]
            failed.sort(key=lambda row: -abs(np.nan_to_num(row[f"{loop}_final_alpha_deg"],
                                                            nan=math.inf)))
            figures[loop] = {
                "successes": int(success.sum()),
                "success_probability": float(success.mean()) if success.size else None,
                f"success_probability_ci{level}": [low, high],
                "worst": [{key: row[key] for key in ("sample", "ejection_speed_m_s",
                                                     "ejection_direction_deg",
                                                     f"{loop}_final_alpha_deg",
                                                     f"{loop}_tension_min_N")}
                          for row in failed[:WORST_CASES]]}
        return figures

    def to_csv(self, path) -> None:
        write_csv(path, {column: np.array([row[column] for row in self.rows])
                         for column in COLUMNS})


def run_closed_loop_sweep(scenario: Scenario, *, design: DeploymentResult | None = None,
                          executor: Any = None, progress: bool = False
                          ) -> ClosedLoopSweepResult:
    """Fly every sample of the scenario's [uncertainty] open and closed loop.

    Parameters
    ----------
    scenario : a deployment scenario with [uncertainty] (and optionally [control]).
    design : the optimum to track, found on :func:`design_scenario` of the scenario
        (default: designed here, and it must be verified).
    executor : :class:`~tether_ocp.analysis.executors.LocalExecutor` (default, every core)
        or :class:`~tether_ocp.analysis.executors.DaskExecutor`.
    progress : show a progress bar (stderr).
    """
    say = (lambda message: print(message, file=sys.stderr)) if progress else None
    job = prepare(scenario, design, say)
    executor = executor or LocalExecutor()
    from tqdm import tqdm  # imported by the study, not by every command line run

    rows = []
    with tqdm(total=scenario.uncertainty.samples, unit="sample", file=sys.stderr,
              disable=not progress, desc=scenario.name) as bar:
        for row in executor.map_unordered(evaluate_sample, job,
                                          range(scenario.uncertainty.samples)):
            rows.append(row)
            bar.update()
    rows.sort(key=lambda row: row["sample"])
    return ClosedLoopSweepResult(scenario, rows, executor.name, executor.workers)
