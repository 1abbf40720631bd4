"""The closed loop of a scenario: its [deployment] optimum, designed on the design model,
tracked by the [control] law while the truth, the scenario's own model, flies it.

The design model is the scenario with point-mass gravity alone (``design_forces =
"point-mass"``, the default) or with its forces (``"scenario"``), on the rigid line either
way; the law comes from the design model (:mod:`tether_ocp.deployment.tracking`, or
:mod:`tether_ocp.deployment.predictive` with ``law = "nmpc"``), the flight from the
scenario's [forces] and its [tether] line, rigid or elastic, seen through the sensors'
noise (:mod:`tether_ocp.deployment.measurement`). The reference is designed inside the
bounds the flights are judged by: to ``reference_bounds_share`` of the final libration
bounds and ``reference_margin_factor`` times the tension margin, since an optimum rides its
bounds and a tracked flight then ends on either side of them. The same optimum is also flown open loop (its jerk program
uncorrected) on the truth, so the two can be compared sample by sample.

A flight succeeds when every final libration bound holds at t_f and the tension stays at
or above ``tension_margin_N`` at every control instant (above 0 with ``success_margin =
"taut"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_ocp.deployment.dynamics import DeploymentDynamics
from tether_ocp.deployment.measurement import Sensors
from tether_ocp.deployment.predictive import PredictiveLaw, SolveRecord
from tether_ocp.deployment.problem import DeploymentProblem
from tether_ocp.deployment.solve import DeploymentResult, optimize_deployment
from tether_ocp.deployment.tracking import (ClosedLoopRun, SpoolStep, TrackingLaw,
                                            design_law, fly)
from tether_ocp.scenario import Scenario, scenario_from_dict
from tether_ocp.tables import write_csv

FLIGHT_COLUMNS = ("t_s", "length_m", "length_rate_m_s", "length_accel_m_s2", "tension_N",
                  "alpha_deg", "beta_deg", "alpha_dot_rad_s", "beta_dot_rad_s",
                  "correction_m_s3", "saturated")
"""The columns of a flight's CSV (the correction and its clipping are held over the step
that starts at the row's time; the last row has none)."""


NOISE_SEED = 0
"""The seed of a single flight's measurement noise (a sweep's samples draw their own)."""


def design_scenario(scenario: Scenario) -> Scenario:
    """The scenario the optimum and the gains are designed on: its [forces] or point-mass
    gravity alone ([control] design_forces), the final bounds and the margin of the
    [control] reference keys."""
    control, raw = scenario.control, scenario.raw
    deployment = dict(raw["deployment"])
    for key in ("final_alpha_max_deg", "final_beta_max_deg", "final_rate_max_rad_s"):
        deployment[key] = raw["deployment"][key] * control.reference_bounds_share
    deployment["tension_margin_N"] = (raw["deployment"]["tension_margin_N"]
                                      * control.reference_margin_factor)
    forces = raw["forces"] if control.design_forces == "scenario" else {"gravity": "point-mass"}
    return scenario_from_dict({**raw, "forces": forces, "deployment": deployment},
                              scenario.source)


@dataclass(frozen=True)
class Flight:
    """One flight on the truth: open loop or closed loop."""

    name: str
    run: ClosedLoopRun
    problem: DeploymentProblem  # the scenario's own: the bounds the flight is judged by

    @property
    def final_bounds_met(self) -> bool:
        final = np.abs(self.run.tracked[-1, :4])
        return bool(np.all(final <= self.problem.final_libration_bounds))

    @property
    def taut(self) -> bool:
        """Whether the tension stayed at or above the success floor at every instant: the
        margin, or 0 with [control] success_margin = "taut"."""
        floor = (0.0 if self.problem.scenario.control.success_margin == "taut"
                 else self.problem.settings.tension_margin_N)
        return bool(self.run.tension_N.min() >= floor)

    @property
    def success(self) -> bool:
        return self.final_bounds_met and self.taut

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures: success, the final libration, the tension's extremes and
        the spool effort (the rms L'' over the flight, m/s^2)."""
        run, times = self.run, self.run.times_s
        alpha, beta, alpha_dot, beta_dot = run.tracked[-1, :4]
        accel = run.tracked[:, 6]
        effort = math.sqrt(float(np.sum(0.5 * (accel[1:]**2 + accel[:-1]**2) * np.diff(times))
                                 / (times[-1] - times[0])))
        return {"success": self.success, "final_bounds_met": self.final_bounds_met,
                "taut": self.taut, "final_alpha_deg": math.degrees(alpha),
                "final_beta_deg": math.degrees(beta), "final_alpha_dot_rad_s": float(alpha_dot),
                "final_beta_dot_rad_s": float(beta_dot),
                "tension_min_N": float(run.tension_N.min()),
                "tension_max_N": float(run.tension_N.max()),
                "spool_effort_rms_m_s2": effort,
                "saturated_steps": int(run.saturated.sum())}

    @property
    def message(self) -> str:
        """One line: the verdict and the figures it rests on."""
        figures = self.summary()
        misses = [why for ok, why in ((self.final_bounds_met, "a final libration bound missed"),
                                      (self.taut, "the tension below the success floor"))
                  if not ok]
        verdict = "succeeds" if self.success else "fails (" + ", ".join(misses) + ")"
        return (f"{self.name}: {verdict}; final alpha {figures['final_alpha_deg']:.3f} deg, "
                f"beta {figures['final_beta_deg']:.3f} deg, alpha' "
                f"{figures['final_alpha_dot_rad_s']:.2e} rad/s; tension "
                f"{figures['tension_min_N']:.4g} to {figures['tension_max_N']:.4g} N")

    def to_csv(self, path) -> None:
        """Write the flight (:data:`FLIGHT_COLUMNS`)."""
        run = self.run
        held = np.append(run.correction, np.nan)
        clipped = np.append(run.saturated.astype(float), np.nan)
        values = (run.times_s, run.tracked[:, 4], run.tracked[:, 5], run.tracked[:, 6],
                  run.tension_N, np.degrees(run.tracked[:, 0]), np.degrees(run.tracked[:, 1]),
                  run.tracked[:, 2], run.tracked[:, 3], held, clipped)
        write_csv(path, dict(zip(FLIGHT_COLUMNS, values)))


@dataclass(frozen=True)
class ClosedLoopResult:
    """The design, its law and the two flights on the truth."""

    design: DeploymentResult
    law: TrackingLaw
    open_loop: Flight
    closed_loop: Flight
    solves: SolveRecord | None = None  # the receding-horizon law's, with law = "nmpc"

    def summary(self) -> dict[str, Any]:
        control = self.design.problem.scenario.control
        nmpc = {}
        if self.solves is not None:
            nmpc = {"nmpc": {"horizon_s": control.horizon_s, **self.solves.summary(),
                             "real_time": self.real_time}}
        return {**nmpc, "law": control.law, "control_step_s": control.control_step_s,
                "design_forces": control.design_forces,
                "reference_bounds_share": control.reference_bounds_share,
                "reference_margin_factor": control.reference_margin_factor,
                "instants": int(self.law.times_s.size),
                "design_t_f_s": self.design.solution.t_f_s,
                "open_loop": self.open_loop.summary(), "closed_loop": self.closed_loop.summary()}


    @property
    def real_time(self) -> bool | None:
        """Whether the receding-horizon law's mean re-solve took at most a control step
        (None for the TVLQR law)."""
        if self.solves is None:
            return None
        control = self.design.problem.scenario.control
        return bool(self.solves.summary()["solve_mean_s"] <= control.control_step_s)

    @property
    def solve_message(self) -> str | None:
        """One line on the receding-horizon law's re-solves (None for the TVLQR law)."""
        if self.solves is None:
            return None
        figures = self.solves.summary()
        step = self.design.problem.scenario.control.control_step_s
        verdict = "within" if self.real_time else "over"
        return (f"nmpc: {figures['solves']} IPOPT re-solves, {figures['solve_mean_s']:.3g} s "
                f"on average ({verdict} the {step:g} s control step), at most "
                f"{figures['solve_max_s']:.3g} s; {figures['fallbacks']} fell back to TVLQR")


class DesignNotVerifiedError(RuntimeError):
    """The design model's optimum was not verified: there is nothing to track."""


def verified_design(scenario: Scenario, progress: Callable[[str], None] | None = None
                    ) -> DeploymentResult:
    """The scenario's optimum on :func:`design_scenario`, refined and verified.

    Raises
    ------
    DesignNotVerifiedError : not found or not verified (its message says why).
    """
    design = optimize_deployment(design_scenario(scenario), progress=progress)
    if design.status != "verified":
        raise DesignNotVerifiedError(f"no verified optimum to track: {design.message}")
    return design


def tracking_law(scenario: Scenario, design: DeploymentResult) -> TrackingLaw:
    """The [control] law along a design found on :func:`design_scenario` of the scenario."""
    control = scenario.control
    return design_law(design.problem, design.profile, design.solution.t_f_s,
                      control.control_step_s, control.weights)


def predictive_law(scenario: Scenario, law: TrackingLaw, problem: DeploymentProblem
                   ) -> PredictiveLaw | None:
    """The receding-horizon law around the TVLQR law if [control] law = "nmpc" (on the
    design statement ``problem``), else None."""
    control = scenario.control
    if control.law != "nmpc":
        return None
    return PredictiveLaw(law, problem, control.weights, control.horizon_s,
                         control.control_step_s)


def fly_closed_loop(scenario: Scenario, progress: Callable[[str], None] | None = None
                    ) -> ClosedLoopResult:
    """Design the scenario's optimum on the design model, derive the [control] law, and fly
    it open and closed loop on the scenario's own model from the scenario's start.

    Raises
    ------
    DesignNotVerifiedError : the optimum was not found or not verified (its message says why).
    """
    say = progress or (lambda message: None)
    design = verified_design(scenario, progress)
    problem, control = design.problem, scenario.control
    judged = DeploymentProblem.from_scenario(scenario)
    say(f"{scenario.name}: TVLQR gains along the optimum every {control.control_step_s:g} s")
    law = tracking_law(scenario, design)
    policy = predictive_law(scenario, law, problem)
    truth_dynamics = DeploymentDynamics(scenario, "scenario")
    truth = SpoolStep(truth_dynamics, problem, design.profile, control.control_step_s)
    s = problem.settings
    start = law.start(truth_dynamics, s.initial_length_m, s.initial_rate_m_s)
    flights = []
    for name, feedback in (("open loop", False), ("closed loop", True)):
        say(f"{scenario.name}: flying the {name} on the scenario's own model")
        sensors = Sensors(control.noise, law.step.scale, np.random.SeedSequence(NOISE_SEED))
        flights.append(Flight(name, fly(law, truth, start, problem, control.weights,
                                        feedback=feedback, sensors=sensors, policy=policy),
                              judged))
    return ClosedLoopResult(design, law, *flights, policy.record if policy else None)

